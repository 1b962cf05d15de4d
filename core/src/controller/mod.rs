//! The model-free controller: ultra-local model y_j^(n_j) = F_j + Σ_i α_{j,i} u_i + β_j, F
//! re-estimated at every sample, and the intelligent PID
//!
//! α u = y*^(n) - F - β + K_P e + K_I ∫e + K_D de/dt,   e = y* - y,
//!
//! solved for u with α factorised once. Actuator limits with anti-windup, an optional applied
//! input, manual mode with bumpless transfer, a classical-PID mode for comparisons, and guards
//! against bad samples. No allocation per sample.

pub mod config;
pub mod linalg;
pub mod reference;
pub mod stability;

pub use config::{AntiWindup, ControllerConfig, ErrorFrom, FForm, Mode, ReferenceSource};

use crate::estimator::{Estimator, EstimatorSpec, Rule};
use alloc::string::String;
use alloc::vec;
use alloc::vec::Vec;
use core::fmt;
use linalg::Factored;
use reference::{Generator, Transition};

/// `self.f::<M>(args)` with M = m for m ≤ 4 (bodies with constant trip counts), else with
/// M = 0 (the body for any m).
macro_rules! by_m {
    ($self:ident . $f:ident ($($a:expr),*)) => {
        match $self.m {
            1 => $self.$f::<1>($($a),*),
            2 => $self.$f::<2>($($a),*),
            3 => $self.$f::<3>($($a),*),
            4 => $self.$f::<4>($($a),*),
            _ => $self.$f::<0>($($a),*),
        }
    };
}

/// The reference for one sample.
#[derive(Clone, Copy, Debug)]
pub enum Reference<'a> {
    /// y*, y*', y*'' given from outside (slices of length m; `ddy` used where n_j = 2).
    External {
        /// y*_j.
        y: &'a [f64],
        /// dy*_j/dt.
        dy: &'a [f64],
        /// d²y*_j/dt².
        ddy: &'a [f64],
    },
    /// Setpoints for the built-in generator (length m).
    Setpoint(&'a [f64]),
}

/// One sample's inputs.
#[derive(Clone, Copy, Debug)]
pub struct Sample<'a> {
    /// Time of the sample (s).
    pub t: f64,
    /// Measured outputs y_j (length m).
    pub y: &'a [f64],
    /// The reference.
    pub reference: Reference<'a>,
    /// What the plant really received over the last interval (length m), if known.
    pub u_applied: Option<&'a [f64]>,
}

/// What a step did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepStatus {
    /// A normal sample.
    Ok,
    /// A measurement was NaN or infinite: u held, the sample replaced by the last good one.
    BadSampleHeld,
}

/// A run-time error; the controller state is unchanged by the failing call.
#[derive(Clone, Debug, PartialEq)]
pub enum ControllerError {
    /// More consecutive bad samples than `bad_sample_limit`.
    TooManyBadSamples {
        /// Consecutive bad samples so far.
        count: u32,
    },
    /// An input slice has the wrong length.
    Dimension {
        /// Which input.
        what: &'static str,
        /// Its length.
        len: usize,
        /// The expected length.
        expected: usize,
    },
    /// A new α was refused (singular or ill-conditioned); the previous α is kept.
    Alpha(String),
    /// A non-finite reference or applied input.
    NonFiniteInput(&'static str),
    /// A tunable value out of range.
    Parameter(String),
}

impl fmt::Display for ControllerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ControllerError::TooManyBadSamples { count } => {
                write!(f, "{count} consecutive NaN/infinite measurements: the controller cannot go on holding u")
            }
            ControllerError::Dimension {
                what,
                len,
                expected,
            } => write!(f, "`{what}` has {len} values, expected {expected}"),
            ControllerError::Alpha(why) => write!(f, "alpha {why}; the previous alpha is kept"),
            ControllerError::NonFiniteInput(what) => write!(f, "`{what}` is NaN or infinite"),
            ControllerError::Parameter(why) => f.write_str(why),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ControllerError {}

/// What one [`Controller::step`] changes (see [`Controller::save_checkpoint`]).
#[derive(Clone, Debug)]
pub struct Checkpoint {
    /// integ, u, u_last, f, last_good_y, e (m words each).
    words: Vec<f64>,
    est: Vec<[f64; 3]>,
    refs: Vec<[f64; 3]>,
    /// The generators' transitions (not their transition times: tunables).
    gen: Vec<Transition>,
    /// (bad_count, samples, last_t).
    counters: (u32, u64, f64),
    y_est: Vec<crate::estimator::Checkpoint>,
    u_est: Vec<crate::estimator::Checkpoint>,
}

impl Checkpoint {
    /// Append the checkpoint as f64 words.
    pub fn save(&self, w: &mut Vec<f64>) {
        w.extend_from_slice(&self.words);
        for (e, r) in self.est.iter().zip(&self.refs) {
            w.extend_from_slice(e);
            w.extend_from_slice(r);
        }
        for g in &self.gen {
            g.save(w);
        }
        w.extend_from_slice(&[
            self.counters.0 as f64,
            self.counters.1 as f64,
            self.counters.2,
        ]);
        for c in self.y_est.iter().chain(&self.u_est) {
            c.save(w);
        }
    }

