//! The co-simulation master: two loaded FMUs, their connections, and the loop.
//!
//! At every communication point t_k the loop does what a careful host does with a
//! direct-feedthrough controller:
//!
//! 1. read the plant's outputs that feed the controller;
//! 2. set the controller's inputs (connections and input table);
//! 3. read the controller's outputs (u(t_k) uses y(t_k));
//! 4. set the plant's inputs (connections and input table);
//! 5. record the asked-for variables (their values at t_k once every input is set);
//! 6. step the controller, then the plant, from t_k to t_{k+1}.
//!
//! The last point (the stop time) does 1–5 only. t_k = start + k·h, so that runs on
//! different hosts meet the same instants bit for bit.

use std::fmt;
use std::path::Path;

use fmi_host::description::{Causality, ScalarType};
use fmi_host::{Fmu, Instance, Record};
use model_description::parse_element;

use crate::error::SimError;
use crate::inputs::InputTable;
use crate::names::{Names, Side, Var};

/// One connection: an output of one FMU feeds an input of the other, every communication
/// point.
#[derive(Clone, Debug, PartialEq)]
pub struct Connection {
    /// The output read.
    pub from: Var,
    /// The input set.
    pub to: Var,
    /// Made by the default rule (`y[j]`, `u[i]`, `u_applied[i]`), not by `--connect`.
    pub default: bool,
}

impl fmt::Display for Connection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} -> {}", self.from.qualified(), self.to.qualified())
    }
}

/// One simulation of the loop: its horizon, step, start values, inputs and recorded
/// variables. Everything the connections do not fix, so that a batch varies it run by run.
#[derive(Clone, Debug, Default)]
pub struct Run {
    /// Start time (s).
    pub start_time: f64,
    /// Stop time (s) [default: the plant's DefaultExperiment stopTime, then the controller's].
    pub stop_time: Option<f64>,
    /// Communication step (s) [default: the controller's `sample_period` start value when
    /// positive, then the controller's DefaultExperiment stepSize, then the plant's].
    pub step: Option<f64>,
    /// Start values (name as a user writes it, value; Booleans as 0 or 1), set in
    /// initialisation mode.
    pub start_values: Vec<(String, f64)>,
    /// Inputs applied piecewise-constant.
    pub inputs: Option<InputTable>,
    /// The variables recorded at each point [default: the controller's outputs, then the
    /// plant's].
    pub outputs: Vec<String>,
}

/// What the master tells an [`Observer`] to do after a point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Go on.
    Continue,
    /// End the run at this point (e.g. it diverged).
    Stop,
}

/// Receives the recorded values, point by point (a CSV writer, a trace, summary metrics).
pub trait Observer {
    /// Called once, before the first point, with the recorded variables' qualified names.
    fn start(&mut self, _columns: &[String]) -> Result<(), SimError> {
        Ok(())
    }
    /// One communication point: its time and the recorded values in column order; `last` is
    /// the stop time's point (no step follows it).
    fn point(&mut self, t: f64, values: &[f64], last: bool) -> Result<Flow, SimError>;
}

/// How a run ended, when it did not fail.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// Communication points delivered to the observer.
    pub points: usize,
    /// The observer stopped the run before the stop time.
    pub stopped: bool,
    /// The step used (s).
    pub step: f64,
    /// What the FMUs logged.
    pub log: Vec<(Side, Record)>,
}

/// The controller and the plant, loaded once, and their connections: runs are made on it
/// ([`Coupling::run`]), each on fresh instances.
pub struct Coupling {
    /// The controller FMU.
    pub controller: Fmu,
    /// The plant FMU.
    pub plant: Fmu,
    connections: Vec<Connection>,
    notes: Vec<String>,
}

/// A loaded FMU: an `.fmu` file (extracted into a temporary folder), or the folder of an
/// extracted FMU, used in place (what a worker that runs many batches extracts once).
pub(crate) fn load(side: Side, path: &Path) -> Result<Fmu, SimError> {
    if !path.exists() {
        return Err(SimError::Io(format!(
            "{}: no such file (the {side} FMU)",
            path.display()
        )));
    }
    if path.is_dir() {
        return Fmu::load_dir(path).map_err(|e| {
            SimError::Load(fmi_host::fmu::LoadError {
                message: format!("{}: {}", path.display(), e.message),
                kind: e.kind,
            })
        });
    }
    Fmu::load(path).map_err(SimError::Load)
}

