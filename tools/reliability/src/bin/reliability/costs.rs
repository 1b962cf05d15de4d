//! `reliability costs`: cost of the expensive FMI calls of the controller FMU (instantiate, SetFMUstate, reset).
use std::time::Instant;

use fmi_host::call;
use reliability::host::{Fixture, Inst, Recorder};

pub fn main() {
    for name in ["linear2x2", "three_tanks"] {
        let fx = Fixture::example(name);
        let rec = Recorder::new();
        let n = 200;
        let t0 = Instant::now();
        for _ in 0..n {
            let c = fx.instantiate("x", &rec, false);
            // SAFETY: live instance.
            unsafe { call!(fx.fns.free_instance)(c) };
        }
        let inst = t0.elapsed().as_secs_f64() / n as f64;
        let i = Inst::ready(&fx, "y", &rec, 0.0).unwrap();
        let mut st = std::ptr::null_mut();
        // SAFETY: live instance and state.
        unsafe { call!(fx.fns.get_fmu_state)(i.c, &mut st) };
        let t0 = Instant::now();
        for _ in 0..n {
            // SAFETY: live instance and state.
            unsafe { call!(fx.fns.set_fmu_state)(i.c, st) };
        }
        let set = t0.elapsed().as_secs_f64() / n as f64;
        let t0 = Instant::now();
        for k in 0..n {
            i.do_step(k as f64 * fx.config.sample_period, fx.config.sample_period);
        }
        let step = t0.elapsed().as_secs_f64() / n as f64;
        // SAFETY: live instance and state.
        unsafe { call!(fx.fns.free_fmu_state)(i.c, &mut st) };
        println!(
            "{name}: fmi2Instantiate {:.3} ms, fmi2SetFMUstate {:.3} ms, fmi2DoStep {:.2} us",
            inst * 1e3,
            set * 1e3,
            step * 1e6
        );
    }
}
