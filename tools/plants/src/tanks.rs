//! The three-tank system (the paper's Example 2).
//!
//! ```text
//! dx1/dt = -C1 sg(x1-x3) + q1/S
//! dx2/dt =  C3 sg(x3-x2) - C2 sg(x2) + q2/S
//! dx3/dt =  C1 sg(x1-x3) - C3 sg(x3-x2)
//! sg(d) = sign(d) sqrt|d|  (regularised below |d| = delta, see below),   C_n = mu_n Sp sqrt(2 g) / S
//! ```
//!
//! Levels `x` in m, pump flows `q = u` in m³/s, outputs `y = (x1, x2, x3)`.
//!
//! **Limits.** Pump flows are clamped to \[0, `q_max`\]. Levels live in \[0, `height`\]: the
//! right-hand side is evaluated on the clamped levels, the derivative of an empty tank is not
//! allowed to be negative and that of a full tank not positive (the excess spills over and is
//! lost), and the state is clamped after every accepted integration step. With non-negative
//! pump flows the exact solution never leaves \[0, ∞) anyway (at `x_i = 0` every inflow term is
//! `>= 0`); the clamp only removes round-off and Runge–Kutta overshoot, and it makes the outlet
//! term `C2 sg(x2)` physical (no flow into an empty tank from the outlet).
//!
//! **Flow law near zero head.** `sg(d) = sign(d) sqrt|d|` has an infinite slope at `d = 0`, so
//! the system is infinitely stiff wherever two levels are equal or tank 2 is empty. That is not
//! a corner case: with pump 1 off, the levels settle towards x1 = x3 = x2, and an explicit
//! integrator then needs ever smaller steps (measured with the exact law: 700 steps per simulated
//! second after 2000 s, and growing; a draining system needed 10^7 steps for 4000 s). The law is
//! therefore regularised below a head `delta` (parameter, default 1e-6 m):
//! `sg(d) = d / (d² + delta²)^(1/4)` (Modelica.Fluid's `regRoot`): smooth, within a relative
//! `delta² / (4 d²)` of the square-root law (2.5e-7 at |d| = 1 mm, 2.5e-11 at 10 cm, for the
//! default), linear (laminar-like) for |d| << delta, slope at most `1/sqrt(delta)`: every rate
//! stays below `C/sqrt(delta)` = 7.2 /s with the default. `delta = 0` restores the exact law.
//! The fourth root is computed as `sqrt(sqrt(.))` so that the Python twin is bit-identical.
//!
//! **Integrator.** Dormand–Prince 5(4) (the `ode45`/`DOPRI5` pair), local extrapolation,
//! FSAL, error per component scaled by `atol + rtol max(|x_old|, |x_new|)`, RMS norm, step
//! factor `0.9 err^-1/5` limited to \[0.2, 5\] (not above 1 right after a rejection). Steps are
//! cut to end exactly at each communication point; the controller's step proposal is carried
//! over to the next call (it is part of the state), except that a step cut short to hit the
//! communication point does not lower it. The derivative jumps at the empty and overflow
//! limits; the error control handles that by shrinking the step locally. Should the step fall
//! below `1e-14 (1 + t)` s it is accepted regardless (counted in [`ThreeTanksStats::forced`]).
//! Defaults `rtol = 1e-10`, `atol = 1e-12` m give levels accurate to about 1e-9 m (see the
//! convergence tests).

use crate::{check_step_args, ParamError, Plant};
use serde::{Deserialize, Serialize};

