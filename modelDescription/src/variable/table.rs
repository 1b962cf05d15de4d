//! The variable table of a model: its variables in ModelVariables order, the
//! lookups by name and by (type, value reference) the FMI calls use, the
//! declared dependencies and the `ModelStructure` derived from them.

use std::collections::HashMap;
use std::fmt;

use super::rules::{is_initial_unknown, validate};
use super::{Causality, Initial, ScalarType, Variability, Variable};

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
    dense: [Vec<u32>; 5],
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
