//! `fmi2DoStep`, and the entry points this layer refuses while still consulting the state
//! table: `fmi2CancelStep` and the derivative calls (safety contract: the parent module's).

use super::with_instance;
use crate::instance::Instance;
use crate::model::Model;
use crate::state::Call;
use crate::sys;

/// # Safety
/// Module contract.
pub unsafe fn do_step<M: Model>(
    c: sys::fmi2Component,
    current_communication_point: f64,
    communication_step_size: f64,
    no_set_fmu_state_prior: sys::fmi2Boolean,
) -> sys::fmi2Status {
    let body = |inst: &mut Instance<M>| {
        inst.do_step(
            current_communication_point,
            communication_step_size,
            no_set_fmu_state_prior != 0,
        )
    };
    // SAFETY: `c` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(c, Call::DoStep, body) }
}

/// Entry points this layer never supports; the state table is still
/// consulted so that the refusal names the right problem.
///
/// # Safety
/// Module contract (no other argument is touched).
unsafe fn unsupported<M: Model>(c: sys::fmi2Component, call: Call, why: &str) -> sys::fmi2Status {
    // SAFETY: `c` satisfies the module contract (forwarded).
    unsafe {
        with_instance::<M>(c, call, |inst: &mut Instance<M>| {
            inst.unsupported(call, why)
        })
    }
}

/// `fmi2CancelStep` (no asynchronous steps).
///
/// # Safety
/// Module contract.
pub unsafe fn cancel_step<M: Model>(c: sys::fmi2Component) -> sys::fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { unsupported::<M>(c, Call::CancelStep, "no asynchronous step is in progress") }
}

/// `fmi2GetDirectionalDerivative` (providesDirectionalDerivative = false).
///
/// # Safety
/// Module contract; the arrays are not touched.
#[allow(clippy::too_many_arguments)]
pub unsafe fn get_directional_derivative<M: Model>(
    c: sys::fmi2Component,
    _v_unknown_ref: *const sys::fmi2ValueReference,
    _n_unknown: usize,
    _v_known_ref: *const sys::fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const f64,
    _dv_unknown: *mut f64,
) -> sys::fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        unsupported::<M>(
            c,
            Call::GetDirectionalDerivative,
            "providesDirectionalDerivative = false",
        )
    }
}

/// `fmi2SetRealInputDerivatives` (canInterpolateInputs = false: the master
/// must not call it; refused with fmi2Error).
///
/// # Safety
/// Module contract; the arrays are not touched.
pub unsafe fn set_real_input_derivatives<M: Model>(
    c: sys::fmi2Component,
    _vr: *const sys::fmi2ValueReference,
    _nvr: usize,
    _order: *const i32,
    _value: *const f64,
) -> sys::fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        unsupported::<M>(
            c,
            Call::SetRealInputDerivatives,
            "canInterpolateInputs = false",
        )
    }
}

/// `fmi2GetRealOutputDerivatives` (maxOutputDerivativeOrder = 0).
///
/// # Safety
/// Module contract; the arrays are not touched.
pub unsafe fn get_real_output_derivatives<M: Model>(
    c: sys::fmi2Component,
    _vr: *const sys::fmi2ValueReference,
    _nvr: usize,
    _order: *const i32,
    _value: *mut f64,
) -> sys::fmi2Status {
    // SAFETY: forwarded contract.
    unsafe {
        unsupported::<M>(
            c,
            Call::GetRealOutputDerivatives,
            "maxOutputDerivativeOrder = 0",
        )
    }
}
