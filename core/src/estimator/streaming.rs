//! The streaming estimator: push one sample, read the estimates of every order from one window.
//!
//! Memory is fixed at construction; `push` allocates nothing. Before the window has been filled
//! the history is taken to be constant and equal to the first sample (the buffer is pre-filled
//! with it), so a controller starting up sees y_f = y(0) and zero derivatives that move smoothly
//! as real samples arrive; [`Estimator::is_warm`] tells when the window holds only real samples.
//!
//! Two evaluation engines give the same numbers (to rounding): the direct FIR (cost ∝ window)
//! and, for polynomial kernels (integer κ - n, μ - n), sliding power moments (cost independent
//! of the window). Moments are updated by a binomial shift; to stop rounding from accumulating,
//! two accumulators run staggered by one window and each restarts from zero every two windows,
//! so the one read has always summed at most 2L samples since its restart.

use super::discrete::{tap_count, Correction, Rule, Taps};
use super::kernel::{Kernel, KernelSpec};
use super::special::binomial;
use super::EstimatorError;
use alloc::vec;
use alloc::vec::Vec;

/// How the FIR sums are evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Evaluation {
    /// Sliding moments when the kernel is polynomial and the window long enough to gain.
    #[default]
    Auto,
    /// Always the direct dot product.
    Direct,
    /// Sliding moments, refused if the taps are not polynomial.
    SlidingMoments,
}

/// Everything that defines a streaming estimator (besides Ts).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EstimatorSpec {
    /// The kernel: (κ, μ, N, θ, window).
    pub kernel: KernelSpec,
    /// Highest derivative order estimated (all orders 0..=max_order come from one window).
    pub max_order: usize,
    /// Quadrature rule.
    pub rule: Rule,
    /// Discretisation correction.
    pub correction: Correction,
    /// Evaluation engine.
    #[serde(default)]
    pub evaluation: Evaluation,
}

impl EstimatorSpec {
    /// Paper kernel for derivatives up to n, mid-point rule, moment-corrected taps.
    pub fn paper(n: usize, window_s: f64) -> Self {
        EstimatorSpec {
            kernel: KernelSpec::paper(n, window_s),
            max_order: n,
            rule: Rule::MidPoint,
            correction: Correction::Moments,
            evaluation: Evaluation::Auto,
        }
    }
}

impl EstimatorSpec {
    /// Validate every setting for sampling period `ts` (s) and return the number of taps,
    /// computing none of them (O(1)). [`Estimator::new`] refuses what this refuses, and
    /// beyond it only [`Evaluation::SlidingMoments`] for taps that turn out not polynomial.
    pub fn check(&self, ts: f64) -> Result<usize, EstimatorError> {
        let kernel = Kernel::new(self.kernel, self.max_order, ts)?;
        let mut len = 0;
        for n in 0..=self.max_order {
            len = tap_count(&kernel, n, ts, self.rule, self.correction)?;
        }
        Ok(len)
    }
}

/// Returned by [`Estimator::push`] for a NaN or infinite sample; the estimator is unchanged.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NonFiniteSample;

/// The design of a streaming estimator: its taps and evaluation engine, fixed by its
/// [`EstimatorSpec`] and Ts.
#[derive(Clone, Debug)]
pub struct Design {
    taps: Vec<Taps>,
    len: usize,
    moments: Option<Moments>,
}

crate::plain_data! {
    /// The dynamic state of a streaming estimator: what a push changes. A push writes the new
    /// sample into the ring's spare slot and overwrites nothing else of it, so restoring the
    /// [`Head`] from before a push undoes the push (the FMU's redo of a sample).
    pub struct State {
        /// Where the window starts, and what was computed from it.
        pub head: Head,
        /// The samples.
        pub ring: Ring,
    }
}

