//! modelfree-core: model-free control without FMI.
//!
//! * [`estimator`]: the Jacobi family of algebraic differentiators (Mboup, Join & Fliess 2009),
//!   discretised into FIR taps and run as streaming estimators.
#![cfg_attr(not(feature = "std"), no_std)]
extern crate alloc;

pub mod estimator;
