//! A co-simulation master's view of one FMU: extracted, described, its library loaded and its
//! functions resolved once; instances that free themselves.

use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use libloading::Library;
use modelfree_fmi2_sys as sys;

use crate::description::{ModelDescription, ScalarType};
use crate::fns::Fns;
use crate::logger::Recorder;
use crate::{call, OK};
use model_description::Platform;

/// `file:///...` URI of an absolute directory (percent-encoded by the url crate).
pub fn file_uri(dir: &Path) -> String {
    let abs = std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf());
    url::Url::from_directory_path(&abs)
        .map(|u| u.as_str().trim_end_matches('/').to_string())
        .unwrap_or_else(|()| format!("file://{}", abs.display()))
}

/// Why an FMU could not be loaded: a category a host can act on (e.g. an exit code) and the
/// one-line message naming the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoadErrorKind {
    /// The file is missing or is not a ZIP archive.
    Archive,
    /// modelDescription.xml is missing or invalid.
    Description,
    /// The FMU has no co-simulation interface.
    ModelExchangeOnly,
    /// The FMU carries no binary for the platform this host runs on.
    NoBinary,
    /// The binary would not load, or lacks a function a master calls.
    Library,
}

/// An FMU that could not be loaded.
#[derive(Clone, Debug)]
pub struct LoadError {
    /// What went wrong.
    pub kind: LoadErrorKind,
    /// One line naming the file and the cause.
    pub message: String,
}

impl LoadError {
    fn new(kind: LoadErrorKind, message: impl Into<String>) -> LoadError {
        LoadError {
            kind,
            message: message.into(),
        }
    }
}

impl std::fmt::Display for LoadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for LoadError {}

impl From<LoadError> for String {
    fn from(e: LoadError) -> String {
        e.message
    }
}

/// What a host tells the user who runs a binary exported by PyPI's `pythonfmu`: it does not link
/// libpython (a Python host such as fmpy has it loaded already), so a native host must preload
/// it. The command finds the library of the `python3` on the PATH.
pub const PRELOAD_LIBPYTHON: &str = "LD_PRELOAD=$(python3 -c 'import sysconfig as s; print(s.get_config_var(\"LIBDIR\") + \"/\" + s.get_config_var(\"LDLIBRARY\"))')";

/// The one-line message for a binary `so` that would not load (`error`: the loader's), with
/// the cure where the loader names one: a symbol of the Python C API left undefined (`Py...`,
/// `_Py...`) means a binary that expects libpython in the process.
pub fn library_error(so: &Path, error: &str) -> String {
    // dlerror names the file already.
    let shown = format!("{}: ", so.display());
    let error = error.strip_prefix(&shown).unwrap_or(error);
    let python = error
        .split("undefined symbol: ")
        .skip(1)
        .any(|sym| sym.starts_with("Py") || sym.starts_with("_Py"));
    if python {
        format!(
            "{shown}{error}: the binary needs libpython, which it does not link (pythonfmu exports \
             expect a Python host): run the command again with libpython preloaded, \
             {PRELOAD_LIBPYTHON} <command>"
        )
    } else {
        format!("{shown}{error}")
    }
}

/// An extracted and loaded FMU.
pub struct Fmu {
    /// Where it was extracted.
    pub dir: PathBuf,
    /// `modelIdentifier` of the co-simulation interface.
    pub model_identifier: String,
    /// `guid` of modelDescription.xml.
    pub guid: String,
    /// Its model description.
    pub description: ModelDescription,
    /// Its functions, resolved once (valid while `self` lives).
    pub fns: Fns,
    /// The loaded library (kept alive with the table).
    _lib: Library,
    remove_dir: bool,
}

static EXTRACTED: AtomicUsize = AtomicUsize::new(0);

