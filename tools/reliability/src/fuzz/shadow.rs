//! The shadow of the FMI state machine: what the legal generator needs to know of an instance.

use crate::host::{Fixture, DISCARD, OK, WARNING};
use fmi2_slave::fmustate;

use super::exec::*;
use super::ops::*;

/// A state-table shadow of the instance (what the legal generator needs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum St {
    Instantiated,
    Init,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
    Fatal,
}

#[derive(Clone, Copy, Debug)]
pub(crate) struct Shadow {
    pub(crate) st: St,
    pub(crate) time: f64,
    pub(crate) stop: Option<f64>,
    pub(crate) set_up: bool,
    /// Inputs may hold NaN measurements: bad samples can make a step fail (model failure).
    pub(crate) risky: bool,
}

impl Shadow {
    pub(crate) fn new() -> Shadow {
        Shadow {
            st: St::Instantiated,
            time: 0.0,
            stop: None,
            set_up: false,
            risky: false,
        }
    }

    /// The shadow of a state blob of the fixture's FMU, read through the layer's decoder.
    pub(crate) fn from_blob(b: &[u8], fx: &Fixture) -> Option<Shadow> {
        use fmi2_slave::state::State as L;
        let (l, _) = fmustate::decode(b, fmustate::fnv1a64(fx.guid.as_bytes())).ok()?;
        let st = match l.state {
            L::Instantiated => St::Instantiated,
            L::InitializationMode => St::Init,
            L::StepComplete => St::StepComplete,
            L::StepFailed => St::StepFailed,
            L::Terminated => St::Terminated,
            L::Error => St::Error,
            _ => return None,
        };
        Some(Shadow {
            st,
            time: l.time,
            stop: l.stop_time,
            set_up: l.experiment_set_up,
            risky: true,
        })
    }
}

/// The shadow after a kept call.
pub(crate) fn advance(op: &Op, out: &Outcome, mut sh: Shadow, env: &Env<'_>) -> Shadow {
    let ok = out.status == OK || out.status == WARNING;
    if !ok {
        // A model failure of a state-changing call.
        if out.status == DISCARD {
            sh.st = St::StepFailed;
        } else {
            sh.st = St::Error;
        }
        return sh;
    }
    match op {
        Op::Setup {
            start,
            stop_def,
            stop,
            ..
        } => {
            sh.time = *start;
            sh.stop = (*stop_def != 0).then_some(*stop);
            sh.set_up = true;
        }
        Op::EnterInit => {
            if !sh.set_up {
                sh.time = 0.0;
            }
            sh.st = St::Init;
        }
        Op::ExitInit => sh.st = St::StepComplete,
        Op::DoStep { t, h, .. } => sh.time = t + h,
        Op::Terminate => sh.st = St::Terminated,
        Op::Reset => {
            sh = Shadow::new();
        }
        Op::SetState(Handle::Slot(i)) => {
            if let Some(s) = env.slot_shadow[*i] {
                sh = s;
            }
        }
        _ => {}
    }
    sh
}
