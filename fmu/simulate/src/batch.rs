//! Batches of runs on one [`Coupling`] (`modelfree simulate --batch runs.jsonl`): the FMUs are
//! loaded once, each run gets fresh instances. A run is one JSON object ([`BatchRun`]); its
//! result is one JSON object ([`BatchResult`]) with summary metrics computed as the points come
//! ([`Metric`]), so that a study moves numbers, not trajectories.

use std::collections::BTreeMap;
use std::io::BufRead;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::inputs::InputTable;
use crate::master::{Coupling, Flow, Observer, Run, Session};
use crate::progress::Reporting;
use crate::trace::CsvWriter;

/// One run of a batch, one JSON object per line. Every field is optional; the command line's
/// options give the defaults (`--stop-time`, `--step`, `--start-value`, `--input-file`,
/// `--output-variable`).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatchRun {
    /// Any JSON value, echoed in the result.
    #[serde(default)]
    pub id: serde_json::Value,
    /// Start time (s).
    pub start_time: Option<f64>,
    /// Stop time (s).
    pub stop_time: Option<f64>,
    /// Communication step (s).
    pub step: Option<f64>,
    /// Start values by name (numbers, or true/false for Booleans); added after the command
    /// line's, so they win.
    #[serde(default)]
    pub start_values: BTreeMap<String, StartValue>,
    /// A CSV input file (as `--input-file`).
    pub input_file: Option<PathBuf>,
    /// Inputs inline: `{"time": [...], "controller.setpoint[1]": [...], ...}`.
    pub inputs: Option<BTreeMap<String, Vec<f64>>>,
    /// Write the recorded variables of this run to this CSV file.
    pub output_file: Option<PathBuf>,
    /// The variables the output file holds [default: the controller's and the plant's
    /// outputs].
    #[serde(default)]
    pub output_variables: Vec<String>,
    /// Summary metrics to compute, by result name.
    #[serde(default)]
    pub metrics: BTreeMap<String, Metric>,
    /// When the run counts as diverged (it then stops at that point).
    pub diverged_if: Option<Divergence>,
}

/// A start value: a number, or a Boolean.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(untagged)]
pub enum StartValue {
    /// A number (Real, Integer or Boolean as 0/1).
    Number(f64),
    /// A Boolean.
    Bool(bool),
}

impl StartValue {
    fn value(self) -> f64 {
        match self {
            StartValue::Number(x) => x,
            StartValue::Bool(b) => f64::from(u8::from(b)),
        }
    }
}

/// A summary of one recorded quantity x over the points at which a step starts (the stop
/// time's point is not one; a diverged point is not either). x is one variable (`[a]`) or the
/// difference of two (`[a, b]`: a − b, e.g. a reference minus an output).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Metric {
    /// sqrt(mean(x²)) (NaN over no point).
    Rms(Vec<String>),
    /// max |x| (NaN over no point, or if any x is NaN).
    MaxAbs(Vec<String>),
    /// mean(x) (NaN over no point).
    Mean(Vec<String>),
}

impl Metric {
    fn operands(&self) -> &[String] {
        match self {
            Metric::Rms(v) | Metric::MaxAbs(v) | Metric::Mean(v) => v,
        }
    }
}

/// A run diverges at the first point where a variable of `abs_above` is not finite or exceeds
/// `limit` in magnitude, or one of `not_finite` is not finite.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Divergence {
    /// The bound on |x| (default: +inf, i.e. only non-finite values).
    pub limit: Option<f64>,
    /// Variables bounded by `limit`.
    #[serde(default)]
    pub abs_above: Vec<String>,
    /// Variables that must stay finite.
    #[serde(default)]
    pub not_finite: Vec<String>,
}

/// How a run of a batch ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// It reached the stop time.
    Ok,
    /// It met its divergence condition.
    Diverged,
    /// It could not be set up, or an FMU failed or refused a step.
    Error,
}

