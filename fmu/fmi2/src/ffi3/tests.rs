//! The FMI 3.0 entry points, called as a host calls them: a model with arrays and every type
//! this layer declares, exported with `export_fmi3!` into this test binary, and a log callback
//! that records what the FMU says.

use std::ffi::{c_char, c_void, CStr, CString};
use std::ptr::{null, null_mut};
use std::sync::Mutex;

use model_description::fmi3::Layout;
use model_description::{
    Causality, ModelInfo, ScalarType, Start, Variability, Variable, VariableTable,
};

use crate::model::{InstantiateContext, Model, ModelError, ModelResult};
use crate::sys3::*;

/// `u[i] = gain * y[i]` when `enabled`; `steps` counts steps; step `panic_at_step` panics.
struct Twin {
    table: VariableTable,
    y: [f64; 2],
    gain: f64,
    enabled: bool,
    label: String,
    steps: i32,
    panic_at_step: i32,
}

fn table() -> VariableTable {
    let mut t = VariableTable::new();
    let int = |name: &str, vr, c, v| Variable::new(name, vr, ScalarType::Integer, c, v);
    for v in [
        Variable::real_input("y[1]", 0, 0.0),
        Variable::real_input("y[2]", 1, 0.0),
        Variable::real_output("u[1]", 2),
        Variable::real_output("u[2]", 3),
        Variable::real_parameter("gain", 4, Variability::Tunable, 1.0).with_max(10.0),
        Variable::new(
            "enabled",
            0,
            ScalarType::Boolean,
            Causality::Parameter,
            Variability::Tunable,
        )
        .with_start(Start::Boolean(true)),
        Variable::new(
            "label",
            0,
            ScalarType::String,
            Causality::Parameter,
            Variability::Fixed,
        )
        .with_start(Start::String("twin".into())),
        int("steps", 0, Causality::Output, Variability::Discrete),
        int("panic_at_step", 1, Causality::Parameter, Variability::Fixed)
            .with_start(Start::Integer(0)),
    ] {
        t.add(v).expect("distinct");
    }
    t
}

fn info() -> ModelInfo {
    ModelInfo::new("twin", "twin")
}

