//! The harness's fixture for the controller FMU's C API: the function table (in-process, or
//! from a packaged FMU loaded by the project's host `fmi_host`), `resources/config.toml` and the
//! GUID. The table, the recording logger and the FMU loading are `fmi_host`'s.

use std::ffi::CString;
use std::path::{Path, PathBuf};

use fmi2_slave::model_description::VariableTable;
use fmi2_slave::{sys, FmiVersion};
use modelfree_core::controller::ControllerConfig;

pub use sys::{fmi2Component, fmi2FMUstate};

pub use fmi_host::{call, file_uri, Fns, Record, Recorder, DISCARD, ERROR, FATAL, OK, WARNING};

macro_rules! in_process_fns {
    ($($field:ident : $ty:ident = $sym:ident),* $(,)?) => {
        Fns { $($field: Some(modelfree_fmu::__fmi2_exports::$sym),)* }
    };
}

/// The functions of the `modelfree_fmu` rlib linked into this process.
pub fn in_process_fns() -> Fns {
    fmi_host::fmi2_functions!(in_process_fns)
}

// ---- fixture ---------------------------------------------------------------------------------

/// Where the functions come from.
pub enum Source {
    InProcess,
    /// A packaged FMU, loaded by the host (kept loaded for the fixture's lifetime).
    Packaged(Box<fmi_host::Fmu>),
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
            fns: in_process_fns(),
            source: Source::InProcess,
            resources_uri: CString::new(file_uri(&res)).expect("no NUL"),
            guid: CString::new(d.guid).expect("no NUL"),
            table: d.model.vars.table().clone(),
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

    /// The shared library and resources of a packaged `.fmu`, extracted by the host.
    pub fn from_fmu(fmu: &Path) -> Result<Fixture, String> {
        let loaded = fmi_host::Fmu::load(fmu)?;
        let text = std::fs::read_to_string(
            loaded
                .dir
                .join("resources")
                .join(modelfree_fmu::CONFIG_FILE),
        )
        .map_err(|e| e.to_string())?;
        let cfg = ControllerConfig::from_toml(&text).map_err(|e| e.to_string())?;
        let d = modelfree_fmu::describe(&cfg);
        Ok(Fixture {
            fns: loaded.fns,
            resources_uri: CString::new(file_uri(&loaded.dir.join("resources"))).expect("no NUL"),
            guid: CString::new(loaded.guid.as_str()).expect("no NUL"),
            dir: loaded.dir.clone(),
            source: Source::Packaged(Box::new(loaded)),
            table: d.model.vars.table().clone(),
            config: cfg,
            // The host removes what it extracted.
            cleanup: false,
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
        platform: md::Platform::Linux64,
        bytes: &bytes,
    }];
    modelfree_fmu::package_controller(out, &cfg, FmiVersion::Fmi2, &text, &binaries)
        .map_err(|e| e.to_string())
}
