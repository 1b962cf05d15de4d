//! The FMI 2.0 co-simulation state machine as an explicit table.
//!
//! [`STATE_TABLE`] lists, for every FMI 2.0 function that takes an instance,
//! the states in which the standard allows it (FMI 2.0.4, section 4.2.4,
//! "State Machine of Calling Sequence from Master to Slave"). The layer
//! consults it before doing anything else in every entry point.
//!
//! Deliberate deviations, all in the lenient direction for hosts that free
//! or reset instances defensively:
//! * `fmi2FreeInstance` is also accepted in `Fatal` (freeing is always safe
//!   for us and avoids leaking the instance);
//! * `fmi2SetReal` & co. in `Instantiated` also accept inputs (the standard
//!   table limits that state to variables with initial exact/approx; inputs
//!   carry a start value and the FMU Compliance Checker sets them before
//!   `fmi2SetupExperiment`).
//!
//! Which *variables* may be set in which state is [`may_set`] (footnotes of
//! the same table).

use model_description::{Causality, Initial, Variability, Variable};

/// The states of the FMI 2.0 co-simulation state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum State {
    Instantiated = 0,
    InitializationMode = 1,
    StepComplete = 2,
    /// Only reachable with asynchronous `fmi2DoStep` (fmi2Pending), which
    /// this layer never does (`canRunAsynchronuously = false`).
    StepInProgress = 3,
    /// After `fmi2DoStep` returned `fmi2Discard`.
    StepFailed = 4,
    /// After `fmi2CancelStep`; unreachable here, like `StepInProgress`.
    StepCanceled = 5,
    Terminated = 6,
    Error = 7,
    Fatal = 8,
}

impl State {
    pub const ALL: [State; 9] = [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::StepInProgress,
        State::StepFailed,
        State::StepCanceled,
        State::Terminated,
        State::Error,
        State::Fatal,
    ];

    pub const fn bit(self) -> u16 {
        1 << (self as u8)
    }

    pub fn name(self) -> &'static str {
        match self {
            State::Instantiated => "Instantiated",
            State::InitializationMode => "InitializationMode",
            State::StepComplete => "StepComplete",
            State::StepInProgress => "StepInProgress",
            State::StepFailed => "StepFailed",
            State::StepCanceled => "StepCanceled",
            State::Terminated => "Terminated",
            State::Error => "Error",
            State::Fatal => "Fatal",
        }
    }

    pub fn from_u8(x: u8) -> Option<State> {
        State::ALL.get(x as usize).copied()
    }
}

/// Every FMI 2.0 function that takes an instance (`fmi2GetTypesPlatform`,
/// `fmi2GetVersion` and `fmi2Instantiate` take none and are always allowed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Call {
    SetDebugLogging,
    FreeInstance,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    GetInteger,
    GetBoolean,
    GetString,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    GetFMUstate,
    SetFMUstate,
    FreeFMUstate,
    SerializedFMUstateSize,
    SerializeFMUstate,
    DeSerializeFMUstate,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    GetRealStatus,
    GetIntegerStatus,
    GetBooleanStatus,
    GetStringStatus,
}

use State::{
    Error as Er, Fatal as Fa, InitializationMode as Im, Instantiated as In, StepCanceled as Sc,
    StepComplete as Sp, StepFailed as Sf, StepInProgress as Si, Terminated as Te,
};