crate::plain_data! {
    /// The part of an estimator's [`State`] that a push overwrites (small: no samples).
    pub struct Head {
        /// Where the newest sample is in the [`Ring`].
        pos: usize,
        /// Samples pushed since the reset (saturating).
        pushed: u64,
        /// The latest estimates, index = derivative order.
        out: Vec<f64>,
        /// The two accumulators of the sliding-moment engine (None with the direct FIR).
        acc: Option<[Accumulator; 2]>,
    }
}

crate::plain_data! {
    /// The samples of an estimator: a ring of window + 1 slots stored twice, so that the
    /// window is always the contiguous slice `buf[pos..pos + len]`, newest sample first, and
    /// the slot a push takes (the spare one) is outside the window it leaves.
    pub struct Ring {
        buf: Vec<f64>,
    }
}

impl Design {
    /// The design for sampling period `ts` (s); every setting is validated.
    pub fn new(spec: &EstimatorSpec, ts: f64) -> Result<Self, EstimatorError> {
        let kernel = Kernel::new(spec.kernel, spec.max_order, ts)?;
        let taps: Vec<Taps> = (0..=spec.max_order)
            .map(|n| Taps::new(&kernel, n, ts, spec.rule, spec.correction))
            .collect::<Result<_, _>>()?;
        let len = taps[0].len();
        let moments = match spec.evaluation {
            Evaluation::Direct => None,
            Evaluation::Auto => Moments::fit(&taps).ok().filter(|m| m.cost() * 2 < len * taps.len()),
            Evaluation::SlidingMoments => Some(Moments::fit(&taps).map_err(|why| match why {
                FitFail::TooShort(n) => EstimatorError::new(
                    "window",
                    kernel.window(),
                    &alloc::format!("at least {n} taps for sliding moments (this window gives {len}); or use evaluation = direct"),
                ),
                FitFail::NotPolynomial => EstimatorError::new(
                    "evaluation",
                    f64::NAN,
                    "direct or auto: sliding moments need polynomial taps (integer kappa - n and mu - n, no Simpson rule)",
                ),
            })?),
        };
        Ok(Design { taps, len, moments })
    }

    /// The state before the first push (allocates: make it once).
    pub fn initial_state(&self) -> State {
        State {
            head: Head {
                pos: 0,
                pushed: 0,
                out: vec![0.0; self.taps.len()],
                acc: self.moments.as_ref().map(|_| [Accumulator::EMPTY; 2]),
            },
            ring: Ring {
                buf: vec![0.0; 2 * (self.len + 1)],
            },
        }
    }

    /// Whether `s` is a state this design can continue from.
    pub fn is_valid(&self, s: &State) -> bool {
        self.is_valid_head(&s.head) && self.is_valid_ring(&s.ring)
    }

    /// Whether `h` is a head this design gives its states: a ring position inside the ring,
    /// as many estimates as orders, accumulator ages that its pushes reach.
    pub fn is_valid_head(&self, h: &Head) -> bool {
        let len = self.len;
        h.pos <= len
            && h.out.len() == self.taps.len()
            && h.acc.is_some() == self.moments.is_some()
            && h.acc.iter().flatten().all(|a| a.age <= 2 * len)
    }

    /// Whether `w` is a ring of this design's window with both copies of the ring equal.
    pub fn is_valid_ring(&self, w: &Ring) -> bool {
        let ring = self.len + 1;
        let (a, b) = w.buf.split_at(ring.min(w.buf.len()));
        w.buf.len() == 2 * ring && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
    }

    /// Taps of derivative order n (0 = denoised signal).
    pub fn taps(&self, n: usize) -> &Taps {
        &self.taps[n]
    }
    /// Window length in samples (number of taps).
    pub fn len(&self) -> usize {
        self.len
    }
    /// Never true: an estimator has at least one tap.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Highest derivative order estimated.
    pub fn max_order(&self) -> usize {
        self.taps.len() - 1
    }
    /// Delay (s) of the estimates (the same for every order of one kernel).
    pub fn delay(&self) -> f64 {
        self.taps[0].delay()
    }
    /// Whether the sliding-moment engine is in use.
    pub fn uses_sliding_moments(&self) -> bool {
        self.moments.is_some()
    }

