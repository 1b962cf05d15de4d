//! modelfree-core: model-free control without FMI.
//!
//! * [`estimator`]: the Jacobi family of algebraic differentiators (Mboup, Join & Fliess 2009),
//!   discretised into FIR taps and run as streaming estimators.
//! * [`controller`]: the ultra-local model and the intelligent P/PI/PID, multivariable.
//! * [`tune`]: the identification experiment that proposes α, windows and gains.
#![cfg_attr(not(feature = "std"), no_std)]
// Index loops mirror the formulas (sums over i, j, k) and are kept for readability.
#![allow(clippy::needless_range_loop)]
extern crate alloc;

pub mod controller;
pub mod estimator;
pub mod numbers;
pub mod tune;

/// A struct of plain data: `Debug`, `Default`, `PartialEq` and serde derived, and a `Clone` whose
/// `clone_from` goes field by field. (The derived `clone_from` clones whole, which allocates;
/// copying a state into one of the same shape, as undoing a sample does, must not.) The
/// crate using it needs `serde` (with `derive`) among its dependencies.
#[macro_export]
macro_rules! plain_data {
    ($(#[$meta:meta])* $vis:vis struct $name:ident {
        $($(#[$fmeta:meta])* $fvis:vis $field:ident : $ty:ty),* $(,)?
    }) => {
        $(#[$meta])*
        #[derive(Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
        $vis struct $name { $($(#[$fmeta])* $fvis $field: $ty),* }

        impl Clone for $name {
            fn clone(&self) -> Self {
                $name { $($field: self.$field.clone()),* }
            }
            fn clone_from(&mut self, other: &Self) {
                $(self.$field.clone_from(&other.$field);)*
            }
        }
    };
}