/// The table: function → states in which it may be called.
pub const STATE_TABLE: &[(Call, &[State])] = &[
    (Call::SetDebugLogging, &[In, Im, Sp, Si, Sf, Sc, Te, Er]),
    // + Fatal: see the module docs.
    (Call::FreeInstance, &[In, Im, Sp, Sf, Sc, Te, Er, Fa]),
    (Call::SetupExperiment, &[In]),
    (Call::EnterInitializationMode, &[In]),
    (Call::ExitInitializationMode, &[Im]),
    (Call::Terminate, &[Sp, Sf]),
    (Call::Reset, &[In, Im, Sp, Sf, Sc, Te, Er]),
    (Call::GetReal, &[Im, Sp, Sf, Sc, Te, Er]),
    (Call::GetInteger, &[Im, Sp, Sf, Sc, Te, Er]),
    (Call::GetBoolean, &[Im, Sp, Sf, Sc, Te, Er]),
    (Call::GetString, &[Im, Sp, Sf, Sc, Te, Er]),
    (Call::SetReal, &[In, Im, Sp]),
    (Call::SetInteger, &[In, Im, Sp]),
    (Call::SetBoolean, &[In, Im, Sp]),
    (Call::SetString, &[In, Im, Sp]),
    (Call::GetFMUstate, &[In, Im, Sp, Sf, Sc, Te, Er]),
    (Call::SetFMUstate, &[In, Im, Sp, Sf, Sc, Te, Er]),
    (Call::FreeFMUstate, &[In, Im, Sp, Sf, Sc, Te, Er]),
    (Call::SerializedFMUstateSize, &[In, Im, Sp, Sf, Sc, Te, Er]),
    (Call::SerializeFMUstate, &[In, Im, Sp, Sf, Sc, Te, Er]),
    (Call::DeSerializeFMUstate, &[In, Im, Sp, Sf, Sc, Te, Er]),
    (Call::GetDirectionalDerivative, &[Im, Sp, Sf, Sc, Te, Er]),
    (Call::SetRealInputDerivatives, &[In, Im, Sp]),
    (Call::GetRealOutputDerivatives, &[Sp, Sf, Sc, Te, Er]),
    (Call::DoStep, &[Sp]),
    (Call::CancelStep, &[Si]),
    (Call::GetStatus, &[Sp, Si, Sf, Te]),
    (Call::GetRealStatus, &[Sp, Si, Sf, Te]),
    (Call::GetIntegerStatus, &[Sp, Si, Sf, Te]),
    (Call::GetBooleanStatus, &[Sp, Si, Sf, Te]),
    (Call::GetStringStatus, &[Sp, Si, Sf, Te]),
];

/// MASKS[call as usize]: the states of [`STATE_TABLE`] in which the call is allowed, as bits.
const MASKS: [u16; Call::ALL.len()] = {
    let mut masks = [0u16; Call::ALL.len()];
    let mut i = 0;
    while i < STATE_TABLE.len() {
        let (call, states) = STATE_TABLE[i];
        let mut j = 0;
        while j < states.len() {
            masks[call as usize] |= states[j].bit();
            j += 1;
        }
        i += 1;
    }
    masks
};

impl Call {
    pub const ALL: [Call; 31] = [
        Call::SetDebugLogging,
        Call::FreeInstance,
        Call::SetupExperiment,
        Call::EnterInitializationMode,
        Call::ExitInitializationMode,
        Call::Terminate,
        Call::Reset,
        Call::GetReal,
        Call::GetInteger,
        Call::GetBoolean,
        Call::GetString,
        Call::SetReal,
        Call::SetInteger,
        Call::SetBoolean,
        Call::SetString,
        Call::GetFMUstate,
        Call::SetFMUstate,
        Call::FreeFMUstate,
        Call::SerializedFMUstateSize,
        Call::SerializeFMUstate,
        Call::DeSerializeFMUstate,
        Call::GetDirectionalDerivative,
        Call::SetRealInputDerivatives,
        Call::GetRealOutputDerivatives,
        Call::DoStep,
        Call::CancelStep,
        Call::GetStatus,
        Call::GetRealStatus,
        Call::GetIntegerStatus,
        Call::GetBooleanStatus,
        Call::GetStringStatus,
    ];

