//! The C boundary of FMI 3.0: generic implementations of the FMI 3.0 common and co-simulation
//! functions, over the same instance, state table, guards and panic catching as 2.0
//! ([`crate::ffi`]). [`export_fmi3!`](crate::export_fmi3) emits `#[no_mangle] extern "C"`
//! functions that only forward to these.
//!
//! What differs from 2.0, and is handled here:
//! * instantiation takes a native `resourcePath` and a log callback that may be NULL;
//! * value calls name FMI 3.0 (array) value references and give `nValues`: both are mapped
//!   onto the variable table's scalars ([`crate::fmi3::ValueMap`]) and checked first;
//! * `fmi3Boolean` is a one-byte C `bool`;
//! * `fmi3EnterInitializationMode` carries 2.0's `fmi2SetupExperiment` arguments;
//! * `fmi3DoStep` reports through four output pointers;
//! * every function this FMU does not support is refused with the reason of
//!   [`crate::fmi3::FMI3_CALLS`].
//!
//! Safety contract shared by all functions here (the FMI 3.0 standard's own contract on the
//! host, as [`crate::ffi`]'s is for 2.0): `instance` is NULL or a pointer returned by
//! `fmi3InstantiateCoSimulation` of this library and not yet freed; every non-NULL array holds
//! at least the stated number of elements; strings are NUL-terminated; calls for one instance
//! are not made concurrently.

mod values;

pub use values::{
    get_boolean, get_float64, get_int32, get_string, set_boolean, set_float64, set_int32,
    set_string,
};

use std::ffi::c_char;
use std::panic::{catch_unwind, AssertUnwindSafe};

use modelfree_fmi3_sys as sys3;

use crate::ffi::{self, cstr_lossy, with_instance, with_instance_as};
use crate::fmi3::{self, Arrays, Fmi3Call};
use crate::instance::{Instance, ResourceLocation, Status};
use crate::logger::{LogStatus, Logger};
use crate::model::Model;
use crate::state::{Call, State};

/// `fmi3GetVersion`.
pub fn get_version() -> *const c_char {
    sys3::fmi3Version.as_ptr() as *const c_char
}

/// `fmi3InstantiateCoSimulation`.
///
/// # Safety
/// Pointer arguments are NULL or valid per the FMI 3.0 standard.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_co_simulation<M: Model>(
    instance_name: sys3::fmi3String,
    instantiation_token: sys3::fmi3String,
    resource_path: sys3::fmi3String,
    _visible: sys3::fmi3Boolean,
    logging_on: sys3::fmi3Boolean,
    event_mode_used: sys3::fmi3Boolean,
    _early_return_allowed: sys3::fmi3Boolean,
    _required_intermediate_variables: *const sys3::fmi3ValueReference,
    n_required_intermediate_variables: usize,
    instance_environment: sys3::fmi3InstanceEnvironment,
    log_message: sys3::fmi3LogMessageCallback,
    _intermediate_update: sys3::fmi3IntermediateUpdateCallback,
) -> sys3::fmi3Instance {
    const F: &str = "fmi3InstantiateCoSimulation";
    // SAFETY: NULL or NUL-terminated by contract.
    let name = unsafe { cstr_lossy(instance_name) };
    let shown = match &name {
        Some(n) if !n.trim().is_empty() => n.to_string(),
        _ => "?".to_string(),
    };
    let logger = Logger::fmi3(
        log_message,
        instance_environment,
        &shown,
        M::log_categories(),
        logging_on,
    );
    let r = catch_unwind(AssertUnwindSafe(|| {
        let Some(name) = name.filter(|n| !n.trim().is_empty()) else {
            logger.error("fmi3InstantiateCoSimulation: instanceName is NULL or empty");
            return std::ptr::null_mut();
        };
        if event_mode_used {
            logger.error(
                "fmi3InstantiateCoSimulation: eventModeUsed = true, but this FMU has no event mode (hasEventMode = false)",
            );
            return std::ptr::null_mut();
        }
        if n_required_intermediate_variables > 0 {
            logger.log_fmt(
                LogStatus::Error,
                "logStatusError",
                format_args!(
                    "{F}: nRequiredIntermediateVariables = {n_required_intermediate_variables}, but this FMU declares no intermediate-update variables (providesIntermediateUpdate = false)"
                ),
            );
            return std::ptr::null_mut();
        }
        // SAFETY: NULL or NUL-terminated by contract.
        let token = unsafe { cstr_lossy(instantiation_token) };
        let Some(token) = token.filter(|g| !g.trim().is_empty()) else {
            logger.error("fmi3InstantiateCoSimulation: instantiationToken is NULL or empty");
            return std::ptr::null_mut();
        };
        // SAFETY: NULL or NUL-terminated by contract.
        let res = unsafe { cstr_lossy(resource_path) };
        let res = res.as_deref().map(ResourceLocation::Path);
        match Instance::<M>::new(&name, &token, res, logger.clone()) {
            Some(inst) => Box::into_raw(Box::new(inst)) as sys3::fmi3Instance,
            None => std::ptr::null_mut(),
        }
    }));
    r.unwrap_or_else(|_| {
        let _ = catch_unwind(AssertUnwindSafe(|| {
            logger.log(
                LogStatus::Fatal,
                "logStatusFatal",
                "fmi3InstantiateCoSimulation: internal error (panic)",
            )
        }));
        std::ptr::null_mut()
    })
}

