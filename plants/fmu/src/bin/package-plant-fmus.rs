//! Packages the plant FMUs.
//!
//! `cargo run -p modelfree-plant-fmu --bin package-plant-fmus [-- OPTIONS]` (add `--release`
//! for an optimised library) writes `<target>/fmus/linear2x2.fmu` and
//! `<target>/fmus/three_tanks.fmu`, where `<target>` is the cargo target directory holding this
//! executable, and prints their paths.
//!
//! Options:
//! * `--out DIR`: output directory instead of `<target>/fmus`;
//! * `--so PATH`: shared library to package instead of the one built next to this executable;
//! * `--config FILE --output PATH`: package one FMU for a custom `plant.toml` (the model
//!   identifier, hence the library name inside, follows the plant kind).

use modelfree_plant_fmu::package::{package, package_defaults, SHARED_LIBRARY};
use modelfree_plants::PlantConfig;
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("package-plant-fmus: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let profile_dir = exe.parent().ok_or("no executable directory")?.to_path_buf();
    let target_dir = profile_dir
        .parent()
        .ok_or("no target directory")?
        .to_path_buf();
    let mut out_dir = target_dir.join("fmus");
    let mut so = profile_dir.join(SHARED_LIBRARY);
    let mut config: Option<PathBuf> = None;
    let mut output: Option<PathBuf> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--out" => out_dir = PathBuf::from(value()?),
            "--so" => so = PathBuf::from(value()?),
            "--config" => config = Some(PathBuf::from(value()?)),
            "--output" => output = Some(PathBuf::from(value()?)),
            _ => return Err(format!("unknown argument {a}")),
        }
    }
    if !so.exists() {
        return Err(format!(
            "{} not found: build it with `cargo build -p modelfree-plant-fmu`",
            so.display()
        ));
    }
    match (config, output) {
        (Some(c), Some(o)) => {
            let text = std::fs::read_to_string(&c).map_err(|e| format!("{}: {e}", c.display()))?;
            let cfg = PlantConfig::from_toml_str(&text).map_err(|e| e.to_string())?;
            package(&cfg, &so, &o).map_err(|e| e.to_string())?;
            println!("{}", o.display());
        }
        (None, None) => {
            for p in package_defaults(&so, &out_dir).map_err(|e| e.to_string())? {
                println!("{}", p.display());
            }
        }
        _ => return Err("--config and --output go together".into()),
    }
    Ok(())
}