    /// The C function name, for log messages.
    pub fn name(self) -> &'static str {
        match self {
            Call::SetDebugLogging => "fmi2SetDebugLogging",
            Call::FreeInstance => "fmi2FreeInstance",
            Call::SetupExperiment => "fmi2SetupExperiment",
            Call::EnterInitializationMode => "fmi2EnterInitializationMode",
            Call::ExitInitializationMode => "fmi2ExitInitializationMode",
            Call::Terminate => "fmi2Terminate",
            Call::Reset => "fmi2Reset",
            Call::GetReal => "fmi2GetReal",
            Call::GetInteger => "fmi2GetInteger",
            Call::GetBoolean => "fmi2GetBoolean",
            Call::GetString => "fmi2GetString",
            Call::SetReal => "fmi2SetReal",
            Call::SetInteger => "fmi2SetInteger",
            Call::SetBoolean => "fmi2SetBoolean",
            Call::SetString => "fmi2SetString",
            Call::GetFMUstate => "fmi2GetFMUstate",
            Call::SetFMUstate => "fmi2SetFMUstate",
            Call::FreeFMUstate => "fmi2FreeFMUstate",
            Call::SerializedFMUstateSize => "fmi2SerializedFMUstateSize",
            Call::SerializeFMUstate => "fmi2SerializeFMUstate",
            Call::DeSerializeFMUstate => "fmi2DeSerializeFMUstate",
            Call::GetDirectionalDerivative => "fmi2GetDirectionalDerivative",
            Call::SetRealInputDerivatives => "fmi2SetRealInputDerivatives",
            Call::GetRealOutputDerivatives => "fmi2GetRealOutputDerivatives",
            Call::DoStep => "fmi2DoStep",
            Call::CancelStep => "fmi2CancelStep",
            Call::GetStatus => "fmi2GetStatus",
            Call::GetRealStatus => "fmi2GetRealStatus",
            Call::GetIntegerStatus => "fmi2GetIntegerStatus",
            Call::GetBooleanStatus => "fmi2GetBooleanStatus",
            Call::GetStringStatus => "fmi2GetStringStatus",
        }
    }

    /// The allowed states from [`STATE_TABLE`].
    pub fn allowed_states(self) -> &'static [State] {
        let mut i = 0;
        while i < STATE_TABLE.len() {
            if STATE_TABLE[i].0 as u8 == self as u8 {
                return STATE_TABLE[i].1;
            }
            i += 1;
        }
        &[]
    }

    /// Bit mask of [`allowed_states`](Self::allowed_states) (one load: the masks are computed
    /// from [`STATE_TABLE`] at compile time).
    pub fn mask(self) -> u16 {
        MASKS[self as usize]
    }

    pub fn allowed_in(self, s: State) -> bool {
        self.mask() & s.bit() != 0
    }
}

/// Whether `var` may be set (`fmi2SetXXX`) in state `s` (footnotes of the
/// FMI 2.0 CS state table):
/// * Instantiated: variability ≠ constant and initial exact/approx (plus
///   inputs, see the module docs);
/// * InitializationMode: variability ≠ constant and initial exact, or
///   causality input;
/// * StepComplete: causality input, or a tunable parameter;
/// * elsewhere: never.
pub fn may_set(var: &Variable, s: State) -> bool {
    let init = var.effective_initial();
    let not_constant = var.variability != Variability::Constant;
    let input = var.causality == Causality::Input;
    match s {
        State::Instantiated => {
            input || (not_constant && matches!(init, Some(Initial::Exact) | Some(Initial::Approx)))
        }
        State::InitializationMode => input || (not_constant && init == Some(Initial::Exact)),
        State::StepComplete => {
            input
                || (var.causality == Causality::Parameter
                    && var.variability == Variability::Tunable)
        }
        _ => false,
    }
}

/// The states (bits of [`State::bit`]) in which [`may_set`] allows setting `var`.
pub fn settable_mask(var: &Variable) -> u16 {
    State::ALL
        .iter()
        .filter(|&&s| may_set(var, s))
        .fold(0, |m, s| m | s.bit())
}

#[cfg(test)]
mod tests {
    use super::*;
    use model_description::{ScalarType, Start};

    #[test]
    fn every_call_has_one_row() {
        for c in Call::ALL {
            let rows = STATE_TABLE.iter().filter(|(k, _)| *k == c).count();
            assert_eq!(rows, 1, "{c:?}");
        }
        assert_eq!(STATE_TABLE.len(), Call::ALL.len());
    }

