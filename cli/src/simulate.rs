//! `modelfree simulate`: the command line of the co-simulation master of the
//! `modelfree-simulate` crate (options named as the Reference FMUs' `fmusim` names them).

use std::io::{IsTerminal as _, Write as _};
use std::path::{Path, PathBuf};

use clap::Args;
use model_description::{Binary, FmiVersion, Platform};
use modelfree_core::controller::Validated;
use modelfree_simulate::batch::{read_runs, run_batch};
use modelfree_simulate::progress::Reporting;
use modelfree_simulate::{
    parse_connection, ssp, Coupling, CsvWriter, InputTable, Observer, Outcome, Run, SimError, Trace,
};

use crate::plot::{Plot, Recorder};
use crate::progress::Bar;

/// The options of `modelfree simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// The controller: a configuration (CONFIG.toml, packaged on the fly for this platform),
    /// a packaged FMU (.fmu), or the folder of an extracted one. Or a whole loop: an SSP 1.0
    /// archive (.ssp, or the folder of an extracted one) with components `controller` and
    /// `plant`; the options below then override or add to what it says.
    #[arg(value_name = "CONTROLLER")]
    pub controller: PathBuf,
    /// The plant: any FMI 2.0 or 3.0 co-simulation FMU (.fmu, or the folder of an extracted
    /// one); required unless CONTROLLER is an SSP.
    #[arg(long, value_name = "PLANT.fmu")]
    pub plant: Option<PathBuf>,
    /// Start time (s) [default: 0, or the SSP's].
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub start_time: Option<f64>,
    /// Stop time (s) [default: the plant's DefaultExperiment stopTime, then the
    /// controller's].
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub stop_time: Option<f64>,
    /// Communication step (s) [default: the controller's sample period].
    #[arg(long, value_name = "H", allow_negative_numbers = true)]
    pub step: Option<f64>,
    /// Start value of a parameter or input, set in initialization mode (repeatable):
    /// `--start-value plant.noise_std 0.01`. Prefix `plant.` or `controller.`, or none when
    /// only one FMU has the name. Booleans: true/false.
    #[arg(long, num_args = 2, value_names = ["NAME", "VALUE"], action = clap::ArgAction::Append,
          allow_negative_numbers = true)]
    pub start_value: Vec<String>,
    /// Inputs over time (CSV): a `time` column, then columns named after input variables
    /// (e.g. `setpoint[1]`), applied piecewise-constant.
    #[arg(long, value_name = "FILE.csv")]
    pub input_file: Option<PathBuf>,
    /// Connect an output of one FMU to an input of the other (repeatable):
    /// `--connect plant.level=controller.y[1]`. The inputs left unconnected get the default
    /// rule: plant y[j] -> controller y[j], controller u[i] -> plant u[i], plant
    /// u_applied[i] -> controller u_applied[i].
    #[arg(long, value_name = "OUTPUT=INPUT")]
    pub connect: Vec<String>,
    /// Where to write the CSV (time, then one column per recorded variable) [default:
    /// standard output].
    #[arg(long, value_name = "FILE.csv")]
    pub output_file: Option<PathBuf>,
    /// A variable to record (repeatable) [default: the controller's outputs, then the
    /// plant's].
    #[arg(long, value_name = "NAME")]
    pub output_variable: Vec<String>,
    /// Run every line of this file (one JSON object per run: id, start_values, stop_time,
    /// step, inputs or input_file, output_file, metrics, diverged_if) on FMUs loaded once;
    /// one JSON result per line on standard output. The options above are every run's
    /// defaults.
    #[arg(long, value_name = "RUNS.jsonl", conflicts_with_all = ["output_file"])]
    pub batch: Option<PathBuf>,
    /// With --batch: instantiate both FMUs for every run, instead of restoring an FMU that
    /// can save its state to its state after instantiation (the default, much faster for
    /// short runs).
    #[arg(long, requires = "batch")]
    pub fresh_instances: bool,
    /// Draw y, y* and u of every channel into this PNG image (one panel per channel, u below
    /// it).
    #[arg(long, value_name = "OUT.png", conflicts_with_all = ["batch"])]
    pub plot: Option<PathBuf>,
    /// Write the loop as an SSP 1.0 archive (both FMUs, every connection, the start values,
    /// the start and stop time and the step), which libcosim, ecos and `modelfree simulate
    /// LOOP.ssp` run; then simulate, unless --export-only.
    #[arg(long, value_name = "LOOP.ssp", conflicts_with_all = ["batch", "input_file"])]
    pub export_ssp: Option<PathBuf>,
    /// With --export-ssp: write the archive and stop, without simulating.
    #[arg(long, requires = "export_ssp")]
    pub export_only: bool,
    /// Print nothing but errors on standard error (no connection list, no FMU warnings, no
    /// progress bar; the bar shows on a terminal only, for runs longer than a second).
    #[arg(long, short)]
    pub quiet: bool,
}

