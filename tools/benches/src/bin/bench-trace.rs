//! Write what the numpy version of the controller (tools/benches/python/numpy_ipid.py) needs to run
//! the same computation, and the u the Rust controller produced, to `OUT/trace_taps{N}.json`
//! (OUT = MODELFREE_BENCH_OUT, default target/bench-performance): the configuration's numbers,
//! the FIR taps of every channel and order, the inputs (y and setpoints of the `moving` regime,
//! so that the reference generator and its setpoint changes are exercised) and u at every cycle.
//!
//! Usage: bench-trace [CYCLES]   (default 3000)

use modelfree_bench::setup::{config_with_taps, Inputs, Regime, TAPS};
use modelfree_core::controller::{Controller, Reference, Sample};
use serde_json::json;

/// Writes the numpy comparison's inputs and the Rust controller's u (see the module docs).
#[derive(clap::Parser)]
#[command(about)]
struct Args {
    /// Control cycles to record.
    #[arg(default_value_t = 3000)]
    cycles: u64,
}

fn main() {
    let cycles = <Args as clap::Parser>::parse().cycles;
    let inputs = Inputs::new();
    for taps in TAPS {
        let cfg = config_with_taps(taps);
        let mut ctrl = Controller::new(&cfg).expect("valid configuration");
        let ts = cfg.sample_period;
        let mut ys = Vec::new();
        let mut sps = Vec::new();
        let mut us = Vec::new();
        for k in 0..cycles {
            let y = inputs.y(k);
            let sp = Regime::Moving.setpoint(k);
            ctrl.step(&Sample {
                t: k as f64 * ts,
                y: &y,
                reference: Reference::Setpoint(&sp),
                u_applied: None,
            })
            .expect("step");
            ys.push(y.to_vec());
            sps.push(sp.to_vec());
            us.push(ctrl.u().to_vec());
        }
        let channels: Vec<_> = cfg
            .channel
            .iter()
            .enumerate()
            .map(|(j, c)| {
                let e = ctrl.estimator(j);
                json!({
                    "order": c.order,
                    "kp": c.kp, "ki": c.ki, "kd": c.kd, "beta": c.beta,
                    "transition_time": c.transition_time,
                    "initial_reference": c.initial_reference,
                    "taps": (0..=e.max_order()).map(|o| e.taps(o).taps().to_vec()).collect::<Vec<_>>(),
                    "sliding_moments": e.uses_sliding_moments(),
                })
            })
            .collect();
        let doc = json!({
            "taps": taps,
            "ts": ts,
            "alpha": cfg.alpha,
            "u0": cfg.input.iter().map(|i| i.u0).collect::<Vec<_>>(),
            "channels": channels,
            "y": ys,
            "setpoint": sps,
            "u": us,
        });
        let path = modelfree_bench::out_dir().join(format!("trace_taps{taps}.json"));
        modelfree_bench::results::save(&path, &doc);
        println!("{}", path.display());
    }
}
