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

use super::discrete::{Correction, Rule, Taps};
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

/// What one [`Estimator::push`] changes, so that it can be undone in O(1) (see
/// [`Estimator::save_checkpoint`] and [`Estimator::rollback`]).
#[derive(Clone, Debug)]
pub struct Checkpoint {
    /// Window length of the estimator this checkpoint belongs to.
    len: usize,
    pos: usize,
    pushed: u64,
    /// The ring slot the next push overwrites.
    slot: f64,
    out: Vec<f64>,
    acc: Option<[Accumulator; 2]>,
}

impl Checkpoint {
    /// Append the checkpoint as f64 words.
    pub fn save(&self, w: &mut Vec<f64>) {
        w.extend_from_slice(&[self.pos as f64, self.pushed as f64, self.slot]);
        w.extend_from_slice(&self.out);
        if let Some(acc) = &self.acc {
            for a in acc {
                w.extend_from_slice(&[a.age as f64, a.offset]);
                w.extend_from_slice(&a.m);
            }
        }
    }

    /// Whether `w` starts with words [`Checkpoint::restore`] would take; the number of them.
    pub fn check(&self, w: &[f64]) -> Option<usize> {
        let n = 3 + self.out.len() + self.acc.map_or(0, |_| 2 * (2 + K_MAX));
        let w = w.get(..n)?;
        let (pos, pushed) = (w[0], w[1]);
        let valid = pos >= 0.0
            && pushed >= 0.0
            && libm::trunc(pos) == pos
            && libm::trunc(pushed) == pushed
            && (pos as usize) < self.len;
        valid.then_some(n)
    }

    /// Read words written by [`Checkpoint::save`] of a checkpoint of the same estimator;
    /// returns the number of words read. On failure nothing changes.
    pub fn restore(&mut self, w: &[f64]) -> Option<usize> {
        let n = self.check(w)?;
        let (pos, pushed) = (w[0], w[1]);
        self.pos = pos as usize;
        self.pushed = pushed as u64;
        self.slot = w[2];
        let o = self.out.len();
        self.out.copy_from_slice(&w[3..3 + o]);
        if let Some(acc) = self.acc.as_mut() {
            let mut i = 3 + o;
            for a in acc.iter_mut() {
                a.age = w[i] as usize;
                a.offset = w[i + 1];
                a.m.copy_from_slice(&w[i + 2..i + 2 + K_MAX]);
                i += 2 + K_MAX;
            }
        }
        Some(n)
    }
}

/// Returned by [`Estimator::push`] for a NaN or infinite sample; the estimator is unchanged.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NonFiniteSample;

/// A streaming algebraic estimator of y, y', ..., y^(max_order).
#[derive(Clone, Debug)]
pub struct Estimator {
    taps: Vec<Taps>,
    len: usize,
    /// Ring buffer stored twice, so that the window is always the contiguous slice buf[pos..pos+len].
    buf: Vec<f64>,
    pos: usize,
    pushed: u64,
    out: Vec<f64>,
    moments: Option<Moments>,
}

impl Estimator {
    /// Build the estimator for sampling period `ts` (s); every setting is validated.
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
        Ok(Estimator {
            out: vec![0.0; taps.len()],
            buf: vec![0.0; 2 * len],
            pos: 0,
            pushed: 0,
            len,
            taps,
            moments,
        })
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
    /// True once the window holds only real samples (no start-up padding).
    pub fn is_warm(&self) -> bool {
        self.pushed >= self.len as u64
    }
    /// The latest estimates, index = derivative order. All zero before the first push.
    pub fn estimates(&self) -> &[f64] {
        &self.out
    }
    /// The current window, newest sample first.
    pub fn window(&self) -> &[f64] {
        &self.buf[self.pos..self.pos + self.len]
    }

    /// Forget every sample (back to the state after construction).
    pub fn reset(&mut self) {
        self.pushed = 0;
        self.pos = 0;
        self.buf.iter_mut().for_each(|v| *v = 0.0);
        self.out.iter_mut().for_each(|v| *v = 0.0);
    }

