//! The C boundary: generic implementations of every FMI 2.0 function.
//!
//! [`export_fmi2!`](crate::export_fmi2) emits `#[no_mangle] extern "C"`
//! functions that only forward to these. Each one
//! * returns `fmi2Error` for a NULL or foreign instance pointer;
//! * converts (pointer, length) pairs to slices after checking them, and
//!   refuses NULL arrays with a non-zero length;
//! * runs the instance code under `catch_unwind`: a panic never crosses the
//!   boundary, it poisons the instance (state Fatal) and returns `fmi2Fatal`.
//!
//! Safety contract shared by all functions here (the FMI 2.0 standard's own
//! contract on the host): `c` is NULL or a pointer returned by
//! `fmi2Instantiate` of this library and not yet freed; every non-NULL array
//! holds at least the stated number of elements; strings are NUL-terminated;
//! calls for one instance are not made concurrently.
//!
//! This file: the contract, the pointer and slice checks every entry point
//! uses, and the calls of the life cycle (instantiate, free, debug logging,
//! setup, initialization, terminate, reset). The other families are in its
//! sub-modules, re-exported here so that [`export_fmi2!`](crate::export_fmi2)
//! names them all as `ffi::<call>`: `values` (fmi2Get*/fmi2Set*), `step`
//! (fmi2DoStep and the refused step and derivative calls), `status`
//! (fmi2Get*Status), `snapshot` (FMU state: get, set, free, serialize).

mod snapshot;
mod status;
mod step;
mod values;

pub use snapshot::{
    deserialize_fmu_state, free_fmu_state, get_fmu_state, serialize_fmu_state,
    serialized_fmu_state_size, set_fmu_state,
};
pub use status::{
    get_boolean_status, get_integer_status, get_real_status, get_status, get_string_status,
};
pub use step::{
    cancel_step, do_step, get_directional_derivative, get_real_output_derivatives,
    set_real_input_derivatives,
};
pub use values::{
    get_boolean, get_integer, get_real, get_string, set_boolean, set_integer, set_real, set_string,
};

use std::any::Any;
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::sys;

use crate::instance::{Instance, ResourceLocation, Status, INSTANCE_MAGIC};
use crate::logger::{LogStatus, Logger};
use crate::model::Model;
use crate::state::Call;

/// The logger callback type with the `Option` removed.
pub type LoggerFn = unsafe extern "C" fn(
    sys::fmi2ComponentEnvironment,
    sys::fmi2String,
    sys::fmi2Status,
    sys::fmi2String,
    sys::fmi2String,
    ...
);

fn to_sys(s: Status) -> sys::fmi2Status {
    s as u32 as sys::fmi2Status
}

fn panic_message(p: &(dyn Any + Send)) -> &str {
    if let Some(s) = p.downcast_ref::<&str>() {
        s
    } else if let Some(s) = p.downcast_ref::<String>() {
        s
    } else {
        "unknown panic payload"
    }
}

/// # Safety
/// `c` must satisfy the module contract.
unsafe fn instance_ptr<M: Model>(c: sys::fmi2Component) -> Option<*mut Instance<M>> {
    if c.is_null() {
        return None;
    }
    let p = c as *mut Instance<M>;
    // SAFETY: by the module contract a non-NULL `c` came from our
    // fmi2Instantiate (a live, aligned Box<Instance<M>>); reading the magic
    // is a best-effort guard against hosts passing stale/foreign pointers.
    let magic = unsafe { std::ptr::addr_of!((*p).magic).read() };
    (magic == INSTANCE_MAGIC).then_some(p)
}

/// Runs `f` on the instance, catching panics.
///
/// # Safety
/// `c` must satisfy the module contract.
pub(crate) unsafe fn with_instance<M: Model>(
    c: sys::fmi2Component,
    call: Call,
    f: impl FnOnce(&mut Instance<M>) -> Status,
) -> sys::fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { guarded(c, f, |inst: &Instance<M>| inst.name(call)) }
}

/// [`with_instance`] for a function named as it is (an FMI 3.0 function with no 2.0 call).
///
/// # Safety
/// `c` must satisfy the module contract.
pub(crate) unsafe fn with_instance_as<M: Model>(
    c: sys::fmi2Component,
    function: &'static str,
    f: impl FnOnce(&mut Instance<M>) -> Status,
) -> sys::fmi2Status {
    // SAFETY: forwarded contract.
    unsafe { guarded(c, f, |_: &Instance<M>| function) }
}

