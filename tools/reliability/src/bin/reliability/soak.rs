//! `reliability soak [CYCLES] [CHECKPOINTS]`: the long soak run (default 10 million control cycles through
//! the C API, 20 checkpoints); prints the figures for reports/reliability/README.md.

use reliability::soak::soak_fmu;

/// Options of `reliability soak`.
#[derive(clap::Args)]
pub struct Args {
    /// Control cycles through the C API.
    #[arg(default_value_t = 10_000_000)]
    cycles: u64,
    /// Checkpoints (RSS and drift are read at each).
    #[arg(default_value_t = 20)]
    checkpoints: u64,
}

pub fn main(args: Args) {
    let r = soak_fmu(args.cycles, args.checkpoints);
    println!(
        "{} control cycles through the C API in {:.1} s ({:.2} us/cycle); sliding moments per channel {:?}",
        r.cycles,
        r.seconds,
        r.seconds * 1e6 / r.cycles as f64,
        r.sliding_moments
    );
    println!("NaN outputs: {}; max |u| = {}", r.nan_outputs, r.max_abs_u);
    for ((k, d), (_, rss)) in r.drift.iter().zip(&r.rss) {
        println!(
            "cycle {k:>10}: RSS {:.2} MiB, |FMU - fresh direct estimator| order 0 {:.3e}, 1 {:.3e}, 2 {:.3e}",
            *rss as f64 / 1048576.0,
            d[0],
            d[1],
            d[2]
        );
    }
    for (k, d) in &r.bare_drift {
        println!("bare sliding-moment estimator, push {k:>10}: max |difference| {d:.3e}");
    }
}
