//! fmi2SetReal, fmi2DoStep and fmi2GetReal must not allocate after
//! initialisation (with debug logging off). Checked with a counting global
//! allocator through the exported C functions.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::CString;

use fmi2_slave::sys;
use passthrough::__fmi2_exports as fmi;
use passthrough::Var;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: forwards every request unchanged to the system allocator; the
// counter only touches const-initialised thread-locals (no allocation).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            COUNT.with(|n| n.set(n.get() + 1));
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            COUNT.with(|n| n.set(n.get() + 1));
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn set_step_get_do_not_allocate() {
    let name = CString::new("alloc-test").unwrap();
    let guid = CString::new(passthrough::guid()).unwrap();
    let callbacks = sys::fmi2CallbackFunctions {
        logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    // SAFETY: all pointers are valid for the calls (FMI contract), the
    // instance is used from this thread only and freed at the end.
    unsafe {
        let c = fmi::fmi2Instantiate(
            name.as_ptr(),
            sys::fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            &callbacks,
            0,
            0,
        );
        assert!(!c.is_null());
        assert_eq!(fmi::fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi::fmi2EnterInitializationMode(c), 0);
        assert_eq!(fmi::fmi2ExitInitializationMode(c), 0);

        let vr_in = [passthrough::vr(Var::Y), passthrough::vr(Var::Gain)];
        let vr_out = [passthrough::vr(Var::U)];
        let mut out = [0.0f64; 1];
        let mut t = 0.0;
        let h = 1e-3;

        COUNTING.with(|f| f.set(true));
        for k in 0..10_000 {
            let vals = [k as f64 * 0.5, 2.0];
            assert_eq!(fmi::fmi2SetReal(c, vr_in.as_ptr(), 2, vals.as_ptr()), 0);
            assert_eq!(fmi::fmi2DoStep(c, t, h, 1), 0);
            assert_eq!(fmi::fmi2GetReal(c, vr_out.as_ptr(), 1, out.as_mut_ptr()), 0);
            assert_eq!(out[0], k as f64);
            t += h;
        }
        COUNTING.with(|f| f.set(false));
        let n = COUNT.with(|n| n.get());
        assert_eq!(n, 0, "hot path allocated {n} times");
        // the counter does count (sanity check of the test itself)
        COUNTING.with(|f| f.set(true));
        let v = std::hint::black_box(vec![1u8; 3]);
        COUNTING.with(|f| f.set(false));
        drop(v);
        assert_eq!(COUNT.with(|n| n.get()), 1);

        assert_eq!(fmi::fmi2Terminate(c), 0);
        fmi::fmi2FreeInstance(c);
    }
}
