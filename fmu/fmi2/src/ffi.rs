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

use std::any::Any;
use std::ffi::{c_char, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::sys;

use crate::instance::{Instance, Status, INSTANCE_MAGIC};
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

/// An FMU state object handed to the host as `fmi2FMUstate`.
pub(crate) struct FmuStateBox {
    magic: u64,
    blob: Vec<u8>,
}

const FMUSTATE_MAGIC: u64 = 0x4d46_5246_4d55_3253;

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
unsafe fn with_instance<M: Model>(
    c: sys::fmi2Component,
    call: Call,
    f: impl FnOnce(&mut Instance<M>) -> Status,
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
            let _ = catch_unwind(AssertUnwindSafe(|| inst.poison(call, msg)));
            to_sys(Status::Fatal)
        }
    }
}

/// A slice from a C array, or `Err` after logging when it is NULL with a
/// non-zero length or absurdly long.
///
/// # Safety
/// If non-NULL, `ptr` points to at least `n` valid `T`.
unsafe fn slice<'a, T, M: Model>(
    inst: &Instance<M>,
    call: Call,
    what: &str,
    ptr: *const T,
    n: usize,
) -> Result<&'a [T], Status> {
    if n == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(inst.refuse(call, format_args!("{what} is NULL with nvr = {n}")));
    }
    if n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(inst.refuse(call, format_args!("nvr = {n} is too large")));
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
unsafe fn slice_mut<'a, T, M: Model>(
    inst: &Instance<M>,
    call: Call,
    what: &str,
    ptr: *mut T,
    n: usize,
) -> Result<&'a mut [T], Status> {
    if n == 0 {
        return Ok(&mut []);
    }
    if ptr.is_null() {
        return Err(inst.refuse(call, format_args!("{what} is NULL with nvr = {n}")));
    }
    if n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(inst.refuse(call, format_args!("nvr = {n} is too large")));
    }
    // SAFETY: as for `slice`, plus the host's promise of exclusive access.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
}