/// `fmi3InstantiateModelExchange` and `fmi3InstantiateScheduledExecution`: this FMU is
/// co-simulation only, so no instance; the host's callback, if any, is told why.
///
/// # Safety
/// `instance_name` NULL or NUL-terminated; `log_message` NULL or a valid callback.
pub unsafe fn instantiate_refused<M: Model>(
    function: &'static str,
    instance_name: sys3::fmi3String,
    instance_environment: sys3::fmi3InstanceEnvironment,
    log_message: sys3::fmi3LogMessageCallback,
) -> sys3::fmi3Instance {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: NULL or NUL-terminated by contract.
        let name = unsafe { cstr_lossy(instance_name) };
        let logger = Logger::fmi3(
            log_message,
            instance_environment,
            name.as_deref().unwrap_or("?"),
            M::log_categories(),
            false,
        );
        let why = match fmi3::call(function) {
            Some(Fmi3Call::NoInstance) | None => "this FMU supports co-simulation only",
            Some(Fmi3Call::Refused(why)) => why,
            Some(Fmi3Call::Via(_)) => "not supported",
        };
        logger.log_fmt(
            LogStatus::Error,
            "logStatusError",
            format_args!("{function}: {why}; no instance is made"),
        );
    }));
    std::ptr::null_mut()
}

/// `fmi3FreeInstance`.
///
/// # Safety
/// Module contract; `instance` is not used by the host afterwards.
pub unsafe fn free_instance<M: Model>(instance: sys3::fmi3Instance) {
    // SAFETY: the 3.0 contract is the 2.0 one for this call.
    unsafe { ffi::free_instance::<M>(instance) }
}

/// `fmi3SetDebugLogging`.
///
/// # Safety
/// Module contract; `categories` is NULL or holds `n` strings.
pub unsafe fn set_debug_logging<M: Model>(
    instance: sys3::fmi3Instance,
    logging_on: sys3::fmi3Boolean,
    n: usize,
    categories: *const sys3::fmi3String,
) -> sys3::fmi3Status {
    // SAFETY: the same contract as 2.0's (`fmi3String` is `fmi2String`).
    unsafe { ffi::set_debug_logging::<M>(instance, logging_on as i32, n, categories) }
}

/// `fmi3EnterInitializationMode`: 2.0's `fmi2SetupExperiment` followed by
/// `fmi2EnterInitializationMode`, each checked against its row of the state table.
///
/// # Safety
/// Module contract.
pub unsafe fn enter_initialization_mode<M: Model>(
    instance: sys3::fmi3Instance,
    tolerance_defined: sys3::fmi3Boolean,
    tolerance: f64,
    start_time: f64,
    stop_time_defined: sys3::fmi3Boolean,
    stop_time: f64,
) -> sys3::fmi3Status {
    let body = |inst: &mut Instance<M>| {
        let s = inst.setup_experiment(
            tolerance_defined.then_some(tolerance),
            start_time,
            stop_time_defined.then_some(stop_time),
        );
        if s > Status::Warning {
            return s;
        }
        s.max(inst.enter_initialization_mode())
    };
    // SAFETY: `instance` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(instance, Call::SetupExperiment, body) }
}

