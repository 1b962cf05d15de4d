//! Why an experiment could not conclude, with the code `tune_status` shows for each.

use super::{Namer, Setting, MIN_SNR};
use crate::numbers::{round_down, round_up, sig};
use alloc::format;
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
        /// The input's limits.
        u_min: f64,
        /// See `u_min`.
        u_max: f64,
    },
    /// No measurable response of channel j to any input.
    NoResponse {
        /// Channel (0-based).
        channel: usize,
        /// The best signal-to-noise ratio seen, with any input.
        snr: f64,
        /// The ratio seen with the channel's own input u_j (the one its α pairs it with), and
        /// that input's amplitude.
        own_snr: f64,
        /// See `own_snr`.
        amplitude: f64,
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
    /// y_j still drifted when the longest rest (`tune_rest_time`) was over: the plant was not
    /// at rest at the operating point, so its drift would be read as its response.
    NotAtRest {
        /// Channel (0-based).
        channel: usize,
        /// The drift of the denoised y_j over the last check (units of y per s).
        drift: f64,
        /// The largest drift that counts as still (units of y per s).
        still: f64,
        /// How long u was held (s).
        waited: f64,
        /// The rest the drift's decay asks for (s; 0: it did not decay).
        needed: f64,
    },
}

/// What would let a refused experiment run: a variable to set, the value to set it to and why
/// that value.
#[derive(Clone, Debug, PartialEq)]
pub struct Remedy {
    /// The setting to change.
    pub setting: Setting,
    /// Its value.
    pub value: f64,
    /// Why that value (`signal/noise 0.88 at 1, needs 5`).
    pub why: String,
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
            Failure::NotAtRest { .. } => -14,
        }
    }

    /// The variable to set and a value that would work, where one can be computed.
    pub fn remedy(&self) -> Option<Remedy> {
        let remedy = |setting: Setting, value: f64, why: String| {
            Some(Remedy {
                setting,
                value,
                why,
            })
        };
        match *self {
            Failure::Saturated {
                input,
                u0,
                amplitude,
                u_min,
                u_max,
            } => {
                let room = (u0 - u_min).min(u_max - u0);
                if room >= 0.2 * amplitude {
                    remedy(
                        Setting::Amplitude(input),
                        round_down(room),
                        format!("u0 = {} leaves room for ±{}", sig(u0), sig(room)),
                    )
                } else if u_min.is_finite() && u_max.is_finite() && u_max - u_min > 2.0 * amplitude
                {
                    let mid = 0.5 * (u_min + u_max);
                    let value = if mid > 0.0 { round_up(mid) } else { mid };
                    remedy(
                        Setting::OperatingPoint(input),
                        value.clamp(u_min + amplitude, u_max - amplitude),
                        format!(
                            "an operating point with room for ±{} inside [{}, {}]",
                            sig(amplitude),
                            sig(u_min),
                            sig(u_max)
                        ),
                    )
                } else {
                    None
                }
            }
            Failure::NoResponse {
                channel,
                own_snr,
                amplitude,
                ..
            } if own_snr > 0.0 => {
                // The response grows with the amplitude, the noise does not; 20 % beyond the
                // threshold so that the next run's scatter does not fall short again.
                let value = round_up(amplitude * 1.2 * MIN_SNR / own_snr);
                remedy(
                    Setting::Amplitude(channel),
                    value,
                    format!(
                        "signal/noise {} at {}, needs {MIN_SNR}",
                        sig(own_snr),
                        sig(amplitude)
                    ),
                )
            }
            Failure::DeadTimeTooLong {
                channel,
                tau_needed,
                ..
            } => remedy(
                Setting::TimeConstant(channel),
                round_up(tau_needed),
                String::from("blocks long enough to see the response"),
            ),
            Failure::NotAtRest { waited, needed, .. } if needed > waited => remedy(
                Setting::RestTime,
                round_up(needed),
                String::from(
                    "when the drift's decay between the last two checks brings it below still",
                ),
            ),
            _ => None,
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.write(f, &Setting::key)
    }
}

impl Failure {
    /// The message, the settings it asks for named by `name` (`Display`: the configuration's
    /// keys).
    pub fn named(&self, name: Namer) -> String {
        let mut s = String::new();
        let _ = self.write(&mut s, name);
        s
    }

    fn write(&self, f: &mut impl fmt::Write, name: Namer) -> fmt::Result {
        match self {
            Failure::None => f.write_str("no failure"),
            Failure::Saturated { input, u0, amplitude, u_min, u_max } => write!(
                f,
                "input {}: the experiment needs u0 ± tune_amplitude = {} ± {} inside [u_min, u_max] = [{}, {}] and an actuator that follows: move the operating point ({}) or lower {}",
                input + 1,
                sig(*u0),
                sig(*amplitude),
                sig(*u_min),
                sig(*u_max),
                name(Setting::OperatingPoint(*input)),
                name(Setting::Amplitude(*input))
            ),
            Failure::NoResponse { channel, snr, own_snr, .. } => write!(
                f,
                "channel {}: no measurable response to any input (best signal/noise {} < {MIN_SNR}; {} with its own input {}): raise {} (or, if the plant has a dead time longer than the experiment's blocks, raise {})",
                channel + 1,
                sig(*snr),
                sig(*own_snr),
                channel + 1,
                name(Setting::Amplitude(*channel)),
                name(Setting::TimeConstant(*channel))
            ),
            Failure::NoiseTooLarge { channel, noise, window } => write!(
                f,
                "channel {}: noise too large for the amplitude: with noise std {} the estimator would need a window of {} s (over 8 times the configured one) to keep u's noise below tune_amplitude: raise {} or reduce the noise",
                channel + 1,
                sig(*noise),
                sig(*window),
                name(Setting::Amplitude(*channel))
            ),
            Failure::WrongDirection { channel, input, wrong, right } => write!(
                f,
                "channel {}: after the first jump of input {} it moved {} against the direction of its initial response ({} with it): a non-minimum-phase (right-half-plane zero) response, which model-free control cannot invert",
                channel + 1,
                input + 1,
                sig(*wrong),
                sig(*right)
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
                "channel {}: y moved {} from its start, past {} = {}: the experiment stopped there, u back at its held value (an open-loop-unstable plant drifts on; stabilise it first)",
                channel + 1,
                sig(*deviation),
                name(Setting::DeviationLimit(*channel)),
                sig(*limit)
            ),
            Failure::DeadTimeTooLong { channel, input, dead_time, tau_needed } => write!(
                f,
                "channel {}: it responds to input {} only after a dead time of more than {} s, too late to measure its response before the next change of u: a dead time longer than the experiment sees; raise {} to at least {} s (the experiment's blocks are at least that long)",
                channel + 1,
                input + 1,
                sig(*dead_time),
                name(Setting::TimeConstant(*channel)),
                sig(*tau_needed)
            ),
            Failure::NotShownStable { channel, dead_time, tau, why } => write!(
                f,
                "channel {}: with the measured dead time {} s no tuned loop could be shown stable and well damped on the identified model, up to {} = {} s ({why}); nothing was applied",
                channel + 1,
                sig(*dead_time),
                name(Setting::TimeConstant(*channel)),
                sig(*tau)
            ),
            Failure::NotAtRest { channel, drift, still, waited, .. } => write!(
                f,
                "not at rest: y{} drifts at {} per s after u was held for {} s (still is below {} per s, what the excitation itself would move it by): start the plant at rest at the operating point, or wait longer ({})",
                channel + 1,
                sig(*drift),
                sig(*waited),
                sig(*still),
                name(Setting::RestTime)
            ),
        }
    }
}
