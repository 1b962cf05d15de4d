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
//! the phase crossings (Im L = 0, Re L < 0). The crossings are bracketed on a grid of at least
//! 8 points per tap over (0, π], evaluated by one FFT per polynomial (O(L log L)); the brackets
//! that can hold the smallest margin are then refined on the exact polynomials. Design cost is
//! therefore O(L log L) in the taps L, where a direct sweep costs O(L²).

use super::config::FForm;
use crate::estimator::special::factorial;
use crate::estimator::{Estimator, EstimatorSpec, Rule};
use alloc::vec;
use alloc::vec::Vec;

/// Response c_i (i = 0..=L) of the n-th derivative taps to a unit pulse of u over one sample,
/// seen through y^(n) = u (i.e. y = the n-fold integral of the pulse).
///
/// Sampled, the n-fold integral of a pulse of one period is y_s = Tsⁿ/n!·(sⁿ - (s-1)ⁿ) (s >= 1),
/// whose z-transform is Tsⁿ/n!·z⁻¹Eₙ(z⁻¹)/(1 - z⁻¹)ⁿ with Eₙ the Eulerian polynomial. So
/// c = taps ∗ Eₙ followed by n running sums: O(n·L), where the direct convolution is O(L²).
pub fn pulse_response(taps: &[f64], n: usize, ts: f64) -> Vec<f64> {
    let len = taps.len();
    if n == 0 {
        // y is the pulse itself.
        let mut c = taps.to_vec();
        c.push(0.0);
        return c;
    }
    // Eulerian numbers A(n, k), k = 0..n-1: A(m, k) = (k+1) A(m-1, k) + (m-k) A(m-1, k-1).
    let mut euler = vec![1.0];
    for m in 2..=n {
        let prev = euler.clone();
        euler = (0..m)
            .map(|k| {
                let keep = prev.get(k).map_or(0.0, |a| (k + 1) as f64 * a);
                let up = k.checked_sub(1).map_or(0.0, |j| (m - k) as f64 * prev[j]);
                keep + up
            })
            .collect();
    }
    let scale = libm::pow(ts, n as f64) / factorial(n);
    let mut c: Vec<f64> = (0..=len)
        .map(|i| {
            euler
                .iter()
                .enumerate()
                .filter_map(|(k, e)| i.checked_sub(k).and_then(|l| taps.get(l)).map(|d| e * d))
                .sum()
        })
        .collect();
    for _ in 0..n {
        let mut acc = 0.0;
        for v in c.iter_mut() {
            acc += *v;
            *v = acc;
        }
    }
    c.iter_mut().for_each(|v| *v *= scale);
    c
}

#[derive(Clone, Copy, Debug, PartialEq)]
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

/// Σ_i w_i z^{-i} at z = e^{jπk/p}, k = 0..=p (p a power of two): the DFT of size 2p of the
/// real w (folded modulo 2p when longer), computed as one complex radix-2 FFT of size p on the
/// even/odd pairs of w, then split. O(p log p) where p direct evaluations cost O(p·L).
///
/// Written here rather than taken from a crate: rustfft (and realfft on it) needs `std`, and
/// this crate's numerics build without it; the no_std FFT crates stop at small fixed sizes.
fn spectrum(w: &[f64], p: usize) -> Vec<C64> {
    let n = 2 * p;
    let mut x = vec![C64(0.0, 0.0); p];
    for (i, &v) in w.iter().enumerate() {
        let slot = &mut x[(i % n) / 2];
        if i % 2 == 0 {
            slot.0 += v;
        } else {
            slot.1 += v;
        }
    }
    // e^{-jπk/p}, k = 0..=p, each from its own sine/cosine (no accumulated rounding); the FFT
    // of size p uses every second one.
    let step = -core::f64::consts::PI / p as f64;
    let tw: Vec<C64> = (0..=p)
        .map(|k| C64(libm::cos(step * k as f64), libm::sin(step * k as f64)))
        .collect();
    // Bit-reversal permutation, then log2(p) butterfly passes (decimation in time).
    let bits = p.trailing_zeros();
    if bits > 0 {
        for i in 0..p {
            let j = i.reverse_bits() >> (usize::BITS - bits);
            if i < j {
                x.swap(i, j);
            }
        }
    }
    let mut half = 1;
    while half < p {
        let stride = 2 * (p / (2 * half));
        for block in x.chunks_exact_mut(2 * half) {
            let (lo, hi) = block.split_at_mut(half);
            for (k, (a, b)) in lo.iter_mut().zip(hi.iter_mut()).enumerate() {
                let t = b.mul(tw[k * stride]);
                *b = C64(a.0 - t.0, a.1 - t.1);
                *a = C64(a.0 + t.0, a.1 + t.1);
            }
        }
        half *= 2;
    }
    // Z = FFT(even + j·odd): E_k = (Z_k + conj Z_{p-k})/2, O_k = (Z_k - conj Z_{p-k})/(2j),
    // W_k = E_k + e^{-jπk/p} O_k.
    (0..=p)
        .map(|k| {
            let (z, zc) = (x[k % p], x[(p - k) % p]);
            let e = C64(0.5 * (z.0 + zc.0), 0.5 * (z.1 - zc.1));
            let o = C64(0.5 * (z.1 + zc.1), -0.5 * (z.0 - zc.0));
            let t = tw[k].mul(o);
            C64(e.0 + t.0, e.1 + t.1)
        })
        .collect()
}