    /// Whether `w` starts with words [`Checkpoint::restore`] would take; the number of them.
    pub fn check(&self, w: &[f64]) -> Option<usize> {
        let mut i = self.words.len() + 6 * self.est.len() + Transition::WORDS * self.gen.len() + 3;
        w.get(..i)?;
        for cp in self.y_est.iter().chain(&self.u_est) {
            i += cp.check(w.get(i..)?)?;
        }
        Some(i)
    }

    /// Read words written by [`Checkpoint::save`] of a checkpoint of an identically configured
    /// controller; returns the number of words read, None if they do not fit (and then
    /// nothing changes).
    pub fn restore(&mut self, w: &[f64]) -> Option<usize> {
        self.check(w)?;
        let mut i = self.words.len();
        self.words.copy_from_slice(w.get(..i)?);
        for (e, r) in self.est.iter_mut().zip(self.refs.iter_mut()) {
            e.copy_from_slice(w.get(i..i + 3)?);
            r.copy_from_slice(w.get(i + 3..i + 6)?);
            i += 6;
        }
        for g in self.gen.iter_mut() {
            g.restore(w.get(i..i + Transition::WORDS)?);
            i += Transition::WORDS;
        }
        let c = w.get(i..i + 3)?;
        self.counters = (c[0] as u32, c[1] as u64, c[2]);
        i += 3;
        for cp in self.y_est.iter_mut().chain(self.u_est.iter_mut()) {
            i += cp.restore(w.get(i..)?)?;
        }
        Some(i)
    }
}

/// Per-channel tunables.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// K_P (1/s^n).
    pub kp: f64,
    /// K_I (1/s^(n+1)).
    pub ki: f64,
    /// K_D (1/s^(n-1)).
    pub kd: f64,
    /// β: offset of the ultra-local model.
    pub beta: f64,
}

/// Per-input limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// u_min.
    pub u_min: f64,
    /// u_max.
    pub u_max: f64,
    /// Largest |du/dt| (units/s).
    pub rate_max: f64,
}

/// The controller.
#[derive(Clone, Debug)]
pub struct Controller {
    cfg: ControllerConfig,
    m: usize,
    ts: f64,
    order: Vec<usize>,
    y_est: Vec<Estimator>,
    /// u_est[j*m + i]: u_i smoothed by channel j's kernel (integral form only).
    u_est: Vec<Estimator>,
    alpha: Vec<f64>,
    alpha_pending: Vec<f64>,
    alpha_dirty: bool,
    factored: Factored,
    /// Spare factorisation storage, so that trying a new α allocates nothing.
    factored_scratch: Factored,
    /// inv_cols[i*m + j] = (α⁻¹)_{i,j}.
    alpha_inv: Vec<f64>,
    gains: Vec<Gains>,
    limits: Vec<Limits>,
    tracking: Vec<f64>,
    mode: Mode,
    // dynamic state
    integ: Vec<f64>,
    /// Scratch: the integrators before this sample's update (after the swap in `step`).
    integ_try: Vec<f64>,
    u: Vec<f64>,
    u_last: Vec<f64>,
    manual: Vec<f64>,
    f: Vec<f64>,
    est: Vec<[f64; 3]>,
    refs: Vec<[f64; 3]>,
    last_good_y: Vec<f64>,
    gen: Vec<Generator>,
    bad_count: u32,
    samples: u64,
    last_t: f64,
    // scratch
    v: Vec<f64>,
    u_unc: Vec<f64>,
    e: Vec<f64>,
    de: Vec<f64>,
}

impl Controller {
    /// Build a controller from a configuration (validated here too).
    pub fn new(cfg: &ControllerConfig) -> Result<Self, config::ConfigError> {
        cfg.validate()?;
        let m = cfg.m();
        let ts = cfg.design_period();
        let specs: Vec<EstimatorSpec> = cfg
            .channel
            .iter()
            .map(|c| c.estimator.spec(c.order))
            .collect::<Result<_, _>>()?;
        let mk = |s: &EstimatorSpec| {
            Estimator::new(s, ts)
                .map_err(|e| config::ConfigError::new(e.setting, e.value, e.allowed))
        };
        let y_est = specs.iter().map(mk).collect::<Result<Vec<_>, _>>()?;
        let u_est = if cfg.f_form == FForm::Integral {
            let mut v = Vec::with_capacity(m * m);
            for s in &specs {
                let smoother = EstimatorSpec {
                    max_order: 0,
                    rule: Rule::Analytic,
                    ..*s
                };
                for _ in 0..m {
                    v.push(mk(&smoother)?);
                }
            }
            v
        } else {
            Vec::new()
        };
        let factored =
            Factored::new(&cfg.alpha).map_err(|why| config::ConfigError::new("alpha", "", why))?;
        let alpha: Vec<f64> = cfg.alpha.iter().flat_map(|r| r.iter().copied()).collect();
        let mut c = Controller {
            m,
            ts,
            order: cfg.channel.iter().map(|c| c.order).collect(),
            y_est,
            u_est,
            alpha_pending: alpha.clone(),
            alpha,
            alpha_dirty: false,
            factored_scratch: factored.clone(),
            factored,
            alpha_inv: vec![0.0; m * m],
            gains: cfg
                .channel
                .iter()
                .map(|c| Gains {
                    kp: c.kp,
                    ki: c.ki,
                    kd: c.kd,
                    beta: c.beta,
                })
                .collect(),
            limits: cfg
                .input
                .iter()
                .map(|u| Limits {
                    u_min: u.u_min,
                    u_max: u.u_max,
                    rate_max: u.rate_max,
                })
                .collect(),
            tracking: cfg
                .channel
                .iter()
                .map(|c| c.tracking_time.unwrap_or(c.estimator.window))
                .collect(),
            mode: cfg.mode,
            integ: vec![0.0; m],
            integ_try: vec![0.0; m],
            u: vec![0.0; m],
            u_last: vec![0.0; m],
            manual: vec![0.0; m],
            f: vec![0.0; m],
            est: vec![[0.0; 3]; m],
            refs: vec![[0.0; 3]; m],
            last_good_y: vec![0.0; m],
            gen: cfg
                .channel
                .iter()
                .map(|c| Generator::new(c.initial_reference, c.transition_time))
                .collect(),
            bad_count: 0,
            samples: 0,
            last_t: f64::NAN,
            v: vec![0.0; m],
            u_unc: vec![0.0; m],
            e: vec![0.0; m],
            de: vec![0.0; m],
            cfg: cfg.clone(),
        };
        c.update_inverse();
        c.reset();
        Ok(c)
    }

