//! One FMU instance: its data, the state machine and the calls that move it.
//!
//! Everything here is safe Rust working on slices; `ffi` turns C pointers
//! into slices and catches panics. Every public method starts by checking
//! [`STATE_TABLE`](crate::state::STATE_TABLE) for its call, and every
//! refusal logs "`<function>: <problem> (state <state>)`" with status
//! `fmi2Error` and leaves the instance exactly as it was.
//!
//! This file: the [`Instance`] type, instantiation, the shared checks and
//! the calls of the life cycle (setup, initialization, step, terminate,
//! reset). The other calls are in its sub-modules, one job each:
//! `values` (fmi2Get*/fmi2Set* and the precomputed set rules),
//! `status` (the fmi2Get*Status inquiries), `snapshot` (FMU state:
//! save, check, restore).

mod snapshot;
mod status;
mod values;

use std::ffi::CString;
use std::fmt;
use std::path::PathBuf;

use crate::fmustate;
use crate::logger::{call_name, instantiate_name, state_name, LogStatus, Logger};
use crate::model::{InstantiateContext, Model, ModelError};
use crate::state::{Call, State};
use crate::uri::resource_uri_to_path;
use model_description::FmiVersion;
use values::SetRule;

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

/// Displays the allowed states of a call in the instance's standard, for log messages.
struct Allowed(Call, FmiVersion);

impl fmt::Display for Allowed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut names: Vec<&str> = Vec::new();
        for s in self.0.allowed_states() {
            // FMI 3.0 has no asynchronous step states: theirs stand for StepMode.
            let unreachable = matches!(s, State::StepInProgress | State::StepCanceled);
            let name = state_name(self.1, *s);
            let shown = !(self.1 == FmiVersion::Fmi3 && unreachable);
            if shown && !names.contains(&name) {
                names.push(name);
            }
        }
        if names.is_empty() {
            return f.write_str("none");
        }
        f.write_str(&names.join(", "))
    }
}