/// L(e^{jω}) from C and A at that frequency.
fn combine(form: FForm, cz: C64, az: C64, omega: f64) -> C64 {
    let (cos, sin) = (libm::cos(omega), libm::sin(omega));
    match form {
        FForm::Derivative => cz.div(C64(cos - 1.0, sin)),
        FForm::Integral => {
            let zinv = C64(cos, -sin);
            let num = zinv.mul(cz);
            let za = zinv.mul(az);
            num.div(C64(1.0 - za.0, -za.1))
        }
    }
}

/// Whether a loop-gain value lies on the real axis to within the grid's rounding: symmetric
/// kernels put phase crossings exactly on grid frequencies, where the sign of Im L is noise.
fn on_real_axis(l: C64) -> bool {
    l.1.abs() <= 1e-9 * l.0.abs()
}

/// L(e^{jω}) evaluated directly on the polynomials (O(L)).
fn loop_gain(form: FForm, c: &[f64], a: &[f64], omega: f64) -> C64 {
    let az = match form {
        FForm::Derivative => C64(0.0, 0.0),
        FForm::Integral => poly(a, omega),
    };
    combine(form, poly(c, omega), az, omega)
}

/// Number of grid intervals over (0, π] for a pulse response of `len` taps: at least 8 per tap
/// (a real trigonometric polynomial of degree L has at most L sign changes of Im L in between),
/// a power of two for the FFT, and never below 512.
fn grid_points(len: usize) -> usize {
    (8 * len).max(512).next_power_of_two()
}

/// (ω, Im L(e^{jω})).
type Point = (f64, f64);

