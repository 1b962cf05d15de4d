//! Packages the plant FMUs.
//!
//! `cargo run -p modelfree-plants --bin package-plant-fmus [-- OPTIONS]` (add `--release`
//! for an optimised library) writes `<target>/fmus/linear2x2.fmu` and
//! `<target>/fmus/three_tanks.fmu`, where `<target>` is the cargo target directory holding this
//! executable, and prints their paths.
//!
//! Options:
//! * `--out DIR`: output directory instead of `<target>/fmus`;
//! * `--so PATH`: shared library to package instead of the one built next to this executable;
//! * `--cross DIR`: also package the other platforms' libraries in DIR, one sub-folder per
//!   platform (`scripts/fmu-binaries-dir plant`, filled by scripts/build-cross);
//! * `--config FILE --output PATH`: package one FMU for a custom `plant.toml`, e.g. a linear
//!   plant of any size (`plant = "lti"`, `modelfree_plant_models::config`); the model identifier, hence the
//!   library name inside, is the plant kind's, or the linear plant's `name`;
//! * `--fmi-version 3`: FMI 3.0 FMUs (default 2); the libraries must be the FMI 3.0 build
//!   (`--features fmi3`, given with `--so` and in `--cross`).

use model_description::FmiVersion;
use modelfree_plant_fmu::package::{libraries, package, package_defaults, SHARED_LIBRARY};
use modelfree_plant_models::PlantConfig;
use std::path::PathBuf;
use std::process::ExitCode;

/// Packages the plant FMUs (see the module docs).
#[derive(clap::Parser)]
#[command(about)]
struct Args {
    /// Output directory (default: <target>/fmus).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Shared library to package instead of the one built next to this executable.
    #[arg(long)]
    so: Option<PathBuf>,
    /// Also package the other platforms' libraries: one sub-folder per platform in DIR.
    #[arg(long)]
    cross: Option<PathBuf>,
    /// A custom plant.toml to package as one FMU (with --output).
    #[arg(long, requires = "output")]
    config: Option<PathBuf>,
    /// Where the FMU of --config goes.
    #[arg(long, requires = "config")]
    output: Option<PathBuf>,
    /// The FMI version of the FMUs (2 or 3); the libraries must be built for it.
    #[arg(long, default_value = "2")]
    fmi_version: FmiVersion,
}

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
    let args = <Args as clap::Parser>::parse();
    let out_dir = args.out.unwrap_or_else(|| target_dir.join("fmus"));
    let so = args.so.unwrap_or_else(|| profile_dir.join(SHARED_LIBRARY));
    let (config, output) = (args.config, args.output);
    if !so.exists() {
        return Err(format!(
            "{} not found: build it with `cargo build -p modelfree-plants`",
            so.display()
        ));
    }
    let libs = libraries(&so, args.cross.as_deref()).map_err(|e| e.to_string())?;
    match (config, output) {
        (Some(c), Some(o)) => {
            let text = std::fs::read_to_string(&c).map_err(|e| format!("{}: {e}", c.display()))?;
            let cfg = PlantConfig::from_toml_str(&text).map_err(|e| e.to_string())?;
            package(&cfg, args.fmi_version, &libs, &o).map_err(|e| e.to_string())?;
            println!("{}", o.display());
        }
        (None, None) => {
            for p in
                package_defaults(args.fmi_version, &libs, &out_dir).map_err(|e| e.to_string())?
            {
                println!("{}", p.display());
            }
        }
        _ => return Err("--config and --output go together".into()),
    }
    Ok(())
}
