//! Runs a plant on an input sequence and prints its trajectory as JSON (used by the Python
//! tests in `tests/plants/` to compare the Rust plants with their Python twins).
//!
//! Usage: `cargo run -p modelfree-plants --example simulate -- [input.json]` (stdin without a
//! path). Input: `{"config": <plant configuration, same shape as the TOML document of
//! modelfree_plants::config>, "h": <step length in s, or one per step>, "u": [[u1, u2], ...]}`.
//! Output: `{"t": [...], "y": [[...]], "y_true": [[...]], "x": [[...]], "stats": [...]}`, one
//! row per sample (the first before any step); `y` measured, `y_true` noise-free, `x` the plant
//! state; `stats` = integrator counters `[accepted, rejected, forced, evaluations]` of the three
//! tanks (empty for the linear plant).

use modelfree_plants::{AnyPlant, Plant, PlantConfig};
use serde::Deserialize;
use std::io::Read;

/// The request read from the input.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Request {
    /// Plant choice and parameters.
    config: PlantConfig,
    /// Step length(s) in s.
    h: StepLengths,
    /// Inputs, one row per step.
    u: Vec<Vec<f64>>,
}

/// One step length for all steps, or one per step.
#[derive(Deserialize)]
#[serde(untagged)]
enum StepLengths {
    /// The same step length for every step.
    Fixed(f64),
    /// One step length per input row.
    PerStep(Vec<f64>),
}

fn main() {
    let mut text = String::new();
    match std::env::args().nth(1) {
        Some(path) => text = std::fs::read_to_string(&path).expect("read the input file"),
        None => {
            std::io::stdin()
                .read_to_string(&mut text)
                .expect("read stdin");
        }
    }
    let req: Request = serde_json::from_str(&text).expect("parse the request");
    let hs: Vec<f64> = match req.h {
        StepLengths::Fixed(h) => vec![h; req.u.len()],
        StepLengths::PerStep(v) => v,
    };
    assert_eq!(hs.len(), req.u.len(), "one step length per input row");
    let mut plant = req.config.build().unwrap_or_else(|e| panic!("{e}"));
    let mut t = vec![plant.time()];
    let mut y = vec![plant.outputs().to_vec()];
    let mut y_true = vec![plant.true_outputs().to_vec()];
    let mut x = vec![plant.state().to_vec()];
    for (u, h) in req.u.iter().zip(hs) {
        plant.step(u, h);
        t.push(plant.time());
        y.push(plant.outputs().to_vec());
        y_true.push(plant.true_outputs().to_vec());
        x.push(plant.state().to_vec());
    }
    let stats: Vec<u64> = match &plant {
        AnyPlant::ThreeTanks(p) => {
            let s = p.inner().stats();
            vec![s.accepted, s.rejected, s.forced, s.evaluations]
        }
        AnyPlant::Linear2x2(_) => vec![],
    };
    let out = serde_json::json!({"t": t, "y": y, "y_true": y_true, "x": x, "stats": stats});
    println!("{out}");
}