impl Model for Twin {
    fn instantiate(ctx: &InstantiateContext<'_>) -> ModelResult<Self> {
        let table = table();
        let own = ctx.expected_token(&info(), &table)?;
        if own != ctx.guid {
            return Err(ModelError::Error(format!("token mismatch: {}", ctx.guid)));
        }
        Ok(Twin {
            table,
            y: [0.0; 2],
            gain: 1.0,
            enabled: true,
            label: "twin".into(),
            steps: 0,
            panic_at_step: 0,
        })
    }
    fn variables(&self) -> &VariableTable {
        &self.table
    }
    fn get_real(&mut self, vr: u32) -> f64 {
        match vr {
            0 | 1 => self.y[vr as usize],
            2 | 3 if self.enabled => self.gain * self.y[vr as usize - 2],
            2 | 3 => 0.0,
            _ => self.gain,
        }
    }
    fn set_real(&mut self, vr: u32, v: f64) -> ModelResult<()> {
        match vr {
            0 | 1 => self.y[vr as usize] = v,
            _ => self.gain = v,
        }
        Ok(())
    }
    fn get_integer(&mut self, vr: u32) -> ModelResult<i32> {
        Ok(if vr == 0 {
            self.steps
        } else {
            self.panic_at_step
        })
    }
    fn set_integer(&mut self, _vr: u32, v: i32) -> ModelResult<()> {
        self.panic_at_step = v;
        Ok(())
    }
    fn get_boolean(&mut self, _vr: u32) -> ModelResult<bool> {
        Ok(self.enabled)
    }
    fn set_boolean(&mut self, _vr: u32, v: bool) -> ModelResult<()> {
        self.enabled = v;
        Ok(())
    }
    fn get_string(&mut self, _vr: u32) -> ModelResult<&str> {
        Ok(&self.label)
    }
    fn set_string(&mut self, _vr: u32, v: &str) -> ModelResult<()> {
        self.label = v.to_string();
        Ok(())
    }
    fn do_step(&mut self, _t: f64, _h: f64) -> ModelResult<()> {
        self.steps += 1;
        if self.steps == self.panic_at_step {
            panic!("step {} panics as asked", self.steps);
        }
        Ok(())
    }
    fn save_state(&self, out: &mut Vec<u8>) {
        for x in [self.y[0], self.y[1], self.gain, self.steps as f64] {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    fn restore_state(&mut self, b: &[u8]) -> ModelResult<()> {
        let f = |i: usize| f64::from_le_bytes(b[8 * i..8 * i + 8].try_into().unwrap());
        self.y = [f(0), f(1)];
        self.gain = f(2);
        self.steps = f(3) as i32;
        Ok(())
    }
}

crate::export_fmi3!(Twin);
use __fmi3_exports as api;

/// What the FMU logged: (status, category, message).
type Log = Mutex<Vec<(fmi3Status, String, String)>>;

unsafe extern "C" fn record(
    env: *mut c_void,
    status: fmi3Status,
    cat: fmi3String,
    msg: fmi3String,
) {
    // SAFETY: `env` is the `Log` a test passed at instantiate; the strings are the FMU's
    // NUL-terminated messages.
    unsafe {
        let log = &*(env as *const Log);
        let s = |p| CStr::from_ptr(p).to_string_lossy().into_owned();
        log.lock().unwrap().push((status, s(cat), s(msg)));
    }
}

/// One instance and its log.
struct Host {
    log: Box<Log>,
    inst: fmi3Instance,
}

impl Host {
    fn new() -> Host {
        Self::with(token(), false, true).expect("instantiates")
    }

    fn with(token: String, event_mode: bool, callback: bool) -> Result<Host, Vec<String>> {
        let log: Box<Log> = Box::default();
        let name = CString::new("twin").unwrap();
        let token = CString::new(token).unwrap();
        // SAFETY: valid strings, a live log for `record`, no intermediate update.
        let inst = unsafe {
            api::fmi3InstantiateCoSimulation(
                name.as_ptr(),
                token.as_ptr(),
                null(),
                false,
                false,
                event_mode,
                false,
                null(),
                0,
                &*log as *const Log as *mut c_void,
                callback.then_some(record as _),
                None,
            )
        };
        if inst.is_null() {
            return Err(messages(&log));
        }
        Ok(Host { log, inst })
    }

    fn messages(&self) -> Vec<String> {
        messages(&self.log)
    }

    fn last(&self) -> String {
        self.messages().pop().unwrap_or_default()
    }

    fn ready(self) -> Host {
        // SAFETY: a live instance (here and in every call below).
        unsafe {
            assert_eq!(
                api::fmi3EnterInitializationMode(self.inst, false, 0.0, 0.0, true, 1.0),
                0
            );
            assert_eq!(api::fmi3ExitInitializationMode(self.inst), 0);
        }
        self
    }

    fn get_f64(&self, vrs: &[u32], n: usize) -> (fmi3Status, Vec<f64>) {
        let mut out = vec![-7.0; n];
        // SAFETY: arrays of the stated lengths.
        let s =
            unsafe { api::fmi3GetFloat64(self.inst, vrs.as_ptr(), vrs.len(), out.as_mut_ptr(), n) };
        (s, out)
    }

    fn set_f64(&self, vrs: &[u32], values: &[f64]) -> fmi3Status {
        // SAFETY: arrays of the stated lengths.
        unsafe {
            api::fmi3SetFloat64(
                self.inst,
                vrs.as_ptr(),
                vrs.len(),
                values.as_ptr(),
                values.len(),
            )
        }
    }

    fn step(&self, t: f64, h: f64) -> (fmi3Status, [bool; 3], f64) {
        let (mut e, mut term, mut early, mut last) = (true, true, true, -1.0);
        // SAFETY: four writable outputs.
        let s = unsafe {
            api::fmi3DoStep(
                self.inst, t, h, true, &mut e, &mut term, &mut early, &mut last,
            )
        };
        (s, [e, term, early], last)
    }
}

impl Drop for Host {
    fn drop(&mut self) {
        // SAFETY: the instance is freed once, and not used afterwards.
        unsafe { api::fmi3FreeInstance(self.inst) }
    }
}

fn messages(log: &Log) -> Vec<String> {
    log.lock()
        .unwrap()
        .iter()
        .map(|(_, _, m)| m.clone())
        .collect()
}

fn token() -> String {
    model_description::fmi3::instantiation_token_for(&info(), &table()).unwrap()
}

/// The FMI 3.0 value reference of `name` in the model's 3.0 rendering.
fn vr(name: &str) -> u32 {
    Layout::of(&table())
        .vars
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no 3.0 variable {name}"))
        .value_reference
}

#[test]
fn a_step_with_arrays() {
    let h = Host::new().ready();
    let (y, u, gain) = (vr("y"), vr("u"), vr("gain"));
    assert_eq!(h.set_f64(&[y, gain], &[1.5, -2.0, 3.0]), fmi3Status_fmi3OK);
    let (s, out) = h.get_f64(&[u, gain], 3);
    assert_eq!((s, out), (fmi3Status_fmi3OK, vec![4.5, -6.0, 3.0]));
    assert_eq!(
        h.step(0.0, 0.25),
        (fmi3Status_fmi3OK, [false, false, false], 0.25)
    );
    let mut steps = [0i32];
    // SAFETY: arrays of length 1.
    let s = unsafe { api::fmi3GetInt32(h.inst, &vr("steps"), 1, steps.as_mut_ptr(), 1) };
    assert_eq!((s, steps), (fmi3Status_fmi3OK, [1]));
}

/// `time` (value reference 0), the independent variable, reads as the instance's time wherever
/// it is in the list (fmusim reads it with the outputs), and no setter takes it.
#[test]
fn time_is_read_from_the_instance_and_never_set() {
    let h = Host::new().ready();
    let (u, gain) = (vr("u"), vr("gain"));
    assert_eq!(
        h.set_f64(&[vr("y"), gain], &[1.5, -2.0, 3.0]),
        fmi3Status_fmi3OK
    );
    assert_eq!(h.get_f64(&[0], 1), (fmi3Status_fmi3OK, vec![0.0]));
    assert_eq!(h.step(0.0, 0.25).0, fmi3Status_fmi3OK);
    assert_eq!(
        h.get_f64(&[0, u, 0, gain, 0], 6),
        (fmi3Status_fmi3OK, vec![0.25, 4.5, -6.0, 0.25, 3.0, 0.25])
    );
    assert_eq!(h.set_f64(&[gain, 0], &[5.0, 1.0]), fmi3Status_fmi3Error);
    assert!(
        h.last()
            .contains("value reference 0 is time, the independent variable"),
        "{}",
        h.last()
    );
    assert_eq!(
        h.get_f64(&[gain], 1),
        (fmi3Status_fmi3OK, vec![3.0]),
        "nothing written"
    );
}

#[test]
fn booleans_and_strings() {
    let h = Host::new().ready();
    let enabled = vr("enabled");
    let mut b = [true];
    // SAFETY: arrays of length 1; the byte 2 is a C `bool` only to a lax host, read as true.
    unsafe {
        let two = 2u8;
        assert_eq!(
            api::fmi3SetBoolean(h.inst, &enabled, 1, &two as *const u8 as *const bool, 1),
            0
        );
        assert_eq!(
            api::fmi3GetBoolean(h.inst, &enabled, 1, b.as_mut_ptr(), 1),
            0
        );
        assert!(b[0]);
        assert_eq!(api::fmi3SetBoolean(h.inst, &enabled, 1, &false, 1), 0);
        assert_eq!(
            api::fmi3GetBoolean(h.inst, &enabled, 1, b.as_mut_ptr(), 1),
            0
        );
    }
    assert!(!b[0]);
    assert_eq!(h.get_f64(&[vr("u")], 2).1, vec![0.0, 0.0], "disabled");
    let mut s: [*const c_char; 1] = [null()];
    // SAFETY: arrays of length 1.
    unsafe {
        assert_eq!(
            api::fmi3GetString(h.inst, &vr("label"), 1, s.as_mut_ptr(), 1),
            0
        );
        assert_eq!(CStr::from_ptr(s[0]).to_str().unwrap(), "twin");
    }
}

#[test]
fn bad_arrays_are_refused_and_change_nothing() {
    let h = Host::new().ready();
    let (y, gain) = (vr("y"), vr("gain"));
    assert_eq!(h.set_f64(&[y], &[1.0, 2.0]), 0);
    // An array set with the wrong length.
    assert_eq!(h.set_f64(&[y], &[5.0]), fmi3Status_fmi3Error);
    assert!(
        h.last()
            .contains("nValues = 1, but the 1 value references hold 2 values"),
        "{}",
        h.last()
    );
    assert!(h.last().starts_with("fmi3SetFloat64: "), "{}", h.last());
    // Unknown and wrongly typed value references.
    for (bad, says) in [
        (999, "unknown value reference 999"),
        (vr("steps"), "is a Int32 variable, not Float64"),
    ] {
        let (s, out) = h.get_f64(&[bad], 1);
        assert_eq!(s, fmi3Status_fmi3Error);
        assert_eq!(out, vec![-7.0], "nothing written");
        assert!(h.last().contains(says), "{}", h.last());
    }
    // NULL arrays with non-zero sizes.
    let mut out = [0.0; 2];
    // SAFETY: NULL with a non-zero size is what is tested; the FMU must not read it.
    unsafe {
        assert_eq!(
            api::fmi3GetFloat64(h.inst, null(), 1, out.as_mut_ptr(), 2),
            fmi3Status_fmi3Error
        );
        assert!(h
            .last()
            .contains("valueReferences is NULL with nValueReferences = 1"));
        assert_eq!(
            api::fmi3SetFloat64(h.inst, &y, 1, null(), 2),
            fmi3Status_fmi3Error
        );
        assert!(
            h.last().contains("values is NULL with nValues = 2"),
            "{}",
            h.last()
        );
    }
    // A parameter's bounds still hold.
    assert_eq!(h.set_f64(&[gain], &[11.0]), fmi3Status_fmi3Error);
    assert_eq!(
        h.get_f64(&[y, gain], 3).1,
        vec![1.0, 2.0, 1.0],
        "all unchanged"
    );
}

#[test]
fn wrong_states_name_the_3_0_functions_and_states() {
    let h = Host::new();
    assert_eq!(h.step(0.0, 0.1).0, fmi3Status_fmi3Error);
    assert_eq!(
        h.last(),
        "fmi3DoStep: illegal call sequence: allowed only in state(s) StepMode (state Instantiated)"
    );
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(
            api::fmi3ExitInitializationMode(h.inst),
            fmi3Status_fmi3Error
        )
    };
    assert!(
        h.last().starts_with("fmi3ExitInitializationMode: "),
        "{}",
        h.last()
    );
    let h = h.ready();
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(
            api::fmi3EnterInitializationMode(h.inst, false, 0.0, 0.0, false, 0.0),
            3
        )
    };
    assert!(
        h.last()
            .starts_with("fmi3EnterInitializationMode: illegal call sequence"),
        "{}",
        h.last()
    );
    assert!(h.last().ends_with("(state StepMode)"), "{}", h.last());
    // A fixed parameter after initialization.
    let one = 1;
    // SAFETY: arrays of length 1.
    unsafe {
        assert_eq!(
            api::fmi3SetInt32(h.inst, &vr("panic_at_step"), 1, &one, 1),
            3
        )
    };
    assert!(
        h.last().contains("cannot be set in this state"),
        "{}",
        h.last()
    );
}

