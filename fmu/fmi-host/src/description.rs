//! What a host needs of `modelDescription.xml`: an FMI 2.0 one read with the `fmi-schema` crate,
//! an FMI 3.0 one with [`crate::description3`].

use std::collections::HashMap;
use std::path::Path;
use std::str::FromStr;

use fmi_schema::fmi2::{self as schema, Fmi2ModelDescription, ScalarVariableElement};
use fmi_schema::minimal::MinModelDescription;
use fmi_schema::traits::FmiModelDescription;
use model_description::FmiVersion;

pub use crate::description3::Element;
/// The one description model the writer, the FMUs and this host share.
pub use model_description::{Causality, Initial, ScalarType, Start, Variability, Variable};

fn causality(c: &schema::Causality) -> Causality {
    match c {
        schema::Causality::Parameter => Causality::Parameter,
        schema::Causality::CalculatedParameter => Causality::CalculatedParameter,
        schema::Causality::Input => Causality::Input,
        schema::Causality::Output => Causality::Output,
        schema::Causality::Local => Causality::Local,
        schema::Causality::Independent => Causality::Independent,
    }
}

fn variability(v: &schema::Variability) -> Variability {
    match v {
        schema::Variability::Constant => Variability::Constant,
        schema::Variability::Fixed => Variability::Fixed,
        schema::Variability::Tunable => Variability::Tunable,
        schema::Variability::Discrete => Variability::Discrete,
        schema::Variability::Continuous => Variability::Continuous,
    }
}

fn initial(i: &schema::Initial) -> Initial {
    match i {
        schema::Initial::Exact => Initial::Exact,
        schema::Initial::Approx => Initial::Approx,
        schema::Initial::Calculated => Initial::Calculated,
    }
}

/// One `ScalarVariable` as the shared [`Variable`]: an absent variability is the standard's
/// default, continuous (FMI 2.0 §2.2.7).
fn variable(v: &schema::ScalarVariable) -> Variable {
    let (scalar_type, start) = match &v.elem {
        ScalarVariableElement::Real(r) => (ScalarType::Real, r.start.map(Start::Real)),
        ScalarVariableElement::Integer(i) => (ScalarType::Integer, i.start.map(Start::Integer)),
        ScalarVariableElement::Boolean(b) => (ScalarType::Boolean, b.start.map(Start::Boolean)),
        ScalarVariableElement::String => (ScalarType::String, None),
        ScalarVariableElement::Enumeration => (ScalarType::Enumeration, None),
    };
    let mut var = Variable::new(
        v.name.clone(),
        v.value_reference,
        scalar_type,
        causality(&v.causality),
        v.variability
            .as_ref()
            .map_or(Variability::Continuous, variability),
    );
    var.initial = v.initial.as_ref().map(initial);
    var.start = start;
    var.description = v.description.clone().unwrap_or_default();
    var
}

/// The parts of a model description a co-simulation master uses.
#[derive(Clone, Debug)]
pub struct ModelDescription {
    /// The standard the FMU speaks (`fmiVersion`).
    pub fmi_version: FmiVersion,
    pub model_name: String,
    /// The `guid` of a 2.0 FMU, the `instantiationToken` of a 3.0 one.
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
    /// Every scalar variable, in document order; a 3.0 array as its elements (`u[1]`, `u[2]`),
    /// each with its position in this list as value reference.
    pub variables: Vec<Variable>,
    /// FMI 3.0: where the value of each element of `variables` lives (empty for 2.0).
    pub elements: Vec<Element>,
    pub(crate) by_name: HashMap<String, usize>,
}

impl ModelDescription {
    /// Parses modelDescription.xml text of FMI 2.0 or 3.0.
    pub fn parse(xml: &str) -> Result<ModelDescription, String> {
        let fail = |e: String| format!("modelDescription.xml: {e}");
        let version = MinModelDescription::deserialize(xml)
            .map_err(|e| fail(e.to_string()))?
            .fmi_version;
        match version.split('.').next() {
            Some("2") => Self::parse2(xml).map_err(fail),
            Some("3") => crate::description3::parse(xml).map_err(fail),
            _ => Err(fail(format!(
                "fmiVersion=\"{version}\" is not supported (2.0 or 3.0)"
            ))),
        }
    }

    fn parse2(xml: &str) -> Result<ModelDescription, String> {
        let md = Fmi2ModelDescription::from_str(xml).map_err(|e| e.to_string())?;
        let variables: Vec<Variable> = md.model_variables.variables.iter().map(variable).collect();
        let cs = md.co_simulation.as_ref();
        Ok(ModelDescription {
            fmi_version: FmiVersion::Fmi2,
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
            elements: Vec::new(),
            by_name: HashMap::new(),
        }
        .indexed())
    }

    /// With the name index built.
    pub(crate) fn indexed(mut self) -> ModelDescription {
        self.by_name = self
            .variables
            .iter()
            .enumerate()
            .map(|(i, v)| (v.name.clone(), i))
            .collect();
        self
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

    /// The names of 1-D array `base`'s elements of `causality`, in index order: `u` gives
    /// `u[1]`, `u[2]`, as the description declares them (a master's way to address a
    /// vector without spelling its elements).
    pub fn elements(&self, base: &str, causality: Causality) -> Vec<&str> {
        let mut found: Vec<(usize, &str)> = (self.variables.iter())
            .filter(|v| v.causality == causality)
            .filter_map(|v| match model_description::parse_element(&v.name) {
                (b, ix) if b == base && ix.len() == 1 => Some((ix[0], v.name.as_str())),
                _ => None,
            })
            .collect();
        found.sort_unstable();
        found.into_iter().map(|(_, n)| n).collect()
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
    <ScalarVariable name="colour" valueReference="1" causality="parameter" variability="fixed" description="which"><Enumeration declaredType="C" start="1"/></ScalarVariable>
    <ScalarVariable name="y[10]" valueReference="9" causality="input"><Real/></ScalarVariable>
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
            (
                y.value_reference,
                y.scalar_type,
                y.causality,
                y.start.clone()
            ),
            (
                0,
                ScalarType::Real,
                Causality::Input,
                Some(Start::Real(0.5))
            )
        );
        assert_eq!(y.variability, Variability::Continuous, "the default");
        let mode = md.variable("mode").unwrap();
        assert_eq!(
            (mode.value_reference, mode.scalar_type, mode.start.clone()),
            (3, ScalarType::Integer, Some(Start::Integer(2)))
        );
        assert_eq!(mode.variability, Variability::Tunable);
        assert_eq!(
            md.variable("u[1]").unwrap().effective_initial(),
            Some(Initial::Calculated)
        );
        assert!(md.variable("nope").is_none());
        assert_eq!(md.elements("y", Causality::Input), ["y[1]", "y[10]"]);
        assert!(md.elements("y", Causality::Output).is_empty());
        let colour = md.variable("colour").unwrap();
        assert_eq!(
            (colour.scalar_type, colour.description.as_str()),
            (ScalarType::Enumeration, "which")
        );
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
        let e = ModelDescription::parse(&XML.replace(r#"fmiVersion="2.0""#, r#"fmiVersion="1.0""#))
            .unwrap_err();
        assert!(
            e.contains(r#"fmiVersion="1.0" is not supported (2.0 or 3.0)"#),
            "{e}"
        );
    }
}
