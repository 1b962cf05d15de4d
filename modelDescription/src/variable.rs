//! The FMI 2.0 variable table: scalar variables, their attributes and the
//! `ModelStructure` derived from them.
//!
//! The rules enforced here are those of the FMI 2.0.x standard, section 2.2.7
//! (definition of model variables): the allowed combinations of causality,
//! variability and initial, which variables need or must not have a start
//! value, and that only Real variables may be continuous.

use std::collections::HashMap;
use std::fmt;

/// Base type of a scalar variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ScalarType {
    Real = 0,
    Integer = 1,
    Boolean = 2,
    String = 3,
}

impl ScalarType {
    /// Element name used in modelDescription.xml.
    pub fn xml_name(self) -> &'static str {
        match self {
            ScalarType::Real => "Real",
            ScalarType::Integer => "Integer",
            ScalarType::Boolean => "Boolean",
            ScalarType::String => "String",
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

/// The standard's default `initial` (FMI 2.0 section 2.2.7, table of
/// causality × variability). `None` when `initial` is not allowed at all or
/// the combination is invalid.
pub fn default_initial(c: Causality, v: Variability) -> Option<Initial> {
    use Causality as C;
    use Variability as V;
    match (c, v) {
        (C::Output | C::Local, V::Constant) => Some(Initial::Exact),
        (C::Parameter, V::Fixed | V::Tunable) => Some(Initial::Exact),
        (C::CalculatedParameter, V::Fixed | V::Tunable) => Some(Initial::Calculated),
        (C::Local, V::Fixed | V::Tunable) => Some(Initial::Calculated),
        (C::Output | C::Local, V::Discrete | V::Continuous) => Some(Initial::Calculated),
        _ => None,
    }
}

/// Whether (causality, variability) is one of the standard's allowed
/// combinations, and which explicit `initial` values are allowed for it.
fn allowed_initials(c: Causality, v: Variability) -> Option<&'static [Initial]> {
    use Causality as C;
    use Initial as I;
    use Variability as V;
    match (c, v) {
        (C::Output | C::Local, V::Constant) => Some(&[I::Exact]),
        (C::Parameter, V::Fixed | V::Tunable) => Some(&[I::Exact]),
        (C::CalculatedParameter, V::Fixed | V::Tunable) => Some(&[I::Approx, I::Calculated]),
        (C::Local, V::Fixed | V::Tunable) => Some(&[I::Approx, I::Calculated]),
        (C::Input, V::Discrete | V::Continuous) => Some(&[]),
        (C::Output | C::Local, V::Discrete | V::Continuous) => {
            Some(&[I::Exact, I::Approx, I::Calculated])
        }
        (C::Independent, V::Continuous) => Some(&[]),
        _ => None,
    }
}

/// Why a variable was refused by [`VariableTable::add`] or a dependency
/// declaration failed.
#[derive(Debug, Clone, PartialEq)]
pub enum TableError {
    DuplicateName(String),
    DuplicateValueReference {
        name: String,
        scalar_type: ScalarType,
        value_reference: u32,
    },
    Invalid {
        name: String,
        reason: String,
    },
    UnknownVariable(String),
}

impl fmt::Display for TableError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TableError::DuplicateName(n) => write!(f, "duplicate variable name '{n}'"),
            TableError::DuplicateValueReference {
                name,
                scalar_type,
                value_reference,
            } => write!(
                f,
                "variable '{name}': {scalar_type:?} value reference {value_reference} already used"
            ),
            TableError::Invalid { name, reason } => write!(f, "variable '{name}': {reason}"),
            TableError::UnknownVariable(n) => write!(f, "unknown variable '{n}'"),
        }
    }
}

impl std::error::Error for TableError {}

/// One `<Unknown>` of the ModelStructure: a 1-based index into ModelVariables
/// and, when known, the 1-based indices it depends on (`None`: the
/// `dependencies` attribute is omitted, i.e. it may depend on all knowns).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Unknown {
    pub index: usize,
    pub dependencies: Option<Vec<usize>>,
}

/// The FMI 2.0 ModelStructure of a co-simulation FMU without exposed states.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ModelStructure {
    pub outputs: Vec<Unknown>,
    pub initial_unknowns: Vec<Unknown>,
}

/// Value references below this use the dense lookup table.
pub const DENSE_VR_LIMIT: u32 = 1 << 16;

