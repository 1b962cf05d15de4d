//! Discretisation of a kernel into FIR taps for a sampling period Ts.
//!
//! Tap `i` multiplies the sample of age `i·Ts` (tap 0: the newest sample), so the estimate is
//! `Σ_i taps[i] · y[k - i]`. The rules follow AlgDiff's definitions where AlgDiff is sound
//! (mid-point, trapezoidal, exact per-interval integration); Simpson is the composite rule on the
//! sampling grid itself (AlgDiff's "simpson rule" samples the kernel on `linspace(0, T, L)`,
//! which is not the grid the taps are applied on).

use super::kernel::Kernel;
use super::special::factorial;
use super::EstimatorError;
use alloc::format;
use alloc::vec::Vec;

/// Quadrature rule turning the kernel integral into a finite sum.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// Kernel sampled at the interval mid-points (i + ½)·Ts; L taps, delay reduced by Ts/2.
    MidPoint,
    /// Kernel sampled at i·Ts with halved end taps; L + 1 taps.
    Trapezoidal,
    /// Composite Simpson on the sampling grid (3/8 rule on the last three intervals when the
    /// number of intervals is odd); L + 1 taps.
    Simpson,
    /// Exact integral of the kernel over each sampling interval, the sample held over it;
    /// L taps, delay reduced by Ts/2.
    Analytic,
}

/// How the discrete taps are corrected for the discretisation error.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Correction {
    /// Raw quadrature taps.
    None,
    /// Scale the taps so that the estimate is exact on t^n/n! (AlgDiff's `corr=True`).
    DcGain,
    /// Smallest (least-squares) change of the taps that makes the discrete estimator exact on
    /// every polynomial up to the kernel's degree of exactness, at the discrete delay.
    Moments,
}

/// FIR taps of one derivative order, with the figures a user needs to judge them.
#[derive(Clone, Debug, PartialEq)]
pub struct Taps {
    /// taps[i] multiplies the sample of age i·Ts.
    taps: Vec<f64>,
    /// Derivative order n.
    order: usize,
    /// Sampling period Ts (s).
    ts: f64,
    /// Delay δ_d (s) of the discrete estimator.
    delay: f64,
    /// Degree of exactness γ claimed by the kernel.
    degree: usize,
    /// Cutoff frequency ω_c (rad/s) of the kernel.
    cutoff: f64,
}

/// Number of whole sampling intervals in a window, tolerant to T/Ts = 99.99999999999.
pub fn intervals(window: f64, ts: f64) -> usize {
    let r = window / ts;
    let n = libm::round(r);
    if (r - n).abs() <= 1e-9 * r.max(1.0) {
        n as usize
    } else {
        libm::floor(r) as usize
    }
}

/// Most taps a filter may have (beyond it the taps are refused before anything is computed).
pub const MAX_TAPS: usize = 1_000_000;

/// Number of taps the n-th derivative filter of `kernel` has at sampling period `ts` under
/// `rule`, or why it cannot be built. Costs O(1): nothing is computed but the settings' checks,
/// the same that [`Taps::new`] makes first.
pub fn tap_count(
    kernel: &Kernel,
    n: usize,
    ts: f64,
    rule: Rule,
    correction: Correction,
) -> Result<usize, EstimatorError> {
    if !(ts.is_finite() && ts > 0.0) {
        return Err(EstimatorError::new("Ts", ts, "a finite number > 0 s"));
    }
    let l0 = intervals(kernel.window(), ts);
    let degree = kernel.degree_of_exactness(n);
    let needed = match correction {
        Correction::Moments => degree + 1,
        _ => n + 1,
    };
    let len = match rule {
        Rule::MidPoint | Rule::Analytic => l0,
        Rule::Trapezoidal | Rule::Simpson => l0.saturating_add(1),
    };
    if len > MAX_TAPS {
        return Err(EstimatorError::new(
            "window",
            kernel.window(),
            &format!("short enough for at most {MAX_TAPS} taps (it makes {len} at Ts = {ts} s)"),
        ));
    }
    if len < needed || (rule == Rule::Simpson && l0 < 2) {
        return Err(EstimatorError::new(
            "window",
            kernel.window(),
            &format!(
                "long enough for {needed} taps (at least {} s at Ts = {ts} s with the {rule:?} rule)",
                {
                    // mid-point and analytic use one tap per interval, the others one per node
                    let intervals = match rule {
                        Rule::MidPoint | Rule::Analytic => needed,
                        Rule::Trapezoidal => needed.saturating_sub(1).max(1),
                        Rule::Simpson => needed.saturating_sub(1).max(2),
                    };
                    intervals as f64 * ts
                }
            ),
        ));
    }
    let samples_ends = matches!(rule, Rule::Trapezoidal | Rule::Simpson);
    let low = kernel.spec().kappa.min(kernel.spec().mu);
    if samples_ends && low < n as f64 {
        // The kernel is infinite at a window end; a rule that samples the ends is meaningless.
        return Err(EstimatorError::new(
            if kernel.spec().kappa < n as f64 { "kappa" } else { "mu" },
            low,
            &format!(">= {n} with the {rule:?} rule (the kernel is infinite at the window ends otherwise); use mid_point or analytic"),
        ));
    }
    Ok(len)
}

