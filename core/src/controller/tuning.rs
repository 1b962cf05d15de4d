//! The controller's side of the identification experiment ([`crate::tune`]): starting it from
//! manual, running it inside [`Controller::step`], and applying its proposal.

use super::{Controller, ControllerError, Mode};
use crate::tune::{self, Status};
use alloc::string::String;

impl Controller {
    /// The experiment's state (status, plan, measurements, proposal).
    pub fn tune_state(&self) -> &tune::State {
        &self.state.tune
    }

    /// The experiment's settings.
    pub fn tune_settings(&self) -> &tune::Settings {
        &self.tunables.tune
    }

    /// The experiment's design (sampling period, windows).
    pub fn tune_design(&self) -> &tune::Design {
        &self.design.tune
    }

    /// Set `tune_amplitude[i]` (units of u_i, > 0); used by the next experiment.
    pub fn set_tune_amplitude(&mut self, i: usize, v: f64) -> Result<(), ControllerError> {
        if !(v.is_finite() && v > 0.0) {
            return Err(ControllerError::Parameter(alloc::format!(
                "tune_amplitude[{}] = {v}: must be > 0 (units of u)",
                i + 1
            )));
        }
        self.tunables.tune.amplitude[i] = v;
        Ok(())
    }

    /// Set `tune_time_constant[j]` (s, > 0); used by the next experiment.
    pub fn set_tune_time_constant(&mut self, j: usize, v: f64) -> Result<(), ControllerError> {
        if !(v.is_finite() && v > 0.0) {
            return Err(ControllerError::Parameter(alloc::format!(
                "tune_time_constant[{}] = {v}: must be > 0 s",
                j + 1
            )));
        }
        self.tunables.tune.time_constant[j] = v;
        Ok(())
    }

    /// Set `tune_apply`: apply a successful experiment's proposal at once.
    pub fn set_tune_apply(&mut self, apply: bool) {
        self.tunables.tune.apply = apply;
    }

    /// The experiment back to "not run", its settings back to the configuration's.
    pub(super) fn reset_tune(&mut self) {
        let s = &mut self.state.tune;
        s.status = Status::Idle;
        s.failure = tune::Failure::None;
        s.k = 0;
        s.offset.iter_mut().for_each(|v| *v = 0.0);
        s.analysis.reset();
        let cfg = &self.design.cfg;
        for (a, inp) in self.tunables.tune.amplitude.iter_mut().zip(&cfg.input) {
            *a = inp.tune_amplitude_or_default();
        }
        for (t, c) in self
            .tunables
            .tune
            .time_constant
            .iter_mut()
            .zip(&cfg.channel)
        {
            *t = c
                .tune_time_constant
                .unwrap_or_else(|| tune::default_time_constant(c));
        }
        self.tunables.tune.apply = false;
    }

    /// The mode is about to change to `mode`: start, abort or apply the experiment.
    pub(super) fn switch_tune_mode(&mut self, mode: Mode) {
        let running = self.state.tune.status == Status::Running;
        if mode == Mode::Tune && !running {
            let (d, t, s) = (&self.design, &self.tunables, &mut self.state);
            d.tune.start(&t.tune, &t.manual, &t.limits, &mut s.tune);
        } else if mode != Mode::Tune && running {
            let s = &mut self.state.tune;
            s.status = Status::Failed;
            s.failure = tune::Failure::Aborted;
            s.offset.iter_mut().for_each(|v| *v = 0.0);
        } else if mode == Mode::Automatic && self.state.tune.status == Status::Done {
            let _ = self.apply_proposal();
        }
    }

    /// Whether the experiment is not running (after a set_mode(Tune): refused at once).
    pub(super) fn tune_refused(&self) -> bool {
        self.state.tune.status != Status::Running
    }

    /// One sample of a running experiment, after the estimates of this sample; when it ends
    /// the controller goes back to manual (u0 held).
    pub(super) fn tune_sample(&mut self, y_ok: bool) {
        let (d, t, s) = (&self.design, &self.tunables, &mut self.state);
        d.tune
            .step(&t.tune, &mut s.tune, &s.u_last, &s.u, &s.est, y_ok);
        if s.tune.status != Status::Running {
            self.tunables.mode = Mode::Manual;
        }
    }

    /// After a sample: apply a successful experiment's proposal if `tune_apply` asks for it.
    pub(super) fn tune_finish(&mut self) {
        if self.state.tune.status == Status::Done && self.tunables.tune.apply {
            let _ = self.apply_proposal();
        }
    }

    /// Apply the proposal of the last experiment (α, K_P, K_I, K_D) and switch to automatic.
    /// Refused, and nothing changed, without a successful experiment, or when the proposal
    /// needs another order than the configured one (a structural change: use `modelfree tune`
    /// to write a configuration). Bumpless: integrators start at zero (the proposal has no
    /// integral action; F, estimated with the new α from the next sample on, takes over).
    pub fn apply_proposal(&mut self) -> Result<(), ControllerError> {
        let s = &self.state.tune;
        if s.status != Status::Done {
            return Err(ControllerError::Parameter(String::from(
                "no tune proposal to apply (run mode = 3 to completion first)",
            )));
        }
        let p = &s.proposal;
        if let Some(j) = (0..self.design.m).find(|&j| p.order[j] != self.design.order[j]) {
            return Err(ControllerError::Parameter(alloc::format!(
                "channel {}: the proposal needs order {} (configured {}): write a configuration with `modelfree tune` instead",
                j + 1,
                p.order[j],
                self.design.order[j]
            )));
        }
        self.tunables.alpha.copy_from_slice(&p.alpha);
        self.applied.pending = self.tunables.alpha != self.applied.alpha;
        for j in 0..self.design.m {
            let g = &mut self.tunables.gains[j];
            g.kp = p.kp[j];
            g.ki = p.ki[j];
            g.kd = p.kd[j];
            self.state.integ[j] = 0.0;
        }
        self.state.tune.status = Status::Applied;
        self.tunables.mode = Mode::Automatic;
        Ok(())
    }
}
