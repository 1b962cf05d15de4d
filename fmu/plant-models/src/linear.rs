//! The paper's linear 2x2 plant (Example 1) with exact zero-order-hold discretisation.
//!
//! ```text
//! y1 = s^3 / ((s+0.01)(s+0.1)(s-1) s) · u1
//! y2 = (s+1) / ((s+0.003)(s-0.03)(s+0.3)(s+3)) · u1 + s^2 / ((s+0.004)(s+0.04)(s-0.4)(s+4)) · u2
//! ```
//!
//! **Realisation.** The factor `s` common to the numerator and denominator of `y1/u1` is
//! cancelled: `G11 = s^2 / ((s+0.01)(s+0.1)(s-1))`. A realisation that kept it would carry an
//! extra mode at s = 0 that is either uncontrollable or unobservable; it changes nothing from a
//! zero initial state but would let a nonzero initial state put a constant offset on `y1` that no
//! input can remove, which is not in the transfer matrix. The state-space model is therefore the
//! minimal one: each of the three nonzero entries G11 (3 states), G21 (4), G22 (4) in controller
//! canonical form (the convention of `scipy.signal.tf2ss`: `A` companion with the negated
//! denominator coefficients in its first row, `B = e1`, `C` = numerator coefficients), stacked
//! block-diagonally, 11 states in all. Since the three entries have pairwise distinct poles, the
//! McMillan degree of the transfer matrix is 3 + 4 + 4 = 11 and the stacked realisation is
//! minimal. State order: `x[0..3]` G11 (driven by u1), `x[3..7]` G21 (u1), `x[7..11]` G22 (u2).
//!
//! Every entry is strictly proper (numerator degree < denominator degree), so `D = 0` and
//! `y = C x`. Relative degrees: 1 for `y1/u1`, 3 for `y2/u1`, 2 for `y2/u2` (hence the paper's
//! ultra-local orders n1 = 1, n2 = 2).
//!
//! **Discretisation.** For a step of length `h` with `u` held constant the update
//! `x <- Ad x + Bd u` is exact, with `[[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] h)` (Padé
//! scaling and squaring, nalgebra's `exp`). The pair `(Ad, Bd)` is cached for the last `h`
//! (compared bit for bit), so a fixed step costs one matrix-vector product.

use crate::{check_step_args, Plant};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Number of states of the minimal realisation.
pub const N_STATES: usize = 11;
/// Number of inputs (u1, u2).
pub const N_INPUTS: usize = 2;
/// Number of outputs (y1, y2).
pub const N_OUTPUTS: usize = 2;

/// State matrix type (11 x 11).
pub type MatA = SMatrix<f64, N_STATES, N_STATES>;
/// Input matrix type (11 x 2).
pub type MatB = SMatrix<f64, N_STATES, N_INPUTS>;
/// Output matrix type (2 x 11).
pub type MatC = SMatrix<f64, N_OUTPUTS, N_STATES>;

/// Parameters of [`Linear2x2`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Linear2x2Params {
    /// Initial state of the minimal realisation (11 values, see the module docs; default 0).
    pub x0: Vec<f64>,
}

impl Default for Linear2x2Params {
    fn default() -> Self {
        Self {
            x0: vec![0.0; N_STATES],
        }
    }
}

/// Polynomial product, coefficients highest power first.
fn poly_mul(p: &[f64], q: &[f64]) -> Vec<f64> {
    let mut r = vec![0.0; p.len() + q.len() - 1];
    for (i, a) in p.iter().enumerate() {
        for (j, b) in q.iter().enumerate() {
            r[i + j] += a * b;
        }
    }
    r
}

/// Monic polynomial with the given roots, highest power first.
fn poly_from_roots(roots: &[f64]) -> Vec<f64> {
    roots
        .iter()
        .fold(vec![1.0], |acc, r| poly_mul(&acc, &[1.0, -r]))
}

