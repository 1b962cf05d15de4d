//! Pole placement of the ultra-local model's error dynamics: the gains that put a channel's
//! poles at −1/τ, the time constant τ that given gains imply (the experiment's default target,
//! and the horizon of the runaway diagnostic), and the error those poles predict after a
//! reference step (what `modelfree tune`'s closed-loop check compares the plant with).

use crate::controller::config::ChannelConfig;
use crate::controller::Gains;

/// The closed-loop time constant the configured gains of a channel imply (see
/// [`time_constant`]).
pub fn default_time_constant(c: &ChannelConfig) -> f64 {
    let g = Gains {
        kp: c.kp,
        ki: c.ki,
        kd: c.kd,
        beta: c.beta,
    };
    time_constant(c.order, &g)
}

/// The closed-loop time constant (s) the gains of an order-n channel imply: the inverse of the
/// pole placement of [`gains_for`] when K_I > 0 (n = 1: 2/K_P; n = 2: 3/K_D, else √(3/K_P)),
/// of the placement without integral action when K_I = 0 (n = 1: 1/K_P; n = 2: 2/K_D, else
/// 1/√K_P); 1 s without gains.
pub fn time_constant(order: usize, g: &Gains) -> f64 {
    let poles = (order + usize::from(g.ki > 0.0)) as f64;
    let t = match order {
        1 if g.kp > 0.0 => poles / g.kp,
        2 if g.kd > 0.0 => poles / g.kd,
        2 if g.kp > 0.0 => libm::sqrt(if g.ki > 0.0 { 3.0 } else { 1.0 } / g.kp),
        _ => 1.0,
    };
    if t.is_finite() && t > 0.0 {
        t
    } else {
        1.0
    }
}

/// The poles a channel's gains place (as [`gains_for`] does): n, one more with integral action.
pub fn placed_poles(c: &ChannelConfig) -> usize {
    c.order + usize::from(c.ki > 0.0)
}

/// Gains (K_P, K_I, K_D) that place all n + 1 poles of an order-n channel's error dynamics
/// with integral action at −1/τ. n = 1, ė = −K_P e − K_I ∫e: (s + 1/τ)², K_P = 2/τ,
/// K_I = 1/τ². n = 2, ë = −K_D ė − K_P e − K_I ∫e: (s + 1/τ)³, K_P = 3/τ², K_I = 1/τ³,
/// K_D = 3/τ. The integral term is there although F absorbs constant disturbances: F's
/// estimate lags a drifting one (a coupled input seen through a higher relative degree), and
/// without it the linear example's y2 tracked 2.7 × worse than the shipped iPID
/// (reports/tuning).
pub fn gains_for(n: usize, tau: f64) -> (f64, f64, f64) {
    if n == 1 {
        (2.0 / tau, 1.0 / (tau * tau), 0.0)
    } else {
        (3.0 / (tau * tau), 1.0 / (tau * tau * tau), 3.0 / tau)
    }
}

/// The error of the ultra-local model's closed loop `time` after a reference step `s`, with
/// `poles` poles at −1/τ (n of them without integral action, n + 1 with, as
/// [`gains_for`] places them); x = time/τ. One pole: e^-x; two: (1 + x) e^-x for n = 2,
/// (1 − x) e^-x for n = 1 with K_I (ė(0) = −K_P s); three: (1 + x − x²) e^-x (n = 2 with K_I:
/// ė(0) = 0, ë(0) = −K_P s).
pub fn ideal_error(n: usize, poles: usize, s: f64, tau: f64, time: f64) -> f64 {
    let x = time / tau;
    let p = match (n, poles) {
        (_, 1) => 1.0,
        (1, _) => 1.0 - x,
        (_, 2) => 1.0 + x,
        _ => 1.0 + x - x * x,
    };
    s * p * libm::exp(-x)
}

/// The time at which the ideal error first falls to 1/e of the step: τ for one pole, 2.146 τ
/// for n = 2 without K_I. Each ideal error falls monotonically until it crosses 1/e and never
/// comes back above it, so a bisection on [0, 10 τ] finds the crossing.
pub fn ideal_t_e(n: usize, poles: usize, tau: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 10.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if ideal_error(n, poles, 1.0, 1.0, mid) > libm::exp(-1.0) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi) * tau
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ideal_error_falls_to_one_over_e_at_the_declared_time() {
        for (n, poles, tau) in [
            (1, 1, 0.3),
            (1, 2, 0.3),
            (2, 2, 0.3),
            (2, 2, 5.0),
            (2, 3, 0.3),
        ] {
            let t = ideal_t_e(n, poles, tau);
            let e = ideal_error(n, poles, 2.0, tau, t);
            assert!((e - 2.0 / std::f64::consts::E).abs() < 1e-12, "n {n}: {e}");
            // The first crossing: above 1/e just before it.
            assert!(ideal_error(n, poles, 2.0, tau, 0.999 * t) > 2.0 / std::f64::consts::E);
        }
        assert!((ideal_t_e(1, 1, 1.0) - 1.0).abs() < 1e-12);
        assert!((ideal_t_e(2, 2, 1.0) - 2.146).abs() < 1e-3);
    }

    #[test]
    fn the_ideal_error_solves_the_placed_error_dynamics() {
        // With the gains of tune::gains_for, the error dynamics ė = −K_P e − K_I ∫e (n = 1) and
        // ë = −K_D ė − K_P e − K_I ∫e (n = 2), integrated by RK4 from a step's initial values
        // (∫e = 0, e = s, ė = 0), follow ideal_error.
        for (n, tau) in [(1usize, 0.4), (2, 0.3)] {
            let (kp, ki, kd) = gains_for(n, tau);
            // x = (∫e, e, ė)
            let f = |x: [f64; 3]| -> [f64; 3] {
                if n == 1 {
                    [x[1], -kp * x[1] - ki * x[0], 0.0]
                } else {
                    [x[1], x[2], -kd * x[2] - kp * x[1] - ki * x[0]]
                }
            };
            let add = |a: [f64; 3], b: [f64; 3], c: f64| -> [f64; 3] {
                std::array::from_fn(|i| a[i] + c * b[i])
            };
            let (mut x, h) = ([0.0, 1.5, 0.0], 1e-4);
            for k in 1..=20_000 {
                let k1 = f(x);
                let k2 = f(add(x, k1, h / 2.0));
                let k3 = f(add(x, k2, h / 2.0));
                let k4 = f(add(x, k3, h));
                x = std::array::from_fn(|i| {
                    x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                });
                if k % 1000 == 0 {
                    let t = k as f64 * h;
                    let want = ideal_error(n, n + 1, 1.5, tau, t);
                    assert!(
                        (x[1] - want).abs() < 1e-9,
                        "n {n} t {t}: {} vs {want}",
                        x[1]
                    );
                }
            }
        }
    }
}
