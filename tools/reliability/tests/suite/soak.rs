//! The short soak (200 000 control cycles through the C API, in-process; the 10-million run is
//! `target/release/reliability soak`, figures in reports/reliability/README.md): no NaN, u within its
//! limits, RSS flat after the first checkpoint, and the estimates — on the sliding-moment
//! engine — within rounding of a fresh direct-FIR estimator fed the last window, without
//! growth over the run.

use reliability::soak::soak_fmu;

#[test]
fn soak_200k_cycles() {
    let _serial = crate::serial();
    let cycles: u64 = std::env::var("RELIABILITY_SOAK_CYCLES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(if cfg!(debug_assertions) {
            20_000
        } else {
            200_000
        });
    let r = soak_fmu(cycles, 10);
    eprintln!("{r:#?}");
    assert_eq!(r.cycles, cycles);
    assert!(
        r.sliding_moments.iter().all(|&b| b),
        "the soak configuration should run the sliding-moment engine: {:?}",
        r.sliding_moments
    );
    assert_eq!(r.nan_outputs, 0, "NaN/inf outputs");
    assert!(r.max_abs_u <= 50.0, "u beyond its limits: {}", r.max_abs_u);
    let rss0 = r.rss.first().expect("checkpoints").1;
    let rss1 = r.rss.last().expect("checkpoints").1;
    assert!(
        rss1 <= rss0 + 256 * 1024,
        "RSS grew from {rss0} to {rss1} bytes"
    );
    // Rounding of the moments (restarted every two windows) stays at the 1e-12 level of a
    // signal of size ~3; a drift would grow with the cycle count.
    for (k, d) in &r.drift {
        for (n, &x) in d.iter().enumerate() {
            assert!(
                x < 1e-9,
                "cycle {k}: order-{n} estimate off by {x} from a fresh estimator"
            );
        }
    }
    for (k, d) in &r.bare_drift {
        assert!(*d < 1e-8, "bare estimator, push {k}: off by {d}");
    }
    let first = r.bare_drift.first().expect("bare checkpoints").1;
    let last = r.bare_drift.last().expect("bare checkpoints").1;
    assert!(
        last < 100.0 * first.max(1e-12),
        "sliding moments drift: {first} -> {last}"
    );
}
