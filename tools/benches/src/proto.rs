//! Prototypes of the changes the report recommends for core/, benchmarked beside the code they
//! would replace (criterion group `parts`) so that the expected gain is a measurement, not a
//! guess. They are not used by the controller.
//!
//! * [`FixedMoments`]: the sliding-moment update of core's `Moments::push` with fixed-size
//!   arrays (k a const generic), the removal term computed once per moment, the binomial shift
//!   done in registers, no scratch copy;
//! * [`CachedGenerator`]: the reference generator's evaluation with 1/d^k and the falling
//!   factorials precomputed, no `pow` per sample.

/// Sliding power moments M_p = Σ_j x_j^p y_j (x_j = (j - c)/c, c = (L - 1)/2, j = age) of a
/// window of L samples, two accumulators staggered by one window, each restarted every two
/// windows: the scheme of core/src/estimator/streaming.rs with K moments and up to 3 orders.
#[derive(Clone, Debug)]
pub struct FixedMoments<const K: usize> {
    len: usize,
    /// shift[p][r] = C(p, r) δ^(p-r), δ = 1/c.
    shift: [[f64; K]; K],
    x_new: [f64; K],
    x_old: [f64; K],
    acc: [[f64; K]; 2],
    age: [usize; 2],
    coef: [[f64; K]; 3],
    orders: usize,
}

fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

impl<const K: usize> FixedMoments<K> {
    /// The moments of a window of `len` samples; `coef[o][p]` turns them into the estimate of
    /// order o (`orders` ≤ 3 of them).
    pub fn new(len: usize, coef: [[f64; K]; 3], orders: usize) -> Self {
        let c = ((len as f64 - 1.0) / 2.0).max(1.0);
        let x = |j: usize| (j as f64 - (len as f64 - 1.0) / 2.0) / c;
        let delta = 1.0 / c;
        let mut shift = [[0.0; K]; K];
        for (p, row) in shift.iter_mut().enumerate() {
            for (r, v) in row.iter_mut().enumerate().take(p + 1) {
                *v = binomial(p, r) * delta.powi((p - r) as i32);
            }
        }
        let powers = |x: f64| core::array::from_fn(|p| x.powi(p as i32));
        FixedMoments {
            len,
            shift,
            x_new: powers(x(0)),
            x_old: powers(x(len - 1)),
            acc: [[0.0; K]; 2],
            age: [len, 0],
            coef,
            orders,
        }
    }

    /// Start on a window (newest first): accumulator 0 exact, accumulator 1 empty.
    pub fn start(&mut self, window: &[f64]) {
        let c = ((self.len as f64 - 1.0) / 2.0).max(1.0);
        for p in 0..K {
            self.acc[0][p] = window
                .iter()
                .enumerate()
                .map(|(j, y)| ((j as f64 - (self.len as f64 - 1.0) / 2.0) / c).powi(p as i32) * y)
                .sum();
        }
        self.acc[1] = [0.0; K];
        self.age = [self.len, 0];
    }

    /// Slide by one sample: `y_new` enters, `y_oldest` (the sample of age L - 1) leaves.
    #[inline]
    pub fn push(&mut self, y_new: f64, y_oldest: f64) {
        for a in 0..2 {
            if self.age[a] >= 2 * self.len {
                self.acc[a] = [0.0; K];
                self.age[a] = 0;
            }
            let mut m = self.acc[a];
            if self.age[a] >= self.len {
                for (r, v) in m.iter_mut().enumerate() {
                    *v -= self.x_old[r] * y_oldest;
                }
            }
            let mut next = [0.0; K];
            for (p, out) in next.iter_mut().enumerate() {
                let mut s = self.x_new[p] * y_new;
                for (sh, mr) in self.shift[p].iter().zip(&m).take(p + 1) {
                    s += sh * mr;
                }
                *out = s;
            }
            self.acc[a] = next;
            self.age[a] += 1;
        }
    }

    /// The moments of the current window (from the accumulator that holds a whole window).
    pub fn moments(&self) -> &[f64; K] {
        if self.age[0] >= self.len {
            &self.acc[0]
        } else {
            &self.acc[1]
        }
    }

    /// The estimates of every order into `out`.
    #[inline]
    pub fn evaluate(&self, out: &mut [f64; 3]) {
        let m = self.moments();
        for (o, c) in out.iter_mut().zip(&self.coef).take(self.orders) {
            *o = c.iter().zip(m).map(|(c, m)| c * m).sum();
        }
    }
}