#[test]
fn unsupported_functions_say_why() {
    let h = Host::new().ready();
    let mut x = [0f32];
    // SAFETY: a live instance; the refused calls touch no other argument.
    unsafe {
        assert_eq!(
            api::fmi3GetFloat32(h.inst, null(), 0, x.as_mut_ptr(), 0),
            fmi3Status_fmi3Error
        );
        assert_eq!(
            h.last(),
            "fmi3GetFloat32: not supported: this FMU declares no variable of this type (state StepMode)"
        );
        assert_eq!(api::fmi3EnterEventMode(h.inst), fmi3Status_fmi3Error);
        assert!(h.last().contains("hasEventMode = false"), "{}", h.last());
        assert_eq!(api::fmi3EnterStepMode(h.inst), fmi3Status_fmi3Error);
    }
    // Only co-simulation instances.
    let log: Box<Log> = Box::default();
    // SAFETY: valid strings and a live log.
    let me = unsafe {
        api::fmi3InstantiateModelExchange(
            c"me".as_ptr(),
            c"x".as_ptr(),
            null(),
            false,
            false,
            &*log as *const Log as *mut c_void,
            Some(record),
        )
    };
    assert!(me.is_null());
    assert!(
        messages(&log)[0].contains("co-simulation only"),
        "{:?}",
        messages(&log)
    );
}

