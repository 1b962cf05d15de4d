//! Stability guard of the F loop (NOTES §2).
//!
//! With the outer terms frozen, the F estimate closes a loop around u alone. For a plant whose
//! true control gain is α_true (y^(n) = F + α_true u, u held over each sample), the estimator's
//! n-th derivative output is D_k = F + α_true Σ_i c_i u_{k-1-i}, where c_i is the response of the
//! derivative taps to a unit input pulse integrated n times. With r = α_true/α:
//!
//! * derivative form, F = D - α u_{k-1}:   1 + r·C(z)/(z - 1) = 0;
//! * integral form,   F = D - α Σ a_i u_{k-1-i} (a: order-0 taps on the held u):
//!   1 + r·z⁻¹C(z)/(1 - z⁻¹A(z)) = 0.
//!
//! The largest tolerated r is the gain margin of the loop L(z): the smallest -1/Re L(e^{jω}) over
//! the phase crossings (Im L = 0, Re L < 0), found by a fine frequency sweep and bisection.

use super::config::FForm;
use crate::estimator::special::factorial;
use crate::estimator::{Estimator, EstimatorSpec, Rule};
use alloc::vec::Vec;

/// Response c_i of the n-th derivative taps to a unit pulse of u over one sample, seen through
/// y^(n) = u (i.e. y = the n-fold integral of the pulse).
pub fn pulse_response(taps: &[f64], n: usize, ts: f64) -> Vec<f64> {
    let y = |t: f64| {
        if t <= 0.0 {
            0.0
        } else {
            let tail = if t > ts {
                libm::pow(t - ts, n as f64)
            } else {
                0.0
            };
            (libm::pow(t, n as f64) - tail) / factorial(n)
        }
    };
    // y at the sample offsets i + 1 - l ∈ [1 - L, L + 1], each computed once (O(L) powers, not
    // O(L²)); values[s + L - 1] = y(s ts).
    let len = taps.len();
    let values: Vec<f64> = (0..2 * len + 1)
        .map(|k| y((k as f64 - (len as f64 - 1.0)) * ts))
        .collect();
    (0..len + 1)
        .map(|i| {
            taps.iter()
                .enumerate()
                .map(|(l, d)| d * values[i + len - l])
                .sum()
        })
        .collect()
}

