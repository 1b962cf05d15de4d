//! Model-level information written into modelDescription.xml.

/// SI base-unit exponents of a unit (FMI 2.0 `<BaseUnit>`), with
/// `value_SI = factor * value + offset`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BaseUnit {
    pub kg: i32,
    pub m: i32,
    pub s: i32,
    pub a: i32,
    pub k: i32,
    pub mol: i32,
    pub cd: i32,
    pub rad: i32,
    pub factor: f64,
    pub offset: f64,
}

/// A `<Unit>` of `<UnitDefinitions>`. `base: None` writes a bare
/// `<Unit name=".."/>`.
#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    pub name: String,
    pub base: Option<BaseUnit>,
}

impl Unit {
    /// A unit known by name only.
    pub fn named(name: impl Into<String>) -> Self {
        Unit {
            name: name.into(),
            base: None,
        }
    }

    /// A unit with SI exponents (factor 1, offset 0). Order of the exponents:
    /// kg, m, s, A, K, mol, cd, rad.
    pub fn si(name: impl Into<String>, exps: [i32; 8]) -> Self {
        Unit {
            name: name.into(),
            base: Some(BaseUnit {
                kg: exps[0],
                m: exps[1],
                s: exps[2],
                a: exps[3],
                k: exps[4],
                mol: exps[5],
                cd: exps[6],
                rad: exps[7],
                factor: 1.0,
                offset: 0.0,
            }),
        }
    }
}

/// The `<CoSimulation>` capability flags. The flags the modelfree FMUs can
/// never honour (`canBeInstantiatedOnlyOncePerProcess`, `needsExecutionTool`,
/// `canRunAsynchronuously`, `providesDirectionalDerivative`) are written as
/// false and are not configurable; `canNotUseMemoryManagementFunctions` is
/// always true (the FMUs use Rust's allocator, never the host's).
///
/// Note: the generic layer `modelfree-fmi2` (fmu/fmi2) refuses `fmi2SetRealInputDerivatives`
/// and `fmi2GetRealOutputDerivatives`, so FMUs built on it must keep
/// `can_interpolate_inputs = false` and `max_output_derivative_order = 0`
/// (the defaults); the fields exist for completeness of the writer.
#[derive(Debug, Clone, PartialEq)]
pub struct CoSimulationCapabilities {
    pub can_handle_variable_communication_step_size: bool,
    pub can_interpolate_inputs: bool,
    pub max_output_derivative_order: u32,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
}

impl Default for CoSimulationCapabilities {
    fn default() -> Self {
        CoSimulationCapabilities {
            can_handle_variable_communication_step_size: true,
            can_interpolate_inputs: false,
            max_output_derivative_order: 0,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
        }
    }
}

/// `<DefaultExperiment>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DefaultExperiment {
    pub start_time: f64,
    pub stop_time: f64,
    pub step_size: f64,
    pub tolerance: Option<f64>,
}

/// Everything in modelDescription.xml that is not a variable.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelInfo {
    pub model_name: String,
    /// Also the shared library's base name and the C identifier prefix; must
    /// be a valid C identifier.
    pub model_identifier: String,
    pub description: String,
    pub author: Option<String>,
    pub version: Option<String>,
    pub copyright: Option<String>,
    pub license: Option<String>,
    pub generation_tool: String,
    /// `(name, description)` of every log category.
    pub log_categories: Vec<(String, String)>,
    pub capabilities: CoSimulationCapabilities,
    pub default_experiment: Option<DefaultExperiment>,
    /// Unit definitions; units used by variables but not listed here are
    /// added by the writer as bare `<Unit name=".."/>`.
    pub units: Vec<Unit>,
}

impl ModelInfo {
    /// Minimal info with default capabilities and no optional fields.
    pub fn new(model_name: impl Into<String>, model_identifier: impl Into<String>) -> Self {
        ModelInfo {
            model_name: model_name.into(),
            model_identifier: model_identifier.into(),
            description: String::new(),
            author: None,
            version: None,
            copyright: None,
            license: None,
            generation_tool: concat!("modelfree ", env!("CARGO_PKG_VERSION")).to_string(),
            log_categories: Vec::new(),
            capabilities: CoSimulationCapabilities::default(),
            default_experiment: None,
            units: Vec::new(),
        }
    }

    /// Sets the log categories from a static list such as
    /// `fmi2_slave::log_categories::<M>()`.
    pub fn with_log_categories(mut self, cats: &[(&str, &str)]) -> Self {
        self.log_categories = cats
            .iter()
            .map(|(n, d)| (n.to_string(), d.to_string()))
            .collect();
        self
    }
}
