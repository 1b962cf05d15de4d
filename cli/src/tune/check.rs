//! The closed-loop check of a tuned configuration on the plant itself: one reference step per
//! output, against the error the placed poles predict.

use std::fmt::Write as _;
use std::path::Path;

use modelfree_core::controller::config::channel_label;
use modelfree_core::controller::{runaway, Validated};
use modelfree_core::numbers::{sig, Num};
use modelfree_core::tune;
use modelfree_simulate::{Coupling, InputTable, Run, Trace};

use super::plant::{has, in_controller, package, plant_y_true, secs, sim};
use crate::progress::Bar;
use modelfree_fmu::variables::Binding;

/// What a closed-loop check runs: the tuned loop on the plant, from the operating point.
pub(super) struct Check<'a> {
    /// The tuned configuration.
    pub tuned: &'a Validated,
    /// The plant FMU, its connections and its start values.
    pub plant: &'a Path,
    /// See `plant`.
    pub connect: &'a [(String, String)],
    /// See `plant`.
    pub plant_start: &'a [(String, f64)],
    /// Each output's operating point and reference step (units of y).
    pub y_op: &'a [f64],
    /// See `y_op`.
    pub steps: &'a [f64],
    /// Where to write the run as CSV.
    pub record: Option<&'a Path>,
    /// The progress bar.
    pub bar: &'a Bar,
}

/// The closed-loop check of one channel: a reference step of `step` at `at` s.
#[derive(Clone, Debug, PartialEq)]
pub struct StepCheck {
    /// The step (units of y).
    pub step: f64,
    /// When it happens (s).
    pub at: f64,
    /// The time the error takes to fall to 1/e of the step: predicted, simulated (s).
    pub t_e: (f64, f64),
    /// RMS of the error over the segment: predicted, simulated.
    pub rms: (f64, f64),
    /// Worst |e| of the other outputs during the segment.
    pub cross: f64,
    /// Worst |e| over the segment's last fifth (units of y).
    pub settled: f64,
    /// Worst |e| while every reference holds after the last step (units of y): a loop that
    /// settles within its segment and then oscillates again is not stable.
    pub held: f64,
    /// How long the references held after the last step (s).
    pub hold: f64,
    /// Length of the segment (s).
    pub len: f64,
}

/// How much worse than predicted (error RMS, ×) a closed-loop check may be before `tune` warns.
pub const CHECK_RATIO_WARNING: f64 = 1.5;

/// Worst |e| over the last fifth of a check's segment that still counts as settled: a quarter of
/// the step, above three noise std.
const SETTLED_PART: f64 = 0.25;

