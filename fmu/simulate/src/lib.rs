//! `modelfree simulate`: a co-simulation master that couples a controller FMU with any FMI 2.0
//! co-simulation plant FMU, on the project's one FMU host ([`fmi_host`]).
//!
//! * [`Coupling`] loads both FMUs once and resolves their connections (explicit ones, then the
//!   default rule: plant `y[j]` -> controller `y[j]`, controller `u[i]` -> plant `u[i]`, plant
//!   `u_applied[i]` -> controller `u_applied[i]`);
//! * [`Run`] is one simulation on it (horizon, step, start values, input table, recorded
//!   variables), handed point by point to an [`Observer`]: a [`Trace`] in memory, a
//!   [`CsvWriter`], or the summary metrics of a batch ([`batch`]);
//! * [`run`] does it all for one [`Setup`] and returns the [`Trace`].
//!
//! [`ssp`] writes the loop as an SSP 1.0 archive and reads one back. The loop's call order is
//! documented in [`master`]; [`progress`] tells a progress display how
//! far a run has come. Every error is a [`SimError`] with a
//! one-line message naming the variable or the file and an exit code ([`error::exit`]).

pub mod batch;
pub mod error;
pub mod inputs;
pub mod master;
pub mod names;
mod plan;
pub mod progress;
pub mod ssp;
pub mod trace;

use std::path::PathBuf;

pub use error::SimError;
pub use inputs::InputTable;
pub use master::{parse_connection, Connection, Coupling, Flow, Observer, Outcome, Run, Session};
pub use names::{Side, Var};
pub use trace::{CsvWriter, Trace};

/// Everything one simulation needs: the two FMUs, the explicit connections and the run.
#[derive(Clone, Debug, Default)]
pub struct Setup {
    /// The controller FMU (a packaged `.fmu`).
    pub controller: PathBuf,
    /// The plant FMU.
    pub plant: PathBuf,
    /// Explicit connections `(output, input)`, e.g. `("plant.level", "controller.y[1]")`;
    /// the default rule connects the rest.
    pub connections: Vec<(String, String)>,
    /// The run.
    pub run: Run,
}

/// Loads both FMUs, simulates `setup.run` and returns what it recorded. A refused step
/// returns [`SimError::StepRefused`]; use [`Coupling::run`] with a [`Trace`] to keep the
/// points before it.
pub fn run(setup: &Setup) -> Result<Trace, SimError> {
    let coupling = Coupling::load(&setup.controller, &setup.plant, &setup.connections)?;
    let mut trace = Trace::default();
    coupling.run(&setup.run, &mut trace)?;
    Ok(trace)
}
