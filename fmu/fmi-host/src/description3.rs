//! What a host needs of an FMI 3.0 `modelDescription.xml`, read with `hard-xml` (the parser
//! `fmi-schema` is built on). fmi-schema 0.8's own 3.0 types refuse attributes the standard
//! allows (`unknown field "unit" in element "FmiFloat64"`), so this reader declares only what a
//! master uses and skips everything else.
//!
//! Arrays are flattened into the element names the FMI 2.0 FMUs use (`u[1]`, `alpha[1,2]`,
//! row-major, [`model_description::element_name`]), so that a master addresses a 3.0 FMU by the
//! names it knows from 2.0. Element `k` of the flattened list is the [`Variable`] whose value
//! reference in this host is `k`, and [`Element`] `k` says where its value lives.

use hard_xml::XmlRead;
use model_description::fmi3::type_name;
use model_description::{element_name, Causality, Initial, ScalarType, Start, Variability};

use crate::description::{ModelDescription, Variable};
use model_description::FmiVersion;

/// Where one element of an FMI 3.0 variable lives. The host addresses a 3.0 FMU element by
/// element, by the element's position in [`crate::ModelDescription::elements`], as it addresses
/// a 2.0 FMU's scalars by value reference.
#[derive(Clone, Debug, PartialEq)]
pub struct Element {
    /// The FMI 3.0 value reference of the variable the element belongs to.
    pub vr: u32,
    /// The element's position among the variable's values (row-major).
    pub index: usize,
    /// Number of values of the variable (1 for a scalar).
    pub len: usize,
    /// The variable's FMI 3.0 type: `Float64`, `Int32`, `Boolean`, ...
    pub type_name: &'static str,
}

#[derive(XmlRead)]
#[xml(tag = "Dimension")]
struct Dimension {
    #[xml(attr = "start")]
    start: Option<u64>,
    #[xml(attr = "valueReference")]
    value_reference: Option<u32>,
}

/// The attributes a master uses, common to every variable type.
struct Declared {
    type_name: &'static str,
    name: String,
    value_reference: u32,
    description: Option<String>,
    causality: Option<String>,
    variability: Option<String>,
    initial: Option<String>,
    start: Option<String>,
    dimensions: Vec<Dimension>,
}

