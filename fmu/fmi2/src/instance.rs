//! One FMU instance: the state machine, argument checks and the model.
//!
//! Everything here is safe Rust working on slices; `ffi.rs` turns C pointers
//! into slices and catches panics. Every public method starts by checking
//! [`STATE_TABLE`](crate::state::STATE_TABLE) for its call, and every
//! refusal logs "`<function>: <problem> (state <state>)`" with status
//! `fmi2Error` and leaves the instance exactly as it was.

use std::ffi::{c_char, CString};
use std::fmt;
use std::path::PathBuf;

use model_description::{Causality, ScalarType, Start, Variable};

use crate::fmustate::{self, LayerState};
use crate::logger::{LogStatus, Logger};
use crate::model::{InstantiateContext, Model, ModelError};
use crate::state::{may_set, settable_mask, Call, State};
use crate::uri::resource_uri_to_path;

/// Best-effort marker to detect a foreign or freed `fmi2Component`.
pub(crate) const INSTANCE_MAGIC: u64 = 0x4d46_5246_4d55_3249;

/// FMI status (values equal to `fmi2Status`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[repr(u32)]
pub enum Status {
    Ok = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
    Pending = 5,
}

/// `fmi2StatusKind` values.
pub mod status_kind {
    pub const DO_STEP_STATUS: u32 = 0;
    pub const PENDING_STATUS: u32 = 1;
    pub const LAST_SUCCESSFUL_TIME: u32 = 2;
    pub const TERMINATED: u32 = 3;
}

/// Relative tolerance for comparing communication points with the
/// instance's time: |a - b| <= TIME_TOL * max(1, |b|).
pub const TIME_TOL: f64 = 1e-9;

fn time_tol(t: f64) -> f64 {
    TIME_TOL * t.abs().max(1.0)
}

/// Displays the allowed states of a call, for log messages.
struct Allowed(Call);

impl fmt::Display for Allowed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let states = self.0.allowed_states();
        if states.is_empty() {
            return f.write_str("none");
        }
        for (i, s) in states.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            f.write_str(s.name())?;
        }
        Ok(())
    }
}

/// An FMU instance wrapping a model.
pub struct Instance<M: Model> {
    pub(crate) magic: u64,
    model: M,
    state: State,
    logger: Logger,
    instance_name: String,
    guid: String,
    guid_hash: u64,
    resource_dir: Option<PathBuf>,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    experiment_set_up: bool,
    terminated: bool,
    last_successful_time: f64,
    /// Storage for the strings returned by the last `fmi2GetString`.
    strings: Vec<CString>,
    /// rules[position in the variable table]: what fmi2Set* checks, precomputed.
    rules: Vec<SetRule>,
}

/// What fmi2Set* checks for one variable, derived once from the variable table ([`may_set`],
/// min/max) and the model ([`Model::accepts_non_finite`]), so that a set costs a table load
/// and a few compares. The messages of refusals still come from the table.
#[derive(Clone, Copy, Debug)]
struct SetRule {
    /// States (bits of [`State::bit`]) in which the host may set the variable.
    states: u16,
    /// Whether NaN and ±inf are refused.
    finite_only: bool,
    /// Bounds checked by the layer (parameters only; ±inf otherwise).
    min: f64,
    max: f64,
    /// The model never refuses a value that passed these checks ([`Model::set_real_cannot_fail`],
    /// or an input cell).
    infallible: bool,
    /// The model's [`Model::input_cell`] for the variable ([`SetRule::NO_CELL`]: none).
    cell: u32,
}

impl SetRule {
    const NO_CELL: u32 = u32::MAX;

    fn of<M: Model>(model: &M, v: &Variable) -> SetRule {
        let param = v.causality == Causality::Parameter;
        let real = v.scalar_type == ScalarType::Real;
        let cell = real
            .then(|| model.input_cell(v.value_reference))
            .flatten()
            .and_then(|c| u32::try_from(c).ok())
            .filter(|&c| c != Self::NO_CELL);
        SetRule {
            cell: cell.unwrap_or(Self::NO_CELL),
            states: settable_mask(v),
            finite_only: !(v.scalar_type == ScalarType::Real
                && model.accepts_non_finite(v.value_reference)),
            min: v.min.filter(|_| param).unwrap_or(f64::NEG_INFINITY),
            max: v.max.filter(|_| param).unwrap_or(f64::INFINITY),
            infallible: cell.is_some() || (real && model.set_real_cannot_fail(v.value_reference)),
        }
    }
}

