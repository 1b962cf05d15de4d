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
