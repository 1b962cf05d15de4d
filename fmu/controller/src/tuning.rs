//! The FMU's side of the identification experiment (`mode = 3`, the `tune_*` variables): what
//! a host reads, and the one log block per experiment.

use std::fmt;

use fmi2_slave::{LogStatus, ModelResult};
use modelfree_core::controller::Mode;
use modelfree_core::tune::{self, Status};

use crate::variables::{setting_name, Binding};
use crate::ControllerFmu;
use fmi2_slave::model_description::Named;

/// The tune outcome as one readable block (formatted only if the logger delivers it).
struct Block<'a>(&'a tune::State, f64);

impl fmt::Display for Block<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        tune::describe(self.0, self.1, &setting_name, f)
    }
}

/// A finite value for a host (a proposal entry is finite by construction; this guards the rule
/// that nothing a host reads is ±inf or NaN).
fn finite(v: f64) -> f64 {
    if v.is_finite() {
        v
    } else {
        0.0
    }
}

impl ControllerFmu {
    /// The plan of the running experiment, else of the one mode = 3 would start now (into
    /// storage made once: no allocation).
    fn tune_plan(&mut self) -> Option<&tune::Plan> {
        let s = self.ctrl.tune_state();
        if s.status == Status::Running {
            return Some(&self.ctrl.tune_state().plan);
        }
        let (d, t) = (self.ctrl.tune_design(), self.ctrl.tunables());
        let limits = &t.limits;
        let u0 = self.ctrl.u();
        d.make_plan(&t.tune, u0, limits, &mut self.plan_scratch)
            .ok()?;
        Some(&self.plan_scratch)
    }

    /// A Real `tune_*` variable, or None for any other binding.
    pub(crate) fn tune_real(&mut self, b: Binding) -> Option<f64> {
        let m = self.cfg.m();
        let ts = self.cfg.design_period();
        let t = self.ctrl.tune_settings();
        let s = self.ctrl.tune_state();
        let p = &s.proposal;
        let has = matches!(s.status, Status::Done | Status::Applied);
        let prop = |v: f64| if has { finite(v) } else { 0.0 };
        Some(match b {
            Binding::TuneAmplitude(i) => t.amplitude[i],
            Binding::TuneTimeConstant(j) => t.time_constant[j],
            Binding::TuneDeviationLimit(j) => t.deviation_limit[j],
            Binding::TuneRestTime => t.rest_time,
            Binding::TuneDeviationMeasured(j) => finite(s.deviation[j]),
            Binding::TuneAlphaMeasured(j, i) => prop(p.alpha_measured[j * m + i]),
            Binding::TuneAlpha(j, i) => prop(p.alpha[j * m + i]),
            Binding::TuneWindow(j) => prop(p.window_advice[j]),
            Binding::TuneNoise(j) => prop(p.noise[j]),
            Binding::TuneKp(j) => prop(p.kp[j]),
            Binding::TuneKi(j) => prop(p.ki[j]),
            Binding::TuneKd(j) => prop(p.kd[j]),
            Binding::TuneDeadTime(j) => prop(p.dead_time[j]),
            Binding::TuneTau(j) => prop(p.time_constant[j]),
            Binding::TuneDuration => {
                let samples = self.tune_plan().map_or(0, tune::Plan::samples);
                samples as f64 * ts
            }
            Binding::TuneDeviation(j) => self.tune_plan().map_or(0.0, |p| finite(p.deviation[j])),
            _ => return None,
        })
    }

    /// An Integer `tune_*` output, or None.
    pub(crate) fn tune_integer(&self, b: Binding) -> Option<i32> {
        let s = self.ctrl.tune_state();
        match b {
            Binding::TuneStatus => Some(s.status.code(&s.failure)),
            Binding::TuneOrder(j) => Some(if matches!(s.status, Status::Done | Status::Applied) {
                s.proposal.order[j] as i32
            } else {
                0
            }),
            _ => None,
        }
    }

    /// `mode` set by the host. Entering automatic after a successful experiment applies the
    /// proposal at the next sample, or logs here why it cannot.
    pub(crate) fn set_mode(&mut self, mode: Mode) -> ModelResult<()> {
        let logger = self.logger.clone();
        self.tune(|c| {
            if mode == Mode::Automatic && c.tune_state().status == Status::Done {
                if let Err(e) = c.proposal_applicable() {
                    logger.log_fmt(
                        LogStatus::Warning,
                        "logController",
                        format_args!("tune: proposal not applied: {e}"),
                    );
                }
            }
            c.set_mode(mode);
            Ok(())
        })?;
        if mode == Mode::Tune {
            let ts = self.cfg.design_period();
            let logger = self.logger.clone();
            // No plan fits (no room for the excitation): the first sample refuses and logs it.
            if let Some(p) = self.tune_plan() {
                logger.log_fmt(
                    LogStatus::Ok,
                    "logController",
                    format_args!(
                        "tune: experiment of {} s ({} samples) from the held u; predicted worst deviation of y {:?}",
                        p.samples() as f64 * ts,
                        p.samples(),
                        p.deviation
                    ),
                );
            }
        }
        Ok(())
    }

    /// After a step: the experiment's outcome logged once (its block and any warning when it
    /// ends, one line when its proposal is applied later), and its mode change committed (the
    /// samples are final).
    pub(crate) fn tune_after_step(&mut self) {
        let s = self.ctrl.tune_state();
        let key = (s.started, s.status);
        if key != self.tune_logged
            && s.status == Status::Applied
            && self.tune_logged == (s.started, Status::Done)
        {
            self.logger.log_fmt(
                LogStatus::Ok,
                "logController",
                format_args!("tune: the proposal of experiment {} applied", s.started),
            );
            self.tune_logged = key;
        } else if key != self.tune_logged
            && matches!(s.status, Status::Done | Status::Failed | Status::Applied)
        {
            let status = if s.status == Status::Failed {
                LogStatus::Warning
            } else {
                LogStatus::Ok
            };
            self.logger.log_fmt(
                status,
                "logController",
                format_args!("{}", Block(s, self.cfg.design_period())),
            );
            if let Some(x) = self.ctrl.tune_design().deviation_exceeded(s) {
                self.logger.log_fmt(
                    LogStatus::Warning,
                    "logController",
                    format_args!("tune: {x}"),
                );
            }
            self.tune_logged = key;
        }
        self.ctrl.commit_tune();
    }

    /// After a step: a runaway input (`u_runaway[i]`) logged once per finding, as a warning.
    pub(crate) fn runaway_after_step(&mut self) {
        for (i, logged) in self.runaway_logged.iter_mut().enumerate() {
            if let Some(r) = self.ctrl.runaway(i) {
                if r.t.to_bits() != logged.to_bits() {
                    let name = Binding::U(i).name();
                    self.logger.log_fmt(
                        LogStatus::Warning,
                        "logRunaway",
                        format_args!("{}", r.describe(&name)),
                    );
                    *logged = r.t;
                }
            }
        }
    }
}