/// The variables of a model, in ModelVariables order (the order of
/// [`VariableTable::add`]), with lookups by name and by (type, value reference).
#[derive(Debug, Clone, Default)]
pub struct VariableTable {
    vars: Vec<Variable>,
    by_name: HashMap<String, usize>,
    /// (type, vr) -> position: a dense table per type for value references
    /// below [`DENSE_VR_LIMIT`] (O(1) lookups on the FMI hot path), a map
    /// for larger ones.
    dense: [Vec<u32>; 4],
    sparse: HashMap<(ScalarType, u32), usize>,
    /// Declared dependencies of outputs (continuous-time phase), by index.
    output_deps: HashMap<usize, Vec<usize>>,
    /// Declared dependencies of initial unknowns, by index.
    initial_deps: HashMap<usize, Vec<usize>>,
}

impl VariableTable {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a variable after checking it against the FMI 2.0 rules; refuses
    /// duplicate names and duplicate (type, value reference) pairs. Returns
    /// the 0-based position.
    pub fn add(&mut self, var: Variable) -> Result<usize, TableError> {
        validate(&var)?;
        if self.by_name.contains_key(&var.name) {
            return Err(TableError::DuplicateName(var.name));
        }
        if self
            .position_by_vr(var.scalar_type, var.value_reference)
            .is_some()
        {
            return Err(TableError::DuplicateValueReference {
                name: var.name,
                scalar_type: var.scalar_type,
                value_reference: var.value_reference,
            });
        }
        let idx = self.vars.len();
        self.by_name.insert(var.name.clone(), idx);
        let (t, vr) = (var.scalar_type, var.value_reference);
        if vr < DENSE_VR_LIMIT {
            let d = &mut self.dense[t as usize];
            if d.len() <= vr as usize {
                d.resize(vr as usize + 1, 0);
            }
            d[vr as usize] = idx as u32 + 1;
        } else {
            self.sparse.insert((t, vr), idx);
        }
        self.vars.push(var);
        Ok(idx)
    }

    /// Builder form of [`add`](Self::add).
    pub fn with(mut self, var: Variable) -> Result<Self, TableError> {
        self.add(var)?;
        Ok(self)
    }

