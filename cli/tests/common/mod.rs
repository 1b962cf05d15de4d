//! What the CLI's integration tests share: a scratch directory, running `modelfree`, reading
//! the CSV files it writes, and the shipped plant FMUs packaged from this build.
#![allow(dead_code)] // each test file uses its own part

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use modelfree_plant_models::{PlantConfig, PlantKind};

/// The `modelfree` executable under test.
pub const MODELFREE: &str = env!("CARGO_BIN_EXE_modelfree");

/// The shipped example configurations.
pub fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples")
}

/// A fresh, empty directory for one test (`tag` names it).
pub fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("modelfree-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `modelfree ARGS` in `dir`.
pub fn modelfree(dir: &Path, args: &[&str]) -> Output {
    Command::new(MODELFREE)
        .current_dir(dir)
        .args(args)
        .output()
        .expect("running modelfree")
}

/// Bytes of an output as text.
pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Reads a CSV written by simulate: header and rows of numbers.
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let head = r.headers().unwrap().iter().map(str::to_string).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(|c| c.parse().unwrap()).collect())
        .collect();
    (head, rows)
}

/// The shipped plant FMU of `kind` (`linear2x2.fmu` or `three_tanks.fmu`, default
/// parameters, as `scripts/build-fmus` packages them), written into `dir` from the plant
/// library cargo built beside this test.
pub fn plant_fmu(dir: &Path, kind: PlantKind) -> PathBuf {
    let so = model_description::cdylib_beside_current_exe("modelfree_plant_fmu")
        .expect("the plant FMU library (a dev-dependency of this crate)");
    let cfg = PlantConfig::new(kind);
    let out = dir.join(format!(
        "{}.fmu",
        modelfree_plant_fmu::description::model_identifier(&cfg).expect("a default plant")
    ));
    modelfree_plant_fmu::package::package(
        &cfg,
        model_description::FmiVersion::Fmi2,
        &[(model_description::Platform::Linux64, so.clone())],
        &out,
    )
    .unwrap();
    out
}
