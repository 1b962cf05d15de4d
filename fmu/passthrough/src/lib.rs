//! Pass-through FMI 2.0 co-simulation FMU: `u = gain * y + bias` (with the
//! defaults, `u = y`).
//!
//! It is the API-floor baseline for benchmarks (the cost of the generic FMI
//! layer with a model that does nothing) and the test subject of the layer.
//! Besides `y`, `u`, the tunable `gain` and the fixed `bias`, it has a few
//! variables that exercise every part of the layer:
//!
//! | name | type | causality / variability | purpose |
//! |------|------|-------------------------|---------|
//! | `gain_at_init` | Real | calculatedParameter / fixed | `gain` when initialization ended |
//! | `enabled` | Boolean | parameter / tunable | `u = 0` when false |
//! | `label` | String | parameter / fixed | free text |
//! | `steps` | Integer | output / discrete | number of completed steps |
//! | `discard_at_step` | Integer | parameter / fixed | test hook: step *n* (1-based) returns fmi2Discard and asks to terminate; 0 = never |
//! | `panic_at_step` | Integer | parameter / fixed | test hook: step *n* panics (the layer must turn it into fmi2Fatal); 0 = never |

use std::sync::OnceLock;

use fmi2_slave::model_description::{
    guid_for, write_documentation_html, write_model_description, Causality, Declared,
    DefaultExperiment, DocSection, Initial, ModelInfo, ScalarType, Start, Variability, Variable,
    VariableTable,
};
use fmi2_slave::{InstantiateContext, Model, ModelError, ModelResult};
use serde::{Deserialize, Serialize};

/// modelIdentifier; the shared library is `binaries/linux64/passthrough.so`.
pub const MODEL_IDENTIFIER: &str = "passthrough";

/// What a value reference stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Var {
    /// Real input `y`.
    Y,
    /// Real output `u`.
    U,
    /// Tunable `gain`.
    Gain,
    /// Fixed `bias`.
    Bias,
    /// Calculated parameter `gain_at_init`.
    GainAtInit,
    /// Boolean `enabled`.
    Enabled,
    /// String `label`.
    Label,
    /// Integer output `steps`.
    Steps,
    /// Integer test hook `discard_at_step`.
    DiscardAtStep,
    /// Integer test hook `panic_at_step`.
    PanicAtStep,
}

fn integer(name: &str, c: Causality, v: Variability) -> Variable {
    Variable::new(name, 0, ScalarType::Integer, c, v)
}

fn declare() -> Declared<Var> {
    let mut d = Declared::new();
    d.add(
        Var::Y,
        Variable::real_input("y", 0, 0.0).with_description("Input signal"),
    );
    d.add(
        Var::U,
        Variable::real_output("u", 0).with_description("Output: gain * y + bias (0 when disabled)"),
    );
    d.add(
        Var::Gain,
        Variable::real_parameter("gain", 0, Variability::Tunable, 1.0)
            .with_description("Gain applied to y"),
    );
    d.add(
        Var::Bias,
        Variable::real_parameter("bias", 0, Variability::Fixed, 0.0)
            .with_description("Offset added to gain * y"),
    );
    d.add(
        Var::GainAtInit,
        Variable::new(
            "gain_at_init",
            0,
            ScalarType::Real,
            Causality::CalculatedParameter,
            Variability::Fixed,
        )
        .with_initial(Initial::Calculated)
        .with_description("Value of gain when initialization ended"),
    );
    d.add(
        Var::Enabled,
        Variable::new(
            "enabled",
            0,
            ScalarType::Boolean,
            Causality::Parameter,
            Variability::Tunable,
        )
        .with_start(Start::Boolean(true))
        .with_description("When false, u = 0"),
    );
    d.add(
        Var::Label,
        Variable::new(
            "label",
            0,
            ScalarType::String,
            Causality::Parameter,
            Variability::Fixed,
        )
        .with_start(Start::String("passthrough".into()))
        .with_description("Free text"),
    );
    d.add(
        Var::Steps,
        integer("steps", Causality::Output, Variability::Discrete)
            .with_description("Number of completed communication steps"),
    );
    d.add(
        Var::DiscardAtStep,
        integer("discard_at_step", Causality::Parameter, Variability::Fixed)
            .with_start(Start::Integer(0))
            .with_min(0.0)
            .with_description("Test hook: this step (1-based) returns fmi2Discard and requests termination; 0 = never"),
    );
    d.add(
        Var::PanicAtStep,
        integer("panic_at_step", Causality::Parameter, Variability::Fixed)
            .with_start(Start::Integer(0))
            .with_min(0.0)
            .with_description("Test hook: this step (1-based) panics inside the model; 0 = never"),
    );
    let t = d.table_mut();
    t.declare_output_dependencies("u", &["y"])
        .expect("u depends on y");
    t.declare_output_dependencies("steps", &[])
        .expect("steps has no direct feedthrough");
    d
}

