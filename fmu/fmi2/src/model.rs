//! The contract between the generic FMI 2.0 co-simulation layer and a model.
//!
//! A model implements [`Model`]; `export_fmi2!(MyModel)` in a cdylib crate then
//! emits every FMI 2.0 function. The layer owns everything FMI-specific:
//! the state machine, argument checks (null pointers, value references,
//! causality/variability permissions, NaN/inf, step sizes and times), the
//! FMU-state header and checksum, logging filters and panic containment.
//! The model only sees calls that are legal in the current state, with
//! value references that exist in its [`VariableTable`] with the right type.
//!
//! Allocation: `get_real`, `set_real` and `do_step` are on the hot path; a
//! model should not allocate there after initialisation (the layer does not,
//! as long as nothing is logged).

use std::path::Path;

pub use crate::logger::{LogStatus, Logger};
pub use model_description::FmiVersion;
pub use model_description::VariableTable;

/// What the layer hands to [`Model::instantiate`] (and [`Model::reset`]).
pub struct InstantiateContext<'a> {
    /// `instanceName` of `fmi2Instantiate` (non-empty).
    pub instance_name: &'a str,
    /// `fmuGUID` (FMI 2.0) or `instantiationToken` (FMI 3.0) passed by the host (non-empty).
    /// The model must compare it with [`InstantiateContext::expected_token`] of its description
    /// and refuse a mismatch.
    pub guid: &'a str,
    /// The standard the host instantiated through.
    pub fmi_version: FmiVersion,
    /// Decoded `file:` path of `fmuResourceLocation`, or `None` when the
    /// host passed NULL or a non-file URI (the layer has logged a warning).
    pub resource_dir: Option<&'a Path>,
    /// The instance's logger; clone it to log later (clones share the
    /// debug-logging filter set by `fmi2SetDebugLogging`).
    pub logger: &'a Logger,
}

impl InstantiateContext<'_> {
    /// What `guid` must be for a model described by `info` and `table`: the GUID of its 2.0
    /// modelDescription.xml or the instantiation token of its 3.0 one, by [`Self::fmi_version`].
    pub fn expected_token(
        &self,
        info: &model_description::ModelInfo,
        table: &VariableTable,
    ) -> Result<String, String> {
        model_description::token_for(self.fmi_version, info, table)
    }
}

/// How a model call failed; maps to the FMI status returned to the host.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ModelError {
    /// `fmi2Discard` (meaningful from `do_step`): the step was not done, the
    /// model is unchanged, the host may retry with a smaller step or stop.
    Discard(String),
    /// `fmi2Discard` and `fmi2GetBooleanStatus(fmi2Terminated)` = true: the
    /// model wants the simulation to end (e.g. it reached its end).
    Terminate(String),
    /// `fmi2Error`: the call failed; the instance goes to the Error state
    /// if the failure happened in a state-changing call (see the layer docs).
    /// For `set_*` the layer keeps the instance usable: the model must then
    /// have left the variable unchanged.
    Error(String),
    /// `fmi2Fatal`: the model is corrupted; every later call is refused.
    Fatal(String),
}

impl ModelError {
    pub fn message(&self) -> &str {
        match self {
            ModelError::Discard(m)
            | ModelError::Terminate(m)
            | ModelError::Error(m)
            | ModelError::Fatal(m) => m,
        }
    }
}

impl From<String> for ModelError {
    fn from(s: String) -> Self {
        ModelError::Error(s)
    }
}

impl From<&str> for ModelError {
    fn from(s: &str) -> Self {
        ModelError::Error(s.to_string())
    }
}

pub type ModelResult<T> = Result<T, ModelError>;

