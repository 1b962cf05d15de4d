//! The value calls of an [`Instance`]: `fmi2GetReal` ... `fmi2SetString`, the checks every
//! set makes (value reference, state, finiteness, a parameter's bounds) and the per-variable
//! [`SetRule`] that makes those checks a table load and a few compares.

use std::ffi::{c_char, CString};

use model_description::{Causality, ScalarType, Start, Variable};

use super::{Instance, Status};
use crate::model::Model;
use crate::state::{may_set, settable_mask, Call};

/// What fmi2Set* checks for one variable, derived once from the variable table ([`may_set`],
/// min/max) and the model ([`Model::accepts_non_finite`]), so that a set costs a table load
/// and a few compares. The messages of refusals still come from the table.
#[derive(Clone, Copy, Debug)]
pub(super) struct SetRule {
    /// States (bits of [`State::bit`](crate::state::State::bit)) in which the host may set the
    /// variable.
    states: u16,
    /// Whether NaN and ±inf are refused.
    finite_only: bool,
    /// Bounds checked by the layer (parameters only; ±inf otherwise).
    min: f64,
    max: f64,
    /// The model never refuses a value that passed these checks ([`Model::set_real_cannot_fail`],
    /// or an input cell).
    infallible: bool,
    /// The model's [`Model::input_cell`] for the variable ([`SetRule::NO_CELL`]: none).
    cell: u32,
}

impl SetRule {
    const NO_CELL: u32 = u32::MAX;

    pub(super) fn of<M: Model>(model: &M, v: &Variable) -> SetRule {
        let param = v.causality == Causality::Parameter;
        let real = v.scalar_type == ScalarType::Real;
        let cell = real
            .then(|| model.input_cell(v.value_reference))
            .flatten()
            .and_then(|c| u32::try_from(c).ok())
            .filter(|&c| c != Self::NO_CELL);
        SetRule {
            cell: cell.unwrap_or(Self::NO_CELL),
            states: settable_mask(v),
            finite_only: !(v.scalar_type == ScalarType::Real
                && model.accepts_non_finite(v.value_reference)),
            min: v.min.filter(|_| param).unwrap_or(f64::NEG_INFINITY),
            max: v.max.filter(|_| param).unwrap_or(f64::INFINITY),
            infallible: cell.is_some() || (real && model.set_real_cannot_fail(v.value_reference)),
        }
    }
}

impl<M: Model> Instance<M> {
    fn variable(&self, t: ScalarType, vr: u32) -> Option<&Variable> {
        self.model.variables().by_vr(t, vr)
    }

    fn check_set(&self, call: Call, t: ScalarType, vr: u32) -> Result<&Variable, Status> {
        let Some(v) = self.variable(t, vr) else {
            return Err(self.refuse(
                call,
                format_args!("unknown {} value reference {vr}", t.xml_name()),
            ));
        };
        if !may_set(v, self.state) {
            return Err(self.refuse(
                call,
                format_args!(
                    "variable '{}' (vr {vr}, causality {}, variability {}, initial {}) cannot be set in this state",
                    v.name,
                    v.causality.xml_name(),
                    v.variability.xml_name(),
                    v.effective_initial().map(|i| i.xml_name()).unwrap_or("none"),
                ),
            ));
        }
        Ok(v)
    }

    fn check_bounds(&self, call: Call, v: &Variable, x: f64) -> Result<(), Status> {
        // Parameters are checked against min/max here; inputs are the
        // model's business (a plant may legitimately see out-of-range data).
        if v.causality != Causality::Parameter {
            return Ok(());
        }
        if v.min.is_some_and(|lo| x < lo) || v.max.is_some_and(|hi| x > hi) {
            return Err(self.refuse(
                call,
                format_args!(
                    "value {x} of parameter '{}' is outside [{}, {}]",
                    v.name,
                    v.min.unwrap_or(f64::NEG_INFINITY),
                    v.max.unwrap_or(f64::INFINITY)
                ),
            ));
        }
        Ok(())
    }

