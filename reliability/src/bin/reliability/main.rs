//! `reliability`: the long-run tools of the reliability harness, one binary (one link with
//! the release profile's fat LTO instead of four).
//!
//! ```text
//! reliability fuzz [OPTIONS]      the C-API fuzzer (long runs; see fuzz.rs for the options)
//! reliability soak [CYCLES] [N]   the soak run (default 10 million cycles, 20 checkpoints)
//! reliability probe CASE          one hostile sequence, for tests/suite/hostile_probes.rs
//! reliability costs               cost of fmi2Instantiate, fmi2SetFMUstate, fmi2DoStep
//! ```

mod costs;
mod fuzz;
mod probe;
mod soak;

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let cmd = if args.is_empty() {
        String::new()
    } else {
        args.remove(0)
    };
    match cmd.as_str() {
        "fuzz" => fuzz::main(args),
        "soak" => soak::main(args),
        "probe" => probe::main(args),
        "costs" => costs::main(args),
        _ => {
            eprintln!("usage: reliability fuzz|soak|probe|costs ...");
            std::process::exit(2);
        }
    }
}