impl Taps {
    /// Discretise the n-th derivative of `kernel` for sampling period `ts`.
    pub fn new(
        kernel: &Kernel,
        n: usize,
        ts: f64,
        rule: Rule,
        correction: Correction,
    ) -> Result<Self, EstimatorError> {
        tap_count(kernel, n, ts, rule, correction)?;
        let l0 = intervals(kernel.window(), ts);
        let degree = kernel.degree_of_exactness(n);
        let delta = kernel.delay();
        let (mut taps, delay): (Vec<f64>, f64) = match rule {
            Rule::MidPoint => (
                (0..l0)
                    .map(|i| ts * kernel.eval((i as f64 + 0.5) * ts, n))
                    .collect(),
                delta - ts / 2.0,
            ),
            Rule::Trapezoidal => {
                let mut w: Vec<f64> = (0..=l0)
                    .map(|i| ts * kernel.eval(i as f64 * ts, n))
                    .collect();
                w[0] *= 0.5;
                w[l0] *= 0.5;
                (w, delta)
            }
            Rule::Simpson => {
                let weights = simpson_weights(l0);
                (
                    (0..=l0)
                        .map(|i| weights[i] * ts * kernel.eval(i as f64 * ts, n))
                        .collect(),
                    delta,
                )
            }
            Rule::Analytic => {
                let prim = |t: f64| {
                    if n == 0 {
                        kernel.integral(t)
                    } else {
                        kernel.eval(t, n - 1)
                    }
                };
                // The primitive at each sampling instant once (each is both ends' value).
                let at: Vec<f64> = (0..=l0).map(|i| prim(i as f64 * ts)).collect();
                (
                    at.windows(2).map(|p| p[1] - p[0]).collect(),
                    delta - ts / 2.0,
                )
            }
        };
        match correction {
            Correction::None => {}
            Correction::DcGain => {
                let g: f64 = taps
                    .iter()
                    .enumerate()
                    .map(|(i, w)| w * libm::pow(-(i as f64), n as f64))
                    .sum::<f64>()
                    * libm::pow(ts, n as f64)
                    / factorial(n);
                for w in taps.iter_mut() {
                    *w /= g;
                }
            }
            Correction::Moments => match_moments(&mut taps, n, degree, ts, delay),
        }
        Ok(Taps {
            taps,
            order: n,
            ts,
            delay,
            degree,
            cutoff: kernel.cutoff(),
        })
    }

