//! The FMI 3.0 functions a co-simulation master calls, resolved once from one library, each with
//! the FMI 2.0 call it stands for (so that a master written against the 2.0 calls names the 3.0
//! function in its messages).

use modelfree_fmi3_sys as sys3;

macro_rules! define_fns3 {
    ($($field:ident : $ty:ident = $sym:ident for $fmi2:literal),* $(,)?) => {
        /// The FMI 3.0 co-simulation functions of one library a master calls (`None`: not
        /// exported).
        #[derive(Clone, Copy)]
        pub struct Fns3 {
            $(pub $field: sys3::$ty,)*
        }

        impl Fns3 {
            /// Each function's name and the FMI 2.0 call it stands for.
            pub const NAMES: &'static [(&'static str, &'static str)] =
                &[$((stringify!($sym), $fmi2)),*];

            /// The functions a library exports, `None` for each one it lacks.
            ///
            /// # Safety
            /// `lib` must be an FMI 3.0 library whose symbols have the standard's signatures;
            /// the table must not outlive it.
            pub unsafe fn from_library_lenient(lib: &libloading::Library) -> Fns3 {
                Fns3 {
                    $($field: {
                        let name = concat!(stringify!($sym), "\0");
                        // SAFETY: the symbol has the FMI signature (caller's contract).
                        unsafe { lib.get::<sys3::$ty>(name.as_bytes()) }.ok().and_then(|s| *s)
                    },)*
                }
            }
        }
    };
}

define_fns3! {
    instantiate_co_simulation: fmi3InstantiateCoSimulationTYPE = fmi3InstantiateCoSimulation for "fmi2Instantiate",
    free_instance: fmi3FreeInstanceTYPE = fmi3FreeInstance for "fmi2FreeInstance",
    // fmi3EnterInitializationMode takes the arguments of fmi2SetupExperiment.
    enter_initialization_mode: fmi3EnterInitializationModeTYPE = fmi3EnterInitializationMode for "fmi2SetupExperiment",
    exit_initialization_mode: fmi3ExitInitializationModeTYPE = fmi3ExitInitializationMode for "fmi2ExitInitializationMode",
    terminate: fmi3TerminateTYPE = fmi3Terminate for "fmi2Terminate",
    get_float64: fmi3GetFloat64TYPE = fmi3GetFloat64 for "fmi2GetReal",
    set_float64: fmi3SetFloat64TYPE = fmi3SetFloat64 for "fmi2SetReal",
    get_int32: fmi3GetInt32TYPE = fmi3GetInt32 for "fmi2GetInteger",
    set_int32: fmi3SetInt32TYPE = fmi3SetInt32 for "fmi2SetInteger",
    get_boolean: fmi3GetBooleanTYPE = fmi3GetBoolean for "fmi2GetBoolean",
    set_boolean: fmi3SetBooleanTYPE = fmi3SetBoolean for "fmi2SetBoolean",
    do_step: fmi3DoStepTYPE = fmi3DoStep for "fmi2DoStep",
    get_fmu_state: fmi3GetFMUStateTYPE = fmi3GetFMUState for "fmi2GetFMUstate",
    set_fmu_state: fmi3SetFMUStateTYPE = fmi3SetFMUState for "fmi2SetFMUstate",
    free_fmu_state: fmi3FreeFMUStateTYPE = fmi3FreeFMUState for "fmi2FreeFMUstate",
}

impl Fns3 {
    /// The 3.0 function that stands for an FMI 2.0 call (`fmi2GetReal` → `fmi3GetFloat64`;
    /// `fmi2EnterInitializationMode` → `fmi3EnterInitializationMode`, which the setup call
    /// shares); `None` for a call with no counterpart here.
    pub fn name_for(fmi2: &str) -> Option<&'static str> {
        if fmi2 == "fmi2EnterInitializationMode" {
            return Some("fmi3EnterInitializationMode");
        }
        Self::NAMES
            .iter()
            .find(|(_, two)| *two == fmi2)
            .map(|(three, _)| *three)
    }

    /// The first function a master cannot do without that the library lacks (the FMU-state
    /// ones are optional: `canGetAndSetFMUState`).
    pub fn missing(&self) -> Option<&'static str> {
        let required = [
            (
                "fmi3InstantiateCoSimulation",
                self.instantiate_co_simulation.is_some(),
            ),
            ("fmi3FreeInstance", self.free_instance.is_some()),
            (
                "fmi3EnterInitializationMode",
                self.enter_initialization_mode.is_some(),
            ),
            (
                "fmi3ExitInitializationMode",
                self.exit_initialization_mode.is_some(),
            ),
            ("fmi3Terminate", self.terminate.is_some()),
            ("fmi3GetFloat64", self.get_float64.is_some()),
            ("fmi3SetFloat64", self.set_float64.is_some()),
            ("fmi3DoStep", self.do_step.is_some()),
        ];
        required.iter().find(|(_, p)| !p).map(|(n, _)| *n)
    }
}

#[cfg(test)]
mod tests {
    use super::Fns3;

    #[test]
    fn every_function_is_one_of_the_standard_s_co_simulation_functions() {
        let standard: Vec<&str> = sys3_all();
        for (three, two) in Fns3::NAMES {
            assert!(standard.contains(three), "{three}");
            assert!(two.starts_with("fmi2"), "{two}");
        }
        assert_eq!(Fns3::name_for("fmi2GetReal"), Some("fmi3GetFloat64"));
        assert_eq!(
            Fns3::name_for("fmi2SetupExperiment"),
            Some("fmi3EnterInitializationMode")
        );
        assert_eq!(
            Fns3::name_for("fmi2EnterInitializationMode"),
            Some("fmi3EnterInitializationMode")
        );
        assert_eq!(Fns3::name_for("fmi2GetString"), None);
    }

    fn sys3_all() -> Vec<&'static str> {
        modelfree_fmi3_sys::FMI3_COMMON_FUNCTIONS
            .iter()
            .chain(modelfree_fmi3_sys::FMI3_CO_SIMULATION_FUNCTIONS)
            .copied()
            .collect()
    }
}