    /// Push one sample into `s`. A NaN or infinite sample is refused and changes nothing.
    pub fn push(&self, s: &mut State, y: f64) -> Result<(), NonFiniteSample> {
        self.push_parts(&mut s.head, &mut s.ring, y)
    }

    /// Push one sample into a state held as its two parts (see [`State`]).
    pub fn push_parts(&self, h: &mut Head, w: &mut Ring, y: f64) -> Result<(), NonFiniteSample> {
        if !y.is_finite() {
            return Err(NonFiniteSample);
        }
        let (len, ring) = (self.len, self.len + 1);
        if h.pushed == 0 {
            w.buf.iter_mut().for_each(|v| *v = y);
            h.pos = 0;
            if let (Some(m), Some(acc)) = (&self.moments, h.acc.as_mut()) {
                m.start(acc, &w.buf[..len]);
            }
        } else {
            // The spare slot, just before the window; the oldest sample leaves the window
            // but stays in the ring until the next push.
            let new_pos = if h.pos == 0 { ring - 1 } else { h.pos - 1 };
            let oldest = w.buf[h.pos + len - 1];
            if let (Some(m), Some(acc)) = (&self.moments, h.acc.as_mut()) {
                m.push(acc, y, oldest);
            }
            w.buf[new_pos] = y;
            w.buf[new_pos + ring] = y;
            h.pos = new_pos;
        }
        h.pushed = h.pushed.saturating_add(1);
        let window = &w.buf[h.pos..h.pos + len];
        match (&self.moments, &h.acc) {
            (Some(m), Some(acc)) => m.evaluate(acc, window, &mut h.out),
            _ => {
                for (o, t) in h.out.iter_mut().zip(&self.taps) {
                    *o = t.apply(window);
                }
            }
        }
        Ok(())
    }
}

impl State {
    /// The latest estimates, index = derivative order. All zero before the first push.
    pub fn estimates(&self) -> &[f64] {
        self.head.estimates()
    }
    /// The current window, newest sample first.
    pub fn window(&self) -> &[f64] {
        self.ring.at(&self.head)
    }
    /// Forget every sample (back to the state before the first push); no allocation.
    pub fn reset(&mut self) {
        self.head.reset();
        self.ring.reset();
    }
}

impl Head {
    /// The latest estimates, index = derivative order. All zero before the first push.
    pub fn estimates(&self) -> &[f64] {
        &self.out
    }
    /// Samples pushed since the reset (saturating).
    pub fn pushed(&self) -> u64 {
        self.pushed
    }
    /// Back to the head before the first push; no allocation.
    pub fn reset(&mut self) {
        self.pushed = 0;
        self.pos = 0;
        self.out.iter_mut().for_each(|v| *v = 0.0);
        if let Some(acc) = self.acc.as_mut() {
            *acc = [Accumulator::EMPTY; 2];
        }
    }
}

impl Ring {
    /// The window that head `h` points at, newest sample first (empty if `h` and this ring
    /// are not of one design).
    pub fn at(&self, h: &Head) -> &[f64] {
        let len = (self.buf.len() / 2).saturating_sub(1);
        self.buf.get(h.pos..h.pos + len).unwrap_or(&[])
    }
    /// Every sample forgotten; no allocation.
    pub fn reset(&mut self) {
        self.buf.iter_mut().for_each(|v| *v = 0.0);
    }
}

/// A streaming algebraic estimator of y, y', ..., y^(max_order): its [`Design`] and its
/// [`State`]. The design's methods (`len`, `taps`, `delay`, ...) are reached through `Deref`.
#[derive(Clone, Debug)]
pub struct Estimator {
    design: Design,
    state: State,
}

impl core::ops::Deref for Estimator {
    type Target = Design;
    fn deref(&self) -> &Design {
        &self.design
    }
}

