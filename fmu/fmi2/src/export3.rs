//! The FMI 3.0 entry-point table: [`export_fmi3!`](crate::export_fmi3) emits every function of
//! the FMI 3.0 headers (the four lists of `modelfree-fmi3-sys`, and no other `fmi3*` symbol)
//! for a [`Model`](crate::Model), each forwarding to [`crate::ffi3`] and checked at compile
//! time against its `fmi3XXXTYPE` typedef. The signatures are those of the header, parameter
//! names included. The model-exchange and scheduled-execution functions are there too, refused:
//! importers such as fmpy load every function of the header whatever the interface type.

/// One exported FMI 3.0 function: `#[no_mangle]`, the header's signature, checked against its
/// typedef, forwarding to `body`.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_fn {
    ($name:ident($($arg:ident: $t:ty),*) -> $ret:ty; $ty:ident; $body:expr) => {
        #[no_mangle]
        #[allow(unused_variables, unused_unsafe)]
        pub unsafe extern "C" fn $name($($arg: $t),*) -> $ret {
            // SAFETY: the host upholds the FMI 3.0 calling contract that `ffi3` documents; it
            // is forwarded unchanged.
            unsafe { $body }
        }
        const _: $ty = Some($name);
    };
}

/// Emits every FMI 3.0 function for a [`Model`](crate::Model) (co-simulation; the others refuse).
///
/// Invoke once, at the root of a `cdylib` crate built for FMI 3.0 (a library exports one
/// standard: build the FMI 2.0 library with [`export_fmi2!`](crate::export_fmi2) from the same
/// model): `fmi2_slave::export_fmi3!(crate::MyModel);`
#[macro_export]
macro_rules! export_fmi3 {
    ($model:ty) => {
        #[doc(hidden)]
        pub mod __fmi3_exports {
            #![allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]
            #[allow(unused_imports)]
            use super::*;
            #[allow(unused_imports)]
            use ::std::ffi::c_char;
            use $crate::ffi3 as f;
            #[allow(unused_imports)]
            use $crate::sys3::*;
            type M = $model;

$crate::__fmi3_fn!(fmi3GetVersion() -> *const c_char;
    fmi3GetVersionTYPE; f::get_version());
            $crate::__fmi3_fn!(fmi3SetDebugLogging(instance: fmi3Instance, loggingOn: fmi3Boolean, nCategories: usize, categories: *const fmi3String) -> fmi3Status;
                fmi3SetDebugLoggingTYPE; f::set_debug_logging::<M>(instance, loggingOn, nCategories, categories));
            $crate::__fmi3_fn!(fmi3InstantiateModelExchange(instanceName: fmi3String, instantiationToken: fmi3String, resourcePath: fmi3String, visible: fmi3Boolean, loggingOn: fmi3Boolean, instanceEnvironment: fmi3InstanceEnvironment, logMessage: fmi3LogMessageCallback) -> fmi3Instance;
                fmi3InstantiateModelExchangeTYPE; f::instantiate_refused::<M>("fmi3InstantiateModelExchange", instanceName, instanceEnvironment, logMessage));
            $crate::__fmi3_fn!(fmi3InstantiateCoSimulation(instanceName: fmi3String, instantiationToken: fmi3String, resourcePath: fmi3String, visible: fmi3Boolean, loggingOn: fmi3Boolean, eventModeUsed: fmi3Boolean, earlyReturnAllowed: fmi3Boolean, requiredIntermediateVariables: *const fmi3ValueReference, nRequiredIntermediateVariables: usize, instanceEnvironment: fmi3InstanceEnvironment, logMessage: fmi3LogMessageCallback, intermediateUpdate: fmi3IntermediateUpdateCallback) -> fmi3Instance;
                fmi3InstantiateCoSimulationTYPE; f::instantiate_co_simulation::<M>(instanceName, instantiationToken, resourcePath, visible, loggingOn, eventModeUsed, earlyReturnAllowed, requiredIntermediateVariables, nRequiredIntermediateVariables, instanceEnvironment, logMessage, intermediateUpdate));
            $crate::__fmi3_fn!(fmi3InstantiateScheduledExecution(instanceName: fmi3String, instantiationToken: fmi3String, resourcePath: fmi3String, visible: fmi3Boolean, loggingOn: fmi3Boolean, instanceEnvironment: fmi3InstanceEnvironment, logMessage: fmi3LogMessageCallback, clockUpdate: fmi3ClockUpdateCallback, lockPreemption: fmi3LockPreemptionCallback, unlockPreemption: fmi3UnlockPreemptionCallback) -> fmi3Instance;
                fmi3InstantiateScheduledExecutionTYPE; f::instantiate_refused::<M>("fmi3InstantiateScheduledExecution", instanceName, instanceEnvironment, logMessage));
            $crate::__fmi3_fn!(fmi3FreeInstance(instance: fmi3Instance) -> ();
                fmi3FreeInstanceTYPE; f::free_instance::<M>(instance));
            $crate::__fmi3_fn!(fmi3EnterInitializationMode(instance: fmi3Instance, toleranceDefined: fmi3Boolean, tolerance: fmi3Float64, startTime: fmi3Float64, stopTimeDefined: fmi3Boolean, stopTime: fmi3Float64) -> fmi3Status;
                fmi3EnterInitializationModeTYPE; f::enter_initialization_mode::<M>(instance, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime));
            $crate::__fmi3_fn!(fmi3ExitInitializationMode(instance: fmi3Instance) -> fmi3Status;
                fmi3ExitInitializationModeTYPE; f::exit_initialization_mode::<M>(instance));
            $crate::__fmi3_fn!(fmi3EnterEventMode(instance: fmi3Instance) -> fmi3Status;
                fmi3EnterEventModeTYPE; f::refused::<M>(instance, "fmi3EnterEventMode"));
            $crate::__fmi3_fn!(fmi3Terminate(instance: fmi3Instance) -> fmi3Status;
                fmi3TerminateTYPE; f::terminate::<M>(instance));
            $crate::__fmi3_fn!(fmi3Reset(instance: fmi3Instance) -> fmi3Status;
                fmi3ResetTYPE; f::reset::<M>(instance));
            $crate::__fmi3_fn!(fmi3GetFloat32(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *mut fmi3Float32, nValues: usize) -> fmi3Status;
                fmi3GetFloat32TYPE; f::refused::<M>(instance, "fmi3GetFloat32"));
            $crate::__fmi3_fn!(fmi3GetFloat64(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *mut fmi3Float64, nValues: usize) -> fmi3Status;
                fmi3GetFloat64TYPE; f::get_float64::<M>(instance, valueReferences, nValueReferences, values, nValues));
            $crate::__fmi3_fn!(fmi3GetInt8(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *mut fmi3Int8, nValues: usize) -> fmi3Status;
                fmi3GetInt8TYPE; f::refused::<M>(instance, "fmi3GetInt8"));
            $crate::__fmi3_fn!(fmi3GetUInt8(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *mut fmi3UInt8, nValues: usize) -> fmi3Status;
                fmi3GetUInt8TYPE; f::refused::<M>(instance, "fmi3GetUInt8"));
            $crate::__fmi3_fn!(fmi3GetInt16(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *mut fmi3Int16, nValues: usize) -> fmi3Status;
                fmi3GetInt16TYPE; f::refused::<M>(instance, "fmi3GetInt16"));
            $crate::__fmi3_fn!(fmi3GetUInt16(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *mut fmi3UInt16, nValues: usize) -> fmi3Status;
                fmi3GetUInt16TYPE; f::refused::<M>(instance, "fmi3GetUInt16"));
            $crate::__fmi3_fn!(fmi3GetInt32(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *mut fmi3Int32, nValues: usize) -> fmi3Status;
                fmi3GetInt32TYPE; f::get_int32::<M>(instance, valueReferences, nValueReferences, values, nValues));
            $crate::__fmi3_fn!(fmi3GetUInt32(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *mut fmi3UInt32, nValues: usize) -> fmi3Status;
                fmi3GetUInt32TYPE; f::refused::<M>(instance, "fmi3GetUInt32"));
            $crate::__fmi3_fn!(fmi3GetInt64(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *mut fmi3Int64, nValues: usize) -> fmi3Status;
                fmi3GetInt64TYPE; f::refused::<M>(instance, "fmi3GetInt64"));
            $crate::__fmi3_fn!(fmi3GetUInt64(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *mut fmi3UInt64, nValues: usize) -> fmi3Status;
                fmi3GetUInt64TYPE; f::refused::<M>(instance, "fmi3GetUInt64"));
            $crate::__fmi3_fn!(fmi3GetBoolean(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *mut fmi3Boolean, nValues: usize) -> fmi3Status;
                fmi3GetBooleanTYPE; f::get_boolean::<M>(instance, valueReferences, nValueReferences, values, nValues));
            $crate::__fmi3_fn!(fmi3GetString(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *mut fmi3String, nValues: usize) -> fmi3Status;
                fmi3GetStringTYPE; f::get_string::<M>(instance, valueReferences, nValueReferences, values, nValues));
            $crate::__fmi3_fn!(fmi3GetBinary(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, valueSizes: *mut usize, values: *mut fmi3Binary, nValues: usize) -> fmi3Status;
                fmi3GetBinaryTYPE; f::refused::<M>(instance, "fmi3GetBinary"));
            $crate::__fmi3_fn!(fmi3GetClock(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *mut fmi3Clock) -> fmi3Status;
                fmi3GetClockTYPE; f::refused::<M>(instance, "fmi3GetClock"));
            $crate::__fmi3_fn!(fmi3SetFloat32(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *const fmi3Float32, nValues: usize) -> fmi3Status;
                fmi3SetFloat32TYPE; f::refused::<M>(instance, "fmi3SetFloat32"));
            $crate::__fmi3_fn!(fmi3SetFloat64(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *const fmi3Float64, nValues: usize) -> fmi3Status;
                fmi3SetFloat64TYPE; f::set_float64::<M>(instance, valueReferences, nValueReferences, values, nValues));
            $crate::__fmi3_fn!(fmi3SetInt8(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *const fmi3Int8, nValues: usize) -> fmi3Status;
                fmi3SetInt8TYPE; f::refused::<M>(instance, "fmi3SetInt8"));
            $crate::__fmi3_fn!(fmi3SetUInt8(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *const fmi3UInt8, nValues: usize) -> fmi3Status;
                fmi3SetUInt8TYPE; f::refused::<M>(instance, "fmi3SetUInt8"));
            $crate::__fmi3_fn!(fmi3SetInt16(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *const fmi3Int16, nValues: usize) -> fmi3Status;
                fmi3SetInt16TYPE; f::refused::<M>(instance, "fmi3SetInt16"));
            $crate::__fmi3_fn!(fmi3SetUInt16(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *const fmi3UInt16, nValues: usize) -> fmi3Status;
                fmi3SetUInt16TYPE; f::refused::<M>(instance, "fmi3SetUInt16"));
            $crate::__fmi3_fn!(fmi3SetInt32(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *const fmi3Int32, nValues: usize) -> fmi3Status;
                fmi3SetInt32TYPE; f::set_int32::<M>(instance, valueReferences, nValueReferences, values, nValues));
            $crate::__fmi3_fn!(fmi3SetUInt32(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *const fmi3UInt32, nValues: usize) -> fmi3Status;
                fmi3SetUInt32TYPE; f::refused::<M>(instance, "fmi3SetUInt32"));
            $crate::__fmi3_fn!(fmi3SetInt64(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *const fmi3Int64, nValues: usize) -> fmi3Status;
                fmi3SetInt64TYPE; f::refused::<M>(instance, "fmi3SetInt64"));
            $crate::__fmi3_fn!(fmi3SetUInt64(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *const fmi3UInt64, nValues: usize) -> fmi3Status;
                fmi3SetUInt64TYPE; f::refused::<M>(instance, "fmi3SetUInt64"));
            $crate::__fmi3_fn!(fmi3SetBoolean(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *const fmi3Boolean, nValues: usize) -> fmi3Status;
                fmi3SetBooleanTYPE; f::set_boolean::<M>(instance, valueReferences, nValueReferences, values, nValues));
            $crate::__fmi3_fn!(fmi3SetString(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *const fmi3String, nValues: usize) -> fmi3Status;
                fmi3SetStringTYPE; f::set_string::<M>(instance, valueReferences, nValueReferences, values, nValues));
            $crate::__fmi3_fn!(fmi3SetBinary(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, valueSizes: *const usize, values: *const fmi3Binary, nValues: usize) -> fmi3Status;
                fmi3SetBinaryTYPE; f::refused::<M>(instance, "fmi3SetBinary"));
            $crate::__fmi3_fn!(fmi3SetClock(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, values: *const fmi3Clock) -> fmi3Status;
                fmi3SetClockTYPE; f::refused::<M>(instance, "fmi3SetClock"));
            $crate::__fmi3_fn!(fmi3GetNumberOfVariableDependencies(instance: fmi3Instance, valueReference: fmi3ValueReference, nDependencies: *mut usize) -> fmi3Status;
                fmi3GetNumberOfVariableDependenciesTYPE; f::refused::<M>(instance, "fmi3GetNumberOfVariableDependencies"));
            $crate::__fmi3_fn!(fmi3GetVariableDependencies(instance: fmi3Instance, dependent: fmi3ValueReference, elementIndicesOfDependent: *mut usize, independents: *mut fmi3ValueReference, elementIndicesOfIndependents: *mut usize, dependencyKinds: *mut fmi3DependencyKind, nDependencies: usize) -> fmi3Status;
                fmi3GetVariableDependenciesTYPE; f::refused::<M>(instance, "fmi3GetVariableDependencies"));
            $crate::__fmi3_fn!(fmi3GetFMUState(instance: fmi3Instance, FMUState: *mut fmi3FMUState) -> fmi3Status;
                fmi3GetFMUStateTYPE; f::snapshot::get_fmu_state::<M>(instance, FMUState));
            $crate::__fmi3_fn!(fmi3SetFMUState(instance: fmi3Instance, FMUState: fmi3FMUState) -> fmi3Status;
                fmi3SetFMUStateTYPE; f::snapshot::set_fmu_state::<M>(instance, FMUState));
            $crate::__fmi3_fn!(fmi3FreeFMUState(instance: fmi3Instance, FMUState: *mut fmi3FMUState) -> fmi3Status;
                fmi3FreeFMUStateTYPE; f::snapshot::free_fmu_state::<M>(instance, FMUState));
            $crate::__fmi3_fn!(fmi3SerializedFMUStateSize(instance: fmi3Instance, FMUState: fmi3FMUState, size: *mut usize) -> fmi3Status;
                fmi3SerializedFMUStateSizeTYPE; f::snapshot::serialized_fmu_state_size::<M>(instance, FMUState, size));
            $crate::__fmi3_fn!(fmi3SerializeFMUState(instance: fmi3Instance, FMUState: fmi3FMUState, serializedState: *mut fmi3Byte, size: usize) -> fmi3Status;
                fmi3SerializeFMUStateTYPE; f::snapshot::serialize_fmu_state::<M>(instance, FMUState, serializedState, size));
            $crate::__fmi3_fn!(fmi3DeserializeFMUState(instance: fmi3Instance, serializedState: *const fmi3Byte, size: usize, FMUState: *mut fmi3FMUState) -> fmi3Status;
                fmi3DeserializeFMUStateTYPE; f::snapshot::deserialize_fmu_state::<M>(instance, serializedState, size, FMUState));
            $crate::__fmi3_fn!(fmi3GetDirectionalDerivative(instance: fmi3Instance, unknowns: *const fmi3ValueReference, nUnknowns: usize, knowns: *const fmi3ValueReference, nKnowns: usize, seed: *const fmi3Float64, nSeed: usize, sensitivity: *mut fmi3Float64, nSensitivity: usize) -> fmi3Status;
                fmi3GetDirectionalDerivativeTYPE; f::refused::<M>(instance, "fmi3GetDirectionalDerivative"));
            $crate::__fmi3_fn!(fmi3GetAdjointDerivative(instance: fmi3Instance, unknowns: *const fmi3ValueReference, nUnknowns: usize, knowns: *const fmi3ValueReference, nKnowns: usize, seed: *const fmi3Float64, nSeed: usize, sensitivity: *mut fmi3Float64, nSensitivity: usize) -> fmi3Status;
                fmi3GetAdjointDerivativeTYPE; f::refused::<M>(instance, "fmi3GetAdjointDerivative"));
            $crate::__fmi3_fn!(fmi3EnterConfigurationMode(instance: fmi3Instance) -> fmi3Status;
                fmi3EnterConfigurationModeTYPE; f::refused::<M>(instance, "fmi3EnterConfigurationMode"));
            $crate::__fmi3_fn!(fmi3ExitConfigurationMode(instance: fmi3Instance) -> fmi3Status;
                fmi3ExitConfigurationModeTYPE; f::refused::<M>(instance, "fmi3ExitConfigurationMode"));
            $crate::__fmi3_fn!(fmi3GetIntervalDecimal(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, intervals: *mut fmi3Float64, qualifiers: *mut fmi3IntervalQualifier) -> fmi3Status;
                fmi3GetIntervalDecimalTYPE; f::refused::<M>(instance, "fmi3GetIntervalDecimal"));
            $crate::__fmi3_fn!(fmi3GetIntervalFraction(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, counters: *mut fmi3UInt64, resolutions: *mut fmi3UInt64, qualifiers: *mut fmi3IntervalQualifier) -> fmi3Status;
                fmi3GetIntervalFractionTYPE; f::refused::<M>(instance, "fmi3GetIntervalFraction"));
            $crate::__fmi3_fn!(fmi3GetShiftDecimal(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, shifts: *mut fmi3Float64) -> fmi3Status;
                fmi3GetShiftDecimalTYPE; f::refused::<M>(instance, "fmi3GetShiftDecimal"));
            $crate::__fmi3_fn!(fmi3GetShiftFraction(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, counters: *mut fmi3UInt64, resolutions: *mut fmi3UInt64) -> fmi3Status;
                fmi3GetShiftFractionTYPE; f::refused::<M>(instance, "fmi3GetShiftFraction"));
            $crate::__fmi3_fn!(fmi3SetIntervalDecimal(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, intervals: *const fmi3Float64) -> fmi3Status;
                fmi3SetIntervalDecimalTYPE; f::refused::<M>(instance, "fmi3SetIntervalDecimal"));
            $crate::__fmi3_fn!(fmi3SetIntervalFraction(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, counters: *const fmi3UInt64, resolutions: *const fmi3UInt64) -> fmi3Status;
                fmi3SetIntervalFractionTYPE; f::refused::<M>(instance, "fmi3SetIntervalFraction"));
            $crate::__fmi3_fn!(fmi3SetShiftDecimal(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, shifts: *const fmi3Float64) -> fmi3Status;
                fmi3SetShiftDecimalTYPE; f::refused::<M>(instance, "fmi3SetShiftDecimal"));
            $crate::__fmi3_fn!(fmi3SetShiftFraction(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, counters: *const fmi3UInt64, resolutions: *const fmi3UInt64) -> fmi3Status;
                fmi3SetShiftFractionTYPE; f::refused::<M>(instance, "fmi3SetShiftFraction"));
            $crate::__fmi3_fn!(fmi3EvaluateDiscreteStates(instance: fmi3Instance) -> fmi3Status;
                fmi3EvaluateDiscreteStatesTYPE; f::refused::<M>(instance, "fmi3EvaluateDiscreteStates"));
            $crate::__fmi3_fn!(fmi3UpdateDiscreteStates(instance: fmi3Instance, discreteStatesNeedUpdate: *mut fmi3Boolean, terminateSimulation: *mut fmi3Boolean, nominalsOfContinuousStatesChanged: *mut fmi3Boolean, valuesOfContinuousStatesChanged: *mut fmi3Boolean, nextEventTimeDefined: *mut fmi3Boolean, nextEventTime: *mut fmi3Float64) -> fmi3Status;
                fmi3UpdateDiscreteStatesTYPE; f::refused::<M>(instance, "fmi3UpdateDiscreteStates"));
            $crate::__fmi3_fn!(fmi3EnterContinuousTimeMode(instance: fmi3Instance) -> fmi3Status;
                fmi3EnterContinuousTimeModeTYPE; f::refused::<M>(instance, "fmi3EnterContinuousTimeMode"));
            $crate::__fmi3_fn!(fmi3CompletedIntegratorStep(instance: fmi3Instance, noSetFMUStatePriorToCurrentPoint: fmi3Boolean, enterEventMode: *mut fmi3Boolean, terminateSimulation: *mut fmi3Boolean) -> fmi3Status;
                fmi3CompletedIntegratorStepTYPE; f::refused::<M>(instance, "fmi3CompletedIntegratorStep"));
            $crate::__fmi3_fn!(fmi3SetTime(instance: fmi3Instance, time: fmi3Float64) -> fmi3Status;
                fmi3SetTimeTYPE; f::refused::<M>(instance, "fmi3SetTime"));
            $crate::__fmi3_fn!(fmi3SetContinuousStates(instance: fmi3Instance, continuousStates: *const fmi3Float64, nContinuousStates: usize) -> fmi3Status;
                fmi3SetContinuousStatesTYPE; f::refused::<M>(instance, "fmi3SetContinuousStates"));
            $crate::__fmi3_fn!(fmi3GetContinuousStateDerivatives(instance: fmi3Instance, derivatives: *mut fmi3Float64, nContinuousStates: usize) -> fmi3Status;
                fmi3GetContinuousStateDerivativesTYPE; f::refused::<M>(instance, "fmi3GetContinuousStateDerivatives"));
            $crate::__fmi3_fn!(fmi3GetEventIndicators(instance: fmi3Instance, eventIndicators: *mut fmi3Float64, nEventIndicators: usize) -> fmi3Status;
                fmi3GetEventIndicatorsTYPE; f::refused::<M>(instance, "fmi3GetEventIndicators"));
            $crate::__fmi3_fn!(fmi3GetContinuousStates(instance: fmi3Instance, continuousStates: *mut fmi3Float64, nContinuousStates: usize) -> fmi3Status;
                fmi3GetContinuousStatesTYPE; f::refused::<M>(instance, "fmi3GetContinuousStates"));
            $crate::__fmi3_fn!(fmi3GetNominalsOfContinuousStates(instance: fmi3Instance, nominals: *mut fmi3Float64, nContinuousStates: usize) -> fmi3Status;
                fmi3GetNominalsOfContinuousStatesTYPE; f::refused::<M>(instance, "fmi3GetNominalsOfContinuousStates"));
            $crate::__fmi3_fn!(fmi3GetNumberOfEventIndicators(instance: fmi3Instance, nEventIndicators: *mut usize) -> fmi3Status;
                fmi3GetNumberOfEventIndicatorsTYPE; f::refused::<M>(instance, "fmi3GetNumberOfEventIndicators"));
            $crate::__fmi3_fn!(fmi3GetNumberOfContinuousStates(instance: fmi3Instance, nContinuousStates: *mut usize) -> fmi3Status;
                fmi3GetNumberOfContinuousStatesTYPE; f::refused::<M>(instance, "fmi3GetNumberOfContinuousStates"));
            $crate::__fmi3_fn!(fmi3EnterStepMode(instance: fmi3Instance) -> fmi3Status;
                fmi3EnterStepModeTYPE; f::refused::<M>(instance, "fmi3EnterStepMode"));
            $crate::__fmi3_fn!(fmi3GetOutputDerivatives(instance: fmi3Instance, valueReferences: *const fmi3ValueReference, nValueReferences: usize, orders: *const fmi3Int32, values: *mut fmi3Float64, nValues: usize) -> fmi3Status;
                fmi3GetOutputDerivativesTYPE; f::get_output_derivatives::<M>(instance, valueReferences, nValueReferences, orders, values, nValues));
            $crate::__fmi3_fn!(fmi3DoStep(instance: fmi3Instance, currentCommunicationPoint: fmi3Float64, communicationStepSize: fmi3Float64, noSetFMUStatePriorToCurrentPoint: fmi3Boolean, eventHandlingNeeded: *mut fmi3Boolean, terminateSimulation: *mut fmi3Boolean, earlyReturn: *mut fmi3Boolean, lastSuccessfulTime: *mut fmi3Float64) -> fmi3Status;
                fmi3DoStepTYPE; f::do_step::<M>(instance, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint, eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime));
            $crate::__fmi3_fn!(fmi3ActivateModelPartition(instance: fmi3Instance, clockReference: fmi3ValueReference, activationTime: fmi3Float64) -> fmi3Status;
                fmi3ActivateModelPartitionTYPE; f::refused::<M>(instance, "fmi3ActivateModelPartition"));
        }
    };
}
