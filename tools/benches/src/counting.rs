//! A counting global allocator: forwards to the system allocator and, while counting is on in
//! the current thread, counts allocations (alloc, alloc_zeroed, realloc) and bytes.
//!
//! Install it in a test or binary with
//! `#[global_allocator] static A: modelfree_bench::counting::Counting = modelfree_bench::counting::Counting;`
//! Counting is per thread (const thread-locals, which never allocate), so tests running in
//! parallel do not see each other's allocations.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The allocator.
pub struct Counting;

/// What was counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// Number of alloc, alloc_zeroed and realloc calls.
    pub allocations: u64,
    /// Number of dealloc calls.
    pub frees: u64,
    /// Bytes requested by alloc/alloc_zeroed, plus growth by realloc.
    pub bytes_allocated: u64,
    /// Bytes released by dealloc, plus shrinkage by realloc.
    pub bytes_freed: u64,
}

impl Counts {
    /// Bytes still held (allocated minus freed).
    pub fn live_bytes(&self) -> i64 {
        self.bytes_allocated as i64 - self.bytes_freed as i64
    }
}

thread_local! {
    static ON: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
    static FREES: Cell<u64> = const { Cell::new(0) };
    static BYTES: Cell<u64> = const { Cell::new(0) };
    static FREED: Cell<u64> = const { Cell::new(0) };
}

fn bump(c: &'static std::thread::LocalKey<Cell<u64>>, by: u64) {
    let _ = c.try_with(|v| v.set(v.get() + by));
}

fn on() -> bool {
    ON.try_with(|c| c.get()).unwrap_or(false)
}

/// Reset the counters of this thread and start counting.
pub fn start() {
    for c in [&ALLOCS, &FREES, &BYTES, &FREED] {
        let _ = c.try_with(|v| v.set(0));
    }
    let _ = ON.try_with(|c| c.set(true));
}

/// Stop counting in this thread and return the counts since [`start`].
pub fn stop() -> Counts {
    let _ = ON.try_with(|c| c.set(false));
    read()
}

/// The counts since [`start`] (counting goes on).
pub fn read() -> Counts {
    let get = |c: &'static std::thread::LocalKey<Cell<u64>>| c.try_with(|v| v.get()).unwrap_or(0);
    Counts {
        allocations: get(&ALLOCS),
        frees: get(&FREES),
        bytes_allocated: get(&BYTES),
        bytes_freed: get(&FREED),
    }
}

// SAFETY: every request is forwarded unchanged to the system allocator; the bookkeeping only
// touches const-initialised thread-locals, which never allocate.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if on() {
            bump(&ALLOCS, 1);
            bump(&BYTES, layout.size() as u64);
        }
        // SAFETY: the caller's contract, forwarded.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if on() {
            bump(&ALLOCS, 1);
            bump(&BYTES, layout.size() as u64);
        }
        // SAFETY: the caller's contract, forwarded.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if on() {
            bump(&FREES, 1);
            bump(&FREED, layout.size() as u64);
        }
        // SAFETY: the caller's contract, forwarded.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if on() {
            bump(&ALLOCS, 1);
            let old = layout.size() as u64;
            let new = new_size as u64;
            if new >= old {
                bump(&BYTES, new - old);
            } else {
                bump(&FREED, old - new);
            }
        }
        // SAFETY: the caller's contract, forwarded.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}
