//! The model-free controller: ultra-local model y_j^(n_j) = F_j + Σ_i α_{j,i} u_i + β_j, F
//! re-estimated at every sample, and the intelligent PID
//!
//! α u = y*^(n) - F - β + K_P e + K_I ∫e + K_D de/dt,   e = y* - y,
//!
//! solved for u with α factorised once. Actuator limits with anti-windup, an optional applied
//! input, manual mode with bumpless transfer, a classical-PID mode for comparisons, and guards
//! against bad samples. No allocation per sample.
//!
//! A [`Controller`] is made of three parts, each defined once: its design (fixed by the
//! configuration: dimensions, estimator taps), its [`Tunables`] (what a host may change
//! between samples) and its [`State`] (what a sample changes). Both of the latter are plain
//! data: saving a controller is serialising the two with serde, and undoing a sample is
//! copying back the small part of the state that it overwrites ([`Undo`]).

pub mod config;
pub mod linalg;
pub mod reference;
pub mod stability;
mod state;
mod tuning;

pub use config::{AntiWindup, ControllerConfig, ErrorFrom, FForm, Mode, ReferenceSource};
pub use state::{Head, State, Undo};

use crate::estimator::{self, EstimatorSpec, Rule};
use crate::tune;
use alloc::string::String;
use alloc::vec;
use alloc::vec::Vec;
use core::fmt;
use linalg::Factored;
use reference::Transition;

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

/// Per-channel gains (tunable).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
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

impl Gains {
    /// The rule of [`Controller::set_gains`]: every gain finite.
    fn check(&self, j: usize) -> Result<(), ControllerError> {
        if [self.kp, self.ki, self.kd, self.beta]
            .iter()
            .all(|v| v.is_finite())
        {
            return Ok(());
        }
        Err(ControllerError::Parameter(alloc::format!(
            "gains of channel {} must be finite",
            j + 1
        )))
    }
}

/// Per-input limits (tunable); ±inf means no limit.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Limits {
    /// u_min.
    pub u_min: f64,
    /// u_max.
    pub u_max: f64,
    /// Largest |du/dt| (units/s).
    pub rate_max: f64,
}

impl Limits {
    /// The rule of [`Controller::set_limits`]: u_min < u_max, rate_max > 0, none NaN.
    fn check(&self, i: usize) -> Result<(), ControllerError> {
        let nan = self.u_min.is_nan() || self.u_max.is_nan() || self.rate_max.is_nan();
        if !nan && self.u_min < self.u_max && self.rate_max > 0.0 {
            return Ok(());
        }
        Err(ControllerError::Parameter(alloc::format!(
            "limits of input {}: need u_min < u_max and rate_max > 0, got [{}, {}] rate {}",
            i + 1,
            self.u_min,
            self.u_max,
            self.rate_max
        )))
    }
}

/// A time constant (s) of channel j: finite and > 0.
fn check_time(what: &str, j: usize, t: f64) -> Result<(), ControllerError> {
    if t.is_finite() && t > 0.0 {
        return Ok(());
    }
    Err(ControllerError::Parameter(alloc::format!(
        "{what} of channel {} must be > 0 s",
        j + 1
    )))
}

crate::plain_data! {
    /// What a host may change between samples. A redone sample uses the values set since.
    pub struct Tunables {
        /// α (row-major m×m) as set; applied, and checked, at the next sample.
        pub alpha: Vec<f64>,
        /// Gains of each channel.
        pub gains: Vec<Gains>,
        /// Limits of each input.
        pub limits: Vec<Limits>,
        /// Transition time (s) of each channel's reference generator.
        pub transition_time: Vec<f64>,
        /// Back-calculation tracking time (s) of each channel.
        pub tracking_time: Vec<f64>,
        /// Operating mode.
        pub mode: Mode,
        /// Manual value of each input (used in manual mode; limits and rate still apply).
        pub manual: Vec<f64>,
        /// The identification experiment's settings.
        pub tune: tune::Settings,
    }
}

/// What the configuration fixes when the controller is built.
#[derive(Clone, Debug)]
struct Design {
    cfg: ControllerConfig,
    m: usize,
    ts: f64,
    order: Vec<usize>,
    y_est: Vec<estimator::Design>,
    /// The smoothers of u (integral form only), as in [`State::u_est`].
    u_est: Vec<estimator::Design>,
    tune: tune::Design,
}

