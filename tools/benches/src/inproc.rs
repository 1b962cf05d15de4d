//! The controller FMU in-process: the `modelfree_fmu` crate linked as an rlib and its exported
//! `fmi2*` functions called directly (`modelfree_fmu::__fmi2_exports`), so that a counting
//! global allocator in the test or binary sees every allocation the FMU makes.

use std::ffi::{c_char, CString};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use fmi2_slave::sys;
use modelfree_core::controller::ControllerConfig;
use modelfree_fmu::__fmi2_exports as fmi;
use modelfree_fmu::variables::{
    Binding::{Setpoint, U, Y},
    Named,
};

/// A resources/ directory holding config.toml for one configuration (removed on drop), and
/// what fmi2Instantiate needs for it.
pub struct Resources {
    dir: PathBuf,
    /// `file:///.../resources`.
    pub uri: CString,
    /// The GUID the FMU derives from the configuration.
    pub guid: CString,
}

static MADE: AtomicUsize = AtomicUsize::new(0);

impl Resources {
    /// Write `cfg` as resources/config.toml under a fresh temporary directory.
    pub fn new(cfg: &ControllerConfig) -> Resources {
        let n = MADE.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!(
            "modelfree-bench-inproc-{}-{n}-{}",
            std::process::id(),
            cfg.name
        ));
        let res = dir.join("resources");
        std::fs::create_dir_all(&res).expect("create resources/");
        std::fs::write(
            res.join(modelfree_fmu::CONFIG_FILE),
            crate::setup::config_text(cfg),
        )
        .expect("write config.toml");
        let guid = modelfree_fmu::describe(cfg).guid;
        Resources {
            uri: CString::new(fmi_host::file_uri(&res)).expect("no NUL"),
            guid: CString::new(guid).expect("no NUL"),
            dir,
        }
    }
}

impl Drop for Resources {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// The host's callbacks: the host's C logger with no sink (messages are dropped unformatted).
pub fn callbacks() -> sys::fmi2CallbackFunctions {
    fmi_host::logger::silent_callbacks()
}

/// One in-process controller instance (freed on drop).
pub struct Controller {
    c: sys::fmi2Component,
    _name: CString,
    _callbacks: Box<sys::fmi2CallbackFunctions>,
}

impl Controller {
    /// fmi2Instantiate only (no setup or initialisation).
    pub fn instantiate(res: &Resources, name: &str) -> Controller {
        let name = CString::new(name).expect("no NUL");
        let callbacks = Box::new(callbacks());
        // SAFETY: NUL-terminated strings and a callback struct that outlive the instance.
        let c = unsafe {
            fmi::fmi2Instantiate(
                name.as_ptr(),
                sys::fmi2Type_fmi2CoSimulation,
                res.guid.as_ptr(),
                res.uri.as_ptr() as *const c_char,
                &*callbacks,
                0,
                0,
            )
        };
        assert!(!c.is_null(), "fmi2Instantiate returned NULL");
        Controller {
            c,
            _name: name,
            _callbacks: callbacks,
        }
    }

    /// fmi2SetupExperiment(t = 0), enter and exit initialization mode.
    pub fn initialise(&mut self) {
        // SAFETY: live instance.
        unsafe {
            assert_eq!(fmi::fmi2SetupExperiment(self.c, 0, 0.0, 0.0, 0, 0.0), 0);
            assert_eq!(fmi::fmi2EnterInitializationMode(self.c), 0);
            assert_eq!(fmi::fmi2ExitInitializationMode(self.c), 0);
        }
    }

    /// fmi2SetReal; returns the status.
    #[inline]
    pub fn set_real(&mut self, vr: &[u32], v: &[f64]) -> u32 {
        // SAFETY: live instance, arrays of the stated length.
        unsafe { fmi::fmi2SetReal(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }

    /// fmi2GetReal; returns the status.
    #[inline]
    pub fn get_real(&mut self, vr: &[u32], out: &mut [f64]) -> u32 {
        // SAFETY: live instance, arrays of the stated length.
        unsafe { fmi::fmi2GetReal(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) }
    }

    /// fmi2SetInteger; returns the status.
    pub fn set_integer(&mut self, vr: &[u32], v: &[i32]) -> u32 {
        // SAFETY: live instance, arrays of the stated length.
        unsafe { fmi::fmi2SetInteger(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }

    /// fmi2GetInteger; returns the status.
    pub fn get_integer(&mut self, vr: &[u32], out: &mut [i32]) -> u32 {
        // SAFETY: live instance, arrays of the stated length.
        unsafe { fmi::fmi2GetInteger(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) }
    }

    /// fmi2DoStep; returns the status.
    #[inline]
    pub fn do_step(&mut self, t: f64, h: f64) -> u32 {
        // SAFETY: live instance.
        unsafe { fmi::fmi2DoStep(self.c, t, h, 1) }
    }

    /// fmi2GetFMUstate into `state` (NULL: a new state; else one of this instance's, rewritten).
    ///
    /// # Safety
    /// `*state` is NULL or a state this instance returned and that is not freed.
    pub unsafe fn get_fmu_state(&mut self, state: &mut sys::fmi2FMUstate) -> u32 {
        // SAFETY: live instance; `state` as the caller guarantees.
        unsafe { fmi::fmi2GetFMUstate(self.c, state) }
    }

    /// fmi2SetFMUstate.
    ///
    /// # Safety
    /// `state` is a state this instance returned and that is not freed.
    pub unsafe fn set_fmu_state(&mut self, state: sys::fmi2FMUstate) -> u32 {
        // SAFETY: live instance; `state` as the caller guarantees.
        unsafe { fmi::fmi2SetFMUstate(self.c, state) }
    }

    /// fmi2FreeFMUstate (sets `state` to NULL).
    ///
    /// # Safety
    /// `*state` is a state this instance returned and that is not freed yet.
    pub unsafe fn free_fmu_state(&mut self, state: &mut sys::fmi2FMUstate) -> u32 {
        // SAFETY: live instance; `state` as the caller guarantees.
        unsafe { fmi::fmi2FreeFMUstate(self.c, state) }
    }
}

impl Drop for Controller {
    fn drop(&mut self) {
        // SAFETY: live instance, freed exactly once.
        unsafe {
            fmi::fmi2Terminate(self.c);
            fmi::fmi2FreeInstance(self.c);
        }
    }
}

/// Value references of the controller's y[1], y[2], setpoint[1], setpoint[2] and u[1], u[2]
/// (from the FMU's own variable table).
pub fn cycle_vrs(cfg: &ControllerConfig) -> ([u32; 4], [u32; 2]) {
    let vr = |n: &str| value_reference(cfg, n);
    (
        [
            vr(&Y(0).name()),
            vr(&Y(1).name()),
            vr(&Setpoint(0).name()),
            vr(&Setpoint(1).name()),
        ],
        [vr(&U(0).name()), vr(&U(1).name())],
    )
}

/// The value reference of the controller's variable `name` (from the FMU's own table).
pub fn value_reference(cfg: &ControllerConfig, name: &str) -> u32 {
    modelfree_fmu::describe(cfg)
        .model
        .vars
        .table()
        .by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .value_reference
}