/// Runs the tuned configuration in closed loop on the plant, its external reference stepped
/// on one output at a time, and returns the evidence lines, or why the loop is not to be
/// written: it diverged, or a channel's error had not settled by the end of its segment or
/// did not stay settled while the references held after the last step
/// (`noise`: each output's noise std).
pub(super) fn check(run: &Check, noise: &[f64]) -> Result<String, String> {
    let (tuned, plant) = (run.tuned, run.plant);
    let mut s = String::new();
    match check_run(run) {
        Ok(Checked {
            steps: checks,
            what,
            runaway,
        }) => {
            for (j, c) in checks.iter().enumerate() {
                let limit = SETTLED_PART * c.step.abs() + 3.0 * noise[j];
                if c.settled.is_nan() || c.settled > limit {
                    return Err(format!(
                        "the closed-loop check on {}: {} has not settled {} s after its step of {} (|e| {} over the last fifth, more than {}); the identified model's check passed, so the plant is not its ultra-local model here (a lag or damping as fast as its dead time?)",
                        plant.display(),
                        channel_label(tuned, j),
                        secs(c.len),
                        sig(c.step),
                        sig(c.settled),
                        sig(limit)
                    ));
                }
                if c.held > limit {
                    return Err(format!(
                        "the closed-loop check on {}: {} did not stay settled while the references held for {} s after the last segment (|e| {}, more than {}); the identified model's check passed, so the plant is not its ultra-local model here (a lag or damping as fast as its dead time?)",
                        plant.display(),
                        channel_label(tuned, j),
                        secs(c.hold),
                        sig(c.held),
                        sig(limit)
                    ));
                }
            }
            let _ = writeln!(
                s,
                "# Closed-loop check, simulated on {} with these settings (external reference: one output's step at a time, the others held at the operating point; e from {what}):",
                plant.display()
            );
            for (j, c) in checks.iter().enumerate() {
                let _ = writeln!(
                    s,
                    "#   {}: step {} at t = {} s: error to 1/e in {} s predicted, {} simulated; error RMS over {} s predicted {}, simulated {} (ratio {}); other outputs' worst |e| {}",
                    channel_label(tuned, j),
                    sig(c.step),
                    secs(c.at),
                    sig(c.t_e.0),
                    if c.t_e.1.is_nan() {
                        "not reached".to_string()
                    } else {
                        format!("{} s", sig(c.t_e.1))
                    },
                    secs(c.len),
                    sig(c.rms.0),
                    sig(c.rms.1),
                    Num(c.rms.1 / c.rms.0, 3),
                    sig(c.cross)
                );
            }
            // A check much worse than its prediction is said, with what it means.
            for (j, c) in checks.iter().enumerate() {
                let ratio = c.rms.1 / c.rms.0;
                if ratio > CHECK_RATIO_WARNING {
                    let w = format!(
                        "{}: the closed-loop check's error RMS is {}x its prediction (more than {CHECK_RATIO_WARNING}x): the plant at this operating point is not the identified ultra-local model (a step that drives u into its limits, a nonlinearity, a lag or a coupling the small experiment did not see); check the loop before using it",
                        channel_label(tuned, j),
                        Num(ratio, 3)
                    );
                    eprintln!("warning: {w}");
                    let _ = writeln!(s, "# WARNING: {w}.");
                }
            }
            // An input that runs away while the references hold (controller::runaway).
            for w in runaway {
                eprintln!("warning: the closed-loop check: {w}");
                let _ = writeln!(s, "# WARNING: the closed-loop check: {w}.");
            }
        }
        Err(e) if e.contains("diverged") => {
            return Err(format!("the closed-loop check on {}: {e}", plant.display()))
        }
        Err(e) => {
            eprintln!("warning: the closed-loop check failed: {e}");
            let _ = writeln!(s, "# Closed-loop check FAILED: {e}");
        }
    }
    Ok(s)
}

/// How long the check holds its last reference, in blocks of the runaway diagnostic: it can
/// report from the fourth; the linear example's u2, from steps of 0.4, is seen at the tenth to
/// fifteenth.
const HOLD_BLOCKS: f64 = 20.0;

/// What a check run gave: each channel's step, where e was measured, and the runaway
/// diagnostic's warnings (the controller FMU's logRunaway lines).
struct Checked {
    steps: Vec<StepCheck>,
    what: &'static str,
    runaway: Vec<String>,
}

