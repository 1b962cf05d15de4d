//! SSP 1.0 (System Structure and Parameterization, Modelica Association): the loop
//! `modelfree simulate` runs, as one `.ssp` archive that other co-simulation engines (libcosim,
//! ecos, OMSimulator) run, and such an archive read back and run here.
//!
//! An exported archive holds:
//! ```text
//! SystemStructure.ssd        the two components, their connectors, every connection of the
//!                            run, its start values (one inline parameter set per component)
//!                            and its experiment (start, stop, and the step as the OSP's
//!                            fixed-step annotation, which libcosim reads)
//! resources/controller.fmu
//! resources/plant.fmu
//! ```
//! The components are named after the master's sides, `controller` and `plant`, which is how
//! the reader tells them apart ([`Side::prefix`]).

mod read;
mod write;
pub mod xml;

pub use read::{is_ssp, open, Opened};
pub use write::export;

use crate::names::Side;

/// The system description's file in the archive.
pub const SSD_FILE: &str = "SystemStructure.ssd";

/// The name of every component's parameter set. ecos applies parameter sets only when asked
/// for one by name when the simulation starts (`init(0, "start_values")`), and then every
/// component's set of that name.
pub const PARAMETER_SET: &str = "start_values";

/// The sides, in the order the archive lists them.
const SIDES: [Side; 2] = [Side::Controller, Side::Plant];

/// Where a side's FMU is in an exported archive.
fn fmu_entry(side: Side) -> String {
    format!("resources/{side}.fmu")
}
