//! `modelfree tune CONFIG --plant PLANT.fmu`: the controller FMU's own experiment (mode = 3)
//! run in simulation on the `simulate` master, analysed from its record by the same code as
//! `--from-csv`, and the proposal checked in closed loop on the same plant.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::Args;
use model_description::{element_name, Named};
use modelfree_core::controller::{ControllerConfig, Validated};
use modelfree_core::numbers::{exact, sig, Nums, ESTIMATE_DIGITS};
use modelfree_core::tune::{self, offline};
use modelfree_fmu::variables::Binding;
use modelfree_simulate::master::PLANT_Y_TRUE;
use modelfree_simulate::progress::{Pace, REPORT_EVERY};
use modelfree_simulate::{parse_connection, Coupling, Flow, Observer, Run, Side, SimError, Trace};

use crate::progress::Bar;

/// The options of `modelfree tune --plant`.
#[derive(Args, Debug, Default)]
pub struct PlantArgs {
    /// Start value of a plant parameter or input, set in initialisation mode of both the
    /// experiment and the check (repeatable): `--start-value plant.x0[1] 0.2`. The
    /// controller's operating point and experiment (`u_manual[i]`, `tune_amplitude[i]`,
    /// `tune_time_constant[j]`, `tune_deviation_limit[j]`, `tune_rest_time`) are accepted too and written into the
    /// configuration (as u0 and the keys of those names); everything else of the controller is
    /// CONFIG's.
    #[arg(long, num_args = 2, value_names = ["NAME", "VALUE"], action = clap::ArgAction::Append,
          allow_negative_numbers = true, requires = "plant")]
    pub start_value: Vec<String>,
    /// Connect an output of one FMU to an input of the other, as `modelfree simulate
    /// --connect` does (repeatable).
    #[arg(long, value_name = "OUTPUT=INPUT", requires = "plant")]
    pub connect: Vec<String>,
    /// Write the simulated experiment as CSV (time, then the recorded variables).
    #[arg(long, value_name = "FILE.csv", requires = "plant")]
    pub record_experiment: Option<PathBuf>,
    /// Write the closed-loop check run as CSV.
    #[arg(long, value_name = "FILE.csv", requires = "plant")]
    pub record_check: Option<PathBuf>,
    /// The reference step of each output in the closed-loop check (units of y, comma-separated)
    /// [default: what the excitation moves y_j by in one time constant, |alpha_jj| a_j tau_j^n_j,
    /// at least 10 noise std].
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "DY,...",
        allow_negative_numbers = true,
        requires = "plant"
    )]
    pub check_step: Option<Vec<f64>>,
    /// Do not run the closed-loop check.
    #[arg(long, requires = "plant")]
    pub no_check: bool,
    /// No progress bar (drawn on a terminal only, for simulations over a second).
    #[arg(long, short)]
    pub quiet: bool,
}

/// Records the experiment and ends the run once the controller's `tune_status` leaves
/// 0 / 1 (idle / running), or at twice the declared duration and the longest rest.
struct Experiment<'b> {
    trace: Trace,
    status: usize,
    duration: usize,
    ts: f64,
    declared: f64,
    /// The longest the rest may add (s).
    rest: f64,
    concluded: bool,
    /// The part of the declared duration done, told now and then.
    bar: (&'b Bar, Pace),
}

impl Observer for Experiment<'_> {
    fn start(&mut self, columns: &[String]) -> Result<(), SimError> {
        self.trace.start(columns)
    }

    fn point(&mut self, t: f64, values: &[f64], last: bool) -> Result<Flow, SimError> {
        self.trace.point(t, values, last)?;
        let k = self.trace.len() - 1;
        if k == 0 {
            self.declared = values[self.duration];
        }
        let s = values[self.status];
        if s != 0.0 && s != 1.0 {
            self.concluded = true;
            return Ok(Flow::Stop);
        }
        if k as f64 * self.ts > 2.0 * self.declared + self.rest + 10.0 * self.ts {
            return Ok(Flow::Stop);
        }
        if self.bar.1.due() {
            self.bar.0.set(k as f64 * self.ts / self.declared);
        }
        Ok(Flow::Continue)
    }
}

