//! The Jacobi family of algebraic differentiators as continuous-time kernels.
//!
//! Conventions (those of Mboup, Join & Fliess 2009 and of the AlgDiff package): the kernel is a
//! function of the *age* `t` in `[0, T]` (0 = newest sample, T = oldest). With τ = 1 - 2t/T the
//! smoothing kernel is
//!
//! g(t) = 2/T · Σ_{i=0}^{N} P_i^{(κ,μ)}(θ) / h_i · w(τ) P_i^{(κ,μ)}(τ),  w(τ) = (1-τ)^κ (1+τ)^μ,
//!
//! so κ weighs the newest end and μ the oldest, θ ∈ [-1, 1] is the evaluation point (θ = 1: the
//! newest instant, delay-free) and h_i is the squared norm of P_i. The estimate of the n-th
//! derivative is ∫_0^T g^{(n)}(t) y(now - t) dt, which needs min(κ, μ) > n - 1 so that the
//! boundary terms of the n integrations by parts vanish.

use super::special::{
    beta, binomial, factorial, gamma, jacobi, jacobi_largest_root, IncompleteBeta,
};
use super::EstimatorError;
use alloc::vec::Vec;

/// Highest derivative order the estimators support.
pub const MAX_ORDER: usize = 5;
/// Highest truncation order N supported (beyond it the kernels lose accuracy in f64).
pub const MAX_TRUNCATION: usize = 8;

/// Where in the window the estimate is evaluated.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "value")]
pub enum Theta {
    /// θ = 1: estimate at the newest sample (extrapolating, no delay; needs N >= 1 to be exact).
    DelayFree,
    /// θ = largest root of P_{N+1}^{(κ,μ)}: small delay, one degree of exactness more.
    MinimalDelay,
    /// A given θ in [-1, 1] (1 = newest, -1 = oldest end of the window).
    Given(f64),
}

/// How the window length is chosen.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Window {
    /// Window length T in seconds.
    Length(f64),
    /// Desired cutoff frequency ω_c in rad/s; T is derived from it (rounded down to whole samples).
    Cutoff(f64),
}

/// One member of the Jacobi family: (κ, μ, N, θ, window).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct KernelSpec {
    /// κ: weight exponent at the newest end of the window (AlgDiff's `alpha`), > n - 1.
    pub kappa: f64,
    /// μ: weight exponent at the oldest end of the window (AlgDiff's `beta`), > n - 1.
    pub mu: f64,
    /// N: truncation order of the Jacobi expansion (0 = plain weighted mean of the derivative).
    #[serde(rename = "N")]
    pub n_trunc: usize,
    /// θ: evaluation point in the window.
    pub theta: Theta,
    /// T (s) or ω_c (rad/s).
    pub window: Window,
}

impl KernelSpec {
    /// The paper's kernel for the n-th derivative (§3: polynomial of degree n fitted by least
    /// squares over the window): κ = μ = n, N = 0. For n = 1 this is the least-squares slope
    /// (6/T³)∫(2τ - T) y dτ and its smoothing weight 6τ(T-τ)/T³; for n = 2 the kernel
    /// (60/T⁵)∫(6τ² - 6Tτ + T²) y dτ and the weight 30τ²(T-τ)²/T⁵.
    pub fn paper(n: usize, window_s: f64) -> Self {
        KernelSpec {
            kappa: n as f64,
            mu: n as f64,
            n_trunc: 0,
            theta: Theta::MinimalDelay,
            window: Window::Length(window_s),
        }
    }

    /// A kernel by name: `"paper1"`, `"paper2"` (the paper's first- and second-derivative
    /// kernels), or `"delay_free2"` (κ = μ = 2, N = 1, θ = 1).
    pub fn by_name(name: &str, window_s: f64) -> Option<Self> {
        match name {
            "paper1" => Some(Self::paper(1, window_s)),
            "paper2" => Some(Self::paper(2, window_s)),
            "delay_free2" => Some(KernelSpec {
                kappa: 2.0,
                mu: 2.0,
                n_trunc: 1,
                theta: Theta::DelayFree,
                window: Window::Length(window_s),
            }),
            _ => None,
        }
    }
}

