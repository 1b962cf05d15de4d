//! modelfree-core: model-free control without FMI.
//!
//! * [`estimator`]: the Jacobi family of algebraic differentiators (Mboup, Join & Fliess 2009),
//!   discretised into FIR taps and run as streaming estimators.
//! * [`controller`]: the ultra-local model and the intelligent P/PI/PID, multivariable.
#![cfg_attr(not(feature = "std"), no_std)]
// Index loops mirror the formulas (sums over i, j, k) and are kept for readability.
#![allow(clippy::needless_range_loop)]
extern crate alloc;

pub mod controller;
pub mod estimator;

/// `dst.copy_from_slice(src)` for the short per-channel vectors of the hot path: lengths up to
/// 4 are copied inline (a library `memcpy` call costs more than the copy itself at m = 2).
#[inline(always)]
pub(crate) fn copy_words<T: Copy>(dst: &mut [T], src: &[T]) {
    match (dst.len(), src.len()) {
        (1, 1) => dst[0] = src[0],
        (2, 2) => dst[..2].copy_from_slice(&src[..2]),
        (3, 3) => dst[..3].copy_from_slice(&src[..3]),
        (4, 4) => dst[..4].copy_from_slice(&src[..4]),
        _ => dst.copy_from_slice(src),
    }
}

/// `dst[..m].copy_from_slice(&src[..m])`, with m = M known at compile time when M > 0 (then
/// copied inline), or m given at run time when M = 0.
#[inline(always)]
pub(crate) fn copy_m<T: Copy, const M: usize>(dst: &mut [T], src: &[T], m: usize) {
    if M > 0 {
        dst[..M].copy_from_slice(&src[..M]);
    } else {
        dst[..m].copy_from_slice(&src[..m]);
    }
}
