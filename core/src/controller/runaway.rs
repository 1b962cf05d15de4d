//! The runaway diagnostic: an input u_i that keeps growing while the references are steady.
//!
//! A plant with a zero at s = 0 (or in the right half-plane) can only hold a constant output
//! with an input that grows without bound: the paper's linear example needs u2 ∝ t³ to hold
//! y2, and its outputs track while u2 leaves every actuator's range (reports/runaway). The
//! loop looks healthy until a limit is reached, so the controller says so when it starts.
//!
//! The rule, per input, in an automatic mode (iPID or classical PID), once every reference has
//! been steady (y*, and y*' = y*'' = 0, unchanged from one sample to the next):
//!
//! * u_i is averaged over consecutive blocks of H = [`BLOCK_TIME_CONSTANTS`] × τ (at least
//!   [`BLOCK_MIN_SAMPLES`] samples), τ the slowest closed-loop time constant the gains imply
//!   ([`crate::tune::time_constant`]): a mode of the designed loop decays by e^−3 per block.
//!   Block 0 is the settling block; its mean is the level u_s the input settled to.
//! * a_k = ū_k − u_s is the distance from that level, s = kH the time from block 0's middle.
//!   Its **growth exponent** p = s·a'/a (estimated at the middle of blocks k−1 and k) is
//!   exactly p for a ∝ s^p: below 1 for a u that settles, however slowly (a = A(1 − e^{−s/T})),
//!   1 for a steady ramp (a slow disturbance that u follows), 3 for the linear example's u2,
//!   and s/T, without bound, for an exponential growth. The input **grows** at block k when
//!   p ≥ [`GROWTH_EXPONENT`] and a_k − a_{k−1} stands out of the noise (more than
//!   [`NOISE_SIGMAS`] × the spread of u about its trend in the blocks).
//! * It has **run away** when it grows at two blocks in a row and has moved from u_s by more
//!   than its normal range: the span u_i covered since the latest reference change (what the
//!   loop needed to follow it), and at least [`FLOOR_SIGMAS`] × its spread. A drift inside
//!   that range, or a ramp, is not reported.
//!
//! A u held at a limit does not grow, and a u that follows a moving reference is not judged.
//! The finding is latched (one report per start) until a reference moves again, the mode
//! leaves automatic, or the controller is reset. Per sample: a few flops per input, no
//! allocation.

use super::{Controller, Mode};
use crate::numbers::sig;
use alloc::vec::Vec;
use core::fmt;

/// Block length H in closed-loop time constants: a mode of the designed loop decays by e^−3 =
/// 0.05 per block (5 warned 1.5 to 4 s later on the linear example, when u2 was about −124).
pub const BLOCK_TIME_CONSTANTS: f64 = 3.0;
/// Shortest block, in samples, so that a block mean averages the noise.
pub const BLOCK_MIN_SAMPLES: f64 = 20.0;
/// The smallest growth exponent p (a ∝ s^p) called runaway: above a steady ramp (p = 1), below
/// a parabola (p = 2); a settling u has p < 1, and an exponential growth e^{s/T} has p = s/T.
pub const GROWTH_EXPONENT: f64 = 1.5;
/// How far an increment must stand out of u's spread about its trend to count as growth.
pub const NOISE_SIGMAS: f64 = 3.0;
/// The smallest normal range, in u's spread about its trend.
pub const FLOOR_SIGMAS: f64 = 10.0;

/// The block length H (s) for the slowest closed-loop time constant `tau` (s) and the sample
/// period `ts` (s). The diagnostic can report from the end of the fourth block after the
/// references hold.
pub fn horizon(tau: f64, ts: f64) -> f64 {
    (BLOCK_TIME_CONSTANTS * tau).max(BLOCK_MIN_SAMPLES * ts)
}