/// The result of one run, one JSON object per line.
#[derive(Clone, Debug, Serialize)]
pub struct BatchResult {
    /// The run's `id`.
    pub id: serde_json::Value,
    /// How it ended.
    pub status: Status,
    /// Points delivered before the end: with `diverged`, the diverged point is not counted;
    /// with `error`, the points before the failed step.
    pub points: usize,
    /// Time of the last point delivered (s), null if none.
    pub t_last: Option<f64>,
    /// The step used (s), null if the run could not be set up.
    pub step: Option<f64>,
    /// The metrics over the points counted (NaN, written null, over none).
    pub metrics: BTreeMap<String, Option<f64>>,
    /// The error's one line ("" if none).
    pub error: String,
    /// The error's exit code (0 if none).
    pub exit_code: u8,
    /// What the FMUs logged.
    pub log: Vec<LogLine>,
}

/// One message an FMU logged.
#[derive(Clone, Debug, Serialize)]
pub struct LogLine {
    /// Which FMU.
    pub fmu: crate::Side,
    /// `OK`, `WARNING`, `DISCARD`, `ERROR`, `FATAL` (fmpy's labels).
    pub status: &'static str,
    /// The message.
    pub message: String,
}

/// Reads a batch file: one [`BatchRun`] per non-empty line.
pub fn read_runs(path: &Path) -> Result<Vec<BatchRun>, SimError> {
    let f =
        std::fs::File::open(path).map_err(|e| SimError::Io(format!("{}: {e}", path.display())))?;
    let mut runs = Vec::new();
    for (i, line) in std::io::BufReader::new(f).lines().enumerate() {
        let line = line.map_err(|e| SimError::Io(format!("{}: {e}", path.display())))?;
        if line.trim().is_empty() {
            continue;
        }
        let run: BatchRun = serde_json::from_str(&line)
            .map_err(|e| SimError::InputFile(format!("{} line {}: {e}", path.display(), i + 1)))?;
        runs.push(run);
    }
    Ok(runs)
}

/// The numpy summation of `np.sum` over a contiguous array (pairwise, 8-way unrolled blocks
/// of at most 128), so that a metric is the same to the last bit as the fmpy master's.
fn pairwise_sum(a: &[f64]) -> f64 {
    let n = a.len();
    if n < 8 {
        a.iter().fold(0.0, |s, x| s + x)
    } else if n <= 128 {
        let mut r = [0.0; 8];
        r.copy_from_slice(&a[..8]);
        let full = n - n % 8;
        for chunk in a[8..full].chunks_exact(8) {
            for (r, x) in r.iter_mut().zip(chunk) {
                *r += x;
            }
        }
        let mut s = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for x in &a[full..] {
            s += x;
        }
        s
    } else {
        let mut half = n / 2;
        half -= half % 8;
        pairwise_sum(&a[..half]) + pairwise_sum(&a[half..])
    }
}

/// Column indices (into the recorded row) of one metric's operands.
struct Accumulator {
    name: String,
    metric: Metric,
    a: usize,
    b: Option<usize>,
    /// The terms of a sum (Rms, Mean), kept for numpy's pairwise summation; empty for MaxAbs.
    values: Vec<f64>,
    max: f64,
    /// Points pushed.
    n: usize,
}

impl Accumulator {
    fn push(&mut self, row: &[f64]) {
        let x = row[self.a] - self.b.map_or(0.0, |b| row[b]);
        match self.metric {
            Metric::Rms(_) => self.values.push(x * x),
            Metric::Mean(_) => self.values.push(x),
            Metric::MaxAbs(_) => {
                self.max = if x.is_nan() || self.max.is_nan() {
                    f64::NAN
                } else {
                    self.max.max(x.abs())
                };
            }
        }
        self.n += 1;
    }