/// A co-simulation model behind the generic FMI 2.0 layer.
///
/// Value references passed to the getters/setters have been validated: they
/// exist in [`variables`](Model::variables) with the matching type, and for
/// setters the variable's causality/variability allows setting it in the
/// current state. Real values passed to `set_real` are finite unless
/// [`accepts_non_finite`](Model::accepts_non_finite) says otherwise.
pub trait Model: Sized + Send + 'static {
    /// Creates the model: reads resources (e.g. `config.toml` in
    /// `ctx.resource_dir`), checks `ctx.guid`, applies start values.
    fn instantiate(ctx: &InstantiateContext<'_>) -> ModelResult<Self>;

    /// The variable table (must stay the same for the instance's lifetime).
    fn variables(&self) -> &VariableTable;

    /// Extra log categories of the model, `(name, description)`; the layer
    /// adds its own (see [`crate::log_categories`]).
    fn log_categories() -> &'static [(&'static str, &'static str)] {
        &[]
    }

    /// `fmi2SetupExperiment`. `stop_time`/`tolerance` are `None` when the
    /// host marked them undefined.
    fn setup_experiment(
        &mut self,
        _start_time: f64,
        _stop_time: Option<f64>,
        _tolerance: Option<f64>,
    ) -> ModelResult<()> {
        Ok(())
    }

    /// `fmi2EnterInitializationMode`.
    fn enter_initialization(&mut self) -> ModelResult<()> {
        Ok(())
    }

    /// `fmi2ExitInitializationMode`: validate parameters, compute initial
    /// outputs. Parameter errors found here are `ModelError::Error`.
    fn exit_initialization(&mut self) -> ModelResult<()> {
        Ok(())
    }

    /// Current value of a Real variable. `&mut` so outputs with direct
    /// feedthrough can be evaluated lazily.
    fn get_real(&mut self, vr: u32) -> f64;

    /// Sets a Real variable. On error the variable must be left unchanged. Before each value of
    /// a batch the layer reads the variable's current value with `get_real` (to put it back if
    /// a later value of the batch is refused), so `get_real` of a settable variable must have
    /// no side effect.
    fn set_real(&mut self, vr: u32, value: f64) -> ModelResult<()>;

    /// Whether `set_real` accepts NaN/±inf for this variable (default: no;
    /// the layer refuses them with fmi2Error). A property of the variable:
    /// the layer asks once per variable, when the instance is created.
    fn accepts_non_finite(&self, _vr: u32) -> bool {
        false
    }

    /// Whether `set_real` of this variable always succeeds once the layer's checks (state,
    /// finiteness, bounds) have passed, as for plain inputs. A batch of such variables is then
    /// applied without first reading the old values to put back (default: no). A property of
    /// the variable: the layer asks once per variable, when the instance is created.
    fn set_real_cannot_fail(&self, _vr: u32) -> bool {
        false
    }

    /// Where the model keeps a Real input that it only stores (never refuses, nothing to do
    /// when it is set): an index into [`Model::input_cells`]. fmi2SetReal then writes such
    /// values itself instead of calling `set_real`, and calls [`Model::inputs_written`] when
    /// one of them changed; a batch that also holds a variable the model may refuse still
    /// goes through `set_real` for every value. Asked once per variable, when the instance is
    /// created (default: none).
    fn input_cell(&self, _vr: u32) -> Option<usize> {
        None
    }

    /// The storage the [`Model::input_cell`] indices point into.
    fn input_cells(&mut self) -> &mut [f64] {
        &mut []
    }

    /// fmi2SetReal changed at least one input cell (to another bit pattern).
    fn inputs_written(&mut self) {}

    fn get_integer(&mut self, vr: u32) -> ModelResult<i32> {
        Err(ModelError::Error(format!("no Integer variable {vr}")))
    }
    fn set_integer(&mut self, vr: u32, _value: i32) -> ModelResult<()> {
        Err(ModelError::Error(format!("no Integer variable {vr}")))
    }
    fn get_boolean(&mut self, vr: u32) -> ModelResult<bool> {
        Err(ModelError::Error(format!("no Boolean variable {vr}")))
    }
    fn set_boolean(&mut self, vr: u32, _value: bool) -> ModelResult<()> {
        Err(ModelError::Error(format!("no Boolean variable {vr}")))
    }
    /// The returned string is copied by the layer before the next call.
    fn get_string(&mut self, vr: u32) -> ModelResult<&str> {
        Err(ModelError::Error(format!("no String variable {vr}")))
    }
    fn set_string(&mut self, vr: u32, _value: &str) -> ModelResult<()> {
        Err(ModelError::Error(format!("no String variable {vr}")))
    }

    /// `fmi2DoStep` from `current_time` over `step` (> 0, finite; the layer
    /// has checked that `current_time` matches the instance's time). On
    /// `Discard`/`Terminate` the model must be unchanged.
    fn do_step(&mut self, current_time: f64, step: f64) -> ModelResult<()>;

    /// `fmi2Terminate`: end of the simulation run; getters stay usable.
    fn terminate(&mut self) -> ModelResult<()> {
        Ok(())
    }

    /// `fmi2Reset`: back to the state right after `instantiate`. The
    /// default re-instantiates with the same context.
    fn reset(&mut self, ctx: &InstantiateContext<'_>) -> ModelResult<()> {
        *self = Self::instantiate(ctx)?;
        Ok(())
    }

    /// Appends the complete model state (everything `do_step`, the getters
    /// and later calls depend on, including parameters) to `out`. The layer
    /// wraps it with a header (magic, format version, GUID hash, layer
    /// state, length, checksum); the model may add its own version byte.
    fn save_state(&self, out: &mut Vec<u8>);

    /// Restores a state written by `save_state` of the same model (the
    /// layer has checked header and checksum). Must be atomic: on error the
    /// model is left unchanged. Continuing from a restored state must be
    /// bit-identical to continuing from the saved one.
    fn restore_state(&mut self, bytes: &[u8]) -> ModelResult<()>;
}
