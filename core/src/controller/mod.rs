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
//!
//! This file: the types of a sample and of the controller ([`Sample`], [`Gains`], [`Limits`],
//! [`Tunables`], [`Controller`]), building one from its configuration and resetting it. The
//! rest is in its sub-modules, one job each: `access` (what a host reads and sets between
//! samples), `step` (one sample: checks, estimation, the control law), `state` (the state and
//! the undo record), `tuning` (the identification experiment's hooks), and the public
//! [`config`], [`linalg`], [`reference`], [`runaway`] (u growing without bound) and
//! [`stability`].

mod access;
pub mod config;
pub mod linalg;
pub mod reference;
pub mod runaway;
pub mod stability;
mod state;
mod step;
mod tuning;

pub use config::{
    AntiWindup, ControllerConfig, ErrorFrom, FForm, Mode, ReferenceSource, Validated,
};
pub use runaway::Runaway;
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
    /// A value an experiment's setting does not take ([`crate::tune::Setting::refuses`]).
    Setting {
        /// Which setting.
        setting: crate::tune::Setting,
        /// The value refused.
        value: f64,
        /// Why.
        why: &'static str,
    },
}

impl ControllerError {
    /// The message, a setting named by `name` (the configuration's keys in `Display`).
    pub fn named(&self, name: crate::tune::Namer) -> String {
        match self {
            ControllerError::Setting {
                setting,
                value,
                why,
            } => setting.refusal(*value, why, name),
            e => alloc::string::ToString::to_string(e),
        }
    }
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
            ControllerError::Setting { .. } => f.write_str(&self.named(&crate::tune::Setting::key)),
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
    /// Build a controller from a configuration, validating it first.
    pub fn new(cfg: &ControllerConfig) -> Result<Self, config::ConfigError> {
        cfg.validate()?;
        Self::build(cfg)
    }

    /// Build a controller from a configuration validated already (the estimator designs may
    /// still refuse it).
    pub fn from_validated(cfg: &Validated) -> Result<Self, config::ConfigError> {
        Self::build(cfg)
    }

    fn build(cfg: &ControllerConfig) -> Result<Self, config::ConfigError> {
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
        s.watch.reset();
        s.bad_count = 0;
        s.samples = 0;
        s.last_t = f64::NAN;
    }
}
