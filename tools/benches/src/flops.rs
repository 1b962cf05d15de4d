//! The floating-point work one control cycle of a controller needs: the lower bound the
//! measured cycle is compared with.
//!
//! Counted per sample, from the controller's own estimators (window length, orders, engine,
//! number of moments) and the code paths of `Controller::step` (core/src/controller/step.rs) and
//! `Estimator::push` (core/src/estimator/streaming.rs). A multiply-add counts as one FMA; other
//! operations (add, multiply, divide) count one each; comparisons and clamps are not counted.

use modelfree_core::controller::Controller;

/// One line of the count.
#[derive(Clone, Debug)]
pub struct Item {
    /// What it is.
    pub what: String,
    /// Multiply-adds as the code does them.
    pub fma: u64,
    /// Other floating-point operations as the code does them.
    pub other: u64,
    /// Multiply-adds the computation needs at least (the same as `fma` unless the code repeats
    /// work).
    pub fma_min: u64,
}

/// The whole count of one cycle.
#[derive(Clone, Debug)]
pub struct CycleWork {
    /// The items.
    pub items: Vec<Item>,
}

impl CycleWork {
    /// Total multiply-adds as implemented.
    pub fn fma(&self) -> u64 {
        self.items.iter().map(|i| i.fma).sum()
    }
    /// Total other operations.
    pub fn other(&self) -> u64 {
        self.items.iter().map(|i| i.other).sum()
    }
    /// Minimum multiply-adds.
    pub fn fma_min(&self) -> u64 {
        self.items.iter().map(|i| i.fma_min).sum()
    }
    /// Floating-point operations as implemented (FMA = 1).
    pub fn ops(&self) -> u64 {
        self.fma() + self.other()
    }
    /// Minimum floating-point operations (FMA = 1).
    pub fn ops_min(&self) -> u64 {
        self.fma_min() + self.other()
    }
}

/// Legendre polynomial P_d(x) (a well-conditioned basis on [-1, 1]).
fn legendre(d: usize, x: f64) -> f64 {
    let (mut p0, mut p1) = (1.0, x);
    if d == 0 {
        return p0;
    }
    for n in 1..d {
        let p2 = ((2 * n + 1) as f64 * x * p1 - n as f64 * p0) / (n + 1) as f64;
        p0 = p1;
        p1 = p2;
    }
    p1
}

/// Degree of the least-squares polynomial through the interior taps (1..L-1) in the engine's
/// coordinate x = (j - c)/c: the smallest d whose fit leaves no residual above 1e-12 of the
/// largest tap (the acceptance test of core's `fit_poly`), None if none up to 8 does. Computed
/// by modified Gram-Schmidt on Legendre columns, which stays accurate for long windows.
fn poly_degree(taps: &[f64]) -> Option<usize> {
    let len = taps.len();
    if len < 3 {
        return None;
    }
    let scale = taps.iter().fold(0.0f64, |m, w| m.max(w.abs()));
    let c = ((len as f64 - 1.0) / 2.0).max(1.0);
    let xs: Vec<f64> = (1..len - 1)
        .map(|j| (j as f64 - (len as f64 - 1.0) / 2.0) / c)
        .collect();
    let mut r: Vec<f64> = taps[1..len - 1].to_vec();
    let mut basis: Vec<Vec<f64>> = Vec::new();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    for d in 0..=8 {
        let mut v: Vec<f64> = xs.iter().map(|&x| legendre(d, x)).collect();
        for _ in 0..2 {
            for q in &basis {
                let a = dot(q, &v);
                v.iter_mut().zip(q).for_each(|(v, q)| *v -= a * q);
            }
        }
        let norm = dot(&v, &v).sqrt();
        if norm > 0.0 {
            v.iter_mut().for_each(|x| *x /= norm);
            let a = dot(&v, &r);
            r.iter_mut().zip(&v).for_each(|(r, v)| *r -= a * v);
            basis.push(v);
        }
        if r.iter().all(|x| x.abs() <= 1e-12 * scale) {
            return Some(d);
        }
    }
    None
}

/// Number of sliding moments k of channel j's estimator (0 with the direct FIR): one more than
/// the highest polynomial degree of its orders' taps, as the engine fits them
/// (core/src/estimator/streaming.rs `Moments::fit`).
pub fn moments(ctrl: &Controller, j: usize) -> usize {
    let e = ctrl.estimator(j);
    if !e.uses_sliding_moments() {
        return 0;
    }
    (0..=e.max_order())
        .map(|o| poly_degree(e.taps(o).taps()).map_or(0, |d| d + 1))
        .max()
        .unwrap_or(0)
}

