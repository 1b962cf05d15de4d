//! One instance of an [`Fmu`] of either standard, terminated and freed on drop. Its calls are
//! the FMI 2.0 ones, with 2.0 value references; on a 3.0 FMU each is made with the 3.0 function
//! that stands for it ([`crate::Fns3`]), the value references being those of the flattened
//! elements ([`crate::description::Element`], see [`crate::instance3`]).

use std::ffi::CString;

use modelfree_fmi2_sys as sys;

use crate::fmu::{file_uri, Fmu};
use crate::fns3::Fns3;
use crate::instance3::Values;
use crate::logger::Recorder;
use crate::{call, ERROR, OK};

/// One instance of an [`Fmu`], terminated and freed on drop.
pub struct Instance<'a> {
    fmu: &'a Fmu,
    /// The component (fmi2Component or fmi3Instance: both `void *`; valid until drop).
    pub c: sys::fmi2Component,
    /// The messages the instance logged.
    pub log: Box<Recorder>,
    _name: CString,
    _guid: CString,
    _resources: CString,
    _callbacks: Option<Box<sys::fmi2CallbackFunctions>>,
    /// The state of [`Instance::save_state`] (null until then).
    saved: sys::fmi2FMUstate,
    /// FMI 3.0: the start and stop time of [`Instance::setup_experiment`], which
    /// fmi3EnterInitializationMode takes.
    experiment: (f64, Option<f64>),
}

/// A 3.0 function of the table, or fmi2Error (recorded in the instance's log) when the FMU does
/// not export it.
macro_rules! fn3 {
    ($self:ident, $f:ident, $name:literal) => {
        match $self.fns3().$f {
            Some(f) => f,
            None => {
                $self.log.note(
                    ERROR,
                    format!("{} does not export {}", $self.fmu.model_identifier, $name),
                );
                return ERROR;
            }
        }
    };
}

impl<'a> Instance<'a> {
    /// Instantiates a co-simulation instance (visible = false, logging off) with a recording
    /// logger; NULL is an error carrying what the FMU logged. The instance is in the
    /// instantiated state: the caller sets it up ([`Instance::setup_experiment`], ...).
    pub fn instantiate(fmu: &'a Fmu, name: &str) -> Result<Instance<'a>, String> {
        let name = CString::new(name).map_err(|e| e.to_string())?;
        let guid = CString::new(fmu.guid.as_str()).map_err(|e| e.to_string())?;
        let log = Box::new(Recorder::new());
        let (c, resources, callbacks) = match &fmu.fns3 {
            None => {
                let uri = CString::new(file_uri(&fmu.dir.join("resources")))
                    .map_err(|e| e.to_string())?;
                let callbacks = Box::new(log.callbacks());
                // SAFETY: NUL-terminated strings and a callback struct (and the recorder it
                // points to) that outlive the instance.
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
                (c, uri, Some(callbacks))
            }
            Some(f3) => {
                // FMI 3.0 §2.3.1: the resources folder as a native path ending in a separator.
                let mut path = std::path::absolute(fmu.dir.join("resources"))
                    .map_err(|e| e.to_string())?
                    .into_os_string();
                path.push(std::path::MAIN_SEPARATOR_STR);
                let path =
                    CString::new(path.to_string_lossy().as_bytes()).map_err(|e| e.to_string())?;
                let (logger, env) = log.fmi3_logger();
                // SAFETY: NUL-terminated strings and an environment (the recorder) that
                // outlive the instance; no intermediate variables (NULL, 0).
                let c = unsafe {
                    call!(f3.instantiate_co_simulation)(
                        name.as_ptr(),
                        guid.as_ptr(),
                        path.as_ptr(),
                        false,
                        false,
                        false,
                        false,
                        std::ptr::null(),
                        0,
                        env,
                        logger,
                        None,
                    )
                };
                (c, path, None)
            }
        };
        if c.is_null() {
            let why: Vec<String> = log.all().into_iter().map(|r| r.message).collect();
            return Err(format!(
                "{}: {} returned NULL{}",
                fmu.model_identifier,
                fmu.function_name("fmi2Instantiate"),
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
            _resources: resources,
            _callbacks: callbacks,
            saved: std::ptr::null_mut(),
            experiment: (0.0, None),
        })
    }

    /// The FMU this is an instance of.
    pub fn fmu(&self) -> &'a Fmu {
        self.fmu
    }

    fn fns3(&self) -> &'a Fns3 {
        self.fmu.fns3.as_ref().expect("called on the 3.0 path only")
    }

