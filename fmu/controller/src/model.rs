//! The controller FMU behind the generic layer: the [`Model`] implementation.

use std::sync::Arc;

use fmi2_slave::model_description::{Named, VariableTable};
use fmi2_slave::{FmiVersion, InstantiateContext, LogStatus, Model, ModelError, ModelResult};
use modelfree_core::controller::{stability, Validated};

use crate::fmu_state::{self, Structure};
use crate::sampling::Inputs;
use crate::variables::{
    limit_from_fmi, limit_to_fmi, mode_code, mode_from_code, Binding, LOG_CATEGORIES,
};
use crate::{describe, err, ControllerFmu, CONFIG_FILE};

impl Model for ControllerFmu {
    fn instantiate(ctx: &InstantiateContext<'_>) -> ModelResult<Self> {
        let dir = ctx.resource_dir.ok_or_else(|| {
            err(format!(
                "no resource location: the controller needs resources/{CONFIG_FILE}"
            ))
        })?;
        let path = dir.join(CONFIG_FILE);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| err(format!("cannot read {}: {e}", path.display())))?;
        let cfg = Validated::from_toml(&text)
            .map_err(|e| err(format!("resources/{CONFIG_FILE}: {e}")))?;
        let d = describe(&cfg);
        let own = ctx
            .expected_token(&d.model.info, d.model.vars.table())
            .map_err(err)?;
        if own != ctx.guid {
            return Err(err(format!(
                "{} mismatch: the host passed {}, resources/{CONFIG_FILE} and this binary give {own} (the configuration or the binary is not the one this modelDescription.xml was made from)",
                match ctx.fmi_version {
                    FmiVersion::Fmi2 => "GUID",
                    FmiVersion::Fmi3 => "instantiation token",
                },
                ctx.guid
            )));
        }
        let margins = stability::report(&cfg);
        for w in margins.iter().filter_map(|r| r.warning.as_deref()) {
            ctx.logger.log(LogStatus::Warning, "logController", w);
        }
        Self::build(cfg, Arc::from(text), ctx.logger.clone(), &margins)
    }

    fn variables(&self) -> &VariableTable {
        self.model.vars.table()
    }

    fn log_categories() -> &'static [(&'static str, &'static str)] {
        LOG_CATEGORIES
    }

    fn accepts_non_finite(&self, vr: u32) -> bool {
        // Sensor faults are the controller's business (held, counted, reported).
        // ±inf still means "no limit" when set (it reads back as ±f64::MAX); the controller
        // refuses NaN limits.
        matches!(
            self.binding(vr),
            Binding::Y(_) | Binding::UMin(_) | Binding::UMax(_) | Binding::RateMax(_)
        )
    }

    fn input_cell(&self, vr: u32) -> Option<usize> {
        Inputs::slot(self.cfg.m(), self.binding(vr))
    }

    fn input_cells(&mut self) -> &mut [f64] {
        &mut self.data.inputs
    }

    fn inputs_written(&mut self) {
        self.inputs_changed();
    }

    fn setup_experiment(
        &mut self,
        start_time: f64,
        _stop: Option<f64>,
        _tol: Option<f64>,
    ) -> ModelResult<()> {
        self.data.start_time = start_time;
        self.data.time = start_time;
        Ok(())
    }

    fn exit_initialization(&mut self) -> ModelResult<()> {
        if self.rebuild {
            let cfg = self.cfg.clone();
            self.restructure(cfg)?;
            self.rebuild = false;
        }
        // A start value of alpha that cannot be solved is refused here, not at the first step.
        self.ctrl.apply_alpha().map_err(err)?;
        Ok(())
    }

    fn get_real(&mut self, vr: u32) -> f64 {
        let b = self.binding(vr);
        let is_output = matches!(
            b,
            Binding::U(_)
                | Binding::F(_)
                | Binding::Yf(_)
                | Binding::Dy(_)
                | Binding::Ddy(_)
                | Binding::RefUsed(_)
                | Binding::TuneDuration
                | Binding::TuneDeviation(_)
                | Binding::TuneDeviationMeasured(_)
                | Binding::TuneAlphaMeasured(..)
                | Binding::TuneAlpha(..)
                | Binding::TuneWindow(_)
                | Binding::TuneNoise(_)
                | Binding::TuneKp(_)
                | Binding::TuneKi(_)
                | Binding::TuneKd(_)
                | Binding::TuneDeadTime(_)
                | Binding::TuneTau(_)
        );
        if is_output {
            // A failed sample leaves the outputs holding; doStep reports the failure.
            let _ = self.ensure_sample();
        }
        if let Some(v) = self.tune_real(b) {
            return v;
        }
        let c = &self.ctrl;
        let inp = self.inputs();
        match b {
            Binding::Y(j) => inp.y()[j],
            Binding::YRef(j) => inp.y_ref()[j],
            Binding::DyRef(j) => inp.dy_ref()[j],
            Binding::DdyRef(j) => inp.ddy_ref()[j],
            Binding::Setpoint(j) => inp.setpoint()[j],
            Binding::UApplied(i) => inp.u_applied()[i],
            Binding::UManual(i) => c.manual(i),
            Binding::U(i) => c.u()[i],
            Binding::F(j) => c.f()[j],
            Binding::Yf(j) => c.estimates(j)[0],
            Binding::Dy(j) => c.estimates(j)[1],
            Binding::Ddy(j) => c.estimates(j)[2],
            Binding::RefUsed(j) => c.reference(j)[0],
            Binding::Alpha(j, i) => c.alpha_requested()[j * self.cfg.m() + i],
            Binding::Beta(j) => c.gains(j).beta,
            Binding::Kp(j) => c.gains(j).kp,
            Binding::Ki(j) => c.gains(j).ki,
            Binding::Kd(j) => c.gains(j).kd,
            Binding::TransitionTime(j) => c.transition_time(j),
            Binding::Window(j) => self.cfg.channel[j].estimator.window,
            Binding::UMin(i) => limit_to_fmi(c.limits(i).u_min),
            Binding::UMax(i) => limit_to_fmi(c.limits(i).u_max),
            Binding::RateMax(i) => limit_to_fmi(c.limits(i).rate_max),
            Binding::SamplePeriod => self.cfg.sample_period,
            Binding::RMax(j) => self.r_max[j],
            // Integer and Boolean variables: the layer never asks.
            Binding::BadSamples
            | Binding::Mode
            | Binding::TuneApply
            | Binding::URunaway(_)
            | Binding::TuneStatus
            | Binding::TuneOrder(_) => f64::NAN,
            _ => f64::NAN, // the tune variables, answered above
        }
    }

    fn set_real(&mut self, vr: u32, v: f64) -> ModelResult<()> {
        let b = self.binding(vr);
        match b {
            Binding::Y(_)
            | Binding::YRef(_)
            | Binding::DyRef(_)
            | Binding::DdyRef(_)
            | Binding::Setpoint(_)
            | Binding::UApplied(_) => {
                self.set_input(b, v);
                Ok(())
            }
            Binding::UManual(i) => self.tune(|c| c.set_manual(i, v)),
            Binding::TuneAmplitude(i) => self.tune(|c| c.set_tune_amplitude(i, v)),
            Binding::TuneTimeConstant(j) => self.tune(|c| c.set_tune_time_constant(j, v)),
            Binding::TuneDeviationLimit(j) => self.tune(|c| c.set_tune_deviation_limit(j, v)),
            Binding::TuneRestTime => self.tune(|c| c.set_tune_rest_time(v)),
            Binding::Alpha(j, i) => self.tune(|c| c.set_alpha(j, i, v)),
            Binding::Beta(j) => self.tune_gains(j, |g| g.beta = v),
            Binding::Kp(j) => self.tune_gains(j, |g| g.kp = v),
            Binding::Ki(j) => self.tune_gains(j, |g| g.ki = v),
            Binding::Kd(j) => self.tune_gains(j, |g| g.kd = v),
            Binding::TransitionTime(j) => self.tune(|c| c.set_transition_time(j, v)),
            Binding::UMin(i) => self.tune_limits(i, |l| l.u_min = limit_from_fmi(v)),
            Binding::UMax(i) => self.tune_limits(i, |l| l.u_max = limit_from_fmi(v)),
            Binding::RateMax(i) => self.tune_limits(i, |l| l.rate_max = limit_from_fmi(v)),
            Binding::Window(j) => {
                let mut cfg = self.cfg.clone().into_inner();
                cfg.channel[j].estimator.window = v;
                self.cfg = cfg
                    .validated()
                    .map_err(|e| err(format!("{} = {v}: {e}", Binding::Window(j).name())))?;
                self.rebuild = true;
                Ok(())
            }
            Binding::SamplePeriod => {
                let mut cfg = self.cfg.clone().into_inner();
                cfg.sample_period = v;
                if v == 0.0 && cfg.nominal_step.is_none() {
                    cfg.nominal_step = Some(self.cfg.design_period());
                }
                self.cfg = cfg
                    .validated()
                    .map_err(|e| err(format!("sample_period = {v}: {e}")))?;
                self.rebuild = true;
                Ok(())
            }
            _ => Err(err(format!("Real {vr} is not settable"))),
        }
    }

    fn get_integer(&mut self, vr: u32) -> ModelResult<i32> {
        match self.binding(vr) {
            Binding::BadSamples => {
                let _ = self.ensure_sample();
                Ok(self.ctrl.bad_samples() as i32)
            }
            Binding::Mode => Ok(mode_code(self.ctrl.mode())),
            b @ (Binding::TuneStatus | Binding::TuneOrder(_)) => {
                let _ = self.ensure_sample();
                Ok(self.tune_integer(b).unwrap_or(0))
            }
            _ => Err(err(format!("no Integer variable {vr}"))),
        }
    }

    fn set_integer(&mut self, vr: u32, v: i32) -> ModelResult<()> {
        match self.binding(vr) {
            Binding::Mode => {
                let mode = mode_from_code(v).ok_or_else(|| {
                    err(format!(
                        "mode = {v}: allowed 0 (automatic), 1 (manual), 2 (classical PID), 3 (tune)"
                    ))
                })?;
                self.set_mode(mode)
            }
            _ => Err(err(format!("Integer {vr} is not settable"))),
        }
    }

    fn get_boolean(&mut self, vr: u32) -> ModelResult<bool> {
        match self.binding(vr) {
            Binding::TuneApply => Ok(self.ctrl.tune_settings().apply),
            Binding::URunaway(i) => {
                let _ = self.ensure_sample();
                Ok(self.ctrl.runaway(i).is_some())
            }
            _ => Err(err(format!("no Boolean variable {vr}"))),
        }
    }

    fn set_boolean(&mut self, vr: u32, v: bool) -> ModelResult<()> {
        match self.binding(vr) {
            Binding::TuneApply => self.tune(|c| {
                c.set_tune_apply(v);
                Ok(())
            }),
            _ => Err(err(format!("Boolean {vr} is not settable"))),
        }
    }

    fn do_step(&mut self, current_time: f64, step: f64) -> ModelResult<()> {
        if self.cfg.sample_period == 0.0 && !self.warned_step {
            let nominal = self.cfg.design_period();
            if (step - nominal).abs() > 1e-6 * nominal {
                self.warned_step = true;
                self.logger.log_fmt(
                    LogStatus::Warning,
                    "logController",
                    format_args!("communication step {step} s differs from the nominal step {nominal} s the estimators are designed for (sample_period = 0); set sample_period > 0 for variable steps"),
                );
            }
        }
        // Every sampling instant inside the step is computed: refuse steps that would take
        // unbounded time (and counts that f64 cannot step through exactly).
        let sp = self.cfg.sample_period;
        const MAX_SAMPLES_PER_STEP: f64 = 1e7;
        if sp > 0.0 && step / sp > MAX_SAMPLES_PER_STEP {
            return Err(ModelError::Error(format!(
                "communication step {step:e} s spans more than {MAX_SAMPLES_PER_STEP:e} sampling periods of {sp} s"
            )));
        }
        if sp > 0.0 && ((current_time + step - self.data.start_time) / sp).abs() > 4.5e15 {
            return Err(ModelError::Error(format!(
                "time {current_time:e} s is beyond 4.5e15 sampling periods of {sp} s from the start: sampling instants cannot be told apart"
            )));
        }
        self.data.time = current_time;
        self.ensure_sample().map_err(ModelError::Error)?;
        let end = current_time + step;
        self.sample_inside(current_time, end)?;
        self.data.time = end;
        self.tune_after_step();
        self.runaway_after_step();
        Ok(())
    }

    fn save_state(&self, out: &mut Vec<u8>) {
        self.encode(out);
    }

    fn restore_state(&mut self, bytes: &[u8]) -> ModelResult<()> {
        let mut d = match self.decoded.take() {
            Some(d) => d,
            None => Box::new((
                0,
                self.data.clone(),
                fmu_state::Taken {
                    at: None,
                    redo: false,
                },
                self.ctrl.tunables().clone(),
                self.ctrl.state().clone(),
            )),
        };
        let res = self.restore_decoded(bytes, &mut d);
        self.decoded = Some(d);
        res.map_err(|e| err(format!("controller state: {e}")))
    }
}

