//! The value entry points: `fmi2Get{Real,Integer,Boolean,String}` and
//! `fmi2Set{Real,Integer,Boolean,String}`, each checking its arrays and forwarding to the
//! instance (safety contract: the parent module's).

use std::ffi::CStr;

use super::{slice, slice_mut, with_instance};
use crate::instance::Instance;
use crate::model::Model;
use crate::state::Call;
use crate::sys;

macro_rules! getter {
    ($name:ident, $call:expr, $t:ty, $method:ident) => {
        /// # Safety
        /// Module contract; `vr` and `value` are NULL or hold `nvr`
        /// elements, `value` not aliased.
        pub unsafe fn $name<M: Model>(
            c: sys::fmi2Component,
            vr: *const sys::fmi2ValueReference,
            nvr: usize,
            value: *mut $t,
        ) -> sys::fmi2Status {
            let call = $call;
            let body = |inst: &mut Instance<M>| {
                // SAFETY: `vr` is NULL or holds `nvr` elements (contract).
                let vrs = match unsafe { slice(inst, call, "vr", vr, ("nvr", nvr)) } {
                    Ok(s) => s,
                    Err(s) => return s,
                };
                // SAFETY: `value` is NULL or holds `nvr` writable,
                // unaliased elements (contract).
                let out = match unsafe { slice_mut(inst, call, "value", value, ("nvr", nvr)) } {
                    Ok(s) => s,
                    Err(s) => return s,
                };
                inst.$method(vrs, out)
            };
            // SAFETY: `c` satisfies the module contract (forwarded).
            unsafe { with_instance::<M>(c, call, body) }
        }
    };
}

getter!(get_real, Call::GetReal, f64, get_real);
getter!(get_integer, Call::GetInteger, i32, get_integer);
getter!(get_boolean, Call::GetBoolean, i32, get_boolean);
getter!(get_string, Call::GetString, sys::fmi2String, get_string);

macro_rules! setter {
    ($name:ident, $call:expr, $t:ty, $method:ident) => {
        /// # Safety
        /// Module contract; `vr` and `value` are NULL or hold `nvr` elements.
        pub unsafe fn $name<M: Model>(
            c: sys::fmi2Component,
            vr: *const sys::fmi2ValueReference,
            nvr: usize,
            value: *const $t,
        ) -> sys::fmi2Status {
            let call = $call;
            let body = |inst: &mut Instance<M>| {
                // SAFETY: `vr` is NULL or holds `nvr` elements (contract).
                let vrs = match unsafe { slice(inst, call, "vr", vr, ("nvr", nvr)) } {
                    Ok(s) => s,
                    Err(s) => return s,
                };
                // SAFETY: `value` is NULL or holds `nvr` elements (contract).
                let vals = match unsafe { slice(inst, call, "value", value, ("nvr", nvr)) } {
                    Ok(s) => s,
                    Err(s) => return s,
                };
                inst.$method(vrs, vals)
            };
            // SAFETY: `c` satisfies the module contract (forwarded).
            unsafe { with_instance::<M>(c, call, body) }
        }
    };
}

setter!(set_real, Call::SetReal, f64, set_real);
setter!(set_integer, Call::SetInteger, i32, set_integer);
setter!(set_boolean, Call::SetBoolean, i32, set_boolean);

/// # Safety
/// Module contract; `vr` and `value` are NULL or hold `nvr` elements, each
/// string NULL or NUL-terminated.
pub unsafe fn set_string<M: Model>(
    c: sys::fmi2Component,
    vr: *const sys::fmi2ValueReference,
    nvr: usize,
    value: *const sys::fmi2String,
) -> sys::fmi2Status {
    let call = Call::SetString;
    let body = |inst: &mut Instance<M>| {
        // SAFETY: `vr` is NULL or holds `nvr` elements (contract).
        let vrs = match unsafe { slice(inst, call, "vr", vr, ("nvr", nvr)) } {
            Ok(s) => s,
            Err(s) => return s,
        };
        // SAFETY: `value` is NULL or holds `nvr` elements (contract).
        let vals = match unsafe { slice(inst, call, "value", value, ("nvr", nvr)) } {
            Ok(s) => s,
            Err(s) => return s,
        };
        let strs: Vec<Option<&str>> = vals
            .iter()
            .map(|&p| {
                if p.is_null() {
                    None
                } else {
                    // SAFETY: non-NULL and NUL-terminated (contract).
                    unsafe { CStr::from_ptr(p) }.to_str().ok()
                }
            })
            .collect();
        inst.set_string(vrs, &strs)
    };
    // SAFETY: `c` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(c, call, body) }
}
