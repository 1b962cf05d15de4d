//! When the controller FMU samples. Sampling instants are the multiples of `sample_period` from
//! the start time (every communication point when it is 0). The sample of an instant is taken
//! at the first output read or `fmi2DoStep` there; what undoing it needs is kept (a
//! `controller::Undo`), so that inputs or tunables set again at the same instant redo the
//! sample from the state before it instead of pushing a second one.

use fmi2_slave::{LogStatus, ModelError, ModelResult};
use modelfree_core::controller::{
    Controller, ControllerConfig, ControllerError, Gains, Limits, Reference, ReferenceSource,
    Sample, StepStatus,
};

use crate::variables::{setting_name, Binding};
use crate::ControllerFmu;

/// Where the sample of the current instant stands.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Sampling {
    /// No sample taken at the current instant.
    Due,
    /// The sample of instant `at` was taken from the inputs and tunables as they are now.
    Taken { at: f64 },
    /// The sample of `at` was taken, and inputs or tunables were set since, perhaps back to
    /// the values it used; `tunables_recorded`: those are in `sampled_tunables`.
    Touched { at: f64, tunables_recorded: bool },
    /// The sample of `at` must be redone (an FMU state restored with a change pending).
    Stale { at: f64 },
}

impl Sampling {
    /// The instant of the sample last taken.
    pub(crate) fn at(self) -> Option<f64> {
        match self {
            Sampling::Due => None,
            Sampling::Taken { at } | Sampling::Touched { at, .. } | Sampling::Stale { at } => {
                Some(at)
            }
        }
    }
}

/// The inputs held between sampling instants: six blocks of m values (y, y_ref, dy_ref,
/// ddy_ref, setpoint, u_applied) in one vector, so that remembering and comparing them is one
/// pass.
pub(crate) struct Inputs<'a> {
    v: &'a [f64],
    m: usize,
}

impl<'a> Inputs<'a> {
    const BLOCKS: usize = 6;

    pub(crate) fn new(v: &'a [f64], m: usize) -> Self {
        Inputs { v, m }
    }

    /// The start values of the inputs of a configuration.
    pub(crate) fn start_values(cfg: &ControllerConfig) -> Vec<f64> {
        let m = cfg.m();
        let initial_ref = || cfg.channel.iter().map(|c| c.initial_reference);
        let v: Vec<f64> = std::iter::repeat_n(0.0, m)
            .chain(initial_ref())
            .chain(std::iter::repeat_n(0.0, 2 * m))
            .chain(initial_ref())
            .chain(cfg.input.iter().map(|i| i.u0))
            .collect();
        debug_assert_eq!(v.len(), Self::BLOCKS * m);
        v
    }

    /// Number of values for m channels.
    pub(crate) fn len(m: usize) -> usize {
        Self::BLOCKS * m
    }

    fn block(&self, k: usize) -> &'a [f64] {
        &self.v[k * self.m..(k + 1) * self.m]
    }
    pub(crate) fn y(&self) -> &'a [f64] {
        self.block(0)
    }
    pub(crate) fn y_ref(&self) -> &'a [f64] {
        self.block(1)
    }
    pub(crate) fn dy_ref(&self) -> &'a [f64] {
        self.block(2)
    }
    pub(crate) fn ddy_ref(&self) -> &'a [f64] {
        self.block(3)
    }
    pub(crate) fn setpoint(&self) -> &'a [f64] {
        self.block(4)
    }
    pub(crate) fn u_applied(&self) -> &'a [f64] {
        self.block(5)
    }

    /// Position of an input binding (None for anything else).
    pub(crate) fn slot(m: usize, b: Binding) -> Option<usize> {
        let (k, j) = match b {
            Binding::Y(j) => (0, j),
            Binding::YRef(j) => (1, j),
            Binding::DyRef(j) => (2, j),
            Binding::DdyRef(j) => (3, j),
            Binding::Setpoint(j) => (4, j),
            Binding::UApplied(i) => (5, i),
            _ => return None,
        };
        Some(k * m + j)
    }
}

