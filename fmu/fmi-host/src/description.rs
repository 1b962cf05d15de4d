//! What a host needs of `modelDescription.xml`, read with the `fmi-schema` crate.

use std::collections::HashMap;
use std::path::Path;
use std::str::FromStr;

pub use fmi_schema::fmi2::{Causality, Variability};
use fmi_schema::fmi2::{Fmi2ModelDescription, ScalarVariableElement};

/// The type of a scalar variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VariableKind {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

/// One scalar variable.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable {
    /// Full name, e.g. `y[1]`.
    pub name: String,
    /// Value reference.
    pub vr: u32,
    pub kind: VariableKind,
    pub causality: Causality,
    /// Declared variability (`None` when the attribute is absent: continuous by the standard).
    pub variability: Option<Variability>,
    /// Declared start of a Real, Integer (as f64) or Boolean (1 or 0), when given.
    pub start: Option<f64>,
}

/// The parts of a model description a co-simulation master uses.
#[derive(Clone, Debug)]
pub struct ModelDescription {
    pub model_name: String,
    pub guid: String,
    /// `modelIdentifier` of the co-simulation interface (None: model exchange only).
    pub co_simulation: Option<String>,
    /// Whether the co-simulation interface declares variable communication steps.
    pub variable_steps: bool,
    /// Whether the co-simulation interface declares `canGetAndSetFMUstate`.
    pub can_get_and_set_state: bool,
    /// `DefaultExperiment`'s `stopTime` (s), when given.
    pub default_stop_time: Option<f64>,
    /// `DefaultExperiment`'s `stepSize` (s): the preferred communication step, when given.
    pub default_step: Option<f64>,
    /// Every scalar variable, in document order.
    pub variables: Vec<Variable>,
    by_name: HashMap<String, usize>,
}

impl ModelDescription {
    /// Parses modelDescription.xml text.
    pub fn parse(xml: &str) -> Result<ModelDescription, String> {
        let md = Fmi2ModelDescription::from_str(xml)
            .map_err(|e| format!("modelDescription.xml: {e}"))?;
        let variables: Vec<Variable> = md
            .model_variables
            .variables
            .iter()
            .map(|v| {
                let (kind, start) = match &v.elem {
                    ScalarVariableElement::Real(r) => (VariableKind::Real, r.start),
                    ScalarVariableElement::Integer(i) => {
                        (VariableKind::Integer, i.start.map(f64::from))
                    }
                    ScalarVariableElement::Boolean(b) => (
                        VariableKind::Boolean,
                        b.start.map(|b| f64::from(u8::from(b))),
                    ),
                    ScalarVariableElement::String => (VariableKind::String, None),
                    ScalarVariableElement::Enumeration => (VariableKind::Enumeration, None),
                };
                Variable {
                    name: v.name.clone(),
                    vr: v.value_reference,
                    kind,
                    causality: v.causality.clone(),
                    variability: v.variability,
                    start,
                }
            })
            .collect();
        let by_name = variables
            .iter()
            .enumerate()
            .map(|(i, v)| (v.name.clone(), i))
            .collect();
        let cs = md.co_simulation.as_ref();
        Ok(ModelDescription {
            model_name: md.model_name.clone(),
            guid: md.guid.clone(),
            co_simulation: cs.map(|c| c.model_identifier.clone()),
            variable_steps: cs
                .and_then(|c| c.can_handle_variable_communication_step_size)
                .unwrap_or(false),
            can_get_and_set_state: cs
                .and_then(|c| c.can_get_and_set_fmu_state)
                .unwrap_or(false),
            default_stop_time: md.default_experiment.as_ref().and_then(|d| d.stop_time),
            default_step: md.default_experiment.as_ref().and_then(|d| d.step_size),
            variables,
            by_name,
        })
    }

    /// Reads `dir/modelDescription.xml`.
    pub fn read(dir: &Path) -> Result<ModelDescription, String> {
        let path = dir.join("modelDescription.xml");
        let xml = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::parse(&xml).map_err(|e| format!("{}: {e}", dir.display()))
    }

    /// The variable of that name.
    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.by_name.get(name).map(|&i| &self.variables[i])
    }

    /// The co-simulation model identifier, or an error saying the FMU has none.
    pub fn co_simulation_id(&self) -> Result<&str, String> {
        self.co_simulation.as_deref().ok_or_else(|| {
            format!(
                "{}: not a co-simulation FMU (model exchange only)",
                self.model_name
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{abc}">
  <CoSimulation modelIdentifier="lib_m" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true"/>
  <DefaultExperiment stopTime="3.5" stepSize="0.25"/>
  <ModelVariables>
    <ScalarVariable name="y[1]" valueReference="0" causality="input"><Real start="0.5"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="3" causality="parameter" variability="tunable"><Integer start="2"/></ScalarVariable>
    <ScalarVariable name="u[1]" valueReference="7" causality="output"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="3"/></Outputs></ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn reads_variables_identifier_and_guid() {
        let md = ModelDescription::parse(XML).unwrap();
        assert_eq!(md.guid, "{abc}");
        assert_eq!(md.co_simulation_id().unwrap(), "lib_m");
        assert!(md.variable_steps && md.can_get_and_set_state);
        assert_eq!(
            (md.default_stop_time, md.default_step),
            (Some(3.5), Some(0.25))
        );
        let y = md.variable("y[1]").unwrap();
        assert_eq!(
            (y.vr, y.kind, y.causality.clone(), y.start),
            (0, VariableKind::Real, Causality::Input, Some(0.5))
        );
        let mode = md.variable("mode").unwrap();
        assert_eq!(
            (mode.vr, mode.kind, mode.start),
            (3, VariableKind::Integer, Some(2.0))
        );
        assert_eq!(mode.variability, Some(Variability::Tunable));
        assert!(md.variable("nope").is_none());
    }

    #[test]
    fn a_model_exchange_fmu_is_named_as_such() {
        let me = XML.replace(
            r#"<CoSimulation modelIdentifier="lib_m" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true"/>"#,
            r#"<ModelExchange modelIdentifier="lib_m"/>"#,
        );
        let md = ModelDescription::parse(&me).unwrap();
        let e = md.co_simulation_id().unwrap_err();
        assert!(e.contains("model exchange only"), "{e}");
        assert!(ModelDescription::parse("<nope/>").is_err());
    }
}