/// Controller canonical form `(A, B, C, D)` of `num/den` (highest power first, `den` monic),
/// as in `scipy.signal.tf2ss`. Panics if the transfer function is improper.
fn tf2ss(num: &[f64], den: &[f64]) -> (Vec<Vec<f64>>, Vec<f64>, f64) {
    let n = den.len() - 1;
    assert!(num.len() <= den.len(), "improper transfer function");
    assert!(den[0] == 1.0, "denominator must be monic");
    let mut b = vec![0.0; den.len() - num.len()];
    b.extend_from_slice(num);
    let d = b[0];
    let mut a = vec![vec![0.0; n]; n];
    for j in 0..n {
        a[0][j] = -den[j + 1];
    }
    for i in 1..n {
        a[i][i - 1] = 1.0;
    }
    let c: Vec<f64> = (0..n).map(|j| b[j + 1] - d * den[j + 1]).collect();
    (a, c, d)
}

/// The continuous-time minimal realisation `(A, B, C)` of the paper's transfer matrix (`D = 0`).
pub fn continuous_realisation() -> (MatA, MatB, MatC) {
    // (numerator, denominator roots, input, output, first state)
    type Block = (Vec<f64>, Vec<f64>, usize, usize, usize);
    let blocks: [Block; 3] = [
        (vec![1.0, 0.0, 0.0], vec![-0.01, -0.1, 1.0], 0, 0, 0),
        (vec![1.0, 1.0], vec![-0.003, 0.03, -0.3, -3.0], 0, 1, 3),
        (vec![1.0, 0.0, 0.0], vec![-0.004, -0.04, 0.4, -4.0], 1, 1, 7),
    ];
    let mut a = MatA::zeros();
    let mut b = MatB::zeros();
    let mut c = MatC::zeros();
    for (num, roots, input, output, off) in blocks.iter() {
        let den = poly_from_roots(roots);
        let (ab, cb, d) = tf2ss(num, &den);
        assert!(d == 0.0, "every entry is strictly proper");
        let n = ab.len();
        for i in 0..n {
            for j in 0..n {
                a[(off + i, off + j)] = ab[i][j];
            }
            c[(*output, off + i)] = cb[i];
        }
        b[(*off, *input)] = 1.0;
    }
    (a, b, c)
}

/// Exact ZOH discretisation `(Ad, Bd)` of `(A, B)` for the step `h` s.
pub fn zoh(a: &MatA, b: &MatB, h: f64) -> (MatA, MatB) {
    let mut m = SMatrix::<f64, { N_STATES + N_INPUTS }, { N_STATES + N_INPUTS }>::zeros();
    m.fixed_view_mut::<N_STATES, N_STATES>(0, 0)
        .copy_from(&(a * h));
    m.fixed_view_mut::<N_STATES, N_INPUTS>(0, N_STATES)
        .copy_from(&(b * h));
    let e = m.exp();
    (
        e.fixed_view::<N_STATES, N_STATES>(0, 0).into_owned(),
        e.fixed_view::<N_STATES, N_INPUTS>(0, N_STATES).into_owned(),
    )
}

/// The paper's linear 2x2 plant (see the module docs): inputs u1, u2, outputs y1, y2.
#[derive(Clone, Debug)]
pub struct Linear2x2 {
    /// Continuous state matrix.
    a: MatA,
    /// Continuous input matrix.
    b: MatB,
    /// Output matrix.
    c: MatC,
    /// Initial state.
    x0: SVector<f64, N_STATES>,
    /// Current state.
    x: SVector<f64, N_STATES>,
    /// Current outputs `C x`.
    y: [f64; N_OUTPUTS],
    /// Current time in s.
    t: f64,
    /// Cached discretisation: (bits of h, Ad, Bd).
    cache: Option<(u64, MatA, MatB)>,
}

impl Default for Linear2x2 {
    fn default() -> Self {
        Self::new(&Linear2x2Params::default()).expect("default parameters are valid")
    }
}

