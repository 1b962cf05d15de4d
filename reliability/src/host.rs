//! A host for the controller FMU's C API: the function table (in-process or from a shared
//! library), a recording logger, and the fixture that provides `resources/config.toml` and the
//! GUID.

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use fmi2_slave::model_description::VariableTable;
use fmi2_slave::sys;
use modelfree_core::controller::ControllerConfig;

pub use sys::{fmi2Component, fmi2FMUstate};

pub const OK: u32 = sys::fmi2Status_fmi2OK;
pub const WARNING: u32 = sys::fmi2Status_fmi2Warning;
pub const DISCARD: u32 = sys::fmi2Status_fmi2Discard;
pub const ERROR: u32 = sys::fmi2Status_fmi2Error;
pub const FATAL: u32 = sys::fmi2Status_fmi2Fatal;

macro_rules! api {
    ($($field:ident : $ty:ident = $sym:ident),* $(,)?) => {
        /// The FMI 2.0 functions of one controller library.
        #[derive(Clone, Copy)]
        pub struct Fns {
            $(pub $field: sys::$ty,)*
        }

        impl Fns {
            /// The functions of the `modelfree_fmu` rlib linked into this process.
            pub fn in_process() -> Fns {
                use modelfree_fmu::__fmi2_exports as e;
                Fns { $($field: Some(e::$sym),)* }
            }

            /// The functions exported by a loaded shared library.
            ///
            /// # Safety
            /// `lib` must be an FMI 2.0 co-simulation library whose symbols have the standard's
            /// signatures; the returned table must not outlive it.
            pub unsafe fn from_library(lib: &libloading::Library) -> Result<Fns, String> {
                Ok(Fns {
                    $($field: {
                        let name = concat!(stringify!($sym), "\0");
                        // SAFETY: the symbol has the FMI signature (caller's contract).
                        let s = unsafe { lib.get::<sys::$ty>(name.as_bytes()) }
                            .map_err(|e| format!("{}: {e}", stringify!($sym)))?;
                        let f = *s;
                        if f.is_none() {
                            return Err(format!("{} is NULL", stringify!($sym)));
                        }
                        f
                    },)*
                })
            }
        }
    };
}

api! {
    get_types_platform: fmi2GetTypesPlatformTYPE = fmi2GetTypesPlatform,
    get_version: fmi2GetVersionTYPE = fmi2GetVersion,
    set_debug_logging: fmi2SetDebugLoggingTYPE = fmi2SetDebugLogging,
    instantiate: fmi2InstantiateTYPE = fmi2Instantiate,
    free_instance: fmi2FreeInstanceTYPE = fmi2FreeInstance,
    setup_experiment: fmi2SetupExperimentTYPE = fmi2SetupExperiment,
    enter_initialization_mode: fmi2EnterInitializationModeTYPE = fmi2EnterInitializationMode,
    exit_initialization_mode: fmi2ExitInitializationModeTYPE = fmi2ExitInitializationMode,
    terminate: fmi2TerminateTYPE = fmi2Terminate,
    reset: fmi2ResetTYPE = fmi2Reset,
    get_real: fmi2GetRealTYPE = fmi2GetReal,
    get_integer: fmi2GetIntegerTYPE = fmi2GetInteger,
    get_boolean: fmi2GetBooleanTYPE = fmi2GetBoolean,
    get_string: fmi2GetStringTYPE = fmi2GetString,
    set_real: fmi2SetRealTYPE = fmi2SetReal,
    set_integer: fmi2SetIntegerTYPE = fmi2SetInteger,
    set_boolean: fmi2SetBooleanTYPE = fmi2SetBoolean,
    set_string: fmi2SetStringTYPE = fmi2SetString,
    get_fmu_state: fmi2GetFMUstateTYPE = fmi2GetFMUstate,
    set_fmu_state: fmi2SetFMUstateTYPE = fmi2SetFMUstate,
    free_fmu_state: fmi2FreeFMUstateTYPE = fmi2FreeFMUstate,
    serialized_fmu_state_size: fmi2SerializedFMUstateSizeTYPE = fmi2SerializedFMUstateSize,
    serialize_fmu_state: fmi2SerializeFMUstateTYPE = fmi2SerializeFMUstate,
    deserialize_fmu_state: fmi2DeSerializeFMUstateTYPE = fmi2DeSerializeFMUstate,
    get_directional_derivative: fmi2GetDirectionalDerivativeTYPE = fmi2GetDirectionalDerivative,
    set_real_input_derivatives: fmi2SetRealInputDerivativesTYPE = fmi2SetRealInputDerivatives,
    get_real_output_derivatives: fmi2GetRealOutputDerivativesTYPE = fmi2GetRealOutputDerivatives,
    do_step: fmi2DoStepTYPE = fmi2DoStep,
    cancel_step: fmi2CancelStepTYPE = fmi2CancelStep,
    get_status: fmi2GetStatusTYPE = fmi2GetStatus,
    get_real_status: fmi2GetRealStatusTYPE = fmi2GetRealStatus,
    get_integer_status: fmi2GetIntegerStatusTYPE = fmi2GetIntegerStatus,
    get_boolean_status: fmi2GetBooleanStatusTYPE = fmi2GetBooleanStatus,
    get_string_status: fmi2GetStringStatusTYPE = fmi2GetStringStatus,
}