/// One struct per variable element of the standard (hard-xml matches a child by its tag), all
/// with the same fields, and the `ModelVariables` list of them.
macro_rules! variable_types {
    ($($ty:ident = $tag:literal),* $(,)?) => {
        $(
            #[derive(XmlRead)]
            #[xml(tag = $tag)]
            struct $ty {
                #[xml(attr = "name")]
                name: String,
                #[xml(attr = "valueReference")]
                value_reference: u32,
                #[xml(attr = "description")]
                description: Option<String>,
                #[xml(attr = "causality")]
                causality: Option<String>,
                #[xml(attr = "variability")]
                variability: Option<String>,
                #[xml(attr = "initial")]
                initial: Option<String>,
                #[xml(attr = "start")]
                start: Option<String>,
                #[xml(child = "Dimension")]
                dimensions: Vec<Dimension>,
            }
        )*

        #[derive(XmlRead)]
        enum AnyVariable {
            $(#[xml(tag = $tag)] $ty($ty),)*
        }

        impl AnyVariable {
            fn declared(self) -> Declared {
                match self {
                    $(AnyVariable::$ty(v) => Declared {
                        type_name: $tag,
                        name: v.name,
                        value_reference: v.value_reference,
                        description: v.description,
                        causality: v.causality,
                        variability: v.variability,
                        initial: v.initial,
                        start: v.start,
                        dimensions: v.dimensions,
                    },)*
                }
            }
        }

        #[derive(XmlRead)]
        #[xml(tag = "ModelVariables")]
        struct ModelVariables {
            #[xml($(child = $tag),*)]
            variables: Vec<AnyVariable>,
        }
    };
}

variable_types! {
    Float32 = "Float32", Float64 = "Float64",
    Int8 = "Int8", UInt8 = "UInt8", Int16 = "Int16", UInt16 = "UInt16",
    Int32 = "Int32", UInt32 = "UInt32", Int64 = "Int64", UInt64 = "UInt64",
    Boolean = "Boolean", String_ = "String", Binary = "Binary", Enumeration = "Enumeration",
    Clock = "Clock",
}

#[derive(XmlRead)]
#[xml(tag = "CoSimulation")]
struct CoSimulation {
    #[xml(attr = "modelIdentifier")]
    model_identifier: String,
    #[xml(attr = "canHandleVariableCommunicationStepSize")]
    variable_steps: Option<String>,
    #[xml(attr = "canGetAndSetFMUState")]
    can_get_and_set_state: Option<String>,
}

#[derive(XmlRead)]
#[xml(tag = "DefaultExperiment")]
struct DefaultExperiment {
    #[xml(attr = "stopTime")]
    stop_time: Option<f64>,
    #[xml(attr = "stepSize")]
    step_size: Option<f64>,
}

#[derive(XmlRead)]
#[xml(tag = "fmiModelDescription")]
struct Fmi3ModelDescription {
    // Optional here so that a missing one is named as the standard names it.
    #[xml(attr = "modelName")]
    model_name: Option<String>,
    #[xml(attr = "instantiationToken")]
    instantiation_token: Option<String>,
    #[xml(child = "CoSimulation")]
    co_simulation: Option<CoSimulation>,
    #[xml(child = "DefaultExperiment")]
    default_experiment: Option<DefaultExperiment>,
    #[xml(child = "ModelVariables")]
    model_variables: ModelVariables,
}

/// An `xs:boolean` attribute (`true`, `false`, `1`, `0`); absent is `false`.
fn flag(v: &Option<String>, what: &str) -> Result<bool, String> {
    match v.as_deref().map(str::trim) {
        None | Some("false") | Some("0") => Ok(false),
        Some("true") | Some("1") => Ok(true),
        Some(other) => Err(format!("{what}=\"{other}\" is not a boolean")),
    }
}

/// The shared scalar type of a 3.0 type: the writer's own mapping ([`type_name`]) read back, and
/// the nearest one for the types the writer never uses (which this host does not read or write:
/// [`crate::Instance`] refuses them by name).
fn scalar_type(tag: &str) -> ScalarType {
    let written = [
        ScalarType::Real,
        ScalarType::Integer,
        ScalarType::Boolean,
        ScalarType::String,
    ];
    if let Some(t) = written.into_iter().find(|&t| type_name(t) == Some(tag)) {
        return t;
    }
    match tag {
        "Float32" => ScalarType::Real,
        "Enumeration" => ScalarType::Enumeration,
        "Binary" | "Clock" => ScalarType::String,
        _ => ScalarType::Integer,
    }
}

fn causality(v: &Declared) -> Result<Causality, String> {
    Ok(match v.causality.as_deref().unwrap_or("local") {
        // Set in configuration mode only, which a master that sets parameters in
        // initialization mode never enters: a parameter to it.
        "parameter" | "structuralParameter" => Causality::Parameter,
        "calculatedParameter" => Causality::CalculatedParameter,
        "input" => Causality::Input,
        "output" => Causality::Output,
        "local" => Causality::Local,
        "independent" => Causality::Independent,
        other => {
            return Err(format!(
                "{}: causality=\"{other}\" is not one of FMI 3.0's",
                v.name
            ))
        }
    })
}

fn variability(v: &Declared) -> Result<Variability, String> {
    // FMI 3.0 §2.4.7.4: continuous by default for Float32 / Float64, discrete for the others.
    let default = if v.type_name.starts_with("Float") {
        "continuous"
    } else {
        "discrete"
    };
    Ok(match v.variability.as_deref().unwrap_or(default) {
        "constant" => Variability::Constant,
        "fixed" => Variability::Fixed,
        "tunable" => Variability::Tunable,
        "discrete" => Variability::Discrete,
        "continuous" => Variability::Continuous,
        other => {
            return Err(format!(
                "{}: variability=\"{other}\" is not one of FMI 3.0's",
                v.name
            ))
        }
    })
}

fn initial(v: &Declared) -> Result<Option<Initial>, String> {
    Ok(match v.initial.as_deref() {
        None => None,
        Some("exact") => Some(Initial::Exact),
        Some("approx") => Some(Initial::Approx),
        Some("calculated") => Some(Initial::Calculated),
        Some(other) => {
            return Err(format!(
                "{}: initial=\"{other}\" is not one of FMI 3.0's",
                v.name
            ))
        }
    })
}

/// The start values of a variable with `n` values, one per element; `None` where the type has
/// no [`Start`] this host keeps (a String's start is a child element; an integer outside i32).
fn starts(v: &Declared, ty: ScalarType, n: usize) -> Result<Vec<Option<Start>>, String> {
    let Some(text) = v.start.as_ref().filter(|_| ty != ScalarType::String) else {
        return Ok(vec![None; n]);
    };
    let items: Vec<&str> = text.split_whitespace().collect();
    if items.len() != n {
        return Err(format!(
            "{}: start=\"{text}\" has {} values for {n} elements",
            v.name,
            items.len()
        ));
    }
    let bad = |s: &str| format!("{}: start value '{s}' is not a {}", v.name, v.type_name);
    items
        .into_iter()
        .map(|s| match ty {
            ScalarType::Real => s.parse().map(|x| Some(Start::Real(x))).map_err(|_| bad(s)),
            ScalarType::Integer | ScalarType::Enumeration => s
                .parse::<i64>()
                .map(|i| i32::try_from(i).ok().map(Start::Integer))
                .or_else(|_| s.parse::<u64>().map(|_| None))
                .map_err(|_| bad(s)),
            ScalarType::Boolean => flag(&Some(s.to_string()), "start")
                .map(|b| Some(Start::Boolean(b)))
                .map_err(|_| bad(s)),
            ScalarType::String => Ok(None),
        })
        .collect()
}

/// The size of each axis: a `start`, or the start of the structural parameter it names.
fn dimensions(v: &Declared, all: &[Declared]) -> Result<Vec<usize>, String> {
    v.dimensions
        .iter()
        .map(|d| {
            let n = match (d.start, d.value_reference) {
                (Some(n), _) => Some(n),
                (None, Some(vr)) => all
                    .iter()
                    .find(|p| p.value_reference == vr && p.dimensions.is_empty())
                    .and_then(|p| p.start.as_deref())
                    .and_then(|s| s.trim().parse().ok()),
                (None, None) => None,
            };
            n.and_then(|n| usize::try_from(n).ok()).ok_or_else(|| {
                format!(
                    "{}: a <Dimension> with neither a start nor the value reference of a \
                     structural parameter with an integer start",
                    v.name
                )
            })
        })
        .collect()
}

/// The 1-based indices of value `k` of an array with these axes (row-major).
fn indices(mut k: usize, dims: &[usize]) -> Vec<usize> {
    let mut ix = vec![0; dims.len()];
    for (i, &n) in dims.iter().enumerate().rev() {
        ix[i] = k % n + 1;
        k /= n;
    }
    ix
}

/// Parses FMI 3.0 modelDescription.xml text.
pub(crate) fn parse(xml: &str) -> Result<ModelDescription, String> {
    let md = Fmi3ModelDescription::from_str(xml).map_err(|e| e.to_string())?;
    let required = |a: Option<String>, name: &str| {
        a.ok_or_else(|| format!("<fmiModelDescription> has no {name} attribute"))
    };
    let model_name = required(md.model_name, "modelName")?;
    let instantiation_token = required(md.instantiation_token, "instantiationToken")?;
    let declared: Vec<Declared> = md
        .model_variables
        .variables
        .into_iter()
        .map(AnyVariable::declared)
        .collect();
    let mut variables = Vec::new();
    let mut elements = Vec::new();
    for v in &declared {
        let ty = scalar_type(v.type_name);
        let (causality, variability, initial) = (causality(v)?, variability(v)?, initial(v)?);
        let dims = dimensions(v, &declared)?;
        let len: usize = dims.iter().product();
        for (k, start) in starts(v, ty, len)?.into_iter().enumerate() {
            let name = element_name(&v.name, &indices(k, &dims));
            let host_vr = u32::try_from(elements.len())
                .map_err(|_| format!("{}: more than 2^32 elements", v.name))?;
            let mut var = Variable::new(name, host_vr, ty, causality, variability);
            var.initial = initial;
            var.start = start;
            var.description = v.description.clone().unwrap_or_default();
            variables.push(var);
            elements.push(Element {
                vr: v.value_reference,
                index: k,
                len,
                type_name: v.type_name,
            });
        }
    }
    let cs = md.co_simulation.as_ref();
    Ok(ModelDescription {
        fmi_version: FmiVersion::Fmi3,
        model_name,
        guid: instantiation_token,
        co_simulation: cs.map(|c| c.model_identifier.clone()),
        variable_steps: cs
            .map(|c| flag(&c.variable_steps, "canHandleVariableCommunicationStepSize"))
            .transpose()?
            .unwrap_or(false),
        can_get_and_set_state: cs
            .map(|c| flag(&c.can_get_and_set_state, "canGetAndSetFMUState"))
            .transpose()?
            .unwrap_or(false),
        default_stop_time: md.default_experiment.as_ref().and_then(|d| d.stop_time),
        default_step: md.default_experiment.as_ref().and_then(|d| d.step_size),
        variables,
        elements,
        by_name: Default::default(),
    }
    .indexed())
}

#[cfg(test)]
mod tests;