impl ControllerFmu {
    /// fmi2SetFMUstate: decode into `d`, then take it in place, or, when it was saved with
    /// other windows or another sample period, into an instance rebuilt for them.
    fn restore_decoded(&mut self, bytes: &[u8], d: &mut fmu_state::Decoded) -> Result<(), String> {
        fmu_state::decode(bytes, d)?;
        let Some(saved) = self.other_structure(d) else {
            // The common case (a master rolling back a step): the taps, the moment fit and the
            // stability report are those of this instance already.
            return self.take(d);
        };
        let mut cfg = self.cfg.clone().into_inner();
        if saved.windows.len() != cfg.m() {
            return Err("windows of another number of channels".into());
        }
        for (c, win) in cfg.channel.iter_mut().zip(&saved.windows) {
            c.estimator.window = *win;
        }
        cfg.sample_period = saved.sample_period;
        // A saved state is untrusted bytes: its windows and period are checked as a host's are.
        let cfg = cfg.validated().map_err(|e| e.to_string())?;
        let margins = stability::report(&cfg);
        let mut next =
            ControllerFmu::build(cfg, self.config_text.clone(), self.logger.clone(), &margins)
                .map_err(|e| e.message().to_string())?;
        next.take(d)?;
        next.warned_step = self.warned_step;
        *self = next;
        Ok(())
    }

    /// Rebuild the controller after a structural setting changed (before initialisation),
    /// keeping the tunables set (the tracking times follow the new windows).
    fn restructure(&mut self, cfg: Validated) -> ModelResult<()> {
        let mut fresh =
            modelfree_core::controller::Controller::from_validated(&cfg).map_err(err)?;
        let mut tunables = self.ctrl.tunables().clone();
        tunables
            .tracking_time
            .clone_from(&fresh.tunables().tracking_time);
        fresh.set_tunables(&tunables).map_err(err)?;
        self.r_max = stability::report(&cfg).iter().map(|r| r.r_max).collect();
        self.data.before = fresh.new_undo();
        self.data.structure = Structure::of(&cfg);
        self.ctrl = fresh;
        self.cfg = cfg;
        Ok(())
    }
}