    pub fn len(&self) -> usize {
        self.vars.len()
    }
    pub fn is_empty(&self) -> bool {
        self.vars.is_empty()
    }
    pub fn iter(&self) -> std::slice::Iter<'_, Variable> {
        self.vars.iter()
    }
    pub fn variables(&self) -> &[Variable] {
        &self.vars
    }

    pub fn by_name(&self, name: &str) -> Option<&Variable> {
        self.by_name.get(name).map(|&i| &self.vars[i])
    }

    /// Lookup by type and value reference; does not allocate.
    pub fn by_vr(&self, scalar_type: ScalarType, vr: u32) -> Option<&Variable> {
        self.position_by_vr(scalar_type, vr).map(|i| &self.vars[i])
    }

    /// 0-based position of (type, vr); does not allocate. Inlined: it is on the path of every
    /// value of fmi2SetReal and fmi2GetReal (the map for large value references is not).
    #[inline]
    pub fn position_by_vr(&self, scalar_type: ScalarType, vr: u32) -> Option<usize> {
        if vr < DENSE_VR_LIMIT {
            match self.dense[scalar_type as usize].get(vr as usize) {
                Some(&p) if p != 0 => Some(p as usize - 1),
                _ => None,
            }
        } else {
            self.sparse_position(scalar_type, vr)
        }
    }

    #[inline(never)]
    fn sparse_position(&self, scalar_type: ScalarType, vr: u32) -> Option<usize> {
        self.sparse.get(&(scalar_type, vr)).copied()
    }

    /// 0-based position in ModelVariables.
    pub fn position(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).copied()
    }

    /// Value reference of a variable by name (handy for models).
    pub fn vr(&self, name: &str) -> Option<u32> {
        self.by_name(name).map(|v| v.value_reference)
    }

    fn resolve(&self, names: &[&str]) -> Result<Vec<usize>, TableError> {
        let mut out = Vec::with_capacity(names.len());
        for n in names {
            let i = self
                .position(n)
                .ok_or_else(|| TableError::UnknownVariable((*n).to_string()))?;
            out.push(i);
        }
        out.sort_unstable();
        out.dedup();
        Ok(out)
    }

    /// Declares what an output depends on during stepping: the inputs with
    /// direct feedthrough (an empty slice means "no direct feedthrough").
    /// Without a declaration the `dependencies` attribute is omitted, which
    /// the standard reads as "depends on all knowns". Only inputs (and the
    /// independent variable) are allowed as dependencies.
    pub fn declare_output_dependencies(
        &mut self,
        output: &str,
        depends_on: &[&str],
    ) -> Result<(), TableError> {
        let oi = self
            .position(output)
            .ok_or_else(|| TableError::UnknownVariable(output.to_string()))?;
        if self.vars[oi].causality != Causality::Output {
            return Err(TableError::Invalid {
                name: output.to_string(),
                reason: "output dependencies declared for a non-output".into(),
            });
        }
        let deps = self.resolve(depends_on)?;
        for &d in &deps {
            let c = self.vars[d].causality;
            if !matches!(c, Causality::Input | Causality::Independent) {
                return Err(TableError::Invalid {
                    name: output.to_string(),
                    reason: format!(
                        "output may only depend on inputs, not on '{}' ({})",
                        self.vars[d].name,
                        c.xml_name()
                    ),
                });
            }
        }
        self.output_deps.insert(oi, deps);
        Ok(())
    }

    /// Declares what an initial unknown (an output with initial approx or
    /// calculated, or a calculated parameter) depends on at the end of
    /// initialization: inputs, and variables with initial exact
    /// (parameters). An empty slice means it depends on none.
    pub fn declare_initial_dependencies(
        &mut self,
        unknown: &str,
        depends_on: &[&str],
    ) -> Result<(), TableError> {
        let ui = self
            .position(unknown)
            .ok_or_else(|| TableError::UnknownVariable(unknown.to_string()))?;
        if !is_initial_unknown(&self.vars[ui]) {
            return Err(TableError::Invalid {
                name: unknown.to_string(),
                reason: "not an initial unknown (output/calculatedParameter with initial approx or calculated)".into(),
            });
        }
        let deps = self.resolve(depends_on)?;
        for &d in &deps {
            let v = &self.vars[d];
            let ok = matches!(v.causality, Causality::Input | Causality::Independent)
                || (v.effective_initial() == Some(Initial::Exact)
                    && v.variability != Variability::Constant);
            if !ok {
                return Err(TableError::Invalid {
                    name: unknown.to_string(),
                    reason: format!(
                        "initial unknown may only depend on inputs or exact-initial variables, not on '{}'",
                        v.name
                    ),
                });
            }
        }
        self.initial_deps.insert(ui, deps);
        Ok(())
    }

    /// The FMI 2.0 ModelStructure: every output in `<Outputs>`, and every
    /// output with initial approx/calculated plus every calculated parameter
    /// in `<InitialUnknowns>`, each sorted by index (1-based).
    pub fn model_structure(&self) -> ModelStructure {
        let mut ms = ModelStructure::default();
        for (i, v) in self.vars.iter().enumerate() {
            if v.causality == Causality::Output {
                ms.outputs.push(Unknown {
                    index: i + 1,
                    dependencies: self
                        .output_deps
                        .get(&i)
                        .map(|d| d.iter().map(|x| x + 1).collect()),
                });
            }
            if is_initial_unknown(v) {
                ms.initial_unknowns.push(Unknown {
                    index: i + 1,
                    dependencies: self
                        .initial_deps
                        .get(&i)
                        .map(|d| d.iter().map(|x| x + 1).collect()),
                });
            }
        }
        ms
    }
}

fn is_initial_unknown(v: &Variable) -> bool {
    matches!(
        v.causality,
        Causality::Output | Causality::CalculatedParameter
    ) && matches!(
        v.effective_initial(),
        Some(Initial::Approx) | Some(Initial::Calculated)
    )
}

fn invalid(v: &Variable, reason: impl Into<String>) -> TableError {
    TableError::Invalid {
        name: v.name.clone(),
        reason: reason.into(),
    }
}

