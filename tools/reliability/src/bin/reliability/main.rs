//! `reliability`: the long-run tools of the reliability harness, one binary (one link with
//! the release profile's fat LTO instead of four).
//!
//! ```text
//! reliability fuzz [OPTIONS]      the C-API fuzzer (long runs; see fuzz.rs and reliability::fuzz::Options)
//! reliability soak [CYCLES] [N]   the soak run (default 10 million cycles, 20 checkpoints)
//! reliability probe CASE          one hostile sequence, for tests/suite/hostile_probes.rs
//! reliability costs               cost of fmi2Instantiate, fmi2SetFMUstate, fmi2DoStep
//! ```

use clap::{Parser, Subcommand};

mod costs;
mod fuzz;
mod probe;
mod soak;

/// The long-run tools of the reliability harness.
#[derive(Parser)]
#[command(
    version,
    about,
    after_help = "See reports/reliability/README.md for what each run shows."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The C-API fuzzer (long runs); exit status 1 if any property was violated.
    Fuzz(fuzz::Args),
    /// The soak run: many control cycles through the C API, with RSS and drift checkpoints.
    Soak(soak::Args),
    /// One hostile call sequence (run by tests/suite/hostile_probes.rs in a child process).
    Probe {
        #[command(subcommand)]
        case: probe::Case,
    },
    /// Cost of fmi2Instantiate, fmi2SetFMUstate and fmi2DoStep.
    Costs,
}

fn main() {
    match Cli::parse().command {
        Command::Fuzz(a) => fuzz::main(a),
        Command::Soak(a) => soak::main(a),
        Command::Probe { case } => probe::main(case),
        Command::Costs => costs::main(),
    }
}