/// Calls one function of a table: `call!(fns.do_step)(c, t, h, 1)`.
#[macro_export]
macro_rules! call {
    ($f:expr) => {
        $f.expect("function present")
    };
}

// ---- recording logger ----------------------------------------------------------------------

extern "C" {
    /// c/logger.c: formats and forwards to the sink in `env`.
    fn reliability_logger(
        env: sys::fmi2ComponentEnvironment,
        instance: sys::fmi2String,
        status: sys::fmi2Status,
        category: sys::fmi2String,
        format: sys::fmi2String,
        ...
    );
}

/// One message received by the logger.
#[derive(Clone, Debug)]
pub struct Record {
    pub instance: String,
    pub status: u32,
    pub category: String,
    /// The format string the FMU passed (the project's FMUs always pass "%s").
    pub format: String,
    pub message: String,
}

type RecordFn = unsafe extern "C" fn(
    *mut c_void,
    *const c_char,
    c_int,
    *const c_char,
    *const c_char,
    *const c_char,
);

/// Layout shared with `rel_sink` in c/logger.c.
#[repr(C)]
struct Sink {
    ctx: *const Mutex<Vec<Record>>,
    record: RecordFn,
}

fn lossy(p: *const c_char) -> String {
    if p.is_null() {
        "(NULL)".to_string()
    } else {
        // SAFETY: the C side passes NUL-terminated strings or NULL.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

unsafe extern "C" fn record(
    ctx: *mut c_void,
    instance: *const c_char,
    status: c_int,
    category: *const c_char,
    format: *const c_char,
    message: *const c_char,
) {
    // SAFETY: `ctx` is the Mutex owned by the Recorder that owns this sink (alive while any
    // instance using it is).
    let m = unsafe { &*(ctx as *const Mutex<Vec<Record>>) };
    let r = Record {
        instance: lossy(instance),
        status: status as u32,
        category: lossy(category),
        format: lossy(format),
        message: lossy(message),
    };
    if let Ok(mut v) = m.lock() {
        v.push(r);
    }
}

/// A recording logger: the callbacks to pass to fmi2Instantiate and the messages received.
/// Each Recorder is its own `componentEnvironment`, so instances never share one by accident.
pub struct Recorder {
    records: Box<Mutex<Vec<Record>>>,
    sink: Box<Sink>,
}

// SAFETY: the raw pointer in `sink` points into `records`, owned by the same Recorder; access
// to the records goes through the Mutex.
unsafe impl Send for Recorder {}
// SAFETY: as above.
unsafe impl Sync for Recorder {}

impl Default for Recorder {
    fn default() -> Self {
        Self::new()
    }
}

impl Recorder {
    pub fn new() -> Recorder {
        let records = Box::new(Mutex::new(Vec::new()));
        let sink = Box::new(Sink {
            ctx: &*records as *const _,
            record,
        });
        Recorder { records, sink }
    }

    /// The callback struct for fmi2Instantiate (the FMU copies it).
    pub fn callbacks(&self) -> sys::fmi2CallbackFunctions {
        sys::fmi2CallbackFunctions {
            logger: Some(reliability_logger),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*self.sink as *const Sink as *mut c_void,
        }
    }

    pub fn len(&self) -> usize {
        self.records.lock().map(|v| v.len()).unwrap_or(0)
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Records from index `from` on.
    pub fn since(&self, from: usize) -> Vec<Record> {
        self.records
            .lock()
            .map(|v| v.get(from..).map(|s| s.to_vec()).unwrap_or_default())
            .unwrap_or_default()
    }
    pub fn all(&self) -> Vec<Record> {
        self.since(0)
    }
    pub fn clear(&self) {
        if let Ok(mut v) = self.records.lock() {
            v.clear();
        }
    }
}

// ---- fixture ---------------------------------------------------------------------------------

/// Where the functions come from.
pub enum Source {
    InProcess,
    /// A shared library (kept loaded for the fixture's lifetime).
    Library(Arc<libloading::Library>, PathBuf),
}

/// Everything to instantiate one controller configuration: functions, resource URI, GUID,
/// variable table.
pub struct Fixture {
    pub fns: Fns,
    pub source: Source,
    pub dir: PathBuf,
    pub resources_uri: CString,
    pub guid: CString,
    pub config: ControllerConfig,
    pub table: VariableTable,
    cleanup: bool,
}

/// `file://` URI of a directory (absolute; percent-encodes what is not unreserved).
pub fn file_uri(dir: &Path) -> String {
    let mut s = String::from("file://");
    for b in dir.to_string_lossy().bytes() {
        if b.is_ascii_alphanumeric() || b"/-._~".contains(&b) {
            s.push(b as char);
        } else {
            s.push_str(&format!("%{b:02X}"));
        }
    }
    s
}

impl Fixture {
    /// In-process functions; `config_text` written to a scratch `resources/config.toml`.
    pub fn in_process(config_text: &str) -> Result<Fixture, String> {
        let cfg = ControllerConfig::from_toml(config_text).map_err(|e| e.to_string())?;
        let dir = crate::scratch_dir("inproc");
        let res = dir.join("resources");
        std::fs::create_dir_all(&res).map_err(|e| e.to_string())?;
        std::fs::write(res.join(modelfree_fmu::CONFIG_FILE), config_text)
            .map_err(|e| e.to_string())?;
        let d = modelfree_fmu::describe(&cfg);
        Ok(Fixture {
            fns: Fns::in_process(),
            source: Source::InProcess,
            resources_uri: CString::new(file_uri(&res)).expect("no NUL"),
            guid: CString::new(d.guid).expect("no NUL"),
            table: d.model.table,
            config: cfg,
            dir,
            cleanup: true,
        })
    }

    /// In-process functions for `examples/<name>.toml`.
    pub fn example(name: &str) -> Fixture {
        let text = std::fs::read_to_string(crate::example(name)).expect("example exists");
        Fixture::in_process(&text).expect("example is valid")
    }

    /// The shared library and resources of a packaged `.fmu`, extracted to a scratch dir.
    pub fn from_fmu(fmu: &Path) -> Result<Fixture, String> {
        let dir = crate::scratch_dir("fmu");
        fmi_host::archive::extract(fmu, &dir).map_err(|e| e.to_string())?;
        let xml =
            std::fs::read_to_string(dir.join("modelDescription.xml")).map_err(|e| e.to_string())?;
        let attr = |name: &str| -> Option<String> {
            let key = format!(" {name}=\"");
            let at = xml.find(&key)? + key.len();
            Some(xml[at..at + xml[at..].find('"')?].to_string())
        };
        let guid = attr("guid").ok_or("modelDescription.xml has no guid")?;
        let id = attr("modelIdentifier").ok_or("no modelIdentifier")?;
        let so = dir.join("binaries/linux64").join(format!("{id}.so"));
        let text = std::fs::read_to_string(dir.join("resources").join(modelfree_fmu::CONFIG_FILE))
            .map_err(|e| e.to_string())?;
        let cfg = ControllerConfig::from_toml(&text).map_err(|e| e.to_string())?;
        // SAFETY: the library is the project's controller FMU binary (FMI 2.0 signatures);
        // its initialisers are Rust's (no global constructors with side effects).
        let lib = unsafe { libloading::Library::new(&so) }.map_err(|e| e.to_string())?;
        let lib = Arc::new(lib);
        // SAFETY: FMI signatures; `lib` is kept in the fixture alongside the table.
        let fns = unsafe { Fns::from_library(&lib) }?;
        let d = modelfree_fmu::describe(&cfg);
        Ok(Fixture {
            fns,
            source: Source::Library(lib, so),
            resources_uri: CString::new(file_uri(&dir.join("resources"))).expect("no NUL"),
            guid: CString::new(guid).expect("no NUL"),
            table: d.model.table,
            config: cfg,
            dir,
            cleanup: true,
        })
    }

    /// `target/fmus/controller_linear2x2.fmu` (or `$RELIABILITY_FMU`) if it exists.
    pub fn packaged_linear() -> Option<PathBuf> {
        if let Ok(p) = std::env::var("RELIABILITY_FMU") {
            return Some(PathBuf::from(p));
        }
        let p = crate::workspace_root().join("target/fmus/controller_linear2x2.fmu");
        p.exists().then_some(p)
    }

    /// Instantiate with valid arguments; NULL on failure (logged to `rec`).
    pub fn instantiate(&self, name: &str, rec: &Recorder, logging_on: bool) -> fmi2Component {
        let name = CString::new(name).expect("no NUL");
        let cb = rec.callbacks();
        // SAFETY: valid strings and callback struct for the duration of the call.
        unsafe {
            call!(self.fns.instantiate)(
                name.as_ptr(),
                sys::fmi2Type_fmi2CoSimulation,
                self.guid.as_ptr(),
                self.resources_uri.as_ptr(),
                &cb,
                0,
                logging_on as i32,
            )
        }
    }

    /// Value reference of a variable by name.
    pub fn vr(&self, name: &str) -> u32 {
        self.table
            .vr(name)
            .unwrap_or_else(|| panic!("no variable {name}"))
    }
}

impl Drop for Fixture {
    fn drop(&mut self) {
        if self.cleanup {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// A live instance with a legal-call API (asserts nothing; returns statuses).
pub struct Inst<'a> {
    pub fx: &'a Fixture,
    pub c: fmi2Component,
}

// SAFETY: FMI 2.0 allows an instance to be used from any thread, one at a time; `Inst` is
// only moved, never shared.
unsafe impl Send for Inst<'_> {}

impl<'a> Inst<'a> {
    /// Instantiate, set up at `start`, initialise; None if any call fails.
    pub fn ready(fx: &'a Fixture, name: &str, rec: &Recorder, start: f64) -> Option<Inst<'a>> {
        let c = fx.instantiate(name, rec, false);
        if c.is_null() {
            return None;
        }
        let i = Inst { fx, c };
        let f = &fx.fns;
        // SAFETY: `c` is a live instance of this library.
        let ok = unsafe {
            call!(f.setup_experiment)(c, 0, 0.0, start, 0, 0.0) == OK
                && call!(f.enter_initialization_mode)(c) == OK
                && call!(f.exit_initialization_mode)(c) == OK
        };
        ok.then_some(i)
    }

    pub fn set_real(&self, vrs: &[u32], v: &[f64]) -> u32 {
        assert_eq!(vrs.len(), v.len());
        // SAFETY: arrays of the stated length.
        unsafe { call!(self.fx.fns.set_real)(self.c, vrs.as_ptr(), vrs.len(), v.as_ptr()) }
    }
    pub fn get_real(&self, vrs: &[u32], out: &mut [f64]) -> u32 {
        assert_eq!(vrs.len(), out.len());
        // SAFETY: arrays of the stated length.
        unsafe { call!(self.fx.fns.get_real)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) }
    }
    pub fn get_integer(&self, vrs: &[u32], out: &mut [i32]) -> u32 {
        // SAFETY: arrays of the stated length.
        unsafe { call!(self.fx.fns.get_integer)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) }
    }
    pub fn do_step(&self, t: f64, h: f64) -> u32 {
        // SAFETY: live instance.
        unsafe { call!(self.fx.fns.do_step)(self.c, t, h, 1) }
    }
}

impl Drop for Inst<'_> {
    fn drop(&mut self) {
        // SAFETY: live instance, freed once.
        unsafe { call!(self.fx.fns.free_instance)(self.c) }
    }
}

/// Package `examples/<name>.toml` into `out` exactly as `modelfree package` does, with the
/// controller cdylib that cargo built beside the running executable (for test binaries:
/// target/<profile>/deps/libmodelfree_fmu.so, built as a dependency of this crate).
pub fn package_example(name: &str, out: &Path) -> Result<(), String> {
    use fmi2_slave::model_description as md;
    let text = std::fs::read_to_string(crate::example(name)).map_err(|e| e.to_string())?;
    let cfg = ControllerConfig::from_toml(&text).map_err(|e| e.to_string())?;
    let so = md::cdylib_beside_current_exe("modelfree_fmu").map_err(|e| e.to_string())?;
    let bytes = md::read_binary(&so).map_err(|e| e.to_string())?;
    let binaries = [md::Binary {
        platform: "linux64",
        bytes: &bytes,
    }];
    modelfree_fmu::package_controller(out, &cfg, &text, &binaries).map_err(|e| e.to_string())
}
