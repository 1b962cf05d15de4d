//! The status entry points: `fmi2GetStatus` and `fmi2Get{Real,Integer,Boolean,String}Status`,
//! writing the instance's answer through the host's pointer (safety contract: the parent
//! module's).

use super::{to_sys, with_instance};
use crate::instance::{Instance, Status};
use crate::model::Model;
use crate::state::Call;
use crate::sys;

macro_rules! status_getter {
    ($name:ident, $call:expr, $t:ty, $method:ident, $conv:expr) => {
        /// # Safety
        /// Module contract; `value` is NULL or writable.
        pub unsafe fn $name<M: Model>(
            c: sys::fmi2Component,
            kind: sys::fmi2StatusKind,
            value: *mut $t,
        ) -> sys::fmi2Status {
            let call = $call;
            let body = |inst: &mut Instance<M>| {
                if value.is_null() {
                    return inst.refuse(call, format_args!("value is NULL"));
                }
                match inst.$method(kind as u32) {
                    Ok(v) => {
                        #[allow(clippy::redundant_closure_call)]
                        let x: $t = ($conv)(v);
                        // SAFETY: non-NULL and writable (contract).
                        unsafe { value.write(x) };
                        Status::Ok
                    }
                    Err(s) => s,
                }
            };
            // SAFETY: `c` satisfies the module contract (forwarded).
            unsafe { with_instance::<M>(c, call, body) }
        }
    };
}

status_getter!(
    get_status,
    Call::GetStatus,
    sys::fmi2Status,
    get_status,
    |s: Status| to_sys(s)
);
status_getter!(
    get_real_status,
    Call::GetRealStatus,
    f64,
    get_real_status,
    |x: f64| x
);
status_getter!(
    get_integer_status,
    Call::GetIntegerStatus,
    i32,
    get_integer_status,
    |x: i32| x
);
status_getter!(
    get_boolean_status,
    Call::GetBooleanStatus,
    i32,
    get_boolean_status,
    |b: bool| b as i32
);
status_getter!(
    get_string_status,
    Call::GetStringStatus,
    sys::fmi2String,
    get_string_status,
    |_: ()| std::ptr::null()
);