/// A validated continuous-time kernel with its derived constants.
#[derive(Clone, Debug)]
pub struct Kernel {
    spec: KernelSpec,
    /// T (s): window length actually used.
    window: f64,
    /// θ actually used.
    theta: f64,
    /// Whether θ is a root of P_{N+1} (raises the degree of exactness by one).
    theta_is_root: bool,
    /// Coefficients P_i(θ)/h_i, i = 0..=N.
    coef: Vec<f64>,
    /// What [`Kernel::integral`] needs that does not depend on t, computed once.
    primitive: Primitive,
}

/// The t-independent parts of G(t) = Σ_i coef_i lead_i Σ_{k<=i} (-1)^k c_ik B_x(a+k+1, b+1).
#[derive(Clone, Debug)]
struct Primitive {
    /// lead_i = Γ(a+i+1) / (i! Γ(a+b+i+1)).
    lead: Vec<f64>,
    /// (-1)^k c_ik = (-1)^k C(i,k) Γ(a+b+i+k+1) / Γ(a+k+1), row i, k = 0..=i.
    terms: Vec<Vec<f64>>,
    /// x ↦ I_x(a+k+1, b+1) and B(a+k+1, b+1), k = 0..=N.
    beta: Vec<(IncompleteBeta, f64)>,
}

impl Primitive {
    fn new(a: f64, b: f64, n: usize) -> Self {
        Primitive {
            lead: (0..=n)
                .map(|i| {
                    let fi = i as f64;
                    gamma(a + fi + 1.0) / (factorial(i) * gamma(a + b + fi + 1.0))
                })
                .collect(),
            terms: (0..=n)
                .map(|i| {
                    let fi = i as f64;
                    (0..=i)
                        .map(|k| {
                            let fk = k as f64;
                            let ck =
                                binomial(i, k) * gamma(a + b + fi + fk + 1.0) / gamma(a + fk + 1.0);
                            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                            sign * ck
                        })
                        .collect()
                })
                .collect(),
            beta: (0..=n)
                .map(|k| {
                    let (p, q) = (a + k as f64 + 1.0, b + 1.0);
                    (IncompleteBeta::new(p, q), beta(p, q))
                })
                .collect(),
        }
    }
}

fn check_finite(name: &'static str, v: f64) -> Result<(), EstimatorError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(EstimatorError::new(name, v, "a finite number"))
    }
}

impl Kernel {
    /// Build and validate a kernel for derivatives up to `max_order`, sampled every `ts` seconds
    /// (`ts` is needed to round a window derived from a cutoff to whole samples).
    pub fn new(spec: KernelSpec, max_order: usize, ts: f64) -> Result<Self, EstimatorError> {
        check_finite("Ts", ts)?;
        if ts <= 0.0 {
            return Err(EstimatorError::new("Ts", ts, "> 0 s"));
        }
        if max_order > MAX_ORDER {
            return Err(EstimatorError::new("order", max_order as f64, "0..=5"));
        }
        check_finite("kappa", spec.kappa)?;
        check_finite("mu", spec.mu)?;
        let lower = max_order as f64 - 1.0;
        if spec.kappa <= lower || spec.kappa > 50.0 {
            return Err(EstimatorError::range("kappa", spec.kappa, lower, max_order));
        }
        if spec.mu <= lower || spec.mu > 50.0 {
            return Err(EstimatorError::range("mu", spec.mu, lower, max_order));
        }
        if spec.n_trunc > MAX_TRUNCATION {
            return Err(EstimatorError::new("N", spec.n_trunc as f64, "0..=8"));
        }
        let (a, b, n) = (spec.kappa, spec.mu, spec.n_trunc);
        let (theta, theta_is_root) = match spec.theta {
            Theta::DelayFree => (1.0, false),
            Theta::MinimalDelay if n == 0 => (0.0, false),
            Theta::MinimalDelay => (jacobi_largest_root(n + 1, a, b), true),
            Theta::Given(th) => {
                check_finite("theta", th)?;
                if !(-1.0..=1.0).contains(&th) {
                    return Err(EstimatorError::new("theta", th, "[-1, 1]"));
                }
                (th, false)
            }
        };
        let coef = (0..=n)
            .map(|i| jacobi(i, a, b, theta) / jacobi_norm(a, b, i))
            .collect();
        let mut k = Kernel {
            spec,
            window: f64::NAN,
            theta,
            theta_is_root,
            coef,
            primitive: Primitive::new(a, b, n),
        };
        k.window = match spec.window {
            Window::Length(t) => {
                check_finite("window", t)?;
                if t < ts {
                    return Err(EstimatorError::new(
                        "window",
                        t,
                        "at least one sampling period Ts",
                    ));
                }
                t
            }
            Window::Cutoff(wc) => {
                check_finite("cutoff", wc)?;
                if wc <= 0.0 {
                    return Err(EstimatorError::new("cutoff", wc, "> 0 rad/s"));
                }
                let t = libm::floor(k.cutoff_constant() / wc / ts) * ts;
                if t < ts {
                    return Err(EstimatorError::new(
                        "cutoff",
                        wc,
                        "low enough that the derived window spans at least one sampling period",
                    ));
                }
                t
            }
        };
        Ok(k)
    }

