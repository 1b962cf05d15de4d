//! Runs a plant on an input sequence and prints its trajectory as JSON (used by the Python
//! tests in `tests/plants/` and `tests/records/` to compare the plant FMUs with the crate).
//!
//! Usage: `cargo run -p modelfree-plant-models --example simulate -- [input.json]` (stdin without a
//! path). Input: `{"config": <plant configuration, same shape as the TOML document of
//! modelfree_plant_models::config>, "h": <step length in s, or one per step>, "u": [[u1, u2], ...]}`.
//! A number may also be given as a decimal string (`"0.1"`): it is read with `str::parse`,
//! which rounds correctly, where serde_json's default parser can miss the last bit of a
//! 17-digit number (the Python tests send every float that way, so that the plant gets the
//! very inputs the plant FMU gets).
//! Output: `{"t": [...], "y": [[...]], "y_true": [[...]], "x": [[...]], "stats": [...]}`, one
//! row per sample (the first before any step); `y` measured, `y_true` noise-free, `x` the plant
//! state; `stats` = integrator counters `[accepted, rejected, forced, evaluations]` of the three
//! tanks (empty for the linear plant).

use modelfree_plant_models::{AnyPlant, Plant, PlantConfig};
use serde::Deserialize;
use serde_json::{Number, Value};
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
    let mut value: Value = serde_json::from_str(&text).expect("parse the request");
    exact_floats(&mut value);
    let req: Request = serde_json::from_value(value).expect("read the request");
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
        AnyPlant::Linear2x2(_) | AnyPlant::Lti(_) => vec![],
    };
    let out = serde_json::json!({"t": t, "y": y, "y_true": y_true, "x": x, "stats": stats});
    println!("{out}");
}

/// Replaces every string that reads as a finite number by that number (correctly rounded).
fn exact_floats(v: &mut Value) {
    match v {
        Value::String(s) => {
            if let Some(n) = s.parse::<f64>().ok().and_then(Number::from_f64) {
                *v = Value::Number(n);
            }
        }
        Value::Array(items) => items.iter_mut().for_each(exact_floats),
        Value::Object(map) => map.values_mut().for_each(exact_floats),
        _ => {}
    }
}