/// # Safety
/// `p` is NULL or a NUL-terminated string.
unsafe fn cstr_lossy<'a>(p: *const c_char) -> Option<std::borrow::Cow<'a, str>> {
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
        match Instance::<M>::new(&name, &guid, res.as_deref(), logger.clone()) {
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
            .log(LogStatus::Ok, "logCalls", "fmi2FreeInstance");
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
        let cats = match unsafe { slice(inst, call, "categories", categories, n) } {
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
                let vrs = match unsafe { slice(inst, call, "vr", vr, nvr) } {
                    Ok(s) => s,
                    Err(s) => return s,
                };
                // SAFETY: `value` is NULL or holds `nvr` writable,
                // unaliased elements (contract).
                let out = match unsafe { slice_mut(inst, call, "value", value, nvr) } {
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
                let vrs = match unsafe { slice(inst, call, "vr", vr, nvr) } {
                    Ok(s) => s,
                    Err(s) => return s,
                };
                // SAFETY: `value` is NULL or holds `nvr` elements (contract).
                let vals = match unsafe { slice(inst, call, "value", value, nvr) } {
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
        let vrs = match unsafe { slice(inst, call, "vr", vr, nvr) } {
            Ok(s) => s,
            Err(s) => return s,
        };
        // SAFETY: `value` is NULL or holds `nvr` elements (contract).
        let vals = match unsafe { slice(inst, call, "value", value, nvr) } {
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

/// Validates an `fmi2FMUstate` handle.
///
/// # Safety
/// `s` is NULL or a handle returned by this library and not yet freed.
unsafe fn state_box<'a>(s: sys::fmi2FMUstate) -> Option<&'a mut FmuStateBox> {
    if s.is_null() {
        return None;
    }
    let p = s as *mut FmuStateBox;
    // SAFETY: by contract a live, aligned Box<FmuStateBox>; the magic is a
    // best-effort guard against foreign or freed handles.
    let ok = unsafe { std::ptr::addr_of!((*p).magic).read() } == FMUSTATE_MAGIC;
    // SAFETY: live and, by contract, not used concurrently.
    ok.then(|| unsafe { &mut *p })
}

fn new_state_handle(blob: Vec<u8>) -> sys::fmi2FMUstate {
    Box::into_raw(Box::new(FmuStateBox {
        magic: FMUSTATE_MAGIC,
        blob,
    })) as *mut c_void
}

/// # Safety
/// Module contract; `state` is NULL or writable; `*state` is NULL or a
/// handle from this library (then it is overwritten in place, as the
/// standard prescribes).
pub unsafe fn get_fmu_state<M: Model>(
    c: sys::fmi2Component,
    state: *mut sys::fmi2FMUstate,
) -> sys::fmi2Status {
    let call = Call::GetFMUstate;
    let body = |inst: &mut Instance<M>| {
        if state.is_null() {
            return inst.refuse(call, format_args!("FMUstate is NULL"));
        }
        // SAFETY: non-NULL and readable (contract).
        let existing = unsafe { state.read() };
        if existing.is_null() {
            let mut blob = Vec::new();
            let s = inst.save_state(call, &mut blob);
            if s == Status::Ok {
                // SAFETY: non-NULL and writable (contract).
                unsafe { state.write(new_state_handle(blob)) };
            }
            return s;
        }
        // SAFETY: a non-NULL `*state` is a handle of ours (contract).
        match unsafe { state_box(existing) } {
            Some(b) => inst.save_state(call, &mut b.blob),
            None => inst.refuse(
                call,
                format_args!("*FMUstate is not NULL and not an FMU state of this FMU"),
            ),
        }
    };
    // SAFETY: `c` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(c, call, body) }
}

/// # Safety
/// Module contract; `state` is NULL or a handle from this library.
pub unsafe fn set_fmu_state<M: Model>(
    c: sys::fmi2Component,
    state: sys::fmi2FMUstate,
) -> sys::fmi2Status {
    let call = Call::SetFMUstate;
    let body = |inst: &mut Instance<M>| {
        // SAFETY: `state` is NULL or a handle of ours (contract).
        match unsafe { state_box(state) } {
            Some(b) => inst.restore_state(&b.blob),
            None => {
                if let Err(s) = inst.check_call(call) {
                    return s;
                }
                inst.refuse(
                    call,
                    format_args!("FMUstate is NULL or not an FMU state of this FMU"),
                )
            }
        }
    };
    // SAFETY: `c` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(c, call, body) }
}

/// # Safety
/// Module contract; `state` is NULL or writable, `*state` NULL or a handle.
pub unsafe fn free_fmu_state<M: Model>(
    c: sys::fmi2Component,
    state: *mut sys::fmi2FMUstate,
) -> sys::fmi2Status {
    let call = Call::FreeFMUstate;
    let body = |inst: &mut Instance<M>| {
        if let Err(s) = inst.check_call(call) {
            return s;
        }
        if state.is_null() {
            return Status::Ok; // the standard: a NULL state is ignored
        }
        // SAFETY: non-NULL and readable (contract).
        let handle = unsafe { state.read() };
        if handle.is_null() {
            return Status::Ok;
        }
        // SAFETY: a non-NULL `*state` is a handle of ours (contract).
        match unsafe { state_box(handle) } {
            Some(b) => {
                b.magic = 0;
                // SAFETY: `b` is the Box leaked by `new_state_handle`,
                // reconstructed once (magic cleared to catch a double free).
                drop(unsafe { Box::from_raw(b as *mut FmuStateBox) });
                // SAFETY: non-NULL and writable (contract).
                unsafe { state.write(std::ptr::null_mut()) };
                Status::Ok
            }
            None => inst.refuse(
                call,
                format_args!("*FMUstate is not an FMU state of this FMU"),
            ),
        }
    };
    // SAFETY: `c` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(c, call, body) }
}

/// # Safety
/// Module contract; `size` NULL or writable; `state` NULL or a handle.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: sys::fmi2Component,
    state: sys::fmi2FMUstate,
    size: *mut usize,
) -> sys::fmi2Status {
    let call = Call::SerializedFMUstateSize;
    let body = |inst: &mut Instance<M>| {
        if let Err(s) = inst.check_call(call) {
            return s;
        }
        if size.is_null() {
            return inst.refuse(call, format_args!("size is NULL"));
        }
        // SAFETY: `state` is NULL or a handle of ours (contract).
        match unsafe { state_box(state) } {
            Some(b) => {
                // SAFETY: non-NULL and writable (contract).
                unsafe { size.write(b.blob.len()) };
                Status::Ok
            }
            None => inst.refuse(
                call,
                format_args!("FMUstate is NULL or not an FMU state of this FMU"),
            ),
        }
    };
    // SAFETY: `c` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(c, call, body) }
}

/// # Safety
/// Module contract; `out` NULL or `size` writable bytes; `state` NULL or a
/// handle.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: sys::fmi2Component,
    state: sys::fmi2FMUstate,
    out: *mut sys::fmi2Byte,
    size: usize,
) -> sys::fmi2Status {
    let call = Call::SerializeFMUstate;
    let body = |inst: &mut Instance<M>| {
        if let Err(s) = inst.check_call(call) {
            return s;
        }
        // SAFETY: `state` is NULL or a handle of ours (contract).
        let Some(b) = (unsafe { state_box(state) }) else {
            return inst.refuse(
                call,
                format_args!("FMUstate is NULL or not an FMU state of this FMU"),
            );
        };
        if size < b.blob.len() {
            return inst.refuse(
                call,
                format_args!(
                    "size = {size} is smaller than the serialized size {}",
                    b.blob.len()
                ),
            );
        }
        // SAFETY: `out` is NULL or has `size` >= blob length writable bytes
        // (contract), not aliasing the blob (which is ours).
        let dst =
            match unsafe { slice_mut(inst, call, "serializedState", out as *mut u8, b.blob.len()) }
            {
                Ok(d) => d,
                Err(s) => return s,
            };
        dst.copy_from_slice(&b.blob);
        Status::Ok
    };
    // SAFETY: `c` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(c, call, body) }
}

/// # Safety
/// Module contract; `data` NULL or `size` readable bytes; `state` NULL or
/// writable (its previous content is ignored).
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: sys::fmi2Component,
    data: *const sys::fmi2Byte,
    size: usize,
    state: *mut sys::fmi2FMUstate,
) -> sys::fmi2Status {
    let call = Call::DeSerializeFMUstate;
    let body = |inst: &mut Instance<M>| {
        if let Err(s) = inst.check_call(call) {
            return s;
        }
        if state.is_null() {
            return inst.refuse(call, format_args!("FMUstate is NULL"));
        }
        if data.is_null() {
            return inst.refuse(call, format_args!("serializedState is NULL"));
        }
        // SAFETY: `data` is non-NULL with `size` readable bytes (contract).
        let bytes = match unsafe { slice(inst, call, "serializedState", data as *const u8, size) } {
            Ok(b) => b,
            Err(s) => return s,
        };
        let s = inst.check_blob(call, bytes);
        if s != Status::Ok {
            return s;
        }
        // Always a new state object: the standard does not define reuse of
        // `*state` here, and hosts may leave garbage in it.
        // SAFETY: non-NULL and writable (contract).
        unsafe { state.write(new_state_handle(bytes.to_vec())) };
        Status::Ok
    };
    // SAFETY: `c` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(c, call, body) }
}