/// Parameters of [`ThreeTanks`]; defaults are the paper's values plus laboratory limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ThreeTanksParams {
    /// Cross-section of each tank, m² (paper: 0.0154).
    pub s: f64,
    /// Cross-section of the connecting pipes and of the outlet, m² (paper: 5e-5).
    pub sp: f64,
    /// Gravitational acceleration, m/s² (paper: 9.81).
    pub g: f64,
    /// Outflow coefficient of the pipe between tanks 1 and 3, dimensionless (paper: 0.5).
    pub mu1: f64,
    /// Outflow coefficient of the outlet of tank 2, dimensionless (paper: 0.675).
    pub mu2: f64,
    /// Outflow coefficient of the pipe between tanks 3 and 2, dimensionless (paper: 0.5).
    pub mu3: f64,
    /// Tank height in m: levels saturate there, the excess overflows (default 0.62).
    pub height: f64,
    /// Maximum pump flow in m³/s; pump flows are clamped to [0, q_max] (default 1e-4).
    pub q_max: f64,
    /// Initial levels x1, x2, x3 in m, each in [0, height] (default 0).
    pub x0: [f64; 3],
    /// Relative tolerance of the integrator (default 1e-10).
    pub rtol: f64,
    /// Absolute tolerance of the integrator in m (default 1e-12).
    pub atol: f64,
    /// First integration step in s after construction or reset (default 1e-3).
    pub h_init: f64,
    /// Head in m below which the square-root flow law is regularised (default 1e-6; 0 = exact).
    pub delta: f64,
}

impl Default for ThreeTanksParams {
    fn default() -> Self {
        Self {
            s: 0.0154,
            sp: 5e-5,
            g: 9.81,
            mu1: 0.5,
            mu2: 0.675,
            mu3: 0.5,
            height: 0.62,
            q_max: 1e-4,
            x0: [0.0; 3],
            rtol: 1e-10,
            atol: 1e-12,
            h_init: 1e-3,
            delta: 1e-6,
        }
    }
}

impl ThreeTanksParams {
    /// Checks every parameter; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ParamError> {
        let positive = [
            ("s", self.s),
            ("g", self.g),
            ("height", self.height),
            ("rtol", self.rtol),
            ("atol", self.atol),
            ("h_init", self.h_init),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ParamError(format!(
                    "three_tanks: {name} must be finite and > 0, got {v}"
                )));
            }
        }
        let nonneg = [
            ("sp", self.sp),
            ("mu1", self.mu1),
            ("mu2", self.mu2),
            ("mu3", self.mu3),
            ("q_max", self.q_max),
            ("delta", self.delta),
        ];
        for (name, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ParamError(format!(
                    "three_tanks: {name} must be finite and >= 0, got {v}"
                )));
            }
        }
        for (i, v) in self.x0.iter().enumerate() {
            if !(v.is_finite() && *v >= 0.0 && *v <= self.height) {
                return Err(ParamError(format!(
                    "three_tanks: x0[{}] must be in [0, height = {}], got {v}",
                    i + 1,
                    self.height
                )));
            }
        }
        Ok(())
    }

    /// The flow coefficients `[C1, C2, C3]` in m^0.5/s: `C_n = mu_n Sp sqrt(2 g) / S`.
    pub fn coefficients(&self) -> [f64; 3] {
        let r = self.sp * (2.0 * self.g).sqrt() / self.s;
        [self.mu1 * r, self.mu2 * r, self.mu3 * r]
    }
}

/// Integration statistics since construction or the last reset.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ThreeTanksStats {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps.
    pub rejected: u64,
    /// Steps accepted at the minimum step size despite a too-large error estimate.
    pub forced: u64,
    /// Right-hand-side evaluations.
    pub evaluations: u64,
}

/// The flow law `sign(d) sqrt|d|`, regularised below the head `delta` (m):
/// `d / sqrt(sqrt(d² + delta²))` (Modelica's `regRoot`); `delta = 0` gives the exact law with
/// `sign(0) = 0`.
#[inline]
pub fn sg(d: f64, delta: f64) -> f64 {
    if delta > 0.0 {
        d / (d * d + delta * delta).sqrt().sqrt()
    } else if d > 0.0 {
        d.sqrt()
    } else if d < 0.0 {
        -(-d).sqrt()
    } else {
        0.0
    }
}

// Dormand–Prince 5(4) tableau.
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// Error coefficients b - b_hat.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// The three-tank plant: inputs pump flows q1, q2 (m³/s), outputs levels x1, x2, x3 (m).
#[derive(Clone, Debug)]
pub struct ThreeTanks {
    /// Parameters.
    params: ThreeTanksParams,
    /// Flow coefficients C1, C2, C3.
    c: [f64; 3],
    /// Levels in m.
    pub(crate) x: [f64; 3],
    /// Time in s.
    pub(crate) t: f64,
    /// Step size proposed by the error controller for the next step, s.
    pub(crate) h_next: f64,
    /// Pump flows applied during the last step (after clamping), m³/s.
    pub(crate) applied: [f64; 2],
    /// Integration statistics.
    pub(crate) stats: ThreeTanksStats,
}

