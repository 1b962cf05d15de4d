//! fmi2SetReal, fmi2DoStep and fmi2GetReal of the controller FMU allocate nothing after
//! instantiation and initialisation: the FMU crate (`modelfree_fmu`) linked as an rlib, its
//! exported functions called in-process, a counting global allocator. Covered: 10 taps (direct
//! FIR) and 1000 taps (sliding moments), and the three orders a master uses: set → doStep →
//! get, set y → get u → doStep (direct feedthrough), and a redone sample (set → get → set other
//! values at the same instant → get → doStep). Also fmi2SetFMUstate of the instance's own state,
//! and every sample of the identification experiment (mode = 3).

use modelfree_bench::counting::{self, Counting};
use modelfree_bench::inproc::{cycle_vrs, value_reference, Controller, Resources};
use modelfree_bench::setup::{config_with_taps, Inputs, Regime};

#[global_allocator]
static A: Counting = Counting;

const H: f64 = 0.01;
const CYCLES: u64 = 10_000;

fn check(taps: usize, sliding_moments: bool) {
    let cfg = config_with_taps(taps);
    let engine = modelfree_core::controller::Controller::new(&cfg).expect("valid configuration");
    for j in 0..engine.m() {
        assert_eq!(engine.estimator(j).len(), taps);
        assert_eq!(
            engine.estimator(j).uses_sliding_moments(),
            sliding_moments,
            "{taps} taps, channel {}: not the engine this test is meant to cover",
            j + 1
        );
    }
    let res = Resources::new(&cfg);
    let (vr_in, vr_out) = cycle_vrs(&cfg);
    let inputs = Inputs::new();
    let mut c = Controller::instantiate(&res, "no-alloc");
    c.initialise();
    let mut out = [0.0; 2];
    let mut k: u64 = 0;
    let mut cycle = |c: &mut Controller, k: &mut u64, order: u64| {
        let y = inputs.y(*k);
        let sp = Regime::Moving.setpoint(*k);
        let v = [y[0], y[1], sp[0], sp[1]];
        let t = *k as f64 * H;
        match order {
            0 => {
                assert_eq!(c.set_real(&vr_in, &v), 0);
                assert_eq!(c.do_step(t, H), 0);
                assert_eq!(c.get_real(&vr_out, &mut out), 0);
            }
            1 => {
                assert_eq!(c.set_real(&vr_in, &v), 0);
                assert_eq!(c.get_real(&vr_out, &mut out), 0);
                assert_eq!(c.do_step(t, H), 0);
            }
            _ => {
                assert_eq!(c.set_real(&vr_in, &v), 0);
                assert_eq!(c.get_real(&vr_out, &mut out), 0);
                let again = [v[0] + 1e-3, v[1] - 1e-3, v[2], v[3]];
                assert_eq!(c.set_real(&vr_in, &again), 0);
                assert_eq!(c.get_real(&vr_out, &mut out), 0);
                assert_eq!(c.do_step(t, H), 0);
            }
        }
        assert!(out.iter().all(|u| u.is_finite()));
        *k += 1;
    };
    // Warm-up: fill the windows and both moment accumulators, visit every order once.
    for i in 0..3 * taps as u64 + 30 {
        cycle(&mut c, &mut k, i % 3);
    }
    for (order, name) in [
        (0, "set -> doStep -> get"),
        (1, "set y -> get u -> doStep"),
        (2, "set -> get -> set again -> get -> doStep"),
    ] {
        counting::start();
        for _ in 0..CYCLES {
            cycle(&mut c, &mut k, order);
        }
        let n = counting::stop();
        assert_eq!(
            n.allocations, 0,
            "{taps} taps, {name}: {} allocations ({} bytes) in {CYCLES} cycles",
            n.allocations, n.bytes_allocated
        );
    }
}

