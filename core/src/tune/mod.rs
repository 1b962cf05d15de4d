//! The identification experiment: the controller tunes itself.
//!
//! From manual (u held at u0) the experiment
//!
//! 1. **rests** and measures the noise of each output with the channel's own estimator: the
//!    spread of its first-derivative estimate (second differences at one window's spacing, so
//!    that a slow drift does not count), divided by the kernel's white-noise gain;
//! 2. **excites each input in turn** with a doublet of amplitude `a_i` = `tune_amplitude[i]`
//!    around u0 (levels +a, −a, −a, +a, each held P samples, then back to u0): both directions
//!    fit inside [u_min, u_max] or the experiment is refused; the controller's rate limit shapes
//!    each jump. At every jump of u_i the change of each dy_j is measured one and two windows
//!    later, against the trend before the jump. Their ratio tells the relative degree (a jump
//!    of y' stays, a jump of y'' makes y' grow linearly), hence the order n_j, and the jump
//!    itself is the entry α_{j,i} of the ultra-local model's high-frequency gain matrix;
//! 3. **proposes** α at the F loop's margin (each row of the measured α scaled by
//!    `margin / r_max_j`, so that α_true·α⁻¹ = diag(r_max_j / margin)), a window from the noise
//!    (the shortest whose noise, passed into u through the proposed α, stays below the
//!    excitation the user called small), and gains from `tune_time_constant[j]` = τ by the
//!    ultra-local model's pole placement with integral action, all poles at −1/τ (n = 1:
//!    K_P = 2/τ, K_I = 1/τ²; n = 2: K_P = 3/τ², K_I = 1/τ³, K_D = 3/τ).
//!
//! The schedule ([`Plan`]) is fixed when the experiment starts, so its duration and its
//! predicted worst deviation of y are known beforehand. The analysis ([`Analysis`]) looks only at
//! the applied u and the measured y, so that the same code also analyses a recorded experiment
//! (see [`offline`]). Everything a sample changes is plain data ([`State`]); nothing allocates
//! per sample.

pub mod analysis;
pub mod deadtime;
mod failure;
pub mod offline;
mod poles;
pub mod propose;
mod report;
mod rest;
mod setting;
pub mod verify;

pub use failure::{Failure, Remedy};

pub use analysis::{Analysis, Margins};
pub use poles::{
    default_time_constant, gains_for, ideal_error, ideal_t_e, placed_poles, time_constant,
};
pub use report::{describe, track_deviation, Exceeded, DEVIATION_NOISE_BAND};
pub use rest::REST_SIGMAS;
pub use setting::{Namer, Setting};

use crate::controller::{ControllerConfig, Limits};
use alloc::string::String;
use alloc::vec;
use alloc::vec::Vec;

/// Signal-to-noise ratio below which a response counts as not measured.
pub const MIN_SNR: f64 = 5.0;
/// Samples of rest beyond the windows the noise measurement needs.
pub const REST_SAMPLES: usize = 100;

crate::plain_data! {
    /// What a user sets for the experiment (tunable between experiments).
    pub struct Settings {
        /// tune_amplitude[i]: size of the excitation of input i (units of u_i), > 0.
        pub amplitude: Vec<f64>,
        /// tune_time_constant[j]: requested closed-loop time constant τ of channel j (s), > 0.
        pub time_constant: Vec<f64>,
        /// tune_deviation_limit[j]: largest move of the denoised y_j from its start (units of
        /// y) before the experiment stops, u back at its held value; 0: no limit.
        pub deviation_limit: Vec<f64>,
        /// tune_rest_time: longest time (s) u is held waiting for every y to be still before
        /// the excitation; 0: as long as the experiment itself.
        pub rest_time: f64,
        /// tune_apply: apply the proposal as soon as the experiment succeeds.
        pub apply: bool,
        /// Experiments asked for (set_mode(Tune) counts them): the state starts the one it has
        /// not started yet, so that a redone sample starts it too.
        pub request: u32,
        /// The experiment whose proposal was applied to these tunables (0: none).
        pub applied: u32,
        /// The experiment whose proposal mode = 0 accepted (applied once it is done).
        pub accept: u32,
    }
}