/// Parses `plant.OUT=controller.IN`.
pub fn parse_connection(s: &str) -> Result<(String, String), SimError> {
    s.split_once('=')
        .map(|(a, b)| (a.trim().to_string(), b.trim().to_string()))
        .filter(|(a, b)| !a.is_empty() && !b.is_empty())
        .ok_or_else(|| {
            SimError::Usage(format!(
                "--connect {s}: expected OUTPUT=INPUT, e.g. plant.y[1]=controller.y[1]"
            ))
        })
}

/// The default rule's arrays that the plant feeds: each controller input element of one of
/// them (`y[j]`, `u_applied[i]`) is connected to the plant's Real output of the same name. The
/// controller's and the plants' variable tables name them; `cli/tests/names.rs` checks that
/// they agree.
pub const FED_BY_PLANT: [&str; 2] = ["y", "u_applied"];

/// The default rule's arrays that feed the plant: each controller output element (`u[i]`) is
/// connected to the plant's Real input of the same name.
pub const FEEDS_PLANT: [&str; 1] = ["u"];

/// The plants' noise-free outputs (`y_true[j]`), which the tools score tracking against when a
/// plant has them (`cli/tests/plant_names.rs` checks the plants' table names them so).
pub const PLANT_Y_TRUE: &str = "y_true";

/// The controller parameter that gives the default communication step (s), when positive.
pub const SAMPLE_PERIOD: &str = "sample_period";

impl Coupling {
    /// Loads both FMUs (each an `.fmu` file or an extracted FMU's folder) and resolves the
    /// connections: the explicit ones (`(output, input)` as
    /// written, e.g. `("plant.level", "controller.y[1]")`), then the default ones for every
    /// input not yet connected: plant `y[j]` -> controller `y[j]`, controller `u[i]` -> plant
    /// `u[i]`, plant `u_applied[i]` -> controller `u_applied[i]`.
    pub fn load(
        controller: &Path,
        plant: &Path,
        connect: &[(String, String)],
    ) -> Result<Coupling, SimError> {
        let controller = load(Side::Controller, controller)?;
        let plant = load(Side::Plant, plant)?;
        Coupling::new(controller, plant, connect)
    }

    /// As [`Coupling::load`], from loaded FMUs.
    pub fn new(
        controller: Fmu,
        plant: Fmu,
        connect: &[(String, String)],
    ) -> Result<Coupling, SimError> {
        let mut c = Coupling::as_given(controller, plant, connect)?;
        c.apply_default_rule();
        Ok(c)
    }

    /// As [`Coupling::new`], with the explicit connections only and no default rule: what an
    /// SSP describes, where an input left unconnected stays so.
    pub fn as_given(
        controller: Fmu,
        plant: Fmu,
        connect: &[(String, String)],
    ) -> Result<Coupling, SimError> {
        let mut c = Coupling {
            controller,
            plant,
            connections: Vec::new(),
            notes: Vec::new(),
        };
        let names = c.names();
        let mut connections: Vec<Connection> = Vec::new();
        for (a, b) in connect {
            let (from, to) = (names.resolve(a)?, names.resolve(b)?);
            check_connection(&from, &to)?;
            if let Some(prev) = connections.iter().find(|k| k.to == to) {
                return Err(SimError::Causality(format!(
                    "{}: connected twice ({prev} and {a}={b})",
                    to.qualified()
                )));
            }
            connections.push(Connection {
                from,
                to,
                default: false,
            });
        }
        c.connections = connections;
        Ok(c)
    }

