//! `modelfree`: check a controller configuration, package it as an FMI 2.0
//! co-simulation FMU. `modelfree help <command>` documents each command.
//!
//! The FMU binaries are embedded in this executable (see build.rs), so an
//! installed `modelfree` packages on its own.
//! Exit status: 0 success, 1 invalid configuration or I/O error, 2 usage error.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use model_description::{Binary, FmiVersion, Platform};
use modelfree_core::controller::Validated;
use modelfree_fmu::{
    describe, model_description_xml, model_description_xml_fmi3, package_controller,
    settings_report,
};

mod plot;
mod progress;
mod simulate;
mod tune;

mod embedded {
    include!(concat!(env!("OUT_DIR"), "/embedded.rs"));
}

/// The FMU binaries of FMI `version` this executable carries, by platform.
fn embedded_binaries(version: FmiVersion) -> BTreeMap<Platform, Cow<'static, [u8]>> {
    match version {
        FmiVersion::Fmi2 => embedded::EMBEDDED,
        FmiVersion::Fmi3 => embedded::EMBEDDED_FMI3,
    }
    .iter()
    .map(|(folder, bytes)| {
        let p = folder
            .parse()
            .unwrap_or_else(|e| panic!("build.rs embedded an unknown platform: {e}"));
        (p, Cow::Borrowed(*bytes))
    })
    .collect()
}

#[derive(Parser)]
#[command(
    name = "modelfree",
    version,
    long_version = env!("MODELFREE_LONG_VERSION"),
    about = "Model-free control (intelligent PID on an ultra-local model) as an FMI 2.0 co-simulation FMU",
    after_help = "A configuration is a TOML file; its schema is modelfree_core::controller::ControllerConfig \
                  (README, \"Building an FMU for your own plant\")."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a configuration; print each channel's estimator (taps, delay,
    /// cutoff, noise gain) and F-loop stability margin, and the FMU's GUID.
    Check {
        /// The controller configuration (TOML).
        config: PathBuf,
    },
    /// Write the controller FMU: modelDescription.xml, one binary per platform,
    /// resources/config.toml and documentation/index.html.
    Package {
        /// The controller configuration (TOML).
        config: PathBuf,
        /// Where to write the FMU [default: <name>.fmu in the current folder,
        /// <name> being the configuration's `name`].
        #[arg(short, long, value_name = "OUT.fmu")]
        output: Option<PathBuf>,
        /// The platforms whose binaries the FMU carries, comma-separated, from
        /// linux64, win64, aarch64-linux [default: every platform embedded in
        /// this executable, see `modelfree platforms`].
        #[arg(long, value_delimiter = ',', value_name = "PLATFORM,...")]
        platforms: Option<Vec<Platform>>,
        /// Use this shared library for a platform instead of the embedded one
        /// (repeatable), e.g. `--binary linux64=target/release/libmodelfree_fmu.so`; it must
        /// be built for the FMU's FMI version (`--features fmi3` for 3).
        #[arg(long, value_name = "PLATFORM=FILE", value_parser = parse_binary)]
        binary: Vec<(Platform, PathBuf)>,
        /// The FMI version of the FMU: 2 (FMI 2.0) or 3 (FMI 3.0: arrays, platform tuples
        /// such as x86_64-linux; README, "FMI 3.0").
        #[arg(long, value_name = "2|3", default_value = "2")]
        fmi_version: FmiVersion,
    },
    /// Print the FMU's modelDescription.xml.
    ModelDescription {
        /// The controller configuration (TOML).
        config: PathBuf,
        /// The FMI version of the description: 2 or 3.
        #[arg(long, value_name = "2|3", default_value = "2")]
        fmi_version: FmiVersion,
    },
    /// List the platforms whose FMU binaries this executable embeds, for each FMI version.
    Platforms,
    /// Couple the controller with a plant FMU in closed loop and write a CSV: a
    /// co-simulation master in the style of the Reference FMUs' fmusim. Exit status: 0
    /// success, 1 I/O or configuration error, 2 usage, 3 unknown variable, 4 causality or
    /// type mismatch, 5 model-exchange-only FMU, 6 no binary for this platform, 7 unusable
    /// input file, 8 a step refused (the CSV ends at the last good point), 9 another FMU
    /// call failed.
    Simulate(Box<simulate::SimulateArgs>),
    /// Identify the plant by the controller's tune experiment (mode = 3), recorded or run in
    /// simulation on a plant FMU, and write a tuned configuration: each channel's order,
    /// alpha at the F-loop margin, window, gains, and a comment block with the evidence
    /// (measured alpha, noise, margin; with --plant, predicted vs simulated tracking).
    Tune(Box<TuneArgs>),
}