/// Where the host says the FMU's resources are.
#[derive(Debug, Clone, Copy)]
pub enum ResourceLocation<'a> {
    /// FMI 2.0 `fmuResourceLocation`: a `file:` URI.
    Uri(&'a str),
    /// FMI 3.0 `resourcePath`: a native absolute path, with a trailing separator.
    Path(&'a str),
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
    /// An FMI 3.0 instance's array value references and scratch space (None for 2.0).
    pub(crate) arrays: Option<Box<crate::fmi3::Arrays>>,
}

impl<M: Model> Instance<M> {
    /// `fmi2Instantiate` / `fmi3InstantiateCoSimulation` after the FFI checks: decodes the
    /// resource location and instantiates the model. `guid` is the 2.0 GUID or the 3.0
    /// instantiation token. Errors are logged.
    pub fn new(
        instance_name: &str,
        guid: &str,
        resource_location: Option<ResourceLocation<'_>>,
        logger: Logger,
    ) -> Option<Instance<M>> {
        let function = instantiate_name(logger.fmi_version());
        let resource_dir = match resource_location {
            None => {
                logger.log_fmt(
                    LogStatus::Warning,
                    "logStatusWarning",
                    format_args!(
                        "{function}: {} is NULL; the model gets no resource directory",
                        match logger.fmi_version() {
                            FmiVersion::Fmi2 => "fmuResourceLocation",
                            FmiVersion::Fmi3 => "resourcePath",
                        }
                    ),
                );
                None
            }
            Some(location) => {
                let (parameter, dir) = match location {
                    ResourceLocation::Uri(uri) => {
                        ("fmuResourceLocation", resource_uri_to_path(uri))
                    }
                    ResourceLocation::Path(p) => ("resourcePath", native_resource_path(p)),
                };
                match dir {
                    Ok(p) => Some(p),
                    Err(e) => {
                        logger.log_fmt(
                            LogStatus::Warning,
                            "logStatusWarning",
                            format_args!(
                                "{function}: {parameter} {e}; the model gets no resource directory"
                            ),
                        );
                        None
                    }
                }
            }
        };
        let ctx = InstantiateContext {
            instance_name,
            guid,
            fmi_version: logger.fmi_version(),
            resource_dir: resource_dir.as_deref(),
            logger: &logger,
        };
        let model = match M::instantiate(&ctx) {
            Ok(m) => m,
            Err(e) => {
                logger.log_fmt(
                    LogStatus::Error,
                    "logStatusError",
                    format_args!("{function}: {}", e.message()),
                );
                return None;
            }
        };
        logger.log_fmt(
            LogStatus::Ok,
            "logCalls",
            format_args!(
                "{function}: instance '{instance_name}', {} {guid}, resource directory {}",
                match logger.fmi_version() {
                    FmiVersion::Fmi2 => "GUID",
                    FmiVersion::Fmi3 => "instantiation token",
                },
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
        let arrays = (logger.fmi_version() == FmiVersion::Fmi3)
            .then(|| Box::new(crate::fmi3::Arrays::of(model.variables())));
        Some(Instance {
            magic: INSTANCE_MAGIC,
            rules,
            arrays,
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

    /// The host's name of `call`, in the standard the instance speaks.
    pub(crate) fn name(&self, call: Call) -> &'static str {
        call_name(self.logger.fmi_version(), call)
    }

    /// Logs a refusal and returns `fmi2Error`; the instance is unchanged.
    pub(crate) fn refuse(&self, call: Call, what: fmt::Arguments<'_>) -> Status {
        self.refuse_as(self.name(call), what)
    }

    /// [`Instance::refuse`] for a function named as it is.
    pub(crate) fn refuse_as(&self, function: &str, what: fmt::Arguments<'_>) -> Status {
        self.logger.log_fmt(
            LogStatus::Error,
            "logStatusError",
            format_args!(
                "{function}: {what} (state {})",
                state_name(self.logger.fmi_version(), self.state)
            ),
        );
        Status::Error
    }

    /// The answer to a call in state Fatal: logged, `fmi2Fatal`.
    pub(crate) fn fatal_refusal(&self, function: &str) -> Status {
        self.logger.log_fmt(
            LogStatus::Fatal,
            "logStatusFatal",
            format_args!(
                "{function}: the instance is in state Fatal after an earlier fatal error; only {} is allowed",
                self.name(Call::FreeInstance)
            ),
        );
        Status::Fatal
    }

    /// The state-table check every call starts with.
    fn enter(&self, call: Call) -> Result<(), Status> {
        if call.allowed_in(self.state) {
            return Ok(());
        }
        if self.state == State::Fatal {
            return Err(self.fatal_refusal(self.name(call)));
        }
        Err(self.refuse(
            call,
            format_args!(
                "illegal call sequence: allowed only in state(s) {}",
                Allowed(call, self.logger.fmi_version())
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
            format_args!("{}: {}", self.name(call), e.message()),
        );
        match e {
            ModelError::Fatal(_) => self.state = State::Fatal,
            ModelError::Error(_) if state_changing => self.state = State::Error,
            _ => {}
        }
        status
    }

    /// Called by the FFI layer after a panic in this instance.
    pub(crate) fn poison(&mut self, function: &str, message: &str) {
        self.state = State::Fatal;
        self.logger.log_fmt(
            LogStatus::Fatal,
            "logStatusFatal",
            format_args!("{function}: internal error (panic: {message}); instance is now unusable"),
        );
    }

    // ---- common functions ---------------------------------------------

    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Status {
        if let Err(s) = self.enter(Call::SetDebugLogging) {
            return s;
        }
        match self.logger.set_debug_logging(on, categories) {
            Ok(()) => {
                self.trace(format_args!(
                    "{}: loggingOn={on}, categories={categories:?}",
                    self.name(Call::SetDebugLogging)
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
            "{}: tolerance={tolerance:?}, startTime={start_time}, stopTime={stop_time:?}",
            self.name(call)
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
        self.trace(format_args!("{}", self.name(call)));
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
        self.trace(format_args!("{}", self.name(call)));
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
        self.trace(format_args!("{}", self.name(call)));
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
        self.trace(format_args!("{}", self.name(call)));
        let ctx = InstantiateContext {
            instance_name: &self.instance_name,
            guid: &self.guid,
            fmi_version: self.logger.fmi_version(),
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
            "{}: currentCommunicationPoint={t}, communicationStepSize={h}",
            self.name(call)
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

    /// State check for calls that do not touch the instance otherwise
    /// (`fmi2FreeFMUstate`, `fmi2SerializedFMUstateSize`, ...).
    pub fn check_call(&self, call: Call) -> Result<(), Status> {
        self.enter(call)
    }

    /// The time of the last successful step (`fmi2LastSuccessfulTime`, 3.0's `lastSuccessfulTime`).
    pub fn last_successful_time(&self) -> f64 {
        self.last_successful_time
    }

    /// Whether the model asked to end the simulation (`fmi2Terminated`, 3.0's
    /// `terminateSimulation`).
    pub fn terminated(&self) -> bool {
        self.terminated
    }
}

/// FMI 3.0 `resourcePath` as a directory: an absolute native path (the trailing separator the
/// standard puts is harmless to `Path`).
fn native_resource_path(p: &str) -> Result<PathBuf, String> {
    let path = PathBuf::from(p);
    if p.is_empty() || !path.is_absolute() {
        return Err(format!("'{p}' is not an absolute path"));
    }
    Ok(path)
}