/// # Safety
/// `c` must satisfy the module contract.
unsafe fn guarded<M: Model>(
    c: sys::fmi2Component,
    f: impl FnOnce(&mut Instance<M>) -> Status,
    function: impl FnOnce(&Instance<M>) -> &'static str,
) -> sys::fmi2Status {
    // SAFETY: forwarded contract.
    let Some(p) = (unsafe { instance_ptr::<M>(c) }) else {
        return to_sys(Status::Error);
    };
    // SAFETY: `p` is a live instance and, by contract, not used concurrently,
    // so a unique reference for the duration of the call is sound.
    let r = catch_unwind(AssertUnwindSafe(|| f(unsafe { &mut *p })));
    match r {
        Ok(s) => to_sys(s),
        Err(payload) => {
            let msg = panic_message(payload.as_ref());
            // SAFETY: the reference created inside the closure is gone
            // (unwound); `p` is still the live instance.
            let inst = unsafe { &mut *p };
            let _ = catch_unwind(AssertUnwindSafe(|| {
                let name = function(inst);
                inst.poison(name, msg)
            }));
            to_sys(Status::Fatal)
        }
    }
}

/// A slice from a C array, or `Err` after logging when it is NULL with a
/// non-zero length or absurdly long.
///
/// # Safety
/// If non-NULL, `ptr` points to at least `n` valid `T`.
pub(crate) unsafe fn slice<'a, T, M: Model>(
    inst: &Instance<M>,
    call: Call,
    what: &str,
    ptr: *const T,
    (count, n): (&str, usize),
) -> Result<&'a [T], Status> {
    if n == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(inst.refuse(call, format_args!("{what} is NULL with {count} = {n}")));
    }
    if n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(inst.refuse(call, format_args!("{count} = {n} is too large")));
    }
    // SAFETY: non-NULL, length checked against isize::MAX; the host
    // guarantees `n` readable elements (FMI contract).
    Ok(unsafe { std::slice::from_raw_parts(ptr, n) })
}

/// Mutable variant of [`slice`].
///
/// # Safety
/// If non-NULL, `ptr` points to at least `n` writable `T` not aliased by any
/// other argument.
pub(crate) unsafe fn slice_mut<'a, T, M: Model>(
    inst: &Instance<M>,
    call: Call,
    what: &str,
    ptr: *mut T,
    (count, n): (&str, usize),
) -> Result<&'a mut [T], Status> {
    if n == 0 {
        return Ok(&mut []);
    }
    if ptr.is_null() {
        return Err(inst.refuse(call, format_args!("{what} is NULL with {count} = {n}")));
    }
    if n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(inst.refuse(call, format_args!("{count} = {n} is too large")));
    }
    // SAFETY: as for `slice`, plus the host's promise of exclusive access.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
}

/// # Safety
/// `p` is NULL or a NUL-terminated string.
pub(crate) unsafe fn cstr_lossy<'a>(p: *const c_char) -> Option<std::borrow::Cow<'a, str>> {
    if p.is_null() {
        None
    } else {
        // SAFETY: non-NULL and NUL-terminated by contract.
        Some(unsafe { CStr::from_ptr(p) }.to_string_lossy())
    }
}

pub fn get_types_platform() -> *const c_char {
    c"default".as_ptr()
}

pub fn get_version() -> *const c_char {
    c"2.0".as_ptr()
}

/// `fmi2Instantiate`.
///
/// # Safety
/// Pointer arguments are NULL or valid per the FMI 2.0 standard.
pub unsafe fn instantiate<M: Model>(
    instance_name: sys::fmi2String,
    fmu_type: sys::fmi2Type,
    guid: sys::fmi2String,
    resource_location: sys::fmi2String,
    functions: *const sys::fmi2CallbackFunctions,
    _visible: sys::fmi2Boolean,
    logging_on: sys::fmi2Boolean,
) -> sys::fmi2Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    // SAFETY: non-NULL and, by contract, a valid callback struct; copied so
    // that no pointer into host memory is kept.
    let cb: sys::fmi2CallbackFunctions = unsafe { std::ptr::read(functions) };
    let Some(log_fn) = cb.logger else {
        return std::ptr::null_mut();
    };
    let log_fn: LoggerFn = log_fn;
    // SAFETY: NULL or NUL-terminated by contract.
    let name = unsafe { cstr_lossy(instance_name) };
    let shown = match &name {
        Some(n) if !n.trim().is_empty() => n.to_string(),
        _ => "?".to_string(),
    };
    let logger = Logger::new(
        log_fn,
        cb.componentEnvironment,
        &shown,
        M::log_categories(),
        logging_on != 0,
    );
    let r = catch_unwind(AssertUnwindSafe(|| {
        let Some(name) = name.filter(|n| !n.trim().is_empty()) else {
            logger.error("fmi2Instantiate: instanceName is NULL or empty");
            return std::ptr::null_mut();
        };
        if fmu_type != sys::fmi2Type_fmi2CoSimulation {
            logger.log_fmt(
                LogStatus::Error,
                "logStatusError",
                format_args!(
                    "fmi2Instantiate: fmuType = {fmu_type} is not fmi2CoSimulation; this FMU supports co-simulation only"
                ),
            );
            return std::ptr::null_mut();
        }
        // SAFETY: NULL or NUL-terminated by contract.
        let guid = unsafe { cstr_lossy(guid) };
        let Some(guid) = guid.filter(|g| !g.trim().is_empty()) else {
            logger.error("fmi2Instantiate: fmuGUID is NULL or empty");
            return std::ptr::null_mut();
        };
        // SAFETY: NULL or NUL-terminated by contract.
        let res = unsafe { cstr_lossy(resource_location) };
        let res = res.as_deref().map(ResourceLocation::Uri);
        match Instance::<M>::new(&name, &guid, res, logger.clone()) {
            Some(inst) => Box::into_raw(Box::new(inst)) as sys::fmi2Component,
            None => std::ptr::null_mut(),
        }
    }));
    r.unwrap_or_else(|payload| {
        let msg = panic_message(payload.as_ref());
        let _ = catch_unwind(AssertUnwindSafe(|| {
            logger.log_fmt(
                LogStatus::Fatal,
                "logStatusFatal",
                format_args!("fmi2Instantiate: internal error (panic: {msg})"),
            )
        }));
        std::ptr::null_mut()
    })
}