/// fmi2SetFMUstate of a state saved by the same instance (a master rolling back a step)
/// restores in place: after the first restore (which takes the decoding buffer) no
/// allocation, and the run continues as from the saved instant.
fn check_restore(taps: usize) {
    let cfg = config_with_taps(taps);
    let res = Resources::new(&cfg);
    let (vr_in, vr_out) = cycle_vrs(&cfg);
    let inputs = Inputs::new();
    let mut c = Controller::instantiate(&res, "no-alloc-restore");
    c.initialise();
    let run = |c: &mut Controller, k0: u64, n: u64| -> Vec<f64> {
        let mut us = Vec::new();
        for k in k0..k0 + n {
            let y = inputs.y(k);
            let sp = Regime::Moving.setpoint(k);
            let mut out = [0.0; 2];
            assert_eq!(c.set_real(&vr_in, &[y[0], y[1], sp[0], sp[1]]), 0);
            assert_eq!(c.get_real(&vr_out, &mut out), 0);
            assert_eq!(c.do_step(k as f64 * H, H), 0);
            us.extend_from_slice(&out);
        }
        us
    };
    let k0 = 3 * taps as u64 + 10;
    run(&mut c, 0, k0);
    let mut state = std::ptr::null_mut();
    // SAFETY (here and below): `state` is NULL, then the state this instance returned, freed
    // once at the end.
    assert_eq!(unsafe { c.get_fmu_state(&mut state) }, 0);
    let first = run(&mut c, k0, 50);
    assert_eq!(unsafe { c.set_fmu_state(state) }, 0);
    assert_eq!(
        run(&mut c, k0, 50),
        first,
        "{taps} taps: the first rerun differs"
    );
    for _ in 0..3 {
        counting::start();
        let status = unsafe { c.set_fmu_state(state) };
        let n = counting::stop();
        assert_eq!(status, 0);
        assert_eq!(
            n.allocations, 0,
            "{taps} taps: fmi2SetFMUstate made {} allocations ({} bytes)",
            n.allocations, n.bytes_allocated
        );
        assert_eq!(run(&mut c, k0, 50), first, "{taps} taps: the rerun differs");
    }
    assert_eq!(unsafe { c.free_fmu_state(&mut state) }, 0);
}

#[test]
fn restoring_a_state_in_place_allocates_nothing() {
    check_restore(10);
    check_restore(1000);
}

#[test]
fn the_counter_sees_the_fmu_allocate() {
    let res = Resources::new(&config_with_taps(10));
    counting::start();
    let c = Controller::instantiate(&res, "counted");
    let n = counting::stop();
    drop(c);
    assert!(n.allocations > 0 && n.bytes_allocated > 0, "{n:?}");
}

#[test]
fn no_allocation_10_taps_direct_fir() {
    check(10, false);
}

#[test]
fn no_allocation_1000_taps_sliding_moments() {
    check(1000, true);
}

/// The identification experiment (mode = 3) allocates nothing per sample: every sample while
/// it runs (set y → get u → doStep), on a plant of the ultra-local kind with the paper's orders
/// (y1' = u1, y2'' = u2, noise-free). Only the sample that concludes it (the analysis, once per
/// experiment) and the doStep after it (which logs the outcome) are left out; the experiment
/// must conclude with a proposal (tune_status 2), so that the whole of it was exercised.
#[test]
fn the_experiment_allocates_nothing_per_sample() {
    let mut cfg = config_with_taps(10);
    for i in &mut cfg.input {
        i.tune_amplitude = Some(1.0);
    }
    let res = Resources::new(&cfg);
    let (vr_in, vr_out) = cycle_vrs(&cfg);
    let (mode, status) = (
        value_reference(&cfg, "mode"),
        value_reference(&cfg, "tune_status"),
    );
    let mut c = Controller::instantiate(&res, "no-alloc-tune");
    c.initialise();
    assert_eq!(c.set_integer(&[mode], &[3]), 0);
    let (mut y1, mut y2, mut v2) = (0.0, 0.0, 0.0);
    let (mut out, mut st) = ([0.0; 2], [0i32]);
    let mut running = 0u64;
    let mut k = 0u64;
    loop {
        counting::start();
        assert_eq!(c.set_real(&vr_in, &[y1, y2, 0.0, 0.0]), 0);
        assert_eq!(c.get_real(&vr_out, &mut out), 0);
        assert_eq!(c.get_integer(&[status], &mut st), 0);
        if st[0] != 1 {
            counting::stop();
            break;
        }
        assert_eq!(c.do_step(k as f64 * H, H), 0);
        let n = counting::stop();
        assert_eq!(
            n.allocations, 0,
            "sample {k} of the experiment: {} allocations ({} bytes)",
            n.allocations, n.bytes_allocated
        );
        running += 1;
        // Exact zero-order hold of y1' = u1 and y2'' = u2 over one sample.
        y1 += H * out[0];
        y2 += H * v2 + 0.5 * H * H * out[1];
        v2 += H * out[1];
        k += 1;
        assert!(k < 100_000, "the experiment did not end");
    }
    assert_eq!(
        st[0], 2,
        "the experiment concluded with tune_status {}",
        st[0]
    );
    assert!(running > 100, "{running} samples");
}