    #[test]
    fn key_rows() {
        use State::*;
        assert!(Call::DoStep.allowed_in(StepComplete));
        for s in [
            Instantiated,
            InitializationMode,
            StepFailed,
            Terminated,
            Error,
            Fatal,
        ] {
            assert!(!Call::DoStep.allowed_in(s), "{s:?}");
        }
        assert!(Call::SetupExperiment.allowed_in(Instantiated));
        assert!(!Call::SetupExperiment.allowed_in(InitializationMode));
        assert!(!Call::GetReal.allowed_in(Instantiated));
        assert!(Call::GetReal.allowed_in(Error));
        assert!(Call::GetBooleanStatus.allowed_in(StepFailed));
        assert!(Call::GetBooleanStatus.allowed_in(Terminated));
        assert!(!Call::Terminate.allowed_in(Terminated));
        assert!(Call::Reset.allowed_in(Error));
        assert!(!Call::Reset.allowed_in(Fatal));
        assert!(!Call::SetReal.allowed_in(Terminated));
        assert!(Call::SetFMUstate.allowed_in(StepFailed));
        // Nothing but FreeInstance in Fatal.
        for c in Call::ALL {
            assert_eq!(c.allowed_in(Fatal), c == Call::FreeInstance, "{c:?}");
        }
        // StepInProgress only for the async-related calls and logging.
        for c in Call::ALL {
            if c.allowed_in(StepInProgress) {
                assert!(matches!(
                    c,
                    Call::SetDebugLogging
                        | Call::CancelStep
                        | Call::GetStatus
                        | Call::GetRealStatus
                        | Call::GetIntegerStatus
                        | Call::GetBooleanStatus
                        | Call::GetStringStatus
                ));
            }
        }
    }

    #[test]
    fn compile_time_masks_are_the_table() {
        for c in Call::ALL {
            for s in State::ALL {
                assert_eq!(
                    c.allowed_in(s),
                    c.allowed_states().contains(&s),
                    "{} in {}",
                    c.name(),
                    s.name()
                );
            }
        }
    }

    #[test]
    fn state_roundtrip() {
        for s in State::ALL {
            assert_eq!(State::from_u8(s as u8), Some(s));
        }
        assert_eq!(State::from_u8(9), None);
    }

    #[test]
    fn settable_per_state() {
        use State::*;
        let input = Variable::real_input("y", 1, 0.0);
        let output = Variable::real_output("u", 2);
        let tunable = Variable::real_parameter("k", 3, Variability::Tunable, 1.0);
        let fixed = Variable::real_parameter("n", 4, Variability::Fixed, 1.0);
        let calc = Variable::new(
            "c",
            5,
            ScalarType::Real,
            Causality::CalculatedParameter,
            Variability::Fixed,
        );
        let approx_out = Variable::real_output("a", 6)
            .with_initial(Initial::Approx)
            .with_start(Start::Real(0.0));
        let constant = Variable::new(
            "k0",
            7,
            ScalarType::Real,
            Causality::Output,
            Variability::Constant,
        )
        .with_start(Start::Real(1.0));

        for v in [
            &input,
            &output,
            &tunable,
            &fixed,
            &calc,
            &approx_out,
            &constant,
        ] {
            for s in State::ALL {
                assert_eq!(settable_mask(v) & s.bit() != 0, may_set(v, s));
            }
        }
        for s in [Instantiated, InitializationMode, StepComplete] {
            assert!(may_set(&input, s));
            assert!(!may_set(&output, s));
            assert!(may_set(&tunable, s));
            assert!(!may_set(&calc, s));
            assert!(!may_set(&constant, s));
        }
        assert!(may_set(&fixed, Instantiated));
        assert!(may_set(&fixed, InitializationMode));
        assert!(!may_set(&fixed, StepComplete));
        assert!(may_set(&approx_out, Instantiated));
        assert!(!may_set(&approx_out, InitializationMode));
        for s in [StepFailed, Terminated, Error, Fatal] {
            assert!(!may_set(&input, s));
            assert!(!may_set(&tunable, s));
        }
    }
}
