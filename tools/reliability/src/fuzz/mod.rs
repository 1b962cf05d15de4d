//! Property-based fuzzer over the FMI 2.0 C API of the controller FMU.
//!
//! Each *sequence* (its own seed, derived from the run seed and the sequence number) drives one
//! instance with a mix of
//! * **legal calls**, generated from a shadow of the FMI state machine (state, time, stop time):
//!   inputs and tunables with sane values, steps, output reads, FMU-state save/restore and
//!   serialisation round trips, terminate/reset; and
//! * **hostile calls**: any function in any state with random arguments — unknown or wrong-type
//!   value references, NULL arrays with non-zero lengths, NaN/inf/huge/subnormal values, bad
//!   times and step sizes, foreign instance and state pointers, NULL out-pointers, undersized
//!   buffers, corrupted/truncated/extended/random/crafted (checksum recomputed) state blobs,
//!   unknown or non-UTF-8 log categories, bad fmi2Instantiate arguments.
//!
//! Properties checked:
//! 1. no call panics into `fmi2Fatal` and none crashes or hangs (a watchdog aborts the process
//!    with the call on stderr if one takes longer than [`Options::call_timeout`]);
//! 2. every status other than fmi2OK on a live instance comes with at least one log message
//!    of status > OK naming the function, passed through a `"%s"` format;
//! 3. a *refused* call (the layer's "`<function>: <problem> (state <S>)`", or any fmi2Error
//!    of a call that does not change the state machine) changes nothing: at the end a fresh
//!    instance is driven by the same sequence without the refused calls and every output of
//!    every call (statuses, all values read, every serialized FMU state) must be bit-identical;
//! 4. memory: everything is freed at the end of each sequence (the caller measures heap/RSS).
//!
//! Reproduce one sequence: `reliability fuzz --seed S --only N --trace`.

mod exec;
mod gen;
mod ops;
mod sequence;
mod shadow;

use std::time::Duration;

pub use sequence::{run, sequence_seed};

/// Run settings.
#[derive(Clone, Debug)]
pub struct Options {
    /// Number of sequences.
    pub sequences: u64,
    /// Run seed (sequence k uses a seed derived from this and k).
    pub seed: u64,
    /// Calls per sequence (before the final checkpoint), at most.
    pub max_ops: usize,
    /// Probability that a call is hostile.
    pub hostile: f64,
    /// Also use values that make a single call cost a lot (windows of 1e6 taps, steps of
    /// 1e6 s or more): off for the bounded run, see the report.
    pub expensive: bool,
    /// Run only this sequence number (for reproducing a finding).
    pub only: Option<u64>,
    /// Print every call of every sequence to stderr.
    pub trace: bool,
    /// A call taking longer than this aborts the process (a hang); zero: no watchdog (the
    /// caller has its own).
    pub call_timeout: Duration,
    /// Draw every decision of the sequences from these bytes first ([`Rng::from_bytes`]):
    /// how a coverage-guided fuzzer (tools/fuzz/) drives this generator.
    pub tape: Option<Vec<u8>>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            sequences: 1000,
            seed: 1,
            max_ops: 80,
            hostile: 0.35,
            expensive: false,
            only: None,
            trace: false,
            call_timeout: Duration::from_secs(20),
            tape: None,
        }
    }
}

/// A property violation.
#[derive(Clone, Debug)]
pub struct Finding {
    pub sequence: u64,
    pub what: String,
    /// The last calls before the violation.
    pub trace: Vec<String>,
}

/// Figures of a run.
#[derive(Clone, Debug, Default)]
pub struct Stats {
    pub sequences: u64,
    /// FMI calls made (fuzzed instances, replays, instantiations).
    pub calls: u64,
    pub hostile_calls: u64,
    pub legal_calls: u64,
    /// Calls per returned status (OK, Warning, Discard, Error, Fatal, Pending/other).
    pub by_status: [u64; 6],
    /// Calls classified as refusals (dropped from the replay).
    pub refusals: u64,
    /// Model failures kept in the replay (e.g. too many NaN samples in a row).
    pub model_failures: u64,
    pub instantiations_refused: u64,
    pub blobs_refused: u64,
    pub blobs_accepted_crafted: u64,
    pub replays: u64,
    pub replayed_calls: u64,
    /// f64/i32/byte values compared bit for bit between fuzzed and replay instances.
    pub values_compared: u64,
    /// Refused fmi2GetReal/GetInteger calls that took the pending sample first (benign).
    pub refused_reads_that_sampled: u64,
    pub findings: Vec<Finding>,
}

impl Stats {
    fn add(&mut self, o: &Stats) {
        self.sequences += o.sequences;
        self.calls += o.calls;
        self.hostile_calls += o.hostile_calls;
        self.legal_calls += o.legal_calls;
        for i in 0..6 {
            self.by_status[i] += o.by_status[i];
        }
        self.refusals += o.refusals;
        self.model_failures += o.model_failures;
        self.instantiations_refused += o.instantiations_refused;
        self.blobs_refused += o.blobs_refused;
        self.blobs_accepted_crafted += o.blobs_accepted_crafted;
        self.replays += o.replays;
        self.replayed_calls += o.replayed_calls;
        self.values_compared += o.values_compared;
        self.refused_reads_that_sampled += o.refused_reads_that_sampled;
        self.findings.extend(o.findings.iter().cloned());
    }

    /// One-paragraph summary.
    pub fn summary(&self) -> String {
        format!(
            "{} sequences, {} FMI calls ({} legal, {} hostile; by status OK {} / Warning {} / Discard {} / Error {} / Fatal {}), {} refusals (all logged unless listed), {} model failures, {} instantiations refused, {} state blobs refused, {} crafted blobs accepted, {} replays ({} calls, {} values compared bit for bit), {} refused reads that took the pending sample first, {} findings",
            self.sequences,
            self.calls,
            self.legal_calls,
            self.hostile_calls,
            self.by_status[0],
            self.by_status[1],
            self.by_status[2],
            self.by_status[3],
            self.by_status[4],
            self.refusals,
            self.model_failures,
            self.instantiations_refused,
            self.blobs_refused,
            self.blobs_accepted_crafted,
            self.replays,
            self.replayed_calls,
            self.values_compared,
            self.refused_reads_that_sampled,
            self.findings.len()
        )
    }
}