impl Settings {
    /// The configuration's settings: `tune_amplitude` of each input (default: 5 % of
    /// [u_min, u_max] when both are finite, else 1) and `tune_time_constant` of each channel
    /// (default: what the configured gains imply, see [`default_time_constant`]).
    pub fn from_config(cfg: &ControllerConfig) -> Self {
        Settings {
            amplitude: cfg
                .input
                .iter()
                .map(crate::controller::config::InputConfig::tune_amplitude_or_default)
                .collect(),
            time_constant: cfg
                .channel
                .iter()
                .map(|c| {
                    c.tune_time_constant
                        .unwrap_or_else(|| default_time_constant(c))
                })
                .collect(),
            deviation_limit: cfg
                .channel
                .iter()
                .map(|c| c.tune_deviation_limit.unwrap_or(0.0))
                .collect(),
            rest_time: cfg.tune_rest_time.unwrap_or(0.0),
            apply: false,
            request: 0,
            applied: 0,
            accept: 0,
        }
    }

    /// Every amplitude and time constant finite and > 0, every deviation limit finite and >= 0,
    /// and the shape of an m-channel controller.
    pub fn check(&self, m: usize) -> Result<(), String> {
        if self.amplitude.len() != m
            || self.time_constant.len() != m
            || self.deviation_limit.len() != m
        {
            return Err(String::from("tune settings of another number of channels"));
        }
        let each = |v: &[f64], s: fn(usize) -> Setting| {
            v.iter()
                .enumerate()
                .try_for_each(|(k, &x)| s(k).check(x, &Setting::key))
        };
        each(&self.amplitude, Setting::Amplitude)?;
        each(&self.time_constant, Setting::TimeConstant)?;
        Setting::RestTime.check(self.rest_time, &Setting::key)?;
        each(&self.deviation_limit, Setting::DeviationLimit)?;
        Ok(())
    }
}

/// Where an experiment is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Status {
    /// Never run.
    #[default]
    Idle,
    /// Running.
    Running,
    /// Finished with a proposal, not applied.
    Done,
    /// Finished, proposal applied.
    Applied,
    /// Finished without a proposal (see [`State::failure`]).
    Failed,
}

impl Status {
    /// The FMU's `tune_status` code: 0 idle, 1 running, 2 done, 3 applied; a failure gives
    /// its negative [`Failure::code`].
    pub fn code(self, failure: &Failure) -> i32 {
        match self {
            Status::Idle => 0,
            Status::Running => 1,
            Status::Done => 2,
            Status::Applied => 3,
            Status::Failed => failure.code(),
        }
    }
}

crate::plain_data! {
    /// The identified values and the settings proposed from them.
    pub struct Proposal {
        /// n_j: suggested order of each channel (its relative degree).
        pub order: Vec<usize>,
        /// The measured high-frequency gains α_true (row-major m×m; 0 where u_i enters
        /// y_j only at a higher derivative than n_j).
        pub alpha_measured: Vec<f64>,
        /// Proposed α (row-major m×m), at the margin for `window`.
        pub alpha: Vec<f64>,
        /// Window (s) the proposed α is for: the configured one (the FMU cannot change it).
        pub window: Vec<f64>,
        /// Window (s) the noise rule advises.
        pub window_advice: Vec<f64>,
        /// Noise std of each y (units of y).
        pub noise: Vec<f64>,
        /// r_max of each channel at `window` (largest α_true/α its F loop tolerates).
        pub r_max: Vec<f64>,
        /// Gain margin of the proposal: r_max / (α_true,jj/α_jj).
        pub margin: Vec<f64>,
        /// K_P of each channel.
        pub kp: Vec<f64>,
        /// K_I of each channel.
        pub ki: Vec<f64>,
        /// K_D of each channel.
        pub kd: Vec<f64>,
        /// Noise std the proposal puts on each u (units of u), through F.
        pub u_noise: Vec<f64>,
        /// θ_j: the dead time measured on each channel (s; 0: none measurable).
        pub dead_time: Vec<f64>,
        /// The standard uncertainty of θ_j (s).
        pub dead_time_sd: Vec<f64>,
        /// T_j (s) of what follows y^(n)'s jump after the dead time: n = 1, a lag behind y'
        /// (counted with the dead time where it matters); n = 2, the damping y'' = α u − y'/T.
        /// 0: none.
        pub lag: Vec<f64>,
        /// How much larger than α_measured the jump of y^(n) itself was, by what followed it
        /// (≥ 1; the closed-loop check's model takes it).
        pub lag_gain: Vec<f64>,
        /// τ_j the gains are placed at (s): the requested one, or slower when the dead time
        /// asks for it.
        pub time_constant: Vec<f64>,
        /// τ_j the experiment was asked for (s).
        pub time_constant_asked: Vec<f64>,
    }
}