    /// `fmi2GetReal`; `vrs.len() == out.len()` (guaranteed by the FFI).
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Status {
        let call = Call::GetReal;
        if let Err(s) = self.enter(call) {
            return s;
        }
        for (i, &vr) in vrs.iter().enumerate() {
            if self.variable(ScalarType::Real, vr).is_none() {
                return self.refuse(call, format_args!("unknown Real value reference {vr}"));
            }
            out[i] = self.model.get_real(vr);
        }
        Status::Ok
    }

    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Status {
        let call = Call::SetReal;
        if let Err(s) = self.enter(call) {
            return s;
        }
        // Validate everything first so that a refused call changes nothing. The precomputed
        // rule decides; a refusal takes the slow path for its message.
        let mut infallible = true;
        for (&vr, &x) in vrs.iter().zip(values) {
            let rule = self
                .model
                .variables()
                .position_by_vr(ScalarType::Real, vr)
                .map(|p| self.rules[p]);
            let ok = rule.is_some_and(|r| {
                r.states & self.state.bit() != 0
                    && (x.is_finite() || !r.finite_only)
                    && !(x < r.min || x > r.max)
            });
            if ok {
                infallible &= rule.is_some_and(|r| r.infallible);
                continue;
            }
            infallible = false;
            let v = match self.check_set(call, ScalarType::Real, vr) {
                Ok(v) => v,
                Err(s) => return s,
            };
            if !x.is_finite() && !self.model.accepts_non_finite(vr) {
                return self.refuse(
                    call,
                    format_args!("value {x} for '{}' (vr {vr}) is not finite", v.name),
                );
            }
            if let Err(s) = self.check_bounds(call, v, x) {
                return s;
            }
        }
        if infallible {
            // Plain inputs: nothing to put back (a refusal here breaks the model's promise).
            // Input cells are written here, the model told once.
            let mut written = false;
            for (&vr, &x) in vrs.iter().zip(values) {
                let cell = (self.model.variables())
                    .position_by_vr(ScalarType::Real, vr)
                    .map_or(SetRule::NO_CELL, |p| self.rules[p].cell);
                if cell != SetRule::NO_CELL {
                    if let Some(c) = self.model.input_cells().get_mut(cell as usize) {
                        written |= c.to_bits() != x.to_bits();
                        *c = x;
                        continue;
                    }
                }
                if let Err(e) = self.model.set_real(vr, x) {
                    return self.model_failed(call, e, false);
                }
            }
            if written {
                self.model.inputs_written();
            }
            return Status::Ok;
        }
        // The model may still refuse a value (e.g. limits that contradict each other); then the
        // values already applied are put back, in reverse order, so that nothing changes. The
        // previous values live on the stack for ordinary batches (no allocation on this path).
        let mut small = [0.0f64; 32];
        let mut large = Vec::new();
        let old: &mut [f64] = if vrs.len() <= small.len() {
            &mut small[..vrs.len()]
        } else {
            large.resize(vrs.len(), 0.0);
            &mut large
        };
        for (i, (&vr, &x)) in vrs.iter().zip(values).enumerate() {
            old[i] = self.model.get_real(vr);
            if let Err(e) = self.model.set_real(vr, x) {
                for j in (0..i).rev() {
                    let _ = self.model.set_real(vrs[j], old[j]);
                }
                return self.model_failed(call, e, false);
            }
        }
        Status::Ok
    }

    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Status {
        let call = Call::GetInteger;
        if let Err(s) = self.enter(call) {
            return s;
        }
        for (i, &vr) in vrs.iter().enumerate() {
            if self.variable(ScalarType::Integer, vr).is_none() {
                return self.refuse(call, format_args!("unknown Integer value reference {vr}"));
            }
            match self.model.get_integer(vr) {
                Ok(x) => out[i] = x,
                Err(e) => return self.model_failed(call, e, false),
            }
        }
        Status::Ok
    }

    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Status {
        let call = Call::SetInteger;
        if let Err(s) = self.enter(call) {
            return s;
        }
        for (&vr, &x) in vrs.iter().zip(values) {
            let v = match self.check_set(call, ScalarType::Integer, vr) {
                Ok(v) => v,
                Err(s) => return s,
            };
            if let Err(s) = self.check_bounds(call, v, x as f64) {
                return s;
            }
        }
        for (&vr, &x) in vrs.iter().zip(values) {
            if let Err(e) = self.model.set_integer(vr, x) {
                return self.model_failed(call, e, false);
            }
        }
        Status::Ok
    }

    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [i32]) -> Status {
        let call = Call::GetBoolean;
        if let Err(s) = self.enter(call) {
            return s;
        }
        for (i, &vr) in vrs.iter().enumerate() {
            if self.variable(ScalarType::Boolean, vr).is_none() {
                return self.refuse(call, format_args!("unknown Boolean value reference {vr}"));
            }
            match self.model.get_boolean(vr) {
                Ok(x) => out[i] = x as i32,
                Err(e) => return self.model_failed(call, e, false),
            }
        }
        Status::Ok
    }

    /// `fmi2SetBoolean`; any non-zero value is true.
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[i32]) -> Status {
        let call = Call::SetBoolean;
        if let Err(s) = self.enter(call) {
            return s;
        }
        for &vr in vrs {
            if let Err(s) = self.check_set(call, ScalarType::Boolean, vr) {
                return s;
            }
        }
        for (&vr, &x) in vrs.iter().zip(values) {
            if let Err(e) = self.model.set_boolean(vr, x != 0) {
                return self.model_failed(call, e, false);
            }
        }
        Status::Ok
    }

    /// `fmi2GetString`: the returned pointers stay valid until the next
    /// `fmi2GetString`, `fmi2Reset` or `fmi2FreeInstance` on this instance.
    pub fn get_string(&mut self, vrs: &[u32], out: &mut [*const c_char]) -> Status {
        let call = Call::GetString;
        if let Err(s) = self.enter(call) {
            return s;
        }
        for &vr in vrs {
            if self.variable(ScalarType::String, vr).is_none() {
                return self.refuse(call, format_args!("unknown String value reference {vr}"));
            }
        }
        self.strings.clear();
        for &vr in vrs {
            match self.model.get_string(vr) {
                Ok(s) => {
                    let c = CString::new(s)
                        .unwrap_or_else(|_| CString::new(s.replace('\0', "?")).unwrap_or_default());
                    self.strings.push(c);
                }
                Err(e) => return self.model_failed(call, e, false),
            }
        }
        for (o, s) in out.iter_mut().zip(&self.strings) {
            *o = s.as_ptr();
        }
        Status::Ok
    }

    /// `fmi2SetString` with values already converted (`None`: the host
    /// passed NULL or non-UTF-8 at that position).
    pub fn set_string(&mut self, vrs: &[u32], values: &[Option<&str>]) -> Status {
        let call = Call::SetString;
        if let Err(s) = self.enter(call) {
            return s;
        }
        for (&vr, x) in vrs.iter().zip(values) {
            let v = match self.check_set(call, ScalarType::String, vr) {
                Ok(v) => v,
                Err(s) => return s,
            };
            if x.is_none() {
                return self.refuse(
                    call,
                    format_args!("value for '{}' (vr {vr}) is NULL or not UTF-8", v.name),
                );
            }
        }
        for (&vr, x) in vrs.iter().zip(values) {
            if let Err(e) = self.model.set_string(vr, x.unwrap_or("")) {
                return self.model_failed(call, e, false);
            }
        }
        Status::Ok
    }

    /// Start value of a variable, for models that want the table's value.
    pub fn start_value(&self, t: ScalarType, vr: u32) -> Option<&Start> {
        self.variable(t, vr).and_then(|v| v.start.as_ref())
    }
}