/// Largest ratio α_true/α the discrete F loop tolerates (infinite if no phase crossing).
///
/// Every sign change of Im L on the grid brackets a crossing; its Re L is estimated from the
/// grid (the most negative of the bracket's ends and of their interpolation). Brackets are
/// refined most promising first, each on the exact polynomials, and the rest are skipped once a
/// bracket's estimated |Re L| is below half the largest refined one: over a grid cell of an
/// eighth of a tap's period the loop gain changes by far less than a factor of two (the tests
/// check the result against refining every bracket). The side lobes of a kernel give O(L)
/// brackets; only the few near the largest |Re L| are refined, each in O(L).
pub fn max_gain_ratio(form: FForm, c: &[f64], a: &[f64]) -> f64 {
    let points = grid_points(c.len().max(a.len()));
    let pi = core::f64::consts::PI;
    let im = |w: f64| loop_gain(form, c, a, w).1;
    // -1/Re L at ω where Re L < 0, else no bound.
    let ratio_at = |w: f64| {
        let l = loop_gain(form, c, a, w);
        if l.0 < 0.0 {
            -1.0 / l.0
        } else {
            f64::INFINITY
        }
    };
    let mut best = ratio_at(pi); // Im L(-1) = 0 for real taps
    let cs = spectrum(c, points);
    let as_ = match form {
        FForm::Derivative => Vec::new(),
        FForm::Integral => spectrum(a, points),
    };
    let grid = |k: usize| {
        let w = pi * k as f64 / points as f64;
        let az = as_.get(k).copied().unwrap_or(C64(0.0, 0.0));
        (w, combine(form, cs[k], az, w))
    };
    // The sweep starts just right of ω = 0, where L has a pole in the derivative form.
    let w0 = pi * 1e-6;
    let mut prev = (w0, loop_gain(form, c, a, w0));
    // (estimated Re L at the crossing, bracket ends); a grid point on the real axis is a
    // bracket of its own (a, a).
    let mut brackets: Vec<(f64, Point, Point)> = Vec::new();
    for k in 1..=points {
        let cur = grid(k);
        let (fa, fb) = (prev.1 .1, cur.1 .1);
        if on_real_axis(prev.1) {
            brackets.push((prev.1 .0, (prev.0, 0.0), (prev.0, 0.0)));
        } else if (fa < 0.0) != (fb < 0.0) {
            let t = fa / (fa - fb);
            let interp = prev.1 .0 + t * (cur.1 .0 - prev.1 .0);
            let estimate = interp.min(prev.1 .0).min(cur.1 .0);
            brackets.push((estimate, (prev.0, fa), (cur.0, fb)));
        }
        prev = cur;
    }
    brackets.retain(|b| b.0 < 0.0);
    brackets.sort_by(|x, y| x.0.total_cmp(&y.0));
    for (estimate, a_end, b_end) in brackets {
        // |Re L| at the best crossing so far is 1/best.
        if best.is_finite() && -estimate * best < 0.5 {
            break;
        }
        let at = if a_end.0 == b_end.0 {
            a_end.0
        } else {
            // The bracket's ends keep the grid's values of Im L (their signs made the
            // bracket); every point inside is evaluated exactly.
            crossing(&im, a_end, b_end)
        };
        best = best.min(ratio_at(at));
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

/// The pulse response `c` of a plant whose input reaches it `dead` samples late: a dead time
/// of d samples multiplies the F loop's L(z) by z⁻ᵈ, in both forms, because only D (what the
/// estimator sees of the plant) carries it; so it is `c` behind d zeros, and the same sweep
/// gives the margin with the delay as extra loop lag.
pub fn delayed(c: &[f64], dead: usize) -> Vec<f64> {
    let mut out = vec![0.0; dead];
    out.extend_from_slice(c);
    out
}

/// Samples of a dead time `theta` (s) at period `ts`, rounded up (the margin of the next whole
/// sample of delay is the smaller one); 0 for no or a non-finite dead time.
pub fn dead_samples(theta: f64, ts: f64) -> usize {
    if theta.is_finite() && theta > 0.0 && ts > 0.0 {
        libm::ceil(theta / ts - 1e-9).min(1e6) as usize
    } else {
        0
    }
}

/// r_max for one channel: derivative order n, its estimator spec, design period ts, and the
/// plant's dead time in samples (0: none).
pub fn channel_margin(form: FForm, spec: &EstimatorSpec, ts: f64, dead: usize) -> Option<f64> {
    let est = Estimator::new(spec, ts).ok()?;
    let n = spec.max_order;
    let c = delayed(&pulse_response(est.taps(n).taps(), n, ts), dead);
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
            let dead = dead_samples(c.dead_time.unwrap_or(0.0), ts);
            let r_max = spec
                .and_then(|s| channel_margin(cfg.f_form, &s, ts, dead))
                .unwrap_or(f64::NAN);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::{Correction, KernelSpec, Theta, Window};

    /// The direct O(L²) pulse response the O(n·L) one replaces.
    fn pulse_response_direct(taps: &[f64], n: usize, ts: f64) -> Vec<f64> {
        let y = |s: i64| {
            if s <= 0 {
                0.0
            } else {
                let t = s as f64 * ts;
                let tail = if s > 1 {
                    libm::pow(t - ts, n as f64)
                } else {
                    0.0
                };
                (libm::pow(t, n as f64) - tail) / factorial(n)
            }
        };
        (0..=taps.len())
            .map(|i| {
                taps.iter()
                    .enumerate()
                    .map(|(l, d)| d * y(i as i64 + 1 - l as i64))
                    .sum()
            })
            .collect()
    }

    /// The exhaustive sweep the FFT grid and the bracket pruning replace: every grid point
    /// evaluated directly, every bracket refined.
    fn max_gain_ratio_direct(form: FForm, c: &[f64], a: &[f64]) -> f64 {
        let points = grid_points(c.len().max(a.len()));
        let im = |w: f64| loop_gain(form, c, a, w).1;
        let mut best = f64::INFINITY;
        let mut consider = |w: f64| {
            let l = loop_gain(form, c, a, w);
            if l.0 < 0.0 {
                best = best.min(-1.0 / l.0);
            }
        };
        let pi = core::f64::consts::PI;
        consider(pi);
        let mut prev_w = pi * 1e-6;
        let mut prev = loop_gain(form, c, a, prev_w);
        for k in 1..=points {
            let w = pi * k as f64 / points as f64;
            let cur = loop_gain(form, c, a, w);
            if on_real_axis(prev) {
                consider(prev_w);
            } else if (prev.1 < 0.0) != (cur.1 < 0.0) {
                consider(crossing(&im, (prev_w, prev.1), (w, cur.1)));
            }
            prev_w = w;
            prev = cur;
        }
        best
    }

    fn spec(
        kappa: f64,
        mu: f64,
        n_trunc: usize,
        theta: Theta,
        rule: Rule,
        n: usize,
        window: f64,
    ) -> EstimatorSpec {
        EstimatorSpec {
            kernel: KernelSpec {
                kappa,
                mu,
                n_trunc,
                theta,
                window: Window::Length(window),
            },
            max_order: n,
            rule,
            correction: Correction::Moments,
            evaluation: Default::default(),
        }
    }

    /// Kernels of every kind, windows of 8 to 600 taps, both model orders.
    fn specs() -> Vec<EstimatorSpec> {
        let mut v = Vec::new();
        for &taps in &[8usize, 10, 13, 31, 64, 150, 600] {
            let w = taps as f64 * 0.01;
            for n in 1..=2 {
                v.push(EstimatorSpec::paper(n, w));
                v.push(spec(2.0, 2.0, 1, Theta::DelayFree, Rule::MidPoint, n, w));
                v.push(spec(2.5, 3.0, 2, Theta::MinimalDelay, Rule::Analytic, n, w));
                v.push(spec(
                    3.0,
                    1.5,
                    3,
                    Theta::Given(0.4),
                    Rule::Trapezoidal,
                    n,
                    w,
                ));
                v.push(spec(4.0, 4.0, 0, Theta::MinimalDelay, Rule::Simpson, n, w));
            }
        }
        v
    }

    #[test]
    fn pulse_response_equals_the_direct_convolution() {
        let taps: Vec<f64> = (0..57)
            .map(|i| libm::sin(i as f64 * 0.7) + 0.1 * i as f64)
            .collect();
        for n in 0..=4 {
            let (fast, direct) = (
                pulse_response(&taps, n, 0.01),
                pulse_response_direct(&taps, n, 0.01),
            );
            let scale = direct.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert_eq!(fast.len(), direct.len());
            for (i, (f, d)) in fast.iter().zip(&direct).enumerate() {
                assert!(
                    (f - d).abs() <= 1e-12 * scale,
                    "n = {n}, c[{i}]: {f} vs {d}"
                );
            }
        }
    }

    #[test]
    fn fft_grid_equals_direct_evaluation() {
        // Shorter and longer than the FFT (the latter folded), odd lengths.
        for len in [1usize, 7, 100, 3000] {
            let w: Vec<f64> = (0..len)
                .map(|i| libm::cos(i as f64 * 0.37) / (1.0 + i as f64))
                .collect();
            let p = 1024;
            let s = spectrum(&w, p);
            let l1: f64 = w.iter().map(|v| v.abs()).sum();
            for k in (0..=p).step_by(37).chain([p]) {
                let d = poly(&w, core::f64::consts::PI * k as f64 / p as f64);
                assert!(
                    (s[k].0 - d.0).abs() <= 1e-12 * l1 && (s[k].1 - d.1).abs() <= 1e-12 * l1,
                    "len {len}, k {k}: {:?} vs {d:?}",
                    s[k]
                );
            }
        }
    }

    #[test]
    fn margin_equals_the_exhaustive_sweep() {
        let ts = 0.01;
        let mut compared = 0;
        for s in specs() {
            let (Ok(est), Ok(sm)) = (
                Estimator::new(&s, ts),
                Estimator::new(
                    &EstimatorSpec {
                        max_order: 0,
                        rule: Rule::Analytic,
                        ..s
                    },
                    ts,
                ),
            ) else {
                continue;
            };
            let c = pulse_response(est.taps(s.max_order).taps(), s.max_order, ts);
            let a = sm.taps(0).taps();
            for form in [FForm::Derivative, FForm::Integral] {
                let (fast, direct) = (
                    max_gain_ratio(form, &c, a),
                    max_gain_ratio_direct(form, &c, a),
                );
                assert!(
                    fast == direct || (fast - direct).abs() <= 1e-12 * direct.abs(),
                    "{s:?} {form:?}: {fast} vs exhaustive {direct}"
                );
                compared += 1;
            }
        }
        assert!(compared >= 100, "only {compared} kernels compared");
    }
}