/// A controller FMU on disk: the given one, or one packaged from a configuration into a
/// temporary directory (removed on drop).
pub struct ControllerFmu {
    /// The FMU file.
    pub path: PathBuf,
    _dir: Option<tempfile::TempDir>,
}

/// The controller FMU for `path`: a `.fmu` or an extracted FMU's folder as it is; a
/// configuration packaged with this executable's binary for the platform it runs on.
pub fn controller_fmu(path: &Path) -> Result<ControllerFmu, SimError> {
    if path.is_dir()
        || path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("fmu"))
    {
        return Ok(ControllerFmu {
            path: path.to_path_buf(),
            _dir: None,
        });
    }
    let (cfg, text) = crate::load(path).map_err(SimError::Io)?;
    packaged(&cfg, &text, path)
}

/// `cfg` (whose TOML is `text`; `path` names it in messages) packaged with this executable's
/// binary for the platform it runs on, in a temporary directory.
pub fn packaged(cfg: &Validated, text: &str, path: &Path) -> Result<ControllerFmu, SimError> {
    let native = Platform::native();
    let folder = native.map_or(std::env::consts::ARCH, Platform::folder);
    let binaries = crate::embedded_binaries(FmiVersion::Fmi2);
    let found = native.and_then(|p| Some((p, binaries.get(&p)?)));
    let (platform, bytes) = found.ok_or_else(|| {
        SimError::Load(fmi_host::fmu::LoadError {
            kind: fmi_host::fmu::LoadErrorKind::NoBinary,
            message: format!(
                "{}: this modelfree carries no controller binary for this platform ({folder})",
                path.display()
            ),
        })
    })?;
    let dir = tempfile::Builder::new()
        .prefix("modelfree-simulate-")
        .tempdir()
        .map_err(|e| SimError::Io(format!("temporary directory: {e}")))?;
    let fmu = dir.path().join(format!("{}.fmu", cfg.name));
    modelfree_fmu::package_controller(
        &fmu,
        cfg,
        FmiVersion::Fmi2,
        text,
        &[Binary { platform, bytes }],
    )
    .map_err(|e| SimError::Io(format!("{}: {e}", fmu.display())))?;
    Ok(ControllerFmu {
        path: fmu,
        _dir: Some(dir),
    })
}

pub(crate) fn parse_value(name: &str, v: &str) -> Result<f64, SimError> {
    match v.trim() {
        "true" => Ok(1.0),
        "false" => Ok(0.0),
        s => s.parse().map_err(|_| {
            SimError::Usage(format!(
                "--start-value {name} {v}: `{v}` is not a number (nor true/false)"
            ))
        }),
    }
}

impl SimulateArgs {
    /// The run the options describe, over `base` (an SSP's run, or the default one): the
    /// options given replace its times, step and recorded variables, and add start values
    /// after its own (the last one set wins).
    fn run(&self, base: Run) -> Result<Run, SimError> {
        let mut start_values = base.start_values;
        for p in self.start_value.chunks(2) {
            start_values.push((p[0].clone(), parse_value(&p[0], &p[1])?));
        }
        Ok(Run {
            start_time: self.start_time.unwrap_or(base.start_time),
            stop_time: self.stop_time.or(base.stop_time),
            step: self.step.or(base.step),
            start_values,
            inputs: match &self.input_file {
                Some(f) => Some(InputTable::read_csv(f)?),
                None => base.inputs,
            },
            outputs: if self.output_variable.is_empty() {
                base.outputs
            } else {
                self.output_variable.clone()
            },
        })
    }
}

/// The loop to run: its coupling, its run, and the FMU files (which an SSP export copies).
struct Loop {
    coupling: Coupling,
    run: Run,
    fmus: [PathBuf; 2],
    /// Where the FMUs live while the loop runs (a packaged configuration, an extracted SSP).
    _keep: Option<Box<dyn std::any::Any>>,
}

impl SimulateArgs {
    /// The loop the options name: an SSP, or a controller and a plant.
    fn open(&self, connect: &[(String, String)]) -> Result<Loop, SimError> {
        if ssp::is_ssp(&self.controller) {
            if let Some(p) = &self.plant {
                return Err(SimError::Usage(format!(
                    "--plant {}: {} is an SSP, which names its plant",
                    p.display(),
                    self.controller.display()
                )));
            }
            let opened = ssp::open(&self.controller)?;
            let coupling = opened.coupling(connect)?;
            return Ok(Loop {
                coupling,
                run: self.run(opened.run.clone())?,
                fmus: opened.fmus.clone(),
                _keep: Some(Box::new(opened)),
            });
        }
        let plant = self.plant.as_ref().ok_or_else(|| {
            SimError::Usage(format!(
                "--plant PLANT.fmu: {} is a controller, and the loop needs a plant (or give an \
                 SSP, which has both)",
                self.controller.display()
            ))
        })?;
        let run = self.run(Run::default())?;
        let controller = controller_fmu(&self.controller)?;
        let coupling = Coupling::load(&controller.path, plant, connect)?;
        Ok(Loop {
            coupling,
            run,
            fmus: [controller.path.clone(), plant.clone()],
            _keep: Some(Box::new(controller)),
        })
    }
}