    fn update_inverse(&mut self) {
        let m = self.m;
        let mut col = [0.0; 16];
        let mut out = [0.0; 16];
        for j in 0..m {
            col[..m]
                .iter_mut()
                .enumerate()
                .for_each(|(i, v)| *v = if i == j { 1.0 } else { 0.0 });
            self.factored.solve(&col[..m], &mut out[..m]);
            for i in 0..m {
                self.alpha_inv[i * m + j] = out[i];
            }
        }
    }

    /// Back to the initial state (estimators empty, u = u0, integrators zero, initial mode).
    pub fn reset(&mut self) {
        self.y_est.iter_mut().for_each(Estimator::reset);
        self.u_est.iter_mut().for_each(Estimator::reset);
        for (i, inp) in self.cfg.input.iter().enumerate() {
            self.u[i] = inp.u0;
            self.u_last[i] = inp.u0;
            self.manual[i] = inp.u0;
        }
        self.integ.iter_mut().for_each(|v| *v = 0.0);
        self.f.iter_mut().for_each(|v| *v = 0.0);
        self.est.iter_mut().for_each(|v| *v = [0.0; 3]);
        for (j, c) in self.cfg.channel.iter().enumerate() {
            self.gen[j] = Generator::new(c.initial_reference, c.transition_time);
            self.refs[j] = [c.initial_reference, 0.0, 0.0];
        }
        self.mode = self.cfg.mode;
        self.bad_count = 0;
        self.samples = 0;
        self.last_t = f64::NAN;
    }

