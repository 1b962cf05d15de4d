//! The two plants of Fliess, Join, Mboup & Sira-Ramírez, *Vers une commande multivariable sans
//! modèle* (CIFA 2006), for closed-loop tests of the model-free controller.
//!
//! * [`Linear2x2`]: the paper's linear 2-input 2-output system (unstable poles, wide spectrum),
//!   minimal state-space realisation, exact zero-order-hold discretisation at any step length.
//! * [`ThreeTanks`]: the three-tank system (nonlinear), Dormand–Prince 5(4) with error control,
//!   pump saturation, empty-tank and overflow limits.
//! * [`Noisy`]: additive Gaussian output noise from a documented, reproducible generator
//!   ([`noise`]).
//! * [`Lti`]: a linear plant of any size, `x' = A x + B u(t − θ)`, `y = C x`, exact
//!   zero-order hold, an input dead time of whole steps.
//! * [`AnyPlant`] / [`PlantConfig`]: any of them, chosen by a TOML file (used by the plant FMU).
//!
//! All plants implement [`Plant`]: inputs are held constant over each `step` (zero-order hold).
//! Python reaches them through their FMUs (`fmu/plants`), not through a copy of their code.
//!
//! ```
//! use modelfree_plant_models::{Linear2x2, NoiseParams, Noisy, Plant, ThreeTanks};
//!
//! // The linear plant with the paper's noise (std 0.01), sampled at 10 ms.
//! let mut lin = Noisy::new(Linear2x2::default(), NoiseParams { std: 0.01, seed: 1 });
//! for _ in 0..100 {
//!     lin.step(&[0.1, 0.0], 0.01);
//! }
//! assert!((lin.time() - 1.0).abs() < 1e-12);
//! assert_ne!(lin.outputs(), lin.true_outputs());
//!
//! // The three tanks, both pumps at half their maximum flow (m³/s) for 100 s.
//! let mut tanks = ThreeTanks::default();
//! for _ in 0..1000 {
//!     tanks.step(&[5e-5, 5e-5], 0.1);
//! }
//! let y = tanks.outputs(); // levels x1, x2, x3 in m
//! assert!(y[0] > y[2] && y[2] > 0.0);
//! ```

#![deny(missing_docs)]

pub mod config;
pub mod linear;
pub mod lti;
pub mod noise;
pub mod snapshot;
pub mod tanks;

pub use config::{AnyPlant, PlantConfig, PlantKind};
pub use linear::{Linear2x2, Linear2x2Params};
pub use lti::{Lti, LtiParams};
pub use noise::{next_f64, Gaussian, NoiseParams, Noisy, Uniform};
pub use tanks::{ThreeTanks, ThreeTanksParams};

/// A sampled plant: inputs held constant over each step (zero-order hold), outputs at the
/// current time.
///
/// Lengths are fixed per plant: `u.len() == n_inputs()`, `outputs().len() == n_outputs()`.
pub trait Plant {
    /// Number of inputs.
    fn n_inputs(&self) -> usize;
    /// Number of outputs.
    fn n_outputs(&self) -> usize;
    /// Current simulation time in s (0 after `reset`).
    fn time(&self) -> f64;
    /// Outputs at the current time (measured, i.e. with noise, for [`Noisy`]).
    fn outputs(&self) -> &[f64];
    /// Internal continuous state at the current time (plant-specific meaning and units).
    fn state(&self) -> &[f64];
    /// Advances by `h` s (finite, >= 0) with the input `u` held constant.
    ///
    /// # Panics
    /// If `u.len() != n_inputs()`, an input is not finite, or `h` is negative or not finite.
    fn step(&mut self, u: &[f64], h: f64);
    /// Returns to the initial state and time 0 (and restarts the noise generator).
    fn reset(&mut self);
}

/// Checks the arguments of [`Plant::step`]; panics with a message when they are invalid.
pub(crate) fn check_step_args(u: &[f64], n_inputs: usize, h: f64) {
    assert_eq!(
        u.len(),
        n_inputs,
        "expected {n_inputs} inputs, got {}",
        u.len()
    );
    assert!(
        u.iter().all(|v| v.is_finite()),
        "inputs must be finite: {u:?}"
    );
    assert!(
        h.is_finite() && h >= 0.0,
        "step length must be finite and >= 0, got {h}"
    );
}

/// An invalid plant parameter (message says which and why).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParamError(pub String);

impl core::fmt::Display for ParamError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ParamError {}