    /// Connects every input the explicit connections left unconnected by the default rule
    /// ([`Coupling::load`]), and notes what it could not connect.
    fn apply_default_rule(&mut self) {
        let names = self.names();
        let mut connections = self.connections.clone();
        let mut notes = Vec::new();
        for input in names.with_causality(Side::Controller, Causality::Input) {
            let n = &input.var.name;
            let wanted = FED_BY_PLANT.contains(&parse_element(n).0);
            if !wanted || connections.iter().any(|k| k.to == input) {
                continue;
            }
            match names.plant.variable(n) {
                Some(v)
                    if v.causality == Causality::Output && v.scalar_type == ScalarType::Real =>
                {
                    connections.push(Connection {
                        from: Var {
                            side: Side::Plant,
                            var: v.clone(),
                        },
                        to: input,
                        default: true,
                    })
                }
                _ => notes.push(format!(
                    "controller.{n} is not connected: the plant has no Real output {n} \
                     (connect one with --connect plant.OUTPUT=controller.{n})"
                )),
            }
        }
        for output in names.with_causality(Side::Controller, Causality::Output) {
            let n = &output.var.name;
            let wanted = FEEDS_PLANT.contains(&parse_element(n).0);
            if !wanted || connections.iter().any(|k| k.from == output) {
                continue;
            }
            match names.plant.variable(n) {
                Some(v) if v.causality == Causality::Input && v.scalar_type == ScalarType::Real => {
                    let to = Var {
                        side: Side::Plant,
                        var: v.clone(),
                    };
                    if !connections.iter().any(|k| k.to == to) {
                        connections.push(Connection {
                            from: output,
                            to,
                            default: true,
                        });
                    }
                }
                _ => notes.push(format!(
                    "controller.{n} is not connected: the plant has no Real input {n} \
                     (connect it with --connect controller.{n}=plant.INPUT)"
                )),
            }
        }
        self.connections = connections;
        self.notes = notes;
    }

    /// The names of both FMUs' variables.
    pub fn names(&self) -> Names<'_> {
        Names {
            controller: &self.controller.description,
            plant: &self.plant.description,
        }
    }

    /// The connections, explicit ones first.
    pub fn connections(&self) -> &[Connection] {
        &self.connections
    }

    /// What the default rule could not connect (one line each).
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    pub(crate) fn fmu(&self, side: Side) -> &Fmu {
        match side {
            Side::Controller => &self.controller,
            Side::Plant => &self.plant,
        }
    }

    /// The step a run uses (see [`Run::step`]).
    pub fn step(&self, run: &Run) -> Result<f64, SimError> {
        if let Some(h) = run.step {
            return Ok(h);
        }
        let names = self.names();
        let sample_period = run
            .start_values
            .iter()
            .rev()
            .find(|(n, _)| {
                names
                    .resolve(n)
                    .is_ok_and(|v| v.side == Side::Controller && v.var.name == SAMPLE_PERIOD)
            })
            .map(|(_, x)| *x)
            .or_else(|| {
                names
                    .controller
                    .variable(SAMPLE_PERIOD)
                    .and_then(|v| v.start.as_ref()?.as_f64())
            })
            .filter(|&x| x > 0.0);
        sample_period
            .or(names.controller.default_step)
            .or(names.plant.default_step)
            .ok_or_else(|| {
                SimError::Usage(
                    "no step given (--step): the controller's sample_period is 0 and neither FMU \
                     declares a DefaultExperiment stepSize"
                        .into(),
                )
            })
    }

    /// The stop time a run uses (see [`Run::stop_time`]).
    pub fn stop_time(&self, run: &Run) -> Result<f64, SimError> {
        run.stop_time
            .or(self.plant.description.default_stop_time)
            .or(self.controller.description.default_stop_time)
            .ok_or_else(|| {
                SimError::Usage(
                    "no stop time given (--stop-time), and neither FMU declares a \
                     DefaultExperiment stopTime"
                        .into(),
                )
            })
    }

    /// The variables a run records, resolved (see [`Run::outputs`]).
    pub fn outputs(&self, run: &Run) -> Result<Vec<Var>, SimError> {
        let names = self.names();
        if run.outputs.is_empty() {
            let mut v = names.with_causality(Side::Controller, Causality::Output);
            v.extend(names.with_causality(Side::Plant, Causality::Output));
            v.retain(|v| numeric(v.var.scalar_type));
            return Ok(v);
        }
        run.outputs
            .iter()
            .map(|n| {
                let v = names.resolve(n)?;
                if numeric(v.var.scalar_type) {
                    Ok(v)
                } else {
                    Err(SimError::Causality(format!(
                        "{n}: a {} variable cannot be recorded (Real, Integer and Boolean can)",
                        v.var.scalar_type.xml_name()
                    )))
                }
            })
            .collect()
    }

    /// Simulates one run on fresh instances, handing each point to `observer`. A refused
    /// step ends it with [`SimError::StepRefused`] after the points before it were delivered.
    pub fn run(&self, run: &Run, observer: &mut dyn Observer) -> Result<Outcome, SimError> {
        self.session().run(run, observer)
    }

    /// A session for many runs that reuses instances ([`Session`]).
    pub fn session(&self) -> Session<'_> {
        Session {
            coupling: self,
            cache: [None, None],
            reuse: true,
        }
    }
}