impl Fmu {
    /// Extract `fmu` into a fresh temporary directory (removed on drop) and load it.
    pub fn load(fmu: &Path) -> Result<Fmu, LoadError> {
        let n = EXTRACTED.fetch_add(1, Ordering::Relaxed);
        let stem = fmu
            .file_stem()
            .map(|s| s.to_string_lossy())
            .unwrap_or_default();
        let dir = std::env::temp_dir().join(format!("fmi-host-{}-{n}-{stem}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        if let Err(e) = crate::archive::extract(fmu, &dir) {
            let _ = std::fs::remove_dir_all(&dir);
            return Err(LoadError::new(LoadErrorKind::Archive, e.to_string()));
        }
        match Fmu::load_dir(&dir) {
            Ok(mut f) => {
                f.remove_dir = true;
                Ok(f)
            }
            Err(e) => {
                let _ = std::fs::remove_dir_all(&dir);
                Err(LoadError::new(e.kind, format!("{}: {e}", fmu.display())))
            }
        }
    }

    /// Load an already extracted FMU (the directory is left in place).
    pub fn load_dir(dir: &Path) -> Result<Fmu, LoadError> {
        let description = ModelDescription::read(dir)
            .map_err(|e| LoadError::new(LoadErrorKind::Description, e))?;
        let id = description
            .co_simulation_id()
            .map_err(|e| LoadError::new(LoadErrorKind::ModelExchangeOnly, e))?
            .to_string();
        let Some(platform) = Platform::native() else {
            return Err(LoadError::new(
                LoadErrorKind::NoBinary,
                format!(
                    "{}: this host ({} {}) is not one of modelfree's platforms ({})",
                    dir.display(),
                    std::env::consts::OS,
                    std::env::consts::ARCH,
                    Platform::ALL.map(Platform::folder).join(", ")
                ),
            ));
        };
        let so = dir.join(platform.library_path(&id));
        let platform = platform.folder();
        if !so.is_file() {
            let mut present: Vec<String> = std::fs::read_dir(dir.join("binaries"))
                .map(|d| {
                    d.filter_map(|e| e.ok())
                        .map(|e| e.file_name().to_string_lossy().into_owned())
                        .collect()
                })
                .unwrap_or_default();
            present.sort();
            return Err(LoadError::new(
                LoadErrorKind::NoBinary,
                format!(
                    "no binary for this platform: binaries/{platform}/ has no {id} library (the FMU carries: {})",
                    if present.is_empty() { "none".to_string() } else { present.join(", ") }
                ),
            ));
        }
        // SAFETY: loading a library runs its initialisers; an FMU's binary is code the user
        // chose to run, and FMI forbids initialisers with side effects on the host.
        let lib = unsafe { Library::new(&so) }.map_err(|e| {
            LoadError::new(LoadErrorKind::Library, library_error(&so, &e.to_string()))
        })?;
        // SAFETY: an FMI 2.0 co-simulation library exports the standard's signatures; the table
        // lives in `Fmu` beside the library.
        let fns = unsafe { Fns::from_library_lenient(&lib) };
        let required = [
            ("fmi2Instantiate", fns.instantiate.is_some()),
            ("fmi2FreeInstance", fns.free_instance.is_some()),
            ("fmi2SetupExperiment", fns.setup_experiment.is_some()),
            (
                "fmi2EnterInitializationMode",
                fns.enter_initialization_mode.is_some(),
            ),
            (
                "fmi2ExitInitializationMode",
                fns.exit_initialization_mode.is_some(),
            ),
            ("fmi2Terminate", fns.terminate.is_some()),
            ("fmi2SetReal", fns.set_real.is_some()),
            ("fmi2GetReal", fns.get_real.is_some()),
            ("fmi2DoStep", fns.do_step.is_some()),
        ];
        if let Some((name, _)) = required.iter().find(|(_, present)| !present) {
            return Err(LoadError::new(
                LoadErrorKind::Library,
                format!("{}: does not export {name}", so.display()),
            ));
        }
        Ok(Fmu {
            dir: dir.to_path_buf(),
            model_identifier: id,
            guid: description.guid.clone(),
            description,
            fns,
            _lib: lib,
            remove_dir: false,
        })
    }

    /// Value reference of a variable, or an error naming it.
    pub fn try_vr(&self, name: &str) -> Result<u32, String> {
        self.description
            .variable(name)
            .map(|v| v.value_reference)
            .ok_or_else(|| format!("{}: no variable {name}", self.model_identifier))
    }

    /// Value reference of a variable (panics if there is none: for benchmarks and tests).
    pub fn vr(&self, name: &str) -> u32 {
        self.try_vr(name).unwrap_or_else(|e| panic!("{e}"))
    }

    /// Value references of several variables.
    pub fn vrs<S: AsRef<str>>(&self, names: &[S]) -> Vec<u32> {
        names.iter().map(|n| self.vr(n.as_ref())).collect()
    }

    /// Instantiate (co-simulation, logging off), set up at t = 0 (no stop time), set `start`
    /// values (Real, or Integer when the variable is one) in initialization mode, and exit it.
    pub fn instance(&self, name: &str, start: &[(&str, f64)]) -> Result<Instance<'_>, String> {
        let inst = Instance::instantiate(self, name)?;
        let f = &self.fns;
        // SAFETY (this block's calls): a live instance of this library.
        inst.check("fmi2SetupExperiment", unsafe {
            call!(f.setup_experiment)(inst.c, 0, 0.0, 0.0, 0, 0.0)
        })?;
        inst.check("fmi2EnterInitializationMode", unsafe {
            call!(f.enter_initialization_mode)(inst.c)
        })?;
        for (n, v) in start {
            let var = self
                .description
                .variable(n)
                .ok_or_else(|| format!("{}: no variable {n}", self.model_identifier))?;
            let vr = var.value_reference;
            let st = if var.scalar_type == ScalarType::Integer {
                let x = *v as i32;
                // SAFETY: one value reference, one value.
                unsafe { call!(f.set_integer)(inst.c, &vr, 1, &x) }
            } else {
                // SAFETY: one value reference, one value.
                unsafe { call!(f.set_real)(inst.c, &vr, 1, v) }
            };
            inst.check(n, st)?;
        }
        inst.check("fmi2ExitInitializationMode", unsafe {
            call!(f.exit_initialization_mode)(inst.c)
        })?;
        Ok(inst)
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        if self.remove_dir {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// One instance of an [`Fmu`], terminated and freed on drop.
pub struct Instance<'a> {
    fmu: &'a Fmu,
    /// The component (valid until drop).
    pub c: sys::fmi2Component,
    /// The messages the instance logged.
    pub log: Box<Recorder>,
    _name: CString,
    _guid: CString,
    _uri: CString,
    _callbacks: Box<sys::fmi2CallbackFunctions>,
    /// The state of [`Instance::save_state`] (null until then).
    saved: sys::fmi2FMUstate,
}

impl<'a> Instance<'a> {
    /// fmi2Instantiate (co-simulation, visible = false, logging off) with a recording logger;
    /// NULL is an error carrying what the FMU logged. The instance is in the instantiated
    /// state: the caller sets it up ([`Instance::setup_experiment`], ...).
    pub fn instantiate(fmu: &'a Fmu, name: &str) -> Result<Instance<'a>, String> {
        let name = CString::new(name).map_err(|e| e.to_string())?;
        let guid = CString::new(fmu.guid.as_str()).map_err(|e| e.to_string())?;
        let uri = CString::new(file_uri(&fmu.dir.join("resources"))).map_err(|e| e.to_string())?;
        let log = Box::new(Recorder::new());
        let callbacks = Box::new(log.callbacks());
        // SAFETY: NUL-terminated strings and a callback struct (and the recorder it points to)
        // that outlive the instance.
        let c = unsafe {
            call!(fmu.fns.instantiate)(
                name.as_ptr(),
                sys::fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                uri.as_ptr(),
                &*callbacks,
                0,
                0,
            )
        };
        if c.is_null() {
            let why: Vec<String> = log.all().into_iter().map(|r| r.message).collect();
            return Err(format!(
                "{}: fmi2Instantiate returned NULL{}",
                fmu.model_identifier,
                if why.is_empty() {
                    String::new()
                } else {
                    format!(": {}", why.join("; "))
                }
            ));
        }
        Ok(Instance {
            fmu,
            c,
            log,
            _name: name,
            _guid: guid,
            _uri: uri,
            _callbacks: callbacks,
            saved: std::ptr::null_mut(),
        })
    }

    fn check(&self, what: &str, status: sys::fmi2Status) -> Result<(), String> {
        if status == OK {
            Ok(())
        } else {
            Err(format!(
                "{}: {what} returned status {status}",
                self.fmu.model_identifier
            ))
        }
    }

    /// The FMU this is an instance of.
    pub fn fmu(&self) -> &'a Fmu {
        self.fmu
    }

    /// fmi2SetupExperiment: no tolerance, `start_time`, and `stop_time` if given.
    pub fn setup_experiment(&mut self, start_time: f64, stop_time: Option<f64>) -> sys::fmi2Status {
        // SAFETY: live instance.
        unsafe {
            call!(self.fmu.fns.setup_experiment)(
                self.c,
                0,
                0.0,
                start_time,
                i32::from(stop_time.is_some()),
                stop_time.unwrap_or(0.0),
            )
        }
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> sys::fmi2Status {
        // SAFETY: live instance.
        unsafe { call!(self.fmu.fns.enter_initialization_mode)(self.c) }
    }

    /// fmi2ExitInitializationMode.
    pub fn exit_initialization_mode(&mut self) -> sys::fmi2Status {
        // SAFETY: live instance.
        unsafe { call!(self.fmu.fns.exit_initialization_mode)(self.c) }
    }

    /// fmi2SetInteger (panics if the FMU does not export it; [`Fmu::load`] checks only the
    /// Real functions).
    #[inline]
    pub fn set_integer(&mut self, vr: &[u32], v: &[i32]) -> sys::fmi2Status {
        debug_assert_eq!(vr.len(), v.len());
        // SAFETY: live instance, arrays of the stated length.
        unsafe { call!(self.fmu.fns.set_integer)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }

    /// fmi2GetInteger.
    #[inline]
    pub fn get_integer(&mut self, vr: &[u32], out: &mut [i32]) -> sys::fmi2Status {
        debug_assert_eq!(vr.len(), out.len());
        // SAFETY: live instance, arrays of the stated length.
        unsafe { call!(self.fmu.fns.get_integer)(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) }
    }

    /// fmi2SetBoolean (fmi2Boolean is a C int: 0 or 1).
    #[inline]
    pub fn set_boolean(&mut self, vr: &[u32], v: &[i32]) -> sys::fmi2Status {
        debug_assert_eq!(vr.len(), v.len());
        // SAFETY: live instance, arrays of the stated length.
        unsafe { call!(self.fmu.fns.set_boolean)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }

    /// fmi2GetBoolean.
    #[inline]
    pub fn get_boolean(&mut self, vr: &[u32], out: &mut [i32]) -> sys::fmi2Status {
        debug_assert_eq!(vr.len(), out.len());
        // SAFETY: live instance, arrays of the stated length.
        unsafe { call!(self.fmu.fns.get_boolean)(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) }
    }

    /// fmi2SetReal.
    #[inline]
    pub fn set_real(&mut self, vr: &[u32], v: &[f64]) -> sys::fmi2Status {
        debug_assert_eq!(vr.len(), v.len());
        // SAFETY: live instance, arrays of the stated length.
        unsafe { call!(self.fmu.fns.set_real)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }

    /// fmi2GetReal.
    #[inline]
    pub fn get_real(&mut self, vr: &[u32], out: &mut [f64]) -> sys::fmi2Status {
        debug_assert_eq!(vr.len(), out.len());
        // SAFETY: live instance, arrays of the stated length.
        unsafe { call!(self.fmu.fns.get_real)(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) }
    }

    /// fmi2DoStep (noSetFMUStatePriorToCurrentPoint = true).
    #[inline]
    pub fn do_step(&mut self, t: f64, h: f64) -> sys::fmi2Status {
        // SAFETY: live instance.
        unsafe { call!(self.fmu.fns.do_step)(self.c, t, h, 1) }
    }

    /// fmi2GetFMUstate into the instance's one saved state (see [`Instance::save_state`]),
    /// returning the status (fmi2OK or the failure).
    pub fn try_save_state(&mut self) -> sys::fmi2Status {
        if self.fmu.fns.get_fmu_state.is_none() {
            return crate::ERROR;
        }
        // SAFETY: live instance; `saved` is null or a state this instance returned.
        unsafe { call!(self.fmu.fns.get_fmu_state)(self.c, &mut self.saved) }
    }

    /// fmi2SetFMUstate of the state saved by [`Instance::try_save_state`] (fmi2Error if none
    /// was saved), returning the status.
    pub fn try_restore_state(&mut self) -> sys::fmi2Status {
        if self.saved.is_null() || self.fmu.fns.set_fmu_state.is_none() {
            return crate::ERROR;
        }
        // SAFETY: live instance and a state it returned, not yet freed.
        unsafe { call!(self.fmu.fns.set_fmu_state)(self.c, self.saved) }
    }

    /// fmi2GetFMUstate into the instance's one saved state (allocated by the first call,
    /// overwritten by the next ones, freed with the instance), panicking unless fmi2OK.
    pub fn save_state(&mut self) {
        // SAFETY: live instance; `saved` is null or a state this instance returned.
        let s = unsafe { call!(self.fmu.fns.get_fmu_state)(self.c, &mut self.saved) };
        assert_eq!(s, OK, "fmi2GetFMUstate returned {s}");
    }

    /// fmi2SetFMUstate of the state saved by [`Instance::save_state`], panicking unless fmi2OK.
    pub fn restore_state(&mut self) {
        assert!(!self.saved.is_null(), "no state saved");
        // SAFETY: live instance and a state it returned, not yet freed.
        let s = unsafe { call!(self.fmu.fns.set_fmu_state)(self.c, self.saved) };
        assert_eq!(s, OK, "fmi2SetFMUstate returned {s}");
    }

    /// fmi2SetReal that panics unless it returns fmi2OK.
    #[inline]
    pub fn set(&mut self, vr: &[u32], v: &[f64]) {
        let s = self.set_real(vr, v);
        assert_eq!(s, OK, "fmi2SetReal returned {s}");
    }

    /// fmi2GetReal that panics unless it returns fmi2OK.
    #[inline]
    pub fn get(&mut self, vr: &[u32], out: &mut [f64]) {
        let s = self.get_real(vr, out);
        assert_eq!(s, OK, "fmi2GetReal returned {s}");
    }

    /// fmi2DoStep that panics unless it returns fmi2OK.
    #[inline]
    pub fn step(&mut self, t: f64, h: f64) {
        let s = self.do_step(t, h);
        assert_eq!(s, OK, "fmi2DoStep({t}, {h}) returned {s}");
    }
}

impl Drop for Instance<'_> {
    fn drop(&mut self) {
        let f = &self.fmu.fns;
        if !self.saved.is_null() {
            // SAFETY: live instance and the state it returned, freed once, before the instance.
            unsafe { call!(f.free_fmu_state)(self.c, &mut self.saved) };
        }
        // SAFETY: live instance, freed exactly once.
        unsafe {
            call!(f.terminate)(self.c);
            call!(f.free_instance)(self.c);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_uris_are_percent_encoded() {
        assert_eq!(file_uri(Path::new("/tmp/a b/r")), "file:///tmp/a%20b/r");
        assert_eq!(file_uri(Path::new("/tmp/x%y")), "file:///tmp/x%25y");
    }

    #[test]
    fn an_undefined_python_symbol_names_the_cure() {
        let so = Path::new("/x/binaries/linux64/FirstOrder.so");
        let e = library_error(
            so,
            "/x/binaries/linux64/FirstOrder.so: undefined symbol: _Py_NoneStruct",
        );
        // The file named once, then the loader's words, then the cure, on one line.
        assert!(
            e.starts_with("/x/binaries/linux64/FirstOrder.so: undefined symbol: _Py_NoneStruct: the binary needs libpython"),
            "{e}"
        );
        assert!(
            e.ends_with(&format!("preloaded, {PRELOAD_LIBPYTHON} <command>")),
            "{e}"
        );
        assert!(!e.contains('\n'));
        let e = library_error(so, "undefined symbol: PyLong_FromLong");
        assert!(e.contains("LD_PRELOAD="), "{e}");
        // Other failures are reported as the loader says them, without the advice.
        for other in [
            "undefined symbol: cblas_dgemm",
            "cannot open shared object file: No such file or directory",
            "libfoo_Py.so: wrong ELF class: ELFCLASS32",
        ] {
            let e = format!("/x/binaries/linux64/FirstOrder.so: {other}");
            assert_eq!(library_error(so, &e), e);
            assert_eq!(library_error(so, other), e);
        }
    }

    /// A real binary with an undefined `_Py_NoneStruct` (what a pythonfmu export refers to),
    /// compiled here with the C compiler this crate's build uses, fails to load with the cure.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_binary_that_expects_libpython_fails_to_load_with_the_cure() {
        let d = std::env::temp_dir().join(format!("fmi-host-nopython-{}", std::process::id()));
        let bin = d
            .join("binaries")
            .join(Platform::native().unwrap().folder());
        std::fs::create_dir_all(&bin).unwrap();
        std::fs::write(
            d.join("modelDescription.xml"),
            r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{g}"><CoSimulation modelIdentifier="m"/><ModelVariables/><ModelStructure/></fmiModelDescription>"#,
        )
        .unwrap();
        let c = d.join("m.c");
        std::fs::write(
            &c,
            "extern int _Py_NoneStruct;\nint *fmi2_none(void) { return &_Py_NoneStruct; }\n",
        )
        .unwrap();
        let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
        let built = std::process::Command::new(cc)
            .args(["-shared", "-fPIC", "-o"])
            .arg(bin.join("m.so"))
            .arg(&c)
            .status()
            .expect("a C compiler (the build of this crate needs one)");
        assert!(built.success());
        let e = Fmu::load_dir(&d).err().expect("libpython is not loaded");
        assert_eq!(e.kind, LoadErrorKind::Library);
        assert!(
            e.message.contains("undefined symbol: _Py_NoneStruct"),
            "{}",
            e.message
        );
        assert!(e.message.contains(PRELOAD_LIBPYTHON), "{}", e.message);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_missing_platform_binary_is_named() {
        let d = std::env::temp_dir().join(format!("fmi-host-noplat-{}", std::process::id()));
        std::fs::create_dir_all(d.join("binaries/win64")).unwrap();
        std::fs::write(
            d.join("modelDescription.xml"),
            r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{g}"><CoSimulation modelIdentifier="m"/><ModelVariables/><ModelStructure/></fmiModelDescription>"#,
        )
        .unwrap();
        let e = Fmu::load_dir(&d)
            .err()
            .expect("no binary for this platform");
        assert_eq!(e.kind, LoadErrorKind::NoBinary);
        let e = e.to_string();
        assert!(
            e.contains(&format!(
                "binaries/{}/",
                Platform::native().unwrap().folder()
            )),
            "{e}"
        );
        assert!(e.contains("carries: win64"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
