//! Reading criterion's estimates (target/criterion/**/new/{benchmark,estimates}.json) and the
//! JSON files the other measurements write.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::Value;

/// One criterion estimate (ns per iteration).
#[derive(Clone, Copy, Debug)]
pub struct Estimate {
    /// The least per-iteration time among the samples (each sample is the mean over many
    /// iterations): the least disturbed estimate on a shared machine.
    pub best: f64,
    /// Median of the samples' per-iteration times.
    pub median: f64,
    /// Mean and its 95 % confidence interval.
    pub mean: f64,
    /// Lower end of the mean's confidence interval.
    pub lo: f64,
    /// Upper end of the mean's confidence interval.
    pub hi: f64,
}

fn read_json(path: &Path) -> Option<Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            if p.file_name().is_some_and(|n| n == "new") {
                if p.join("benchmark.json").is_file() {
                    out.push(p);
                }
            } else {
                walk(&p, out);
            }
        }
    }
}

/// Every criterion result under `criterion_dir`, by full id ("group/function/parameter").
pub fn criterion_estimates(criterion_dir: &Path) -> BTreeMap<String, Estimate> {
    let mut dirs = Vec::new();
    walk(criterion_dir, &mut dirs);
    let mut out = BTreeMap::new();
    for d in dirs {
        let (Some(b), Some(e), Some(s)) = (
            read_json(&d.join("benchmark.json")),
            read_json(&d.join("estimates.json")),
            read_json(&d.join("sample.json")),
        ) else {
            continue;
        };
        let best = s["iters"]
            .as_array()
            .zip(s["times"].as_array())
            .map(|(i, t)| {
                i.iter()
                    .zip(t)
                    .filter_map(|(i, t)| Some(t.as_f64()? / i.as_f64()?))
                    .fold(f64::INFINITY, f64::min)
            })
            .unwrap_or(f64::NAN);
        let Some(id) = b["full_id"].as_str() else {
            continue;
        };
        let f = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
        out.insert(
            id.to_string(),
            Estimate {
                best,
                median: f(&e["median"]["point_estimate"]),
                mean: f(&e["mean"]["point_estimate"]),
                lo: f(&e["mean"]["confidence_interval"]["lower_bound"]),
                hi: f(&e["mean"]["confidence_interval"]["upper_bound"]),
            },
        );
    }
    out
}

/// A JSON file written by one of the measurement binaries or scripts (None if missing).
pub fn load(path: &Path) -> Option<Value> {
    read_json(path)
}

/// Write a JSON value (pretty) to `path`, creating its directory.
pub fn save(path: &Path, v: &Value) {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).expect("create output directory");
    }
    std::fs::write(
        path,
        serde_json::to_string_pretty(v).expect("serialise") + "\n",
    )
    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
}