fn validate(v: &Variable) -> Result<(), TableError> {
    if v.name.trim().is_empty() {
        return Err(invalid(v, "empty name"));
    }
    if v.name.chars().any(|c| c.is_control()) {
        return Err(invalid(v, "name contains control characters"));
    }
    let allowed = allowed_initials(v.causality, v.variability).ok_or_else(|| {
        invalid(
            v,
            format!(
                "causality {} with variability {} is not allowed by FMI 2.0",
                v.causality.xml_name(),
                v.variability.xml_name()
            ),
        )
    })?;
    if v.variability == Variability::Continuous && v.scalar_type != ScalarType::Real {
        return Err(invalid(v, "only Real variables may be continuous"));
    }
    if let Some(i) = v.initial {
        if !allowed.contains(&i) {
            return Err(invalid(
                v,
                format!(
                    "initial {} not allowed for causality {} / variability {}",
                    i.xml_name(),
                    v.causality.xml_name(),
                    v.variability.xml_name()
                ),
            ));
        }
    }
    let init = v.effective_initial();
    let needs_start = v.causality == Causality::Input
        || matches!(init, Some(Initial::Exact) | Some(Initial::Approx));
    let forbids_start = v.causality == Causality::Independent || init == Some(Initial::Calculated);
    match (&v.start, needs_start, forbids_start) {
        (None, true, _) => return Err(invalid(v, "a start value is required")),
        (Some(_), _, true) => {
            return Err(invalid(
                v,
                "a start value is not allowed (initial calculated or independent)",
            ))
        }
        _ => {}
    }
    if let Some(s) = &v.start {
        if s.scalar_type() != v.scalar_type {
            return Err(invalid(v, "start value of the wrong type"));
        }
        if let Start::Real(x) = s {
            if x.is_nan() {
                return Err(invalid(v, "start value is NaN"));
            }
        }
        if let Start::String(s) = s {
            if s.contains('\0') {
                return Err(invalid(v, "string start value contains NUL"));
            }
        }
    }
    if v.unit.is_some() && v.scalar_type != ScalarType::Real {
        return Err(invalid(v, "unit is only allowed on Real variables"));
    }
    if let Some(u) = &v.unit {
        if u.is_empty() {
            return Err(invalid(v, "empty unit name"));
        }
    }
    if v.nominal.is_some() && v.scalar_type != ScalarType::Real {
        return Err(invalid(v, "nominal is only allowed on Real variables"));
    }
    if let Some(n) = v.nominal {
        if !(n.is_finite() && n > 0.0) {
            return Err(invalid(v, "nominal must be finite and > 0"));
        }
    }
    if (v.min.is_some() || v.max.is_some())
        && !matches!(v.scalar_type, ScalarType::Real | ScalarType::Integer)
    {
        return Err(invalid(v, "min/max only allowed on Real and Integer"));
    }
    for b in [v.min, v.max].into_iter().flatten() {
        if b.is_nan() {
            return Err(invalid(v, "min/max is NaN"));
        }
        if v.scalar_type == ScalarType::Integer
            && (b.fract() != 0.0 || b < i32::MIN as f64 || b > i32::MAX as f64)
        {
            return Err(invalid(v, "Integer min/max must be integral i32 values"));
        }
    }
    if let (Some(lo), Some(hi)) = (v.min, v.max) {
        if lo > hi {
            return Err(invalid(v, "min > max"));
        }
    }
    if let Some(s) = &v.start {
        let x = match s {
            Start::Real(x) => Some(*x),
            Start::Integer(i) => Some(*i as f64),
            _ => None,
        };
        if let Some(x) = x {
            if v.min.is_some_and(|lo| x < lo) || v.max.is_some_and(|hi| x > hi) {
                return Err(invalid(v, "start value outside [min, max]"));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> VariableTable {
        let mut t = VariableTable::new();
        t.add(Variable::real_input("y", 1, 0.0)).unwrap();
        t.add(Variable::real_output("u", 2)).unwrap();
        t.add(Variable::real_parameter(
            "gain",
            3,
            Variability::Tunable,
            1.0,
        ))
        .unwrap();
        t
    }

    #[test]
    fn lookups() {
        let t = table();
        assert_eq!(t.by_name("u").unwrap().value_reference, 2);
        assert_eq!(t.by_vr(ScalarType::Real, 3).unwrap().name, "gain");
        assert!(t.by_vr(ScalarType::Integer, 3).is_none());
        assert!(t.by_vr(ScalarType::Real, 99).is_none());
        assert!(t.by_vr(ScalarType::Real, u32::MAX).is_none());
        let mut big = VariableTable::new();
        big.add(Variable::real_input("a", u32::MAX, 0.0)).unwrap();
        big.add(Variable::real_input("b", 70_000, 0.0)).unwrap();
        big.add(Variable::real_input("c", 0, 0.0)).unwrap();
        assert_eq!(big.by_vr(ScalarType::Real, u32::MAX).unwrap().name, "a");
        assert_eq!(big.by_vr(ScalarType::Real, 70_000).unwrap().name, "b");
        assert_eq!(big.position_by_vr(ScalarType::Real, 0), Some(2));
        assert!(big.add(Variable::real_input("d", u32::MAX, 0.0)).is_err());
        assert_eq!(t.vr("y"), Some(1));
        assert_eq!(t.position("gain"), Some(2));
    }

    #[test]
    fn duplicate_refusal() {
        let mut t = table();
        assert!(matches!(
            t.add(Variable::real_input("y", 10, 0.0)),
            Err(TableError::DuplicateName(_))
        ));
        assert!(matches!(
            t.add(Variable::real_input("z", 1, 0.0)),
            Err(TableError::DuplicateValueReference { .. })
        ));
        // Same vr with another type is fine in FMI 2.0.
        t.add(
            Variable::new(
                "n",
                1,
                ScalarType::Integer,
                Causality::Parameter,
                Variability::Fixed,
            )
            .with_start(Start::Integer(3)),
        )
        .unwrap();
        assert_eq!(t.len(), 4);
    }

    #[test]
    fn rule_checks() {
        let mut t = VariableTable::new();
        // input without start
        assert!(t
            .add(Variable::new(
                "a",
                1,
                ScalarType::Real,
                Causality::Input,
                Variability::Continuous
            ))
            .is_err());
        // continuous integer
        assert!(t
            .add(
                Variable::new(
                    "b",
                    2,
                    ScalarType::Integer,
                    Causality::Input,
                    Variability::Continuous
                )
                .with_start(Start::Integer(0))
            )
            .is_err());
        // calculated output with start
        assert!(t
            .add(Variable::real_output("c", 3).with_start(Start::Real(1.0)))
            .is_err());
        // constant input
        assert!(t
            .add(
                Variable::new(
                    "d",
                    4,
                    ScalarType::Real,
                    Causality::Input,
                    Variability::Constant
                )
                .with_start(Start::Real(0.0))
            )
            .is_err());
        // parameter with initial approx
        assert!(t
            .add(
                Variable::real_parameter("e", 5, Variability::Fixed, 1.0)
                    .with_initial(Initial::Approx)
            )
            .is_err());
        // start out of bounds
        assert!(t
            .add(Variable::real_parameter("f", 6, Variability::Fixed, 5.0).with_max(1.0))
            .is_err());
        // unit on a boolean
        assert!(t
            .add(
                Variable::new(
                    "g",
                    7,
                    ScalarType::Boolean,
                    Causality::Parameter,
                    Variability::Fixed
                )
                .with_start(Start::Boolean(true))
                .with_unit("m")
            )
            .is_err());
        assert!(t.is_empty());
    }

    #[test]
    fn structure() {
        let mut t = table();
        t.add(
            Variable::new(
                "k",
                4,
                ScalarType::Real,
                Causality::CalculatedParameter,
                Variability::Fixed,
            )
            .with_description("derived"),
        )
        .unwrap();
        t.declare_output_dependencies("u", &["y"]).unwrap();
        t.declare_initial_dependencies("u", &["y", "gain"]).unwrap();
        assert!(t.declare_output_dependencies("u", &["gain"]).is_err());
        assert!(t.declare_output_dependencies("y", &[]).is_err());
        assert!(t.declare_output_dependencies("u", &["nope"]).is_err());
        let ms = t.model_structure();
        assert_eq!(
            ms.outputs,
            vec![Unknown {
                index: 2,
                dependencies: Some(vec![1])
            }]
        );
        assert_eq!(
            ms.initial_unknowns,
            vec![
                Unknown {
                    index: 2,
                    dependencies: Some(vec![1, 3])
                },
                Unknown {
                    index: 4,
                    dependencies: None
                }
            ]
        );
    }

    #[test]
    fn settable() {
        let t = table();
        assert!(t.by_name("y").unwrap().is_settable());
        assert!(!t.by_name("u").unwrap().is_settable());
        assert!(t.by_name("gain").unwrap().is_settable());
    }
}