/// The variables with their bindings (built once per process).
pub fn declared() -> &'static Declared<Var> {
    static D: OnceLock<Declared<Var>> = OnceLock::new();
    D.get_or_init(declare)
}

/// The value reference of `v`.
pub fn vr(v: Var) -> u32 {
    declared().vr(v).expect("every Var is declared")
}

/// The variable table.
pub fn variables() -> &'static VariableTable {
    declared().table()
}

/// Model-level information for modelDescription.xml.
pub fn model_info() -> ModelInfo {
    let mut info = ModelInfo::new("PassThrough", MODEL_IDENTIFIER)
        .with_log_categories(&fmi2_slave::log_categories::<PassThrough>());
    info.description =
        "Pass-through u = gain * y + bias: API-floor baseline and FMI layer test subject".into();
    info.default_experiment = Some(DefaultExperiment {
        start_time: 0.0,
        stop_time: 1.0,
        step_size: 0.01,
        tolerance: None,
    });
    info
}

/// The GUID: derived from the description itself (built once per process).
pub fn guid() -> &'static str {
    static G: OnceLock<String> = OnceLock::new();
    G.get_or_init(|| guid_for(&model_info(), variables()))
}

/// The complete modelDescription.xml.
pub fn model_description_xml() -> String {
    write_model_description(&model_info(), variables(), guid())
}

/// documentation/index.html.
pub fn documentation_html() -> String {
    write_documentation_html(
        &model_info(),
        variables(),
        &[DocSection::text(
            "Behaviour",
            "u = gain * y + bias at every communication point (direct feedthrough, evaluated when read). \
             With enabled = false, u = 0.\n\n\
             discard_at_step and panic_at_step are test hooks for the FMI layer; leave them at 0.",
        )],
    )
}

/// The model state: everything a step or a setter changes, the FMU state's content (serde +
/// postcard inside the layer's versioned, checksummed blob).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct State {
    y: f64,
    gain: f64,
    bias: f64,
    gain_at_init: f64,
    enabled: bool,
    steps: i32,
    discard_at_step: i32,
    panic_at_step: i32,
    label: String,
}

/// The pass-through model.
pub struct PassThrough {
    v: State,
}

impl PassThrough {
    fn u(&self) -> f64 {
        if self.v.enabled {
            self.v.gain * self.v.y + self.v.bias
        } else {
            0.0
        }
    }
}

impl Model for PassThrough {
    fn instantiate(ctx: &InstantiateContext<'_>) -> ModelResult<Self> {
        let own = ctx.expected_token(&model_info(), variables())?;
        if ctx.guid != own {
            return Err(ModelError::Error(format!(
                "GUID mismatch: host passed {}, this binary has {own}",
                ctx.guid
            )));
        }
        Ok(PassThrough {
            v: State {
                y: 0.0,
                gain: 1.0,
                bias: 0.0,
                gain_at_init: 1.0,
                enabled: true,
                steps: 0,
                discard_at_step: 0,
                panic_at_step: 0,
                label: "passthrough".into(),
            },
        })
    }

    fn variables(&self) -> &VariableTable {
        variables()
    }

    fn exit_initialization(&mut self) -> ModelResult<()> {
        self.v.gain_at_init = self.v.gain;
        Ok(())
    }

    fn get_real(&mut self, vr: u32) -> f64 {
        match declared().binding(vr) {
            Some(Var::Y) => self.v.y,
            Some(Var::U) => self.u(),
            Some(Var::Gain) => self.v.gain,
            Some(Var::Bias) => self.v.bias,
            Some(Var::GainAtInit) => self.v.gain_at_init,
            _ => f64::NAN, // unreachable: the layer validates value references
        }
    }