/// A time (s) as a user reads it: rounded to the µs.
pub(super) fn secs(t: f64) -> String {
    exact((t * 1e6).round() / 1e6).to_string()
}

pub(super) fn sim(e: SimError) -> String {
    e.to_string()
}

/// The start values given: the plant's, and the controller's operating point and experiment
/// settings written into its configuration (so that u starts at the operating point and the
/// tuned configuration keeps them). The rest of the controller is CONFIG's.
fn start_values(
    coupling: &Coupling,
    given: &[String],
    cfg: &mut ControllerConfig,
) -> Result<Vec<(String, f64)>, String> {
    let names = coupling.names();
    // The controller's table for this configuration: what each name stands for.
    let model = modelfree_fmu::variables::controller_model(cfg);
    let mut plant = Vec::new();
    for p in given.chunks(2) {
        let v = names.resolve(&p[0]).map_err(sim)?;
        let x = crate::simulate::parse_value(&p[0], &p[1]).map_err(sim)?;
        let q = v.qualified();
        if v.side == Side::Plant {
            plant.push((q, x));
            continue;
        }
        let binding = model
            .vars
            .table()
            .vr(&v.var.name)
            .and_then(|vr| model.vars.binding(vr));
        match binding {
            Some(Binding::UManual(i)) => cfg.input[i].u0 = x,
            Some(Binding::TuneAmplitude(i)) => cfg.input[i].tune_amplitude = Some(x),
            Some(Binding::TuneTimeConstant(j)) => cfg.channel[j].tune_time_constant = Some(x),
            // 0 is the FMU's "no limit"; the configuration says it by leaving the key out.
            Some(Binding::TuneDeviationLimit(j)) => {
                cfg.channel[j].tune_deviation_limit = (x != 0.0).then_some(x)
            }
            // 0 is the FMU's "as long as the experiment", the key left out.
            Some(Binding::TuneRestTime) => cfg.tune_rest_time = (x != 0.0).then_some(x),
            _ => {
                let takes = [
                    (Binding::UManual(0), "i"),
                    (Binding::TuneAmplitude(0), "i"),
                    (Binding::TuneTimeConstant(0), "j"),
                    (Binding::TuneDeviationLimit(0), "j"),
                ]
                .map(|(b, k)| format!("{}[{k}]", b.base()));
                return Err(format!(
                    "--start-value {q}: set it in the configuration (the tuned one is written from it); \
                     the controller takes only {} and {} here",
                    takes.join(", "),
                    Binding::TuneRestTime.base()
                ));
            }
        }
    }
    Ok(plant)
}

/// The configuration packaged as a controller FMU in a temporary directory (removed with the
/// returned value).
pub(super) fn package(cfg: &Validated) -> Result<crate::simulate::ControllerFmu, String> {
    let shown = PathBuf::from(format!("{}.toml", cfg.name));
    let fmu = crate::simulate::packaged(cfg, &cfg.to_toml(), &shown).map_err(sim)?;
    Ok(fmu)
}

/// The plan the controller's experiment follows from the configuration's u0, or why it cannot
/// start.
fn planned(cfg: &Validated) -> Result<tune::Plan, tune::Failure> {
    let ctrl = modelfree_core::controller::Controller::from_validated(cfg)
        .map_err(|e| tune::Failure::Settings(e.to_string()))?;
    let t = ctrl.tunables();
    let mut plan = ctrl.tune_state().plan.clone();
    ctrl.tune_design()
        .make_plan(&t.tune, ctrl.u(), &t.limits, &mut plan)?;
    Ok(plan)
}

/// Whether the plant has a variable of that name.
pub(super) fn has(coupling: &Coupling, name: &str) -> bool {
    coupling
        .names()
        .resolve(name)
        .is_ok_and(|v| v.side == Side::Plant)
}

/// The qualified name of a controller variable, e.g. `controller.u[1]`.
pub(super) fn in_controller(b: Binding) -> String {
    format!("{}.{}", Side::Controller, b.name())
}

