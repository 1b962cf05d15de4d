//! Why an experiment could not conclude, with the code `tune_status` shows for each.

use super::MIN_SNR;
use alloc::string::String;
use core::fmt;

/// Why an experiment could not conclude. Nothing was changed.
#[derive(Clone, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub enum Failure {
    /// Not failed.
    #[default]
    None,
    /// Input i has no room for ±a around u0 inside its limits, or its actuator saturated.
    Saturated {
        /// Input (0-based).
        input: usize,
        /// u0 at the start.
        u0: f64,
        /// The amplitude asked for.
        amplitude: f64,
    },
    /// No measurable response of channel j to any input.
    NoResponse {
        /// Channel (0-based).
        channel: usize,
        /// The best signal-to-noise ratio seen.
        snr: f64,
    },
    /// The noise needs a window so long that the proposal would be meaningless.
    NoiseTooLarge {
        /// Channel (0-based).
        channel: usize,
        /// Noise std of y_j.
        noise: f64,
        /// The window (s) the noise would need.
        window: f64,
    },
    /// y_j moved against the direction its high-frequency gain predicts (non-minimum phase).
    WrongDirection {
        /// Channel (0-based).
        channel: usize,
        /// Input (0-based).
        input: usize,
        /// Excursion in the wrong direction (units of y).
        wrong: f64,
        /// Excursion in the predicted direction.
        right: f64,
    },
    /// y_j responds to no input before its third derivative: n_j ≤ 2 cannot model it.
    RelativeDegree {
        /// Channel (0-based).
        channel: usize,
    },
    /// The measured α is singular or ill-conditioned.
    Singular,
    /// A measurement was NaN or infinite during the experiment.
    BadSample,
    /// The mode was changed before the end.
    Aborted,
    /// Too little rest before the first excitation (recorded data) to measure the noise.
    NoRest {
        /// Samples of rest found.
        samples: usize,
        /// Samples needed.
        needed: usize,
    },
    /// The settings were refused.
    Settings(String),
    /// y_j moved past `tune_deviation_limit[j]`: stopped there, u back at its held value.
    DeviationLimit {
        /// Channel (0-based).
        channel: usize,
        /// How far the denoised y_j had moved from its start (units of y).
        deviation: f64,
        /// The limit.
        limit: f64,
    },
    /// y_j responds to input i so late that its response cannot be measured before the next
    /// change of u: a dead time longer than the experiment sees.
    DeadTimeTooLong {
        /// Channel (0-based).
        channel: usize,
        /// Input (0-based).
        input: usize,
        /// The lower bound on the dead time the record shows (s).
        dead_time: f64,
        /// The time constant that makes the experiment's blocks long enough (s).
        tau_needed: f64,
    },
    /// No closed loop with the dead time could be shown stable and well damped on the
    /// identified model, even slowed down.
    NotShownStable {
        /// Channel (0-based).
        channel: usize,
        /// The measured dead time (s).
        dead_time: f64,
        /// The slowest closed-loop time constant tried (s).
        tau: f64,
        /// What the last simulated loop did.
        why: String,
    },
}

impl Failure {
    /// The integer code the FMU's `tune_status` shows for this failure (negative).
    pub fn code(&self) -> i32 {
        match self {
            Failure::None => 0,
            Failure::Saturated { .. } => -1,
            Failure::NoResponse { .. } => -2,
            Failure::NoiseTooLarge { .. } => -3,
            Failure::WrongDirection { .. } => -4,
            Failure::RelativeDegree { .. } => -5,
            Failure::Singular => -6,
            Failure::BadSample => -7,
            Failure::Aborted => -8,
            Failure::NoRest { .. } => -9,
            Failure::Settings(_) => -10,
            Failure::DeviationLimit { .. } => -11,
            Failure::DeadTimeTooLong { .. } => -12,
            Failure::NotShownStable { .. } => -13,
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::None => f.write_str("no failure"),
            Failure::Saturated { input, u0, amplitude } => write!(
                f,
                "input {}: the experiment needs u0 ± tune_amplitude = {u0} ± {amplitude} inside [u_min, u_max] and an actuator that follows; move the operating point or lower tune_amplitude[{}]",
                input + 1,
                input + 1
            ),
            Failure::NoResponse { channel, snr } => write!(
                f,
                "channel {}: no measurable response to any input (best signal/noise {snr:.2} < {MIN_SNR}); raise tune_amplitude (or, if the plant has a dead time longer than the experiment's blocks, raise tune_time_constant)",
                channel + 1
            ),
            Failure::NoiseTooLarge { channel, noise, window } => write!(
                f,
                "channel {}: noise too large for the amplitude: with noise std {noise:.3e} the estimator would need a window of {window:.3e} s (over 8 times the configured one) to keep u's noise below tune_amplitude; raise tune_amplitude or reduce the noise",
                channel + 1
            ),
            Failure::WrongDirection { channel, input, wrong, right } => write!(
                f,
                "channel {}: after the first jump of input {} it moved {wrong:.3e} against the direction of its initial response ({right:.3e} with it): a non-minimum-phase (right-half-plane zero) response, which model-free control cannot invert",
                channel + 1,
                input + 1
            ),
            Failure::RelativeDegree { channel } => write!(
                f,
                "channel {}: no input moves its first or second derivative at once (relative degree > 2): the ultra-local model needs n <= 2",
                channel + 1
            ),
            Failure::Singular => f.write_str("the measured alpha matrix is singular or ill-conditioned: the inputs do not act independently on the outputs"),
            Failure::BadSample => f.write_str("a measurement was NaN or infinite during the experiment"),
            Failure::Aborted => f.write_str("the mode was changed before the experiment ended"),
            Failure::NoRest { samples, needed } => write!(
                f,
                "only {samples} samples of rest before the first change of u: the noise measurement needs {needed}"
            ),
            Failure::Settings(why) => f.write_str(why),
            Failure::DeviationLimit { channel, deviation, limit } => write!(
                f,
                "channel {}: y moved {deviation:.3e} from its start, past tune_deviation_limit[{}] = {limit:.3e}: the experiment stopped there, u back at its held value (an open-loop-unstable plant drifts on; stabilise it first)",
                channel + 1,
                channel + 1
            ),
            Failure::DeadTimeTooLong { channel, input, dead_time, tau_needed } => write!(
                f,
                "channel {}: it responds to input {} only after a dead time of more than {dead_time:.3e} s, too late to measure its response before the next change of u: a dead time longer than the experiment sees; raise tune_time_constant[{}] to at least {tau_needed:.3e} s (the experiment's blocks are at least that long)",
                channel + 1,
                input + 1,
                channel + 1
            ),
            Failure::NotShownStable { channel, dead_time, tau, why } => write!(
                f,
                "channel {}: with the measured dead time {dead_time:.3e} s no tuned loop could be shown stable and well damped on the identified model, up to tune_time_constant = {tau:.3e} s ({why}); nothing was applied",
                channel + 1
            ),
        }
    }
}