    fn values(&self) -> Values<'_> {
        Values {
            c: self.c,
            description: &self.fmu.description,
            log: &self.log,
        }
    }

    /// fmi2SetupExperiment: no tolerance, `start_time`, and `stop_time` if given. FMI 3.0 has
    /// no such call: the times are kept for [`Instance::enter_initialization_mode`].
    pub fn setup_experiment(&mut self, start_time: f64, stop_time: Option<f64>) -> sys::fmi2Status {
        if self.fmu.fns3.is_some() {
            self.experiment = (start_time, stop_time);
            return OK;
        }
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

    /// fmi2EnterInitializationMode (fmi3EnterInitializationMode with the experiment's times).
    pub fn enter_initialization_mode(&mut self) -> sys::fmi2Status {
        if self.fmu.fns3.is_some() {
            let f = fn3!(
                self,
                enter_initialization_mode,
                "fmi3EnterInitializationMode"
            );
            let (start, stop) = self.experiment;
            // SAFETY: live instance.
            return unsafe {
                f(
                    self.c,
                    false,
                    0.0,
                    start,
                    stop.is_some(),
                    stop.unwrap_or(0.0),
                )
            };
        }
        // SAFETY: live instance.
        unsafe { call!(self.fmu.fns.enter_initialization_mode)(self.c) }
    }

    /// fmi2ExitInitializationMode.
    pub fn exit_initialization_mode(&mut self) -> sys::fmi2Status {
        if self.fmu.fns3.is_some() {
            let f = fn3!(self, exit_initialization_mode, "fmi3ExitInitializationMode");
            // SAFETY: live instance.
            return unsafe { f(self.c) };
        }
        // SAFETY: live instance.
        unsafe { call!(self.fmu.fns.exit_initialization_mode)(self.c) }
    }

    /// fmi2SetInteger (fmi3SetInt32; panics if a 2.0 FMU does not export it: [`Fmu::load`]
    /// checks only the Real functions).
    #[inline]
    pub fn set_integer(&mut self, vr: &[u32], v: &[i32]) -> sys::fmi2Status {
        debug_assert_eq!(vr.len(), v.len());
        if self.fmu.fns3.is_some() {
            let (get, set) = (
                fn3!(self, get_int32, "fmi3GetInt32"),
                fn3!(self, set_int32, "fmi3SetInt32"),
            );
            return self.values().set("Int32", get, set, vr, v);
        }
        // SAFETY: live instance, arrays of the stated length.
        unsafe { call!(self.fmu.fns.set_integer)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }

    /// fmi2GetInteger (fmi3GetInt32).
    #[inline]
    pub fn get_integer(&mut self, vr: &[u32], out: &mut [i32]) -> sys::fmi2Status {
        debug_assert_eq!(vr.len(), out.len());
        if self.fmu.fns3.is_some() {
            let get = fn3!(self, get_int32, "fmi3GetInt32");
            return self.values().get("Int32", get, vr, out);
        }
        // SAFETY: live instance, arrays of the stated length.
        unsafe { call!(self.fmu.fns.get_integer)(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) }
    }

    /// fmi2SetBoolean (fmi2Boolean is a C int: 0 or 1; fmi3SetBoolean takes C `bool`s).
    #[inline]
    pub fn set_boolean(&mut self, vr: &[u32], v: &[i32]) -> sys::fmi2Status {
        debug_assert_eq!(vr.len(), v.len());
        if self.fmu.fns3.is_some() {
            let (get, set) = (
                fn3!(self, get_boolean, "fmi3GetBoolean"),
                fn3!(self, set_boolean, "fmi3SetBoolean"),
            );
            let b: Vec<bool> = v.iter().map(|&x| x != 0).collect();
            return self.values().set("Boolean", get, set, vr, &b);
        }
        // SAFETY: live instance, arrays of the stated length.
        unsafe { call!(self.fmu.fns.set_boolean)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }

    /// fmi2GetBoolean (fmi3GetBoolean, each value as 0 or 1).
    #[inline]
    pub fn get_boolean(&mut self, vr: &[u32], out: &mut [i32]) -> sys::fmi2Status {
        debug_assert_eq!(vr.len(), out.len());
        if self.fmu.fns3.is_some() {
            let get = fn3!(self, get_boolean, "fmi3GetBoolean");
            let mut b = vec![false; out.len()];
            let s = self.values().get("Boolean", get, vr, &mut b);
            for (o, b) in out.iter_mut().zip(b) {
                *o = i32::from(b);
            }
            return s;
        }
        // SAFETY: live instance, arrays of the stated length.
        unsafe { call!(self.fmu.fns.get_boolean)(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) }
    }

    /// fmi2SetReal (fmi3SetFloat64).
    #[inline]
    pub fn set_real(&mut self, vr: &[u32], v: &[f64]) -> sys::fmi2Status {
        debug_assert_eq!(vr.len(), v.len());
        if self.fmu.fns3.is_some() {
            let (get, set) = (
                fn3!(self, get_float64, "fmi3GetFloat64"),
                fn3!(self, set_float64, "fmi3SetFloat64"),
            );
            return self.values().set("Float64", get, set, vr, v);
        }
        // SAFETY: live instance, arrays of the stated length.
        unsafe { call!(self.fmu.fns.set_real)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }

    /// fmi2GetReal (fmi3GetFloat64).
    #[inline]
    pub fn get_real(&mut self, vr: &[u32], out: &mut [f64]) -> sys::fmi2Status {
        debug_assert_eq!(vr.len(), out.len());
        if self.fmu.fns3.is_some() {
            let get = fn3!(self, get_float64, "fmi3GetFloat64");
            return self.values().get("Float64", get, vr, out);
        }
        // SAFETY: live instance, arrays of the stated length.
        unsafe { call!(self.fmu.fns.get_real)(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) }
    }

    /// fmi2DoStep (noSetFMUStatePriorToCurrentPoint = true). On a 3.0 FMU, a step that asks
    /// for event handling or ends early is an error: this master neither enters event mode
    /// nor allows early return.
    #[inline]
    pub fn do_step(&mut self, t: f64, h: f64) -> sys::fmi2Status {
        if self.fmu.fns3.is_some() {
            let f = fn3!(self, do_step, "fmi3DoStep");
            let (mut event, mut terminate, mut early, mut last) = (false, false, false, t);
            // SAFETY: live instance; the four out-pointers are locals.
            let s = unsafe {
                f(
                    self.c,
                    t,
                    h,
                    true,
                    &mut event,
                    &mut terminate,
                    &mut early,
                    &mut last,
                )
            };
            if s <= crate::WARNING && early {
                self.log.note(
                    ERROR,
                    format!("fmi3DoStep returned early at t = {last} s, which was not allowed"),
                );
                return ERROR;
            }
            if s <= crate::WARNING && terminate {
                self.log.note(
                    crate::DISCARD,
                    format!("fmi3DoStep asked to terminate the simulation at t = {last} s"),
                );
                return crate::DISCARD;
            }
            return s;
        }
        // SAFETY: live instance.
        unsafe { call!(self.fmu.fns.do_step)(self.c, t, h, 1) }
    }

    /// fmi2GetFMUstate into the instance's one saved state (allocated by the first call,
    /// overwritten by the next ones, freed with the instance), returning the status (fmi2Error
    /// when the FMU does not export the call).
    pub fn try_save_state(&mut self) -> sys::fmi2Status {
        if self.fmu.fns3.is_some() {
            let f = fn3!(self, get_fmu_state, "fmi3GetFMUState");
            // SAFETY: live instance; `saved` is null or a state this instance returned.
            return unsafe { f(self.c, &mut self.saved) };
        }
        if self.fmu.fns.get_fmu_state.is_none() {
            return ERROR;
        }
        // SAFETY: live instance; `saved` is null or a state this instance returned.
        unsafe { call!(self.fmu.fns.get_fmu_state)(self.c, &mut self.saved) }
    }

    /// fmi2SetFMUstate of the state saved by [`Instance::try_save_state`] (fmi2Error if none
    /// was saved), returning the status.
    pub fn try_restore_state(&mut self) -> sys::fmi2Status {
        if self.saved.is_null() {
            return ERROR;
        }
        if self.fmu.fns3.is_some() {
            let f = fn3!(self, set_fmu_state, "fmi3SetFMUState");
            // SAFETY: live instance and a state it returned, not yet freed.
            return unsafe { f(self.c, self.saved) };
        }
        if self.fmu.fns.set_fmu_state.is_none() {
            return ERROR;
        }
        // SAFETY: live instance and a state it returned, not yet freed.
        unsafe { call!(self.fmu.fns.set_fmu_state)(self.c, self.saved) }
    }

    /// [`Instance::try_save_state`], panicking unless fmi2OK.
    pub fn save_state(&mut self) {
        let s = self.try_save_state();
        assert_eq!(s, OK, "fmi2GetFMUstate returned {s}");
    }

    /// [`Instance::try_restore_state`], panicking unless fmi2OK.
    pub fn restore_state(&mut self) {
        assert!(!self.saved.is_null(), "no state saved");
        let s = self.try_restore_state();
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
        if let Some(f3) = &self.fmu.fns3 {
            // SAFETY: live instance; the state it returned and the instance are each freed
            // once, the state first.
            unsafe {
                if let (false, Some(free)) = (self.saved.is_null(), f3.free_fmu_state) {
                    free(self.c, &mut self.saved);
                }
                call!(f3.terminate)(self.c);
                call!(f3.free_instance)(self.c);
            }
            return;
        }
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