#[derive(Clone, Copy)]
struct C64(f64, f64);
impl C64 {
    fn mul(self, o: C64) -> C64 {
        C64(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
    }
    fn div(self, o: C64) -> C64 {
        let d = o.0 * o.0 + o.1 * o.1;
        C64(
            (self.0 * o.0 + self.1 * o.1) / d,
            (self.1 * o.0 - self.0 * o.1) / d,
        )
    }
}

/// Σ_i w_i z^{-i} at z = e^{jω} (one sine/cosine pair per frequency): Horner in z^{-4} on the
/// four residue classes of i, which are independent chains (a single Horner chain waits on one
/// complex multiply-add per tap), then combined by Horner in z^{-1}.
fn poly(w: &[f64], omega: f64) -> C64 {
    let zinv = C64(libm::cos(omega), -libm::sin(omega));
    let z2 = zinv.mul(zinv);
    let z4 = z2.mul(z2);
    let mut lanes = [C64(0.0, 0.0); 4];
    let whole = w.len() / 4 * 4;
    for (l, &v) in lanes.iter_mut().zip(&w[whole..]) {
        *l = C64(v, 0.0);
    }
    for q in w[..whole].chunks_exact(4).rev() {
        for (l, v) in lanes.iter_mut().zip(q) {
            let m = l.mul(z4);
            *l = C64(m.0 + v, m.1);
        }
    }
    lanes.iter().rev().fold(C64(0.0, 0.0), |acc, l| {
        let m = acc.mul(zinv);
        C64(m.0 + l.0, m.1 + l.1)
    })
}

fn loop_gain(form: FForm, c: &[f64], a: &[f64], omega: f64) -> C64 {
    let z = C64(libm::cos(omega), libm::sin(omega));
    let zinv = C64(libm::cos(omega), -libm::sin(omega));
    let cz = poly(c, omega);
    match form {
        FForm::Derivative => cz.div(C64(z.0 - 1.0, z.1)),
        FForm::Integral => {
            let num = zinv.mul(cz);
            let za = zinv.mul(poly(a, omega));
            num.div(C64(1.0 - za.0, -za.1))
        }
    }
}

/// Largest ratio α_true/α the discrete F loop tolerates (infinite if no phase crossing).
pub fn max_gain_ratio(form: FForm, c: &[f64], a: &[f64]) -> f64 {
    let points = (8 * c.len()).clamp(4096, 65536);
    let im = |w: f64| loop_gain(form, c, a, w).1;
    let mut best = f64::INFINITY;
    let mut consider = |w: f64| {
        let l = loop_gain(form, c, a, w);
        if l.0 < 0.0 {
            best = best.min(-1.0 / l.0);
        }
    };
    let pi = core::f64::consts::PI;
    let mut prev_w = pi * 1e-6;
    let mut prev = im(prev_w);
    for k in 1..=points {
        let w = pi * k as f64 / points as f64;
        let cur = im(w);
        if k == points {
            consider(pi); // Im L(-1) = 0 for real taps
        }
        if prev == 0.0 {
            consider(prev_w);
        } else if (prev < 0.0) != (cur < 0.0) {
            consider(crossing(&im, (prev_w, prev), (w, cur)));
        }
        prev_w = w;
        prev = cur;
    }
    best
}

/// The ω in (a, b) where `im` changes sign, given its values at both ends (of opposite signs):
/// regula falsi with the Illinois modification (the value kept at an end is halved when that end
/// is kept twice in a row), so that both ends close in and each crossing takes a handful of
/// evaluations instead of the ~40 of a bisection down to adjacent floats.
fn crossing(
    im: &impl Fn(f64) -> f64,
    (mut a, mut fa): (f64, f64),
    (mut b, mut fb): (f64, f64),
) -> f64 {
    let mut kept = 0i8; // +1: a was kept by the last step, -1: b was
    for _ in 0..100 {
        if b - a <= 4.0 * f64::EPSILON * b.abs() {
            break;
        }
        let mut x = (a * fb - b * fa) / (fb - fa);
        if !(x > a && x < b) {
            x = 0.5 * (a + b);
        }
        let fx = im(x);
        if fx == 0.0 {
            return x;
        }
        if (fx < 0.0) == (fa < 0.0) {
            a = x;
            fa = fx;
            if kept < 0 {
                fb *= 0.5;
            }
            kept = -1;
        } else {
            b = x;
            fb = fx;
            if kept > 0 {
                fa *= 0.5;
            }
            kept = 1;
        }
    }
    0.5 * (a + b)
}

/// r_max for one channel: derivative order n, its estimator spec, design period ts.
pub fn channel_margin(form: FForm, spec: &EstimatorSpec, ts: f64) -> Option<f64> {
    let est = Estimator::new(spec, ts).ok()?;
    let n = spec.max_order;
    let c = pulse_response(est.taps(n).taps(), n, ts);
    let smoother = Estimator::new(
        &EstimatorSpec {
            max_order: 0,
            rule: Rule::Analytic,
            ..*spec
        },
        ts,
    )
    .ok()?;
    Some(max_gain_ratio(form, &c, smoother.taps(0).taps()))
}

/// The stability guard's verdict for one channel.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelMargin {
    /// Largest α_true/α_jj the F loop tolerates.
    pub r_max: f64,
    /// r_max·|α_jj|: the largest true control gain of this channel that stays stable.
    pub max_plant_gain: f64,
    /// expected_plant_gain/α_jj, when the configuration gives the expected gain.
    pub expected_ratio: Option<f64>,
    /// r_max / expected ratio (gain margin as a factor), when known.
    pub margin: Option<f64>,
    /// A warning when the margin is below the configured `margin_warning`.
    pub warning: Option<alloc::string::String>,
}

/// Stability verdicts for every channel of a validated configuration.
pub fn report(cfg: &super::ControllerConfig) -> Vec<ChannelMargin> {
    let ts = cfg.design_period();
    cfg.channel
        .iter()
        .enumerate()
        .map(|(j, c)| {
            let spec = c.estimator.spec(c.order).ok();
            let r_max = spec.and_then(|s| channel_margin(cfg.f_form, &s, ts)).unwrap_or(f64::NAN);
            let a = cfg.alpha[j][j].abs();
            let expected_ratio = c.expected_plant_gain.filter(|_| a > 0.0).map(|g| g.abs() / a);
            let margin = expected_ratio.map(|r| r_max / r);
            let warning = match margin {
                Some(mg) if mg.is_nan() || mg < cfg.margin_warning => Some(alloc::format!(
                    "channel {}: the F loop tolerates alpha_true/alpha < {:.3}, the expected ratio is {:.3} (margin x{:.2} < x{}): increase alpha[{},{}] or shorten the window",
                    j + 1,
                    r_max,
                    expected_ratio.unwrap_or(f64::NAN),
                    mg,
                    cfg.margin_warning,
                    j + 1,
                    j + 1
                )),
                None if r_max * a < 1e-12 => Some(alloc::format!("channel {}: the F loop has no stable gain range", j + 1)),
                _ => None,
            };
            ChannelMargin {
                r_max,
                max_plant_gain: r_max * a,
                expected_ratio,
                margin,
                warning,
            }
        })
        .collect()
}