    /// A checkpoint for this estimator (allocates: create it once, then reuse it).
    pub fn new_checkpoint(&self) -> Checkpoint {
        let mut cp = Checkpoint {
            len: self.len,
            pos: 0,
            pushed: 0,
            slot: 0.0,
            out: vec![0.0; self.out.len()],
            acc: None,
        };
        self.save_checkpoint(&mut cp);
        cp
    }

    /// Record what the next [`Estimator::push`] will change (no allocation).
    pub fn save_checkpoint(&self, cp: &mut Checkpoint) {
        cp.pos = self.pos;
        cp.pushed = self.pushed;
        let next = if self.pos == 0 {
            self.len - 1
        } else {
            self.pos - 1
        };
        cp.slot = self.buf[next];
        crate::copy_words(&mut cp.out, &self.out);
        // Accumulator by accumulator: each is small enough to be copied inline.
        match (&mut cp.acc, &self.moments) {
            (Some(dst), Some(m)) => {
                dst[0] = m.acc[0];
                dst[1] = m.acc[1];
            }
            (dst, m) => *dst = m.as_ref().map(|m| m.acc),
        }
    }

    /// Undo the one push made since `cp` was saved (no allocation). O(1) in the window.
    pub fn rollback(&mut self, cp: &Checkpoint) {
        if cp.pushed == 0 {
            // The push pre-filled the whole window: back to empty.
            self.reset();
            return;
        }
        let len = self.len;
        let next = if cp.pos == 0 { len - 1 } else { cp.pos - 1 };
        self.buf[next] = cp.slot;
        self.buf[next + len] = cp.slot;
        self.pos = cp.pos;
        self.pushed = cp.pushed;
        crate::copy_words(&mut self.out, &cp.out);
        if let (Some(m), Some(acc)) = (self.moments.as_mut(), &cp.acc) {
            m.acc[0] = acc[0];
            m.acc[1] = acc[1];
        }
    }

    /// Push one sample and return the estimates (index = derivative order). A NaN or infinite
    /// sample is refused and changes nothing.
    pub fn push(&mut self, y: f64) -> Result<&[f64], NonFiniteSample> {
        if !y.is_finite() {
            return Err(NonFiniteSample);
        }
        let len = self.len;
        if self.pushed == 0 {
            self.buf.iter_mut().for_each(|v| *v = y);
            self.pos = 0;
            if let Some(m) = self.moments.as_mut() {
                m.start(&self.buf[..len]);
            }
        } else {
            let new_pos = if self.pos == 0 { len - 1 } else { self.pos - 1 };
            // The slot the new sample takes holds the oldest one, which leaves the window.
            let oldest = self.buf[new_pos];
            if let Some(m) = self.moments.as_mut() {
                m.push(y, oldest);
            }
            self.buf[new_pos] = y;
            self.buf[new_pos + len] = y;
            self.pos = new_pos;
        }
        self.pushed = self.pushed.saturating_add(1);
        let window = &self.buf[self.pos..self.pos + len];
        match &self.moments {
            None => {
                for (o, t) in self.out.iter_mut().zip(&self.taps) {
                    *o = t.apply(window);
                }
            }
            Some(m) => m.evaluate(window, &mut self.out),
        }
        Ok(&self.out)
    }

    /// Copy the dynamic state of an identically configured estimator, without allocating.
    pub fn copy_state_from(&mut self, other: &Estimator) {
        self.buf.copy_from_slice(&other.buf);
        self.pos = other.pos;
        self.pushed = other.pushed;
        self.out.copy_from_slice(&other.out);
        if let (Some(a), Some(b)) = (self.moments.as_mut(), other.moments.as_ref()) {
            for (x, y) in a.acc.iter_mut().zip(&b.acc) {
                x.m = y.m;
                x.age = y.age;
                x.offset = y.offset;
            }
        }
    }

    /// Serialise the dynamic state (window, counters, moment accumulators) as f64 words.
    pub fn save_state(&self, out: &mut Vec<f64>) {
        out.push(self.pushed as f64);
        out.push(self.pos as f64);
        out.extend_from_slice(&self.buf[..self.len]);
        out.extend_from_slice(&self.out);
        if let Some(m) = &self.moments {
            for a in &m.acc {
                out.push(a.age as f64);
                out.push(a.offset);
                out.extend_from_slice(&a.m[..m.k]);
            }
        }
    }

