//! The project's one FMI importer, shared by every Rust tool that loads an FMU: extracting the
//! archive ([`archive`]), reading `modelDescription.xml` of FMI 2.0 with `fmi-schema` and of FMI
//! 3.0 with its own reader ([`description`], [`description3`]), the tables of the C functions
//! resolved once ([`fns`], [`fns3`]), a recording logger ([`logger`]), and a co-simulation
//! master's view of one FMU ([`fmu`]) and of its instances ([`instance`]).
//!
//! A master speaks FMI 2.0 calls to either standard: on a 3.0 FMU each call is made with the 3.0
//! function that stands for it, and the elements of a 3.0 array are addressed as the scalars of a
//! 2.0 FMU, by name (`u[1]`) and value reference.

pub mod archive;
pub mod description;
pub mod description3;
pub mod fmu;
pub mod fns;
pub mod fns3;
pub mod instance;
mod instance3;
pub mod logger;

pub use description::{
    Causality, Element, ModelDescription, ScalarType, Start, Variability, Variable,
};
pub use fmu::{file_uri, Fmu};
pub use fns::Fns;
pub use fns3::Fns3;
pub use instance::Instance;
pub use logger::{Record, Recorder};
pub use model_description::FmiVersion;
pub use modelfree_fmi2_sys as sys;
pub use modelfree_fmi3_sys as sys3;

/// fmi2Status values (FMI 3.0's have the same numbers), for hosts that compare statuses.
pub const OK: u32 = sys::fmi2Status_fmi2OK;
/// fmi2Warning.
pub const WARNING: u32 = sys::fmi2Status_fmi2Warning;
/// fmi2Discard.
pub const DISCARD: u32 = sys::fmi2Status_fmi2Discard;
/// fmi2Error.
pub const ERROR: u32 = sys::fmi2Status_fmi2Error;
/// fmi2Fatal.
pub const FATAL: u32 = sys::fmi2Status_fmi2Fatal;

/// The name of a status value in a standard: `fmi2OK`, ..., `fmi2Pending`; `fmi3OK`, ...,
/// `fmi3Fatal` (3.0 has no pending).
pub fn status_name(version: FmiVersion, s: u32) -> &'static str {
    const FMI2: [&str; 6] = [
        "fmi2OK",
        "fmi2Warning",
        "fmi2Discard",
        "fmi2Error",
        "fmi2Fatal",
        "fmi2Pending",
    ];
    const FMI3: [&str; 5] = [
        "fmi3OK",
        "fmi3Warning",
        "fmi3Discard",
        "fmi3Error",
        "fmi3Fatal",
    ];
    let names: &[&str] = match version {
        FmiVersion::Fmi2 => &FMI2,
        FmiVersion::Fmi3 => &FMI3,
    };
    names
        .get(s as usize)
        .copied()
        .unwrap_or("an unknown status")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_names_follow_the_standard_s_numbers() {
        assert_eq!(status_name(FmiVersion::Fmi2, DISCARD), "fmi2Discard");
        assert_eq!(status_name(FmiVersion::Fmi2, 5), "fmi2Pending");
        assert_eq!(
            status_name(FmiVersion::Fmi3, sys3::fmi3Status_fmi3Fatal),
            "fmi3Fatal"
        );
        assert_eq!(status_name(FmiVersion::Fmi3, 5), "an unknown status");
        assert_eq!(sys3::fmi3Status_fmi3Discard, DISCARD);
    }
}