    fn value(&self) -> f64 {
        let n = self.n;
        if n == 0 {
            return f64::NAN;
        }
        match self.metric {
            Metric::Rms(_) => (pairwise_sum(&self.values) / n as f64).sqrt(),
            Metric::Mean(_) => pairwise_sum(&self.values) / n as f64,
            Metric::MaxAbs(_) => self.max,
        }
    }
}

/// The observer of one batch run: metrics, divergence, and the run's CSV file if asked.
struct BatchObserver {
    acc: Vec<Accumulator>,
    bounded: Vec<usize>,
    finite: Vec<usize>,
    limit: f64,
    csv: Option<(CsvWriter, Vec<usize>)>,
    counted: usize,
    t_last: Option<f64>,
    diverged: bool,
    csv_row: Vec<f64>,
}

impl BatchObserver {
    /// Room for about `points` values in each metric, so that a run's values are not copied as
    /// they grow (and their pages not faulted in again for every run). Capped: the run may stop
    /// early, and a stop time far past the step must not allocate the memory up front.
    fn reserve(&mut self, points: f64) {
        const CAP: usize = 1 << 20;
        let n = if points.is_finite() && points > 0.0 {
            (points.ceil() as usize).saturating_add(2).min(CAP)
        } else {
            return;
        };
        for a in &mut self.acc {
            if !matches!(a.metric, Metric::MaxAbs(_)) {
                a.values.reserve(n);
            }
        }
    }
}

impl Observer for BatchObserver {
    fn start(&mut self, columns: &[String]) -> Result<(), SimError> {
        if let Some((w, cols)) = &mut self.csv {
            let names: Vec<String> = cols.iter().map(|&j| columns[j].clone()).collect();
            w.start(&names)?;
        }
        Ok(())
    }

    fn point(&mut self, t: f64, values: &[f64], last: bool) -> Result<Flow, SimError> {
        if let Some((w, cols)) = &mut self.csv {
            self.csv_row.clear();
            self.csv_row.extend(cols.iter().map(|&j| values[j]));
            w.point(t, &self.csv_row, last)?;
        }
        if last {
            self.t_last = Some(t);
            return Ok(Flow::Continue);
        }
        let out = |j: &usize| !values[*j].is_finite();
        if self
            .bounded
            .iter()
            .any(|&j| out(&j) || values[j].abs() > self.limit)
            || self.finite.iter().any(out)
        {
            self.diverged = true;
            return Ok(Flow::Stop);
        }
        for a in &mut self.acc {
            a.push(values);
        }
        self.counted += 1;
        self.t_last = Some(t);
        Ok(Flow::Continue)
    }
}

/// The command line's part of every run of a batch.
#[derive(Clone, Debug, Default)]
pub struct Defaults {
    /// As [`Run`]: start time, stop time, step, start values, inputs, outputs.
    pub run: Run,
}