impl<M: Model> Instance<M> {
    /// `fmi2Instantiate` after the FFI checks: decodes the resource
    /// location and instantiates the model. Errors are logged.
    pub fn new(
        instance_name: &str,
        guid: &str,
        resource_location: Option<&str>,
        logger: Logger,
    ) -> Option<Instance<M>> {
        let resource_dir = match resource_location {
            None => {
                logger.warning(
                    "fmi2Instantiate: fmuResourceLocation is NULL; the model gets no resource directory",
                );
                None
            }
            Some(uri) => match resource_uri_to_path(uri) {
                Ok(p) => Some(p),
                Err(e) => {
                    logger.log_fmt(
                        LogStatus::Warning,
                        "logStatusWarning",
                        format_args!(
                            "fmi2Instantiate: fmuResourceLocation {e}; the model gets no resource directory"
                        ),
                    );
                    None
                }
            },
        };
        let ctx = InstantiateContext {
            instance_name,
            guid,
            resource_dir: resource_dir.as_deref(),
            logger: &logger,
        };
        let model = match M::instantiate(&ctx) {
            Ok(m) => m,
            Err(e) => {
                logger.log_fmt(
                    LogStatus::Error,
                    "logStatusError",
                    format_args!("fmi2Instantiate: {}", e.message()),
                );
                return None;
            }
        };
        logger.log_fmt(
            LogStatus::Ok,
            "logCalls",
            format_args!(
                "fmi2Instantiate: instance '{instance_name}', GUID {guid}, resource directory {}",
                resource_dir
                    .as_deref()
                    .map(|p| p.display().to_string())
                    .unwrap_or_else(|| "none".into())
            ),
        );
        let rules = model
            .variables()
            .iter()
            .map(|v| SetRule::of(&model, v))
            .collect();
        Some(Instance {
            magic: INSTANCE_MAGIC,
            rules,
            model,
            state: State::Instantiated,
            guid_hash: fmustate::fnv1a64(guid.as_bytes()),
            logger,
            instance_name: instance_name.to_string(),
            guid: guid.to_string(),
            resource_dir,
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            experiment_set_up: false,
            terminated: false,
            last_successful_time: 0.0,
            strings: Vec::new(),
        })
    }

    pub fn state(&self) -> State {
        self.state
    }
    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn logger(&self) -> &Logger {
        &self.logger
    }
    pub fn model(&self) -> &M {
        &self.model
    }
    #[cfg(test)]
    pub(crate) fn model_mut(&mut self) -> &mut M {
        &mut self.model
    }

    // ---- helpers -------------------------------------------------------

    /// Logs a refusal and returns `fmi2Error`; the instance is unchanged.
    pub(crate) fn refuse(&self, call: Call, what: fmt::Arguments<'_>) -> Status {
        self.logger.log_fmt(
            LogStatus::Error,
            "logStatusError",
            format_args!("{}: {} (state {})", call.name(), what, self.state.name()),
        );
        Status::Error
    }

    /// The state-table check every call starts with.
    fn enter(&self, call: Call) -> Result<(), Status> {
        if call.allowed_in(self.state) {
            return Ok(());
        }
        if self.state == State::Fatal {
            self.logger.log_fmt(
                LogStatus::Fatal,
                "logStatusFatal",
                format_args!(
                    "{}: the instance is in state Fatal after an earlier fatal error; only fmi2FreeInstance is allowed",
                    call.name()
                ),
            );
            return Err(Status::Fatal);
        }
        Err(self.refuse(
            call,
            format_args!(
                "illegal call sequence: allowed only in state(s) {}",
                Allowed(call)
            ),
        ))
    }

    fn trace(&self, args: fmt::Arguments<'_>) {
        self.logger.log_fmt(LogStatus::Ok, "logCalls", args);
    }

