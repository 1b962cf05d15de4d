//! What an experiment reports: the worst deviation against its declaration, and the readable
//! block the FMU's log and a report show.

use super::{Design, Failure, Settings, State, Status};
use alloc::string::String;
use core::fmt;

impl Design {
    /// The first channel whose y went past the declared worst deviation by more than the noise
    /// of the denoised y, in a successful experiment (None while running or refused). The
    /// declaration is the ultra-local model's answer; a plant that breaks it is not that model
    /// around its rest: open-loop unstable, not at rest, or of a larger gain than expected.
    pub fn deviation_exceeded(&self, s: &State) -> Option<Exceeded> {
        if !matches!(s.status, Status::Done | Status::Applied) {
            return None;
        }
        (0..self.m).find_map(|j| {
            let band = DEVIATION_NOISE_BAND * s.proposal.noise.get(j)? * self.gain0[j];
            // The declaration was made with the gain expected before; the plant's own measured
            // gain may be larger (a stable lag settles below what its initial slope predicts).
            let measured_gain = s.proposal.alpha_measured.get(j * self.m + j)?.abs();
            let scale = if self.predict_gain[j] > 0.0 {
                (measured_gain / self.predict_gain[j]).max(1.0)
            } else {
                1.0
            };
            let (measured, declared) = (*s.deviation.get(j)?, scale * *s.plan.deviation.get(j)?);
            (measured > declared + band).then_some(Exceeded {
                channel: j,
                measured,
                declared,
                band,
            })
        })
    }
}

/// After the sample `est` of an experiment (`s.k` samples before it): each channel's worst
/// deviation of the denoised y from its start so far, and a refusal once one passes its
/// `tune_deviation_limit` (the FMU's experiment and the analysis of a record alike).
pub fn track_deviation(
    settings: &Settings,
    s: &mut State,
    est: &[[f64; 3]],
) -> Result<(), Failure> {
    if s.k == 0 {
        return Ok(());
    }
    for (j, e) in est.iter().enumerate() {
        let d = (e[0] - s.analysis.y_start(j)).abs();
        if d > s.deviation[j] {
            s.deviation[j] = d;
        }
        let limit = settings.deviation_limit.get(j).copied().unwrap_or(0.0);
        if limit > 0.0 && d > limit {
            return Err(Failure::DeviationLimit {
                channel: j,
                deviation: d,
                limit,
            });
        }
    }
    Ok(())
}

/// How many noise standard deviations of the denoised y the measured deviation may exceed the
/// declared one by (the worst of a few thousand correlated samples of noise stays within 5σ).
pub const DEVIATION_NOISE_BAND: f64 = 5.0;

/// A channel whose measured deviation broke the declaration (see [`Design::deviation_exceeded`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exceeded {
    /// The channel (0-based).
    pub channel: usize,
    /// Worst |y_f − y_f(start)| measured (units of y).
    pub measured: f64,
    /// The worst deviation predicted with the larger of the expected and the measured gain
    /// (units of y).
    pub declared: f64,
    /// The noise allowance on top of it (units of y).
    pub band: f64,
}

impl fmt::Display for Exceeded {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use crate::numbers::sig;
        write!(
            f,
            "channel {}: y moved {} from its start, past the worst deviation {} its ultra-local model with the larger of the expected and the measured gain predicts (+ {} for the noise): the plant is not that model at rest (open-loop unstable, or not at rest); check the proposal before applying it",
            self.channel + 1,
            sig(self.measured),
            sig(self.declared),
            sig(self.band)
        )
    }
}

/// The readable block a log or a report shows for an outcome: settings exact, estimates at
/// four significant digits; a refusal with the setting to change (named by `name`) where a
/// value can be computed.
pub fn describe(s: &State, ts: f64, name: super::Namer, out: &mut impl fmt::Write) -> fmt::Result {
    use crate::numbers::{exact, sig, Nums, ESTIMATE_DIGITS};
    match s.status {
        Status::Failed => {
            write!(
                out,
                "tune: refused, nothing changed: {}",
                s.failure.named(name)
            )?;
            if let Some(r) = s.failure.remedy() {
                let n = name(r.setting);
                write!(out, "; set {n} = {} ({})", exact(r.value), r.why)?;
            }
            Ok(())
        }
        Status::Idle => write!(out, "tune: not run"),
        Status::Running => write!(out, "tune: running, sample {} of {}", s.k, s.plan.samples()),
        Status::Done | Status::Applied => {
            let p = &s.proposal;
            let m = p.order.len();
            writeln!(
                out,
                "tune: experiment of {} s ({} samples{}){}",
                exact(s.k as f64 * ts),
                s.k,
                if s.waited > 0 {
                    alloc::format!(", after {} s more rest", exact(s.waited as f64 * ts))
                } else {
                    String::new()
                },
                if s.status == Status::Applied {
                    ", proposal applied"
                } else {
                    "; set mode = 0 to apply"
                }
            )?;
            for j in 0..m {
                fn row(v: &[f64], j: usize, m: usize, d: usize) -> Nums<'_> {
                    Nums(&v[j * m..(j + 1) * m], d)
                }
                write!(
                    out,
                    "  channel {}: order {}, alpha_measured {}, alpha {}, noise {}, window {} s (advice {} s), r_max {}, margin x{}, Kp {}, Ki {}, Kd {}, u noise {}, deviation {} (predicted {}), dead time {} s (sd {}, lag {} s)",
                    j + 1,
                    p.order[j],
                    row(&p.alpha_measured, j, m, ESTIMATE_DIGITS),
                    row(&p.alpha, j, m, 0),
                    sig(p.noise[j]),
                    exact(p.window[j]),
                    exact(p.window_advice[j]),
                    sig(p.r_max[j]),
                    sig(p.margin[j]),
                    exact(p.kp[j]),
                    exact(p.ki[j]),
                    exact(p.kd[j]),
                    sig(p.u_noise[j]),
                    sig(s.deviation[j]),
                    sig(s.plan.deviation[j]),
                    sig(p.dead_time[j]),
                    sig(p.dead_time_sd[j]),
                    sig(p.lag[j])
                )?;
                if p.time_constant[j] > p.time_constant_asked[j] {
                    write!(
                        out,
                        ", tau {} s -> {} s (x{}, slowed down until the loop is shown stable and well damped on the identified model)",
                        exact(p.time_constant_asked[j]),
                        exact(p.time_constant[j]),
                        sig(p.time_constant[j] / p.time_constant_asked[j])
                    )?;
                } else {
                    write!(out, ", tau {} s", exact(p.time_constant[j]))?;
                }
                writeln!(out)?;
            }
            Ok(())
        }
    }
}