/// `fmi3ExitInitializationMode`.
///
/// # Safety
/// Module contract.
pub unsafe fn exit_initialization_mode<M: Model>(instance: sys3::fmi3Instance) -> sys3::fmi3Status {
    // SAFETY: the same contract as 2.0's.
    unsafe { ffi::exit_initialization_mode::<M>(instance) }
}

/// `fmi3Terminate`.
///
/// # Safety
/// Module contract.
pub unsafe fn terminate<M: Model>(instance: sys3::fmi3Instance) -> sys3::fmi3Status {
    // SAFETY: the same contract as 2.0's.
    unsafe { ffi::terminate::<M>(instance) }
}

/// `fmi3Reset`.
///
/// # Safety
/// Module contract.
pub unsafe fn reset<M: Model>(instance: sys3::fmi3Instance) -> sys3::fmi3Status {
    // SAFETY: the same contract as 2.0's.
    unsafe { ffi::reset::<M>(instance) }
}

/// `fmi3DoStep`: 2.0's step, then the four outputs (this FMU has no event mode and never
/// returns early).
///
/// # Safety
/// Module contract; the four output pointers are NULL or writable.
#[allow(clippy::too_many_arguments)]
pub unsafe fn do_step<M: Model>(
    instance: sys3::fmi3Instance,
    current_communication_point: f64,
    communication_step_size: f64,
    no_set_fmu_state_prior_to_current_point: sys3::fmi3Boolean,
    event_handling_needed: *mut sys3::fmi3Boolean,
    terminate_simulation: *mut sys3::fmi3Boolean,
    early_return: *mut sys3::fmi3Boolean,
    last_successful_time: *mut f64,
) -> sys3::fmi3Status {
    let call = Call::DoStep;
    let body = |inst: &mut Instance<M>| {
        for (what, null) in [
            ("eventHandlingNeeded", event_handling_needed.is_null()),
            ("terminateSimulation", terminate_simulation.is_null()),
            ("earlyReturn", early_return.is_null()),
            ("lastSuccessfulTime", last_successful_time.is_null()),
        ] {
            if null {
                if let Err(s) = inst.check_call(call) {
                    return s;
                }
                return inst.refuse(call, format_args!("{what} is NULL"));
            }
        }
        let s = inst.do_step(
            current_communication_point,
            communication_step_size,
            no_set_fmu_state_prior_to_current_point,
        );
        // SAFETY: all four are non-NULL (checked above) and writable (contract).
        unsafe {
            event_handling_needed.write(false);
            terminate_simulation.write(inst.terminated());
            early_return.write(false);
            last_successful_time.write(inst.last_successful_time());
        }
        s
    };
    // SAFETY: `instance` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(instance, call, body) }
}

/// `fmi3GetOutputDerivatives` (maxOutputDerivativeOrder = 0): refused after the state check.
///
/// # Safety
/// Module contract; the arrays are not touched.
pub unsafe fn get_output_derivatives<M: Model>(
    instance: sys3::fmi3Instance,
    vr: *const sys3::fmi3ValueReference,
    nvr: usize,
    orders: *const sys3::fmi3Int32,
    values: *mut f64,
    _n_values: usize,
) -> sys3::fmi3Status {
    // SAFETY: forwarded; the 2.0 function does not touch the arrays either.
    unsafe { ffi::get_real_output_derivatives::<M>(instance, vr, nvr, orders, values) }
}

/// Every FMI 3.0 function [`FMI3_CALLS`](crate::fmi3::FMI3_CALLS) refuses: `fmi3Error` with
/// its reason (`fmi3Fatal` in state Fatal); nothing else is touched.
///
/// # Safety
/// Module contract (no other argument is read).
pub unsafe fn refused<M: Model>(
    instance: sys3::fmi3Instance,
    function: &'static str,
) -> sys3::fmi3Status {
    let why = match fmi3::call(function) {
        Some(Fmi3Call::Refused(why)) => why,
        _ => "not supported",
    };
    let body = |inst: &mut Instance<M>| {
        if inst.state() == State::Fatal {
            return inst.fatal_refusal(function);
        }
        inst.refuse_as(function, format_args!("not supported: {why}"))
    };
    // SAFETY: `instance` satisfies the module contract (forwarded).
    unsafe { with_instance_as::<M>(instance, function, body) }
}

