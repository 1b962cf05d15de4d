//! The controller FMU: the model-free controller of `modelfree-core` behind the generic FMI 2.0
//! co-simulation layer of `modelfree-fmi2` (`fmu/fmi2`, library `fmi2_slave`).
//!
//! * [`variables`]: the variable table (what a Reference FMU keeps in `config.h`);
//! * [`description`]: the model description, GUID, settings report and documentation;
//! * `sampling`: when samples are taken and redone;
//! * `model`: the [`fmi2_slave::Model`] implementation, FMU states included ([`fmu_state`]).
//!
//! The configuration is read at instantiation from `resources/config.toml`; the GUID is derived
//! from it (through the model description it produces) and checked against the host's.
//!
//! Timing. Sampling instants are the multiples of `sample_period` from the start time (every
//! communication point when `sample_period` = 0). `u` has direct feedthrough: reading an output
//! at a sampling instant takes the sample from the inputs set so far; setting inputs again at the
//! same instant and reading again redoes that sample (the controller state is restored first), so
//! a sample is never pushed twice. `fmi2DoStep` takes the sample at its start if nobody read an
//! output (plain "step, then read" order), samples the instants strictly inside the step with the
//! inputs held, and leaves the sample at the step's end to the next read or step. Between
//! sampling instants every output holds.

use std::sync::Arc;

use fmi2_slave::{Logger, ModelError, ModelResult};
use modelfree_core::controller::{stability, Controller, Validated};

pub mod description;
pub mod fmu_state;
mod model;
mod package;
mod sampling;
mod tuning;
pub mod variables;

pub use description::{
    describe, documentation_html, model_description_xml, model_description_xml_fmi3,
    settings_report, Description,
};
/// The generic slave layer this FMU is built on (its state table, the FMI 3.0 call table).
pub use fmi2_slave as layer;
pub use package::{controller_fmu_bytes, package_controller};
use sampling::{Inputs, Sampling};
use variables::{Binding, ControllerModel};

/// Name of the configuration file in the FMU's resources/.
pub const CONFIG_FILE: &str = "config.toml";

/// The controller FMU instance: what the configuration fixes, the controller, and the FMU's
/// own [`fmu_state::Data`] (everything an FMU state holds besides the controller's parts).
pub struct ControllerFmu {
    cfg: Validated,
    config_text: Arc<str>,
    model: ControllerModel,
    r_max: Vec<f64>,
    logger: Logger,
    ctrl: Controller,
    data: fmu_state::Data,
    /// Where the sample of the current instant stands.
    sampling: Sampling,
    /// The inputs the last sample used, to tell a real change from a change undone.
    sampled_inputs: Vec<f64>,
    /// The tunables the last sample used (serialised), recorded when the first one changes
    /// after it; and room to compare them with the current ones.
    sampled_tunables: Vec<u8>,
    tunables_scratch: Vec<u8>,
    /// The outcome of the sample at the current instant, reported again on every read.
    failure: Option<String>,
    /// Structural settings changed before initialisation (window, sample_period).
    rebuild: bool,
    warned_step: bool,
    /// Room to decode an FMU state into, taken at the first fmi2SetFMUstate (an instance that
    /// is never rolled back does not carry it); later restores allocate nothing.
    decoded: Option<Box<fmu_state::Decoded>>,
    /// Room for the plan a tune experiment would follow (read as tune_duration before it starts).
    plan_scratch: modelfree_core::tune::Plan,
    /// The experiment outcome last logged: (request, status).
    tune_logged: (u32, modelfree_core::tune::Status),
    /// Per input, the time of the runaway finding last logged (NaN: none), so that each is
    /// logged once.
    runaway_logged: Vec<f64>,
}

fn err(e: impl std::fmt::Display) -> ModelError {
    ModelError::Error(e.to_string())
}

impl ControllerFmu {
    /// The instance for a validated configuration; `margins` is its stability report
    /// (computed by the caller, which decides whether to log its warnings).
    fn build(
        cfg: Validated,
        config_text: Arc<str>,
        logger: Logger,
        margins: &[stability::ChannelMargin],
    ) -> ModelResult<Self> {
        let ctrl =
            Controller::from_validated(&cfg).map_err(|e| err(format!("{CONFIG_FILE}: {e}")))?;
        let inputs = Inputs::start_values(&cfg);
        let tunables = postcard::to_allocvec(ctrl.tunables()).map_err(err)?;
        let plan_scratch = ctrl.tune_state().plan.clone();
        Ok(ControllerFmu {
            model: describe(&cfg).model,
            r_max: margins.iter().map(|r| r.r_max).collect(),
            data: fmu_state::Data {
                structure: fmu_state::Structure::of(&cfg),
                start_time: 0.0,
                time: 0.0,
                inputs: inputs.clone(),
                before: ctrl.new_undo(),
            },
            ctrl,
            sampling: Sampling::Due,
            sampled_inputs: inputs,
            tunables_scratch: Vec::with_capacity(tunables.len()),
            sampled_tunables: tunables,
            failure: None,
            rebuild: false,
            warned_step: false,
            decoded: None,
            plan_scratch,
            tune_logged: (0, modelfree_core::tune::Status::Idle),
            runaway_logged: vec![f64::NAN; cfg.m()],
            logger,
            cfg,
            config_text,
        })
    }

    fn binding(&self, vr: u32) -> Binding {
        self.model.vars.bindings()[vr as usize]
    }

    fn inputs(&self) -> Inputs<'_> {
        Inputs::new(&self.data.inputs, self.cfg.m())
    }
}

// A library speaks one standard: the FMI 3.0 one is this crate built with `--features fmi3`.
#[cfg(not(feature = "fmi3"))]
fmi2_slave::export_fmi2!(crate::ControllerFmu);
#[cfg(feature = "fmi3")]
fmi2_slave::export_fmi3!(crate::ControllerFmu);

#[cfg(test)]
mod tests;
