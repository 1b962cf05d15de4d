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
//! The fourth root is computed as `sqrt(sqrt(.))` (correctly rounded, the same bits everywhere).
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

/// `x + h * sum_j a_j k_j`, component-wise, summing left to right.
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
mod tests;
