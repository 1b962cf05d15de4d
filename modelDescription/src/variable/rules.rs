//! The FMI 2.0 rules for one variable (standard, section 2.2.7): the default
//! and the allowed `initial` of each causality × variability, which variables
//! are initial unknowns, and the check [`VariableTable::add`](super::VariableTable::add)
//! runs on every variable (names, combinations, start values, units, bounds).

use super::table::TableError;
use super::{Causality, Initial, ScalarType, Start, Variability, Variable};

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

pub(super) fn is_initial_unknown(v: &Variable) -> bool {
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

pub(super) fn validate(v: &Variable) -> Result<(), TableError> {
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
    if v.scalar_type == ScalarType::Enumeration {
        return Err(invalid(
            v,
            "Enumeration variables are not written (they need a declared type)",
        ));
    }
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