#[test]
fn instantiation_checks_token_and_event_mode() {
    let e = Host::with("not-the-token".into(), false, true)
        .err()
        .expect("refused");
    assert!(e.iter().any(|m| m.contains("token mismatch")), "{e:?}");
    let e = Host::with(token(), true, true).err().expect("refused");
    assert!(
        e.iter().any(|m| m.contains("eventModeUsed = true")),
        "{e:?}"
    );
    // No callback: nothing is logged, and the instance works.
    let h = Host::with(token(), false, false)
        .expect("instantiates")
        .ready();
    assert_eq!(h.step(0.0, 2.0).0, fmi3Status_fmi3Error, "past stopTime");
    assert_eq!(h.step(0.0, 0.5).0, fmi3Status_fmi3OK);
    assert!(h.messages().is_empty());
}

#[test]
fn fmu_state_round_trip_and_serialization() {
    let h = Host::new().ready();
    let y = vr("y");
    assert_eq!(h.set_f64(&[y], &[1.0, 2.0]), 0);
    let mut state: fmi3FMUState = null_mut();
    let mut size = 0usize;
    // SAFETY: a live instance and handles of this library.
    unsafe {
        assert_eq!(api::fmi3GetFMUState(h.inst, &mut state), 0);
        assert_eq!(api::fmi3SerializedFMUStateSize(h.inst, state, &mut size), 0);
        let mut bytes = vec![0u8; size];
        assert_eq!(
            api::fmi3SerializeFMUState(h.inst, state, bytes.as_mut_ptr(), size),
            0
        );
        assert_eq!(h.set_f64(&[y], &[8.0, 9.0]), 0);
        let mut back: fmi3FMUState = null_mut();
        assert_eq!(
            api::fmi3DeserializeFMUState(h.inst, bytes.as_ptr(), size, &mut back),
            0
        );
        assert_eq!(api::fmi3SetFMUState(h.inst, back), 0);
        assert_eq!(h.get_f64(&[y], 2).1, vec![1.0, 2.0]);
        assert_eq!(api::fmi3FreeFMUState(h.inst, &mut back), 0);
        assert_eq!(api::fmi3FreeFMUState(h.inst, &mut state), 0);
        assert!(state.is_null() && back.is_null());
    }
}

