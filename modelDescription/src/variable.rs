//! The FMI 2.0 scalar variable: its type, causality, variability, initial
//! and start value, with the builders models use to declare one.
//!
//! The rules enforced on variables are those of the FMI 2.0.x standard,
//! section 2.2.7 (definition of model variables): the allowed combinations of
//! causality, variability and initial, which variables need or must not have
//! a start value, and that only Real variables may be continuous. They are in
//! `rules`; the table of a model's variables, its lookups and the
//! `ModelStructure` derived from it are in `table` (both re-exported here).

mod rules;
mod table;
#[cfg(test)]
mod tests;

pub use rules::default_initial;
pub use table::{ModelStructure, TableError, Unknown, VariableTable};

/// Base type of a scalar variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ScalarType {
    Real = 0,
    Integer = 1,
    Boolean = 2,
    String = 3,
    /// Read from FMUs a host imports; the writer refuses it (it needs a declared type).
    Enumeration = 4,
}

impl ScalarType {
    /// Element name used in modelDescription.xml.
    pub fn xml_name(self) -> &'static str {
        match self {
            ScalarType::Real => "Real",
            ScalarType::Integer => "Integer",
            ScalarType::Boolean => "Boolean",
            ScalarType::String => "String",
            ScalarType::Enumeration => "Enumeration",
        }
    }
}

/// FMI 2.0 causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

impl Causality {
    pub fn xml_name(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
        }
    }
}

/// FMI 2.0 variability.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

impl Variability {
    pub fn xml_name(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

/// FMI 2.0 `initial` attribute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

impl Initial {
    pub fn xml_name(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Approx => "approx",
            Initial::Calculated => "calculated",
        }
    }
}

/// A start value; its kind must match the variable's [`ScalarType`].
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

impl Start {
    pub fn scalar_type(&self) -> ScalarType {
        match self {
            Start::Real(_) => ScalarType::Real,
            Start::Integer(_) => ScalarType::Integer,
            Start::Boolean(_) => ScalarType::Boolean,
            Start::String(_) => ScalarType::String,
        }
    }

    /// A Real, Integer or Boolean (1 or 0) start as a number; `None` for a String.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Start::Real(x) => Some(*x),
            Start::Integer(i) => Some(f64::from(*i)),
            Start::Boolean(b) => Some(f64::from(u8::from(*b))),
            Start::String(_) => None,
        }
    }
}

/// One scalar variable of the model.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    pub value_reference: u32,
    pub scalar_type: ScalarType,
    pub causality: Causality,
    pub variability: Variability,
    /// `None` means the standard's default for this causality/variability.
    pub initial: Option<Initial>,
    pub start: Option<Start>,
    /// Real only.
    pub unit: Option<String>,
    /// Real and Integer (Integer bounds must be integral).
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// Real only.
    pub nominal: Option<f64>,
    pub description: String,
}

impl Variable {
    /// A variable with no start value, unit, bounds or description.
    pub fn new(
        name: impl Into<String>,
        value_reference: u32,
        scalar_type: ScalarType,
        causality: Causality,
        variability: Variability,
    ) -> Self {
        Variable {
            name: name.into(),
            value_reference,
            scalar_type,
            causality,
            variability,
            initial: None,
            start: None,
            unit: None,
            min: None,
            max: None,
            nominal: None,
            description: String::new(),
        }
    }

    /// Real input with a start value (inputs need one in FMI 2.0).
    pub fn real_input(name: impl Into<String>, vr: u32, start: f64) -> Self {
        Self::new(
            name,
            vr,
            ScalarType::Real,
            Causality::Input,
            Variability::Continuous,
        )
        .with_start(Start::Real(start))
    }

    /// Real continuous output (initial defaults to calculated).
    pub fn real_output(name: impl Into<String>, vr: u32) -> Self {
        Self::new(
            name,
            vr,
            ScalarType::Real,
            Causality::Output,
            Variability::Continuous,
        )
    }

    /// Real parameter (fixed or tunable) with its start value.
    pub fn real_parameter(
        name: impl Into<String>,
        vr: u32,
        variability: Variability,
        start: f64,
    ) -> Self {
        Self::new(
            name,
            vr,
            ScalarType::Real,
            Causality::Parameter,
            variability,
        )
        .with_start(Start::Real(start))
    }

    pub fn with_initial(mut self, initial: Initial) -> Self {
        self.initial = Some(initial);
        self
    }
    pub fn with_start(mut self, start: Start) -> Self {
        self.start = Some(start);
        self
    }
    pub fn with_unit(mut self, unit: impl Into<String>) -> Self {
        self.unit = Some(unit.into());
        self
    }
    pub fn with_min(mut self, min: f64) -> Self {
        self.min = Some(min);
        self
    }
    pub fn with_max(mut self, max: f64) -> Self {
        self.max = Some(max);
        self
    }
    pub fn with_nominal(mut self, nominal: f64) -> Self {
        self.nominal = Some(nominal);
        self
    }
    pub fn with_description(mut self, description: impl Into<String>) -> Self {
        self.description = description.into();
        self
    }

    /// The `initial` in force: the explicit one, or the standard's default
    /// (FMI 2.0 table in 2.2.7). `None` for inputs and the independent
    /// variable, which have no `initial`.
    pub fn effective_initial(&self) -> Option<Initial> {
        if self.initial.is_some() {
            return self.initial;
        }
        default_initial(self.causality, self.variability)
    }

    /// Whether the host may set this variable at all (in some state).
    pub fn is_settable(&self) -> bool {
        self.variability != Variability::Constant
            && (self.causality == Causality::Input
                || matches!(
                    self.effective_initial(),
                    Some(Initial::Exact) | Some(Initial::Approx)
                ))
            && self.causality != Causality::Independent
    }
}
