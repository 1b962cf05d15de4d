//! Performance benchmarks of the model-free controller (issue "Performance: measured, compared,
//! and close to the limit").
//!
//! * [`setup`]: the paper's 2x2 configuration at 10/100/1000 taps and the deterministic input
//!   sequence every benchmark feeds (the same in Rust, through the C API and in numpy);
//! * the FMUs themselves are loaded by the project's one host, `fmi_host`;
//! * [`cfmu`]: the pass-through FMU written in C (the FMI floor of a C implementation);
//! * [`counting`]: a counting global allocator (allocation test, instance memory);
//! * [`inproc`]: the controller FMU linked as an rlib, its `fmi2*` functions called in-process;
//! * [`flops`]: the floating-point work a control cycle needs (the lower bound);
//! * [`proto`]: prototypes of the recommended core changes, benchmarked beside the current code;
//! * [`results`]: reading criterion's estimates and the JSON files the report is made of.

pub mod cfmu;
pub mod counting;
pub mod flops;
pub mod inproc;
pub mod proto;
pub mod results;
pub mod setup;

use std::path::PathBuf;

pub use reliability::workspace_root;

/// Directory holding the benchmark FMUs (`MODELFREE_BENCH_FMUS`, default `target/bench-fmus`).
pub fn fmu_dir() -> PathBuf {
    std::env::var_os("MODELFREE_BENCH_FMUS")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("target/bench-fmus"))
}

/// Directory for the JSON results of one `scripts/bench-performance` run
/// (`MODELFREE_BENCH_OUT`, default `target/bench-performance`).
pub fn out_dir() -> PathBuf {
    std::env::var_os("MODELFREE_BENCH_OUT")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("target/bench-performance"))
}
