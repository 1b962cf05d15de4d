//! The FMI 3.0 value calls: `fmi3Get{Float64,Int32,Boolean,String}` and
//! `fmi3Set{Float64,Int32,Boolean,String}` (safety contract: the parent module's). Each checks,
//! in order, the state (through its 2.0 call's row), the value references and `nValues`
//! against the FMI 3.0 variables, then the values array, and then runs the 2.0 call on the
//! expanded scalar value references. A refused call changes nothing and writes nothing.

use std::ffi::CStr;

use model_description::ScalarType;
use modelfree_fmi3_sys as sys3;

use super::with_arrays;
use crate::ffi::{slice, slice_mut, with_instance};
use crate::fmi3::{Arrays, ValueMap};
use crate::instance::{Instance, Status};
use crate::model::Model;
use crate::state::Call;

/// The state check, then `vr` (NULL only with `nvr` = 0) expanded into `arrays.vrs`.
///
/// # Safety
/// `vr` is NULL or holds `nvr` value references.
unsafe fn expand<M: Model>(
    inst: &Instance<M>,
    arrays: &mut Arrays,
    call: Call,
    ty: ScalarType,
    vr: *const sys3::fmi3ValueReference,
    nvr: usize,
    n_values: usize,
) -> Result<(), Status> {
    inst.check_call(call)?;
    // SAFETY: `vr` is NULL or holds `nvr` elements (contract).
    let vrs = unsafe { slice(inst, call, "valueReferences", vr, ("nValueReferences", nvr)) }?;
    arrays.vrs.clear();
    arrays
        .map
        .expand(ty, vrs, n_values, &mut arrays.vrs)
        .map_err(|e| inst.refuse(call, format_args!("{e}; nothing was read or written")))
}

/// The frame of every value call: the instance (panics caught), its arrays, the state check and
/// `vr` expanded into `arrays.vrs` ([`expand`]), then `f`.
///
/// # Safety
/// Module contract; `vr` is NULL or holds `nvr` value references.
#[allow(clippy::too_many_arguments)]
unsafe fn value_call<M: Model>(
    instance: sys3::fmi3Instance,
    call: Call,
    ty: ScalarType,
    vr: *const sys3::fmi3ValueReference,
    nvr: usize,
    n_values: usize,
    f: impl FnOnce(&mut Instance<M>, &mut Arrays) -> Status,
) -> sys3::fmi3Status {
    let body = |inst: &mut Instance<M>| {
        with_arrays(inst, call, |inst, a| {
            // SAFETY: `vr` as the contract says.
            match unsafe { expand(inst, a, call, ty, vr, nvr, n_values) } {
                Ok(()) => f(inst, a),
                Err(s) => s,
            }
        })
    };
    // SAFETY: `instance` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(instance, call, body) }
}

macro_rules! number_getter {
    ($name:ident, $call:expr, $ty:expr, $t:ty, $read:expr) => {
        /// # Safety
        /// Module contract; `valueReferences` NULL or `nValueReferences` long, `values` NULL
        /// or `nValues` writable and not aliased.
        pub unsafe fn $name<M: Model>(
            instance: sys3::fmi3Instance,
            vr: *const sys3::fmi3ValueReference,
            nvr: usize,
            values: *mut $t,
            n_values: usize,
        ) -> sys3::fmi3Status {
            let f = |inst: &mut Instance<M>, a: &mut Arrays| {
                // SAFETY: `values` is NULL or holds `n_values` writable elements.
                match unsafe { slice_mut(inst, $call, "values", values, ("nValues", n_values)) } {
                    Ok(out) => $read(inst, &a.vrs, out),
                    Err(s) => s,
                }
            };
            // SAFETY: forwarded contract.
            unsafe { value_call(instance, $call, $ty, vr, nvr, n_values, f) }
        }
    };
}

/// fmi2GetReal over `vrs`, with `time` ([`ValueMap::TIME`]) read from the instance: the 2.0
/// calls run on the stretches between its occurrences, so nothing is allocated.
fn get_real_and_time<M: Model>(inst: &mut Instance<M>, vrs: &[u32], out: &mut [f64]) -> Status {
    let mut worst = Status::Ok;
    let mut from = 0;
    for end in (0..=vrs.len()).filter(|&i| i == vrs.len() || vrs[i] == ValueMap::TIME) {
        if from < end {
            let s = inst.get_real(&vrs[from..end], &mut out[from..end]);
            if s > Status::Warning {
                return s;
            }
            worst = worst.max(s);
        }
        if end < vrs.len() {
            out[end] = inst.time();
        }
        from = end + 1;
    }
    worst
}

