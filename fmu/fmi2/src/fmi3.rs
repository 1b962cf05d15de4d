//! FMI 3.0 co-simulation on the same layer: how each FMI 3.0 function maps onto the one state
//! table ([`crate::state::STATE_TABLE`]) and how its array value references map onto the
//! variable table's scalars. The FMI 3.0 entry points are a second, thin table over these; the
//! states, the guards, the panic catching and the model trait stay the 2.0 layer's.
//!
//! **States.** A co-simulation FMU without event mode, clocks or structural parameters (this
//! layer's) goes through the FMI 3.0 states Instantiated, InitializationMode, StepMode (after
//! `fmi3ExitInitializationMode`), StepDiscarded (after `fmi3DoStep` returned `fmi3Discard`),
//! Terminated, and Error / Fatal. They are the 2.0 states Instantiated, InitializationMode,
//! StepComplete, StepFailed, Terminated, Error and Fatal ([`state_of`]), so one table serves
//! both. ConfigurationMode, EventMode, IntermediateUpdateMode and ReconfigurationMode are never
//! entered: the functions that would enter them are refused ([`Fmi3Call::Refused`]).
//!
//! **Calls.** Each FMI 3.0 function either runs the 2.0 calls of [`Fmi3Call::Via`], checked
//! against their rows of the table in that order (`fmi3EnterInitializationMode` is 2.0's
//! `fmi2SetupExperiment` then `fmi2EnterInitializationMode`), or is refused with the reason
//! given, or takes no instance.

use model_description::fmi3::{type_name, Layout, TIME_VR};
use model_description::{ScalarType, VariableTable};

use crate::state::{Call, State};

/// The FMI 3.0 states this layer can be in, by the 2.0 state that stands for each.
pub fn state_of(s: State) -> &'static str {
    match s {
        State::Instantiated => "Instantiated",
        State::InitializationMode => "InitializationMode",
        State::StepComplete => "StepMode",
        State::StepFailed => "StepDiscarded",
        State::Terminated => "Terminated",
        State::Error => "Error",
        State::Fatal => "Fatal",
        // Unreachable here as in 2.0 (no asynchronous steps, no cancel).
        State::StepInProgress | State::StepCanceled => "StepMode",
    }
}