impl Proposal {
    /// Place channel j's gains at τ (s).
    pub fn set_time_constant(&mut self, j: usize, tau: f64) {
        let (kp, ki, kd) = gains_for(self.order[j], tau);
        self.time_constant[j] = tau;
        self.kp[j] = kp;
        self.ki[j] = ki;
        self.kd[j] = kd;
    }

    /// The dead time the F-loop margin and the checks with margin take for channel j (s): the
    /// measured one plus twice its uncertainty and an order-1 lag after it, 0 when none was
    /// measured.
    pub fn dead_time_high(&self, j: usize) -> f64 {
        if self.dead_time[j] > 0.0 {
            let lag = if self.order[j] == 1 { self.lag[j] } else { 0.0 };
            self.dead_time[j] + 2.0 * self.dead_time_sd[j] + lag
        } else {
            0.0
        }
    }
}

crate::plain_data! {
    /// The experiment fixed at its start: duration and blocks, from the settings alone.
    pub struct Plan {
        /// Samples of rest.
        pub rest: usize,
        /// Samples per block of each input's doublet.
        pub block: Vec<usize>,
        /// Samples of settling after each doublet.
        pub settle: usize,
        /// u0 of each input.
        pub u0: Vec<f64>,
        /// The limits of each input at the start (units of u).
        pub u_min: Vec<f64>,
        /// See `u_min`.
        pub u_max: Vec<f64>,
        /// Direction (±1) of each input's first jump.
        pub sign: Vec<f64>,
        /// Predicted worst |y_j − y_j(start)| (units of y), from the ultra-local model with the
        /// configuration's `expected_plant_gain` (else |α_jj|) on the diagonal.
        pub deviation: Vec<f64>,
    }
}

impl Plan {
    /// Total samples of the experiment.
    pub fn samples(&self) -> usize {
        self.rest
            + self
                .block
                .iter()
                .map(|p| 4 * p + self.settle)
                .sum::<usize>()
    }

    /// The offset of u_i from u0 (units of u) at experiment sample `k`, for amplitudes `a`.
    pub fn offset(&self, k: usize, i: usize, a: &[f64]) -> f64 {
        if k < self.rest {
            return 0.0;
        }
        let mut k = k - self.rest;
        for (input, &p) in self.block.iter().enumerate() {
            let len = 4 * p + self.settle;
            if k < len {
                if input != i {
                    return 0.0;
                }
                let level = match k / p.max(1) {
                    0 | 3 => 1.0,
                    1 | 2 => -1.0,
                    _ => 0.0,
                };
                return level * self.sign[i] * a[i];
            }
            k -= len;
        }
        0.0
    }
}