/// What the diagnostic found on one input: u_i grows without bound.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Runaway {
    /// Time of the sample the growth was established at (s).
    pub t: f64,
    /// u_i at that sample.
    pub u: f64,
    /// The level u_i had settled to after the references became steady.
    pub settled: f64,
    /// Its rate over the latest block (units of u per s).
    pub rate: f64,
    /// The growth exponent p of its distance a from the settled level, a ∝ s^p (s: time since
    /// the references held): 1 for a steady ramp, 3 for the linear example's u2.
    pub exponent: f64,
    /// Time (s) in which that distance doubles at the latest blocks' pace.
    pub doubling: f64,
}

impl Runaway {
    /// The warning for input `name` (e.g. `u[2]`), with the remedy: one line.
    pub fn describe<'a>(&'a self, name: &'a str) -> impl fmt::Display + 'a {
        Warning(self, name)
    }
}

struct Warning<'a>(&'a Runaway, &'a str);

impl fmt::Display for Warning<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (r, u) = (self.0, self.1);
        write!(
            f,
            "{u} grows without bound while the references are steady ({} at {} s, settled at {}, {} per s",
            sig(r.u),
            sig(r.t),
            sig(r.settled),
            sig(r.rate)
        )?;
        write!(f, ", doubling every {} s", sig(r.doubling))?;
        write!(
            f,
            "): holding y at its reference needs an ever-growing {u}, as with a plant zero at s = 0 \
             or in the right half-plane (the paper's linear example); with finite u_min/u_max \
             {u} stops at the limit and y then leaves its reference, so set them where the plant \
             can take it, or hold a reference the plant can keep with bounded inputs"
        )
    }
}

/// Sums of one block of an input, t measured from the block's start and u from its first
/// value (so that a large level does not cancel the spread).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Block {
    n: f64,
    u_first: f64,
    st: f64,
    su: f64,
    stt: f64,
    stu: f64,
    suu: f64,
}

impl Block {
    fn add(&mut self, t: f64, u: f64) {
        if self.n == 0.0 {
            self.u_first = u;
        }
        let u = u - self.u_first;
        self.n += 1.0;
        self.st += t;
        self.su += u;
        self.stt += t * t;
        self.stu += t * u;
        self.suu += u * u;
    }

    fn mean(&self) -> f64 {
        self.u_first + self.su / self.n
    }

    /// The standard deviation of u about the block's least-squares line.
    fn spread(&self) -> f64 {
        let n = self.n;
        if n < 3.0 {
            return 0.0;
        }
        let sxx = self.stt - self.st * self.st / n;
        let sxy = self.stu - self.st * self.su / n;
        let syy = self.suu - self.su * self.su / n;
        let fit = if sxx > 0.0 { sxy * sxy / sxx } else { 0.0 };
        libm::sqrt(((syy - fit) / (n - 2.0)).max(0.0))
    }
}

crate::plain_data! {
    /// The diagnostic's state for one input.
    pub struct Watch {
        /// The block being summed.
        block: Block,
        /// Blocks completed since the references became steady.
        blocks: u32,
        /// ū_k − u_s of the latest completed block.
        away: f64,
        /// The latest completed block grew (see [`GROWTH_EXPONENT`]).
        grew: bool,
        /// The spread about the trend of the latest completed block.
        spread: f64,
        /// The settled level u_s (mean of block 0).
        settled: f64,
        /// The span of u since the latest reference change: [lowest, highest]; NaN before any.
        span: [f64; 2],
        /// The finding, latched.
        found: Option<Runaway>,
    }
}

crate::plain_data! {
    /// The diagnostic's state (part of the controller's head, so a redone sample undoes it).
    pub struct Watcher {
        /// The references have been steady since `since` (s).
        steady: bool,
        /// When the current block started (s).
        since: f64,
        /// Block length H (s), fixed when the references became steady.
        horizon: f64,
        /// One per input.
        inputs: Vec<Watch>,
    }
}

impl Watcher {
    /// The initial state for m inputs.
    pub(super) fn new(m: usize) -> Self {
        let mut w = Watcher {
            inputs: alloc::vec![Watch::default(); m],
            ..Watcher::default()
        };
        w.reset();
        w
    }

    /// Forget everything: nothing steady, no span, no finding.
    pub(super) fn reset(&mut self) {
        self.steady = false;
        for w in &mut self.inputs {
            *w = Watch {
                span: [f64::NAN; 2],
                ..Watch::default()
            };
        }
    }