/// The options of `modelfree tune`.
#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["from_csv", "plant"])))]
struct TuneArgs {
    /// The controller configuration (TOML) the experiment runs (or ran) with.
    config: PathBuf,
    /// The record: columns t, u1..um, y1..ym (an optional header line), one row per
    /// sample at the configuration's sample period; u on a row is what the plant
    /// received from that t on, y the measurement at t.
    #[arg(long, value_name = "DATA.csv")]
    from_csv: Option<PathBuf>,
    /// Run the experiment in simulation on this plant (any FMI 2.0 or 3.0 co-simulation FMU,
    /// coupled as `modelfree simulate` couples it), then check the proposal in closed loop
    /// on it.
    #[arg(long, value_name = "PLANT.fmu")]
    plant: Option<PathBuf>,
    /// Where to write the tuned configuration.
    #[arg(short, long, value_name = "TUNED.toml")]
    output: PathBuf,
    /// Keep the configured windows (the proposal's alpha is then the one the FMU's
    /// mode = 3 gives); by default the windows the noise rule advises are written.
    #[arg(long)]
    keep_window: bool,
    #[command(flatten)]
    simulated: tune::plant::PlantArgs,
}

fn parse_binary(s: &str) -> Result<(Platform, PathBuf), String> {
    let (p, file) = s
        .split_once('=')
        .ok_or_else(|| format!("'{s}' is not PLATFORM=FILE"))?;
    Ok((p.parse()?, PathBuf::from(file)))
}

/// Reads and validates a configuration: the one validation of it a command makes.
pub(crate) fn load(path: &Path) -> Result<(Validated, String), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let cfg = Validated::from_toml(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok((cfg, text))
}

fn check(path: &Path) -> Result<(), String> {
    let (cfg, _) = load(path)?;
    let report = settings_report(&cfg);
    print!("{report}");
    if !report.is_empty() && !report.ends_with('\n') {
        println!();
    }
    println!("GUID {}", describe(&cfg).guid);
    Ok(())
}

fn package(
    path: &Path,
    out: Option<PathBuf>,
    platforms: Option<Vec<Platform>>,
    overrides: Vec<(Platform, PathBuf)>,
    version: FmiVersion,
) -> Result<(), String> {
    let (cfg, text) = load(path)?;
    let mut available = embedded_binaries(version);
    for (p, file) in overrides {
        let bytes = std::fs::read(&file).map_err(|e| format!("{}: {e}", file.display()))?;
        check_speaks(&bytes, version).map_err(|e| format!("{}: {e}", file.display()))?;
        available.insert(p, Cow::Owned(bytes));
    }
    let wanted: Vec<Platform> = platforms.unwrap_or_else(|| available.keys().copied().collect());
    let mut binaries: Vec<Binary<'_>> = Vec::new();
    for p in wanted {
        let bytes = available.get(&p).ok_or_else(|| {
            let have: Vec<&str> = available.keys().map(|p| p.folder()).collect();
            format!(
                "no {p} binary for FMI {}: this modelfree embeds {} (build it with scripts/build-fmus \
                 on a machine with the cross toolchains, or pass --binary {p}=FILE)",
                version.number(),
                if have.is_empty() { "none".to_string() } else { have.join(", ") }
            )
        })?;
        if !binaries.iter().any(|b| b.platform == p) {
            binaries.push(Binary { platform: p, bytes });
        }
    }
    let out = out.unwrap_or_else(|| PathBuf::from(format!("{}.fmu", cfg.name)));
    package_controller(&out, &cfg, version, &text, &binaries)
        .map_err(|e| format!("{}: {e}", out.display()))?;
    for r in modelfree_core::controller::stability::report(&cfg) {
        if let Some(w) = r.warning {
            eprintln!("warning: {w}");
        }
    }
    let names: Vec<&str> = binaries
        .iter()
        .map(|b| b.platform.folder_for(version))
        .collect();
    let d = describe(&cfg);
    let token = model_description::token_for(version, &d.model.info, d.model.vars.table())?;
    println!(
        "wrote {} (FMI {}, modelIdentifier {}, {} {token}, binaries {})",
        out.display(),
        version.number(),
        cfg.name,
        match version {
            FmiVersion::Fmi2 => "GUID",
            FmiVersion::Fmi3 => "instantiationToken",
        },
        names.join(", ")
    );
    Ok(())
}