/// What the experiment needs to know of the controller it runs in.
#[derive(Clone, Debug)]
pub struct Design {
    m: usize,
    ts: f64,
    /// Taps of each channel's estimator (its window in samples).
    len: Vec<usize>,
    /// Delay (s) of each channel's first-derivative estimate.
    delay1: Vec<f64>,
    /// White-noise gains of each channel's order-0 and order-1 taps.
    gain0: Vec<f64>,
    gain1: Vec<f64>,
    /// The margins at the configured windows, for both orders.
    margins: Margins,
    /// Gains g_jj used to predict the deviation.
    predict_gain: Vec<f64>,
    orders: Vec<usize>,
    /// Configured window (s) of each channel.
    window: Vec<f64>,
    margin_rule: f64,
    /// Undelayed responses of each channel's dy, to time the onset against.
    templates: Vec<deadtime::Templates>,
    /// The configuration, for the closed-loop check of a proposal.
    cfg: ControllerConfig,
}

impl Design {
    /// The experiment for a validated configuration whose estimators are `est` (one per
    /// channel, as the controller runs them). Allocates: make it once.
    pub fn new(cfg: &ControllerConfig, est: &[crate::estimator::Design]) -> Self {
        let ts = cfg.design_period();
        Design {
            m: cfg.m(),
            ts,
            len: est.iter().map(|e| e.len()).collect(),
            delay1: est.iter().map(|e| e.taps(1).delay()).collect(),
            gain0: est.iter().map(|e| e.taps(0).noise_gain()).collect(),
            gain1: est.iter().map(|e| e.taps(1).noise_gain()).collect(),
            margins: Margins::at_configured_windows(cfg),
            predict_gain: cfg
                .channel
                .iter()
                .enumerate()
                .map(|(j, c)| c.expected_plant_gain.unwrap_or(cfg.alpha[j][j]).abs())
                .collect(),
            orders: cfg.channel.iter().map(|c| c.order).collect(),
            window: cfg.channel.iter().map(|c| c.estimator.window).collect(),
            margin_rule: cfg.tuner_margin(),
            templates: est
                .iter()
                .map(|e| deadtime::Templates::new(e.taps(0).taps(), ts, 8 * e.len() + 2))
                .collect(),
            cfg: cfg.clone(),
        }
    }

    /// The state before any experiment (allocates: make it once).
    pub fn initial_state(&self) -> State {
        let m = self.m;
        let ring = 5 * self.len.iter().copied().max().unwrap_or(1) + 2;
        State {
            status: Status::Idle,
            failure: Failure::None,
            started: 0,
            k: 0,
            plan: Plan {
                rest: 0,
                block: vec![0; m],
                settle: 0,
                u0: vec![0.0; m],
                u_min: vec![0.0; m],
                u_max: vec![0.0; m],
                sign: vec![1.0; m],
                deviation: vec![0.0; m],
            },
            offset: vec![0.0; m],
            analysis: Analysis::new(m, ring),
            proposal: Proposal {
                order: vec![1; m],
                alpha_measured: vec![0.0; m * m],
                alpha: vec![0.0; m * m],
                window: vec![0.0; m],
                window_advice: vec![0.0; m],
                noise: vec![0.0; m],
                r_max: vec![0.0; m],
                margin: vec![0.0; m],
                kp: vec![0.0; m],
                ki: vec![0.0; m],
                kd: vec![0.0; m],
                u_noise: vec![0.0; m],
                dead_time: vec![0.0; m],
                dead_time_sd: vec![0.0; m],
                lag: vec![0.0; m],
                lag_gain: vec![1.0; m],
                time_constant: vec![0.0; m],
                time_constant_asked: vec![0.0; m],
            },
            deviation: vec![0.0; m],
            waited: 0,
            rest_mark: vec![0.0; m],
            rest_from: 0,
            drift: vec![0.0; m],
        }
    }

