//! Generic FMI 2.0 co-simulation slave layer.
//!
//! A model implements [`Model`]; a cdylib crate then says
//!
//! ```ignore
//! fmi2_slave::export_fmi2!(my_crate::MyModel);
//! ```
//!
//! and gets exactly the FMI 2.0 common + co-simulation functions (and no
//! other `fmi2*` symbol). The layer is modelled on the Reference FMUs: one
//! generic implementation with an explicit table of which call is allowed in
//! which state ([`state::STATE_TABLE`]), the model behind a small trait.
//!
//! Types: the FMI 2.0 C typedefs are in [`sys`] (the crate `modelfree-fmi2-sys`,
//! `fmu/fmi2-sys`, which the host `fmu/fmi-host` uses too), written from the
//! standard's headers and checked at compile time (in that crate's tests) to be
//! the very types `fmi-sys` generates from them; the macro checks every exported
//! function against its `fmi2XXXTYPE` at compile time.
//!
//! What the layer guarantees, per entry point: panics are caught
//! (`fmi2Fatal`, instance poisoned); NULL/foreign instances, NULL arrays with
//! `nvr > 0`, unknown value references, variables not settable in the
//! current state, NaN/inf reals, non-positive or non-finite steps, steps not
//! starting at the instance's time, steps past `stopTime` and calls in
//! illegal states are refused with `fmi2Error` and a log line naming the
//! call, the problem and the state; refused calls change nothing.
//! `fmi2GetReal`, `fmi2SetReal` and `fmi2DoStep` do not allocate (unless a
//! message is logged).
//!
//! # Making an FMU (see `fmu/passthrough` for a complete example)
//!
//! 1. Implement [`Model`] (variables in a [`model_description::VariableTable`],
//!    state save/restore, GUID check in `instantiate`).
//! 2. In the cdylib crate root: `fmi2_slave::export_fmi2!(crate::MyModel);`
//! 3. Describe it: a [`model_description::ModelInfo`] whose
//!    `log_categories` is [`log_categories::<MyModel>()`](log_categories),
//!    `model_description::guid_for(&info, &table)` for a content-derived GUID,
//!    `model_description::write_model_description(&info, &table, &guid)`.
//! 4. Package: `model_description::package_fmu(out, id, &xml, so_path,
//!    resources, &doc_html)` writes a reproducible `.fmu`.
//!
//! # Status conventions
//!
//! * Refused calls (bad arguments, illegal state): `fmi2Error`, state
//!   unchanged. In state Fatal every call but `fmi2FreeInstance` returns
//!   `fmi2Fatal`.
//! * Model failures: [`ModelError::Discard`]/[`ModelError::Terminate`] in
//!   `do_step` → `fmi2Discard` and state StepFailed (`Terminate` also sets
//!   `fmi2GetBooleanStatus(fmi2Terminated)`); [`ModelError::Error`] →
//!   `fmi2Error`, state Error for state-changing calls (setup, init, step,
//!   terminate, reset), unchanged for setters/getters/restore;
//!   [`ModelError::Fatal`] or a panic → `fmi2Fatal`, state Fatal.
//! * `fmi2GetStatus`/`fmi2GetIntegerStatus`/`fmi2GetStringStatus` and
//!   unavailable status kinds: `fmi2Discard` (no asynchronous steps).
//!   `fmi2GetRealStatus(fmi2LastSuccessfulTime)` and
//!   `fmi2GetBooleanStatus(fmi2Terminated)` answer `fmi2OK`.
//! * Logging: messages with status OK are debug logging, filtered by
//!   category (`loggingOn`, `fmi2SetDebugLogging`); all other messages are
//!   always delivered.

// A panic must never unwind into (or abort) the host: every entry point
// catches it with `catch_unwind`, which needs the unwinding strategy.
#[cfg(panic = "abort")]
compile_error!("modelfree-fmi2 requires panic = \"unwind\" (see the workspace [profile] settings)");

mod export3;
pub mod ffi;
pub mod ffi3;
pub mod fmi3;
pub mod fmustate;
pub mod instance;
pub mod logger;
pub mod model;
pub mod state;
#[cfg(test)]
mod tests;
pub mod uri;