/// α as applied, derived from [`Tunables::alpha`] when that changes: its factorisation and
/// inverse.
#[derive(Clone, Debug)]
struct AppliedAlpha {
    alpha: Vec<f64>,
    factored: Factored,
    /// Spare factorisation storage, so that trying a new α allocates nothing.
    spare: Factored,
    /// inv[i*m + j] = (α⁻¹)_{i,j}.
    inv: Vec<f64>,
    /// [`Tunables::alpha`] differs from `alpha`.
    pending: bool,
}

/// Working storage of one sample (no meaning between samples).
#[derive(Clone, Debug)]
struct Scratch {
    /// The integrators before this sample's update (after the swap in `step`).
    integ_try: Vec<f64>,
    v: Vec<f64>,
    u_unc: Vec<f64>,
    /// The mode this sample acts in ([`Controller::mode`] at its start).
    mode: Mode,
    e: Vec<f64>,
    de: Vec<f64>,
}

/// The controller.
#[derive(Clone, Debug)]
pub struct Controller {
    design: Design,
    tunables: Tunables,
    applied: AppliedAlpha,
    state: State,
    scratch: Scratch,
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
            estimator::Design::new(s, ts)
                .map_err(|e| config::ConfigError::new(e.setting, e.value, e.allowed))
        };
        let y_est = specs.iter().map(mk).collect::<Result<Vec<_>, _>>()?;
        let mut u_est = Vec::new();
        if cfg.f_form == FForm::Integral {
            for s in &specs {
                let smoother = EstimatorSpec {
                    max_order: 0,
                    rule: Rule::Analytic,
                    ..*s
                };
                // One build per channel: the m smoothers of its inputs share its taps.
                let built = mk(&smoother)?;
                u_est.resize(u_est.len() + m, built);
            }
        }
        let tune = tune::Design::new(cfg, &y_est);
        let factored =
            Factored::new(&cfg.alpha).map_err(|why| config::ConfigError::new("alpha", "", why))?;
        let alpha: Vec<f64> = cfg.alpha.iter().flat_map(|r| r.iter().copied()).collect();
        let tunables = Tunables {
            alpha: alpha.clone(),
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
            transition_time: cfg.channel.iter().map(|c| c.transition_time).collect(),
            tracking_time: cfg
                .channel
                .iter()
                .map(|c| c.tracking_time.unwrap_or(c.estimator.window))
                .collect(),
            mode: cfg.mode,
            manual: vec![0.0; m],
            tune: tune::Settings::from_config(cfg),
        };
        let design = Design {
            cfg: cfg.clone(),
            m,
            ts,
            order: cfg.channel.iter().map(|c| c.order).collect(),
            y_est,
            u_est,
            tune,
        };
        let mut c = Controller {
            state: State::initial(&design),
            design,
            tunables,
            applied: AppliedAlpha {
                alpha,
                spare: factored.clone(),
                factored,
                inv: vec![0.0; m * m],
                pending: false,
            },
            scratch: Scratch {
                integ_try: vec![0.0; m],
                v: vec![0.0; m],
                u_unc: vec![0.0; m],
                mode: cfg.mode,
                e: vec![0.0; m],
                de: vec![0.0; m],
            },
        };
        c.update_inverse();
        c.reset();
        Ok(c)
    }

    fn update_inverse(&mut self) {
        let m = self.design.m;
        let mut out = [0.0; 16];
        for j in 0..m {
            self.applied.factored.inverse_column(j, &mut out[..m]);
            for i in 0..m {
                self.applied.inv[i * m + j] = out[i];
            }
        }
    }

    /// Back to the initial state (estimators empty, u = u0, integrators zero); the mode, the
    /// manual values and the transition times go back to the configuration's.
    pub fn reset(&mut self) {
        self.state.rings.iter_mut().for_each(estimator::Ring::reset);
        let (cfg, s, t) = (&self.design.cfg, &mut self.state.head, &mut self.tunables);
        s.y_est.iter_mut().for_each(estimator::Head::reset);
        s.u_est.iter_mut().for_each(estimator::Head::reset);
        for (i, inp) in cfg.input.iter().enumerate() {
            s.u[i] = inp.u0;
            s.u_last[i] = inp.u0;
            t.manual[i] = inp.u0;
        }
        s.integ.iter_mut().for_each(|v| *v = 0.0);
        s.f.iter_mut().for_each(|v| *v = 0.0);
        s.est.iter_mut().for_each(|v| *v = [0.0; 3]);
        for (j, c) in cfg.channel.iter().enumerate() {
            s.transitions[j] = Transition::at_rest(c.initial_reference);
            s.refs[j] = [c.initial_reference, 0.0, 0.0];
            t.transition_time[j] = c.transition_time;
        }
        t.mode = cfg.mode;
        self.reset_tune();
        let s = &mut self.state.head;
        s.bad_count = 0;
        s.samples = 0;
        s.last_t = f64::NAN;
    }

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
        if !v.is_finite() {
            return Err(ControllerError::NonFiniteInput("u_manual"));
        }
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

    /// Refuse a sample whose slices have the wrong length or whose reference, applied input or
    /// time is not finite.
    fn check_sample(&self, s: &Sample) -> Result<(), ControllerError> {
        let m = self.design.m;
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
        Ok(())
    }

    /// Process one sample; returns whether it was normal or held. On error nothing changes.
    pub fn step(&mut self, s: &Sample) -> Result<StepStatus, ControllerError> {
        self.check_sample(s)?;
        if self.tune_engaged() {
            self.tune_boundary();
        }
        self.scratch.mode = self.effective_mode();
        if self.applied.pending {
            self.apply_alpha()?;
        }
        let (d, t) = (&self.design, &self.tunables);
        let m = d.m;
        let (st, rings) = (&mut self.state.head, &mut self.state.rings);
        let bad = s.y.iter().any(|v| !v.is_finite());
        if bad {
            if st.bad_count + 1 >= d.cfg.bad_sample_limit {
                st.bad_count += 1;
                return Err(ControllerError::TooManyBadSamples {
                    count: st.bad_count,
                });
            }
            st.bad_count += 1;
        } else {
            st.bad_count = 0;
            st.last_good_y.copy_from_slice(s.y);
        }
        let dt = if st.last_t.is_finite() {
            (s.t - st.last_t).max(0.0)
        } else {
            d.ts
        };
        st.last_t = s.t;
        // What the plant received over the last interval.
        st.u_last.copy_from_slice(s.u_applied.unwrap_or(&st.u));
        // Estimation: a bad sample is replaced by the last good one so the time base stays uniform.
        let first_bad = st.samples == 0 && bad;
        let (y_rings, u_rings) = rings.split_at_mut(d.y_est.len());
        for ((((design, est), ring), e3), &good) in d
            .y_est
            .iter()
            .zip(&mut st.y_est)
            .zip(y_rings)
            .zip(&mut st.est)
            .zip(&st.last_good_y)
        {
            design
                .push_parts(est, ring, if first_bad { 0.0 } else { good })
                .map_err(|_| ControllerError::NonFiniteInput("y"))?;
            let at = |n: usize| est.estimates().get(n).copied().unwrap_or(0.0);
            *e3 = [at(0), at(1), at(2)];
        }
        for (k, ((design, est), ring)) in d.u_est.iter().zip(&mut st.u_est).zip(u_rings).enumerate()
        {
            let _ = design.push_parts(est, ring, st.u_last[k % m]);
        }
        // Reference.
        match s.reference {
            Reference::External { y, dy, ddy } => {
                for (j, r) in st.refs.iter_mut().enumerate() {
                    *r = [y[j], dy[j], ddy[j]];
                }
            }
            Reference::Setpoint(sp) => {
                for (j, (r, g)) in st.refs.iter_mut().zip(&mut st.transitions).enumerate() {
                    let duration = t.transition_time[j];
                    g.set_setpoint(sp[j], s.t, duration);
                    let v = g.eval(s.t, duration);
                    *r = [v[0], v[1], v[2]];
                }
            }
        }
        // F_j = [y^(n)]_e - Σ_i α_ji u_i (held, or smoothed) - β_j. The loops below run over
        // slices cut to exactly m first, so that the compiler can drop the per-element checks.
        {
            let (alpha, u_last) = (&self.applied.alpha[..m * m], &st.u_last[..m]);
            let (f, est, gains, order) =
                (&mut st.f[..m], &st.est[..m], &t.gains[..m], &d.order[..m]);
            let smoothed = !st.u_est.is_empty();
            for j in 0..m {
                let row = &alpha[j * m..j * m + m];
                let mut au = 0.0;
                for i in 0..m {
                    let ui = if smoothed {
                        st.u_est[j * m + i].estimates()[0]
                    } else {
                        u_last[i]
                    };
                    au += row[i] * ui;
                }
                f[j] = est[j][order[j]] - au - gains[j].beta;
            }
        }
        st.samples += 1;
        if self.scratch.mode == Mode::Tune {
            self.tune_sample(!bad);
        }
        let (d, t, st) = (&self.design, &self.tunables, &mut self.state.head);
        if bad {
            // Hold u; integrators frozen.
            return Ok(StepStatus::BadSampleHeld);
        }
        let classical = self.scratch.mode == Mode::ClassicalPid;
        let sc = &mut self.scratch;
        {
            let raw = d.cfg.error_from == ErrorFrom::Raw;
            let (e, de, refs, est, y) = (
                &mut sc.e[..m],
                &mut sc.de[..m],
                &st.refs[..m],
                &st.est[..m],
                &s.y[..m],
            );
            for j in 0..m {
                let measured = if raw { y[j] } else { est[j][0] };
                e[j] = refs[j][0] - measured;
                de[j] = refs[j][1] - est[j][1];
            }
            // The integrators advance into `integ_try` (swapped in below), so that conditional
            // integration can go back to the old value without keeping a copy.
            let (next, now, gains) = (&mut sc.integ_try[..m], &st.integ[..m], &t.gains[..m]);
            for j in 0..m {
                next[j] = now[j] + gains[j].ki * e[j] * d.ts;
            }
        }
        core::mem::swap(&mut st.integ, &mut sc.integ_try);
        let clamped = self.compute_u(classical, dt);
        let (d, t, a) = (&self.design, &self.tunables, &self.applied);
        let (st, sc) = (&mut self.state.head, &self.scratch);
        if !matches!(sc.mode, Mode::Manual | Mode::Tune) {
            match d.cfg.anti_windup {
                AntiWindup::None => {}
                // Nothing clamped: no integrator pushes into a limit (u = u_unc everywhere).
                AntiWindup::Conditional if !clamped => {}
                AntiWindup::Conditional => {
                    let mut frozen = false;
                    for j in 0..m {
                        let push = t.gains[j].ki * sc.e[j];
                        for i in 0..m {
                            let dir = a.inv[i * m + j] * push;
                            let over = sc.u_unc[i] > st.u[i] && dir > 0.0;
                            let under = sc.u_unc[i] < st.u[i] && dir < 0.0;
                            if over || under {
                                st.integ[j] = sc.integ_try[j];
                                frozen = true;
                            }
                        }
                    }
                    if frozen {
                        self.compute_u(classical, dt);
                    }
                }
                AntiWindup::BackCalculation => {
                    for j in 0..m {
                        if t.gains[j].ki != 0.0 {
                            let excess: f64 = (0..m)
                                .map(|i| a.alpha[j * m + i] * (st.u[i] - sc.u_unc[i]))
                                .sum();
                            st.integ[j] += d.ts / t.tracking_time[j] * excess;
                        }
                    }
                }
            }
        } else {
            // Bumpless return: integrators (where K_I ≠ 0) track what the manual u implies.
            for j in 0..m {
                if t.gains[j].ki != 0.0 {
                    let au: f64 = (0..m).map(|i| a.alpha[j * m + i] * st.u[i]).sum();
                    st.integ[j] += au - sc.v[j];
                }
            }
        }
        Ok(StepStatus::Ok)
    }

    /// v = feedforward - F - β + PID (or PID alone in classical mode); u = clamp(α⁻¹ v).
    /// Returns whether a limit or the rate changed some u_i (u ≠ u_unc).
    fn compute_u(&mut self, classical: bool, dt: f64) -> bool {
        let (t, st, sc) = (&self.tunables, &mut self.state.head, &mut self.scratch);
        let tune = &self.state.tune;
        let m = self.design.m;
        {
            let (v, gains, order, e, de, integ, refs, f) = (
                &mut sc.v[..m],
                &t.gains[..m],
                &self.design.order[..m],
                &sc.e[..m],
                &sc.de[..m],
                &st.integ[..m],
                &st.refs[..m],
                &st.f[..m],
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
        if sc.mode == Mode::Manual {
            sc.u_unc.copy_from_slice(&t.manual);
        } else if sc.mode == Mode::Tune {
            for ((u, man), off) in sc.u_unc.iter_mut().zip(&t.manual).zip(&tune.offset) {
                *u = man + off;
            }
        } else {
            self.applied.factored.solve(&sc.v, &mut sc.u_unc);
        }
        let mut clamped = false;
        let (u, u_unc, limits, u_last) = (
            &mut st.u[..m],
            &sc.u_unc[..m],
            &t.limits[..m],
            &st.u_last[..m],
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
}
