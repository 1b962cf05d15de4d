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

pub fn main(args: Vec<String>) {
    let mut opts = Options::default();
    let mut fmu: Option<std::path::PathBuf> = Fixture::packaged_linear();
    let mut config = "linear2x2".to_string();
    let mut no_fail = false;
    let mut it = args.iter();
    let num = |s: Option<&String>| -> u64 {
        s.and_then(|s| s.parse().ok()).unwrap_or_else(|| {
            eprintln!("expected a number");
            std::process::exit(2)
        })
    };
    while let Some(a) = it.next() {
        match a.as_str() {
            "--sequences" => opts.sequences = num(it.next()),
            "--seed" => opts.seed = num(it.next()),
            "--ops" => opts.max_ops = num(it.next()) as usize,
            "--hostile" => opts.hostile = it.next().and_then(|s| s.parse().ok()).unwrap_or(0.35),
            "--expensive" => opts.expensive = true,
            "--only" => opts.only = Some(num(it.next())),
            "--trace" => opts.trace = true,
            // Exit 0 even with findings (scripts/memcheck judges memory errors only).
            "--no-fail" => no_fail = true,
            "--fmu" => fmu = it.next().map(Into::into),
            "--in-process" => fmu = None,
            "--config" => {
                config = it.next().cloned().unwrap_or_default();
                fmu = None
            }
            _ => {
                eprintln!("usage: reliability fuzz [--sequences N] [--seed S] [--ops N] [--hostile P] [--expensive] [--fmu PATH | --in-process | --config EXAMPLE] [--only K] [--trace] [--no-fail]");
                std::process::exit(2);
            }
        }
    }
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