/// The reference generator's evaluation with the per-sample constants precomputed (same
/// polynomial representation as core/src/controller/reference.rs: coefficients in the
/// normalised time x = (t - t0)/d).
#[derive(Clone, Debug)]
pub struct CachedGenerator {
    coef: [f64; 8],
    t0: f64,
    inv_d: f64,
    /// 1/d^k, k = 0..3.
    inv_d_pow: [f64; 4],
    target: f64,
}

/// FALLING[k][i] = i!/(i-k)! (0 for i < k).
const FALLING: [[f64; 8]; 4] = [
    [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
    [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0],
    [0.0, 0.0, 2.0, 6.0, 12.0, 20.0, 30.0, 42.0],
    [0.0, 0.0, 0.0, 6.0, 24.0, 60.0, 120.0, 210.0],
];

impl CachedGenerator {
    /// The generator of core's transition `t` taking `duration` seconds (its fields read
    /// through its serde form).
    pub fn of(t: &modelfree_core::controller::reference::Transition, duration: f64) -> Self {
        let v = serde_json::to_value(t).expect("plain data");
        let f = |k: &str| v[k].as_f64().expect("a number");
        let coef: Vec<f64> = (v["coef"].as_array().expect("coefficients").iter())
            .map(|c| c.as_f64().expect("a number"))
            .collect();
        let coef: [f64; 8] = coef.try_into().expect("8 coefficients");
        CachedGenerator::new(coef, f("t0"), duration, f("target"))
    }

    /// A transition given by its coefficients, start time, duration and target.
    pub fn new(coef: [f64; 8], t0: f64, d: f64, target: f64) -> Self {
        let inv_d = 1.0 / d;
        CachedGenerator {
            coef,
            t0,
            inv_d,
            inv_d_pow: [1.0, inv_d, inv_d * inv_d, inv_d * inv_d * inv_d],
            target,
        }
    }

    /// (y*, y*', y*'', y*''') at time t.
    #[inline]
    pub fn eval(&self, t: f64) -> [f64; 4] {
        let x = (t - self.t0) * self.inv_d;
        if x >= 1.0 {
            return [self.target, 0.0, 0.0, 0.0];
        }
        let x = x.max(0.0);
        let mut out = [0.0; 4];
        for (k, o) in out.iter_mut().enumerate() {
            let mut v = 0.0;
            for i in (k..8).rev() {
                v = v * x + self.coef[i] * FALLING[k][i];
            }
            *o = v * self.inv_d_pow[k];
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_moments_track_the_window() {
        let len = 100;
        let ys: Vec<f64> = (0..1000).map(|k| (k as f64 * 0.037).sin() + 0.1).collect();
        let mut m = FixedMoments::<5>::new(len, [[0.0; 5]; 3], 3);
        // Window newest first, pre-filled with the first sample (as core does).
        let mut window: Vec<f64> = vec![ys[0]; len];
        m.start(&window);
        for &y in &ys[1..] {
            let oldest = window[len - 1];
            m.push(y, oldest);
            window.pop();
            window.insert(0, y);
        }
        let c = (len as f64 - 1.0) / 2.0;
        for p in 0..5 {
            let exact: f64 = window
                .iter()
                .enumerate()
                .map(|(j, y)| ((j as f64 - c) / c).powi(p as i32) * y)
                .sum();
            let got = m.moments()[p];
            assert!(
                (got - exact).abs() < 1e-9 * exact.abs().max(1.0),
                "p={p}: {got} vs {exact}"
            );
        }
    }

    #[test]
    fn cached_generator_matches_core() {
        use modelfree_core::controller::reference::Transition;
        let mut g = Transition::at_rest(0.0);
        g.set_setpoint(1.0, 1.0, 2.0);
        let c = CachedGenerator::of(&g, 2.0);
        for t in [0.5, 1.0, 1.3, 2.0, 2.9, 3.5] {
            let (a, b) = (g.eval(t, 2.0), c.eval(t));
            for k in 0..4 {
                assert!(
                    (a[k] - b[k]).abs() <= 1e-12 * a[k].abs().max(1.0),
                    "t={t} k={k}"
                );
            }
        }
    }
}
