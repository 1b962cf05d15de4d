//! Before a proposal is applied or written: its closed loop simulated on the identified model.
//!
//! The model is what the experiment measured: y_j^(n_j) = Σ_i α_measured[j][i]·u_i(t − θ_j),
//! with what followed the jump of y^(n) after the onset (an order-1 lag behind y', an order-2
//! damping of y'), each input held over a sample, with the controller itself (estimators, F loop,
//! gains) as configured by the proposal, without input limits (the loop's own stability, not
//! its saturation). From rest, every reference steps by 1 at once, then every channel takes a
//! load step (a jump of F). Two runs:
//!
//! * nominal (the measured α and θ): the error must settle below [`SETTLED`] of the step within
//!   each phase, and the overshoot stay within the ideal placed loop's own plus
//!   [`EXTRA_OVERSHOOT`] (the ideal: 13.5 % for n = 1, 20.6 % for n = 2; the iPID's law puts the
//!   step through K_P's zero);
//! * with margin (α ×[`ROBUST_GAIN`], θ plus twice its uncertainty): the error must still decay.
//!
//! Each run is a few thousand controller samples, once per experiment.

use crate::controller::config::{Mode, ReferenceSource};
use crate::controller::{Controller, Reference, Sample, Validated};
use alloc::format;
use alloc::string::String;
use alloc::vec;
use alloc::vec::Vec;

/// Longest phase of a simulated run (samples).
pub const MAX_SAMPLES: usize = 100_000;
/// Largest |e| allowed over the last fifth of each phase, as a fraction of the step (nominal).
pub const SETTLED: f64 = 0.05;
/// Overshoot allowed beyond the ideal placed loop's.
pub const EXTRA_OVERSHOOT: f64 = 0.25;
/// The true gain the loop must also survive, as a factor on the measured one (or 0.8 of the
/// F-loop margin the tuner was asked for, `tune_margin`, when that is smaller).
pub const ROBUST_GAIN: f64 = 1.5;

/// The identified model of the plant.
#[derive(Clone, Debug)]
pub struct Model {
    /// α_measured, row-major m×m (each row × the gain its lag or damping hid).
    pub alpha: Vec<f64>,
    /// n_j.
    pub order: Vec<usize>,
    /// θ_j (samples).
    pub dead: Vec<usize>,
    /// T_j after it (samples; 0: none): order 1, y' lags behind; order 2, y'' = α u − y'/T.
    pub lag: Vec<f64>,
}

impl Model {
    /// The model a proposal identified, at period `ts`: α_measured, the orders, the measured
    /// dead times rounded to samples; and the dead times with their uncertainty (θ + 2σ,
    /// rounded up) the check with margin takes.
    pub fn of(p: &super::Proposal, ts: f64) -> (Self, Vec<usize>) {
        let m = p.order.len();
        let model = Model {
            alpha: (0..m * m)
                .map(|c| p.alpha_measured[c] * p.lag_gain[c / m])
                .collect(),
            order: p.order.clone(),
            dead: (0..m)
                .map(|j| libm::round(p.dead_time[j] / ts) as usize)
                .collect(),
            lag: p.lag.iter().map(|l| l / ts).collect(),
        };
        let high = (0..m)
            .map(|j| crate::controller::stability::dead_samples(p.dead_time_high(j), ts))
            .collect();
        (model, high)
    }
}

/// What one simulated channel did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Channel {
    /// Largest excursion of y beyond the reference after its step, over the step.
    pub overshoot: f64,
    /// Largest |e| over the last fifth of the reference phase, over the step.
    pub settled_ref: f64,
    /// Largest |e| of the load phase, over the step.
    pub load_peak: f64,
    /// Largest |e| over the last fifth of the load phase, over the step.
    pub settled_load: f64,
    /// Whether everything stayed finite.
    pub finite: bool,
}

/// The ideal placed loop's overshoot for order n (its error e^{−t/τ}(1 − t/τ), n = 1, and
/// e^{−t/τ}(1 − 2t/τ + t²/2τ²), n = 2, at their minima).
fn ideal_overshoot(n: usize) -> f64 {
    if n == 1 {
        libm::exp(-2.0)
    } else {
        let t = 3.0 - libm::sqrt(3.0);
        -libm::exp(-t) * (1.0 - 2.0 * t + 0.5 * t * t)
    }
}