/// The count for one cycle of `ctrl` (derivative form of F, built-in generator, conditional
/// anti-windup, infinite limits: the paper's configuration). `moving`: the reference generator
/// is mid-transition (its polynomial evaluated) rather than at rest.
pub fn cycle_work(ctrl: &Controller, moving: bool) -> CycleWork {
    let m = ctrl.m() as u64;
    let mut items = Vec::new();
    for j in 0..ctrl.m() {
        let e = ctrl.estimator(j);
        let orders = (e.max_order() + 1) as u64;
        let len = e.len() as u64;
        let k = moments(ctrl, j) as u64;
        if k == 0 {
            items.push(Item {
                what: format!(
                    "channel {}: direct FIR, {orders} orders x {len} taps",
                    j + 1
                ),
                fma: orders * len,
                other: 0,
                fma_min: orders * len,
            });
        } else {
            // Moments::push updates two accumulators, staggered by one window; at any sample
            // one of them has age >= L ("full": the oldest sample leaves it, k multiply-adds)
            // and the other not. Each: 2 subtractions (samples relative to its offset), then
            // for p < k: x_new[p]*new + sum_{r<=p} shift[p][r]*m[r] (p + 2 multiply-adds,
            // counting the first product as one).
            let tri = k * (k + 1) / 2;
            let push = (k + tri + k) + (tri + k);
            let push_other = 2 * 2;
            // Moments::evaluate: per order k multiply-adds and the offset term (1), plus the
            // sparse end-tap corrections (<= 2 per order; the end-tap residuals of the fit are
            // nonzero by rounding, counted 2).
            let eval = orders * (k + 1) + 2 * orders;
            items.push(Item {
                what: format!(
                    "channel {}: sliding moments, k = {k} moments, 2 accumulators, {orders} orders ({len} taps)",
                    j + 1
                ),
                fma: push + eval,
                other: push_other,
                fma_min: push + eval,
            });
        }
    }
    // F_j = est[n] - sum_i alpha_ji u_i - beta: m FMA + 2 subtractions per channel.
    items.push(Item {
        what: "F = [y^(n)]_e - alpha u(k-1) - beta".into(),
        fma: m * m,
        other: 2 * m,
        fma_min: m * m,
    });
    // e, de: 2 subtractions; integ += ki*e*ts: 1 FMA + 1 multiply;
    // v = ref^(n) - F - beta + kp e + integ + kd de: 2 FMA + 4 adds.
    items.push(Item {
        what: "errors, integrator, v = y*^(n) - F - beta + Kp e + Ki int e + Kd de".into(),
        fma: 3 * m,
        other: 7 * m,
        fma_min: 3 * m,
    });
    // LU solve with the factors: forward m(m-1)/2 FMA, backward m(m-1)/2 FMA + m divisions.
    items.push(Item {
        what: "alpha u = v (LU factors: forward and back substitution)".into(),
        fma: m * (m - 1),
        other: m,
        fma_min: m * (m - 1),
    });
    // Conditional anti-windup test: push = ki e (1 mul) and alpha_inv * push (m mul) per channel.
    items.push(Item {
        what: "conditional anti-windup test (alpha^-1 K_I e)".into(),
        fma: 0,
        other: m * (1 + m),
        fma_min: 0,
    });
    // Rate limit step = rate_max * dt (1 mul per input; infinite here, so no clamp).
    items.push(Item {
        what: "rate-limit step (rate_max dt)".into(),
        fma: 0,
        other: m,
        fma_min: 0,
    });
    // Reference generator (core/src/controller/reference.rs): x = (t - t0)/d (2 ops). Moving:
    // 4 derivatives by Horner over 8-k coefficients, each step v*x + c_i*FALLING[k][i] (26
    // multiply-adds and 26 multiplies), then 4 multiplies by 1/d^k. At rest: nothing else.
    items.push(if moving {
        Item {
            what: "reference generator (mid-transition: y*, y*', y*'', y*''')".into(),
            fma: 26 * m,
            other: (2 + 26 + 4) * m,
            fma_min: 26 * m,
        }
    } else {
        Item {
            what: "reference generator (at rest)".into(),
            fma: 0,
            other: 2 * m,
            fma_min: 0,
        }
    });
    CycleWork { items }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomial_degree_of_long_and_short_windows() {
        for len in [30usize, 100, 1000, 5000] {
            let c = (len as f64 - 1.0) / 2.0;
            let taps: Vec<f64> = (0..len)
                .map(|j| {
                    let x = (j as f64 - c) / c;
                    0.3 - 1.2 * x + 0.5 * x.powi(2) + 2.0 * x.powi(4)
                })
                .collect();
            assert_eq!(poly_degree(&taps), Some(4), "len {len}");
        }
        let noise: Vec<f64> = (0..200).map(|j| ((j * 7919) % 101) as f64).collect();
        assert_eq!(poly_degree(&noise), None);
    }

    #[test]
    fn counts_the_paper_controller() {
        let ctrl = Controller::new(&crate::setup::config_with_taps(100)).unwrap();
        for j in 0..ctrl.m() {
            let k = moments(&ctrl, j);
            if ctrl.estimator(j).uses_sliding_moments() {
                // At least one moment per order, at most degree 8 + 1.
                assert!(
                    k > ctrl.estimator(j).max_order() && k <= 9,
                    "channel {j}: k = {k}"
                );
            } else {
                assert_eq!(k, 0);
            }
        }
        let w = cycle_work(&ctrl, false);
        assert!(w.fma() > 0 && w.ops() >= w.fma());
    }
}
