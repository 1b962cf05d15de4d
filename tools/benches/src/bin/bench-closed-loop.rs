//! Closed loop through the C API with a Rust master: the paper's controller FMU
//! (controller_linear2x2.fmu, examples/linear2x2.toml as shipped) and the linear 2x2 plant FMU
//! (linear2x2.fmu, measurement noise 0.01, seed 1), both loaded with libloading, step h = 0.01 s.
//!
//! The paper's example is run as the demo runs it, 20 s from rest (its u2 grows without bound
//! over longer horizons: G22 = s^2/(...) has a double zero at s = 0, so holding y2 needs a
//! ramping u2), and repeated on fresh instances; only the stepping loops are timed.
//!
//! One step is the master cycle of python/modelfree_py/closed_loop.py: get the plant's y(t_k);
//! set y(t_k) and the setpoints on the controller; get u(t_k) (direct feedthrough); set u on
//! the plant; fmi2DoStep both. Setpoints: the demo's schedule (python/modelfree_py/demo.py),
//! 20 s.
//!
//! Writes `OUT/closed_loop_rust.json` (OUT = MODELFREE_BENCH_OUT): steps per second of each
//! run, the plant alone and the controller alone on the same master, and the trajectory of
//! the first 20 s (compared with the fmpy master by tools/benches/python/fmpy_closed_loop.py).
//!
//! Usage: bench-closed-loop [SCENARIOS_PER_RUN] [RUNS]   (default 50 scenarios (100 000 steps), 5 runs)

use std::hint::black_box;
use std::time::Instant;

use fmi_host::description::Causality;
use fmi_host::Fmu;
use modelfree_fmu::variables::{
    Binding::{Setpoint, U, Y},
    Named,
};
use serde_json::json;

const H: f64 = 0.01;
/// One scenario: the demo's 20 s at h = 0.01 s.
const SCENARIO_STEPS: usize = 2000;

/// The demo's setpoints (linear example).
fn setpoints(tt: f64) -> [f64; 2] {
    [
        if (1.0..11.0).contains(&tt) { 1.0 } else { 0.0 },
        if (4.0..14.0).contains(&tt) { 0.5 } else { 0.0 },
    ]
}

/// The plant's start values: measurement noise 0.01, seed 1 (its documented parameters).
const PLANT_START: [(&str, f64); 2] = [("noise_std", 0.01), ("noise_seed", 1.0)];