impl BatchRun {
    /// The [`Run`] this asks for on top of the defaults, and the variables it records (the
    /// output file's, then the metrics' and the divergence condition's).
    fn resolve(&self, c: &Coupling, d: &Run) -> Result<(Run, BatchObserver), SimError> {
        let mut run = d.clone();
        if let Some(t) = self.start_time {
            run.start_time = t;
        }
        run.stop_time = self.stop_time.or(d.stop_time);
        run.step = self.step.or(d.step);
        run.start_values.extend(
            self.start_values
                .iter()
                .map(|(k, v)| (k.clone(), v.value())),
        );
        if let Some(f) = &self.input_file {
            run.inputs = Some(InputTable::read_csv(f)?);
        }
        if let Some(cols) = &self.inputs {
            let time = cols.get("time").cloned().ok_or_else(|| {
                SimError::InputFile("the run's inputs have no \"time\" column".into())
            })?;
            let columns = cols
                .iter()
                .filter(|(k, _)| k.as_str() != "time")
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect();
            run.inputs = Some(InputTable::new("the run's inputs", time, columns)?);
        }
        // Recorded: the output file's variables (resolved by the coupling's defaults), then
        // the operands of the metrics and of the divergence condition.
        let file_vars: Vec<String> = if self.output_file.is_some() {
            let mut r = run.clone();
            r.outputs = if self.output_variables.is_empty() {
                d.outputs.clone()
            } else {
                self.output_variables.clone()
            };
            c.outputs(&r)?.iter().map(|v| v.qualified()).collect()
        } else {
            Vec::new()
        };
        let names = c.names();
        let mut recorded: Vec<String> = Vec::new();
        let mut col = |n: &str| -> Result<usize, SimError> {
            let q = names.resolve(n)?.qualified();
            Ok(match recorded.iter().position(|r| *r == q) {
                Some(j) => j,
                None => {
                    recorded.push(q);
                    recorded.len() - 1
                }
            })
        };
        let csv_cols: Vec<usize> = file_vars.iter().map(|n| col(n)).collect::<Result<_, _>>()?;
        let mut acc = Vec::new();
        for (name, m) in &self.metrics {
            let (a, b) = match m.operands() {
                [a] => (col(a)?, None),
                [a, b] => (col(a)?, Some(col(b)?)),
                ops => {
                    return Err(SimError::Usage(format!(
                        "metric {name}: one variable or two (a - b), not {}",
                        ops.len()
                    )))
                }
            };
            acc.push(Accumulator {
                name: name.clone(),
                metric: m.clone(),
                a,
                b,
                values: Vec::new(),
                max: 0.0,
                n: 0,
            });
        }
        let div = self.diverged_if.clone().unwrap_or_default();
        let bounded = div
            .abs_above
            .iter()
            .map(|n| col(n))
            .collect::<Result<_, _>>()?;
        let finite = div
            .not_finite
            .iter()
            .map(|n| col(n))
            .collect::<Result<_, _>>()?;
        run.outputs = recorded;
        let csv = match &self.output_file {
            Some(p) => Some((CsvWriter::create(p)?, csv_cols)),
            None => None,
        };
        Ok((
            run,
            BatchObserver {
                acc,
                bounded,
                finite,
                limit: div.limit.unwrap_or(f64::INFINITY),
                csv,
                counted: 0,
                t_last: None,
                diverged: false,
                csv_row: Vec::new(),
            },
        ))
    }

    /// Simulates this run in `session`; never fails: a failure is a result with status
    /// `error`.
    pub fn simulate(&self, session: &mut Session<'_>, defaults: &Run) -> BatchResult {
        self.simulate_reporting(session, defaults, &mut |_| {})
    }

    /// As [`BatchRun::simulate`], telling `report` now and then the part of the run done, in
    /// [0, 1] ([`Reporting`]).
    pub fn simulate_reporting(
        &self,
        session: &mut Session<'_>,
        defaults: &Run,
        report: &mut dyn FnMut(f64),
    ) -> BatchResult {
        let c = session.coupling();
        let mut result = BatchResult {
            id: self.id.clone(),
            status: Status::Error,
            points: 0,
            t_last: None,
            step: None,
            metrics: BTreeMap::new(),
            error: String::new(),
            exit_code: 0,
            log: Vec::new(),
        };
        let (run, mut obs) = match self.resolve(c, defaults) {
            Ok(x) => x,
            Err(e) => {
                result.error = e.to_string();
                result.exit_code = e.exit_code();
                return result;
            }
        };
        result.step = c.step(&run).ok();
        let stop = c.stop_time(&run);
        if let (Some(h), Ok(stop)) = (result.step, &stop) {
            obs.reserve((stop - run.start_time) / h);
        }
        let outcome = match stop {
            Ok(stop) => session.run(
                &run,
                &mut Reporting::new(&mut obs, run.start_time, stop, report),
            ),
            Err(_) => session.run(&run, &mut obs),
        };
        if let Some((w, _)) = &mut obs.csv {
            if let Err(e) = w.finish() {
                result.error = e.to_string();
                result.exit_code = e.exit_code();
            }
        }
        result.points = obs.counted;
        result.t_last = obs.t_last;
        result.metrics = obs
            .acc
            .iter()
            .map(|a| (a.name.clone(), Some(a.value()).filter(|x| !x.is_nan())))
            .collect();
        match outcome {
            Ok(o) => {
                result.log = o
                    .log
                    .into_iter()
                    .map(|(fmu, r)| LogLine {
                        fmu,
                        status: crate::error::status_label(r.status),
                        message: r.message,
                    })
                    .collect();
                if result.error.is_empty() {
                    result.status = if obs.diverged {
                        Status::Diverged
                    } else {
                        Status::Ok
                    };
                }
            }
            Err(e) => {
                if let crate::SimError::StepRefused { points, .. } = &e {
                    result.points = (*points).min(obs.counted);
                }
                result.error = e.to_string();
                result.exit_code = e.exit_code();
            }
        }
        result
    }
}

