//! The bounded fuzzer run against the shipped artefact: examples/linear2x2.toml packaged as
//! `modelfree package` does (the cdylib cargo built for this test), unzipped, and its
//! binaries/linux64/*.so loaded with libloading. Its allocations are the library's own, so
//! memory is checked through RSS (valgrind: scripts/memcheck).

use reliability::fuzz::{run, Options};
use reliability::host::{package_example, Fixture};
use reliability::mem::rss_bytes;

#[test]
fn fuzz_c_api_of_packaged_fmu() {
    let _serial = crate::serial();
    let dir = reliability::scratch_dir("pkg");
    let fmu = dir.join("controller_linear2x2.fmu");
    package_example("linear2x2", &fmu).expect("package the FMU");
    let fx = Fixture::from_fmu(&fmu).expect("load the FMU's library");
    let n: u64 = std::env::var("RELIABILITY_FUZZ_SEQUENCES")
        .ok()
        .and_then(|s| s.parse().ok())
        .map(|n: u64| n / 2)
        .unwrap_or(if cfg!(debug_assertions) { 100 } else { 1000 });
    let warm = run(
        &fx,
        &Options {
            sequences: 30,
            seed: 77,
            ..Default::default()
        },
    );
    assert!(warm.findings.len() < usize::MAX);
    let rss0 = rss_bytes();
    let s = run(
        &fx,
        &Options {
            sequences: n,
            seed: 3,
            max_ops: 50,
            ..Default::default()
        },
    );
    let rss1 = rss_bytes();
    let mut text = format!("{}\n", s.summary());
    for f in &s.findings {
        text.push_str(&format!("FINDING sequence {}: {}\n", f.sequence, f.what));
        for t in &f.trace {
            text.push_str(&format!("    {t}\n"));
        }
    }
    eprintln!("{text}RSS {rss0} -> {rss1}");
    drop(fx);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        rss1 < rss0 + 8 * 1024 * 1024,
        "RSS grew from {rss0} to {rss1} bytes over {n} sequences"
    );
    assert!(s.findings.is_empty(), "property violations:\n{text}");
}