impl Default for ThreeTanks {
    fn default() -> Self {
        Self::new(ThreeTanksParams::default()).expect("default parameters are valid")
    }
}

impl ThreeTanks {
    /// The plant with the given parameters (validated).
    pub fn new(params: ThreeTanksParams) -> Result<Self, ParamError> {
        params.validate()?;
        Ok(Self {
            c: params.coefficients(),
            x: params.x0,
            t: 0.0,
            h_next: params.h_init,
            applied: [0.0; 2],
            stats: ThreeTanksStats::default(),
            params,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &ThreeTanksParams {
        &self.params
    }

    /// Pump flows in m³/s applied during the last step, after clamping to [0, q_max].
    pub fn applied_flows(&self) -> [f64; 2] {
        self.applied
    }

    /// Integration statistics since construction or reset.
    pub fn stats(&self) -> ThreeTanksStats {
        self.stats
    }

    /// Right-hand side `dx/dt` in m/s at levels `x` with pump flows `q` (already clamped),
    /// including the empty-tank and overflow limits.
    pub fn derivatives(&self, x: &[f64; 3], q: &[f64; 2]) -> [f64; 3] {
        let h = self.params.height;
        let s = self.params.s;
        let [c1, c2, c3] = self.c;
        let xc = [
            x[0].max(0.0).min(h),
            x[1].max(0.0).min(h),
            x[2].max(0.0).min(h),
        ];
        let delta = self.params.delta;
        let f13 = c1 * sg(xc[0] - xc[2], delta);
        let f32 = c3 * sg(xc[2] - xc[1], delta);
        let f2 = c2 * sg(xc[1], delta);
        let mut d = [-f13 + q[0] / s, f32 - f2 + q[1] / s, f13 - f32];
        for i in 0..3 {
            if (xc[i] <= 0.0 && d[i] < 0.0) || (xc[i] >= h && d[i] > 0.0) {
                d[i] = 0.0;
            }
        }
        d
    }

    /// Counted right-hand-side evaluation.
    fn f(&mut self, x: &[f64; 3], q: &[f64; 2]) -> [f64; 3] {
        self.stats.evaluations += 1;
        self.derivatives(x, q)
    }

    /// Overwrites the levels (clamped to [0, height]); time and step proposal unchanged.
    pub fn set_levels(&mut self, x: [f64; 3]) {
        let h = self.params.height;
        self.x = x.map(|v| v.max(0.0).min(h));
    }
}

/// `x + h * sum_j a_j k_j`, component-wise, summing left to right (the Python twin does the same).
#[inline]
fn combine(x: &[f64; 3], h: f64, terms: &[(f64, &[f64; 3])]) -> [f64; 3] {
    let mut out = [0.0; 3];
    for i in 0..3 {
        let mut acc = 0.0;
        for (j, (a, k)) in terms.iter().enumerate() {
            if j == 0 {
                acc = a * k[i];
            } else {
                acc += a * k[i];
            }
        }
        out[i] = x[i] + h * acc;
    }
    out
}

impl Plant for ThreeTanks {
    fn n_inputs(&self) -> usize {
        2
    }
    fn n_outputs(&self) -> usize {
        3
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn outputs(&self) -> &[f64] {
        &self.x
    }
    fn state(&self) -> &[f64] {
        &self.x
    }
    fn step(&mut self, u: &[f64], h_total: f64) {
        check_step_args(u, 2, h_total);
        let qm = self.params.q_max;
        let q = [u[0].max(0.0).min(qm), u[1].max(0.0).min(qm)];
        self.applied = q;
        if h_total == 0.0 {
            return;
        }
        let t0 = self.t;
        let (rtol, atol, hmax) = (self.params.rtol, self.params.atol, self.params.height);
        let mut x = self.x;
        let mut k1 = self.f(&x, &q);
        let mut tau = 0.0; // time elapsed in this call
        loop {
            let remaining = h_total - tau;
            let proposal = self.h_next;
            let mut hs = proposal;
            let mut last = false;
            if hs >= remaining {
                hs = remaining;
                last = true;
            }
            let mut rejected = false;
            loop {
                let y2 = combine(&x, hs, &[(A21, &k1)]);
                let k2 = self.f(&y2, &q);
                let y3 = combine(&x, hs, &[(A31, &k1), (A32, &k2)]);
                let k3 = self.f(&y3, &q);
                let y4 = combine(&x, hs, &[(A41, &k1), (A42, &k2), (A43, &k3)]);
                let k4 = self.f(&y4, &q);
                let y5 = combine(&x, hs, &[(A51, &k1), (A52, &k2), (A53, &k3), (A54, &k4)]);
                let k5 = self.f(&y5, &q);
                let y6 = combine(
                    &x,
                    hs,
                    &[(A61, &k1), (A62, &k2), (A63, &k3), (A64, &k4), (A65, &k5)],
                );
                let k6 = self.f(&y6, &q);
                let yn = combine(
                    &x,
                    hs,
                    &[(B1, &k1), (B3, &k3), (B4, &k4), (B5, &k5), (B6, &k6)],
                );
                let k7 = self.f(&yn, &q);
                let mut sum = 0.0;
                for i in 0..3 {
                    let e = hs
                        * (E1 * k1[i]
                            + E3 * k3[i]
                            + E4 * k4[i]
                            + E5 * k5[i]
                            + E6 * k6[i]
                            + E7 * k7[i]);
                    let sc = atol + rtol * x[i].abs().max(yn[i].abs());
                    let r = e / sc;
                    sum += r * r;
                }
                let err = (sum / 3.0).sqrt();
                let fac = if err == 0.0 {
                    5.0
                } else {
                    // libm: the same step sequence on every platform.
                    (0.9 * libm::pow(err, -0.2)).clamp(0.2, 5.0)
                };
                let h_min = 1e-14 * (1.0 + (t0 + tau).abs());
                if err <= 1.0 || hs <= h_min {
                    if err > 1.0 {
                        self.stats.forced += 1;
                    }
                    self.stats.accepted += 1;
                    x = [
                        yn[0].max(0.0).min(hmax),
                        yn[1].max(0.0).min(hmax),
                        yn[2].max(0.0).min(hmax),
                    ];
                    // FSAL: f clamps internally, so f(yn) = f(clamp(yn)).
                    k1 = k7;
                    let mut next = hs * if rejected { fac.min(1.0) } else { fac };
                    if last && !rejected && next < proposal {
                        // A step cut short to hit the communication point says little about
                        // the step size the solution allows: keep the earlier proposal.
                        next = proposal;
                    }
                    self.h_next = next;
                    if last {
                        tau = h_total;
                    } else {
                        tau += hs;
                    }
                    break;
                }
                self.stats.rejected += 1;
                rejected = true;
                last = false;
                hs *= fac.min(1.0);
            }
            if tau >= h_total {
                break;
            }
        }
        self.x = x;
        self.t = t0 + h_total;
    }
    fn reset(&mut self) {
        self.x = self.params.x0;
        self.t = 0.0;
        self.h_next = self.params.h_init;
        self.applied = [0.0; 2];
        self.stats = ThreeTanksStats::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tanks(x0: [f64; 3]) -> ThreeTanks {
        ThreeTanks::new(ThreeTanksParams {
            x0,
            ..Default::default()
        })
        .unwrap()
    }

    fn run(p: &mut ThreeTanks, u: [f64; 2], h: f64, n: usize) {
        for _ in 0..n {
            p.step(&u, h);
        }
    }

    #[test]
    fn coefficients_match_paper_formula() {
        let p = ThreeTanksParams::default();
        let c = p.coefficients();
        let r = (1.0 / 0.0154) * 5e-5 * (2.0f64 * 9.81).sqrt();
        for (ci, mu) in c.iter().zip([0.5, 0.675, 0.5]) {
            assert!((ci - mu * r).abs() < 1e-15);
        }
        assert!((c[0] - 7.1913e-3).abs() < 1e-6, "{}", c[0]);
    }

    #[test]
    fn volume_balance_of_rhs() {
        // Sum of dx/dt = (q1 + q2)/S - C2 sg(x2) wherever no limit is active.
        let p = ThreeTanks::default();
        let [_, c2, _] = p.params().coefficients();
        use rand_core::SeedableRng;
        let mut rng = crate::noise::Uniform::seed_from_u64(3);
        let mut next = || crate::noise::next_f64(&mut rng);
        for _ in 0..1000 {
            let x = [
                0.01 + 0.6 * next(),
                0.01 + 0.6 * next(),
                0.01 + 0.6 * next(),
            ];
            let q = [1e-4 * next(), 1e-4 * next()];
            let d = p.derivatives(&x, &q);
            let total = d[0] + d[1] + d[2];
            let expected = (q[0] + q[1]) / 0.0154 - c2 * sg(x[1], 1e-6);
            assert!((total - expected).abs() < 1e-15, "{total} vs {expected}");
        }
    }

    #[test]
    fn volume_conserved_with_outlet_closed() {
        let mut p = ThreeTanks::new(ThreeTanksParams {
            mu2: 0.0,
            x0: [0.3, 0.05, 0.1],
            ..Default::default()
        })
        .unwrap();
        let v0: f64 = p.outputs().iter().sum();
        let q = [4e-5, 1e-5];
        run(&mut p, q, 0.1, 1000);
        let v1: f64 = p.outputs().iter().sum();
        let added = (q[0] + q[1]) * 100.0 / 0.0154;
        assert!(
            p.outputs().iter().all(|&x| x < 0.62),
            "no overflow in this run"
        );
        assert!((v1 - v0 - added).abs() < 1e-9, "{} vs {added}", v1 - v0);
        // Levels equalise between tanks 3 and 2 but water moves: x1 > x3 > x2 keeps holding.
        let y = p.outputs();
        assert!(y[0] > y[2] && y[2] > y[1]);
    }

    #[test]
    fn volume_lost_through_outlet_only() {
        // V(0) - V(T) = integral of C2 sqrt(x2) dt (levels, i.e. volume / S), pumps off.
        let mut p = tanks([0.5, 0.3, 0.4]);
        let [_, c2, _] = p.params().coefficients();
        let dt = 0.01;
        let n = 2000; // 20 s, x2 stays well above 0
        let mut samples = vec![sg(p.outputs()[1], 1e-6)];
        let v0: f64 = p.outputs().iter().sum();
        for _ in 0..n {
            p.step(&[0.0, 0.0], dt);
            samples.push(sg(p.outputs()[1], 1e-6));
        }
        let v1: f64 = p.outputs().iter().sum();
        // Simpson's rule (n even).
        let mut integral = samples[0] + samples[n];
        for (i, s) in samples.iter().enumerate().take(n).skip(1) {
            integral += if i % 2 == 1 { 4.0 * s } else { 2.0 * s };
        }
        integral *= dt / 3.0 * c2;
        assert!(v0 - v1 > 0.05, "tanks drain noticeably");
        assert!(
            ((v0 - v1) - integral).abs() < 1e-9,
            "{} vs {integral}",
            v0 - v1
        );
    }

    #[test]
    fn levels_never_negative_and_tanks_empty() {
        let mut p = tanks([0.3, 0.1, 0.2]);
        for _ in 0..4000 {
            p.step(&[0.0, 0.0], 1.0);
            assert!(p.outputs().iter().all(|&x| x >= 0.0), "{:?}", p.outputs());
        }
        // After 4000 s without inflow the tanks are empty (finite-time emptying with sqrt).
        assert!(p.outputs().iter().all(|&x| x < 1e-9), "{:?}", p.outputs());
        // Empty tanks and closed pumps stay exactly empty.
        let mut e = tanks([0.0; 3]);
        run(&mut e, [0.0, 0.0], 0.5, 100);
        assert_eq!(e.outputs(), &[0.0, 0.0, 0.0]);
    }

    #[test]
    fn overflow_saturates_at_height() {
        let mut p = tanks([0.6, 0.1, 0.3]);
        let mut reached = false;
        for _ in 0..3000 {
            p.step(&[1e-4, 0.0], 0.1);
            let x1 = p.outputs()[0];
            assert!(x1 <= 0.62, "{x1}");
            if x1 == 0.62 {
                reached = true;
            }
        }
        assert!(reached, "tank 1 filled up: {:?}", p.outputs());
        // While full with inflow above outflow, the level stays at the top.
        let x = p.outputs()[0];
        p.step(&[1e-4, 0.0], 1.0);
        assert_eq!(x, 0.62);
        assert_eq!(p.outputs()[0], 0.62);
        // The derivative of a full tank is not positive.
        let d = p.derivatives(&[0.62, 0.1, 0.3], &[1e-4, 0.0]);
        assert_eq!(d[0], 0.0);
        // An empty tank's derivative is not negative.
        let d = p.derivatives(&[0.0, 0.0, 0.3], &[0.0, 0.0]);
        assert!(d[0] >= 0.0 && d[1] >= 0.0);
    }

    #[test]
    fn pump_flows_clamped() {
        let mut a = tanks([0.2, 0.2, 0.2]);
        let mut b = a.clone();
        a.step(&[-1.0, 1.0], 5.0);
        b.step(&[0.0, 1e-4], 5.0);
        assert_eq!(a.applied_flows(), [0.0, 1e-4]);
        assert_eq!(a.outputs(), b.outputs());
    }

    #[test]
    fn steady_state_matches_flow_balance() {
        // q1 = S C1 sqrt(x1 - x3) = S C3 sqrt(x3 - x2), q1 + q2 = S C2 sqrt(x2).
        let q = [3e-5, 3e-5];
        let mut p = tanks([0.0; 3]);
        let [c1, c2, c3] = p.params().coefficients();
        let s = 0.0154;
        let x2 = ((q[0] + q[1]) / (s * c2)).powi(2);
        let x3 = x2 + (q[0] / (s * c3)).powi(2);
        let x1 = x3 + (q[0] / (s * c1)).powi(2);
        run(&mut p, q, 10.0, 1000);
        let y = p.outputs();
        for (got, want) in y.iter().zip([x1, x2, x3]) {
            assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        }
    }

    /// A reference solution: RK4 with a fixed tiny step (independent of the adaptive code).
    fn rk4_reference(p: &ThreeTanks, x0: [f64; 3], q: [f64; 2], t_end: f64, dt: f64) -> [f64; 3] {
        let n = (t_end / dt).round() as usize;
        let mut x = x0;
        for _ in 0..n {
            let k1 = p.derivatives(&x, &q);
            let k2 = p.derivatives(&std::array::from_fn(|i| x[i] + 0.5 * dt * k1[i]), &q);
            let k3 = p.derivatives(&std::array::from_fn(|i| x[i] + 0.5 * dt * k2[i]), &q);
            let k4 = p.derivatives(&std::array::from_fn(|i| x[i] + dt * k3[i]), &q);
            x = std::array::from_fn(|i| {
                (x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])).max(0.0)
            });
        }
        x
    }

    #[test]
    fn converges_to_fine_reference() {
        // Smooth case (levels ordered, no limit): adaptive vs RK4 at dt = 1e-3.
        let x0 = [0.4, 0.1, 0.25];
        let q = [5e-5, 2e-5];
        let mut p = tanks(x0);
        run(&mut p, q, 0.1, 500);
        let r = rk4_reference(&p, x0, q, 50.0, 1e-3);
        for (a, b) in p.outputs().iter().zip(r) {
            assert!((a - b).abs() < 1e-10, "{a} vs {b}");
        }
        // Start from empty (sqrt-like growth of the level differences) vs a much tighter
        // tolerance: the error shrinks with the tolerance and is tiny at the defaults.
        let run_tol = |rtol: f64, atol: f64| {
            let mut p = ThreeTanks::new(ThreeTanksParams {
                rtol,
                atol,
                ..Default::default()
            })
            .unwrap();
            run(&mut p, q, 0.1, 500);
            assert_eq!(p.stats().forced, 0);
            p.outputs().to_vec()
        };
        let fine = run_tol(1e-13, 1e-15);
        let err = |y: &[f64]| {
            y.iter()
                .zip(&fine)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
        };
        let e_default = err(&run_tol(1e-10, 1e-12));
        let e_loose = err(&run_tol(1e-6, 1e-8));
        assert!(e_default < 1e-10, "{e_default}");
        assert!(e_loose > 10.0 * e_default, "{e_loose} vs {e_default}");
    }

    #[test]
    fn regularised_law_keeps_equal_levels_cheap() {
        // Pump 1 off: the levels settle towards x1 = x3 = x2, where sqrt has infinite slope.
        let count = |delta: f64| {
            let mut p = ThreeTanks::new(ThreeTanksParams {
                x0: [0.4, 0.1, 0.2],
                delta,
                ..Default::default()
            })
            .unwrap();
            run(&mut p, [0.0, 5e-5], 0.1, 20_000);
            let y = p.outputs().to_vec();
            (p.stats().accepted + p.stats().rejected, y)
        };
        let (n_reg, y_reg) = count(1e-6);
        let (n_exact, y_exact) = count(0.0);
        assert!(n_reg <= 20_010, "one step per communication point: {n_reg}");
        assert!(n_exact > 3 * n_reg, "exact law is stiff here: {n_exact}");
        // Equilibrium: all levels equal with C2 sqrt(x2) = q2 / S.
        let [_, c2, _] = ThreeTanksParams::default().coefficients();
        let x_eq = (5e-5 / 0.0154 / c2).powi(2);
        for (a, b) in y_reg.iter().zip(&y_exact) {
            assert!(
                (a - b).abs() < 1e-6,
                "regularisation barely moves the levels"
            );
            assert!((a - x_eq).abs() < 1e-4, "{a} vs {x_eq}");
        }
    }

    #[test]
    fn regularised_flow_law() {
        for d in [1e-3, 0.01, 0.1, 0.5] {
            for sgn in [1.0, -1.0] {
                let exact = sgn * f64::sqrt(d);
                let rel = (sg(sgn * d, 1e-6) - exact) / exact;
                assert!(
                    rel <= 0.0 && -rel <= 1e-12 / (4.0 * d * d) * 1.01,
                    "{d}: {rel}"
                );
            }
            assert_eq!(sg(d, 0.0), d.sqrt());
            assert_eq!(sg(-d, 0.0), -d.sqrt());
        }
        assert_eq!(sg(0.0, 0.0), 0.0);
        assert_eq!(sg(0.0, 1e-6), 0.0);
        // Slope near zero is 1/sqrt(delta).
        let slope = sg(1e-12, 1e-6) / 1e-12;
        assert!((slope - 1e3).abs() < 1e-6, "{slope}");
    }

    #[test]
    fn independent_of_communication_step() {
        let x0 = [0.1, 0.0, 0.05];
        let q = [8e-5, 1e-5];
        let mut a = tanks(x0);
        let mut b = tanks(x0);
        run(&mut a, q, 0.01, 3000);
        run(&mut b, q, 1.5, 20);
        assert!((a.time() - 30.0).abs() < 1e-9 && b.time() == 30.0);
        for (ya, yb) in a.outputs().iter().zip(b.outputs()) {
            assert!((ya - yb).abs() < 1e-9, "{ya} vs {yb}");
        }
    }

    #[test]
    fn reset_restarts_identically() {
        let mut p = tanks([0.1, 0.2, 0.3]);
        run(&mut p, [5e-5, 5e-5], 0.1, 50);
        let first = p.outputs().to_vec();
        p.reset();
        assert_eq!(p.outputs(), &[0.1, 0.2, 0.3]);
        assert_eq!(p.time(), 0.0);
        run(&mut p, [5e-5, 5e-5], 0.1, 50);
        assert_eq!(p.outputs(), &first[..]);
    }

    #[test]
    fn invalid_params_rejected() {
        let bad = [
            ThreeTanksParams {
                s: 0.0,
                ..Default::default()
            },
            ThreeTanksParams {
                q_max: -1.0,
                ..Default::default()
            },
            ThreeTanksParams {
                x0: [0.0, 0.7, 0.0],
                ..Default::default()
            },
            ThreeTanksParams {
                rtol: f64::NAN,
                ..Default::default()
            },
        ];
        for p in bad {
            assert!(ThreeTanks::new(p).is_err());
        }
    }
}