    /// Maps a model failure to a status, logs it, and moves the state
    /// machine when the call changes state (`state_changing`).
    fn model_failed(&mut self, call: Call, e: ModelError, state_changing: bool) -> Status {
        let (status, log_status, cat) = match &e {
            ModelError::Discard(_) | ModelError::Terminate(_) => {
                (Status::Discard, LogStatus::Discard, "logStatusDiscard")
            }
            ModelError::Error(_) => (Status::Error, LogStatus::Error, "logStatusError"),
            ModelError::Fatal(_) => (Status::Fatal, LogStatus::Fatal, "logStatusFatal"),
        };
        self.logger.log_fmt(
            log_status,
            cat,
            format_args!("{}: {}", call.name(), e.message()),
        );
        match e {
            ModelError::Fatal(_) => self.state = State::Fatal,
            ModelError::Error(_) if state_changing => self.state = State::Error,
            _ => {}
        }
        status
    }

    /// Called by the FFI layer after a panic in this instance.
    pub(crate) fn poison(&mut self, call: Call, message: &str) {
        self.state = State::Fatal;
        self.logger.log_fmt(
            LogStatus::Fatal,
            "logStatusFatal",
            format_args!(
                "{}: internal error (panic: {message}); instance is now unusable",
                call.name()
            ),
        );
    }

    fn variable(&self, t: ScalarType, vr: u32) -> Option<&Variable> {
        self.model.variables().by_vr(t, vr)
    }

    fn check_set(&self, call: Call, t: ScalarType, vr: u32) -> Result<&Variable, Status> {
        let Some(v) = self.variable(t, vr) else {
            return Err(self.refuse(
                call,
                format_args!("unknown {} value reference {vr}", t.xml_name()),
            ));
        };
        if !may_set(v, self.state) {
            return Err(self.refuse(
                call,
                format_args!(
                    "variable '{}' (vr {vr}, causality {}, variability {}, initial {}) cannot be set in this state",
                    v.name,
                    v.causality.xml_name(),
                    v.variability.xml_name(),
                    v.effective_initial().map(|i| i.xml_name()).unwrap_or("none"),
                ),
            ));
        }
        Ok(v)
    }

    fn check_bounds(&self, call: Call, v: &Variable, x: f64) -> Result<(), Status> {
        // Parameters are checked against min/max here; inputs are the
        // model's business (a plant may legitimately see out-of-range data).
        if v.causality != Causality::Parameter {
            return Ok(());
        }
        if v.min.is_some_and(|lo| x < lo) || v.max.is_some_and(|hi| x > hi) {
            return Err(self.refuse(
                call,
                format_args!(
                    "value {x} of parameter '{}' is outside [{}, {}]",
                    v.name,
                    v.min.unwrap_or(f64::NEG_INFINITY),
                    v.max.unwrap_or(f64::INFINITY)
                ),
            ));
        }
        Ok(())
    }

    fn layer_state(&self) -> LayerState {
        LayerState {
            state: self.state,
            terminated: self.terminated,
            stop_time: self.stop_time,
            experiment_set_up: self.experiment_set_up,
            time: self.time,
            start_time: self.start_time,
            last_successful_time: self.last_successful_time,
        }
    }

    // ---- common functions ---------------------------------------------

    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Status {
        if let Err(s) = self.enter(Call::SetDebugLogging) {
            return s;
        }
        match self.logger.set_debug_logging(on, categories) {
            Ok(()) => {
                self.trace(format_args!(
                    "fmi2SetDebugLogging: loggingOn={on}, categories={categories:?}"
                ));
                Status::Ok
            }
            Err(e) => self.refuse(
                Call::SetDebugLogging,
                format_args!("unknown log category '{}'; nothing changed", e.0),
            ),
        }
    }

    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Status {
        let call = Call::SetupExperiment;
        if let Err(s) = self.enter(call) {
            return s;
        }
        if !start_time.is_finite() {
            return self.refuse(call, format_args!("startTime = {start_time} is not finite"));
        }
        if let Some(stop) = stop_time {
            if !stop.is_finite() || stop < start_time {
                return self.refuse(
                    call,
                    format_args!(
                        "stopTime = {stop} must be finite and >= startTime = {start_time}"
                    ),
                );
            }
        }
        if let Some(tol) = tolerance {
            if !(tol.is_finite() && tol > 0.0) {
                return self.refuse(
                    call,
                    format_args!("tolerance = {tol} must be finite and > 0"),
                );
            }
        }
        self.trace(format_args!(
            "fmi2SetupExperiment: tolerance={tolerance:?}, startTime={start_time}, stopTime={stop_time:?}"
        ));
        if let Err(e) = self
            .model
            .setup_experiment(start_time, stop_time, tolerance)
        {
            return self.model_failed(call, e, true);
        }
        self.start_time = start_time;
        self.time = start_time;
        self.last_successful_time = start_time;
        self.stop_time = stop_time;
        self.experiment_set_up = true;
        Status::Ok
    }

