//! Algebraic derivative estimators: continuous kernels ([`kernel`]), their discretisation into
//! FIR taps ([`discrete`]) and the streaming estimator a controller runs ([`streaming`]).

pub mod discrete;
pub mod kernel;
pub mod special;
pub mod streaming;

pub use discrete::{Correction, Rule, Taps};
pub use kernel::{Kernel, KernelSpec, Theta, Window};
pub use streaming::{
    Design, Estimator, EstimatorSpec, Evaluation, Head, InvalidState, NonFiniteSample, Ring, State,
};

use alloc::string::{String, ToString};
use core::fmt;

/// A setting refused at construction: which one, its value, and what is allowed.
#[derive(Clone, Debug, PartialEq)]
pub struct EstimatorError {
    /// Name of the setting (`Ts`, `window`, `kappa`, `mu`, `N`, `theta`, `order`, ...).
    pub setting: &'static str,
    /// The refused value.
    pub value: f64,
    /// The valid range, in words.
    pub allowed: String,
}

impl EstimatorError {
    pub(crate) fn new(setting: &'static str, value: f64, allowed: &str) -> Self {
        EstimatorError {
            setting,
            value,
            allowed: allowed.to_string(),
        }
    }
    pub(crate) fn range(setting: &'static str, value: f64, lower: f64, order: usize) -> Self {
        EstimatorError {
            setting,
            value,
            allowed: alloc::format!(
                "> {lower} and <= 50 (min(kappa, mu) must exceed n - 1 for derivative order n = {order})"
            ),
        }
    }
}

impl fmt::Display for EstimatorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "invalid estimator setting `{}` = {}: allowed {}",
            self.setting, self.value, self.allowed
        )
    }
}

#[cfg(feature = "std")]
impl std::error::Error for EstimatorError {}
