//! The table of the 34 FMI 2.0 functions of one library, resolved once, called through plain
//! function pointers (what any C master does).

use modelfree_fmi2_sys as sys;

/// Calls `$m! { field: TYPE = symbol, ... }` with every FMI 2.0 co-simulation function, so that
/// the list is written once: [`Fns`] is made from it here, and a crate that links an FMU in
/// process builds its table from the same list.
#[macro_export]
macro_rules! fmi2_functions {
    ($m:ident) => {
        $m! {
    get_types_platform: fmi2GetTypesPlatformTYPE = fmi2GetTypesPlatform,
    get_version: fmi2GetVersionTYPE = fmi2GetVersion,
    set_debug_logging: fmi2SetDebugLoggingTYPE = fmi2SetDebugLogging,
    instantiate: fmi2InstantiateTYPE = fmi2Instantiate,
    free_instance: fmi2FreeInstanceTYPE = fmi2FreeInstance,
    setup_experiment: fmi2SetupExperimentTYPE = fmi2SetupExperiment,
    enter_initialization_mode: fmi2EnterInitializationModeTYPE = fmi2EnterInitializationMode,
    exit_initialization_mode: fmi2ExitInitializationModeTYPE = fmi2ExitInitializationMode,
    terminate: fmi2TerminateTYPE = fmi2Terminate,
    reset: fmi2ResetTYPE = fmi2Reset,
    get_real: fmi2GetRealTYPE = fmi2GetReal,
    get_integer: fmi2GetIntegerTYPE = fmi2GetInteger,
    get_boolean: fmi2GetBooleanTYPE = fmi2GetBoolean,
    get_string: fmi2GetStringTYPE = fmi2GetString,
    set_real: fmi2SetRealTYPE = fmi2SetReal,
    set_integer: fmi2SetIntegerTYPE = fmi2SetInteger,
    set_boolean: fmi2SetBooleanTYPE = fmi2SetBoolean,
    set_string: fmi2SetStringTYPE = fmi2SetString,
    get_fmu_state: fmi2GetFMUstateTYPE = fmi2GetFMUstate,
    set_fmu_state: fmi2SetFMUstateTYPE = fmi2SetFMUstate,
    free_fmu_state: fmi2FreeFMUstateTYPE = fmi2FreeFMUstate,
    serialized_fmu_state_size: fmi2SerializedFMUstateSizeTYPE = fmi2SerializedFMUstateSize,
    serialize_fmu_state: fmi2SerializeFMUstateTYPE = fmi2SerializeFMUstate,
    deserialize_fmu_state: fmi2DeSerializeFMUstateTYPE = fmi2DeSerializeFMUstate,
    get_directional_derivative: fmi2GetDirectionalDerivativeTYPE = fmi2GetDirectionalDerivative,
    set_real_input_derivatives: fmi2SetRealInputDerivativesTYPE = fmi2SetRealInputDerivatives,
    get_real_output_derivatives: fmi2GetRealOutputDerivativesTYPE = fmi2GetRealOutputDerivatives,
    do_step: fmi2DoStepTYPE = fmi2DoStep,
    cancel_step: fmi2CancelStepTYPE = fmi2CancelStep,
    get_status: fmi2GetStatusTYPE = fmi2GetStatus,
    get_real_status: fmi2GetRealStatusTYPE = fmi2GetRealStatus,
    get_integer_status: fmi2GetIntegerStatusTYPE = fmi2GetIntegerStatus,
    get_boolean_status: fmi2GetBooleanStatusTYPE = fmi2GetBooleanStatus,
    get_string_status: fmi2GetStringStatusTYPE = fmi2GetStringStatus,
        }
    };
}

macro_rules! define_fns {
    ($($field:ident : $ty:ident = $sym:ident),* $(,)?) => {
        /// The FMI 2.0 functions of one library.
        #[derive(Clone, Copy)]
        pub struct Fns {
            $(pub $field: sys::$ty,)*
        }

        impl Fns {
            /// The names of the functions, in the standard's order.
            pub const NAMES: [&'static str; 34] = [$(stringify!($sym)),*];

            /// The functions a library exports, `None` for each one it lacks (a minimal FMU may
            /// export only what a master calls; [`call!`] names a missing one when called).
            ///
            /// # Safety
            /// As [`Fns::from_library`].
            pub unsafe fn from_library_lenient(lib: &libloading::Library) -> Fns {
                Fns {
                    $($field: {
                        let name = concat!(stringify!($sym), "\0");
                        // SAFETY: the symbol has the FMI signature (caller's contract).
                        unsafe { lib.get::<sys::$ty>(name.as_bytes()) }.ok().and_then(|s| *s)
                    },)*
                }
            }

            /// The functions exported by a loaded shared library; names the first one missing.
            ///
            /// # Safety
            /// `lib` must be an FMI 2.0 co-simulation library whose symbols have the standard's
            /// signatures; the returned table must not outlive it.
            pub unsafe fn from_library(lib: &libloading::Library) -> Result<Fns, String> {
                Ok(Fns {
                    $($field: {
                        let name = concat!(stringify!($sym), "\0");
                        // SAFETY: the symbol has the FMI signature (caller's contract).
                        let s = unsafe { lib.get::<sys::$ty>(name.as_bytes()) }
                            .map_err(|e| format!("{}: {e}", stringify!($sym)))?;
                        let f = *s;
                        if f.is_none() {
                            return Err(format!("{} is NULL", stringify!($sym)));
                        }
                        f
                    },)*
                })
            }
        }
    };
}

fmi2_functions!(define_fns);

impl Fns {
    /// The first function a master cannot do without that the library lacks (the others may
    /// be absent from a minimal FMU).
    pub fn missing(&self) -> Option<&'static str> {
        let required = [
            ("fmi2Instantiate", self.instantiate.is_some()),
            ("fmi2FreeInstance", self.free_instance.is_some()),
            ("fmi2SetupExperiment", self.setup_experiment.is_some()),
            (
                "fmi2EnterInitializationMode",
                self.enter_initialization_mode.is_some(),
            ),
            (
                "fmi2ExitInitializationMode",
                self.exit_initialization_mode.is_some(),
            ),
            ("fmi2Terminate", self.terminate.is_some()),
            ("fmi2SetReal", self.set_real.is_some()),
            ("fmi2GetReal", self.get_real.is_some()),
            ("fmi2DoStep", self.do_step.is_some()),
        ];
        required.iter().find(|(_, p)| !p).map(|(n, _)| *n)
    }
}

/// Calls one function of a table: `call!(fns.do_step)(c, t, h, 1)` (every entry of a table
/// made by [`Fns::from_library`] is present).
#[macro_export]
macro_rules! call {
    ($f:expr) => {
        $f.unwrap_or_else(|| panic!("{} is not exported by this FMU", stringify!($f)))
    };
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_host_loads_exactly_the_functions_the_exporter_exports() {
        assert_eq!(super::Fns::NAMES, modelfree_fmi2_sys::FMI2_CS_FUNCTIONS);
    }
}
