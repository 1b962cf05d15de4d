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
    guid_for, write_documentation_html, write_model_description, Causality, DefaultExperiment,
    DocSection, Initial, ModelInfo, ScalarType, Start, Variability, Variable, VariableTable,
};
use fmi2_slave::{InstantiateContext, Model, ModelError, ModelResult};

/// modelIdentifier; the shared library is `binaries/linux64/passthrough.so`.
pub const MODEL_IDENTIFIER: &str = "passthrough";

pub mod vr {
    // Real
    pub const Y: u32 = 0;
    pub const U: u32 = 1;
    pub const GAIN: u32 = 2;
    pub const BIAS: u32 = 3;
    pub const GAIN_AT_INIT: u32 = 4;
    // Integer
    pub const STEPS: u32 = 0;
    pub const DISCARD_AT_STEP: u32 = 1;
    pub const PANIC_AT_STEP: u32 = 2;
    // Boolean
    pub const ENABLED: u32 = 0;
    // String
    pub const LABEL: u32 = 0;
}

fn build_variables() -> VariableTable {
    let add = |t: &mut VariableTable, v: Variable| {
        t.add(v)
            .expect("static pass-through variable table is valid");
    };
    let mut t = VariableTable::new();
    add(
        &mut t,
        Variable::real_input("y", vr::Y, 0.0).with_description("Input signal"),
    );
    add(
        &mut t,
        Variable::real_output("u", vr::U)
            .with_description("Output: gain * y + bias (0 when disabled)"),
    );
    add(
        &mut t,
        Variable::real_parameter("gain", vr::GAIN, Variability::Tunable, 1.0)
            .with_description("Gain applied to y"),
    );
    add(
        &mut t,
        Variable::real_parameter("bias", vr::BIAS, Variability::Fixed, 0.0)
            .with_description("Offset added to gain * y"),
    );
    add(
        &mut t,
        Variable::new(
            "gain_at_init",
            vr::GAIN_AT_INIT,
            ScalarType::Real,
            Causality::CalculatedParameter,
            Variability::Fixed,
        )
        .with_initial(Initial::Calculated)
        .with_description("Value of gain when initialization ended"),
    );
    add(
        &mut t,
        Variable::new(
            "enabled",
            vr::ENABLED,
            ScalarType::Boolean,
            Causality::Parameter,
            Variability::Tunable,
        )
        .with_start(Start::Boolean(true))
        .with_description("When false, u = 0"),
    );
    add(
        &mut t,
        Variable::new(
            "label",
            vr::LABEL,
            ScalarType::String,
            Causality::Parameter,
            Variability::Fixed,
        )
        .with_start(Start::String("passthrough".into()))
        .with_description("Free text"),
    );
    add(
        &mut t,
        Variable::new(
            "steps",
            vr::STEPS,
            ScalarType::Integer,
            Causality::Output,
            Variability::Discrete,
        )
        .with_description("Number of completed communication steps"),
    );
    add(
        &mut t,
        Variable::new(
            "discard_at_step",
            vr::DISCARD_AT_STEP,
            ScalarType::Integer,
            Causality::Parameter,
            Variability::Fixed,
        )
        .with_start(Start::Integer(0))
        .with_min(0.0)
        .with_description("Test hook: this step (1-based) returns fmi2Discard and requests termination; 0 = never"),
    );
    add(
        &mut t,
        Variable::new(
            "panic_at_step",
            vr::PANIC_AT_STEP,
            ScalarType::Integer,
            Causality::Parameter,
            Variability::Fixed,
        )
        .with_start(Start::Integer(0))
        .with_min(0.0)
        .with_description("Test hook: this step (1-based) panics inside the model; 0 = never"),
    );
    t.declare_output_dependencies("u", &["y"])
        .expect("u depends on y");
    t.declare_output_dependencies("steps", &[])
        .expect("steps has no direct feedthrough");
    t
}

/// The variable table (built once per process).
pub fn variables() -> &'static VariableTable {
    static T: OnceLock<VariableTable> = OnceLock::new();
    T.get_or_init(build_variables)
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

/// The model state (everything the outputs depend on).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Values {
    y: f64,
    gain: f64,
    bias: f64,
    gain_at_init: f64,
    enabled: bool,
    steps: i32,
    discard_at_step: i32,
    panic_at_step: i32,
}

const STATE_VERSION: u8 = 1;
const STATE_LEN: usize = 1 + 8 * 4 + 1 + 4 * 3;