impl ControllerFmu {
    pub(crate) fn is_sampling_instant(&self, t: f64) -> bool {
        let sp = self.cfg.sample_period;
        if sp == 0.0 {
            return true;
        }
        // Nearest whole number of periods.
        let k = ((t - self.data.start_time) / sp).round();
        (t - (self.data.start_time + k * sp)).abs() <= 1e-9 * t.abs().max(1.0)
    }

    /// Take (or redo) the sample of the current instant if it is a sampling instant.
    pub(crate) fn ensure_sample(&mut self) -> Result<(), String> {
        let t = self.data.time;
        let same = |s: f64| (s - t).abs() <= 1e-9 * t.abs().max(1.0);
        let redo = match self.sampling {
            // The common case: every output read after the first, and fmi2DoStep after a read.
            Sampling::Taken { at } if at == t => return self.outcome(),
            _ if !self.is_sampling_instant(t) => return Ok(()),
            Sampling::Taken { at } if same(at) => return self.outcome(),
            Sampling::Touched { at, .. } if same(at) => {
                let mut scratch = std::mem::take(&mut self.tunables_scratch);
                let changed = self.changed_since_sample(&mut scratch);
                self.tunables_scratch = scratch;
                if !changed {
                    self.sampling = Sampling::Taken { at };
                    return self.outcome();
                }
                true
            }
            Sampling::Stale { at } => same(at),
            _ => false,
        };
        self.sample(t, redo)
    }

    /// The outcome of the sample taken at the current instant, reported again.
    fn outcome(&self) -> Result<(), String> {
        self.failure.clone().map_or(Ok(()), Err)
    }

    /// Whether anything a sample depends on differs, to the bit, from what the last sample
    /// used (a set that was undone, or set back to the same value, is no change); `scratch`:
    /// room to serialise the tunables into.
    pub(crate) fn changed_since_sample(&self, scratch: &mut Vec<u8>) -> bool {
        let differ =
            |a: &[f64], b: &[f64]| a.iter().zip(b).any(|(x, y)| x.to_bits() != y.to_bits());
        match self.sampling {
            Sampling::Due | Sampling::Taken { .. } => false,
            Sampling::Stale { .. } => true,
            Sampling::Touched {
                tunables_recorded, ..
            } => {
                if differ(&self.data.inputs, &self.sampled_inputs) {
                    return true;
                }
                if !tunables_recorded {
                    return false;
                }
                *scratch = serialize_into(self.ctrl.tunables(), std::mem::take(scratch));
                *scratch != self.sampled_tunables
            }
        }
    }

    /// Take the sample of instant `t` with the inputs held, saving in `data.before` what
    /// undoing it needs; `redo`: undo the one taken at `t` first.
    pub(crate) fn sample(&mut self, t: f64, redo: bool) -> Result<(), String> {
        self.sampling = Sampling::Taken { at: t };
        self.sampled_inputs.copy_from_slice(&self.data.inputs);
        let inp = Inputs::new(&self.data.inputs, self.cfg.m());
        let reference = match self.cfg.reference {
            ReferenceSource::External => Reference::External {
                y: inp.y_ref(),
                dy: inp.dy_ref(),
                ddy: inp.ddy_ref(),
            },
            ReferenceSource::Generator => Reference::Setpoint(inp.setpoint()),
        };
        let s = Sample {
            t,
            y: inp.y(),
            reference,
            u_applied: self.cfg.u_applied.then(|| inp.u_applied()),
        };
        let result = if redo {
            self.ctrl.redo(&s, &mut self.data.before)
        } else {
            self.ctrl.step_undoable(&s, &mut self.data.before)
        };
        self.failure = match result {
            Ok(StepStatus::Ok) => None,
            Ok(StepStatus::BadSampleHeld) => {
                self.logger.log_fmt(
                    LogStatus::Warning,
                    "logController",
                    format_args!(
                        "t = {t}: NaN or infinite measurement, u held ({} in a row)",
                        self.ctrl.bad_samples()
                    ),
                );
                None
            }
            Err(e @ ControllerError::TooManyBadSamples { .. }) => Some(format!(
                "t = {t}: {e} (bad_sample_limit = {})",
                self.cfg.bad_sample_limit
            )),
            Err(e) => Some(format!("t = {t}: {e}")),
        };
        self.outcome()
    }