    /// Whether `s` has the shape this design gives its states.
    pub fn is_valid(&self, s: &State) -> bool {
        let m = self.m;
        let ring = 5 * self.len.iter().copied().max().unwrap_or(1) + 2;
        s.offset.len() == m
            && s.deviation.len() == m
            && s.rest_mark.len() == m
            && s.drift.len() == m
            && s.plan.block.len() == m
            && s.plan.u0.len() == m
            && s.plan.u_min.len() == m
            && s.plan.u_max.len() == m
            && s.plan.sign.len() == m
            && s.plan.deviation.len() == m
            && s.analysis.is_shaped(m, ring)
            && s.proposal.order.len() == m
            && s.proposal.alpha.len() == m * m
            && s.proposal.alpha_measured.len() == m * m
            && [
                &s.proposal.window,
                &s.proposal.window_advice,
                &s.proposal.noise,
                &s.proposal.r_max,
                &s.proposal.margin,
                &s.proposal.kp,
                &s.proposal.ki,
                &s.proposal.kd,
                &s.proposal.u_noise,
                &s.proposal.dead_time,
                &s.proposal.dead_time_sd,
                &s.proposal.lag,
                &s.proposal.lag_gain,
                &s.proposal.time_constant,
                &s.proposal.time_constant_asked,
            ]
            .iter()
            .all(|v| v.len() == m)
    }

    /// The plan an experiment started now would follow (no allocation into `plan`).
    pub fn make_plan(
        &self,
        settings: &Settings,
        u0: &[f64],
        limits: &[Limits],
        plan: &mut Plan,
    ) -> Result<(), Failure> {
        settings.check(self.m).map_err(Failure::Settings)?;
        let lmax = self.len.iter().copied().max().unwrap_or(1);
        let tau_max = settings.time_constant.iter().copied().fold(0.0, f64::max);
        // Each block: the jump (rate-limited), then one window before the first and one more
        // before the second measurement, then a window of trend for the next jump; at least τ
        // long, so that a wrong-direction response has time to show.
        let tau_samples = libm::ceil(tau_max / self.ts);
        for i in 0..self.m {
            let (a, l) = (settings.amplitude[i], limits[i]);
            let fits = |s: f64| {
                let v = u0[i] + s * a;
                v >= l.u_min && v <= l.u_max && u0[i] - s * a >= l.u_min && u0[i] - s * a <= l.u_max
            };
            if !fits(1.0) {
                return Err(Failure::Saturated {
                    input: i,
                    u0: u0[i],
                    amplitude: a,
                    u_min: l.u_min,
                    u_max: l.u_max,
                });
            }
            plan.sign[i] = 1.0;
            plan.u0[i] = u0[i];
            plan.u_min[i] = l.u_min;
            plan.u_max[i] = l.u_max;
            let ramp = if l.rate_max.is_finite() {
                libm::ceil(2.0 * a / (l.rate_max * self.ts)).min(1e6)
            } else {
                1.0
            };
            let p = (3.0 * lmax as f64 + ramp + 3.0).max(tau_samples).min(1e7);
            plan.block[i] = p as usize;
        }
        plan.rest = 6 * lmax + REST_SAMPLES;
        plan.settle = 3 * lmax + 3;
        for j in 0..self.m {
            let (g, p) = (self.predict_gain[j], plan.block[j] as f64 * self.ts);
            let a = settings.amplitude[j];
            plan.deviation[j] = if self.orders[j] == 1 {
                g * a * p
            } else {
                g * a * p * p
            };
        }
        Ok(())
    }

    /// Start an experiment from u0 (the held u); `state` is reset. On error the state records
    /// the failure and the experiment does not run.
    pub fn start(&self, settings: &Settings, u0: &[f64], limits: &[Limits], s: &mut State) {
        s.k = 0;
        s.waited = 0;
        s.rest_from = 0;
        s.offset.iter_mut().for_each(|v| *v = 0.0);
        s.deviation.iter_mut().for_each(|v| *v = 0.0);
        s.drift.iter_mut().for_each(|v| *v = 0.0);
        s.analysis.reset();
        match self.make_plan(settings, u0, limits, &mut s.plan) {
            Ok(()) => {
                s.status = Status::Running;
                s.failure = Failure::None;
            }
            Err(f) => {
                s.status = Status::Failed;
                s.failure = f;
            }
        }
    }