/// Simulates every run of `runs` on `c`, calling `each` with each result in order; `reuse`:
/// instances are reused through their saved state ([`Session`]). `progress` is told now and
/// then the part of the batch done, in [0, 1], every run counting alike.
pub fn run_batch(
    c: &Coupling,
    defaults: &Run,
    runs: &[BatchRun],
    reuse: bool,
    mut each: impl FnMut(BatchResult),
    mut progress: impl FnMut(f64),
) {
    let mut session = c.session();
    session.reuse = reuse;
    let n = runs.len() as f64;
    for (i, r) in runs.iter().enumerate() {
        let mut report = |f: f64| progress((i as f64 + f) / n);
        let result = r.simulate_reporting(&mut session, defaults, &mut report);
        each(result);
        progress((i + 1) as f64 / n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairwise_sum_is_exact_on_integers_and_splits_like_numpy() {
        for n in [0, 1, 7, 8, 9, 127, 128, 129, 1000, 4099] {
            let a: Vec<f64> = (1..=n).map(|k| k as f64).collect();
            assert_eq!(pairwise_sum(&a), (n * (n + 1) / 2) as f64, "n = {n}");
        }
        // 1 + 2^-53 + ... : the order of the additions shows.
        let mut a = vec![1.0];
        a.extend([f64::EPSILON / 2.0; 15]);
        // numpy: r[0..8] = a[0..8], then a[8..16] added: r[0] = 1 + eps/2 = 1 (ties to even),
        // r[1..8] = eps each; then ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7)).
        let r1 = f64::EPSILON; // eps/2 + eps/2
        let expect = ((1.0 + r1) + (r1 + r1)) + ((r1 + r1) + (r1 + r1));
        assert_eq!(pairwise_sum(&a), expect);
        assert_ne!(pairwise_sum(&a), a.iter().fold(0.0, |s, x| s + x));
    }

    #[test]
    fn runs_parse_with_every_field_and_refuse_unknown_ones() {
        let r: BatchRun = serde_json::from_str(
            r#"{"id": 3, "stop_time": 2, "start_values": {"plant.noise_seed": 4, "flag": true},
                "inputs": {"time": [0, 1], "setpoint[1]": [0, 1]},
                "metrics": {"rms_e1": {"rms": ["y_ref_used[1]", "plant.y_true[1]"]}, "m": {"max_abs": ["u[1]"]}},
                "diverged_if": {"limit": 1e6, "abs_above": ["plant.y_true[1]"], "not_finite": ["controller.u[1]"]}}"#,
        )
        .unwrap();
        assert_eq!(r.id, serde_json::json!(3));
        assert_eq!(r.start_values["flag"].value(), 1.0);
        assert_eq!(r.metrics["m"], Metric::MaxAbs(vec!["u[1]".to_string()]));
        let e = serde_json::from_str::<BatchRun>(r#"{"stop": 2}"#).unwrap_err();
        assert!(e.to_string().contains("unknown field `stop`"), "{e}");
    }
}