/// `fmi2FreeInstance`.
///
/// # Safety
/// Module contract; `c` is not used by the host afterwards.
pub unsafe fn free_instance<M: Model>(c: sys::fmi2Component) {
    // SAFETY: forwarded contract.
    let Some(p) = (unsafe { instance_ptr::<M>(c) }) else {
        return;
    };
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: `p` is a live Box<Instance<M>> leaked by `instantiate`;
        // the magic is cleared first so a second free is detected.
        let inst = unsafe { &mut *p };
        inst.logger()
            .log(LogStatus::Ok, "logCalls", inst.name(Call::FreeInstance));
        inst.magic = 0;
        // SAFETY: reconstructs the Box exactly once (magic now cleared).
        drop(unsafe { Box::from_raw(p) });
    }));
}

/// # Safety
/// Module contract; `categories` is NULL or holds `n` strings.
pub unsafe fn set_debug_logging<M: Model>(
    c: sys::fmi2Component,
    logging_on: sys::fmi2Boolean,
    n: usize,
    categories: *const sys::fmi2String,
) -> sys::fmi2Status {
    let call = Call::SetDebugLogging;
    let body = |inst: &mut Instance<M>| {
        // SAFETY: `categories` is NULL or holds `n` pointers (contract).
        let cats = match unsafe { slice(inst, call, "categories", categories, ("nCategories", n)) }
        {
            Ok(s) => s,
            Err(s) => return s,
        };
        let mut names: Vec<&str> = Vec::with_capacity(cats.len());
        for (i, &p) in cats.iter().enumerate() {
            if p.is_null() {
                return inst.refuse(call, format_args!("categories[{i}] is NULL"));
            }
            // SAFETY: non-NULL and NUL-terminated (contract).
            match unsafe { CStr::from_ptr(p) }.to_str() {
                Ok(s) => names.push(s),
                Err(_) => return inst.refuse(call, format_args!("categories[{i}] is not UTF-8")),
            }
        }
        inst.set_debug_logging(logging_on != 0, &names)
    };
    // SAFETY: `c` satisfies the module contract (forwarded from the host).
    unsafe { with_instance::<M>(c, call, body) }
}

/// # Safety
/// Module contract.
pub unsafe fn setup_experiment<M: Model>(
    c: sys::fmi2Component,
    tolerance_defined: sys::fmi2Boolean,
    tolerance: f64,
    start_time: f64,
    stop_time_defined: sys::fmi2Boolean,
    stop_time: f64,
) -> sys::fmi2Status {
    let body = |inst: &mut Instance<M>| {
        inst.setup_experiment(
            (tolerance_defined != 0).then_some(tolerance),
            start_time,
            (stop_time_defined != 0).then_some(stop_time),
        )
    };
    // SAFETY: `c` satisfies the module contract (forwarded from the host).
    unsafe { with_instance::<M>(c, Call::SetupExperiment, body) }
}

macro_rules! simple {
    ($name:ident, $call:expr, $method:ident) => {
        /// # Safety
        /// Module contract.
        pub unsafe fn $name<M: Model>(c: sys::fmi2Component) -> sys::fmi2Status {
            // SAFETY: `c` satisfies the module contract (forwarded).
            unsafe { with_instance::<M>(c, $call, |inst: &mut Instance<M>| inst.$method()) }
        }
    };
}

simple!(
    enter_initialization_mode,
    Call::EnterInitializationMode,
    enter_initialization_mode
);
simple!(
    exit_initialization_mode,
    Call::ExitInitializationMode,
    exit_initialization_mode
);
simple!(terminate, Call::Terminate, terminate);
simple!(reset, Call::Reset, reset);