    pub fn enter_initialization_mode(&mut self) -> Status {
        let call = Call::EnterInitializationMode;
        if let Err(s) = self.enter(call) {
            return s;
        }
        self.trace(format_args!("fmi2EnterInitializationMode"));
        if !self.experiment_set_up {
            // FMI requires fmi2SetupExperiment first; hosts that skip it get
            // start time 0 and no stop time, as if they had called it so.
            self.logger.warning(
                "fmi2EnterInitializationMode: fmi2SetupExperiment was not called; using startTime = 0",
            );
            if let Err(e) = self.model.setup_experiment(0.0, None, None) {
                return self.model_failed(call, e, true);
            }
            self.experiment_set_up = true;
        }
        if let Err(e) = self.model.enter_initialization() {
            return self.model_failed(call, e, true);
        }
        self.time = self.start_time;
        self.state = State::InitializationMode;
        Status::Ok
    }

    pub fn exit_initialization_mode(&mut self) -> Status {
        let call = Call::ExitInitializationMode;
        if let Err(s) = self.enter(call) {
            return s;
        }
        self.trace(format_args!("fmi2ExitInitializationMode"));
        if let Err(e) = self.model.exit_initialization() {
            return self.model_failed(call, e, true);
        }
        self.last_successful_time = self.time;
        self.state = State::StepComplete;
        Status::Ok
    }

    pub fn terminate(&mut self) -> Status {
        let call = Call::Terminate;
        if let Err(s) = self.enter(call) {
            return s;
        }
        self.trace(format_args!("fmi2Terminate"));
        if let Err(e) = self.model.terminate() {
            return self.model_failed(call, e, true);
        }
        self.state = State::Terminated;
        Status::Ok
    }

    pub fn reset(&mut self) -> Status {
        let call = Call::Reset;
        if let Err(s) = self.enter(call) {
            return s;
        }
        self.trace(format_args!("fmi2Reset"));
        let ctx = InstantiateContext {
            instance_name: &self.instance_name,
            guid: &self.guid,
            resource_dir: self.resource_dir.as_deref(),
            logger: &self.logger,
        };
        if let Err(e) = self.model.reset(&ctx) {
            return self.model_failed(call, e, true);
        }
        self.state = State::Instantiated;
        self.time = 0.0;
        self.start_time = 0.0;
        self.stop_time = None;
        self.experiment_set_up = false;
        self.terminated = false;
        self.last_successful_time = 0.0;
        self.strings.clear();
        Status::Ok
    }

    // ---- getters and setters ------------------------------------------