/// `plant.y_true[j+1]`.
pub(super) fn plant_y_true(j: usize) -> String {
    format!("{}.{}", Side::Plant, element_name(PLANT_Y_TRUE, &[j + 1]))
}

/// `modelfree tune CONFIG --plant PLANT -o TUNED`.
pub fn from_plant(
    config: &Path,
    plant: &Path,
    args: &PlantArgs,
    out: &Path,
    keep_window: bool,
) -> Result<(), String> {
    let (given, _) = crate::load(config)?;
    let (m, ts) = (given.m(), given.design_period());
    let connect = args
        .connect
        .iter()
        .map(|s| parse_connection(s))
        .collect::<Result<Vec<_>, _>>()
        .map_err(sim)?;
    let controller = package(&given)?;
    let coupling = Coupling::load(&controller.path, plant, &connect).map_err(sim)?;
    let mut changed = given.clone().into_inner();
    let plant_start = start_values(&coupling, &args.start_value, &mut changed)?;
    // Validated again only when --start-value changed it: it is a new configuration then.
    let (cfg, controller) = if changed == *given {
        (given, controller)
    } else {
        let cfg = changed
            .validated()
            .map_err(|e| format!("--start-value: {e}"))?;
        let fmu = package(&cfg)?;
        (cfg, fmu)
    };
    let coupling = Coupling::load(&controller.path, plant, &connect).map_err(sim)?;

    // The experiment: mode = 3 from the first sample, one communication point per sample.
    use Binding::*;
    let mut wanted = vec![TuneStatus, TuneDuration];
    wanted.extend((0..m).map(U));
    wanted.extend((0..m).map(Y));
    wanted.extend((0..m).map(TuneAmplitude));
    wanted.extend((0..m).map(TuneTimeConstant));
    wanted.extend((0..m * m).map(|k| TuneAlphaMeasured(k / m, k % m)));
    wanted.extend((0..m).map(TuneDeviation));
    wanted.extend((0..m).map(Yf));
    let mut columns: Vec<String> = wanted.into_iter().map(in_controller).collect();
    let truth = (0..m).all(|j| has(&coupling, &plant_y_true(j)));
    if truth {
        columns.extend((0..m).map(plant_y_true));
    }
    let mut start = vec![(in_controller(Mode), 3.0)];
    start.extend(plant_start.iter().cloned());
    let run = Run {
        start_time: 0.0,
        stop_time: Some(ts * 1e7),
        step: Some(ts),
        start_values: start,
        inputs: None,
        outputs: columns,
    };
    let bar = Bar::new("tune: experiment", args.quiet);
    let mut exp = Experiment {
        trace: Trace::default(),
        status: 0,
        duration: 1,
        ts,
        declared: 0.0,
        rest: cfg.tune_rest_time.unwrap_or(0.0),
        concluded: false,
        bar: (&bar, Pace::new(REPORT_EVERY)),
    };
    coupling.run(&run, &mut exp).map_err(sim)?;
    bar.clear();
    if let Some(p) = &args.record_experiment {
        exp.trace.write_csv(p).map_err(sim)?;
    }
    let tr = &exp.trace;
    let n = tr.len();
    if !exp.concluded {
        return Err(format!(
            "{}: the experiment did not conclude in {} s (twice its declared {} s)",
            plant.display(),
            n as f64 * ts,
            exp.declared
        ));
    }
    let base = 2;
    let (u, y): (Vec<Vec<f64>>, Vec<Vec<f64>>) = (0..n)
        .map(|k| {
            let r = tr.row(k);
            (
                r[base..base + m].to_vec(),
                r[base + m..base + 2 * m].to_vec(),
            )
        })
        .unzip();
    let first = tr.row(0);
    let mut settings = tune::Settings::from_config(&cfg);
    settings.amplitude = first[base + 2 * m..base + 3 * m].to_vec();
    settings.time_constant = first[base + 3 * m..base + 4 * m].to_vec();
    // The plan the FMU followed: the configuration's, with the deviation it declared.
    let dev = base + 4 * m + m * m;
    let plan = planned(&cfg).map(|mut p| {
        p.deviation = first[dev..dev + m].to_vec();
        p
    });
    let mut outcome = match &plan {
        Ok(p) => offline::analyze_experiment(&cfg, &settings, p, &u, &y),
        Err(_) => offline::analyze(&cfg, &settings, &u, &y),
    }
    .map_err(|e| format!("{}: {e}", config.display()))?;
    outcome.state.plan.deviation = first[dev..dev + m].to_vec();
    let source = format!("{} (simulated experiment)", plant.display());
    let last = tr.row(n - 1);
    let fmu_status = last[0] as i32;
    if fmu_status < 0 {
        // The FMU's verdict (it also knows the limits and what the actuator applied): the
        // reason from the same code where a record shows it, else from the plan it refused.
        let why = match (&outcome.result, &plan) {
            (Err(f), _) | (_, Err(f)) if f.code() == fmu_status => super::refusal(f),
            _ => format!("tune_status {fmu_status}"),
        };
        return Err(format!("{source}: tune refused, nothing written: {why}"));
    }
    let code = outcome.state.status.code(&outcome.state.failure);
    if fmu_status != code {
        return Err(format!(
            "{source}: the controller FMU concluded tune_status {fmu_status}, the analysis of its record {code}: \
             the two should agree (please report this)"
        ));
    }
    let tuned = super::proposal(&cfg, &outcome, &source, keep_window)?;
    let fmu_alpha = &last[base + 4 * m..base + 4 * m + m * m];
    let p = &outcome.state.proposal;
    let agree = fmu_alpha
        .iter()
        .zip(&p.alpha_measured)
        .map(|(a, b)| (a - b).abs() / b.abs().max(1e-300))
        .fold(0.0, f64::max);
    let mut text = super::evidence(&cfg, &source, n, &outcome.state, &tuned);
    let _ = writeln!(
        text,
        "# The controller FMU's own mode = 3 concluded alike: tune_status {fmu_status}, tune_alpha_measured within {} (relative) of these.",
        sig(agree)
    );
    let _ = writeln!(
        text,
        "# Declared before the experiment: {} s, worst deviation of y {}; it lasted {} s ({n} samples).",
        secs(exp.declared),
        Nums(&outcome.state.plan.deviation, ESTIMATE_DIGITS),
        secs(n as f64 * ts),
    );
    // The declaration checked against what the experiment measured (as the FMU's log does).
    if let Some(x) = outcome.deviation_exceeded() {
        eprintln!("warning: {x}");
        let _ = writeln!(text, "# WARNING: {x}.");
    }
    if !args.no_check {
        let y_op: Vec<f64> = (0..m).map(|j| outcome.state.analysis.y_start(j)).collect();
        let steps: Vec<f64> = match &args.check_step {
            Some(s) if s.len() == m => s.clone(),
            Some(s) => return Err(format!("--check-step: {} values for {m} outputs", s.len())),
            // What the excitation moves y_j by in one time constant: small, as the experiment.
            None => (0..m)
                .map(|j| {
                    let tau = tune::default_time_constant(&tuned.channel[j]);
                    let g = p.alpha_measured[j * m + j].abs() * settings.amplitude[j];
                    (g * tau.powi(p.order[j] as i32)).max(10.0 * p.noise[j])
                })
                .collect(),
        };
        bar.stage("tune: closed-loop check");
        let run = super::check::Check {
            tuned: &tuned,
            plant,
            connect: &connect,
            plant_start: &plant_start,
            y_op: &y_op,
            steps: &steps,
            record: args.record_check.as_deref(),
            bar: &bar,
        };
        let lines = super::check::check(&run, &p.noise)
            .map_err(|e| format!("{source}: tune refused, nothing written: {e}"))?;
        text.push_str(&lines);
    }
    super::show(&text);
    text.push_str(&tuned.to_toml());
    super::write_config(&text, &tuned, out)
}