    /// Every sampling instant strictly inside the step from `current_time` to `end`, with the
    /// inputs held.
    pub(crate) fn sample_inside(&mut self, current_time: f64, end: f64) -> ModelResult<()> {
        let sp = self.cfg.sample_period;
        if sp <= 0.0 {
            return Ok(());
        }
        let start = self.data.start_time;
        let mut k = ((current_time - start) / sp).floor() + 1.0;
        loop {
            let tk = start + k * sp;
            if tk >= end - 1e-9 * end.abs().max(1.0) {
                return Ok(());
            }
            if tk > current_time + 1e-9 * current_time.abs().max(1.0) {
                self.data.time = tk;
                self.sample(tk, false).map_err(ModelError::Error)?;
            }
            k += 1.0;
        }
    }

    /// An input value set by the host.
    pub(crate) fn set_input(&mut self, b: Binding, v: f64) {
        let Some(k) = Inputs::slot(self.cfg.m(), b) else {
            return;
        };
        let slot = &mut self.data.inputs[k];
        if slot.to_bits() != v.to_bits() {
            *slot = v;
            self.inputs_changed();
        }
    }

    /// Some input changed since the sample of the current instant.
    pub(crate) fn inputs_changed(&mut self) {
        if let Sampling::Taken { at } = self.sampling {
            self.sampling = Sampling::Touched {
                at,
                tunables_recorded: false,
            };
        }
    }

    /// Apply a tunable change; the sample of the current instant is redone with it when an
    /// output is read again.
    pub(crate) fn tune(
        &mut self,
        f: impl Fn(&mut Controller) -> Result<(), ControllerError>,
    ) -> ModelResult<()> {
        let at = match self.sampling {
            Sampling::Taken { at } => Some(at),
            Sampling::Touched {
                at,
                tunables_recorded: false,
            } => Some(at),
            _ => None,
        };
        if let Some(at) = at {
            // Until now the tunables are those the last sample used.
            let record = std::mem::take(&mut self.sampled_tunables);
            self.sampled_tunables = serialize_into(self.ctrl.tunables(), record);
            self.sampling = Sampling::Touched {
                at,
                tunables_recorded: true,
            };
        }
        // A setting the controller refuses is named as the host knows it: its variable.
        f(&mut self.ctrl).map_err(|e| ModelError::Error(e.named(&setting_name)))
    }

    /// Change one gain of channel j.
    pub(crate) fn tune_gains(&mut self, j: usize, f: impl Fn(&mut Gains)) -> ModelResult<()> {
        self.tune(|c| {
            let mut g = c.gains(j);
            f(&mut g);
            c.set_gains(j, g)
        })
    }

    /// Change one limit of input i.
    pub(crate) fn tune_limits(&mut self, i: usize, f: impl Fn(&mut Limits)) -> ModelResult<()> {
        self.tune(|c| {
            let mut l = c.limits(i);
            f(&mut l);
            c.set_limits(i, l)
        })
    }
}

/// `value` serialised into `buf` (cleared first; no allocation once it is large enough).
pub(crate) fn serialize_into<T: serde::Serialize>(value: &T, mut buf: Vec<u8>) -> Vec<u8> {
    buf.clear();
    postcard::to_extend(value, buf).expect("serialising into a Vec cannot fail")
}