/// Simulate `cfg` (a tuned configuration) on `model`, its gains ×`gain` and its dead times
/// `dead` (samples); `tau` is each channel's placed time constant (s), for the horizon.
pub fn simulate(
    cfg: &Validated,
    model: &Model,
    gain: f64,
    dead: &[usize],
    tau: &[f64],
) -> Result<Vec<Channel>, String> {
    // The loop alone, from rest: an external reference, automatic, no limits; none of these
    // can make a valid configuration invalid.
    let cfg = cfg.changed(|cfg| {
        cfg.reference = ReferenceSource::External;
        cfg.mode = Mode::Automatic;
        for i in &mut cfg.input {
            i.u_min = f64::NEG_INFINITY;
            i.u_max = f64::INFINITY;
            i.rate_max = f64::INFINITY;
            i.u0 = 0.0;
        }
    });
    let mut ctrl = Controller::from_validated(&cfg).map_err(|e| format!("{e}"))?;
    let m = cfg.m();
    let ts = cfg.design_period();
    let dmax = dead.iter().copied().max().unwrap_or(0);
    let window = cfg
        .channel
        .iter()
        .map(|c| c.estimator.window)
        .fold(0.0, f64::max);
    let tau_max = tau.iter().copied().fold(0.0, f64::max);
    let theta = dmax as f64 * ts;
    let phase =
        libm::ceil((10.0 * tau_max + 10.0 * theta + 6.0 * window) / ts).clamp(50.0, 1e5) as usize;
    let warm = libm::ceil(3.0 * window / ts) as usize + dmax + 10;
    // u history (newest last) long enough for the largest dead time.
    let mut hist = vec![vec![0.0; m]; dmax + 1];
    let (mut y, mut dy) = (vec![0.0; m], vec![0.0; m]);
    let (zero, mut yref) = (vec![0.0; m], vec![0.0; m]);
    let mut out = vec![
        Channel {
            finite: true,
            ..Channel::default()
        };
        m
    ];
    let total = warm + 2 * phase;
    for k in 0..total {
        if k == warm {
            yref.iter_mut().for_each(|v| *v = 1.0);
        }
        let s = Sample {
            t: k as f64 * ts,
            y: &y,
            reference: Reference::External {
                y: &yref,
                dy: &zero,
                ddy: &zero,
            },
            u_applied: None,
        };
        ctrl.step(&s).map_err(|e| format!("{e}"))?;
        hist.rotate_left(1);
        hist[dmax].copy_from_slice(ctrl.u());
        for j in 0..m {
            let e = yref[j] - y[j];
            let c = &mut out[j];
            if !(e.is_finite() && ctrl.u().iter().all(|u| u.is_finite())) {
                c.finite = false;
                continue;
            }
            if k >= warm && k < warm + phase {
                c.overshoot = c.overshoot.max(-e);
                if k >= warm + phase * 4 / 5 {
                    c.settled_ref = c.settled_ref.max(e.abs());
                }
            } else if k >= warm + phase {
                c.load_peak = c.load_peak.max(e.abs());
                if k >= warm + phase + phase * 4 / 5 {
                    c.settled_load = c.settled_load.max(e.abs());
                }
            }
            // y_j^(n) = Σ α_ji u_i(t − θ_j) + F_j, held over the sample.
            let u = &hist[dmax - dead[j]];
            let mut v: f64 = (0..m).map(|i| gain * model.alpha[j * m + i] * u[i]).sum();
            if k >= warm + phase {
                // A load of the size that moves y by about 1 in τ_j undelayed.
                v += 1.0 / libm::pow(tau[j].max(ts), model.order[j] as f64);
            }
            if model.order[j] == 1 {
                // y' lags v by the identified lag (dy holds y' here).
                if model.lag[j] > 0.0 {
                    dy[j] += (v - dy[j]) * (1.0 - libm::exp(-1.0 / model.lag[j]));
                    v = dy[j];
                }
                y[j] += ts * v;
            } else {
                if model.lag[j] > 0.0 {
                    v -= dy[j] / (model.lag[j] * ts);
                }
                y[j] += ts * dy[j] + 0.5 * ts * ts * v;
                dy[j] += ts * v;
            }
        }
    }
    Ok(out)
}

/// Whether the proposal in `cfg` is stable and well damped on `model` with margin: Ok, or the
/// first channel that is not and why. `high` is each channel's dead time with its uncertainty
/// (samples, θ + 2σ rounded up).
pub fn verify(
    cfg: &Validated,
    model: &Model,
    high: &[usize],
    tau: &[f64],
) -> Result<(), (usize, String)> {
    let nominal = simulate(cfg, model, 1.0, &model.dead, tau).map_err(|e| (0, e))?;
    for (j, c) in nominal.iter().enumerate() {
        let limit = ideal_overshoot(model.order[j]) + EXTRA_OVERSHOOT;
        let why = if !c.finite {
            Some(String::from("it diverged"))
        } else if c.settled_ref > SETTLED || c.settled_load > SETTLED.max(0.1 * c.load_peak) {
            Some(format!(
                "the error had not settled: {:.3} after the step, {:.3} after the load, of the step",
                c.settled_ref, c.settled_load
            ))
        } else if c.overshoot > limit {
            Some(format!(
                "an overshoot of {:.0} % (at most {:.0} %)",
                100.0 * c.overshoot,
                100.0 * limit
            ))
        } else {
            None
        };
        if let Some(why) = why {
            return Err((j, why));
        }
    }
    let gain = ROBUST_GAIN.min(0.8 * cfg.tuner_margin());
    let robust = simulate(cfg, model, gain, high, tau).map_err(|e| (0, e))?;
    for (j, c) in robust.iter().enumerate() {
        if !c.finite || c.settled_ref > 2.0 * SETTLED || c.settled_load > 0.5 * c.load_peak {
            return Err((
                j,
                format!(
                    "with the true gain x{gain} and a dead time of {} samples it {}",
                    high[j],
                    if c.finite {
                        "did not settle"
                    } else {
                        "diverged"
                    }
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_ideal_overshoots_are_the_placed_loops() {
        assert!((super::ideal_overshoot(1) - 0.1353).abs() < 1e-4);
        assert!((super::ideal_overshoot(2) - 0.2060).abs() < 1e-3);
    }
}