/// Runs `f` with the instance's [`Arrays`] (an FMI 3.0 instance always has them).
fn with_arrays<M: Model>(
    inst: &mut Instance<M>,
    call: Call,
    f: impl FnOnce(&mut Instance<M>, &mut Arrays) -> Status,
) -> Status {
    let Some(mut arrays) = inst.arrays.take() else {
        return inst.refuse(
            call,
            format_args!("the instance was not created by fmi3InstantiateCoSimulation"),
        );
    };
    let s = f(inst, &mut arrays);
    inst.arrays = Some(arrays);
    s
}

/// The FMU-state calls: 3.0's have 2.0's arguments and meaning (`fmi3Byte` is `u8`,
/// `fmi2Byte` is `char`, the same bytes).
pub mod snapshot {
    use super::*;

    /// # Safety
    /// Module contract; as 2.0's `fmi2GetFMUstate`.
    pub unsafe fn get_fmu_state<M: Model>(
        instance: sys3::fmi3Instance,
        state: *mut sys3::fmi3FMUState,
    ) -> sys3::fmi3Status {
        // SAFETY: the same contract as 2.0's.
        unsafe { ffi::get_fmu_state::<M>(instance, state) }
    }

    /// # Safety
    /// Module contract; as 2.0's `fmi2SetFMUstate`.
    pub unsafe fn set_fmu_state<M: Model>(
        instance: sys3::fmi3Instance,
        state: sys3::fmi3FMUState,
    ) -> sys3::fmi3Status {
        // SAFETY: the same contract as 2.0's.
        unsafe { ffi::set_fmu_state::<M>(instance, state) }
    }

    /// # Safety
    /// Module contract; as 2.0's `fmi2FreeFMUstate`.
    pub unsafe fn free_fmu_state<M: Model>(
        instance: sys3::fmi3Instance,
        state: *mut sys3::fmi3FMUState,
    ) -> sys3::fmi3Status {
        // SAFETY: the same contract as 2.0's.
        unsafe { ffi::free_fmu_state::<M>(instance, state) }
    }

    /// # Safety
    /// Module contract; as 2.0's `fmi2SerializedFMUstateSize`.
    pub unsafe fn serialized_fmu_state_size<M: Model>(
        instance: sys3::fmi3Instance,
        state: sys3::fmi3FMUState,
        size: *mut usize,
    ) -> sys3::fmi3Status {
        // SAFETY: the same contract as 2.0's.
        unsafe { ffi::serialized_fmu_state_size::<M>(instance, state, size) }
    }

    /// # Safety
    /// Module contract; as 2.0's `fmi2SerializeFMUstate`.
    pub unsafe fn serialize_fmu_state<M: Model>(
        instance: sys3::fmi3Instance,
        state: sys3::fmi3FMUState,
        serialized_state: *mut sys3::fmi3Byte,
        size: usize,
    ) -> sys3::fmi3Status {
        // SAFETY: the same contract as 2.0's; `u8` and `c_char` have one layout.
        unsafe {
            ffi::serialize_fmu_state::<M>(instance, state, serialized_state as *mut c_char, size)
        }
    }

    /// # Safety
    /// Module contract; as 2.0's `fmi2DeSerializeFMUstate`.
    pub unsafe fn deserialize_fmu_state<M: Model>(
        instance: sys3::fmi3Instance,
        serialized_state: *const sys3::fmi3Byte,
        size: usize,
        state: *mut sys3::fmi3FMUState,
    ) -> sys3::fmi3Status {
        // SAFETY: the same contract as 2.0's; `u8` and `c_char` have one layout.
        unsafe {
            ffi::deserialize_fmu_state::<M>(
                instance,
                serialized_state as *const c_char,
                size,
                state,
            )
        }
    }
}

#[cfg(test)]
mod tests;
