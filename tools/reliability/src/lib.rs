//! Reliability harness for the controller FMU (issue "Reliability: hostile hosts, bad data,
//! many instances, long runs").
//!
//! * [`host`]: the FMI 2.0 functions of the controller, either linked in-process (the
//!   `modelfree_fmu` rlib) or loaded with `libloading` from the shared library inside a packaged
//!   `.fmu`, plus a recording logger (a small C function, since the FMI logger is variadic).
//! * [`fuzz`]: the property-based fuzzer over the C API (seeded, reproducible).
//! * [`rng`], [`mem`]: a seeded PRNG, memory figures (FMUs are extracted by `fmi_host`).
//!
//! Everything here is test code: nothing ships.

pub mod fuzz;
pub mod host;
pub mod mem;
pub mod rng;
pub mod soak;

use std::path::PathBuf;

/// The workspace root (two levels above this crate: tools/<crate>).
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .expect("the crate lives in tools/<crate>")
        .to_path_buf()
}

/// `examples/<name>.toml`.
pub fn example(name: &str) -> PathBuf {
    workspace_root()
        .join("examples")
        .join(format!("{name}.toml"))
}

/// A fresh, empty scratch directory under the system temp dir, unique per process and call.
pub fn scratch_dir(tag: &str) -> PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!(
        "modelfree-reliability-{}-{tag}-{n}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create scratch dir");
    d
}