fn check_run(run: &Check) -> Result<Checked, String> {
    let Check {
        tuned,
        plant,
        connect,
        plant_start,
        y_op,
        steps,
        record,
        bar,
    } = *run;
    let m = tuned.m();
    let ts = tuned.design_period();
    let cfg = tuned.with_external_reference();
    let controller = package(&cfg)?;
    let coupling = Coupling::load(&controller.path, plant, connect).map_err(sim)?;
    let tau: Vec<f64> = cfg
        .channel
        .iter()
        .map(tune::default_time_constant)
        .collect();
    let (tau_max, w_max) = (
        tau.iter().copied().fold(0.0, f64::max),
        cfg.channel
            .iter()
            .map(|c| c.estimator.window)
            .fold(0.0, f64::max),
    );
    // On the master's grid t_k = k h, so that a step lands on a point.
    let samples = |t: f64| (t / ts).ceil() as usize;
    let (k0, kl) = (
        samples(5.0 * tau_max + 10.0 * w_max),
        samples(8.0 * tau_max + 4.0 * w_max),
    );
    let at: Vec<f64> = (0..m).map(|j| (k0 + j * kl) as f64 * ts).collect();
    let len = kl as f64 * ts;
    // The last reference is held long enough for the runaway diagnostic to judge it.
    let hold = samples((HOLD_BLOCKS * runaway::horizon(tau_max, ts) - len).max(0.0));
    let mut time = vec![0.0];
    time.extend(&at);
    let columns = (0..m)
        .map(|j| {
            let v = time
                .iter()
                .map(|&t| y_op[j] + if t >= at[j] { steps[j] } else { 0.0 })
                .collect();
            (in_controller(Binding::YRef(j)), v)
        })
        .collect();
    let inputs = InputTable::new("the check's reference steps", time, columns).map_err(sim)?;
    let truth = (0..m).all(|j| has(&coupling, &plant_y_true(j)));
    let (what, mut outputs): (_, Vec<String>) = if truth {
        (
            "the plant's noise-free y_true",
            (0..m).map(plant_y_true).collect(),
        )
    } else {
        (
            "the measured y",
            (0..m).map(|j| in_controller(Binding::Y(j))).collect(),
        )
    };
    outputs.extend((0..m).map(|j| in_controller(Binding::YRef(j))));
    outputs.extend((0..m).map(|i| in_controller(Binding::U(i))));
    let start: Vec<(String, f64)> = plant_start.to_vec();
    let run = Run {
        start_time: 0.0,
        stop_time: Some((k0 + m * kl + hold) as f64 * ts),
        step: Some(ts),
        start_values: start,
        inputs: Some(inputs),
        outputs,
    };
    let mut trace = Trace::default();
    let result = crate::simulate::run_with_bar(&coupling, &run, &mut trace, bar);
    bar.clear();
    if let Some(p) = record {
        trace.write_csv(p).map_err(sim)?;
    }
    let runaway = result
        .map_err(sim)?
        .log
        .into_iter()
        .filter(|(_, r)| r.category == "logRunaway")
        .map(|(_, r)| r.message)
        .collect();
    let held_from = (k0 + m * kl) as f64 * ts;
    let mut checks = Vec::new();
    for j in 0..m {
        let (mut sum, mut sum_p, mut count) = (0.0, 0.0, 0usize);
        let (mut t_e, mut cross, mut settled, mut held) = (f64::NAN, 0.0f64, 0.0f64, 0.0f64);
        let n = cfg.channel[j].order;
        for k in 0..trace.len() {
            let t = trace.time[k];
            if t < at[j] - 1e-6 * ts {
                continue;
            }
            let r = trace.row(k);
            let e = r[m + j] - r[j];
            if !e.is_finite() {
                return Err(format!(
                    "{} is not finite at t = {t} s: the closed loop diverged",
                    trace.columns[j]
                ));
            }
            if t >= held_from - 1e-6 * ts {
                held = held.max(e.abs());
                continue;
            }
            if t >= at[j] + len - 1e-6 * ts {
                continue;
            }
            let ep = tune::ideal_error(
                n,
                tune::placed_poles(&cfg.channel[j]),
                steps[j],
                tau[j],
                t - at[j],
            );
            sum += e * e;
            sum_p += ep * ep;
            if t >= at[j] + 0.8 * len {
                settled = settled.max(e.abs());
            }
            count += 1;
            if t_e.is_nan()
                && t > at[j] + 0.5 * ts
                && e.abs() <= steps[j].abs() / std::f64::consts::E
            {
                t_e = t - at[j];
            }
            for o in (0..m).filter(|&o| o != j) {
                cross = cross.max((r[m + o] - r[o]).abs());
            }
        }
        let c = count.max(1) as f64;
        checks.push(StepCheck {
            step: steps[j],
            at: at[j],
            t_e: (
                tune::ideal_t_e(n, tune::placed_poles(&cfg.channel[j]), tau[j]),
                t_e,
            ),
            rms: ((sum_p / c).sqrt(), (sum / c).sqrt()),
            cross,
            settled,
            held,
            hold: hold as f64 * ts,
            len,
        });
    }
    Ok(Checked {
        steps: checks,
        what,
        runaway,
    })
}