    /// One sample of a running experiment: `u_prev` is what the plant received over the last
    /// interval, `u_sent` what the controller sent for it, `est[j]` = (y_f, dy, ddy) of channel j after this sample's y, `y_ok` whether
    /// the sample was finite. Updates the offsets the controller adds to u0; when the plan is
    /// done (or fails) the status says so. No allocation.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &self,
        settings: &Settings,
        s: &mut State,
        u_prev: &[f64],
        u_sent: &[f64],
        est: &[[f64; 3]],
        y_ok: bool,
    ) {
        if s.status != Status::Running {
            return;
        }
        if !y_ok {
            s.status = Status::Failed;
            s.failure = Failure::BadSample;
            s.offset.iter_mut().for_each(|v| *v = 0.0);
            return;
        }
        self.observe(&mut s.analysis, u_prev, est);
        if let Err(f) = track_deviation(settings, s, est) {
            s.status = Status::Failed;
            s.failure = f;
            s.offset.iter_mut().for_each(|v| *v = 0.0);
            return;
        }
        // The actuator follows the controller? (A host's u_applied that differs from the u the
        // controller sent means the actuator saturated.)
        for i in 0..self.m {
            let tol = 1e-9 * (u_sent[i].abs() + settings.amplitude[i]);
            if (u_prev[i] - u_sent[i]).abs() > tol {
                s.status = Status::Failed;
                s.failure = Failure::Saturated {
                    input: i,
                    u0: s.plan.u0[i],
                    amplitude: settings.amplitude[i],
                    u_min: s.plan.u_min[i],
                    u_max: s.plan.u_max[i],
                };
                s.offset.iter_mut().for_each(|v| *v = 0.0);
                return;
            }
        }
        match self.rest(settings, s, est) {
            Ok(true) => {
                s.waited += 1;
                return;
            }
            Ok(false) => {}
            Err(f) => {
                s.status = Status::Failed;
                s.failure = f;
                return;
            }
        }
        s.k += 1;
        if s.k >= s.plan.samples() {
            s.offset.iter_mut().for_each(|v| *v = 0.0);
            self.finish(&mut s.analysis);
            match self.conclude(settings, &s.analysis, &self.margins, &mut s.proposal) {
                Ok(()) => s.status = Status::Done,
                Err(f) => {
                    s.status = Status::Failed;
                    s.failure = f;
                }
            }
            return;
        }
        for i in 0..self.m {
            s.offset[i] = s.plan.offset(s.k, i, &settings.amplitude);
        }
    }

    /// Sampling period (s).
    pub fn ts(&self) -> f64 {
        self.ts
    }
    /// Number of channels.
    pub fn m(&self) -> usize {
        self.m
    }
    /// Taps of channel j's estimator.
    pub fn taps(&self, j: usize) -> usize {
        self.len[j]
    }
    /// The configured orders.
    pub fn orders(&self) -> &[usize] {
        &self.orders
    }
}

crate::plain_data! {
    /// What an experiment changes: where it is, its measurements and its outcome.
    pub struct State {
        /// Where the experiment is.
        pub status: Status,
        /// Why it failed (when [`Status::Failed`]).
        pub failure: Failure,
        /// The request ([`Settings::request`]) this experiment answers.
        pub started: u32,
        /// Samples since the start.
        pub k: usize,
        /// The plan fixed at the start.
        pub plan: Plan,
        /// Offset of each u from u0 now (units of u).
        pub offset: Vec<f64>,
        /// The measurements.
        pub analysis: Analysis,
        /// The proposal (valid when [`Status::Done`] or [`Status::Applied`]).
        pub proposal: Proposal,
        /// Measured worst |y_f,j − y_f,j(start)| so far.
        pub deviation: Vec<f64>,
        /// Samples u was held beyond the planned rest, waiting for y to be still.
        pub waited: usize,
        /// The rest's last mark: y_f of each channel, and the sample (since the start) it was
        /// taken at; and each channel's drift at the last check (units of y per s).
        pub rest_mark: Vec<f64>,
        /// See `rest_mark`.
        pub rest_from: usize,
        /// See `rest_mark`.
        pub drift: Vec<f64>,
    }
}