    /// Same shape as a watcher for m inputs.
    pub(super) fn fits(&self, m: usize) -> bool {
        self.inputs.len() == m
    }
}

impl Watch {
    fn widen(&mut self, u: f64) {
        let [lo, hi] = &mut self.span;
        // NaN (no span yet) compares false, so min/max take u.
        *lo = lo.min(u);
        *hi = hi.max(u);
    }

    /// Close the block at time t, u_i = u now; judge it.
    fn close(&mut self, t: f64, u: f64, horizon: f64) {
        let (mean, this) = (self.block.mean(), self.block.spread());
        let spread = this.max(self.spread);
        self.spread = this;
        self.block = Block::default();
        let k = self.blocks;
        self.blocks = k.saturating_add(1);
        if k == 0 {
            self.settled = mean;
            return;
        }
        let (before, away) = (self.away, mean - self.settled);
        self.away = away;
        if k < 2 {
            return;
        }
        // The growth exponent p = s·a'/a at the middle of the latest two blocks, s from the
        // middle of block 0: a ∝ s^p gives p.
        let step = away - before;
        let middle = 0.5 * (away + before);
        let exponent = (k as f64 - 0.5) * step / middle;
        let grows = step * away > 0.0
            && middle * away > 0.0
            && step.abs() > NOISE_SIGMAS * spread
            && exponent >= GROWTH_EXPONENT;
        let range = (self.span[1] - self.span[0]).max(FLOOR_SIGMAS * spread);
        if grows && self.grew && away.abs() > range && self.found.is_none() {
            self.found = Some(Runaway {
                t,
                u,
                settled: self.settled,
                rate: step / horizon,
                exponent,
                doubling: core::f64::consts::LN_2 * horizon * middle / step,
            });
        }
        self.grew = grows;
    }
}

impl Controller {
    /// What the runaway diagnostic found on input i, if u_i grows without bound while the
    /// references are steady (see [`crate::controller::runaway`]).
    pub fn runaway(&self, i: usize) -> Option<Runaway> {
        self.state.head.watch.inputs.get(i).and_then(|w| w.found)
    }

    /// The block length H (s) the gains give the diagnostic now.
    pub fn runaway_horizon(&self) -> f64 {
        let tau = (0..self.design.m)
            .map(|j| crate::tune::time_constant(self.design.order[j], &self.tunables.gains[j]))
            .fold(0.0, f64::max);
        horizon(tau, self.design.ts)
    }

    /// Feed the diagnostic one normal sample at time t, after u is computed; `moving`: some
    /// reference moved at this sample.
    pub(super) fn watch_runaway(&mut self, t: f64, moving: bool) {
        let automatic = matches!(self.scratch.mode, Mode::Automatic | Mode::ClassicalPid);
        if !automatic {
            self.state.head.watch.reset();
            return;
        }
        if moving || !self.state.head.watch.steady {
            // Only the first steady sample needs H: not computed while a reference moves.
            let horizon = if moving { 0.0 } else { self.runaway_horizon() };
            let w = &mut self.state.head.watch;
            if moving && w.steady {
                w.reset();
            }
            for (watch, &u) in w.inputs.iter_mut().zip(&self.state.head.u) {
                watch.found = None;
                watch.widen(u);
            }
            if moving {
                return;
            }
            // The first steady sample starts block 0.
            w.steady = true;
            w.since = t;
            w.horizon = horizon;
            for watch in &mut w.inputs {
                watch.blocks = 0;
                watch.block = Block::default();
            }
        }
        let w = &mut self.state.head.watch;
        let u = &self.state.head.u;
        let elapsed = t - w.since;
        let full = elapsed >= w.horizon;
        for (watch, &ui) in w.inputs.iter_mut().zip(u) {
            if full {
                watch.close(t, ui, w.horizon);
            }
            if watch.blocks == 0 {
                watch.widen(ui);
            }
            watch.block.add(if full { 0.0 } else { elapsed }, ui);
        }
        if full {
            w.since = t;
        }
    }
}