impl Linear2x2 {
    /// The plant with initial state `params.x0`; error if it does not have 11 finite values.
    pub fn new(params: &Linear2x2Params) -> Result<Self, crate::ParamError> {
        if params.x0.len() != N_STATES {
            return Err(crate::ParamError(format!(
                "linear2x2: x0 must have {N_STATES} values, got {}",
                params.x0.len()
            )));
        }
        if !params.x0.iter().all(|v| v.is_finite()) {
            return Err(crate::ParamError("linear2x2: x0 must be finite".into()));
        }
        let (a, b, c) = continuous_realisation();
        let x0 = SVector::<f64, N_STATES>::from_column_slice(&params.x0);
        let mut s = Self {
            a,
            b,
            c,
            x0,
            x: x0,
            y: [0.0; N_OUTPUTS],
            t: 0.0,
            cache: None,
        };
        s.update_outputs();
        Ok(s)
    }

    /// Recomputes `y = C x`.
    fn update_outputs(&mut self) {
        let y = self.c * self.x;
        self.y = [y[0], y[1]];
    }

    /// Continuous state matrix `A` (11 x 11).
    pub fn a(&self) -> &MatA {
        &self.a
    }

    /// Continuous input matrix `B` (11 x 2).
    pub fn b(&self) -> &MatB {
        &self.b
    }

    /// Output matrix `C` (2 x 11).
    pub fn c(&self) -> &MatC {
        &self.c
    }

    /// Overwrites the current state (11 values; outputs are recomputed, time unchanged).
    pub fn set_state(&mut self, x: &[f64]) {
        assert_eq!(x.len(), N_STATES, "linear2x2 state has {N_STATES} values");
        self.x = SVector::<f64, N_STATES>::from_column_slice(x);
        self.update_outputs();
    }

    /// Sets the time in s (used when restoring a saved state).
    pub fn set_time(&mut self, t: f64) {
        self.t = t;
    }
}