/// Refuses a library that does not export the FMI `version` co-simulation entry points (a 2.0
/// library given for a 3.0 FMU, or the reverse): their names are in every such library's
/// export table (ELF dynamic symbols, PE exports).
fn check_speaks(library: &[u8], version: FmiVersion) -> Result<(), String> {
    let symbol: &[u8] = match version {
        FmiVersion::Fmi2 => b"fmi2DoStep\0",
        FmiVersion::Fmi3 => b"fmi3DoStep\0",
    };
    if library.windows(symbol.len()).any(|w| w == symbol) {
        return Ok(());
    }
    Err(format!(
        "not an FMI {} library (it does not export {}); build it for this version{}",
        version.number(),
        String::from_utf8_lossy(&symbol[..symbol.len() - 1]),
        match version {
            FmiVersion::Fmi2 => " (without --features fmi3)",
            FmiVersion::Fmi3 => " (cargo build --features fmi3)",
        }
    ))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(args) => return ExitCode::from(simulate::main(&args)),
        Command::Check { config } => check(&config),
        Command::Package {
            config,
            output,
            platforms,
            binary,
            fmi_version,
        } => package(&config, output, platforms, binary, fmi_version),
        Command::ModelDescription {
            config,
            fmi_version,
        } => load(&config).and_then(|(c, _)| {
            let xml = match fmi_version {
                FmiVersion::Fmi2 => model_description_xml(&c),
                FmiVersion::Fmi3 => model_description_xml_fmi3(&c)?,
            };
            print!("{xml}");
            Ok(())
        }),
        Command::Tune(a) => match (&a.from_csv, &a.plant) {
            (Some(data), _) => tune::from_csv(&a.config, data, &a.output, a.keep_window),
            (None, Some(plant)) => {
                tune::plant::from_plant(&a.config, plant, &a.simulated, &a.output, a.keep_window)
            }
            (None, None) => unreachable!("clap requires --from-csv or --plant"),
        },
        Command::Platforms => {
            for v in [FmiVersion::Fmi2, FmiVersion::Fmi3] {
                for (p, bytes) in embedded_binaries(v) {
                    println!(
                        "{}\t{} bytes\tFMI {}",
                        p.folder_for(v),
                        bytes.len(),
                        v.number()
                    );
                }
            }
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            eprintln!("error: {msg}");
            ExitCode::from(1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_embedded_folder_is_a_platform_and_linux64_is_there() {
        let b = embedded_binaries(FmiVersion::Fmi2);
        assert!(b.contains_key(&Platform::Linux64));
        assert_eq!(b.len(), embedded::EMBEDDED.len());
        let b3 = embedded_binaries(FmiVersion::Fmi3);
        assert_eq!(b3.len(), embedded::EMBEDDED_FMI3.len());
        for (v, bins) in [(FmiVersion::Fmi2, &b), (FmiVersion::Fmi3, &b3)] {
            for bytes in bins.values() {
                check_speaks(bytes, v).unwrap();
            }
        }
    }

    #[test]
    fn binary_overrides_parse() {
        let (p, f) = parse_binary("win64=C:/x.dll").unwrap();
        assert_eq!((p, f), (Platform::Win64, PathBuf::from("C:/x.dll")));
        assert!(parse_binary("x.so").unwrap_err().contains("PLATFORM=FILE"));
        assert!(parse_binary("arm=x.so")
            .unwrap_err()
            .contains("unknown platform"));
    }

    #[test]
    fn cli_definition_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }
}