impl Estimator {
    /// Build the estimator for sampling period `ts` (s); every setting is validated.
    pub fn new(spec: &EstimatorSpec, ts: f64) -> Result<Self, EstimatorError> {
        let design = Design::new(spec, ts)?;
        let state = design.initial_state();
        Ok(Estimator { design, state })
    }

    /// True once the window holds only real samples (no start-up padding).
    pub fn is_warm(&self) -> bool {
        self.state.head.pushed >= self.design.len as u64
    }
    /// The latest estimates, index = derivative order. All zero before the first push.
    pub fn estimates(&self) -> &[f64] {
        self.state.estimates()
    }
    /// The current window, newest sample first.
    pub fn window(&self) -> &[f64] {
        self.state.window()
    }
    /// The design (taps and engine).
    pub fn design(&self) -> &Design {
        &self.design
    }
    /// The dynamic state.
    pub fn state(&self) -> &State {
        &self.state
    }
    /// Continue from `s` (a state of an identically designed estimator); refused, and nothing
    /// changed, if this design cannot continue from it.
    pub fn set_state(&mut self, s: &State) -> Result<(), InvalidState> {
        if !self.design.is_valid(s) {
            return Err(InvalidState);
        }
        self.state.clone_from(s);
        Ok(())
    }

    /// Forget every sample (back to the state after construction).
    pub fn reset(&mut self) {
        self.state.reset();
    }

    /// Push one sample and return the estimates (index = derivative order). A NaN or infinite
    /// sample is refused and changes nothing.
    pub fn push(&mut self, y: f64) -> Result<&[f64], NonFiniteSample> {
        self.design.push(&mut self.state, y)?;
        Ok(&self.state.head.out)
    }
}

/// Returned by [`Estimator::set_state`] for a state its design cannot continue from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InvalidState;

/// One moment accumulator: M_k = Σ_j x_j^k (y_j - offset) over the samples since its restart.
/// The offset (the first sample after a restart) keeps a large constant level out of the
/// moments, where it would cost digits; it is added back through the taps' sums.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
struct Accumulator {
    m: [f64; K_MAX],
    age: usize,
    offset: f64,
}

impl Accumulator {
    const EMPTY: Accumulator = Accumulator {
        m: [0.0; K_MAX],
        age: 0,
        offset: 0.0,
    };
}

/// Most moments the engine keeps (polynomial degree 8).
const K_MAX: usize = 9;

/// Sliding power moments in the centred, scaled age x_j = (j - c)/h ∈ [-1, 1].
#[derive(Clone, Debug)]
struct Moments {
    /// Number of moments (polynomial degree + 1).
    k: usize,
    len: usize,
    /// One row per derivative order: how its estimate is read from the moments.
    orders: Vec<OrderRow>,
    /// shift[k][r] = C(k, r) δ^{k-r}, δ = 1/h: (x + δ)^k = Σ_r shift[k][r] x^r.
    shift: [[f64; K_MAX]; K_MAX],
    /// x_0^k (newest) and x_{L-1}^k (oldest).
    x_new: [f64; K_MAX],
    x_old: [f64; K_MAX],
}

/// The taps of one derivative order in the moment representation.
#[derive(Clone, Copy, Debug)]
struct OrderRow {
    /// Taps = Σ_k coef[k] x^k on the interior (+ `ends`).
    coef: [f64; K_MAX],
    /// Σ_j p(x_j): sum of the polynomial taps, to add the accumulator's offset back.
    sum: f64,
    /// Residual taps (newest, oldest) not captured by the polynomial (e.g. the moment
    /// correction's or the trapezoidal rule's end taps); interior taps have none.
    ends: [f64; 2],
}

/// Why taps cannot be evaluated by sliding moments.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum FitFail {
    /// The window has fewer taps than a reliable polynomial fit needs.
    TooShort(usize),
    /// Some order's taps are not a polynomial of degree <= 8.
    NotPolynomial,
}