    /// Number of f64 words [`Estimator::save_state`] writes.
    pub fn state_len(&self) -> usize {
        2 + self.len + self.out.len() + self.moments.as_ref().map_or(0, |m| 2 * (2 + m.k))
    }

    /// Whether `words` starts with a state [`Estimator::restore_state`] would take; the number
    /// of words it would read.
    pub fn check_state(&self, words: &[f64]) -> Option<usize> {
        let need = self.state_len();
        let (&pushed, &pos) = (words.first()?, words.get(1)?);
        let valid = words.len() >= need
            && pushed >= 0.0
            && pos >= 0.0
            && (pos as usize) < self.len
            && libm::trunc(pushed) == pushed
            && libm::trunc(pos) == pos;
        valid.then_some(need)
    }

    /// Restore a state written by [`Estimator::save_state`] of an identically configured
    /// estimator. Returns the number of words read, or None if `words` is too short or invalid.
    /// On failure nothing changes.
    pub fn restore_state(&mut self, words: &[f64]) -> Option<usize> {
        self.check_state(words)?;
        let (pushed, pos) = (words[0], words[1]);
        let len = self.len;
        let mut i = 2;
        self.buf[..len].copy_from_slice(&words[i..i + len]);
        let (a, b) = self.buf.split_at_mut(len);
        b.copy_from_slice(a);
        i += len;
        let n_out = self.out.len();
        self.out.copy_from_slice(&words[i..i + n_out]);
        i += n_out;
        if let Some(m) = self.moments.as_mut() {
            for acc in m.acc.iter_mut() {
                acc.age = words[i] as usize;
                acc.offset = words[i + 1];
                i += 2;
                acc.m[..m.k].copy_from_slice(&words[i..i + m.k]);
                i += m.k;
            }
        }
        self.pushed = pushed as u64;
        self.pos = pos as usize;
        Some(i)
    }
}

/// One moment accumulator: M_k = Σ_j x_j^k (y_j - offset) over the samples since its restart.
/// The offset (the first sample after a restart) keeps a large constant level out of the
/// moments, where it would cost digits; it is added back through the taps' sums.
#[derive(Clone, Copy, Debug)]
struct Accumulator {
    m: [f64; K_MAX],
    age: usize,
    offset: f64,
}

/// Most moments the engine keeps (polynomial degree 8).
const K_MAX: usize = 9;

