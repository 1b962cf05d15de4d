//! A controller between samples: the accessors a host reads (dimensions, u, F, estimates,
//! references, mode, windows, gains, limits, the tunables and the state), the setters of the
//! tunables with their checks (gains, limits, tracking and transition times, α and its
//! application, windows, mode, manual values), the whole-part exchange an FMU state uses, and
//! the gain-ratio stability margins.

use super::{
    check_time, config, stability, Controller, ControllerConfig, ControllerError, Gains, Limits,
    Mode, State, Tunables,
};
use crate::estimator;
use alloc::string::String;
use alloc::vec::Vec;

impl Controller {
    /// The configuration this controller was built from.
    pub fn config(&self) -> &ControllerConfig {
        &self.design.cfg
    }
    /// Number of channels m.
    pub fn m(&self) -> usize {
        self.design.m
    }
    /// Ts (s) the estimators are designed for.
    pub fn design_period(&self) -> f64 {
        self.design.ts
    }
    /// u_i: the latest control (what the plant should receive now).
    pub fn u(&self) -> &[f64] {
        &self.state.head.u
    }
    /// F_j: the latest estimate of the unknown term.
    pub fn f(&self) -> &[f64] {
        &self.state.head.f
    }
    /// (y_f, dy, ddy) of channel j: denoised output and estimated derivatives (ddy = 0 if n_j = 1).
    pub fn estimates(&self, j: usize) -> [f64; 3] {
        self.state.head.est[j]
    }
    /// (y*, y*', y*'') of channel j used at the latest sample.
    pub fn reference(&self, j: usize) -> [f64; 3] {
        self.state.head.refs[j]
    }
    /// ∫ terms K_I ∫e_j.
    pub fn integrators(&self) -> &[f64] {
        &self.state.head.integ
    }
    /// Consecutive bad samples so far.
    pub fn bad_samples(&self) -> u32 {
        self.state.head.bad_count
    }
    /// Samples processed since reset.
    pub fn samples(&self) -> u64 {
        self.state.head.samples
    }
    /// Current mode: an experiment that has ended counts as manual (or automatic, when its
    /// proposal is about to be applied by `tune_apply`) until the next sample commits it.
    pub fn mode(&self) -> Mode {
        self.effective_mode()
    }
    /// The design (taps and engine) of channel j's estimator.
    pub fn estimator(&self, j: usize) -> &estimator::Design {
        &self.design.y_est[j]
    }
    /// The window of channel j's estimator, newest sample first.
    pub fn window(&self, j: usize) -> &[f64] {
        self.state.rings[j].at(&self.state.head.y_est[j])
    }
    /// Current α (row-major m×m, including a pending change not yet applied).
    pub fn alpha_requested(&self) -> &[f64] {
        &self.tunables.alpha
    }
    /// Gains of channel j.
    pub fn gains(&self, j: usize) -> Gains {
        self.tunables.gains[j]
    }
    /// Limits of input i.
    pub fn limits(&self, i: usize) -> Limits {
        self.tunables.limits[i]
    }
    /// Manual value of input i.
    pub fn manual(&self, i: usize) -> f64 {
        self.tunables.manual[i]
    }
    /// Transition time (s) of channel j's reference generator.
    pub fn transition_time(&self, j: usize) -> f64 {
        self.tunables.transition_time[j]
    }
    /// Every tunable.
    pub fn tunables(&self) -> &Tunables {
        &self.tunables
    }
    /// The dynamic state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Set the gains of channel j (tunable between samples).
    pub fn set_gains(&mut self, j: usize, g: Gains) -> Result<(), ControllerError> {
        g.check(j)?;
        self.tunables.gains[j] = g;
        Ok(())
    }

    /// Set the limits of input i (tunable); u_min < u_max, rate_max > 0.
    pub fn set_limits(&mut self, i: usize, l: Limits) -> Result<(), ControllerError> {
        l.check(i)?;
        self.tunables.limits[i] = l;
        Ok(())
    }

    /// Set the back-calculation tracking time of channel j (s, > 0).
    pub fn set_tracking_time(&mut self, j: usize, t: f64) -> Result<(), ControllerError> {
        check_time("tracking time", j, t)?;
        self.tunables.tracking_time[j] = t;
        Ok(())
    }

    /// Set the transition time (s, > 0) of channel j's reference generator.
    pub fn set_transition_time(&mut self, j: usize, t: f64) -> Result<(), ControllerError> {
        check_time("transition time", j, t)?;
        self.tunables.transition_time[j] = t;
        Ok(())
    }

    /// Set α_{j,i}; applied (and checked) at the next sample, so that a whole matrix can be
    /// changed entry by entry.
    pub fn set_alpha(&mut self, j: usize, i: usize, v: f64) -> Result<(), ControllerError> {
        if !v.is_finite() {
            return Err(ControllerError::Parameter(alloc::format!(
                "alpha[{},{}] must be finite",
                j + 1,
                i + 1
            )));
        }
        self.tunables.alpha[j * self.design.m + i] = v;
        self.applied.pending = self.tunables.alpha != self.applied.alpha;
        Ok(())
    }

