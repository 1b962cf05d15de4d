//! Memory per controller-FMU instance, in-process (the `modelfree_fmu` rlib, a counting global
//! allocator): bytes and allocations of fmi2Instantiate, of initialisation, of 1000 cycles
//! (must be 0) and of fmi2FreeInstance; the time fmi2Instantiate takes; and the resident set
//! growth per instance over many live instances (/proc/self/statm). Writes `OUT/memory.json`
//! (OUT = MODELFREE_BENCH_OUT).
//!
//! Usage: bench-memory [INSTANCES]   (default 1000, for the 10-tap configurations; 1/20 of it
//! for 100 taps; the 1000-tap configuration, whose fmi2Instantiate takes seconds, only once)

use std::time::Instant;

use modelfree_bench::counting::{self, Counting, Counts};
use modelfree_bench::inproc::{cycle_vrs, Controller, Resources};
use modelfree_bench::setup::{config_with_taps, paper_config, Inputs};
use modelfree_core::controller::ControllerConfig;
use reliability::mem::rss_bytes;
use serde_json::{json, Value};

#[global_allocator]
static A: Counting = Counting;

fn counts(c: &Counts) -> Value {
    json!({
        "allocations": c.allocations,
        "frees": c.frees,
        "bytes_allocated": c.bytes_allocated,
        "bytes_freed": c.bytes_freed,
        "live_bytes": c.live_bytes(),
    })
}

fn measure(label: &str, cfg: &ControllerConfig, instances: usize) -> Value {
    let res = Resources::new(cfg);
    let (vr_in, vr_out) = cycle_vrs(cfg);
    let inputs = Inputs::new();

    counting::start();
    let t0 = Instant::now();
    let mut c = Controller::instantiate(&res, label);
    let instantiate_s = t0.elapsed().as_secs_f64();
    let inst = counting::stop();
    counting::start();
    c.initialise();
    let init = counting::stop();
    let mut out = [0.0; 2];
    let mut run = |c: &mut Controller, from: u64, n: u64| {
        for k in from..from + n {
            let y = inputs.y(k);
            assert_eq!(c.set_real(&vr_in, &[y[0], y[1], 0.0, 0.0]), 0);
            assert_eq!(c.get_real(&vr_out, &mut out), 0);
            assert_eq!(c.do_step(k as f64 * 0.01, 0.01), 0);
        }
    };
    run(&mut c, 0, 100);
    counting::start();
    run(&mut c, 100, 1000);
    let cycles = counting::stop();
    counting::start();
    drop(c);
    let free = counting::stop();

    // Resident set growth with `instances` live, initialised instances, measured in a fresh
    // process (memory freed here would be reused by the allocator and hide the growth).
    let rss = if instances > 0 {
        let out = std::process::Command::new(std::env::current_exe().expect("current exe"))
            .args(["--rss", label, &instances.to_string()])
            .output()
            .expect("run bench-memory --rss");
        assert!(out.status.success(), "bench-memory --rss {label} failed");
        serde_json::from_slice(&out.stdout).expect("JSON from bench-memory --rss")
    } else {
        Value::Null
    };
    let doc = json!({
        "label": label,
        "taps": cfg.channel.iter().map(|c| (c.estimator.window / cfg.sample_period).round() as u64).collect::<Vec<_>>(),
        "instantiate_s": instantiate_s,
        "instantiate": counts(&inst),
        "initialise": counts(&init),
        "cycles_1000": counts(&cycles),
        "free": counts(&free),
        "rss": rss,
    });
    println!(
        "{label:28}: fmi2Instantiate {:.3} s, {} allocations, {} bytes allocated, {} live; 1000 cycles: {} allocations; {}",
        instantiate_s,
        inst.allocations,
        inst.bytes_allocated,
        inst.live_bytes() + init.live_bytes(),
        cycles.allocations,
        if instances > 0 {
            format!(
                "RSS growth {:.0} bytes/instance over {instances}",
                doc["rss"]["rss_growth_per_instance_bytes"].as_f64().unwrap_or(0.0)
            )
        } else {
            String::from("RSS growth not measured")
        }
    );
    doc
}

/// The configurations measured, by label.
fn config(label: &str) -> ControllerConfig {
    match label {
        "paper (10/8 taps)" => paper_config(),
        "10 taps" => config_with_taps(10),
        "100 taps" => config_with_taps(100),
        "1000 taps" => config_with_taps(1000),
        _ => panic!("unknown configuration {label}"),
    }
}

/// In a fresh process: RSS growth with `instances` live, initialised instances (JSON on stdout).
fn rss_child(label: &str, instances: usize) {
    let cfg = config(label);
    let res = Resources::new(&cfg);
    // One instance first, so that one-time allocations (the logger, thread-locals) are not counted.
    let mut warm = Controller::instantiate(&res, "warm-up");
    warm.initialise();
    let before = rss_bytes();
    let mut live = Vec::with_capacity(instances);
    counting::start();
    for i in 0..instances {
        let mut c = Controller::instantiate(&res, &format!("{label}-{i}"));
        c.initialise();
        live.push(c);
    }
    let n = counting::stop();
    let after = rss_bytes();
    let grown = after.saturating_sub(before);
    println!(
        "{}",
        json!({
            "instances": instances,
            "rss_growth_bytes": grown,
            "rss_growth_per_instance_bytes": grown as f64 / instances as f64,
            "live_bytes_per_instance": n.live_bytes() as f64 / instances as f64,
        })
    );
    drop(live);
    drop(warm);
}

/// Memory per controller-FMU instance (see the module docs).
#[derive(clap::Parser)]
#[command(about)]
struct Args {
    /// Instances of the 10-tap configurations (1/20 of it for 100 taps).
    #[arg(default_value_t = 1000)]
    instances: usize,
    /// Internal: measure the RSS of LABEL's configuration in this (child) process.
    #[arg(long, value_name = "LABEL", hide = true)]
    rss: Option<String>,
}

fn main() {
    let args = <Args as clap::Parser>::parse();
    if let Some(label) = &args.rss {
        rss_child(label, args.instances);
        return;
    }
    let n = args.instances;
    let rows = vec![
        measure("paper (10/8 taps)", &config("paper (10/8 taps)"), n),
        measure("10 taps", &config("10 taps"), n),
        measure("100 taps", &config("100 taps"), n / 20),
        measure("1000 taps", &config("1000 taps"), 0),
    ];
    modelfree_bench::results::save(
        &modelfree_bench::out_dir().join("memory.json"),
        &Value::Array(rows),
    );
}