    /// The taps; `taps()[i]` multiplies the sample of age i·Ts.
    pub fn taps(&self) -> &[f64] {
        &self.taps
    }
    /// Number of taps.
    pub fn len(&self) -> usize {
        self.taps.len()
    }
    /// Never true: a filter has at least one tap.
    pub fn is_empty(&self) -> bool {
        self.taps.is_empty()
    }
    /// Derivative order n.
    pub fn order(&self) -> usize {
        self.order
    }
    /// Sampling period Ts (s).
    pub fn ts(&self) -> f64 {
        self.ts
    }
    /// Delay δ_d (s): the estimate at time k·Ts is that of the n-th derivative at k·Ts - δ_d.
    pub fn delay(&self) -> f64 {
        self.delay
    }
    /// Degree of exactness γ: polynomials up to this degree are differentiated exactly
    /// (guaranteed on the taps themselves with [`Correction::Moments`]).
    pub fn degree_of_exactness(&self) -> usize {
        self.degree
    }
    /// Cutoff frequency ω_c (rad/s) of the kernel.
    pub fn cutoff(&self) -> f64 {
        self.cutoff
    }
    /// White-noise gain: output std per unit input std, sqrt(Σ w_i²) (units 1/s^n).
    pub fn noise_gain(&self) -> f64 {
        libm::sqrt(self.taps.iter().map(|w| w * w).sum())
    }
    /// Apply the filter to a window, newest sample first (`window[i]` has age i·Ts).
    pub fn apply(&self, window: &[f64]) -> f64 {
        // Eight independent partial sums: the compiler keeps them in vector registers, where a
        // single running sum would serialise every add on the previous one.
        let n = self.taps.len().min(window.len());
        let (taps, window) = (&self.taps[..n], &window[..n]);
        let mut acc = [0.0f64; 8];
        let (tc, wc) = (taps.chunks_exact(8), window.chunks_exact(8));
        let (tr, wr) = (tc.remainder(), wc.remainder());
        for (t, w) in tc.zip(wc) {
            for k in 0..8 {
                acc[k] += t[k] * w[k];
            }
        }
        let tail: f64 = tr.iter().zip(wr).map(|(t, w)| t * w).sum();
        ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
    }
}

/// Composite Simpson weights (times h) for `l` intervals, on l + 1 nodes.
fn simpson_weights(l: usize) -> Vec<f64> {
    let mut w = alloc::vec![0.0; l + 1];
    let simpson_intervals = if l.is_multiple_of(2) { l } else { l - 3 };
    for j in (0..simpson_intervals).step_by(2) {
        w[j] += 1.0 / 3.0;
        w[j + 1] += 4.0 / 3.0;
        w[j + 2] += 1.0 / 3.0;
    }
    if !l.is_multiple_of(2) {
        let s = simpson_intervals;
        for (k, c) in [3.0 / 8.0, 9.0 / 8.0, 9.0 / 8.0, 3.0 / 8.0]
            .iter()
            .enumerate()
        {
            w[s + k] += c;
        }
    }
    w
}

/// Least-norm change of `taps` such that Σ_i w_i z_i^k = [k = n]·n!/S^n for k = 0..=degree,
/// with z_i = (δ_d - i·Ts)/S: exactness on polynomials up to `degree` at the delayed instant.
/// The basis is centred on the delayed instant and scaled by the window, which keeps the small
/// system well conditioned; it is solved by QR of Vᵀ.
fn match_moments(taps: &mut [f64], n: usize, degree: usize, ts: f64, delay: f64) {
    let l = taps.len();
    let k = degree + 1;
    let s = ((l.max(2) - 1) as f64) * ts;
    let z = |i: usize| (delay - i as f64 * ts) / s;
    let vt = nalgebra::DMatrix::from_fn(l, k, |i, p| libm::pow(z(i), p as f64));
    let target = nalgebra::DVector::from_fn(k, |p, _| {
        if p == n {
            factorial(n) / libm::pow(s, n as f64)
        } else {
            0.0
        }
    });
    let w = nalgebra::DVector::from_column_slice(taps);
    let residual = target - vt.transpose() * &w;
    let qr = vt.qr();
    let (q, r) = (qr.q(), qr.r());
    // Rᵀ c = residual (lower triangular); correction = Q c lies in the span of Vᵀ.
    let c = match r.transpose().solve_lower_triangular(&residual) {
        Some(c) => c,
        None => return,
    };
    let corr = q * c;
    for (t, d) in taps.iter_mut().zip(corr.iter()) {
        *t += d;
    }
}