/// The pass-through model.
pub struct PassThrough {
    v: Values,
    label: String,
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
        if ctx.guid != guid() {
            return Err(ModelError::Error(format!(
                "GUID mismatch: host passed {}, this binary has {}",
                ctx.guid,
                guid()
            )));
        }
        Ok(PassThrough {
            v: Values {
                y: 0.0,
                gain: 1.0,
                bias: 0.0,
                gain_at_init: 1.0,
                enabled: true,
                steps: 0,
                discard_at_step: 0,
                panic_at_step: 0,
            },
            label: "passthrough".into(),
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
        match vr {
            vr::Y => self.v.y,
            vr::U => self.u(),
            vr::GAIN => self.v.gain,
            vr::BIAS => self.v.bias,
            vr::GAIN_AT_INIT => self.v.gain_at_init,
            _ => f64::NAN, // unreachable: the layer validates value references
        }
    }

    fn set_real_cannot_fail(&self, vr: u32) -> bool {
        matches!(vr, vr::Y | vr::GAIN | vr::BIAS)
    }

    fn set_real(&mut self, vr: u32, value: f64) -> ModelResult<()> {
        match vr {
            vr::Y => self.v.y = value,
            vr::GAIN => self.v.gain = value,
            vr::BIAS => self.v.bias = value,
            _ => return Err(ModelError::Error(format!("Real {vr} is not settable"))),
        }
        Ok(())
    }

    fn get_integer(&mut self, vr: u32) -> ModelResult<i32> {
        match vr {
            vr::STEPS => Ok(self.v.steps),
            vr::DISCARD_AT_STEP => Ok(self.v.discard_at_step),
            vr::PANIC_AT_STEP => Ok(self.v.panic_at_step),
            _ => Err(ModelError::Error(format!("no Integer {vr}"))),
        }
    }

    fn set_integer(&mut self, vr: u32, value: i32) -> ModelResult<()> {
        match vr {
            vr::DISCARD_AT_STEP => self.v.discard_at_step = value,
            vr::PANIC_AT_STEP => self.v.panic_at_step = value,
            _ => return Err(ModelError::Error(format!("Integer {vr} is not settable"))),
        }
        Ok(())
    }

    fn get_boolean(&mut self, vr: u32) -> ModelResult<bool> {
        match vr {
            vr::ENABLED => Ok(self.v.enabled),
            _ => Err(ModelError::Error(format!("no Boolean {vr}"))),
        }
    }

    fn set_boolean(&mut self, vr: u32, value: bool) -> ModelResult<()> {
        match vr {
            vr::ENABLED => self.v.enabled = value,
            _ => return Err(ModelError::Error(format!("no Boolean {vr}"))),
        }
        Ok(())
    }

    fn get_string(&mut self, vr: u32) -> ModelResult<&str> {
        match vr {
            vr::LABEL => Ok(&self.label),
            _ => Err(ModelError::Error(format!("no String {vr}"))),
        }
    }

    fn set_string(&mut self, vr: u32, value: &str) -> ModelResult<()> {
        match vr {
            vr::LABEL => {
                self.label.clear();
                self.label.push_str(value);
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
        out.reserve(STATE_LEN + self.label.len());
        out.push(STATE_VERSION);
        for x in [self.v.y, self.v.gain, self.v.bias, self.v.gain_at_init] {
            out.extend_from_slice(&x.to_bits().to_le_bytes());
        }
        out.push(self.v.enabled as u8);
        for i in [self.v.steps, self.v.discard_at_step, self.v.panic_at_step] {
            out.extend_from_slice(&i.to_le_bytes());
        }
        out.extend_from_slice(self.label.as_bytes());
    }

    fn restore_state(&mut self, b: &[u8]) -> ModelResult<()> {
        if b.len() < STATE_LEN || b[0] != STATE_VERSION {
            return Err(ModelError::Error(
                "pass-through state: wrong version or length".into(),
            ));
        }
        let f = |i: usize| {
            let at = 1 + 8 * i;
            f64::from_bits(u64::from_le_bytes(
                b[at..at + 8].try_into().unwrap_or([0; 8]),
            ))
        };
        let n = |i: usize| {
            let at = 1 + 32 + 1 + 4 * i;
            i32::from_le_bytes(b[at..at + 4].try_into().unwrap_or([0; 4]))
        };
        let enabled = match b[33] {
            0 => false,
            1 => true,
            _ => return Err(ModelError::Error("pass-through state: bad flag".into())),
        };
        let label = std::str::from_utf8(&b[STATE_LEN..])
            .map_err(|_| ModelError::Error("pass-through state: label not UTF-8".into()))?;
        // All checks passed: apply at once (restore is atomic).
        self.v = Values {
            y: f(0),
            gain: f(1),
            bias: f(2),
            gain_at_init: f(3),
            enabled,
            steps: n(0),
            discard_at_step: n(1),
            panic_at_step: n(2),
        };
        self.label.clear();
        self.label.push_str(label);
        Ok(())
    }
}

fmi2_slave::export_fmi2!(crate::PassThrough);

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