#[test]
fn a_panic_is_fatal_and_only_free_is_allowed() {
    let h = Host::new();
    let two = 2;
    // SAFETY: a live instance, arrays of length 1.
    unsafe {
        assert_eq!(
            api::fmi3SetInt32(h.inst, &vr("panic_at_step"), 1, &two, 1),
            0
        );
    }
    let h = h.ready();
    assert_eq!(h.step(0.0, 0.1).0, fmi3Status_fmi3OK);
    assert_eq!(h.step(0.1, 0.1).0, fmi3Status_fmi3Fatal);
    assert!(
        h.last()
            .starts_with("fmi3DoStep: internal error (panic: step 2 panics"),
        "{}",
        h.last()
    );
    assert_eq!(h.get_f64(&[vr("u")], 2).0, fmi3Status_fmi3Fatal);
    assert!(
        h.last().contains("only fmi3FreeInstance is allowed"),
        "{}",
        h.last()
    );
    // SAFETY: a live instance.
    unsafe { assert_eq!(api::fmi3Reset(h.inst), fmi3Status_fmi3Fatal) };
}

#[test]
fn reset_goes_back_to_instantiated() {
    let h = Host::new().ready();
    assert_eq!(h.step(0.0, 0.5).0, 0);
    // SAFETY: a live instance.
    unsafe { assert_eq!(api::fmi3Reset(h.inst), 0) };
    let h = h.ready();
    assert_eq!(
        h.step(0.0, 0.5),
        (fmi3Status_fmi3OK, [false, false, false], 0.5)
    );
}

mod sequences;