/// `coupling.run`, reporting to `bar` how far it has come.
pub(crate) fn run_with_bar(
    coupling: &Coupling,
    run: &Run,
    observer: &mut dyn Observer,
    bar: &Bar,
) -> Result<Outcome, SimError> {
    match coupling.stop_time(run) {
        Ok(stop) => {
            let mut report = |f| bar.set(f);
            let mut watched = Reporting::new(observer, run.start_time, stop, &mut report);
            coupling.run(run, &mut watched)
        }
        // The run says why.
        Err(_) => coupling.run(run, observer),
    }
}

fn say(quiet: bool, line: impl AsRef<str>) {
    if !quiet {
        eprintln!("{}", line.as_ref());
    }
}

/// Runs `modelfree simulate`; returns the exit code.
pub fn main(args: &SimulateArgs) -> u8 {
    match simulate(args) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}

fn simulate(args: &SimulateArgs) -> Result<(), SimError> {
    let connect = args
        .connect
        .iter()
        .map(|s| parse_connection(s))
        .collect::<Result<Vec<_>, _>>()?;
    let Loop {
        coupling,
        run,
        fmus,
        _keep,
    } = args.open(&connect)?;
    let list: Vec<String> = coupling
        .connections()
        .iter()
        .map(|k| format!("{k}{}", if k.default { "" } else { " (given)" }))
        .collect();
    say(args.quiet, format!("connected: {}", list.join(", ")));
    for n in coupling.notes() {
        say(args.quiet, format!("note: {n}"));
    }
    if let Some(out) = &args.export_ssp {
        ssp::export(&coupling, &run, [&fmus[0], &fmus[1]], out)?;
        say(args.quiet, format!("wrote {}", out.display()));
        if args.export_only {
            return Ok(());
        }
    }
    if let Some(batch) = &args.batch {
        let runs = read_runs(batch)?;
        let stdout = std::io::stdout();
        let mut out = stdout.lock();
        let mut failed = None;
        let bar = Bar::new("batch", args.quiet);
        let each = |r| {
            let line = serde_json::to_string(&r).expect("a result serialises");
            if failed.is_none() {
                if let Err(e) = bar.suspend(|| writeln!(out, "{line}")) {
                    failed = Some(SimError::Io(format!("standard output: {e}")));
                }
            }
        };
        run_batch(&coupling, &run, &runs, !args.fresh_instances, each, |f| {
            bar.set(f)
        });
        drop(bar);
        return match failed {
            Some(e) => Err(e),
            None => out
                .flush()
                .map_err(|e| SimError::Io(format!("standard output: {e}"))),
        };
    }
    let plot = args
        .plot
        .as_deref()
        .map(|p| Plot::new(p, &coupling))
        .transpose()?;
    let mut csv = match &args.output_file {
        Some(path) => CsvWriter::create(path)?,
        None => CsvWriter::stdout(),
    };
    // No bar over a CSV written to the same terminal.
    let csv_on_screen = args.output_file.is_none() && std::io::stdout().is_terminal();
    let bar = Bar::new("simulate", args.quiet || csv_on_screen);
    let result = match &plot {
        Some(plot) => {
            let mut run = run;
            let shown;
            (run.outputs, shown) = plot.outputs(&coupling, &run)?;
            let mut rec = Recorder {
                csv: &mut csv,
                shown,
                trace: Trace::default(),
            };
            let r = run_with_bar(&coupling, &run, &mut rec, &bar);
            let trace = rec.trace;
            csv.finish()?;
            // A refused step still shows the points before it.
            if r.is_ok() || matches!(r, Err(SimError::StepRefused { .. })) {
                plot.draw(&trace)?;
            }
            r
        }
        None => {
            let r = run_with_bar(&coupling, &run, &mut csv, &bar);
            csv.finish()?;
            r
        }
    };
    drop(bar);
    match result {
        Ok(o) => {
            for (side, r) in &o.log {
                if r.status >= fmi_host::WARNING {
                    say(args.quiet, format!("warning: {side}: {}", r.message));
                }
            }
            let file = args
                .output_file
                .as_ref()
                .map_or("standard output".to_string(), |p| p.display().to_string());
            say(
                args.quiet,
                format!("{} points, step {} s: {file}", o.points, o.step),
            );
            Ok(())
        }
        Err(e @ SimError::StepRefused { .. }) => {
            if let (SimError::StepRefused { points, .. }, Some(p)) = (&e, &args.output_file) {
                eprintln!(
                    "{}: ends at the last good point ({points} points)",
                    p.display()
                );
            }
            Err(e)
        }
        Err(e) => Err(e),
    }
}