impl Plant for Linear2x2 {
    fn n_inputs(&self) -> usize {
        N_INPUTS
    }
    fn n_outputs(&self) -> usize {
        N_OUTPUTS
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn outputs(&self) -> &[f64] {
        &self.y
    }
    fn state(&self) -> &[f64] {
        self.x.as_slice()
    }
    fn step(&mut self, u: &[f64], h: f64) {
        check_step_args(u, N_INPUTS, h);
        if h == 0.0 {
            return;
        }
        let bits = h.to_bits();
        if self.cache.as_ref().map(|c| c.0) != Some(bits) {
            let (ad, bd) = zoh(&self.a, &self.b, h);
            self.cache = Some((bits, ad, bd));
        }
        let (_, ad, bd) = self.cache.as_ref().expect("cache was just filled");
        let uv = SVector::<f64, N_INPUTS>::new(u[0], u[1]);
        self.x = ad * self.x + bd * uv;
        self.t += h;
        self.update_outputs();
    }
    fn reset(&mut self) {
        self.x = self.x0;
        self.t = 0.0;
        self.update_outputs();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Complex;

    type C64 = Complex<f64>;

    /// The paper's transfer matrix entries evaluated directly at `s` (with the s^3/(... s) form).
    fn g_paper(s: C64) -> [[C64; 2]; 2] {
        let one = C64::new(1.0, 0.0);
        let g11 = s * s * s / ((s + 0.01) * (s + 0.1) * (s - one) * s);
        let g21 = (s + 1.0) / ((s + 0.003) * (s - 0.03) * (s + 0.3) * (s + 3.0));
        let g22 = s * s / ((s + 0.004) * (s + 0.04) * (s - 0.4) * (s + 4.0));
        [[g11, C64::new(0.0, 0.0)], [g21, g22]]
    }

    /// `C (sI - A)^-1 B` of the realisation.
    fn g_ss(p: &Linear2x2, s: C64) -> [[C64; 2]; 2] {
        let a = p.a().map(|v| C64::new(v, 0.0));
        let b = p.b().map(|v| C64::new(v, 0.0));
        let c = p.c().map(|v| C64::new(v, 0.0));
        let m = MatA::identity().map(|v| C64::new(v, 0.0)) * s - a;
        let x = m.lu().solve(&b).expect("s is not a pole");
        let g = c * x;
        [[g[(0, 0)], g[(0, 1)]], [g[(1, 0)], g[(1, 1)]]]
    }

    #[test]
    fn realisation_matches_transfer_matrix() {
        let p = Linear2x2::default();
        for w in [1e-4, 3e-3, 0.02, 0.5, 1.0, 2.0, 10.0, 300.0] {
            for s in [C64::new(0.0, w), C64::new(0.05, w)] {
                let gp = g_paper(s);
                let gs = g_ss(&p, s);
                for i in 0..2 {
                    for j in 0..2 {
                        let err = (gp[i][j] - gs[i][j]).norm();
                        let scale = gp[i][j].norm().max(1e-12);
                        assert!(
                            err <= 1e-9 * scale,
                            "G[{i}][{j}]({s}) {} vs {}",
                            gp[i][j],
                            gs[i][j]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn poles_are_the_papers() {
        let p = Linear2x2::default();
        let mut ev: Vec<f64> = p
            .a()
            .complex_eigenvalues()
            .iter()
            .map(|z| {
                assert!(z.im.abs() < 1e-9, "all poles are real");
                z.re
            })
            .collect();
        ev.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let mut expected = vec![
            -0.01, -0.1, 1.0, -0.003, 0.03, -0.3, -3.0, -0.004, -0.04, 0.4, -4.0,
        ];
        expected.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(ev.len(), 11, "minimal: no pole at s = 0");
        for (e, x) in ev.iter().zip(&expected) {
            assert!((e - x).abs() < 1e-9 * x.abs().max(1.0), "{e} vs {x}");
        }
    }

    #[test]
    fn markov_parameters_give_relative_degrees() {
        let p = Linear2x2::default();
        let (a, b, c) = (p.a(), p.b(), p.c());
        let m0 = c * b;
        let m1 = c * a * b;
        let m2 = c * a * a * b;
        // y1/u1: relative degree 1, leading coefficient 1.
        assert_eq!(m0[(0, 0)], 1.0);
        // y2/u2: relative degree 2; y2/u1: relative degree 3.
        assert_eq!(m0[(1, 1)], 0.0);
        assert_eq!(m1[(1, 1)], 1.0);
        assert_eq!(m0[(1, 0)], 0.0);
        assert_eq!(m1[(1, 0)], 0.0);
        assert_eq!(m2[(1, 0)], 1.0);
        // No coupling from u2 to y1.
        for m in [m0, m1, m2] {
            assert_eq!(m[(0, 1)], 0.0);
        }
    }

    #[test]
    fn dc_gains() {
        // G(0) = -C A^-1 B: G11(0) = G22(0) = 0 (zeros at s = 0), G21(0) = 1/(0.003 (-0.03) 0.3 3).
        let p = Linear2x2::default();
        let x = p
            .a()
            .lu()
            .solve(p.b())
            .expect("A is invertible (no pole at 0)");
        let g0 = -(p.c() * x);
        let g21 = 1.0 / (0.003 * -0.03 * 0.3 * 3.0);
        assert!(g0[(0, 0)].abs() < 1e-9);
        assert!(g0[(1, 1)].abs() < 1e-9);
        assert_eq!(g0[(0, 1)], 0.0);
        assert!(
            (g0[(1, 0)] - g21).abs() < 1e-9 * g21.abs(),
            "{}",
            g0[(1, 0)]
        );
    }

    #[test]
    fn zoh_is_exact_under_halving() {
        let u = [0.7, -1.3];
        let x0: Vec<f64> = (0..N_STATES).map(|i| 0.1 * i as f64 - 0.4).collect();
        let params = Linear2x2Params { x0 };
        for h in [0.001f64, 0.01, 0.1, 0.37, 1.0] {
            let mut a = Linear2x2::new(&params).unwrap();
            let mut b = a.clone();
            let n = (2.0 / h).round() as usize;
            for _ in 0..n {
                a.step(&u, h);
                b.step(&u, h / 2.0);
                b.step(&u, h / 2.0);
            }
            let scale = a.state().iter().fold(1.0f64, |m, v| m.max(v.abs()));
            for (xa, xb) in a.state().iter().zip(b.state()) {
                assert!((xa - xb).abs() <= 1e-9 * scale, "h={h}: {xa} vs {xb}");
            }
        }
    }

    #[test]
    fn zoh_matches_fine_rk4() {
        let u = SVector::<f64, 2>::new(0.5, 2.0);
        let mut p = Linear2x2::default();
        let (a, b) = (*p.a(), *p.b());
        let f = |x: &SVector<f64, N_STATES>| a * x + b * u;
        let mut x = SVector::<f64, N_STATES>::zeros();
        let dt = 1e-4;
        for _ in 0..30_000 {
            let k1 = f(&x);
            let k2 = f(&(x + k1 * (dt / 2.0)));
            let k3 = f(&(x + k2 * (dt / 2.0)));
            let k4 = f(&(x + k3 * dt));
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
        }
        for _ in 0..30 {
            p.step(&[0.5, 2.0], 0.1);
        }
        assert!((p.time() - 3.0).abs() < 1e-12);
        for (xz, xr) in p.state().iter().zip(x.iter()) {
            // RK4 error at dt = 1e-4 with |lambda| <= 4: about (4 dt)^4 / 120 per unit time.
            assert!((xz - xr).abs() <= 1e-10 * xr.abs().max(1.0), "{xz} vs {xr}");
        }
    }

    #[test]
    fn cache_follows_step_length() {
        let mut a = Linear2x2::default();
        let mut b = Linear2x2::default();
        // Alternate step lengths: the cache must be refreshed each time.
        for k in 0..10 {
            let h = if k % 2 == 0 { 0.1 } else { 0.25 };
            a.step(&[1.0, 1.0], h);
        }
        for _ in 0..5 {
            b.step(&[1.0, 1.0], 0.35);
        }
        for (xa, xb) in a.state().iter().zip(b.state()) {
            assert!((xa - xb).abs() <= 1e-9 * xb.abs().max(1.0));
        }
        assert!((a.time() - b.time()).abs() < 1e-12);
    }

    #[test]
    fn initial_state_and_reset() {
        let mut x0 = vec![0.0; N_STATES];
        x0[0] = 2.0; // G11 = s^2/den: C row = [1, 0, 0], so y1 = x[0]
        x0[5] = -1.0; // a G21 state: does not reach y1
        let mut p = Linear2x2::new(&Linear2x2Params { x0: x0.clone() }).unwrap();
        let c = *p.c();
        let y1: f64 = (0..N_STATES).map(|j| c[(0, j)] * x0[j]).sum();
        assert_eq!(p.outputs()[0], y1);
        assert_eq!(y1, 2.0);
        p.step(&[1.0, 0.0], 0.5);
        assert_ne!(p.state(), &x0[..]);
        p.reset();
        assert_eq!(p.state(), &x0[..]);
        assert_eq!(p.time(), 0.0);
        assert_eq!(p.outputs()[0], y1);
    }

    #[test]
    fn zero_step_is_identity_and_bad_params_rejected() {
        let mut p = Linear2x2::default();
        p.step(&[1.0, 1.0], 0.2);
        let x = p.state().to_vec();
        p.step(&[5.0, 5.0], 0.0);
        assert_eq!(p.state(), &x[..]);
        assert!(Linear2x2::new(&Linear2x2Params { x0: vec![0.0; 4] }).is_err());
        assert!(Linear2x2::new(&Linear2x2Params {
            x0: vec![f64::NAN; 11]
        })
        .is_err());
    }

    #[test]
    #[should_panic(expected = "expected 2 inputs")]
    fn wrong_input_length_panics() {
        Linear2x2::default().step(&[1.0], 0.1);
    }
}