macro_rules! number_setter {
    ($name:ident, $call:expr, $ty:expr, $t:ty, $method:ident) => {
        /// # Safety
        /// Module contract; `valueReferences` NULL or `nValueReferences` long, `values` NULL
        /// or `nValues` long.
        pub unsafe fn $name<M: Model>(
            instance: sys3::fmi3Instance,
            vr: *const sys3::fmi3ValueReference,
            nvr: usize,
            values: *const $t,
            n_values: usize,
        ) -> sys3::fmi3Status {
            let f = |inst: &mut Instance<M>, a: &mut Arrays| {
                // SAFETY: `values` is NULL or holds `n_values` elements.
                match unsafe { slice(inst, $call, "values", values, ("nValues", n_values)) } {
                    Ok(_) if a.vrs.contains(&ValueMap::TIME) => inst.refuse(
                        $call,
                        format_args!(
                            "value reference 0 is time, the independent variable, which no \
                             call sets; nothing was written"
                        ),
                    ),
                    Ok(vals) => inst.$method(&a.vrs, vals),
                    Err(s) => s,
                }
            };
            // SAFETY: forwarded contract.
            unsafe { value_call(instance, $call, $ty, vr, nvr, n_values, f) }
        }
    };
}

number_getter!(
    get_float64,
    Call::GetReal,
    ScalarType::Real,
    f64,
    get_real_and_time
);
number_getter!(
    get_int32,
    Call::GetInteger,
    ScalarType::Integer,
    i32,
    Instance::get_integer
);
number_getter!(
    get_string,
    Call::GetString,
    ScalarType::String,
    sys3::fmi3String,
    Instance::get_string
);
number_setter!(set_float64, Call::SetReal, ScalarType::Real, f64, set_real);
number_setter!(
    set_int32,
    Call::SetInteger,
    ScalarType::Integer,
    i32,
    set_integer
);

/// `fmi3GetBoolean`: the 2.0 integers of the call, written as C `bool`s once all are read.
///
/// # Safety
/// Module contract, as [`get_float64`].
pub unsafe fn get_boolean<M: Model>(
    instance: sys3::fmi3Instance,
    vr: *const sys3::fmi3ValueReference,
    nvr: usize,
    values: *mut sys3::fmi3Boolean,
    n_values: usize,
) -> sys3::fmi3Status {
    let call = Call::GetBoolean;
    let f = |inst: &mut Instance<M>, a: &mut Arrays| {
        // SAFETY: `values` is NULL or holds `n_values` writable elements.
        let out = match unsafe { slice_mut(inst, call, "values", values, ("nValues", n_values)) } {
            Ok(out) => out,
            Err(s) => return s,
        };
        a.flags.clear();
        a.flags.resize(n_values, 0);
        let s = inst.get_boolean(&a.vrs, &mut a.flags);
        if s <= Status::Warning {
            for (o, &f) in out.iter_mut().zip(&a.flags) {
                *o = f != 0;
            }
        }
        s
    };
    // SAFETY: forwarded contract.
    unsafe { value_call(instance, call, ScalarType::Boolean, vr, nvr, n_values, f) }
}

/// `fmi3SetBoolean`. The host's bytes are read as bytes (any non-zero is true), not as Rust
/// `bool`s, for which any byte but 0 and 1 would be undefined behaviour.
///
/// # Safety
/// Module contract, as [`set_float64`].
pub unsafe fn set_boolean<M: Model>(
    instance: sys3::fmi3Instance,
    vr: *const sys3::fmi3ValueReference,
    nvr: usize,
    values: *const sys3::fmi3Boolean,
    n_values: usize,
) -> sys3::fmi3Status {
    let call = Call::SetBoolean;
    let f = |inst: &mut Instance<M>, a: &mut Arrays| {
        // SAFETY: `values` is NULL or holds `n_values` one-byte elements.
        let bytes = match unsafe {
            slice(
                inst,
                call,
                "values",
                values as *const u8,
                ("nValues", n_values),
            )
        } {
            Ok(b) => b,
            Err(s) => return s,
        };
        a.flags.clear();
        a.flags.extend(bytes.iter().map(|&b| i32::from(b != 0)));
        inst.set_boolean(&a.vrs, &a.flags)
    };
    // SAFETY: forwarded contract.
    unsafe { value_call(instance, call, ScalarType::Boolean, vr, nvr, n_values, f) }
}

/// `fmi3SetString`.
///
/// # Safety
/// Module contract, as [`set_float64`]; each string NULL or NUL-terminated.
pub unsafe fn set_string<M: Model>(
    instance: sys3::fmi3Instance,
    vr: *const sys3::fmi3ValueReference,
    nvr: usize,
    values: *const sys3::fmi3String,
    n_values: usize,
) -> sys3::fmi3Status {
    let call = Call::SetString;
    let f = |inst: &mut Instance<M>, a: &mut Arrays| {
        // SAFETY: `values` is NULL or holds `n_values` elements.
        let vals = match unsafe { slice(inst, call, "values", values, ("nValues", n_values)) } {
            Ok(v) => v,
            Err(s) => return s,
        };
        let strs: Vec<Option<&str>> = vals
            .iter()
            // SAFETY: each is NULL or NUL-terminated (contract).
            .map(|&p| (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_str().ok()))
            .map(Option::flatten)
            .collect();
        inst.set_string(&a.vrs, &strs)
    };
    // SAFETY: forwarded contract.
    unsafe { value_call(instance, call, ScalarType::String, vr, nvr, n_values, f) }
}