    /// The specification this kernel was built from.
    pub fn spec(&self) -> &KernelSpec {
        &self.spec
    }
    /// T (s): the window length.
    pub fn window(&self) -> f64 {
        self.window
    }
    /// θ actually used (in [-1, 1]).
    pub fn theta(&self) -> f64 {
        self.theta
    }

    /// Delay δ (s) of the continuous estimator: the estimate at time t is exact for y(t - δ).
    pub fn delay(&self) -> f64 {
        if self.spec.n_trunc == 0 {
            (self.spec.kappa + 1.0) / (self.spec.kappa + self.spec.mu + 2.0) * self.window
        } else {
            (1.0 - self.theta) / 2.0 * self.window
        }
    }

    /// Degree of exactness γ for the n-th derivative: polynomials of degree <= γ are
    /// differentiated exactly at the delayed instant t - δ.
    pub fn degree_of_exactness(&self, n: usize) -> usize {
        if self.spec.n_trunc == 0 || self.theta_is_root {
            n + self.spec.n_trunc + 1
        } else {
            n + self.spec.n_trunc
        }
    }

    /// ω_c·T: the cutoff frequency times the window, from the amplitude-spectrum asymptotes
    /// (Kiltz & Rudolph 2013; same formula as AlgDiff).
    fn cutoff_constant(&self) -> f64 {
        let (a, b) = (self.spec.kappa, self.spec.mu);
        let kap = (b - a).abs();
        let mu = 1.0 + a.min(b);
        let sigma = if b >= a { 1.0 } else { -1.0 };
        let (mut r, mut s) = (0.0, 0.0);
        for i in 0..=self.spec.n_trunc {
            let fi = i as f64;
            let ci = (2.0 * mu + kap + 2.0 * fi - 1.0) * gamma(2.0 * mu + kap + fi - 1.0);
            let p = jacobi(i, mu - 1.0, mu + kap - 1.0, sigma * self.theta);
            r += ci / gamma(mu + kap + fi) * p;
            s += if i % 2 == 0 { 1.0 } else { -1.0 } * ci / gamma(mu + fi) * p;
        }
        // AlgDiff's convention: max(r, s) when κ = μ; when both are negative (possible for a
        // given θ far from the root) it has no meaning, and the larger magnitude is used.
        let q = if kap == 0.0 {
            let m = r.max(s);
            gamma(mu) * if m > 0.0 { m } else { r.abs().max(s.abs()) }
        } else {
            gamma(mu + kap) * r.abs()
        };
        libm::pow(q / gamma(mu + kap), 1.0 / mu)
    }

    /// ω_c (rad/s): cutoff frequency of the smoothing filter; above it the amplitude falls by
    /// 20·(min(κ, μ) + 1) dB per decade.
    pub fn cutoff(&self) -> f64 {
        self.cutoff_constant() / self.window
    }

