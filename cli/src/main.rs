//! `modelfree`: the command line of the project.
//!
//! ```text
//! modelfree check CONFIG.toml                       validate; print estimator delays and stability margins
//! modelfree package CONFIG.toml -o OUT.fmu [--binary LIB.so]
//!                                                   write the controller FMU
//! modelfree model-description CONFIG.toml           print modelDescription.xml
//! ```
//! Exit status: 0 success, 1 invalid configuration or I/O error, 2 usage error.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use modelfree_core::controller::ControllerConfig;
use modelfree_fmu::{describe, model_description_xml, package_controller, settings_report};

const USAGE: &str = "usage:\n  modelfree check CONFIG.toml\n  modelfree package CONFIG.toml -o OUT.fmu [--binary LIBMODELFREE_FMU.so]\n  modelfree model-description CONFIG.toml";

fn load(path: &Path) -> Result<(ControllerConfig, String), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let cfg = ControllerConfig::from_toml(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok((cfg, text))
}

fn check(path: &Path) -> Result<(), String> {
    let (cfg, _) = load(path)?;
    print!("{}", settings_report(&cfg));
    println!("GUID {}", describe(&cfg).guid);
    Ok(())
}

fn package(path: &Path, out: &Path, binary: Option<PathBuf>) -> Result<(), String> {
    let (cfg, text) = load(path)?;
    let so = match binary {
        Some(p) => p,
        None => model_description::cdylib_beside_current_exe("modelfree_fmu").map_err(|e| {
            format!(
                "{e} (build it with `cargo build --release -p modelfree-fmu`, or pass --binary)"
            )
        })?,
    };
    let bytes = model_description::read_binary(&so).map_err(|e| e.to_string())?;
    let binaries = [model_description::Binary {
        platform: "linux64",
        bytes: &bytes,
    }];
    package_controller(out, &cfg, &text, &binaries)
        .map_err(|e| format!("{}: {e}", out.display()))?;
    for r in modelfree_core::controller::stability::report(&cfg) {
        if let Some(w) = r.warning {
            eprintln!("warning: {w}");
        }
    }
    println!(
        "wrote {} (modelIdentifier {}, GUID {})",
        out.display(),
        cfg.name,
        describe(&cfg).guid
    );
    Ok(())
}

fn run(args: &[String]) -> Result<Result<(), String>, ()> {
    match args {
        [cmd, cfg] if cmd == "check" => Ok(check(Path::new(cfg))),
        [cmd, cfg] if cmd == "model-description" => {
            Ok(load(Path::new(cfg)).map(|(c, _)| print!("{}", model_description_xml(&c))))
        }
        [cmd, cfg, rest @ ..] if cmd == "package" => {
            let (mut out, mut binary) = (None, None);
            let mut it = rest.iter();
            while let Some(a) = it.next() {
                match a.as_str() {
                    "-o" | "--output" => out = Some(PathBuf::from(it.next().ok_or(())?)),
                    "--binary" => binary = Some(PathBuf::from(it.next().ok_or(())?)),
                    _ => return Err(()),
                }
            }
            Ok(package(Path::new(cfg), &out.ok_or(())?, binary))
        }
        _ => Err(()),
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(1)
        }
        Err(()) => {
            eprintln!("{USAGE}");
            ExitCode::from(2)
        }
    }
}