    /// `fmi2GetReal`; `vrs.len() == out.len()` (guaranteed by the FFI).
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Status {
        let call = Call::GetReal;
        if let Err(s) = self.enter(call) {
            return s;
        }
        for (i, &vr) in vrs.iter().enumerate() {
            if self.variable(ScalarType::Real, vr).is_none() {
                return self.refuse(call, format_args!("unknown Real value reference {vr}"));
            }
            out[i] = self.model.get_real(vr);
        }
        Status::Ok
    }

    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Status {
        let call = Call::SetReal;
        if let Err(s) = self.enter(call) {
            return s;
        }
        // Validate everything first so that a refused call changes nothing. The precomputed
        // rule decides; a refusal takes the slow path for its message.
        let mut infallible = true;
        for (&vr, &x) in vrs.iter().zip(values) {
            let rule = self
                .model
                .variables()
                .position_by_vr(ScalarType::Real, vr)
                .map(|p| self.rules[p]);
            let ok = rule.is_some_and(|r| {
                r.states & self.state.bit() != 0
                    && (x.is_finite() || !r.finite_only)
                    && !(x < r.min || x > r.max)
            });
            if ok {
                infallible &= rule.is_some_and(|r| r.infallible);
                continue;
            }
            infallible = false;
            let v = match self.check_set(call, ScalarType::Real, vr) {
                Ok(v) => v,
                Err(s) => return s,
            };
            if !x.is_finite() && !self.model.accepts_non_finite(vr) {
                return self.refuse(
                    call,
                    format_args!("value {x} for '{}' (vr {vr}) is not finite", v.name),
                );
            }
            if let Err(s) = self.check_bounds(call, v, x) {
                return s;
            }
        }
        if infallible {
            // Plain inputs: nothing to put back (a refusal here breaks the model's promise).
            // Input cells are written here, the model told once.
            let mut written = false;
            for (&vr, &x) in vrs.iter().zip(values) {
                let cell = (self.model.variables())
                    .position_by_vr(ScalarType::Real, vr)
                    .map_or(SetRule::NO_CELL, |p| self.rules[p].cell);
                if cell != SetRule::NO_CELL {
                    if let Some(c) = self.model.input_cells().get_mut(cell as usize) {
                        written |= c.to_bits() != x.to_bits();
                        *c = x;
                        continue;
                    }
                }
                if let Err(e) = self.model.set_real(vr, x) {
                    return self.model_failed(call, e, false);
                }
            }
            if written {
                self.model.inputs_written();
            }
            return Status::Ok;
        }
        // The model may still refuse a value (e.g. limits that contradict each other); then the
        // values already applied are put back, in reverse order, so that nothing changes. The
        // previous values live on the stack for ordinary batches (no allocation on this path).
        let mut small = [0.0f64; 32];
        let mut large = Vec::new();
        let old: &mut [f64] = if vrs.len() <= small.len() {
            &mut small[..vrs.len()]
        } else {
            large.resize(vrs.len(), 0.0);
            &mut large
        };
        for (i, (&vr, &x)) in vrs.iter().zip(values).enumerate() {
            old[i] = self.model.get_real(vr);
            if let Err(e) = self.model.set_real(vr, x) {
                for j in (0..i).rev() {
                    let _ = self.model.set_real(vrs[j], old[j]);
                }
                return self.model_failed(call, e, false);
            }
        }
        Status::Ok
    }

    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Status {
        let call = Call::GetInteger;
        if let Err(s) = self.enter(call) {
            return s;
        }
        for (i, &vr) in vrs.iter().enumerate() {
            if self.variable(ScalarType::Integer, vr).is_none() {
                return self.refuse(call, format_args!("unknown Integer value reference {vr}"));
            }
            match self.model.get_integer(vr) {
                Ok(x) => out[i] = x,
                Err(e) => return self.model_failed(call, e, false),
            }
        }
        Status::Ok
    }

    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Status {
        let call = Call::SetInteger;
        if let Err(s) = self.enter(call) {
            return s;
        }
        for (&vr, &x) in vrs.iter().zip(values) {
            let v = match self.check_set(call, ScalarType::Integer, vr) {
                Ok(v) => v,
                Err(s) => return s,
            };
            if let Err(s) = self.check_bounds(call, v, x as f64) {
                return s;
            }
        }
        for (&vr, &x) in vrs.iter().zip(values) {
            if let Err(e) = self.model.set_integer(vr, x) {
                return self.model_failed(call, e, false);
            }
        }
        Status::Ok
    }

    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [i32]) -> Status {
        let call = Call::GetBoolean;
        if let Err(s) = self.enter(call) {
            return s;
        }
        for (i, &vr) in vrs.iter().enumerate() {
            if self.variable(ScalarType::Boolean, vr).is_none() {
                return self.refuse(call, format_args!("unknown Boolean value reference {vr}"));
            }
            match self.model.get_boolean(vr) {
                Ok(x) => out[i] = x as i32,
                Err(e) => return self.model_failed(call, e, false),
            }
        }
        Status::Ok
    }

    /// `fmi2SetBoolean`; any non-zero value is true.
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[i32]) -> Status {
        let call = Call::SetBoolean;
        if let Err(s) = self.enter(call) {
            return s;
        }
        for &vr in vrs {
            if let Err(s) = self.check_set(call, ScalarType::Boolean, vr) {
                return s;
            }
        }
        for (&vr, &x) in vrs.iter().zip(values) {
            if let Err(e) = self.model.set_boolean(vr, x != 0) {
                return self.model_failed(call, e, false);
            }
        }
        Status::Ok
    }

    /// `fmi2GetString`: the returned pointers stay valid until the next
    /// `fmi2GetString`, `fmi2Reset` or `fmi2FreeInstance` on this instance.
    pub fn get_string(&mut self, vrs: &[u32], out: &mut [*const c_char]) -> Status {
        let call = Call::GetString;
        if let Err(s) = self.enter(call) {
            return s;
        }
        for &vr in vrs {
            if self.variable(ScalarType::String, vr).is_none() {
                return self.refuse(call, format_args!("unknown String value reference {vr}"));
            }
        }
        self.strings.clear();
        for &vr in vrs {
            match self.model.get_string(vr) {
                Ok(s) => {
                    let c = CString::new(s)
                        .unwrap_or_else(|_| CString::new(s.replace('\0', "?")).unwrap_or_default());
                    self.strings.push(c);
                }
                Err(e) => return self.model_failed(call, e, false),
            }
        }
        for (o, s) in out.iter_mut().zip(&self.strings) {
            *o = s.as_ptr();
        }
        Status::Ok
    }

    /// `fmi2SetString` with values already converted (`None`: the host
    /// passed NULL or non-UTF-8 at that position).
    pub fn set_string(&mut self, vrs: &[u32], values: &[Option<&str>]) -> Status {
        let call = Call::SetString;
        if let Err(s) = self.enter(call) {
            return s;
        }
        for (&vr, x) in vrs.iter().zip(values) {
            let v = match self.check_set(call, ScalarType::String, vr) {
                Ok(v) => v,
                Err(s) => return s,
            };
            if x.is_none() {
                return self.refuse(
                    call,
                    format_args!("value for '{}' (vr {vr}) is NULL or not UTF-8", v.name),
                );
            }
        }
        for (&vr, x) in vrs.iter().zip(values) {
            if let Err(e) = self.model.set_string(vr, x.unwrap_or("")) {
                return self.model_failed(call, e, false);
            }
        }
        Status::Ok
    }

    // ---- stepping -----------------------------------------------------

    pub fn do_step(&mut self, t: f64, h: f64, _no_set_fmu_state_prior: bool) -> Status {
        let call = Call::DoStep;
        if let Err(s) = self.enter(call) {
            return s;
        }
        if !(h.is_finite() && h > 0.0) {
            return self.refuse(
                call,
                format_args!("communicationStepSize = {h} must be finite and > 0"),
            );
        }
        if !t.is_finite() || (t - self.time).abs() > time_tol(self.time) {
            return self.refuse(
                call,
                format_args!(
                    "currentCommunicationPoint = {t} does not match the instance's time {}",
                    self.time
                ),
            );
        }
        if let Some(stop) = self.stop_time {
            if t + h > stop + time_tol(stop) {
                return self.refuse(
                    call,
                    format_args!("step to {} would pass stopTime = {stop}", t + h),
                );
            }
        }
        self.trace(format_args!(
            "fmi2DoStep: currentCommunicationPoint={t}, communicationStepSize={h}"
        ));
        match self.model.do_step(t, h) {
            Ok(()) => {
                self.time = t + h;
                self.last_successful_time = self.time;
                Status::Ok
            }
            Err(e) => {
                match e {
                    ModelError::Discard(_) => self.state = State::StepFailed,
                    ModelError::Terminate(_) => {
                        self.state = State::StepFailed;
                        self.terminated = true;
                    }
                    _ => {}
                }
                self.model_failed(call, e, true)
            }
        }
    }

    /// Calls that this layer never supports but whose state is checked:
    /// the refusal names the call and why.
    pub fn unsupported(&mut self, call: Call, why: &str) -> Status {
        if let Err(s) = self.enter(call) {
            return s;
        }
        self.refuse(call, format_args!("not supported: {why}"))
    }

    pub fn get_status(&mut self, kind: u32) -> Result<Status, Status> {
        let call = Call::GetStatus;
        self.enter(call)?;
        Err(self.status_unavailable(call, kind))
    }

    fn status_unavailable(&self, call: Call, kind: u32) -> Status {
        let what = match kind {
            status_kind::DO_STEP_STATUS | status_kind::PENDING_STATUS => {
                "is only available after fmi2DoStep returned fmi2Pending (asynchronous steps are not supported)"
            }
            status_kind::LAST_SUCCESSFUL_TIME => "is only available from fmi2GetRealStatus",
            status_kind::TERMINATED => "is only available from fmi2GetBooleanStatus",
            _ => "is not a valid fmi2StatusKind",
        };
        self.logger.log_fmt(
            LogStatus::Discard,
            "logStatusDiscard",
            format_args!("{}: status kind {kind} {what}", call.name()),
        );
        Status::Discard
    }

    pub fn get_real_status(&mut self, kind: u32) -> Result<f64, Status> {
        let call = Call::GetRealStatus;
        self.enter(call)?;
        if kind == status_kind::LAST_SUCCESSFUL_TIME {
            return Ok(self.last_successful_time);
        }
        Err(self.status_unavailable(call, kind))
    }

    pub fn get_integer_status(&mut self, kind: u32) -> Result<i32, Status> {
        let call = Call::GetIntegerStatus;
        self.enter(call)?;
        Err(self.status_unavailable(call, kind))
    }

    pub fn get_boolean_status(&mut self, kind: u32) -> Result<bool, Status> {
        let call = Call::GetBooleanStatus;
        self.enter(call)?;
        if kind == status_kind::TERMINATED {
            return Ok(self.terminated);
        }
        Err(self.status_unavailable(call, kind))
    }

    pub fn get_string_status(&mut self, kind: u32) -> Result<(), Status> {
        let call = Call::GetStringStatus;
        self.enter(call)?;
        Err(self.status_unavailable(call, kind))
    }

    // ---- FMU state ----------------------------------------------------

    /// Writes the complete instance state into `out` (for
    /// `fmi2GetFMUstate`); `call` names the calling function in logs.
    pub fn save_state(&mut self, call: Call, out: &mut Vec<u8>) -> Status {
        if let Err(s) = self.enter(call) {
            return s;
        }
        let layer = self.layer_state();
        let model = &self.model;
        fmustate::encode(out, self.guid_hash, &layer, |o| model.save_state(o));
        Status::Ok
    }

    /// Checks a blob (header, checksum, GUID hash) without applying it.
    pub fn check_blob(&self, call: Call, blob: &[u8]) -> Status {
        match fmustate::decode(blob, self.guid_hash) {
            Ok(_) => Status::Ok,
            Err(e) => self.refuse(call, format_args!("{e}")),
        }
    }

    /// `fmi2SetFMUstate`: restores layer and model state (atomically: on
    /// any refusal nothing changes).
    pub fn restore_state(&mut self, blob: &[u8]) -> Status {
        let call = Call::SetFMUstate;
        if let Err(s) = self.enter(call) {
            return s;
        }
        let (layer, payload) = match fmustate::decode(blob, self.guid_hash) {
            Ok(x) => x,
            Err(e) => return self.refuse(call, format_args!("{e}")),
        };
        if let Err(e) = self.model.restore_state(payload) {
            // The model contract makes restore atomic; keep our state too.
            return self.model_failed(call, e, false);
        }
        self.state = layer.state;
        self.terminated = layer.terminated;
        self.stop_time = layer.stop_time;
        self.experiment_set_up = layer.experiment_set_up;
        self.time = layer.time;
        self.start_time = layer.start_time;
        self.last_successful_time = layer.last_successful_time;
        self.trace(format_args!(
            "fmi2SetFMUstate: restored state {} at time {}",
            self.state.name(),
            self.time
        ));
        Status::Ok
    }

    /// State check for calls that do not touch the instance otherwise
    /// (`fmi2FreeFMUstate`, `fmi2SerializedFMUstateSize`, ...).
    pub fn check_call(&self, call: Call) -> Result<(), Status> {
        self.enter(call)
    }

    /// Start value of a variable, for models that want the table's value.
    pub fn start_value(&self, t: ScalarType, vr: u32) -> Option<&Start> {
        self.variable(t, vr).and_then(|v| v.start.as_ref())
    }
}