impl Moments {
    const MAX_DEGREE: usize = 8;

    fn x(len: usize, j: usize) -> f64 {
        let c = (len as f64 - 1.0) / 2.0;
        (j as f64 - c) / c.max(1.0)
    }

    /// Represent every order's taps as one polynomial in x (interior taps) plus sparse end
    /// corrections.
    fn fit(taps: &[Taps]) -> Result<Self, FitFail> {
        let len = taps[0].len();
        let mut coefs = Vec::new();
        let mut degree = 0;
        for t in taps {
            let (c, d) = fit_poly(t.taps(), Self::MAX_DEGREE)?;
            degree = degree.max(d);
            coefs.push(c);
        }
        let k = degree + 1;
        if len < 2 * k + 8 {
            return Err(FitFail::TooShort(2 * k + 8));
        }
        let mut orders = Vec::with_capacity(coefs.len());
        for (t, c) in taps.iter().zip(coefs.iter_mut()) {
            c.resize(k, 0.0);
            let mut coef = [0.0; K_MAX];
            coef[..k].copy_from_slice(c);
            orders.push(OrderRow {
                coef,
                sum: (0..len).map(|j| horner(c, Self::x(len, j))).sum(),
                ends: [0, len - 1].map(|j| t.taps()[j] - horner(c, Self::x(len, j))),
            });
        }
        let delta = 1.0 / ((len as f64 - 1.0) / 2.0).max(1.0);
        let mut shift = [[0.0; K_MAX]; K_MAX];
        for (p, row) in shift.iter_mut().enumerate().take(k) {
            for (r, v) in row.iter_mut().enumerate().take(p + 1) {
                *v = binomial(p, r) * libm::pow(delta, (p - r) as f64);
            }
        }
        let powers = |x: f64| {
            let mut v = [0.0; K_MAX];
            for (p, e) in v.iter_mut().enumerate().take(k) {
                *e = libm::pow(x, p as f64);
            }
            v
        };
        Ok(Moments {
            k,
            len,
            orders,
            shift,
            x_new: powers(Self::x(len, 0)),
            x_old: powers(Self::x(len, len - 1)),
        })
    }

    /// Multiply-adds per sample, to decide whether the engine pays.
    fn cost(&self) -> usize {
        2 * self.k * (self.k + 1) / 2 + self.orders.len() * (self.k + 2)
    }

    /// Start on a full window (the pre-filled buffer): accumulator 0 computed exactly,
    /// accumulator 1 empty, so that their ages differ by one window.
    fn start(&self, acc: &mut [Accumulator; 2], window: &[f64]) {
        let len = self.len;
        let a0 = &mut acc[0];
        a0.offset = window[0];
        for (p, m) in a0.m.iter_mut().enumerate().take(self.k) {
            *m = window
                .iter()
                .enumerate()
                .map(|(j, y)| libm::pow(Self::x(len, j), p as f64) * (y - a0.offset))
                .sum();
        }
        a0.age = len;
        acc[1].m = [0.0; K_MAX];
        acc[1].age = 0;
    }