pub use instance::{Instance, ResourceLocation, Status};
pub use logger::{LogStatus, Logger, LAYER_LOG_CATEGORIES};
pub use model::{InstantiateContext, Model, ModelError, ModelResult};
pub use model_description;
pub use model_description::FmiVersion;
/// The FMI 2.0 C types, from `fmu/fmi2-sys` (shared with the host, `fmu/fmi-host`).
pub use modelfree_fmi2_sys as sys;
pub use modelfree_fmi2_sys::FMI2_CS_FUNCTIONS;
/// The FMI 3.0 C types, from `fmu/fmi3-sys`.
pub use modelfree_fmi3_sys as sys3;
pub use state::{Call, State, STATE_TABLE};
pub use uri::resource_uri_to_path;

/// The complete log-category list of a model: the layer's categories
/// followed by [`Model::log_categories`]. Put this into
/// `ModelInfo::log_categories` so modelDescription.xml matches what
/// `fmi2SetDebugLogging` accepts.
pub fn log_categories<M: Model>() -> Vec<(&'static str, &'static str)> {
    let mut v: Vec<(&'static str, &'static str)> = LAYER_LOG_CATEGORIES.to_vec();
    v.extend_from_slice(M::log_categories());
    v
}

/// Emits every FMI 2.0 common + co-simulation function for a [`Model`].
///
/// Invoke once, at the root of a `cdylib` crate:
/// `fmi2_slave::export_fmi2!(crate::MyModel);`
#[macro_export]
macro_rules! export_fmi2 {
    ($model:ty) => {
        #[doc(hidden)]
        pub mod __fmi2_exports {
            #![allow(non_snake_case, clippy::missing_safety_doc)]
            #[allow(unused_imports)]
            use super::*;
            use $crate::ffi as f;
            use $crate::sys;
            type M = $model;

            #[no_mangle]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const ::std::ffi::c_char {
                f::get_types_platform()
            }
            const _: sys::fmi2GetTypesPlatformTYPE = Some(fmi2GetTypesPlatform);

            #[no_mangle]
            pub extern "C" fn fmi2GetVersion() -> *const ::std::ffi::c_char {
                f::get_version()
            }
            const _: sys::fmi2GetVersionTYPE = Some(fmi2GetVersion);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: sys::fmi2Component,
                logging_on: sys::fmi2Boolean,
                n: usize,
                categories: *const sys::fmi2String,
            ) -> sys::fmi2Status {
                // SAFETY: the host upholds the FMI 2.0 calling contract that
                // `ffi` documents; it is forwarded unchanged.
                unsafe { f::set_debug_logging::<M>(c, logging_on, n, categories) }
            }
            const _: sys::fmi2SetDebugLoggingTYPE = Some(fmi2SetDebugLogging);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(
                instance_name: sys::fmi2String,
                fmu_type: sys::fmi2Type,
                guid: sys::fmi2String,
                resource_location: sys::fmi2String,
                functions: *const sys::fmi2CallbackFunctions,
                visible: sys::fmi2Boolean,
                logging_on: sys::fmi2Boolean,
            ) -> sys::fmi2Component {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe {
                    f::instantiate::<M>(
                        instance_name,
                        fmu_type,
                        guid,
                        resource_location,
                        functions,
                        visible,
                        logging_on,
                    )
                }
            }
            const _: sys::fmi2InstantiateTYPE = Some(fmi2Instantiate);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: sys::fmi2Component) {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::free_instance::<M>(c) }
            }
            const _: sys::fmi2FreeInstanceTYPE = Some(fmi2FreeInstance);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: sys::fmi2Component,
                tolerance_defined: sys::fmi2Boolean,
                tolerance: sys::fmi2Real,
                start_time: sys::fmi2Real,
                stop_time_defined: sys::fmi2Boolean,
                stop_time: sys::fmi2Real,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe {
                    f::setup_experiment::<M>(
                        c,
                        tolerance_defined,
                        tolerance,
                        start_time,
                        stop_time_defined,
                        stop_time,
                    )
                }
            }
            const _: sys::fmi2SetupExperimentTYPE = Some(fmi2SetupExperiment);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(
                c: sys::fmi2Component,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::enter_initialization_mode::<M>(c) }
            }
            const _: sys::fmi2EnterInitializationModeTYPE = Some(fmi2EnterInitializationMode);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(
                c: sys::fmi2Component,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::exit_initialization_mode::<M>(c) }
            }
            const _: sys::fmi2ExitInitializationModeTYPE = Some(fmi2ExitInitializationMode);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: sys::fmi2Component) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::terminate::<M>(c) }
            }
            const _: sys::fmi2TerminateTYPE = Some(fmi2Terminate);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: sys::fmi2Component) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::reset::<M>(c) }
            }
            const _: sys::fmi2ResetTYPE = Some(fmi2Reset);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(
                c: sys::fmi2Component,
                vr: *const sys::fmi2ValueReference,
                nvr: usize,
                value: *mut sys::fmi2Real,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::get_real::<M>(c, vr, nvr, value) }
            }
            const _: sys::fmi2GetRealTYPE = Some(fmi2GetReal);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: sys::fmi2Component,
                vr: *const sys::fmi2ValueReference,
                nvr: usize,
                value: *mut sys::fmi2Integer,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::get_integer::<M>(c, vr, nvr, value) }
            }
            const _: sys::fmi2GetIntegerTYPE = Some(fmi2GetInteger);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: sys::fmi2Component,
                vr: *const sys::fmi2ValueReference,
                nvr: usize,
                value: *mut sys::fmi2Boolean,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::get_boolean::<M>(c, vr, nvr, value) }
            }
            const _: sys::fmi2GetBooleanTYPE = Some(fmi2GetBoolean);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetString(
                c: sys::fmi2Component,
                vr: *const sys::fmi2ValueReference,
                nvr: usize,
                value: *mut sys::fmi2String,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::get_string::<M>(c, vr, nvr, value) }
            }
            const _: sys::fmi2GetStringTYPE = Some(fmi2GetString);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(
                c: sys::fmi2Component,
                vr: *const sys::fmi2ValueReference,
                nvr: usize,
                value: *const sys::fmi2Real,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::set_real::<M>(c, vr, nvr, value) }
            }
            const _: sys::fmi2SetRealTYPE = Some(fmi2SetReal);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: sys::fmi2Component,
                vr: *const sys::fmi2ValueReference,
                nvr: usize,
                value: *const sys::fmi2Integer,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::set_integer::<M>(c, vr, nvr, value) }
            }
            const _: sys::fmi2SetIntegerTYPE = Some(fmi2SetInteger);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: sys::fmi2Component,
                vr: *const sys::fmi2ValueReference,
                nvr: usize,
                value: *const sys::fmi2Boolean,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::set_boolean::<M>(c, vr, nvr, value) }
            }
            const _: sys::fmi2SetBooleanTYPE = Some(fmi2SetBoolean);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetString(
                c: sys::fmi2Component,
                vr: *const sys::fmi2ValueReference,
                nvr: usize,
                value: *const sys::fmi2String,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::set_string::<M>(c, vr, nvr, value) }
            }
            const _: sys::fmi2SetStringTYPE = Some(fmi2SetString);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetFMUstate(
                c: sys::fmi2Component,
                state: *mut sys::fmi2FMUstate,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::get_fmu_state::<M>(c, state) }
            }
            const _: sys::fmi2GetFMUstateTYPE = Some(fmi2GetFMUstate);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetFMUstate(
                c: sys::fmi2Component,
                state: sys::fmi2FMUstate,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::set_fmu_state::<M>(c, state) }
            }
            const _: sys::fmi2SetFMUstateTYPE = Some(fmi2SetFMUstate);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeFMUstate(
                c: sys::fmi2Component,
                state: *mut sys::fmi2FMUstate,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::free_fmu_state::<M>(c, state) }
            }
            const _: sys::fmi2FreeFMUstateTYPE = Some(fmi2FreeFMUstate);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: sys::fmi2Component,
                state: sys::fmi2FMUstate,
                size: *mut usize,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::serialized_fmu_state_size::<M>(c, state, size) }
            }
            const _: sys::fmi2SerializedFMUstateSizeTYPE = Some(fmi2SerializedFMUstateSize);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: sys::fmi2Component,
                state: sys::fmi2FMUstate,
                serialized: *mut sys::fmi2Byte,
                size: usize,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::serialize_fmu_state::<M>(c, state, serialized, size) }
            }
            const _: sys::fmi2SerializeFMUstateTYPE = Some(fmi2SerializeFMUstate);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: sys::fmi2Component,
                serialized: *const sys::fmi2Byte,
                size: usize,
                state: *mut sys::fmi2FMUstate,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::deserialize_fmu_state::<M>(c, serialized, size, state) }
            }
            const _: sys::fmi2DeSerializeFMUstateTYPE = Some(fmi2DeSerializeFMUstate);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: sys::fmi2Component,
                v_unknown_ref: *const sys::fmi2ValueReference,
                n_unknown: usize,
                v_known_ref: *const sys::fmi2ValueReference,
                n_known: usize,
                dv_known: *const sys::fmi2Real,
                dv_unknown: *mut sys::fmi2Real,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe {
                    f::get_directional_derivative::<M>(
                        c,
                        v_unknown_ref,
                        n_unknown,
                        v_known_ref,
                        n_known,
                        dv_known,
                        dv_unknown,
                    )
                }
            }
            const _: sys::fmi2GetDirectionalDerivativeTYPE = Some(fmi2GetDirectionalDerivative);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: sys::fmi2Component,
                vr: *const sys::fmi2ValueReference,
                nvr: usize,
                order: *const sys::fmi2Integer,
                value: *const sys::fmi2Real,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::set_real_input_derivatives::<M>(c, vr, nvr, order, value) }
            }
            const _: sys::fmi2SetRealInputDerivativesTYPE = Some(fmi2SetRealInputDerivatives);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: sys::fmi2Component,
                vr: *const sys::fmi2ValueReference,
                nvr: usize,
                order: *const sys::fmi2Integer,
                value: *mut sys::fmi2Real,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::get_real_output_derivatives::<M>(c, vr, nvr, order, value) }
            }
            const _: sys::fmi2GetRealOutputDerivativesTYPE = Some(fmi2GetRealOutputDerivatives);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2DoStep(
                c: sys::fmi2Component,
                current_communication_point: sys::fmi2Real,
                communication_step_size: sys::fmi2Real,
                no_set_fmu_state_prior: sys::fmi2Boolean,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe {
                    f::do_step::<M>(
                        c,
                        current_communication_point,
                        communication_step_size,
                        no_set_fmu_state_prior,
                    )
                }
            }
            const _: sys::fmi2DoStepTYPE = Some(fmi2DoStep);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2CancelStep(c: sys::fmi2Component) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::cancel_step::<M>(c) }
            }
            const _: sys::fmi2CancelStepTYPE = Some(fmi2CancelStep);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: sys::fmi2Component,
                s: sys::fmi2StatusKind,
                value: *mut sys::fmi2Status,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::get_status::<M>(c, s, value) }
            }
            const _: sys::fmi2GetStatusTYPE = Some(fmi2GetStatus);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: sys::fmi2Component,
                s: sys::fmi2StatusKind,
                value: *mut sys::fmi2Real,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::get_real_status::<M>(c, s, value) }
            }
            const _: sys::fmi2GetRealStatusTYPE = Some(fmi2GetRealStatus);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: sys::fmi2Component,
                s: sys::fmi2StatusKind,
                value: *mut sys::fmi2Integer,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::get_integer_status::<M>(c, s, value) }
            }
            const _: sys::fmi2GetIntegerStatusTYPE = Some(fmi2GetIntegerStatus);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: sys::fmi2Component,
                s: sys::fmi2StatusKind,
                value: *mut sys::fmi2Boolean,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::get_boolean_status::<M>(c, s, value) }
            }
            const _: sys::fmi2GetBooleanStatusTYPE = Some(fmi2GetBooleanStatus);

            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: sys::fmi2Component,
                s: sys::fmi2StatusKind,
                value: *mut sys::fmi2String,
            ) -> sys::fmi2Status {
                // SAFETY: FMI 2.0 contract forwarded (see `ffi`).
                unsafe { f::get_string_status::<M>(c, s, value) }
            }
            const _: sys::fmi2GetStringStatusTYPE = Some(fmi2GetStringStatus);
        }
    };
}