    /// g^{(n)}(t): the n-th derivative (with respect to the age t, s) of the smoothing kernel.
    /// Zero outside [0, T].
    pub fn eval(&self, t: f64, n: usize) -> f64 {
        let big_t = self.window;
        if !(0.0..=big_t).contains(&t) {
            return 0.0;
        }
        let tau = 1.0 - 2.0 * t / big_t;
        let (a, b) = (self.spec.kappa, self.spec.mu);
        let (an, bn) = (a - n as f64, b - n as f64);
        // Rodrigues: d^n/dτ^n [w_{a,b} P_i^{(a,b)}] = (-2)^n (i+n)!/i! w_{a-n,b-n} P_{i+n}^{(a-n,b-n)},
        // and d/dt = -2/T d/dτ, hence the factor 4^n / T^n.
        let w = weight(an, bn, tau);
        if w == 0.0 {
            return 0.0;
        }
        let mut sum = 0.0;
        for (i, c) in self.coef.iter().enumerate() {
            let rising = factorial(i + n) / factorial(i);
            sum += c * rising * jacobi(i + n, an, bn, tau);
        }
        libm::pow(4.0, n as f64) * 2.0 / libm::pow(big_t, n as f64 + 1.0) * sum * w
    }

    /// G(t) = ∫_0^t g(s) ds (t clamped to [0, T]); G(T) = 1. Exact, through the incomplete
    /// Beta function, so that per-interval integration of the kernel is exact.
    pub fn integral(&self, t: f64) -> f64 {
        let x = (t / self.window).clamp(0.0, 1.0);
        if x == 0.0 {
            return 0.0;
        }
        let (a, b) = (self.spec.kappa, self.spec.mu);
        // With u = t/T: w = 2^{a+b} u^a (1-u)^b and
        // P_i^{(a,b)}(1-2u) = Γ(a+i+1)/(i! Γ(a+b+i+1)) Σ_k C(i,k) Γ(a+b+i+k+1)/Γ(a+k+1) (-u)^k.
        // The incomplete Beta integrals B_x(a + k + 1, b + 1), k = 0..=N, each once: every
        // term i >= k uses the k-th.
        let pr = &self.primitive;
        let incomplete: Vec<(f64, f64)> = pr.beta.iter().map(|(ix, b)| (ix.eval(x), *b)).collect();
        let mut out = 0.0;
        for ((c, lead), terms) in self.coef.iter().zip(&pr.lead).zip(&pr.terms) {
            let mut inner = 0.0;
            for (term, (ix, bpq)) in terms.iter().zip(&incomplete) {
                inner += term * ix * bpq;
            }
            out += c * lead * inner;
        }
        2.0 * libm::pow(2.0, a + b) * out
    }
}

/// (1-τ)^a (1+τ)^b on [-1, 1], 0 outside; 0^0 = 1.
fn weight(a: f64, b: f64, tau: f64) -> f64 {
    if !(-1.0..=1.0).contains(&tau) {
        return 0.0;
    }
    // A negative exponent makes the weight infinite at an end; the end point then carries no
    // mass (the same convention as AlgDiff), and rules that sample it are refused upstream.
    if (a < 0.0 || b < 0.0) && (tau <= -1.0 || tau >= 1.0) {
        return 0.0;
    }
    pow0(1.0 - tau, a) * pow0(1.0 + tau, b)
}

fn pow0(x: f64, e: f64) -> f64 {
    if e == 0.0 {
        1.0
    } else if x <= 0.0 {
        if e > 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    } else {
        libm::pow(x, e)
    }
}

/// Squared norm h_i = ∫_{-1}^{1} w (P_i^{(a,b)})² dτ.
fn jacobi_norm(a: f64, b: f64, i: usize) -> f64 {
    let fi = i as f64;
    libm::pow(2.0, a + b + 1.0) * gamma(fi + a + 1.0) * gamma(fi + b + 1.0)
        / (factorial(i) * (2.0 * fi + a + b + 1.0) * gamma(fi + a + b + 1.0))
}
