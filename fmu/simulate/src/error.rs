//! What can go wrong in a simulation: one variant per mistake a user makes, each with a one-line
//! message naming the variable or the file, and a distinct exit code for the command line.

use std::fmt;

use crate::names::Side;

/// Exit codes of `modelfree simulate` (0 is success; 1 and 2 keep their meaning in the other
/// commands: an unreadable file or invalid configuration, and a usage error).
pub mod exit {
    /// An I/O error or an invalid controller configuration.
    pub const IO: u8 = 1;
    /// A bad option value (step, stop time, connection syntax, ...).
    pub const USAGE: u8 = 2;
    /// A name that is not a variable of either FMU (or is one of both, unprefixed).
    pub const UNKNOWN_VARIABLE: u8 = 3;
    /// A variable used against its causality or type (an input connected to an input, a start
    /// value for an output, ...).
    pub const CAUSALITY: u8 = 4;
    /// An FMU with no co-simulation interface (model exchange only).
    pub const MODEL_EXCHANGE_ONLY: u8 = 5;
    /// An FMU with no binary for this platform.
    pub const NO_BINARY: u8 = 6;
    /// An input file that cannot be used (a column that is not a variable, bad numbers, ...).
    pub const INPUT_FILE: u8 = 7;
    /// An FMU refused a step (fmi2Discard, fmi2Error): the output ends at the last good point.
    pub const STEP_REFUSED: u8 = 8;
    /// Another FMU call failed (instantiation, initialisation, get/set).
    pub const FMU_CALL: u8 = 9;
    /// An SSP that cannot be run: a malformed `SystemStructure.ssd` or `.ssv`, a missing FMU,
    /// a connector or parameter no FMU has.
    pub const SSP: u8 = 10;
}

/// A simulation that could not be set up or did not finish.
#[derive(Debug)]
pub enum SimError {
    /// A file could not be read or written.
    Io(String),
    /// An option value that cannot be used.
    Usage(String),
    /// A name that does not name exactly one variable.
    UnknownVariable(String),
    /// A variable used against its causality or type.
    Causality(String),
    /// An FMU that could not be loaded (the kind says why).
    Load(fmi_host::fmu::LoadError),
    /// An input file that cannot be used.
    InputFile(String),
    /// An FMU refused the step from `t` (fmi2Discard or fmi2Error); the points before it were
    /// delivered (`points` of them).
    StepRefused {
        /// Which FMU.
        side: Side,
        /// Start of the refused step (s).
        t: f64,
        /// The step (s).
        h: f64,
        /// fmi2Discard, fmi2Error or fmi2Fatal.
        status: &'static str,
        /// What the FMU logged about it, joined on one line.
        log: String,
        /// Communication points delivered before the refusal.
        points: usize,
    },
    /// Another FMU call failed.
    FmuCall(String),
    /// An SSP that cannot be run (the message names the file and the element).
    Ssp(String),
}

impl SimError {
    /// The exit code of `modelfree simulate` for this error (see [`exit`]).
    pub fn exit_code(&self) -> u8 {
        use fmi_host::fmu::LoadErrorKind as K;
        match self {
            SimError::Io(_) => exit::IO,
            SimError::Usage(_) => exit::USAGE,
            SimError::UnknownVariable(_) => exit::UNKNOWN_VARIABLE,
            SimError::Causality(_) => exit::CAUSALITY,
            SimError::Load(e) => match e.kind {
                K::ModelExchangeOnly => exit::MODEL_EXCHANGE_ONLY,
                K::NoBinary => exit::NO_BINARY,
                K::Archive | K::Description | K::Library => exit::IO,
            },
            SimError::InputFile(_) => exit::INPUT_FILE,
            SimError::StepRefused { .. } => exit::STEP_REFUSED,
            SimError::FmuCall(_) => exit::FMU_CALL,
            SimError::Ssp(_) => exit::SSP,
        }
    }
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::Io(m)
            | SimError::Usage(m)
            | SimError::UnknownVariable(m)
            | SimError::Causality(m)
            | SimError::InputFile(m)
            | SimError::FmuCall(m)
            | SimError::Ssp(m) => f.write_str(m),
            SimError::Load(e) => write!(f, "{e}"),
            SimError::StepRefused {
                side,
                t,
                h,
                status,
                log,
                ..
            } => {
                write!(
                    f,
                    "the {side} refused the step from t = {t} s (h = {h} s): {status}"
                )?;
                if !log.is_empty() {
                    write!(f, ": {log}")?;
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for SimError {}

/// fmpy's label of an fmi2Status in a log line (`[WARNING] ...`).
pub fn status_label(s: u32) -> &'static str {
    match s {
        fmi_host::OK => "OK",
        fmi_host::WARNING => "WARNING",
        fmi_host::DISCARD => "DISCARD",
        fmi_host::ERROR => "ERROR",
        fmi_host::FATAL => "FATAL",
        _ => "PENDING",
    }
}
