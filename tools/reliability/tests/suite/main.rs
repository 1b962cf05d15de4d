//! The reliability tests that share one test binary (one fat-LTO link): the fuzzer against the
//! packaged FMU, the hostile-host probes, 1000 instances across threads, the short soak, and
//! sensor faults in closed loop, one at a time ([`serial`]). The in-process fuzzer with heap accounting has its own binary
//! (tests/fuzz_inprocess.rs: it installs a counting global allocator).

/// Taken by every test of this binary, so that they run one at a time: two of them measure the
/// process's RSS (the fuzzer, the soak), which the others' heaps (a thousand instances) would
/// move if they ran beside them.
fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

mod fuzz_packaged;
mod hostile_probes;
mod many_instances;
mod sensor_faults;
mod soak;
