//! Pole placement of the ultra-local model's error dynamics: the gains that put a channel's
//! poles at −1/τ, and the time constant τ that given gains imply (the experiment's default
//! target, and the horizon of the runaway diagnostic).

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
