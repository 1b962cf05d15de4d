//! The reliability tests that share one test binary (one fat-LTO link): the fuzzer against the
//! packaged FMU, the hostile-host probes, 1000 instances across threads, the short soak, and
//! sensor faults in closed loop. The in-process fuzzer with heap accounting has its own binary
//! (tests/fuzz_inprocess.rs: it installs a counting global allocator).

mod fuzz_packaged;
mod hostile_probes;
mod many_instances;
mod sensor_faults;
mod soak;
