//! Memory figures of this process, from /proc (Linux).

/// Resident set size in bytes (0 if /proc is unavailable).
pub fn rss_bytes() -> u64 {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap_or_default();
    let pages: u64 = statm
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    pages * 4096
}

/// Whether this process runs under valgrind (its preload is in the environment).
pub fn under_valgrind() -> bool {
    std::env::var("LD_PRELOAD")
        .map(|v| v.contains("valgrind") || v.contains("vgpreload"))
        .unwrap_or(false)
}
