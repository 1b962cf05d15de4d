//! Special functions the kernels need: Gamma, Jacobi polynomials and their largest root, and the
//! incomplete Beta integral. Written against `libm` so that the crate builds without `std`.

/// Gamma function Γ(x) for the positive arguments used here.
pub fn gamma(x: f64) -> f64 {
    libm::tgamma(x)
}

/// ln Γ(x) for x > 0.
pub fn ln_gamma(x: f64) -> f64 {
    libm::lgamma(x)
}

/// Binomial coefficient C(n, k) for small integers, exact in f64 up to n ≈ 50.
pub fn binomial(n: usize, k: usize) -> f64 {
    if k > n {
        return 0.0;
    }
    let k = k.min(n - k);
    let mut c = 1.0;
    for i in 0..k {
        c = c * (n - i) as f64 / (i + 1) as f64;
    }
    c
}

/// n! as f64.
pub fn factorial(n: usize) -> f64 {
    (1..=n).fold(1.0, |acc, i| acc * i as f64)
}

/// Jacobi polynomial P_n^{(a,b)}(x), standard normalisation P_n(1) = C(n+a, n), by the
/// three-term recurrence (stable on [-1, 1]).
pub fn jacobi(n: usize, a: f64, b: f64, x: f64) -> f64 {
    if n == 0 {
        return 1.0;
    }
    let mut p0 = 1.0;
    let mut p1 = 0.5 * (a - b + (a + b + 2.0) * x);
    for k in 1..n {
        let k = k as f64;
        let c = 2.0 * k + a + b;
        let a1 = 2.0 * (k + 1.0) * (k + a + b + 1.0) * c;
        let a2 = (c + 1.0) * (a * a - b * b);
        let a3 = c * (c + 1.0) * (c + 2.0);
        let a4 = 2.0 * (k + a) * (k + b) * (c + 2.0);
        let p2 = ((a2 + a3 * x) * p1 - a4 * p0) / a1;
        p0 = p1;
        p1 = p2;
    }
    p1
}

/// d/dx P_n^{(a,b)}(x) = (n+a+b+1)/2 · P_{n-1}^{(a+1,b+1)}(x).
fn jacobi_derivative(n: usize, a: f64, b: f64, x: f64) -> f64 {
    if n == 0 {
        0.0
    } else {
        0.5 * (n as f64 + a + b + 1.0) * jacobi(n - 1, a + 1.0, b + 1.0, x)
    }
}

/// Largest root of P_n^{(a,b)} (n >= 1, a, b > -1). All roots are real, simple and in (-1, 1);
/// Newton's method started right of the largest root converges monotonically to it.
pub fn jacobi_largest_root(n: usize, a: f64, b: f64) -> f64 {
    let mut x = 1.0;
    for _ in 0..200 {
        let p = jacobi(n, a, b, x);
        let dp = jacobi_derivative(n, a, b, x);
        if dp == 0.0 {
            break;
        }
        let step = p / dp;
        x -= step;
        if step.abs() <= 1e-16 * x.abs().max(1e-300) {
            break;
        }
    }
    // One polishing step; monotone convergence means we never overshoot into a smaller root.
    let p = jacobi(n, a, b, x);
    let dp = jacobi_derivative(n, a, b, x);
    if dp != 0.0 {
        x -= p / dp;
    }
    x
}

/// Regularised incomplete Beta function I_x(a, b), a, b > 0, x in [0, 1], by the continued
/// fraction (modified Lentz), using the symmetry I_x(a,b) = 1 - I_{1-x}(b,a) for convergence.
pub fn beta_inc_regularized(a: f64, b: f64, x: f64) -> f64 {
    IncompleteBeta::new(a, b).eval(x)
}

/// I_x(a, b) for fixed (a, b) at many x: the Gamma functions, which do not depend on x, are
/// evaluated once.
#[derive(Clone, Copy, Debug)]
pub struct IncompleteBeta {
    a: f64,
    b: f64,
    /// ln Γ(a+b) - ln Γ(a) - ln Γ(b).
    ln_norm: f64,
}

impl IncompleteBeta {
    /// The function x ↦ I_x(a, b).
    pub fn new(a: f64, b: f64) -> Self {
        IncompleteBeta {
            a,
            b,
            ln_norm: ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b),
        }
    }

    /// I_x(a, b).
    pub fn eval(&self, x: f64) -> f64 {
        let (a, b) = (self.a, self.b);
        if x <= 0.0 {
            return 0.0;
        }
        if x >= 1.0 {
            return 1.0;
        }
        let ln_front = self.ln_norm + a * libm::log(x) + b * libm::log1p(-x);
        let front = libm::exp(ln_front);
        if x < (a + 1.0) / (a + b + 2.0) {
            front * beta_cf(a, b, x) / a
        } else {
            1.0 - front * beta_cf(b, a, 1.0 - x) / b
        }
    }
}

/// Continued fraction of the incomplete Beta function.
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let qab = a + b;
    let qap = a + 1.0;
    let qam = a - 1.0;
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..1000 {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-16 {
            break;
        }
    }
    h
}

/// Beta function B(a, b).
pub fn beta(a: f64, b: f64) -> f64 {
    libm::exp(ln_gamma(a) + ln_gamma(b) - ln_gamma(a + b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_matches_closed_forms() {
        // P_1^{(a,b)}(x) = (a+1) + (a+b+2)(x-1)/2
        let (a, b, x) = (0.7, 1.3, 0.2);
        assert!((jacobi(1, a, b, x) - ((a + 1.0) + (a + b + 2.0) * (x - 1.0) / 2.0)).abs() < 1e-14);
        // Legendre P_3(x) = (5x^3 - 3x)/2
        let x: f64 = 0.37;
        assert!((jacobi(3, 0.0, 0.0, x) - (5.0 * x.powi(3) - 3.0 * x) / 2.0).abs() < 1e-14);
        // P_n(1) = C(n+a, n)
        let v = jacobi(4, 2.0, 0.5, 1.0);
        assert!((v - binomial(6, 4)).abs() < 1e-12);
    }

    #[test]
    fn largest_root_of_legendre() {
        // P_2 = (3x^2-1)/2 -> 1/sqrt(3)
        assert!((jacobi_largest_root(2, 0.0, 0.0) - 1.0 / 3f64.sqrt()).abs() < 1e-15);
        let r = jacobi_largest_root(5, 1.5, 0.5);
        assert!(jacobi(5, 1.5, 0.5, r).abs() < 1e-12);
        assert!(r < 1.0 && r > 0.0);
    }

    #[test]
    fn incomplete_beta_against_polynomial_cases() {
        // I_x(1,1) = x ; I_x(2,1) = x^2 ; I_x(1,2) = 1-(1-x)^2
        for &x in &[0.1, 0.5, 0.93] {
            assert!((beta_inc_regularized(1.0, 1.0, x) - x).abs() < 1e-14);
            assert!((beta_inc_regularized(2.0, 1.0, x) - x * x).abs() < 1e-14);
            assert!(
                (beta_inc_regularized(1.0, 2.0, x) - (1.0 - (1.0 - x) * (1.0 - x))).abs() < 1e-14
            );
        }
        // I_x(2,2) = 3x^2 - 2x^3
        let x: f64 = 0.3;
        assert!(
            (beta_inc_regularized(2.0, 2.0, x) - (3.0 * x * x - 2.0 * x.powi(3))).abs() < 1e-14
        );
    }
}