    /// The configuration this controller was built from.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }
    /// Number of channels m.
    pub fn m(&self) -> usize {
        self.m
    }
    /// Ts (s) the estimators are designed for.
    pub fn design_period(&self) -> f64 {
        self.ts
    }
    /// u_i: the latest control (what the plant should receive now).
    pub fn u(&self) -> &[f64] {
        &self.u
    }
    /// F_j: the latest estimate of the unknown term.
    pub fn f(&self) -> &[f64] {
        &self.f
    }
    /// (y_f, dy, ddy) of channel j: denoised output and estimated derivatives (ddy = 0 if n_j = 1).
    pub fn estimates(&self, j: usize) -> [f64; 3] {
        self.est[j]
    }
    /// (y*, y*', y*'') of channel j used at the latest sample.
    pub fn reference(&self, j: usize) -> [f64; 3] {
        self.refs[j]
    }
    /// ∫ terms K_I ∫e_j.
    pub fn integrators(&self) -> &[f64] {
        &self.integ
    }
    /// Consecutive bad samples so far.
    pub fn bad_samples(&self) -> u32 {
        self.bad_count
    }
    /// Samples processed since reset.
    pub fn samples(&self) -> u64 {
        self.samples
    }
    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }
    /// The estimator of channel j.
    pub fn estimator(&self, j: usize) -> &Estimator {
        &self.y_est[j]
    }
    /// Current α (row-major m×m, including a pending change not yet applied).
    pub fn alpha_requested(&self) -> &[f64] {
        &self.alpha_pending
    }
    /// Gains of channel j.
    pub fn gains(&self, j: usize) -> Gains {
        self.gains[j]
    }
    /// Limits of input i.
    pub fn limits(&self, i: usize) -> Limits {
        self.limits[i]
    }
    /// Manual value of input i.
    pub fn manual(&self, i: usize) -> f64 {
        self.manual[i]
    }

    /// Set the gains of channel j (tunable between samples).
    pub fn set_gains(&mut self, j: usize, g: Gains) -> Result<(), ControllerError> {
        if [g.kp, g.ki, g.kd, g.beta].iter().any(|v| !v.is_finite()) {
            return Err(ControllerError::Parameter(alloc::format!(
                "gains of channel {} must be finite",
                j + 1
            )));
        }
        self.gains[j] = g;
        Ok(())
    }

    /// Set the limits of input i (tunable); u_min < u_max, rate_max > 0.
    pub fn set_limits(&mut self, i: usize, l: Limits) -> Result<(), ControllerError> {
        if l.u_min.is_nan()
            || l.u_max.is_nan()
            || l.rate_max.is_nan()
            || l.u_min >= l.u_max
            || l.rate_max <= 0.0
        {
            return Err(ControllerError::Parameter(alloc::format!(
                "limits of input {}: need u_min < u_max and rate_max > 0, got [{}, {}] rate {}",
                i + 1,
                l.u_min,
                l.u_max,
                l.rate_max
            )));
        }
        self.limits[i] = l;
        Ok(())
    }

    /// Set the back-calculation tracking time of channel j (s, > 0).
    pub fn set_tracking_time(&mut self, j: usize, t: f64) -> Result<(), ControllerError> {
        if !(t.is_finite() && t > 0.0) {
            return Err(ControllerError::Parameter(alloc::format!(
                "tracking time of channel {} must be > 0 s",
                j + 1
            )));
        }
        self.tracking[j] = t;
        Ok(())
    }

    /// Set the transition time (s, > 0) of channel j's reference generator.
    pub fn set_transition_time(&mut self, j: usize, t: f64) -> Result<(), ControllerError> {
        if !(t.is_finite() && t > 0.0) {
            return Err(ControllerError::Parameter(alloc::format!(
                "transition time of channel {} must be > 0 s",
                j + 1
            )));
        }
        self.gen[j].set_duration(t);
        Ok(())
    }

    /// Transition time (s) of channel j's reference generator.
    pub fn transition_time(&self, j: usize) -> f64 {
        self.gen[j].duration()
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
        self.alpha_pending[j * self.m + i] = v;
        self.alpha_dirty = self.alpha_pending != self.alpha;
        Ok(())
    }

    /// Apply a pending α change now (it is otherwise applied at the next sample); refused, and the
    /// previous α kept, if the new one is singular or ill-conditioned. No allocation.
    pub fn apply_alpha(&mut self) -> Result<(), ControllerError> {
        if !self.alpha_dirty {
            return Ok(());
        }
        let mut scratch = core::mem::replace(&mut self.factored_scratch, Factored::empty());
        let res = scratch.refactor(&self.alpha_pending);
        if res.is_ok() {
            core::mem::swap(&mut self.factored, &mut scratch);
            self.alpha.copy_from_slice(&self.alpha_pending);
            self.alpha_dirty = false;
        }
        self.factored_scratch = scratch;
        match res {
            Ok(()) => {
                self.update_inverse();
                Ok(())
            }
            Err(why) => Err(ControllerError::Alpha(why)),
        }
    }

    /// Change the estimator window of channel j (s). Allocates: call before running.
    pub fn set_window(&mut self, j: usize, window: f64) -> Result<(), config::ConfigError> {
        let mut cfg = self.cfg.clone();
        cfg.channel[j].estimator.window = window;
        cfg.alpha = (0..self.m)
            .map(|r| self.alpha_pending[r * self.m..(r + 1) * self.m].to_vec())
            .collect();
        let mut fresh = Controller::new(&cfg)?;
        fresh.gains.copy_from_slice(&self.gains);
        fresh.limits.copy_from_slice(&self.limits);
        fresh.mode = self.mode;
        *self = fresh;
        Ok(())
    }

    /// Switch mode. Entering manual starts the manual values at the current u (bumpless).
    pub fn set_mode(&mut self, mode: Mode) {
        if mode == Mode::Manual && self.mode != Mode::Manual {
            self.manual.copy_from_slice(&self.u);
        }
        self.mode = mode;
    }

    /// Set the manual value of input i (used in manual mode; limits and rate still apply).
    pub fn set_manual(&mut self, i: usize, v: f64) -> Result<(), ControllerError> {
        if !v.is_finite() {
            return Err(ControllerError::NonFiniteInput("u_manual"));
        }
        self.manual[i] = v;
        Ok(())
    }

    /// Largest α_true/α_jj each channel's F loop tolerates (NOTES §2), from the current windows.
    pub fn max_gain_ratios(&self) -> Vec<f64> {
        self.cfg
            .channel
            .iter()
            .map(|c| {
                let spec = c.estimator.spec(c.order).expect("validated");
                stability::channel_margin(self.cfg.f_form, &spec, self.ts).unwrap_or(f64::NAN)
            })
            .collect()
    }

    fn check_len(what: &'static str, s: &[f64], m: usize) -> Result<(), ControllerError> {
        if s.len() == m {
            Ok(())
        } else {
            Err(ControllerError::Dimension {
                what,
                len: s.len(),
                expected: m,
            })
        }
    }

    /// Process one sample; returns whether it was normal or held. On error nothing changes.
    pub fn step(&mut self, s: &Sample) -> Result<StepStatus, ControllerError> {
        by_m!(self.step_m(s))
    }

    /// [`Controller::step`] for m = M (M > 0), or for m = self.m (M = 0).
    fn step_m<const M: usize>(&mut self, s: &Sample) -> Result<StepStatus, ControllerError> {
        let m = if M == 0 { self.m } else { M };
        Self::check_len("y", s.y, m)?;
        match s.reference {
            Reference::External { y, dy, ddy } => {
                Self::check_len("y_ref", y, m)?;
                Self::check_len("dy_ref", dy, m)?;
                Self::check_len("ddy_ref", ddy, m)?;
                if y.iter().chain(dy).chain(ddy).any(|v| !v.is_finite()) {
                    return Err(ControllerError::NonFiniteInput("y_ref/dy_ref/ddy_ref"));
                }
            }
            Reference::Setpoint(sp) => {
                Self::check_len("setpoint", sp, m)?;
                if sp.iter().any(|v| !v.is_finite()) {
                    return Err(ControllerError::NonFiniteInput("setpoint"));
                }
            }
        }
        if let Some(ua) = s.u_applied {
            Self::check_len("u_applied", ua, m)?;
            if ua.iter().any(|v| !v.is_finite()) {
                return Err(ControllerError::NonFiniteInput("u_applied"));
            }
        }
        if !s.t.is_finite() {
            return Err(ControllerError::NonFiniteInput("time"));
        }
        if self.alpha_dirty {
            self.apply_alpha()?;
        }
        let bad = s.y.iter().any(|v| !v.is_finite());
        if bad {
            if self.bad_count + 1 >= self.cfg.bad_sample_limit {
                self.bad_count += 1;
                return Err(ControllerError::TooManyBadSamples {
                    count: self.bad_count,
                });
            }
            self.bad_count += 1;
        } else {
            self.bad_count = 0;
            crate::copy_m::<_, M>(&mut self.last_good_y, s.y, m);
        }
        let dt = if self.last_t.is_finite() {
            (s.t - self.last_t).max(0.0)
        } else {
            self.ts
        };
        self.last_t = s.t;
        // What the plant received over the last interval.
        if let Some(ua) = s.u_applied {
            crate::copy_m::<_, M>(&mut self.u_last, ua, m);
        } else {
            crate::copy_m::<_, M>(&mut self.u_last, &self.u, m);
        }
        // Estimation: a bad sample is replaced by the last good one so the time base stays uniform.
        let first_bad = self.samples == 0 && bad;
        for ((est, e3), &good) in self
            .y_est
            .iter_mut()
            .zip(&mut self.est)
            .zip(&self.last_good_y)
        {
            let out = est
                .push(if first_bad { 0.0 } else { good })
                .map_err(|_| ControllerError::NonFiniteInput("y"))?;
            let at = |n: usize| out.get(n).copied().unwrap_or(0.0);
            *e3 = [at(0), at(1), at(2)];
        }
        for (k, est) in self.u_est.iter_mut().enumerate() {
            let _ = est.push(self.u_last[k % m]);
        }
        // Reference.
        match s.reference {
            Reference::External { y, dy, ddy } => {
                for (j, r) in self.refs.iter_mut().enumerate() {
                    *r = [y[j], dy[j], ddy[j]];
                }
            }
            Reference::Setpoint(sp) => {
                for ((r, g), &target) in self.refs.iter_mut().zip(&mut self.gen).zip(sp) {
                    g.set_setpoint(target, s.t);
                    let v = g.eval(s.t);
                    *r = [v[0], v[1], v[2]];
                }
            }
        }
        // F_j = [y^(n)]_e - Σ_i α_ji u_i (held, or smoothed) - β_j. The loops below run over
        // slices cut to exactly m first, so that the compiler can drop the per-element checks.
        {
            let (alpha, u_last) = (&self.alpha[..m * m], &self.u_last[..m]);
            let (f, est, gains, order) = (
                &mut self.f[..m],
                &self.est[..m],
                &self.gains[..m],
                &self.order[..m],
            );
            let smoothed = !self.u_est.is_empty();
            for j in 0..m {
                let row = &alpha[j * m..j * m + m];
                let mut au = 0.0;
                for i in 0..m {
                    let ui = if smoothed {
                        self.u_est[j * m + i].estimates()[0]
                    } else {
                        u_last[i]
                    };
                    au += row[i] * ui;
                }
                f[j] = est[j][order[j]] - au - gains[j].beta;
            }
        }
        self.samples += 1;
        if bad {
            // Hold u; integrators frozen.
            return Ok(StepStatus::BadSampleHeld);
        }
        let classical = self.mode == Mode::ClassicalPid;
        {
            let raw = self.cfg.error_from == ErrorFrom::Raw;
            let (e, de, refs, est, y) = (
                &mut self.e[..m],
                &mut self.de[..m],
                &self.refs[..m],
                &self.est[..m],
                &s.y[..m],
            );
            for j in 0..m {
                let measured = if raw { y[j] } else { est[j][0] };
                e[j] = refs[j][0] - measured;
                de[j] = refs[j][1] - est[j][1];
            }
            // The integrators advance into `integ_try` (swapped in below), so that conditional
            // integration can go back to the old value without keeping a copy.
            let (next, now, gains) = (&mut self.integ_try[..m], &self.integ[..m], &self.gains[..m]);
            for j in 0..m {
                next[j] = now[j] + gains[j].ki * e[j] * self.ts;
            }
        }
        core::mem::swap(&mut self.integ, &mut self.integ_try);
        let clamped = self.compute_u::<M>(classical, dt);
        if self.mode != Mode::Manual {
            match self.cfg.anti_windup {
                AntiWindup::None => {}
                // Nothing clamped: no integrator pushes into a limit (u = u_unc everywhere).
                AntiWindup::Conditional if !clamped => {}
                AntiWindup::Conditional => {
                    let mut frozen = false;
                    for j in 0..m {
                        let push = self.gains[j].ki * self.e[j];
                        for i in 0..m {
                            let dir = self.alpha_inv[i * m + j] * push;
                            let over = self.u_unc[i] > self.u[i] && dir > 0.0;
                            let under = self.u_unc[i] < self.u[i] && dir < 0.0;
                            if over || under {
                                self.integ[j] = self.integ_try[j];
                                frozen = true;
                            }
                        }
                    }
                    if frozen {
                        self.compute_u::<M>(classical, dt);
                    }
                }
                AntiWindup::BackCalculation => {
                    for j in 0..m {
                        if self.gains[j].ki != 0.0 {
                            let excess: f64 = (0..m)
                                .map(|i| self.alpha[j * m + i] * (self.u[i] - self.u_unc[i]))
                                .sum();
                            self.integ[j] += self.ts / self.tracking[j] * excess;
                        }
                    }
                }
            }
        } else {
            // Bumpless return: integrators (where K_I ≠ 0) track what the manual u implies.
            for j in 0..m {
                if self.gains[j].ki != 0.0 {
                    let au: f64 = (0..m).map(|i| self.alpha[j * m + i] * self.u[i]).sum();
                    self.integ[j] += au - self.v[j];
                }
            }
        }
        Ok(StepStatus::Ok)
    }

    /// v = feedforward - F - β + PID (or PID alone in classical mode); u = clamp(α⁻¹ v).
    /// Returns whether a limit or the rate changed some u_i (u ≠ u_unc).
    fn compute_u<const M: usize>(&mut self, classical: bool, dt: f64) -> bool {
        let m = if M == 0 { self.m } else { M };
        {
            let (v, gains, order, e, de, integ, refs, f) = (
                &mut self.v[..m],
                &self.gains[..m],
                &self.order[..m],
                &self.e[..m],
                &self.de[..m],
                &self.integ[..m],
                &self.refs[..m],
                &self.f[..m],
            );
            for j in 0..m {
                let g = gains[j];
                let pid = g.kp * e[j] + integ[j] + g.kd * de[j];
                v[j] = if classical {
                    pid
                } else {
                    refs[j][order[j]] - f[j] - g.beta + pid
                };
            }
        }
        if self.mode == Mode::Manual {
            crate::copy_m::<_, M>(&mut self.u_unc, &self.manual, m);
        } else {
            self.factored.solve_m::<M>(&self.v, &mut self.u_unc);
        }
        let mut clamped = false;
        let (u, u_unc, limits, u_last) = (
            &mut self.u[..m],
            &self.u_unc[..m],
            &self.limits[..m],
            &self.u_last[..m],
        );
        for i in 0..m {
            let l = limits[i];
            let mut x = u_unc[i];
            if !x.is_finite() {
                x = u_last[i];
            }
            // max/min rather than clamp: they cannot panic, whatever the limits hold. An
            // infinite rate_max gives an infinite (or, with dt = 0, NaN) step: no rate limit.
            if l.rate_max.is_finite() {
                let step = l.rate_max * dt;
                if step.is_finite() && step >= 0.0 {
                    x = x.max(u_last[i] - step).min(u_last[i] + step);
                }
            }
            let x = x.max(l.u_min).min(l.u_max);
            clamped |= x != u_unc[i];
            u[i] = x;
        }
        clamped
    }

    /// Copy the dynamic state and tunables of a controller built from the same configuration,
    /// without allocating (used by hosts that evaluate a sample tentatively and redo it).
    pub fn copy_state_from(&mut self, o: &Controller) {
        self.alpha.copy_from_slice(&o.alpha);
        self.alpha_pending.copy_from_slice(&o.alpha_pending);
        self.alpha_dirty = o.alpha_dirty;
        self.factored.copy_from(&o.factored);
        self.alpha_inv.copy_from_slice(&o.alpha_inv);
        self.gains.copy_from_slice(&o.gains);
        self.limits.copy_from_slice(&o.limits);
        self.tracking.copy_from_slice(&o.tracking);
        self.mode = o.mode;
        for (a, b) in [
            (&mut self.integ, &o.integ),
            (&mut self.u, &o.u),
            (&mut self.u_last, &o.u_last),
            (&mut self.manual, &o.manual),
            (&mut self.f, &o.f),
            (&mut self.last_good_y, &o.last_good_y),
        ] {
            a.copy_from_slice(b);
        }
        self.est.copy_from_slice(&o.est);
        self.refs.copy_from_slice(&o.refs);
        self.gen.clone_from_slice(&o.gen);
        self.bad_count = o.bad_count;
        self.samples = o.samples;
        self.last_t = o.last_t;
        for (a, b) in self.y_est.iter_mut().zip(&o.y_est) {
            a.copy_state_from(b);
        }
        for (a, b) in self.u_est.iter_mut().zip(&o.u_est) {
            a.copy_state_from(b);
        }
    }

    /// A checkpoint of this controller's dynamic state (allocates: create it once).
    pub fn new_checkpoint(&self) -> Checkpoint {
        Checkpoint {
            words: vec![0.0; 6 * self.m],
            est: self.est.clone(),
            refs: self.refs.clone(),
            gen: self.gen.iter().map(Generator::transition).collect(),
            counters: (0, 0, 0.0),
            y_est: self.y_est.iter().map(Estimator::new_checkpoint).collect(),
            u_est: self.u_est.iter().map(Estimator::new_checkpoint).collect(),
        }
    }

    /// Record what the next [`Controller::step`] changes, to undo it with
    /// [`Controller::rollback`]. O(m·k), independent of the windows; no allocation. Tunables
    /// (gains, α, limits, mode, manual values) are not part of it: a redone sample uses the
    /// values set since.
    pub fn save_checkpoint(&self, cp: &mut Checkpoint) {
        by_m!(self.save_checkpoint_m(cp))
    }

    /// [`Controller::save_checkpoint`] for m = M (M > 0), or for m = self.m (M = 0).
    fn save_checkpoint_m<const M: usize>(&self, cp: &mut Checkpoint) {
        let m = if M == 0 { self.m } else { M };
        for (k, v) in [
            &self.integ,
            &self.u,
            &self.u_last,
            &self.f,
            &self.last_good_y,
            &self.e,
        ]
        .iter()
        .enumerate()
        {
            crate::copy_m::<_, M>(&mut cp.words[k * m..(k + 1) * m], v, m);
        }
        crate::copy_m::<_, M>(&mut cp.est, &self.est, m);
        crate::copy_m::<_, M>(&mut cp.refs, &self.refs, m);
        for (c, g) in cp.gen[..m].iter_mut().zip(&self.gen[..m]) {
            *c = g.transition();
        }
        cp.counters = (self.bad_count, self.samples, self.last_t);
        for (c, e) in cp.y_est[..m].iter_mut().zip(&self.y_est[..m]) {
            e.save_checkpoint(c);
        }
        for (c, e) in cp.u_est.iter_mut().zip(&self.u_est) {
            e.save_checkpoint(c);
        }
    }

    /// Undo the one [`Controller::step`] made since `cp` was saved (no allocation).
    pub fn rollback(&mut self, cp: &Checkpoint) {
        by_m!(self.rollback_m(cp))
    }

    /// [`Controller::rollback`] for m = M (M > 0), or for m = self.m (M = 0).
    fn rollback_m<const M: usize>(&mut self, cp: &Checkpoint) {
        let m = if M == 0 { self.m } else { M };
        for (k, v) in [
            &mut self.integ,
            &mut self.u,
            &mut self.u_last,
            &mut self.f,
            &mut self.last_good_y,
            &mut self.e,
        ]
        .into_iter()
        .enumerate()
        {
            crate::copy_m::<_, M>(v, &cp.words[k * m..(k + 1) * m], m);
        }
        crate::copy_m::<_, M>(&mut self.est, &cp.est, m);
        crate::copy_m::<_, M>(&mut self.refs, &cp.refs, m);
        for (g, c) in self.gen[..m].iter_mut().zip(&cp.gen[..m]) {
            g.set_transition(c);
        }
        (self.bad_count, self.samples, self.last_t) = cp.counters;
        for (c, e) in cp.y_est[..m].iter().zip(self.y_est[..m].iter_mut()) {
            e.rollback(c);
        }
        for (c, e) in cp.u_est.iter().zip(self.u_est.iter_mut()) {
            e.rollback(c);
        }
    }

    /// Serialise the dynamic state and the tunables as f64 words.
    pub fn save_state(&self, out: &mut Vec<f64>) {
        out.push(self.samples as f64);
        out.push(self.bad_count as f64);
        out.push(self.last_t);
        out.push(match self.mode {
            Mode::Automatic => 0.0,
            Mode::Manual => 1.0,
            Mode::ClassicalPid => 2.0,
        });
        for v in [
            &self.integ,
            &self.u,
            &self.u_last,
            &self.manual,
            &self.f,
            &self.last_good_y,
            &self.alpha_pending,
        ] {
            out.extend_from_slice(v);
        }
        for j in 0..self.m {
            out.extend_from_slice(&self.est[j]);
            out.extend_from_slice(&self.refs[j]);
            let g = self.gains[j];
            out.extend_from_slice(&[g.kp, g.ki, g.kd, g.beta]);
            self.gen[j].save(out);
        }
        for l in &self.limits {
            out.extend_from_slice(&[l.u_min, l.u_max, l.rate_max]);
        }
        for e in self.y_est.iter().chain(&self.u_est) {
            e.save_state(out);
        }
    }

    /// Restore a state written by [`Controller::save_state`] of an identically configured
    /// controller; on failure nothing changes. Nothing is cloned or allocated: a first pass over
    /// the words only checks them, a second copies them in.
    pub fn restore_state(&mut self, w: &[f64]) -> Result<(), ControllerError> {
        if self.restore_pass(w, false).is_none() {
            return Err(ControllerError::Parameter(String::from(
                "state does not match this controller's configuration",
            )));
        }
        let written = self.restore_pass(w, true);
        debug_assert!(written.is_some(), "the checking pass accepted these words");
        Ok(())
    }

    /// One pass over the layout of [`Controller::save_state`]: every check, and the writes only
    /// when `write` (so that one function knows the layout, and a checking pass can go first).
    fn restore_pass(&mut self, w: &[f64], write: bool) -> Option<()> {
        let m = self.m;
        let put = |dst: &mut [f64], src: &[f64]| {
            if write {
                dst.copy_from_slice(src);
            }
        };
        let mut i = 0;
        let mut take = |n: usize| -> Option<&[f64]> {
            let s = w.get(i..i + n)?;
            i += n;
            Some(s)
        };
        let head = take(4)?;
        let mode = [Mode::Automatic, Mode::Manual, Mode::ClassicalPid]
            .into_iter()
            .zip([0.0, 1.0, 2.0])
            .find_map(|(mode, code)| (head[3] == code).then_some(mode))?;
        if write {
            self.samples = head[0] as u64;
            self.bad_count = head[1] as u32;
            self.last_t = head[2];
            self.mode = mode;
        }
        for v in [
            &mut self.integ,
            &mut self.u,
            &mut self.u_last,
            &mut self.manual,
            &mut self.f,
            &mut self.last_good_y,
        ] {
            put(v, take(m)?);
        }
        put(&mut self.alpha_pending, take(m * m)?);
        for j in 0..m {
            put(&mut self.est[j], take(3)?);
            put(&mut self.refs[j], take(3)?);
            let g = take(4)?;
            if g.iter().any(|v| !v.is_finite()) {
                return None;
            }
            let gen = take(Generator::WORDS)?;
            if !Generator::words_valid(gen) {
                return None;
            }
            if write {
                self.gains[j] = Gains {
                    kp: g[0],
                    ki: g[1],
                    kd: g[2],
                    beta: g[3],
                };
                self.gen[j].restore(gen);
            }
        }
        for j in 0..self.limits.len() {
            let v = take(3)?;
            let l = Limits {
                u_min: v[0],
                u_max: v[1],
                rate_max: v[2],
            };
            // The rules of set_limits: a crafted state must not bring in what no setter accepts.
            if l.u_min.is_nan()
                || l.u_max.is_nan()
                || l.rate_max.is_nan()
                || l.u_min >= l.u_max
                || l.rate_max <= 0.0
            {
                return None;
            }
            if write {
                self.limits[j] = l;
            }
        }
        let mut rest = &w[i..];
        for e in self.y_est.iter_mut().chain(self.u_est.iter_mut()) {
            let used = if write {
                e.restore_state(rest)?
            } else {
                e.check_state(rest)?
            };
            rest = &rest[used..];
        }
        if !rest.is_empty() {
            return None;
        }
        if write {
            // α: re-factorise what was saved (it was valid when saved, or pending); if it does
            // not factorise, it stays pending and the next sample reports it.
            self.alpha_dirty = true;
            let _ = self.apply_alpha();
        }
        Some(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The body compiled for a fixed m gives, to the bit, what the one for any m gives (both
    /// shipped examples, saturating limits and bad samples included).
    #[test]
    fn fixed_m_bodies_match_the_general_one() {
        for name in ["linear2x2", "three_tanks"] {
            let text = std::fs::read_to_string(alloc::format!(
                "{}/../examples/{name}.toml",
                env!("CARGO_MANIFEST_DIR")
            ))
            .unwrap();
            let cfg = ControllerConfig::from_toml(&text).unwrap();
            let (mut a, mut b) = (
                Controller::new(&cfg).unwrap(),
                Controller::new(&cfg).unwrap(),
            );
            let m = a.m();
            assert_eq!(m, 2);
            for k in 0..2000u32 {
                let t = f64::from(k) * cfg.design_period();
                let y: Vec<f64> = (0..m)
                    .map(|j| match k % 211 {
                        17 => f64::NAN,
                        _ => 0.3 * libm::sin(0.01 * f64::from(k) + j as f64),
                    })
                    .collect();
                let sp: Vec<f64> = (0..m)
                    .map(|j| f64::from((k / 500) % 2) * (j + 1) as f64)
                    .collect();
                let s = Sample {
                    t,
                    y: &y,
                    reference: Reference::Setpoint(&sp),
                    u_applied: None,
                };
                let ra = a.step_m::<2>(&s);
                let rb = b.step_m::<0>(&s);
                assert_eq!(ra, rb);
                let bits = |c: &Controller| -> Vec<u64> {
                    let mut w = Vec::new();
                    c.save_state(&mut w);
                    w.iter().map(|v| v.to_bits()).collect()
                };
                assert_eq!(bits(&a), bits(&b), "{name} k={k}");
            }
        }
    }
}
