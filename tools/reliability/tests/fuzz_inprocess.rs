//! The bounded fuzzer run over the C API, in-process (the `modelfree_fmu` rlib linked into
//! this test), with exact heap accounting: a counting global allocator sees every allocation
//! of the FMU, so after freeing every instance and FMU state the live heap must be back where
//! it was. 2 x 1500 sequences of up to 50 calls on two threads (different seeds).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicI64, Ordering};

use reliability::fuzz::{run, Options, Stats};
use reliability::host::Fixture;
use reliability::mem::rss_bytes;

struct Counting;

static LIVE: AtomicI64 = AtomicI64::new(0);

// SAFETY: forwards every request unchanged to the system allocator; only counts bytes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size() as i64, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size() as i64, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size() as i64, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LIVE.fetch_add(new_size as i64 - layout.size() as i64, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static A: Counting = Counting;

fn sequences() -> u64 {
    std::env::var("RELIABILITY_FUZZ_SEQUENCES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(if cfg!(debug_assertions) { 150 } else { 1500 })
}

fn report(label: &str, s: &Stats) -> String {
    let mut out = format!("{label}: {}\n", s.summary());
    for f in &s.findings {
        out.push_str(&format!("FINDING sequence {}: {}\n", f.sequence, f.what));
        for t in &f.trace {
            out.push_str(&format!("    {t}\n"));
        }
    }
    out
}

#[test]
fn fuzz_c_api_in_process() {
    let fx = Fixture::example("linear2x2");
    // Warm-up: lazily initialised std state (thread-locals, panic machinery) is allocated
    // once; the accounting starts after it.
    let warm = run(
        &fx,
        &Options {
            sequences: 40,
            seed: 999,
            ..Default::default()
        },
    );
    drop(warm);
    let live0 = LIVE.load(Ordering::Relaxed);
    let rss0 = rss_bytes();
    let n = sequences();
    let t0 = std::time::Instant::now();
    let results: Vec<Stats> = std::thread::scope(|s| {
        let hs: Vec<_> = [1u64, 2]
            .iter()
            .map(|&seed| {
                let fx = &fx;
                s.spawn(move || {
                    run(
                        fx,
                        &Options {
                            sequences: n,
                            seed,
                            max_ops: 50,
                            ..Default::default()
                        },
                    )
                })
            })
            .collect();
        hs.into_iter()
            .map(|h| h.join().expect("fuzz thread"))
            .collect()
    });
    let secs = t0.elapsed().as_secs_f64();
    let text: String = results
        .iter()
        .enumerate()
        .map(|(i, s)| report(&format!("seed {}", i + 1), s))
        .collect();
    let findings: usize = results.iter().map(|s| s.findings.len()).sum();
    let calls: u64 = results.iter().map(|s| s.calls).sum();
    drop(results);
    let live1 = LIVE.load(Ordering::Relaxed);
    let rss1 = rss_bytes();
    let grown = live1 - live0 - text.capacity() as i64;
    eprintln!("{text}{calls} calls in {secs:.1} s; live heap {live0} -> {live1} bytes (growth {grown} bytes net of this report); RSS {rss0} -> {rss1}");
    assert!(
        grown.abs() < 64 * 1024,
        "heap grew by {grown} bytes over {} sequences: something is not freed",
        2 * n
    );
    assert!(
        rss1 < rss0 + 16 * 1024 * 1024,
        "RSS grew from {rss0} to {rss1} bytes"
    );
    assert_eq!(findings, 0, "property violations:\n{text}");
}