/// What an FMI 3.0 function does on this layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fmi3Call {
    /// No instance: `fmi3GetVersion` and the `fmi3Instantiate*` functions.
    NoInstance,
    /// These 2.0 calls, in order, each checked against its row of the state table.
    Via(&'static [Call]),
    /// Refused with `fmi3Error` and this reason in the log.
    Refused(&'static str),
}

const NO_EVENT_MODE: &str =
    "this FMU has no event mode (hasEventMode = false): a co-simulation step is fmi3DoStep only";
const NO_CLOCKS: &str = "this FMU has no clocks";
const NO_STRUCTURAL: &str = "this FMU has no structural parameters: there is nothing to configure";
const NO_TYPE: &str = "this FMU declares no variable of this type";
const CO_SIMULATION_ONLY: &str = "this FMU supports co-simulation only";
const NO_DERIVATIVES: &str = "this FMU provides no partial derivatives";
const NO_DEPENDENCIES: &str =
    "this FMU provides no per-element dependencies (providesPerElementDependencies = false)";

/// Every function of the FMI 3.0 headers (the lists of `modelfree-fmi3-sys`) and what it does
/// here.
pub const FMI3_CALLS: &[(&str, Fmi3Call)] = &[
    ("fmi3GetVersion", Fmi3Call::NoInstance),
    (
        "fmi3SetDebugLogging",
        Fmi3Call::Via(&[Call::SetDebugLogging]),
    ),
    ("fmi3InstantiateModelExchange", Fmi3Call::NoInstance),
    ("fmi3InstantiateCoSimulation", Fmi3Call::NoInstance),
    ("fmi3InstantiateScheduledExecution", Fmi3Call::NoInstance),
    ("fmi3FreeInstance", Fmi3Call::Via(&[Call::FreeInstance])),
    (
        "fmi3EnterInitializationMode",
        Fmi3Call::Via(&[Call::SetupExperiment, Call::EnterInitializationMode]),
    ),
    (
        "fmi3ExitInitializationMode",
        Fmi3Call::Via(&[Call::ExitInitializationMode]),
    ),
    ("fmi3EnterEventMode", Fmi3Call::Refused(NO_EVENT_MODE)),
    ("fmi3Terminate", Fmi3Call::Via(&[Call::Terminate])),
    ("fmi3Reset", Fmi3Call::Via(&[Call::Reset])),
    ("fmi3GetFloat32", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3GetFloat64", Fmi3Call::Via(&[Call::GetReal])),
    ("fmi3GetInt8", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3GetUInt8", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3GetInt16", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3GetUInt16", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3GetInt32", Fmi3Call::Via(&[Call::GetInteger])),
    ("fmi3GetUInt32", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3GetInt64", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3GetUInt64", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3GetBoolean", Fmi3Call::Via(&[Call::GetBoolean])),
    ("fmi3GetString", Fmi3Call::Via(&[Call::GetString])),
    ("fmi3GetBinary", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3GetClock", Fmi3Call::Refused(NO_CLOCKS)),
    ("fmi3SetFloat32", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3SetFloat64", Fmi3Call::Via(&[Call::SetReal])),
    ("fmi3SetInt8", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3SetUInt8", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3SetInt16", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3SetUInt16", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3SetInt32", Fmi3Call::Via(&[Call::SetInteger])),
    ("fmi3SetUInt32", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3SetInt64", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3SetUInt64", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3SetBoolean", Fmi3Call::Via(&[Call::SetBoolean])),
    ("fmi3SetString", Fmi3Call::Via(&[Call::SetString])),
    ("fmi3SetBinary", Fmi3Call::Refused(NO_TYPE)),
    ("fmi3SetClock", Fmi3Call::Refused(NO_CLOCKS)),
    (
        "fmi3GetNumberOfVariableDependencies",
        Fmi3Call::Refused(NO_DEPENDENCIES),
    ),
    (
        "fmi3GetVariableDependencies",
        Fmi3Call::Refused(NO_DEPENDENCIES),
    ),
    ("fmi3GetFMUState", Fmi3Call::Via(&[Call::GetFMUstate])),
    ("fmi3SetFMUState", Fmi3Call::Via(&[Call::SetFMUstate])),
    ("fmi3FreeFMUState", Fmi3Call::Via(&[Call::FreeFMUstate])),
    (
        "fmi3SerializedFMUStateSize",
        Fmi3Call::Via(&[Call::SerializedFMUstateSize]),
    ),
    (
        "fmi3SerializeFMUState",
        Fmi3Call::Via(&[Call::SerializeFMUstate]),
    ),
    (
        "fmi3DeserializeFMUState",
        Fmi3Call::Via(&[Call::DeSerializeFMUstate]),
    ),
    (
        "fmi3GetDirectionalDerivative",
        Fmi3Call::Refused(NO_DERIVATIVES),
    ),
    (
        "fmi3GetAdjointDerivative",
        Fmi3Call::Refused(NO_DERIVATIVES),
    ),
    (
        "fmi3EnterConfigurationMode",
        Fmi3Call::Refused(NO_STRUCTURAL),
    ),
    (
        "fmi3ExitConfigurationMode",
        Fmi3Call::Refused(NO_STRUCTURAL),
    ),
    ("fmi3GetIntervalDecimal", Fmi3Call::Refused(NO_CLOCKS)),
    ("fmi3GetIntervalFraction", Fmi3Call::Refused(NO_CLOCKS)),
    ("fmi3GetShiftDecimal", Fmi3Call::Refused(NO_CLOCKS)),
    ("fmi3GetShiftFraction", Fmi3Call::Refused(NO_CLOCKS)),
    ("fmi3SetIntervalDecimal", Fmi3Call::Refused(NO_CLOCKS)),
    ("fmi3SetIntervalFraction", Fmi3Call::Refused(NO_CLOCKS)),
    ("fmi3SetShiftDecimal", Fmi3Call::Refused(NO_CLOCKS)),
    ("fmi3SetShiftFraction", Fmi3Call::Refused(NO_CLOCKS)),
    (
        "fmi3EvaluateDiscreteStates",
        Fmi3Call::Refused(NO_EVENT_MODE),
    ),
    ("fmi3UpdateDiscreteStates", Fmi3Call::Refused(NO_EVENT_MODE)),
    (
        "fmi3EnterContinuousTimeMode",
        Fmi3Call::Refused(CO_SIMULATION_ONLY),
    ),
    (
        "fmi3CompletedIntegratorStep",
        Fmi3Call::Refused(CO_SIMULATION_ONLY),
    ),
    ("fmi3SetTime", Fmi3Call::Refused(CO_SIMULATION_ONLY)),
    (
        "fmi3SetContinuousStates",
        Fmi3Call::Refused(CO_SIMULATION_ONLY),
    ),
    (
        "fmi3GetContinuousStateDerivatives",
        Fmi3Call::Refused(CO_SIMULATION_ONLY),
    ),
    (
        "fmi3GetEventIndicators",
        Fmi3Call::Refused(CO_SIMULATION_ONLY),
    ),
    (
        "fmi3GetContinuousStates",
        Fmi3Call::Refused(CO_SIMULATION_ONLY),
    ),
    (
        "fmi3GetNominalsOfContinuousStates",
        Fmi3Call::Refused(CO_SIMULATION_ONLY),
    ),
    (
        "fmi3GetNumberOfEventIndicators",
        Fmi3Call::Refused(CO_SIMULATION_ONLY),
    ),
    (
        "fmi3GetNumberOfContinuousStates",
        Fmi3Call::Refused(CO_SIMULATION_ONLY),
    ),
    ("fmi3EnterStepMode", Fmi3Call::Refused(NO_EVENT_MODE)),
    (
        "fmi3GetOutputDerivatives",
        Fmi3Call::Via(&[Call::GetRealOutputDerivatives]),
    ),
    ("fmi3DoStep", Fmi3Call::Via(&[Call::DoStep])),
    (
        "fmi3ActivateModelPartition",
        Fmi3Call::Refused(CO_SIMULATION_ONLY),
    ),
];

/// The FMI 3.0 function that runs `call` (the first of [`FMI3_CALLS`] whose
/// [`Fmi3Call::Via`] has it: `fmi3EnterInitializationMode` for `fmi2SetupExperiment`), or the
/// 2.0 name for the calls no 3.0 function runs (status inquiries, cancel, input derivatives).
pub fn function_of(call: Call) -> &'static str {
    FMI3_CALLS
        .iter()
        .find(|(_, c)| matches!(c, Fmi3Call::Via(calls) if calls.contains(&call)))
        .map(|&(n, _)| n)
        .unwrap_or_else(|| call.name())
}

/// What [`FMI3_CALLS`] says of `function` (None: not an FMI 3.0 function).
pub fn call(function: &str) -> Option<Fmi3Call> {
    FMI3_CALLS
        .iter()
        .find(|(n, _)| *n == function)
        .map(|&(_, c)| c)
}

/// The FMI 3.0 states in which `function` is allowed here: those whose 2.0 state every call
/// of its [`Fmi3Call::Via`] allows, as [`state_of`] names them (empty when refused).
pub fn allowed_states(function: &str) -> Vec<&'static str> {
    let Some(Fmi3Call::Via(calls)) = call(function) else {
        return Vec::new();
    };
    let mut out: Vec<&'static str> = State::ALL
        .iter()
        .filter(|&&s| !matches!(s, State::StepInProgress | State::StepCanceled))
        .filter(|&&s| calls.iter().all(|c| c.allowed_in(s)))
        .map(|&s| state_of(s))
        .collect();
    out.dedup();
    out
}

/// One FMI 3.0 variable as the value calls see it: its type and its elements' 2.0 value
/// references, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Values3 {
    /// The variable's type.
    pub scalar_type: ScalarType,
    /// The table's value references of its elements.
    pub elements: Vec<u32>,
}

/// The value references of an FMI 3.0 FMU: `by_vr[vr3]`, value reference 0 (`time`) included.
#[derive(Debug, Clone, PartialEq)]
pub struct ValueMap {
    by_vr: Vec<Option<Values3>>,
}

impl ValueMap {
    /// The stand-in 2.0 value reference of `time`, 3.0 value reference 0: hosts such as fmusim
    /// read the independent variable with fmi3GetFloat64, and the 2.0 table has no such
    /// variable, so the Float64 getter reads it from the instance and the setters refuse it.
    pub const TIME: u32 = u32::MAX;

    /// The map of `table`'s FMI 3.0 rendering ([`Layout::of`]).
    pub fn of(table: &VariableTable) -> ValueMap {
        let layout = Layout::of(table);
        let vars: Vec<_> = table.iter().collect();
        let mut by_vr = vec![None; layout.vars.len() + 1];
        by_vr[TIME_VR as usize] = Some(Values3 {
            scalar_type: ScalarType::Real,
            elements: vec![Self::TIME],
        });
        for v in &layout.vars {
            let first = vars[v.elements[0]];
            by_vr[v.value_reference as usize] = Some(Values3 {
                scalar_type: first.scalar_type,
                elements: v
                    .elements
                    .iter()
                    .map(|&p| vars[p].value_reference)
                    .collect(),
            });
        }
        ValueMap { by_vr }
    }

    /// The variable of value reference `vr` (`time` is one Real, [`ValueMap::TIME`]).
    pub fn get(&self, vr: u32) -> Option<&Values3> {
        self.by_vr.get(vr as usize)?.as_ref()
    }

    /// The 2.0 value references of `vrs` (3.0 ones of type `ty`), appended to `out` in order;
    /// refuses, naming the first problem and leaving `out` as it was, an unknown value
    /// reference, one of another type, or `n_values` not the total number of elements.
    pub fn expand(
        &self,
        ty: ScalarType,
        vrs: &[u32],
        n_values: usize,
        out: &mut Vec<u32>,
    ) -> Result<(), String> {
        let mut total = 0usize;
        for &vr in vrs {
            match self.get(vr) {
                Some(v) if v.scalar_type == ty => total += v.elements.len(),
                Some(v) => {
                    return Err(format!(
                        "value reference {vr} is a {} variable, not {}",
                        type_name(v.scalar_type).unwrap_or("?"),
                        type_name(ty).unwrap_or("?")
                    ))
                }
                None => {
                    return Err(format!(
                        "unknown value reference {vr} for type {}",
                        type_name(ty).unwrap_or("?")
                    ))
                }
            }
        }
        if total != n_values {
            return Err(format!(
                "nValues = {n_values}, but the {} value references hold {total} values",
                vrs.len()
            ));
        }
        for &vr in vrs {
            out.extend_from_slice(&self.get(vr).expect("checked above").elements);
        }
        Ok(())
    }

    /// The largest number of 2.0 value references one call over every variable can need
    /// (each variable once): the capacity that keeps [`ValueMap::expand`] from allocating.
    pub fn total_elements(&self) -> usize {
        self.by_vr.iter().flatten().map(|v| v.elements.len()).sum()
    }
}

/// What an FMI 3.0 instance keeps for its value calls: the [`ValueMap`], and room for the
/// expanded value references and for booleans as 2.0 integers, reserved so that a call over
/// each variable at most once does not allocate.
#[derive(Debug, Clone)]
pub struct Arrays {
    /// The FMU's FMI 3.0 value references.
    pub map: ValueMap,
    /// The 2.0 value references of the current call.
    pub vrs: Vec<u32>,
    /// Booleans of the current call as `fmi2Boolean`.
    pub flags: Vec<i32>,
}

impl Arrays {
    /// The arrays of `table`'s FMI 3.0 rendering.
    pub fn of(table: &VariableTable) -> Arrays {
        let map = ValueMap::of(table);
        let n = map.total_elements();
        Arrays {
            map,
            vrs: Vec::with_capacity(n),
            flags: Vec::with_capacity(n),
        }
    }
}

#[cfg(test)]
mod tests;
