//! The controller's side of the identification experiment ([`crate::tune`]): starting it from
//! manual, running it inside [`Controller::step`], and applying its proposal.

use super::{Controller, ControllerError, Mode};
use crate::tune::{self, Setting, Status};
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

    /// Set input i's excitation amplitude ([`Setting::Amplitude`]); used by the next experiment.
    pub fn set_tune_amplitude(&mut self, i: usize, v: f64) -> Result<(), ControllerError> {
        setting(Setting::Amplitude(i), v)?;
        self.tunables.tune.amplitude[i] = v;
        Ok(())
    }

    /// Set channel j's requested τ ([`Setting::TimeConstant`]); used by the next experiment.
    pub fn set_tune_time_constant(&mut self, j: usize, v: f64) -> Result<(), ControllerError> {
        setting(Setting::TimeConstant(j), v)?;
        self.tunables.tune.time_constant[j] = v;
        Ok(())
    }

    /// Set channel j's deviation limit ([`Setting::DeviationLimit`]); used from the next sample.
    pub fn set_tune_deviation_limit(&mut self, j: usize, v: f64) -> Result<(), ControllerError> {
        setting(Setting::DeviationLimit(j), v)?;
        self.tunables.tune.deviation_limit[j] = v;
        Ok(())
    }

    /// Set the rest before the experiment ([`Setting::RestTime`]); used by the next experiment.
    pub fn set_tune_rest_time(&mut self, v: f64) -> Result<(), ControllerError> {
        setting(Setting::RestTime, v)?;
        self.tunables.tune.rest_time = v;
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
        s.started = 0;
        s.offset.iter_mut().for_each(|v| *v = 0.0);
        s.analysis.reset();
        // The configuration's settings, no experiment asked for, accepted or applied.
        self.tunables.tune = tune::Settings::from_config(&self.design.cfg);
    }

    /// The mode is about to change to `mode`. Tunables only: what this means for the state
    /// happens at the next sample ([`Controller::step`]), so that a redone sample sees it too.
    pub(super) fn switch_tune_mode(&mut self, mode: Mode) {
        let now = self.effective_mode();
        let t = &mut self.tunables.tune;
        if mode == Mode::Tune && now != Mode::Tune {
            t.request = t.request.wrapping_add(1);
        } else if mode == Mode::Automatic {
            // Accept the proposal of the latest experiment (applied when it is done).
            t.accept = t.request;
        }
    }

    /// Whether the running experiment is at its last sample and its proposal was accepted
    /// (mode = 0 set at the instant it concludes): it is allowed to conclude.
    fn finishing(&self) -> bool {
        let (t, s) = (&self.tunables, &self.state.tune);
        s.status == Status::Running
            && t.mode == Mode::Automatic
            && t.tune.accept == s.started
            && s.k + 1 >= s.plan.samples()
    }

    /// At the start of a sample: start a requested experiment, abort one whose mode was left,
    /// apply a done one's proposal when it was accepted (mode = 0) or `tune_apply` asks for
    /// it (tunables: α, gains, automatic; state: applied, integrators from zero), else return
    /// an ended one to manual. Idempotent.
    pub(super) fn tune_boundary(&mut self) {
        let (d, t, s) = (&self.design, &self.tunables, &mut self.state);
        if t.mode == Mode::Tune && s.tune.started != t.tune.request {
            d.tune.start(&t.tune, &t.manual, &t.limits, &mut s.tune);
            s.tune.started = t.tune.request;
        } else if t.mode != Mode::Tune && s.tune.status == Status::Running && !self.finishing() {
            let s = &mut self.state.tune;
            s.status = Status::Failed;
            s.failure = tune::Failure::Aborted;
            s.offset.iter_mut().for_each(|v| *v = 0.0);
        }
        let (t, s) = (&self.tunables, &self.state.tune);
        let wanted = t.tune.apply || (t.tune.accept == s.started && t.mode == Mode::Automatic);
        if wanted && self.applicable().is_ok() {
            let _ = self.apply_proposal();
        } else if self.tunables.mode == Mode::Tune && self.effective_mode() == Mode::Manual {
            self.tunables.mode = Mode::Manual;
        }
        let (t, st) = (&self.tunables, &mut self.state);
        if st.tune.status == Status::Done
            && st.tune.started != 0
            && t.tune.applied == st.tune.started
        {
            st.tune.status = Status::Applied;
            st.head.integ.iter_mut().for_each(|v| *v = 0.0);
        }
    }

    /// One sample of a running experiment, after the estimates of this sample. When it ends,
    /// u goes back to u0 at once (offsets zero, manual law); the mode changes at the next
    /// sample's start.
    pub(super) fn tune_sample(&mut self, y_ok: bool) {
        let (d, t, s) = (&self.design, &self.tunables, &mut self.state);
        if s.tune.status == Status::Running {
            d.tune.step(
                &t.tune,
                &mut s.tune,
                &s.head.u_last,
                &s.head.u,
                &s.head.est,
                y_ok,
            );
        }
    }

    /// Whether a sample can change the experiment's state: it is asked for (mode = 3), running,
    /// or done with its proposal not yet applied. [`Controller::step`] skips the experiment
    /// otherwise, and [`Controller::step_undoable`] saves its state only then.
    pub(super) fn tune_engaged(&self) -> bool {
        self.tunables.mode == Mode::Tune
            || matches!(self.state.tune.status, Status::Running | Status::Done)
    }

    /// The mode the controller acts in: a requested experiment not yet started, or one
    /// running (also at its last sample when mode = 0 accepted it), counts as tune; an ended
    /// one as manual, or automatic when its proposal is about to be applied.
    pub(super) fn effective_mode(&self) -> Mode {
        let (t, s) = (&self.tunables, &self.state.tune);
        if self.finishing() {
            return Mode::Tune;
        }
        match t.mode {
            Mode::Tune if s.started != t.tune.request || s.status == Status::Running => Mode::Tune,
            Mode::Tune if t.tune.apply && self.applicable().is_ok() => Mode::Automatic,
            Mode::Tune => Mode::Manual,
            m => m,
        }
    }

    /// Make an ended experiment's consequences part of the tunables and the state (what the
    /// start of the next sample does). Idempotent.
    pub fn commit_tune(&mut self) {
        if self.state.tune.status != Status::Running && self.tune_engaged() {
            self.tune_boundary();
        }
    }

    /// Whether the last experiment's proposal can be applied to this controller (and why not).
    pub fn proposal_applicable(&self) -> Result<(), ControllerError> {
        self.applicable()
    }

    fn applicable(&self) -> Result<(), ControllerError> {
        let s = &self.state.tune;
        if s.status != Status::Done || self.tunables.tune.applied == s.started {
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
        Ok(())
    }

    /// Apply the proposal of the last experiment (α, K_P, K_I, K_D) and switch to automatic.
    /// Refused, and nothing changed, without a successful experiment, or when the proposal
    /// needs another order than the configured one (a structural change: use `modelfree tune`
    /// to write a configuration). Tunables only; at the next sample the status becomes
    /// applied and, bumpless, the integrators restart from zero (F, estimated with the new α from
    /// then on, takes over what they held).
    pub fn apply_proposal(&mut self) -> Result<(), ControllerError> {
        self.applicable()?;
        let s = &self.state.tune;
        let p = &s.proposal;
        self.tunables.alpha.copy_from_slice(&p.alpha);
        self.applied.pending = self.tunables.alpha != self.applied.alpha;
        for j in 0..self.design.m {
            let g = &mut self.tunables.gains[j];
            g.kp = p.kp[j];
            g.ki = p.ki[j];
            g.kd = p.kd[j];
        }
        self.tunables.tune.applied = s.started;
        self.tunables.mode = Mode::Automatic;
        Ok(())
    }
}

/// The setting's rule ([`Setting::refuses`]) as the controller's error, which its caller names.
pub(super) fn setting(setting: Setting, value: f64) -> Result<(), ControllerError> {
    match setting.refuses(value) {
        Some(why) => Err(ControllerError::Setting {
            setting,
            value,
            why,
        }),
        None => Ok(()),
    }
}
