//! Long fuzzer runs over the controller FMU's C API (see `reliability::fuzz`).
//!
//! ```text
//! reliability fuzz [--sequences N] [--seed S] [--ops N] [--hostile P] [--expensive]
//!          [--fmu PATH | --in-process | --config EXAMPLE] [--only K] [--trace] [--no-fail]
//! ```
//! Default: the library inside target/fmus/controller_linear2x2.fmu if it exists, else the
//! in-process rlib with examples/linear2x2.toml. Exit status 1 if any property was violated.

use std::time::Instant;

use reliability::fuzz::{run, Options};
use reliability::host::Fixture;
use reliability::mem::rss_bytes;

/// Options of `reliability fuzz`.
#[derive(clap::Args)]
pub struct Args {
    /// Number of call sequences.
    #[arg(long)]
    sequences: Option<u64>,
    /// Seed of the sequences (each sequence k has its own seed derived from it).
    #[arg(long)]
    seed: Option<u64>,
    /// Largest number of operations in one sequence.
    #[arg(long)]
    ops: Option<usize>,
    /// Share of hostile operations (bad arguments, wrong states), 0 to 1.
    #[arg(long)]
    hostile: Option<f64>,
    /// Include the expensive operations (restructuring, many instances).
    #[arg(long)]
    expensive: bool,
    /// The packaged FMU whose library is fuzzed (default: target/fmus/controller_linear2x2.fmu).
    #[arg(long, conflicts_with_all = ["in_process", "config"])]
    fmu: Option<std::path::PathBuf>,
    /// Fuzz the in-process rlib with examples/linear2x2.toml.
    #[arg(long)]
    in_process: bool,
    /// Fuzz the in-process rlib with examples/<CONFIG>.toml.
    #[arg(long)]
    config: Option<String>,
    /// Run only sequence K.
    #[arg(long, value_name = "K")]
    only: Option<u64>,
    /// Print every call.
    #[arg(long)]
    trace: bool,
    /// Exit 0 even with findings (scripts/memcheck judges memory errors only).
    #[arg(long)]
    no_fail: bool,
}

pub fn main(args: Args) {
    let mut opts = Options::default();
    opts.sequences = args.sequences.unwrap_or(opts.sequences);
    opts.seed = args.seed.unwrap_or(opts.seed);
    opts.max_ops = args.ops.unwrap_or(opts.max_ops);
    opts.hostile = args.hostile.unwrap_or(opts.hostile);
    opts.expensive = args.expensive;
    opts.only = args.only;
    opts.trace = args.trace;
    let no_fail = args.no_fail;
    let config = args
        .config
        .clone()
        .unwrap_or_else(|| "linear2x2".to_string());
    let fmu = if args.in_process || args.config.is_some() {
        None
    } else {
        args.fmu.or_else(Fixture::packaged_linear)
    };
    let fx = match &fmu {
        Some(p) => Fixture::from_fmu(p).unwrap_or_else(|e| {
            eprintln!("{}: {e}", p.display());
            std::process::exit(2)
        }),
        None => Fixture::example(&config),
    };
    let what = match &fmu {
        Some(p) => format!("{} (dlopen)", p.display()),
        None => format!("in-process rlib, examples/{config}.toml"),
    };
    let t0 = Instant::now();
    let rss0 = rss_bytes();
    let stats = run(&fx, &opts);
    let secs = t0.elapsed().as_secs_f64();
    let rss1 = rss_bytes();
    println!(
        "reliability fuzz: {what}, seed {}, {} ops/sequence max, hostile {:.2}, expensive {}",
        opts.seed, opts.max_ops, opts.hostile, opts.expensive
    );
    println!("{}", stats.summary());
    println!(
        "{secs:.1} s ({:.0} calls/s); RSS {:.1} MiB -> {:.1} MiB",
        stats.calls as f64 / secs,
        rss0 as f64 / 1048576.0,
        rss1 as f64 / 1048576.0
    );
    for f in &stats.findings {
        println!("FINDING sequence {}: {}", f.sequence, f.what);
        for t in &f.trace {
            println!("    {t}");
        }
    }
    if !stats.findings.is_empty() && !no_fail {
        std::process::exit(1);
    }
}
