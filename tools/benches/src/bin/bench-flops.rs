//! Count the floating-point work of one control cycle (src/flops.rs) for each window, and write
//! `OUT/flops.json` (OUT = MODELFREE_BENCH_OUT, default target/bench-performance).

use modelfree_bench::flops::{cycle_work, moments};
use modelfree_bench::setup::{config_with_taps, TAPS};
use modelfree_core::controller::Controller;
use serde_json::{json, Value};

fn main() {
    let mut rows = Vec::new();
    for taps in TAPS {
        let ctrl = Controller::new(&config_with_taps(taps)).expect("valid configuration");
        let channels: Vec<Value> = (0..ctrl.m())
            .map(|j| {
                let e = ctrl.estimator(j);
                json!({
                    "len": e.len(),
                    "orders": e.max_order() + 1,
                    "sliding_moments": e.uses_sliding_moments(),
                    "moments": moments(&ctrl, j),
                })
            })
            .collect();
        for moving in [false, true] {
            let w = cycle_work(&ctrl, moving);
            let items: Vec<Value> = w
                .items
                .iter()
                .map(|i| json!({"what": i.what, "fma": i.fma, "other": i.other, "fma_min": i.fma_min}))
                .collect();
            println!(
                "{taps:5} taps {}: {} FMA + {} other = {} ops (minimum {} ops)",
                if moving { "moving" } else { "steady" },
                w.fma(),
                w.other(),
                w.ops(),
                w.ops_min()
            );
            rows.push(json!({
                "taps": taps,
                "regime": if moving { "moving" } else { "steady" },
                "channels": channels,
                "items": items,
                "fma": w.fma(),
                "other": w.other(),
                "ops": w.ops(),
                "fma_min": w.fma_min(),
                "ops_min": w.ops_min(),
            }));
        }
    }
    modelfree_bench::results::save(
        &modelfree_bench::out_dir().join("flops.json"),
        &Value::Array(rows),
    );
}
