//! Built-in reference generator: smooth transitions to a setpoint with exact derivatives.
//!
//! Each transition is the degree-7 polynomial that starts from the current (y*, y*', y*'', y*''')
//! and reaches (setpoint, 0, 0, 0) after the transition time, so y* is C³ even when the setpoint
//! changes in the middle of a transition.

/// The state of a channel's reference generator: the transition under way (what a new
/// setpoint changes). Its transition time is a tunable, passed in.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Transition {
    /// Polynomial coefficients in the normalised time x = (t - t0)/duration.
    coef: [f64; 8],
    /// Start of the transition (s).
    t0: f64,
    /// Setpoint being approached.
    target: f64,
}

/// FALLING[k][i] = i!/(i-k)!: coefficient of x^(i-k) in the k-th derivative of x^i.
const FALLING: [[f64; 8]; 4] = {
    let mut t = [[0.0; 8]; 4];
    let mut k = 0;
    while k < 4 {
        let mut i = k;
        while i < 8 {
            let mut f = 1.0;
            let mut j = 0;
            while j < k {
                f *= (i - j) as f64;
                j += 1;
            }
            t[k][i] = f;
            i += 1;
        }
        k += 1;
    }
    t
};

/// 1/d^k, k = 0..3.
fn inverse_powers(d: f64) -> [f64; 4] {
    [1.0, 1.0 / d, 1.0 / (d * d), 1.0 / (d * d * d)]
}

impl Transition {
    /// At rest at `value`.
    pub fn at_rest(value: f64) -> Self {
        let mut coef = [0.0; 8];
        coef[0] = value;
        Transition {
            coef,
            t0: 0.0,
            target: value,
        }
    }

    /// The setpoint currently approached.
    pub fn target(&self) -> f64 {
        self.target
    }

    /// Move towards `setpoint` from time `t` on, in `d` seconds (no-op if it is already the
    /// target).
    pub fn set_setpoint(&mut self, setpoint: f64, t: f64, d: f64) {
        if setpoint == self.target {
            return;
        }
        let s = self.eval(t, d);
        // Start conditions in x: p, p' = v d, p'' = a d², p''' = j d³.
        let (p0, p1, p2, p3) = (s[0], s[1] * d, s[2] * d * d, s[3] * d * d * d);
        let mut c = [p0, p1, p2 / 2.0, p3 / 6.0, 0.0, 0.0, 0.0, 0.0];
        // End conditions at x = 1 give a 4×4 system for c4..c7 (closed form of the Hermite
        // septic): residuals of value and first three derivatives.
        let r0 = setpoint - (c[0] + c[1] + c[2] + c[3]);
        let r1 = -(c[1] + 2.0 * c[2] + 3.0 * c[3]);
        let r2 = -(2.0 * c[2] + 6.0 * c[3]);
        let r3 = -(6.0 * c[3]);
        // Inverse of [[1,1,1,1],[4,5,6,7],[12,20,30,42],[24,60,120,210]].
        c[4] = 35.0 * r0 - 15.0 * r1 + 2.5 * r2 - r3 / 6.0;
        c[5] = -84.0 * r0 + 39.0 * r1 - 7.0 * r2 + 0.5 * r3;
        c[6] = 70.0 * r0 - 34.0 * r1 + 6.5 * r2 - 0.5 * r3;
        c[7] = -20.0 * r0 + 10.0 * r1 - 2.0 * r2 + r3 / 6.0;
        self.coef = c;
        self.t0 = t;
        self.target = setpoint;
    }

    /// (y*, y*', y*'', y*''') at time t (s) of a transition that takes `d` seconds.
    pub fn eval(&self, t: f64, d: f64) -> [f64; 4] {
        let inv_d = inverse_powers(d);
        let x = (t - self.t0) / d;
        if x >= 1.0 {
            return [self.target, 0.0, 0.0, 0.0];
        }
        let x = x.max(0.0);
        let mut out = [0.0; 4];
        for (k, o) in out.iter_mut().enumerate() {
            // k-th derivative of Σ c_i x^i, by Horner on the differentiated coefficients.
            let mut v = 0.0;
            for i in (k..8).rev() {
                v = v * x + self.coef[i] * FALLING[k][i];
            }
            *o = v * inv_d[k];
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transition_is_smooth_and_reaches_the_setpoint() {
        let mut g = Transition::at_rest(0.0);
        g.set_setpoint(1.0, 1.0, 2.0);
        assert_eq!(g.eval(0.5, 2.0), [0.0, 0.0, 0.0, 0.0]);
        let s = g.eval(1.0, 2.0);
        assert!(s.iter().all(|v| v.abs() < 1e-12));
        let e = g.eval(3.0 - 1e-9, 2.0);
        assert!((e[0] - 1.0).abs() < 1e-9 && e[1].abs() < 1e-6);
        // Derivatives are the derivatives: finite differences agree.
        let h = 1e-6;
        for t in [1.3, 2.0, 2.7] {
            let (a, b, c) = (g.eval(t - h, 2.0), g.eval(t, 2.0), g.eval(t + h, 2.0));
            for k in 0..3 {
                let fd = (c[k] - a[k]) / (2.0 * h);
                assert!(
                    (fd - b[k + 1]).abs() < 1e-5 * (1.0 + b[k + 1].abs()),
                    "t={t} k={k}"
                );
            }
        }
        // A new setpoint mid-transition keeps y*, y*', y*'' continuous.
        let before = g.eval(2.0, 2.0);
        g.set_setpoint(0.5, 2.0, 2.0);
        let after = g.eval(2.0, 2.0);
        for k in 0..4 {
            assert!((before[k] - after[k]).abs() < 1e-9, "k={k}");
        }
        assert!((g.eval(4.5, 2.0)[0] - 0.5).abs() < 1e-12);
    }
}