/// `self.f::<K>(args)` with K = the number of moments (one body per K, so that the moment loops
/// unroll).
macro_rules! by_k {
    ($self:ident . $f:ident ($($a:expr),*)) => {
        match $self.k {
            1 => $self.$f::<1>($($a),*),
            2 => $self.$f::<2>($($a),*),
            3 => $self.$f::<3>($($a),*),
            4 => $self.$f::<4>($($a),*),
            5 => $self.$f::<5>($($a),*),
            6 => $self.$f::<6>($($a),*),
            7 => $self.$f::<7>($($a),*),
            8 => $self.$f::<8>($($a),*),
            _ => $self.$f::<K_MAX>($($a),*),
        }
    };
}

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
    acc: [Accumulator; 2],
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
        let acc = Accumulator {
            m: [0.0; K_MAX],
            age: 0,
            offset: 0.0,
        };
        Ok(Moments {
            k,
            len,
            orders,
            shift,
            x_new: powers(Self::x(len, 0)),
            x_old: powers(Self::x(len, len - 1)),
            acc: [acc, acc],
        })
    }

    /// Multiply-adds per sample, to decide whether the engine pays.
    fn cost(&self) -> usize {
        2 * self.k * (self.k + 1) / 2 + self.orders.len() * (self.k + 2)
    }

    /// Start on a full window (the pre-filled buffer): accumulator 0 computed exactly,
    /// accumulator 1 empty, so that their ages differ by one window.
    fn start(&mut self, window: &[f64]) {
        let len = self.len;
        let a0 = &mut self.acc[0];
        a0.offset = window[0];
        for (p, m) in a0.m.iter_mut().enumerate().take(self.k) {
            *m = window
                .iter()
                .enumerate()
                .map(|(j, y)| libm::pow(Self::x(len, j), p as f64) * (y - a0.offset))
                .sum();
        }
        a0.age = len;
        self.acc[1].m = [0.0; K_MAX];
        self.acc[1].age = 0;
    }

    /// Slide by one sample. The number of moments is made a compile-time constant (one
    /// monomorphised body per k) so that the triangular shift unrolls into straight-line
    /// multiply-adds; the arithmetic, and its order, is the same for every k.
    fn push(&mut self, y_new: f64, y_oldest: f64) {
        by_k!(self.push_k(y_new, y_oldest))
    }

    #[inline(always)]
    fn push_k<const K: usize>(&mut self, y_new: f64, y_oldest: f64) {
        let len = self.len;
        for a in self.acc.iter_mut() {
            if a.age >= 2 * len {
                a.m = [0.0; K_MAX];
                a.age = 0;
            }
            if a.age == 0 {
                a.offset = y_new;
            }
        }
        let [a0, a1] = &mut self.acc;
        let (new0, old0) = (y_new - a0.offset, y_oldest - a0.offset);
        let (new1, old1) = (y_new - a1.offset, y_oldest - a1.offset);
        let (full0, full1) = (a0.age >= len, a1.age >= len);
        let (m0, m1) = (&mut a0.m[..K], &mut a1.m[..K]);
        // The oldest sample leaves first (once the window is full), then every age grows by
        // one (binomial shift, from the highest power down so that it can be done in place:
        // moment p only reads the lower ones), then the new sample enters at age 0. Both
        // accumulators in one pass: the shift coefficients are loaded once, and the two
        // independent chains overlap; each accumulator's arithmetic is unchanged.
        if full0 {
            for r in 0..K {
                m0[r] -= self.x_old[r] * old0;
            }
        }
        if full1 {
            for r in 0..K {
                m1[r] -= self.x_old[r] * old1;
            }
        }
        for p in (0..K).rev() {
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

    fn evaluate(&self, window: &[f64], out: &mut [f64]) {
        by_k!(self.evaluate_k(window, out))
    }

    #[inline(always)]
    fn evaluate_k<const K: usize>(&self, window: &[f64], out: &mut [f64]) {
        let a = if self.acc[0].age >= self.len {
            &self.acc[0]
        } else {
            &self.acc[1]
        };
        let (newest, oldest) = (window[0], window[self.len - 1]);
        for (o, row) in out.iter_mut().zip(&self.orders) {
            let poly = row.coef[..K]
                .iter()
                .zip(&a.m[..K])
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
/// the largest interior residual is below 1e-12 of the largest tap.
fn fit_poly(taps: &[f64], max_degree: usize) -> Result<(Vec<f64>, usize), FitFail> {
    let len = taps.len();
    let scale = taps.iter().fold(0.0f64, |m, w| m.max(w.abs()));
    if scale == 0.0 {
        return Err(FitFail::NotPolynomial);
    }
    let interior = 1..len - 1;
    for d in 0..=max_degree {
        // Enough interior points to tell a polynomial of degree d from noise-free data.
        if len < 2 * (d + 1) + 8 {
            return Err(FitFail::TooShort(2 * (d + 1) + 8));
        }
        let a = nalgebra::DMatrix::from_fn(len - 2, d + 1, |i, p| {
            libm::pow(Moments::x(len, i + 1), p as f64)
        });
        let b = nalgebra::DVector::from_iterator(len - 2, taps[interior.clone()].iter().copied());
        let qr = a.clone().qr();
        let qtb = qr.q().transpose() * &b;
        let c = qr
            .r()
            .solve_upper_triangular(&qtb)
            .ok_or(FitFail::NotPolynomial)?;
        let worst = interior
            .clone()
            .map(|j| (taps[j] - horner(c.as_slice(), Moments::x(len, j))).abs())
            .fold(0.0, f64::max);
        if worst <= 1e-12 * scale {
            return Ok((c.as_slice().to_vec(), d));
        }
    }
    Err(FitFail::NotPolynomial)
}
