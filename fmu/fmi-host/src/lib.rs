//! The project's one FMI 2.0 importer, shared by every Rust tool that loads an FMU: extracting
//! the archive ([`archive`]), reading `modelDescription.xml` with `fmi-schema`
//! ([`description`]), the table of the 34 C functions resolved once ([`fns`]), a recording
//! logger ([`logger`]), and a co-simulation master's view of one FMU ([`fmu`]).

pub mod archive;
pub mod description;
pub mod fmu;
pub mod fns;
pub mod logger;

pub use description::{Causality, ModelDescription, ScalarType, Start, Variability, Variable};
pub use fmu::{file_uri, Fmu, Instance};
pub use fns::Fns;
pub use logger::{Record, Recorder};
pub use modelfree_fmi2_sys as sys;

/// fmi2Status values, for hosts that compare statuses.
pub const OK: u32 = sys::fmi2Status_fmi2OK;
/// fmi2Warning.
pub const WARNING: u32 = sys::fmi2Status_fmi2Warning;
/// fmi2Discard.
pub const DISCARD: u32 = sys::fmi2Status_fmi2Discard;
/// fmi2Error.
pub const ERROR: u32 = sys::fmi2Status_fmi2Error;
/// fmi2Fatal.
pub const FATAL: u32 = sys::fmi2Status_fmi2Fatal;