    fn set_real_cannot_fail(&self, vr: u32) -> bool {
        matches!(declared().binding(vr), Some(Var::Y | Var::Gain | Var::Bias))
    }

    fn set_real(&mut self, vr: u32, value: f64) -> ModelResult<()> {
        match declared().binding(vr) {
            Some(Var::Y) => self.v.y = value,
            Some(Var::Gain) => self.v.gain = value,
            Some(Var::Bias) => self.v.bias = value,
            _ => return Err(ModelError::Error(format!("Real {vr} is not settable"))),
        }
        Ok(())
    }

    fn get_integer(&mut self, vr: u32) -> ModelResult<i32> {
        match declared().binding(vr) {
            Some(Var::Steps) => Ok(self.v.steps),
            Some(Var::DiscardAtStep) => Ok(self.v.discard_at_step),
            Some(Var::PanicAtStep) => Ok(self.v.panic_at_step),
            _ => Err(ModelError::Error(format!("no Integer {vr}"))),
        }
    }

    fn set_integer(&mut self, vr: u32, value: i32) -> ModelResult<()> {
        match declared().binding(vr) {
            Some(Var::DiscardAtStep) => self.v.discard_at_step = value,
            Some(Var::PanicAtStep) => self.v.panic_at_step = value,
            _ => return Err(ModelError::Error(format!("Integer {vr} is not settable"))),
        }
        Ok(())
    }

    fn get_boolean(&mut self, vr: u32) -> ModelResult<bool> {
        match declared().binding(vr) {
            Some(Var::Enabled) => Ok(self.v.enabled),
            _ => Err(ModelError::Error(format!("no Boolean {vr}"))),
        }
    }

    fn set_boolean(&mut self, vr: u32, value: bool) -> ModelResult<()> {
        match declared().binding(vr) {
            Some(Var::Enabled) => self.v.enabled = value,
            _ => return Err(ModelError::Error(format!("no Boolean {vr}"))),
        }
        Ok(())
    }

    fn get_string(&mut self, vr: u32) -> ModelResult<&str> {
        match declared().binding(vr) {
            Some(Var::Label) => Ok(&self.v.label),
            _ => Err(ModelError::Error(format!("no String {vr}"))),
        }
    }

    fn set_string(&mut self, vr: u32, value: &str) -> ModelResult<()> {
        match declared().binding(vr) {
            Some(Var::Label) => {
                self.v.label.clear();
                self.v.label.push_str(value);
                Ok(())
            }
            _ => Err(ModelError::Error(format!("no String {vr}"))),
        }
    }

    fn do_step(&mut self, current_time: f64, _step: f64) -> ModelResult<()> {
        let n = self.v.steps.saturating_add(1);
        if n == self.v.panic_at_step {
            panic!("panic_at_step = {n} reached (test hook)");
        }
        if n == self.v.discard_at_step {
            return Err(ModelError::Terminate(format!(
                "discard_at_step = {n} reached at t = {current_time} (test hook)"
            )));
        }
        self.v.steps = n;
        Ok(())
    }

    fn save_state(&self, out: &mut Vec<u8>) {
        *out = postcard::to_extend(&self.v, std::mem::take(out)).expect("serialising to a Vec");
    }

    fn restore_state(&mut self, b: &[u8]) -> ModelResult<()> {
        // Decoded whole before anything changes: a restore is atomic.
        let bad = |why: String| ModelError::Error(format!("pass-through state: {why}"));
        let (v, rest) = postcard::take_from_bytes(b).map_err(|e| bad(e.to_string()))?;
        if !rest.is_empty() {
            return Err(bad(format!("{} bytes after the end", rest.len())));
        }
        self.v = v;
        Ok(())
    }
}

// A library speaks one standard: the FMI 3.0 one is this crate built with `--features fmi3`.
#[cfg(not(feature = "fmi3"))]
fmi2_slave::export_fmi2!(crate::PassThrough);
#[cfg(feature = "fmi3")]
fmi2_slave::export_fmi3!(crate::PassThrough);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn description_is_stable() {
        let a = model_description_xml();
        assert_eq!(a, model_description_xml());
        assert!(a.contains(&format!("guid=\"{}\"", guid())));
        assert!(a.contains("name=\"logCalls\""));
        assert!(documentation_html().contains("<code>gain_at_init</code>"));
    }
}
