//! Dead time: when a response starts, and how fast the closed loop may then be.
//!
//! After an input's first jump (from rest) each channel's denoised output y_f is watched for
//! its onset: the first sample where it is further than [`super::analysis::DETECT`] times its
//! noise at rest from its mean before the jump. Even without a dead time y_f takes a few
//! samples to get there (the estimator's own lag, and a response that starts from zero), so
//! the same crossing is computed for the undelayed response of the ultra-local model, of the
//! size measured, through the channel's own taps ([`Templates`]); the dead time is the
//! difference. Its uncertainty is the crossing's: the noise over the response's slope there,
//! and the interpolation between samples.
//!
//! The rule for the closed-loop time constant (reports/tuning): the placed loop of an order-n
//! channel is e^(n) = −(K_P e + K_I ∫e + K_D ė) seen through the dead time θ. Its phase margin
//! falls linearly with θ/τ: n = 1 (double pole, crossover 2.06/τ) 76.3° at θ = 0, 45° at
//! θ/τ = 0.266; n = 2 (triple pole, crossover 3.05/τ) 71.2°, 45° at θ/τ = 0.150. So
//! τ ≥ θ/0.266 (n = 1) and τ ≥ θ/0.150 (n = 2) keep 45°; the proposal is then simulated on the
//! identified model with the real controller ([`super::verify`]) and slowed further if needed.

use super::analysis::Onset;
use alloc::vec::Vec;

/// Largest θ/τ that keeps a 45° phase margin for an order-n channel (index n − 1).
pub const MAX_DEAD_RATIO: [f64; 2] = [0.266, 0.150];

/// The responses of a channel's y_f to a unit jump of y' (order 1) and of y'' (order 2) at
/// sample 0, undelayed: `s[n-1][q]` is y_f q samples after the jump.
#[derive(Clone, Debug, Default)]
pub struct Templates {
    s: [Vec<f64>; 2],
}

impl Templates {
    /// From the smoothing (order-0) taps (newest first) at period `ts`, over `len` samples.
    pub fn new(taps: &[f64], ts: f64, len: usize) -> Self {
        // y_q = Σ_{i<q} h_i ((q − i)·ts)^n / n! for the jump at sample 0 (exact for y^(n) = u,
        // u held), expanded in the prefix sums of h_i, i·h_i and i²·h_i: O(len), where the
        // direct sum is O(len · taps) (4 s at 1000 Hz with a 5 s window).
        let (mut m0, mut m1, mut m2) = (0.0, 0.0, 0.0);
        let (mut s1, mut s2) = (Vec::with_capacity(len), Vec::with_capacity(len));
        for q in 0..len {
            let x = q as f64;
            s1.push(ts * (x * m0 - m1));
            s2.push(ts * ts * (x * x * m0 - 2.0 * x * m1 + m2) / 2.0);
            if let Some(&h) = taps.get(q) {
                m0 += h;
                m1 += x * h;
                m2 += x * x * h;
            }
        }
        Templates { s: [s1, s2] }
    }

    /// Where |g|·|s_n| first reaches `h` (fractional sample) and its slope there (units of y
    /// per sample); None if it never does within the template.
    fn crossing(&self, n: usize, g: f64, h: f64) -> Option<(f64, f64)> {
        let s = self.s.get(n.checked_sub(1)?)?;
        let v = |q: usize| (g * s[q]).abs();
        (1..s.len()).find(|&q| v(q) >= h).map(|q| {
            let (a, b) = (v(q - 1), v(q));
            let slope = (b - a).max(1e-300);
            (q as f64 - 1.0 + ((h - a) / slope).clamp(0.0, 1.0), slope)
        })
    }
}

/// The dead time of a pair (samples, ≥ 0) and its standard uncertainty (samples), for a
/// response of relative degree `n` and high-frequency gain `alpha` (units of y^(n) per unit u).
pub fn estimate(t: &Templates, n: usize, onset: &Onset, alpha: f64) -> (f64, f64) {
    let g = alpha * onset.amplitude;
    match t.crossing(n, g, onset.threshold) {
        Some((q, slope)) => {
            // The threshold's crossing moves by noise/slope; the noise of |y_f − mean| is that of
            // y_f (the threshold's 1/DETECT) with its mean's on top, about 1.2 times.
            let noise = 1.2 * onset.threshold / super::analysis::DETECT;
            let r = noise / slope;
            let sd = libm::sqrt(r * r + 1.0 / 12.0);
            ((onset.cross - q).max(0.0), sd)
        }
        // The measured response never reaches the threshold undelayed: the crossing was
        // noise, or the response is too small to time.
        None => (0.0, f64::INFINITY),
    }
}

/// The shortest closed-loop time constant (s) a dead time `theta` (s) leaves an order-n channel
/// (the 45° rule above); 0 without dead time.
pub fn fastest_tau(n: usize, theta: f64) -> f64 {
    theta / MAX_DEAD_RATIO[n.clamp(1, 2) - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_templates_are_the_ultra_local_responses_through_the_taps() {
        // The one-tap smoother (y_f = y): a unit y' jump gives q·ts, a unit y'' jump (q·ts)²/2.
        let ts = 0.1;
        let t = Templates::new(&[1.0], ts, 6);
        assert_eq!(t.s[0][0], 0.0);
        for q in 1..6 {
            assert!((t.s[0][q] - ts * q as f64).abs() < 1e-12);
            assert!(
                (t.s[1][q] - 0.5 * (ts * q as f64).powi(2)).abs() < 1e-12,
                "{q}"
            );
        }
    }

    #[test]
    fn the_prefix_sums_give_the_direct_sums() {
        // Against Σ_{i<q} h_i ((q − i)·ts)^n / n! on a 100-tap smoother of mixed signs, through
        // the window and 8 windows past it.
        let taps: Vec<f64> = (0..100)
            .map(|i| libm::sin(0.07 * i as f64 + 0.3) / 50.0 + 0.01)
            .collect();
        let (ts, len) = (0.001, 802);
        let t = Templates::new(&taps, ts, len);
        for q in 0..len {
            for n in [1i32, 2] {
                let direct: f64 = taps
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| *i < q)
                    .map(|(i, h)| {
                        h * ((q - i) as f64 * ts).powi(n) / if n == 1 { 1.0 } else { 2.0 }
                    })
                    .sum();
                let got = t.s[n as usize - 1][q];
                assert!(
                    (got - direct).abs() <= 1e-12 * direct.abs().max(1e-9),
                    "q {q}, n {n}: {got} against {direct}"
                );
            }
        }
    }

    #[test]
    fn a_late_crossing_is_dead_time_and_an_early_one_is_not() {
        let ts = 0.01;
        let taps = [0.2; 5];
        let t = Templates::new(&taps, ts, 40);
        let on = |cross| Onset {
            cross,
            threshold: 0.05,
            amplitude: 1.0,
            shift: 0,
            r1: 2.0,
            r2: 2.0,
            jumps_uu: 1.0,
            lead: 1.0,
        };
        let (q0, _) = t.crossing(1, 2.0, 0.05).unwrap();
        let (d0, sd) = estimate(&t, 1, &on(q0), 2.0);
        assert!(d0.abs() < 1e-12 && sd < 1.0, "{d0} {sd}");
        let (d, _) = estimate(&t, 1, &on(q0 + 10.0), 2.0);
        assert!((d - 10.0).abs() < 1e-9, "{d}");
        assert!((fastest_tau(1, 0.266) - 1.0).abs() < 1e-12);
    }
}