/// An instance kept between the runs of a [`Session`]: its state right after instantiation
/// is saved in it, and what it logged then.
pub(crate) struct Cached<'c> {
    pub(crate) inst: Instance<'c>,
    pub(crate) init_log: Vec<Record>,
}

/// Runs on one coupling that reuse the instances: an FMU that declares
/// `canGetAndSetFMUstate` is instantiated once, its state saved right after
/// fmi2Instantiate, and each later run starts by restoring that state (fmi2SetFMUstate) in
/// place of a new instantiation, which for the controller FMU costs far more than a short run
/// (it reads and checks its configuration). What an instance logged when instantiated is
/// reported again with every run, as a fresh instance would log it. A run that fails frees its
/// instances; the next run instantiates again. Other FMUs get fresh instances every run.
pub struct Session<'c> {
    coupling: &'c Coupling,
    cache: [Option<Cached<'c>>; 2],
    /// Reuse instances through their saved state (true by default); false: a fresh
    /// instantiation for every run.
    pub reuse: bool,
}

impl<'c> Session<'c> {
    /// The coupling the session runs on.
    pub fn coupling(&self) -> &'c Coupling {
        self.coupling
    }

    /// As [`Coupling::run`], on the session's instances.
    pub fn run(&mut self, run: &Run, observer: &mut dyn Observer) -> Result<Outcome, SimError> {
        let plan = crate::plan::Plan::new(self.coupling, run)?;
        let mut log = Vec::new();
        if !self.reuse {
            self.cache = [None, None];
        }
        let result = plan.simulate(
            self.coupling,
            observer,
            &mut log,
            &mut self.cache,
            self.reuse,
        );
        result.map(|(points, stopped)| Outcome {
            points,
            stopped,
            step: plan.h,
            log,
        })
    }
}

fn numeric(k: ScalarType) -> bool {
    matches!(
        k,
        ScalarType::Real | ScalarType::Integer | ScalarType::Boolean
    )
}

fn check_connection(from: &Var, to: &Var) -> Result<(), SimError> {
    let (f, t) = (from.qualified(), to.qualified());
    if !from.is(Causality::Output) {
        return Err(SimError::Causality(format!(
            "{f}={t}: {f} is an {}, not an output (a connection reads an output and sets an input)",
            from.var.causality.xml_name()
        )));
    }
    if !to.is(Causality::Input) {
        return Err(SimError::Causality(format!(
            "{f}={t}: {t} is an {}, not an input (a connection reads an output and sets an input)",
            to.var.causality.xml_name()
        )));
    }
    if from.side == to.side {
        return Err(SimError::Causality(format!(
            "{f}={t}: both are variables of the {}; a connection joins the two FMUs",
            from.side
        )));
    }
    for v in [from, to] {
        if v.var.scalar_type != ScalarType::Real {
            return Err(SimError::Causality(format!(
                "{f}={t}: {} is {}; only Real variables are connected",
                v.qualified(),
                v.var.scalar_type.xml_name()
            )));
        }
    }
    Ok(())
}