/// The plant's `u` inputs and `y` outputs, as its model description declares them.
fn plant_io(pfmu: &Fmu) -> (Vec<u32>, Vec<u32>) {
    let md = &pfmu.description;
    (
        pfmu.vrs(&md.elements("u", Causality::Input)),
        pfmu.vrs(&md.elements("y", Causality::Output)),
    )
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// One scenario (20 s, the demo's run) on fresh instances; returns the seconds spent in the
/// stepping loop (instantiation and freeing are not timed) and the trajectory.
fn scenario(cfmu: &Fmu, pfmu: &Fmu, record: bool) -> (f64, Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let c_in = cfmu.vrs(&[Y(0), Y(1), Setpoint(0), Setpoint(1)].map(|b| b.name()));
    let c_out = cfmu.vrs(&[U(0), U(1)].map(|b| b.name()));
    let (p_in, p_out) = plant_io(pfmu);
    let mut ctrl = cfmu.instance("controller", &[]).expect("controller");
    let mut plant = pfmu.instance("plant", &PLANT_START).expect("plant");
    let (mut y, mut u) = ([0.0; 2], [0.0; 2]);
    let (mut ys, mut us) = (Vec::new(), Vec::new());
    let t0 = Instant::now();
    for k in 0..SCENARIO_STEPS {
        let t = k as f64 * H;
        plant.get(&p_out, &mut y);
        let sp = setpoints(t);
        ctrl.set(&c_in, &[y[0], y[1], sp[0], sp[1]]);
        ctrl.get(&c_out, &mut u);
        plant.set(&p_in, &u);
        ctrl.step(t, H);
        plant.step(t, H);
        if record {
            ys.push(y.to_vec());
            us.push(u.to_vec());
        }
    }
    let s = t0.elapsed().as_secs_f64();
    assert!(
        y.iter().chain(&u).all(|v| v.is_finite() && v.abs() < 1e3),
        "closed loop diverged: y = {y:?}, u = {u:?}"
    );
    (s, ys, us)
}

/// Closed loop through the C API with a Rust master (see the module docs).
#[derive(clap::Parser)]
#[command(about)]
struct Args {
    /// Scenarios (fresh instance pairs) per timed run.
    #[arg(default_value_t = 50)]
    scenarios: usize,
    /// Timed runs (the best is reported).
    #[arg(default_value_t = 5)]
    runs: usize,
}

fn main() {
    let args = <Args as clap::Parser>::parse();
    let (per_run, runs) = (args.scenarios, args.runs);
    let dir = modelfree_bench::fmu_dir();
    let cfmu = Fmu::load(&dir.join("controller_linear2x2.fmu")).expect("controller FMU");
    let pfmu = Fmu::load(&dir.join("linear2x2.fmu")).expect("plant FMU");
    let c_in = cfmu.vrs(&[Y(0), Y(1), Setpoint(0), Setpoint(1)].map(|b| b.name()));
    let c_out = cfmu.vrs(&[U(0), U(1)].map(|b| b.name()));
    let (p_in, p_out) = plant_io(&pfmu);
    let steps = per_run * SCENARIO_STEPS;

    let (_, trace_y, trace_u) = scenario(&cfmu, &pfmu, true);
    let mut closed = Vec::new();
    for _ in 0..runs {
        let s: f64 = (0..per_run).map(|_| scenario(&cfmu, &pfmu, false).0).sum();
        closed.push(steps as f64 / s);
    }

    // The two halves on the same master, with the inputs of the recorded run: the plant alone
    // (set u, step, get y) and the controller alone (set y and setpoints, get u, step).
    let mut plant_alone = Vec::new();
    let mut ctrl_alone = Vec::new();
    for _ in 0..runs {
        let mut s = 0.0;
        for _ in 0..per_run {
            let mut plant = pfmu.instance("plant", &PLANT_START).expect("plant");
            let mut y = [0.0; 2];
            let t0 = Instant::now();
            for (k, u) in trace_u.iter().enumerate() {
                plant.set(&p_in, u);
                plant.step(k as f64 * H, H);
                plant.get(&p_out, &mut y);
                black_box(&y);
            }
            s += t0.elapsed().as_secs_f64();
        }
        plant_alone.push(steps as f64 / s);
        let mut s = 0.0;
        for _ in 0..per_run {
            let mut ctrl = cfmu.instance("controller", &[]).expect("controller");
            let mut u = [0.0; 2];
            let t0 = Instant::now();
            for (k, y) in trace_y.iter().enumerate() {
                let t = k as f64 * H;
                let sp = setpoints(t);
                ctrl.set(&c_in, &[y[0], y[1], sp[0], sp[1]]);
                ctrl.get(&c_out, &mut u);
                ctrl.step(t, H);
                black_box(&u);
            }
            s += t0.elapsed().as_secs_f64();
        }
        ctrl_alone.push(steps as f64 / s);
    }
    let doc = json!({
        "scenario_steps": SCENARIO_STEPS,
        "scenarios_per_run": per_run,
        "runs": runs,
        "h": H,
        "steps_per_s": closed,
        "steps_per_s_median": median(closed.clone()),
        "steps_per_s_best": closed.iter().copied().fold(0.0, f64::max),
        "plant_alone_steps_per_s_best": plant_alone.iter().copied().fold(0.0, f64::max),
        "controller_alone_steps_per_s_best": ctrl_alone.iter().copied().fold(0.0, f64::max),
        "plant_alone_steps_per_s_median": median(plant_alone.clone()),
        "controller_alone_steps_per_s_median": median(ctrl_alone.clone()),
        "plant_alone_steps_per_s": plant_alone,
        "controller_alone_steps_per_s": ctrl_alone,
        "trace_y": trace_y,
        "trace_u": trace_u,
    });
    println!(
        "Rust master: {:.3} M closed-loop steps/s (best of {runs} runs of {per_run} x {SCENARIO_STEPS} steps; median {:.3}); plant alone {:.3} M/s, controller alone {:.3} M/s",
        doc["steps_per_s_best"].as_f64().unwrap_or(0.0) / 1e6,
        doc["steps_per_s_median"].as_f64().unwrap_or(0.0) / 1e6,
        doc["plant_alone_steps_per_s_best"].as_f64().unwrap_or(0.0) / 1e6,
        doc["controller_alone_steps_per_s_best"].as_f64().unwrap_or(0.0) / 1e6,
    );
    modelfree_bench::results::save(
        &modelfree_bench::out_dir().join("closed_loop_rust.json"),
        &doc,
    );
}