    /// Slide `acc` by one sample.
    fn push(&self, acc: &mut [Accumulator; 2], y_new: f64, y_oldest: f64) {
        let (len, k) = (self.len, self.k);
        for a in acc.iter_mut() {
            if a.age >= 2 * len {
                a.m = [0.0; K_MAX];
                a.age = 0;
            }
            if a.age == 0 {
                a.offset = y_new;
            }
        }
        let [a0, a1] = acc;
        let (new0, old0) = (y_new - a0.offset, y_oldest - a0.offset);
        let (new1, old1) = (y_new - a1.offset, y_oldest - a1.offset);
        let (full0, full1) = (a0.age >= len, a1.age >= len);
        let (m0, m1) = (&mut a0.m[..k], &mut a1.m[..k]);
        // The oldest sample leaves first (once the window is full), then every age grows by
        // one (binomial shift, from the highest power down so that it can be done in place:
        // moment p only reads the lower ones), then the new sample enters at age 0. Both
        // accumulators in one pass: the shift coefficients are loaded once, and the two
        // independent chains overlap; each accumulator's arithmetic is unchanged.
        if full0 {
            for r in 0..k {
                m0[r] -= self.x_old[r] * old0;
            }
        }
        if full1 {
            for r in 0..k {
                m1[r] -= self.x_old[r] * old1;
            }
        }
        for p in (0..k).rev() {
            let row = &self.shift[p];
            let mut s0 = self.x_new[p] * new0;
            let mut s1 = self.x_new[p] * new1;
            for r in 0..=p {
                s0 += row[r] * m0[r];
                s1 += row[r] * m1[r];
            }
            m0[p] = s0;
            m1[p] = s1;
        }
        a0.age += 1;
        a1.age += 1;
    }

    /// The estimates of every order from the accumulator that has seen a whole window.
    fn evaluate(&self, acc: &[Accumulator; 2], window: &[f64], out: &mut [f64]) {
        let k = self.k;
        let a = if acc[0].age >= self.len {
            &acc[0]
        } else {
            &acc[1]
        };
        let (newest, oldest) = (window[0], window[self.len - 1]);
        for (o, row) in out.iter_mut().zip(&self.orders) {
            let poly = row.coef[..k]
                .iter()
                .zip(&a.m[..k])
                .map(|(c, m)| c * m)
                .sum::<f64>()
                + a.offset * row.sum;
            *o = poly + row.ends[0] * newest + row.ends[1] * oldest;
        }
    }
}

fn horner(c: &[f64], x: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, ci| acc * x + ci)
}

/// Least-squares polynomial (monomials in x ∈ [-1, 1]) through the interior taps; accepted when
/// the largest interior residual is below 1e-12 of the largest tap. The lowest such degree is
/// returned. One QR factorisation at the highest degree the window allows serves every degree
/// (its leading columns are the factorisation of the lower-degree fits), and since a higher
/// degree never fits worse, taps that fail at the highest degree are refused at once.
fn fit_poly(taps: &[f64], max_degree: usize) -> Result<(Vec<f64>, usize), FitFail> {
    let len = taps.len();
    let scale = taps.iter().fold(0.0f64, |m, w| m.max(w.abs()));
    if scale == 0.0 {
        return Err(FitFail::NotPolynomial);
    }
    // Enough interior points to tell a polynomial of degree d from noise-free data.
    let need = |d: usize| 2 * (d + 1) + 8;
    let Some(top) = (0..=max_degree).rev().find(|&d| len >= need(d)) else {
        return Err(FitFail::TooShort(need(0)));
    };
    let interior = 1..len - 1;
    let a = nalgebra::DMatrix::from_fn(len - 2, top + 1, |i, p| {
        libm::pow(Moments::x(len, i + 1), p as f64)
    });
    let mut qtb = nalgebra::DVector::from_iterator(len - 2, taps[interior.clone()].iter().copied());
    let qr = a.qr();
    qr.q_tr_mul(&mut qtb);
    let r = qr.r();
    let fit = |d: usize| {
        let c = r
            .view((0, 0), (d + 1, d + 1))
            .solve_upper_triangular(&qtb.rows(0, d + 1))?;
        let worst = interior
            .clone()
            .map(|j| (taps[j] - horner(c.as_slice(), Moments::x(len, j))).abs())
            .fold(0.0, f64::max);
        (worst <= 1e-12 * scale).then(|| c.as_slice().to_vec())
    };
    if fit(top).is_none() {
        return Err(if top < max_degree {
            FitFail::TooShort(need(top + 1))
        } else {
            FitFail::NotPolynomial
        });
    }
    (0..=top)
        .find_map(|d| fit(d).map(|c| (c, d)))
        .ok_or(FitFail::NotPolynomial)
}