    /// Apply a pending α change now (it is otherwise applied at the next sample); refused, and the
    /// previous α kept, if the new one is singular or ill-conditioned. No allocation.
    pub fn apply_alpha(&mut self) -> Result<(), ControllerError> {
        let a = &mut self.applied;
        if !a.pending {
            return Ok(());
        }
        a.spare
            .refactor(&self.tunables.alpha)
            .map_err(ControllerError::Alpha)?;
        core::mem::swap(&mut a.factored, &mut a.spare);
        a.alpha.copy_from_slice(&self.tunables.alpha);
        a.pending = false;
        self.update_inverse();
        Ok(())
    }

    /// Change the estimator window of channel j (s). Allocates: call before running.
    pub fn set_window(&mut self, j: usize, window: f64) -> Result<(), config::ConfigError> {
        let m = self.design.m;
        let mut cfg = self.design.cfg.clone();
        cfg.channel[j].estimator.window = window;
        cfg.alpha = self.tunables.alpha.chunks(m).map(<[f64]>::to_vec).collect();
        let mut fresh = Controller::new(&cfg)?;
        fresh.tunables.gains.clone_from(&self.tunables.gains);
        fresh.tunables.limits.clone_from(&self.tunables.limits);
        fresh.tunables.mode = self.tunables.mode;
        *self = fresh;
        Ok(())
    }

    /// Switch mode. Entering manual starts the manual values at the current u (bumpless);
    /// entering tune asks for an experiment from there, which starts at the next sample
    /// ([`crate::tune`]); leaving a running one aborts it at the next sample; entering
    /// automatic after a successful one applies its proposal.
    pub fn set_mode(&mut self, mode: Mode) {
        let now = self.effective_mode();
        if matches!(mode, Mode::Manual | Mode::Tune) && !matches!(now, Mode::Manual | Mode::Tune) {
            self.tunables.manual.copy_from_slice(&self.state.head.u);
        }
        self.switch_tune_mode(mode);
        self.tunables.mode = mode;
    }

    /// Set the manual value of input i (used in manual mode; limits and rate still apply).
    pub fn set_manual(&mut self, i: usize, v: f64) -> Result<(), ControllerError> {
        super::tuning::setting(crate::tune::Setting::OperatingPoint(i), v)?;
        self.tunables.manual[i] = v;
        Ok(())
    }

    /// Whether `t` holds tunables this controller accepts: the shape of its own, and every
    /// value one of its setters would take.
    pub fn check_tunables(&self, t: &Tunables) -> Result<(), ControllerError> {
        let m = self.design.m;
        let shape = t.alpha.len() == m * m
            && [
                t.gains.len(),
                t.limits.len(),
                t.transition_time.len(),
                t.tracking_time.len(),
                t.manual.len(),
            ]
            .iter()
            .all(|&n| n == m);
        if !shape {
            return Err(ControllerError::Parameter(String::from(
                "tunables of a controller with another number of channels",
            )));
        }
        t.tune.check(m).map_err(ControllerError::Parameter)?;
        if t.alpha.iter().chain(&t.manual).any(|v| !v.is_finite()) {
            return Err(ControllerError::Parameter(String::from(
                "alpha and the manual values must be finite",
            )));
        }
        for j in 0..m {
            t.gains[j].check(j)?;
            t.limits[j].check(j)?;
            check_time("transition time", j, t.transition_time[j])?;
            check_time("tracking time", j, t.tracking_time[j])?;
        }
        Ok(())
    }

    /// Take tunables `t` (checked first: on error nothing changes); α is applied at the next
    /// sample.
    pub fn set_tunables(&mut self, t: &Tunables) -> Result<(), ControllerError> {
        self.check_tunables(t)?;
        self.tunables.clone_from(t);
        self.applied.pending = self.tunables.alpha != self.applied.alpha;
        Ok(())
    }

    /// Exchange tunables and state with `t` and `s` (a saved controller, decoded into storage
    /// that then receives this controller's; no allocation). Checked first: on error nothing
    /// changes. α is factorised again; if it does not factorise it stays pending and the next
    /// sample reports it.
    pub fn swap_parts(&mut self, t: &mut Tunables, s: &mut State) -> Result<(), ControllerError> {
        self.check_tunables(t)?;
        self.check_state(s)?;
        core::mem::swap(&mut self.tunables, t);
        core::mem::swap(&mut self.state, s);
        self.applied.pending = true;
        let _ = self.apply_alpha();
        Ok(())
    }

    /// Largest α_true/α_jj each channel's F loop tolerates (NOTES §2), from the current windows.
    pub fn max_gain_ratios(&self) -> Vec<f64> {
        let cfg = &self.design.cfg;
        cfg.channel
            .iter()
            .map(|c| {
                let spec = c.estimator.spec(c.order).expect("validated");
                let dead = stability::dead_samples(c.dead_time.unwrap_or(0.0), self.design.ts);
                stability::channel_margin(cfg.f_form, &spec, self.design.ts, dead)
                    .unwrap_or(f64::NAN)
            })
            .collect()
    }
}
