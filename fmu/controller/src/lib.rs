//! The controller FMU: the model-free controller of `modelfree-core` behind the generic FMI 2.0
//! co-simulation layer of `fmi2-slave`, with its variable table from `modelDescription/`.
//!
//! The configuration is read at instantiation from `resources/config.toml`; the GUID is derived
//! from it (through the model description it produces) and checked against the host's.
//!
//! Timing. Sampling instants are the multiples of `sample_period` from the start time (every
//! communication point when `sample_period` = 0). `u` has direct feedthrough: reading an output
//! at a sampling instant takes the sample from the inputs set so far; setting inputs again at the
//! same instant and reading again redoes that sample (the controller state is restored first), so
//! a sample is never pushed twice. `fmi2DoStep` takes the sample at its start if nobody read an
//! output (plain "step, then read" order), samples the instants strictly inside the step with the
//! inputs held, and leaves the sample at the step's end to the next read or step. Between
//! sampling instants every output holds.

use std::sync::Arc;

use fmi2_slave::model_description::controller::{
    controller_model, limit_from_fmi, limit_to_fmi, mode_code, mode_from_code, Binding,
    ControllerModel, LOG_CATEGORIES,
};
use fmi2_slave::model_description::{
    guid_for, write_documentation_html, write_model_description, DocSection, VariableTable,
};
use fmi2_slave::{InstantiateContext, LogStatus, Logger, Model, ModelError, ModelResult};
use modelfree_core::controller::config::channel_label;
use modelfree_core::controller::{
    stability, Checkpoint, Controller, ControllerConfig, ControllerError, Gains, Limits,
    ReferenceSource, Sample, StepStatus,
};

mod package;
pub use package::{controller_fmu_bytes, package_controller};

/// Name of the configuration file in the FMU's resources/.
pub const CONFIG_FILE: &str = "config.toml";
const STATE_VERSION: f64 = 1.0;

/// Everything derived from one configuration that the FMU and the packager share.
pub struct Description {
    /// Variable table and model info.
    pub model: ControllerModel,
    /// GUID derived from the model description (hence from the configuration and the build).
    pub guid: String,
}

/// The model description data of a configuration (one source of truth for XML and dispatch).
pub fn describe(cfg: &ControllerConfig) -> Description {
    let mut model = controller_model(cfg);
    model.info.log_categories = fmi2_slave::log_categories::<ControllerFmu>()
        .into_iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    let guid = guid_for(&model.info, &model.table);
    Description { model, guid }
}

/// modelDescription.xml for a configuration.
pub fn model_description_xml(cfg: &ControllerConfig) -> String {
    let d = describe(cfg);
    write_model_description(&d.model.info, &d.model.table, &d.guid)
}

/// `x` rounded to `digits` significant digits, printed without trailing zeros (0.045, 24.4949,
/// 1543, 0): reports show what is meaningful, not a fixed number of decimals.
fn sig(x: f64, digits: usize) -> String {
    if !x.is_finite() || x == 0.0 {
        return format!("{x}");
    }
    let rounded: f64 = format!("{:.*e}", digits.saturating_sub(1), x)
        .parse()
        .unwrap_or(x);
    if (1e-4..1e7).contains(&rounded.abs()) {
        format!("{rounded}")
    } else {
        format!("{rounded:e}")
    }
}

/// The settings report shared by `modelfree check` and documentation/index.html.
pub fn settings_report(cfg: &ControllerConfig) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let ts = cfg.design_period();
    let _ = writeln!(o, "controller {}: m = {}, Ts = {ts} s (sample_period = {}), F form = {:?}, error from {:?}, reference {:?}, anti-windup {:?}", cfg.name, cfg.m(), cfg.sample_period, cfg.f_form, cfg.error_from, cfg.reference, cfg.anti_windup);
    let margins = stability::report(cfg);
    for (j, c) in cfg.channel.iter().enumerate() {
        let spec = c.estimator.spec(c.order).expect("validated configuration");
        let est =
            modelfree_core::estimator::Estimator::new(&spec, ts).expect("validated configuration");
        let taps = est.taps(c.order);
        let mg = &margins[j];
        let theta = modelfree_core::estimator::Kernel::new(spec.kernel, spec.max_order, ts)
            .map(|k| k.theta())
            .unwrap_or(f64::NAN);
        let _ = writeln!(
            o,
            "{}: n = {}, Kp = {}, Ki = {}, Kd = {}; estimator kappa = {}, mu = {}, N = {}, theta = {}, window = {} s ({} taps, {:?}, {:?}{}): delay {} s, cutoff {} rad/s, noise gain {}, exact to degree {}",
            channel_label(cfg, j),
            c.order,
            c.kp,
            c.ki,
            c.kd,
            spec.kernel.kappa,
            spec.kernel.mu,
            spec.kernel.n_trunc,
            sig(theta, 6),
            c.estimator.window,
            est.len(),
            spec.rule,
            spec.correction,
            if est.uses_sliding_moments() { ", sliding moments" } else { "" },
            sig(taps.delay(), 6),
            sig(taps.cutoff(), 6),
            sig(taps.noise_gain(), 5),
            taps.degree_of_exactness()
        );
        let _ = writeln!(
            o,
            "  stability: F loop stable for alpha_true/alpha < r_max = {} (true gain below {}){}",
            sig(mg.r_max, 4),
            sig(mg.max_plant_gain, 4),
            match (mg.expected_ratio, mg.margin) {
                (Some(r), Some(m)) =>
                    format!("; expected ratio {}, margin x{}", sig(r, 4), sig(m, 3)),
                _ => String::new(),
            }
        );
        if let Some(w) = &mg.warning {
            let _ = writeln!(o, "  WARNING: {w}");
        }
    }
    o
}

/// documentation/index.html for a configuration.
pub fn documentation_html(cfg: &ControllerConfig, config_text: &str) -> String {
    let d = describe(cfg);
    write_documentation_html(
        &d.model.info,
        &d.model.table,
        &[
            DocSection::text(
                "What this FMU does",
                "Model-free control (Fliess & Join): an intelligent PID on the ultra-local model y^(n) = F + alpha u + beta, \
                 F re-estimated at every sample from algebraic estimates of the derivatives of the measured outputs.\n\n\
                 Timing: u has direct feedthrough. At a sampling instant, reading an output takes the sample from the inputs set so far; \
                 setting inputs again at the same instant redoes the sample (never pushes it twice). fmi2DoStep takes the sample at its \
                 start if no output was read. With sample_period > 0 the instants strictly inside a step are sampled with the inputs \
                 held and u holds between instants; with sample_period = 0 every communication point is a sampling instant and the \
                 estimators are designed for the nominal step.\n\n\
                 Measurements y that are NaN or infinite are not pushed into the estimators: u is held, bad_samples counts them, and \
                 fmi2DoStep returns fmi2Error after bad_sample_limit consecutive ones. mode: 0 automatic, 1 manual (u = u_manual, \
                 bumpless both ways), 2 classical PID (F = 0, no feedforward).",
            ),
            DocSection::preformatted("Settings", &settings_report(cfg)),
            DocSection::preformatted("Configuration (resources/config.toml)", config_text),
        ],
    )
}

/// Input values held between sampling instants: six blocks of m values (y, y_ref, dy_ref,
/// ddy_ref, setpoint, u_applied) in one vector, so that remembering and comparing them is one
/// pass.
#[derive(Clone, Debug)]
struct Inputs {
    m: usize,
    v: Vec<f64>,
}

impl Inputs {
    const BLOCKS: usize = 6;

    fn block(&self, k: usize) -> &[f64] {
        &self.v[k * self.m..(k + 1) * self.m]
    }
    fn y(&self) -> &[f64] {
        self.block(0)
    }
    fn y_ref(&self) -> &[f64] {
        self.block(1)
    }
    fn dy_ref(&self) -> &[f64] {
        self.block(2)
    }
    fn ddy_ref(&self) -> &[f64] {
        self.block(3)
    }
    fn setpoint(&self) -> &[f64] {
        self.block(4)
    }
    fn u_applied(&self) -> &[f64] {
        self.block(5)
    }

    /// Position in `v` of an input binding (None for anything else).
    fn slot(&self, b: Binding) -> Option<usize> {
        let (k, j) = match b {
            Binding::Y(j) => (0, j),
            Binding::YRef(j) => (1, j),
            Binding::DyRef(j) => (2, j),
            Binding::DdyRef(j) => (3, j),
            Binding::Setpoint(j) => (4, j),
            Binding::UApplied(i) => (5, i),
            _ => return None,
        };
        Some(k * self.m + j)
    }
}

/// The controller FMU instance.
pub struct ControllerFmu {
    cfg: ControllerConfig,
    config_text: Arc<str>,
    model: ControllerModel,
    ctrl: Controller,
    /// What the sample of the current instant changed (to redo it): O(m·k), not a state copy.
    checkpoint: Checkpoint,
    inputs: Inputs,
    logger: Logger,
    start_time: f64,
    time: f64,
    /// Instant of the sample last taken, and whether inputs changed since.
    sampled_at: Option<f64>,
    dirty: bool,
    /// The inputs the last sample used, to tell a real change from a change undone.
    sampled_inputs: Vec<f64>,
    /// The tunables the last sample used, recorded when the first one changes after it.
    sampled_tunables: Vec<f64>,
    tuned: bool,
    /// A restored FMU state had a change pending: redo the sample whatever the inputs.
    force_redo: bool,
    sig_scratch: Vec<f64>,
    r_max: Vec<f64>,
    /// Structural settings changed before initialisation (window, sample_period).
    rebuild: bool,
    warned_step: bool,
    failure: Option<String>,
    /// Words of the controller's part of an FMU state, and of the whole state: fixed by the
    /// configuration, measured from a real save at build.
    ctrl_words: usize,
    state_words: usize,
    /// Room to decode a state into, taken at the first fmi2SetFMUstate (an instance that is
    /// never rolled back does not carry it); later restores allocate nothing.
    words_scratch: Vec<f64>,
}

fn err(e: impl std::fmt::Display) -> ModelError {
    ModelError::Error(e.to_string())
}

impl ControllerFmu {
    /// The instance for a validated configuration; `margins` is its stability report
    /// (computed by the caller, which decides whether to log its warnings).
    fn build(
        cfg: ControllerConfig,
        config_text: Arc<str>,
        logger: Logger,
        margins: &[stability::ChannelMargin],
    ) -> ModelResult<Self> {
        let ctrl = Controller::new(&cfg).map_err(|e| err(format!("{CONFIG_FILE}: {e}")))?;
        let m = cfg.m();
        let initial_ref = || cfg.channel.iter().map(|c| c.initial_reference);
        let inputs = Inputs {
            m,
            v: std::iter::repeat_n(0.0, m)
                .chain(initial_ref())
                .chain(std::iter::repeat_n(0.0, 2 * m))
                .chain(initial_ref())
                .chain(cfg.input.iter().map(|i| i.u0))
                .collect(),
        };
        debug_assert_eq!(inputs.v.len(), Inputs::BLOCKS * m);
        let r_max = margins.iter().map(|r| r.r_max).collect();
        let n_inputs = inputs.v.len();
        let mut fmu = ControllerFmu {
            model: describe(&cfg).model,
            checkpoint: ctrl.new_checkpoint(),
            ctrl,
            inputs,
            logger,
            start_time: 0.0,
            time: 0.0,
            sampled_at: None,
            dirty: false,
            sampled_inputs: vec![0.0; n_inputs],
            sampled_tunables: Vec::new(),
            tuned: false,
            force_redo: false,
            sig_scratch: Vec::new(),
            r_max,
            rebuild: false,
            warned_step: false,
            failure: None,
            ctrl_words: 0,
            state_words: 0,
            words_scratch: Vec::new(),
            cfg,
            config_text,
        };
        fmu.measure_state();
        // Room for the tunables' record, sized by the record itself (no allocation later).
        let mut t = Vec::new();
        fmu.tunables(&mut t);
        fmu.sig_scratch = Vec::with_capacity(t.len());
        fmu.sampled_tunables = t;
        Ok(fmu)
    }

    fn binding(&self, vr: u32) -> Binding {
        self.model.bindings[vr as usize]
    }

    fn is_sampling_instant(&self, t: f64) -> bool {
        let sp = self.cfg.sample_period;
        if sp == 0.0 {
            return true;
        }
        // Nearest whole number of periods; `as i64` rather than `round()`, which is a library
        // call on the x86-64 baseline (no SSE4.1). |q| < 4.5e15 (checked by do_step).
        let q = (t - self.start_time) / sp;
        let k = (q + 0.5f64.copysign(q)) as i64 as f64;
        (t - (self.start_time + k * sp)).abs() <= 1e-9 * t.abs().max(1.0)
    }

    /// Take (or redo) the sample of the current instant if it is a sampling instant.
    fn ensure_sample(&mut self) -> Result<(), String> {
        let t = self.time;
        // This instant's sample is taken and nothing was set since: the common case (every
        // output read after the first, and fmi2DoStep after a read). A failure is reported again.
        if !self.dirty && self.sampled_at == Some(t) {
            return self.failure.clone().map_or(Ok(()), Err);
        }
        if !self.is_sampling_instant(t) {
            return Ok(());
        }
        let same = |s: f64| (s - t).abs() <= 1e-9 * t.abs().max(1.0);
        let sampled_at = self.sampled_at;
        match sampled_at {
            Some(s) if same(s) && !self.changed_since_sample() => {
                self.dirty = false;
                return self.failure.clone().map_or(Ok(()), Err);
            }
            // Inputs or tunables changed since: undo that sample, keep its checkpoint.
            Some(s) if same(s) => self.ctrl.rollback(&self.checkpoint),
            _ => self.ctrl.save_checkpoint(&mut self.checkpoint),
        }
        self.sampled_at = Some(t);
        self.dirty = false;
        self.record_sample_inputs();
        self.sample(t)
    }

    /// Remember the inputs the sample about to be taken uses (tunables are remembered lazily,
    /// by the first change after it: see [`ControllerFmu::tune`]).
    fn record_sample_inputs(&mut self) {
        self.sampled_inputs.copy_from_slice(&self.inputs.v);
        self.tuned = false;
        self.force_redo = false;
    }

    /// Every tunable a sample depends on, in a fixed order. Reuses `out`'s capacity: no
    /// allocation once it is large enough.
    fn tunables(&self, out: &mut Vec<f64>) {
        out.clear();
        let c = &self.ctrl;
        out.extend_from_slice(c.alpha_requested());
        for j in 0..self.cfg.m() {
            let g = c.gains(j);
            let l = c.limits(j);
            out.extend_from_slice(&[
                g.kp,
                g.ki,
                g.kd,
                g.beta,
                c.transition_time(j),
                l.u_min,
                l.u_max,
                l.rate_max,
                c.manual(j),
            ]);
        }
        out.push(mode_code(c.mode()) as f64);
    }

    /// Whether anything a sample depends on differs, to the bit, from what the last sample used
    /// (a set that was undone, or set back to the same value, is no change).
    fn pending_change(&self, scratch: &mut Vec<f64>) -> bool {
        if !self.dirty {
            return false;
        }
        if self.force_redo {
            return true;
        }
        let differ =
            |a: &[f64], b: &[f64]| a.iter().zip(b).any(|(x, y)| x.to_bits() != y.to_bits());
        if differ(&self.inputs.v, &self.sampled_inputs) {
            return true;
        }
        if !self.tuned {
            return false;
        }
        self.tunables(scratch);
        differ(scratch, &self.sampled_tunables)
    }

    /// [`ControllerFmu::pending_change`], forgetting a change that was undone.
    fn changed_since_sample(&mut self) -> bool {
        let mut scratch = std::mem::take(&mut self.sig_scratch);
        let changed = self.pending_change(&mut scratch);
        self.sig_scratch = scratch;
        if !changed {
            self.dirty = false;
        }
        changed
    }

    fn sample(&mut self, t: f64) -> Result<(), String> {
        let inp = &self.inputs;
        let reference = match self.cfg.reference {
            ReferenceSource::External => modelfree_core::controller::Reference::External {
                y: inp.y_ref(),
                dy: inp.dy_ref(),
                ddy: inp.ddy_ref(),
            },
            ReferenceSource::Generator => {
                modelfree_core::controller::Reference::Setpoint(inp.setpoint())
            }
        };
        let s = Sample {
            t,
            y: inp.y(),
            reference,
            u_applied: if self.cfg.u_applied {
                Some(inp.u_applied())
            } else {
                None
            },
        };
        match self.ctrl.step(&s) {
            Ok(StepStatus::Ok) => {
                self.failure = None;
                Ok(())
            }
            Ok(StepStatus::BadSampleHeld) => {
                self.failure = None;
                self.logger.log_fmt(
                    LogStatus::Warning,
                    "logController",
                    format_args!(
                        "t = {t}: NaN or infinite measurement, u held ({} in a row)",
                        self.ctrl.bad_samples()
                    ),
                );
                Ok(())
            }
            Err(e) => {
                let msg = match e {
                    ControllerError::TooManyBadSamples { .. } => format!(
                        "t = {t}: {e} (bad_sample_limit = {})",
                        self.cfg.bad_sample_limit
                    ),
                    _ => format!("t = {t}: {e}"),
                };
                self.failure = Some(msg.clone());
                Err(msg)
            }
        }
    }

    fn set_input(&mut self, b: Binding, v: f64) {
        let Some(k) = self.inputs.slot(b) else {
            return;
        };
        let slot = &mut self.inputs.v[k];
        if slot.to_bits() != v.to_bits() {
            *slot = v;
            self.dirty = true;
        }
    }

    /// Apply a tunable change; the sample of the current instant is redone with it when an
    /// output is read again (tunables are not part of the checkpoint).
    fn tune(
        &mut self,
        f: impl Fn(&mut Controller) -> Result<(), ControllerError>,
    ) -> ModelResult<()> {
        if !self.tuned {
            // Until now the tunables are those the last sample used.
            let mut t = std::mem::take(&mut self.sampled_tunables);
            self.tunables(&mut t);
            self.sampled_tunables = t;
            self.tuned = true;
        }
        f(&mut self.ctrl).map_err(err)?;
        self.dirty = true;
        Ok(())
    }

    /// Change one gain of channel j.
    fn tune_gains(&mut self, j: usize, f: impl Fn(&mut Gains)) -> ModelResult<()> {
        self.tune(|c| {
            let mut g = c.gains(j);
            f(&mut g);
            c.set_gains(j, g)
        })
    }

    /// Change one limit of input i.
    fn tune_limits(&mut self, i: usize, f: impl Fn(&mut Limits)) -> ModelResult<()> {
        self.tune(|c| {
            let mut l = c.limits(i);
            f(&mut l);
            c.set_limits(i, l)
        })
    }

    /// Rebuild the controller after a structural setting changed (before initialisation).
    fn restructure(&mut self, cfg: ControllerConfig) -> ModelResult<()> {
        let mut fresh = Controller::new(&cfg).map_err(err)?;
        // Keep the tunables already set.
        for j in 0..cfg.m() {
            fresh.set_gains(j, self.ctrl.gains(j)).map_err(err)?;
            fresh.set_limits(j, self.ctrl.limits(j)).map_err(err)?;
            fresh
                .set_transition_time(j, self.ctrl.transition_time(j))
                .map_err(err)?;
            fresh.set_manual(j, self.ctrl.manual(j)).map_err(err)?;
            for i in 0..cfg.m() {
                fresh
                    .set_alpha(j, i, self.ctrl.alpha_requested()[j * cfg.m() + i])
                    .map_err(err)?;
            }
        }
        fresh.set_mode(self.ctrl.mode());
        self.r_max = stability::report(&cfg).iter().map(|r| r.r_max).collect();
        self.checkpoint = fresh.new_checkpoint();
        self.ctrl = fresh;
        self.cfg = cfg;
        self.measure_state();
        Ok(())
    }

    /// Record the FMU state's word counts for the controller as now built (at build, and
    /// again when a window or the sample period changed the structure).
    fn measure_state(&mut self) {
        let mut w = Vec::new();
        self.ctrl.save_state(&mut w);
        self.ctrl_words = w.len();
        self.state_words = self.words().len();
    }

    fn words(&self) -> Vec<f64> {
        // Sized once: no regrowth.
        let mut w = Vec::with_capacity(self.state_words);
        w.extend_from_slice(&[
            STATE_VERSION,
            self.start_time,
            self.time,
            self.sampled_at.unwrap_or(f64::NAN),
            // Serialise whether a real change is pending, not the raw flag; without a sample
            // at the current instant there is nothing to redo.
            (self.sampled_at.is_some() && self.pending_change(&mut Vec::new())) as u8 as f64,
            self.cfg.sample_period,
        ]);
        w.extend_from_slice(&self.inputs.v);
        w.extend(self.cfg.channel.iter().map(|c| c.estimator.window));
        self.ctrl.save_state(&mut w);
        self.checkpoint.save(&mut w);
        w
    }

    /// Take the state `w` (from [`ControllerFmu::words`] of an instance with this one's
    /// structure: windows and sample period); on failure nothing changes.
    fn apply_words(&mut self, w: &[f64]) -> ModelResult<()> {
        let m = self.cfg.m();
        let head = 6 + Inputs::BLOCKS * m + m;
        let rest = &w[head..];
        let n = self.ctrl_words;
        let mismatch = || err("controller state: does not match this configuration");
        // Atomic: the undo record is checked, then the controller restored (itself atomic),
        // then the record copied, which can no longer fail.
        if rest.len() < n || self.checkpoint.check(&rest[n..]) != Some(rest.len() - n) {
            return Err(mismatch());
        }
        self.ctrl.restore_state(&rest[..n]).map_err(err)?;
        let restored = self.checkpoint.restore(&rest[n..]);
        debug_assert!(restored.is_some(), "checked above");
        self.start_time = w[1];
        self.time = w[2];
        self.sampled_at = if w[3].is_nan() { None } else { Some(w[3]) };
        self.dirty = w[4] != 0.0;
        self.inputs.v.copy_from_slice(&w[6..6 + Inputs::BLOCKS * m]);
        // With no change pending the restored inputs are those of the restored sample.
        self.record_sample_inputs();
        self.force_redo = self.dirty;
        self.failure = None;
        Ok(())
    }
}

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
        let cfg = ControllerConfig::from_toml(&text)
            .map_err(|e| err(format!("resources/{CONFIG_FILE}: {e}")))?;
        let d = describe(&cfg);
        if d.guid != ctx.guid {
            return Err(err(format!(
                "GUID mismatch: the host passed {}, resources/{CONFIG_FILE} and this binary give {} (the configuration or the binary is not the one this modelDescription.xml was made from)",
                ctx.guid, d.guid
            )));
        }
        let margins = stability::report(&cfg);
        for w in margins.iter().filter_map(|r| r.warning.as_deref()) {
            ctx.logger.log(LogStatus::Warning, "logController", w);
        }
        Self::build(cfg, Arc::from(text), ctx.logger.clone(), &margins)
    }

    fn variables(&self) -> &VariableTable {
        &self.model.table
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
        self.inputs.slot(self.binding(vr))
    }

    fn input_cells(&mut self) -> &mut [f64] {
        &mut self.inputs.v
    }

    fn inputs_written(&mut self) {
        self.dirty = true;
    }

    fn setup_experiment(
        &mut self,
        start_time: f64,
        _stop: Option<f64>,
        _tol: Option<f64>,
    ) -> ModelResult<()> {
        self.start_time = start_time;
        self.time = start_time;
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
        );
        if is_output {
            // A failed sample leaves the outputs holding; doStep reports the failure.
            let _ = self.ensure_sample();
        }
        let c = &self.ctrl;
        let inp = &self.inputs;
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
            Binding::BadSamples | Binding::Mode => f64::NAN, // Integer variables: the layer never asks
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
                let mut cfg = self.cfg.clone();
                cfg.channel[j].estimator.window = v;
                cfg.validate()
                    .map_err(|e| err(format!("window[{}] = {v}: {e}", j + 1)))?;
                self.cfg = cfg;
                self.rebuild = true;
                Ok(())
            }
            Binding::SamplePeriod => {
                let mut cfg = self.cfg.clone();
                cfg.sample_period = v;
                if v == 0.0 && cfg.nominal_step.is_none() {
                    cfg.nominal_step = Some(self.cfg.design_period());
                }
                cfg.validate()
                    .map_err(|e| err(format!("sample_period = {v}: {e}")))?;
                self.cfg = cfg;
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
            _ => Err(err(format!("no Integer variable {vr}"))),
        }
    }

    fn set_integer(&mut self, vr: u32, v: i32) -> ModelResult<()> {
        match self.binding(vr) {
            Binding::Mode => {
                let mode = mode_from_code(v).ok_or_else(|| {
                    err(format!(
                        "mode = {v}: allowed 0 (automatic), 1 (manual), 2 (classical PID)"
                    ))
                })?;
                self.tune(|c| {
                    c.set_mode(mode);
                    Ok(())
                })
            }
            _ => Err(err(format!("Integer {vr} is not settable"))),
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
        if sp > 0.0 && ((current_time + step - self.start_time) / sp).abs() > 4.5e15 {
            return Err(ModelError::Error(format!(
                "time {current_time:e} s is beyond 4.5e15 sampling periods of {sp} s from the start: sampling instants cannot be told apart"
            )));
        }
        self.time = current_time;
        self.ensure_sample().map_err(ModelError::Error)?;
        let end = current_time + step;
        if sp > 0.0 {
            // floor() is a library call on the x86-64 baseline; |q| < 4.5e15 (checked above),
            // so the truncation through i64 is exact.
            let q = (current_time - self.start_time) / sp;
            let t = q as i64 as f64;
            let mut k = if t > q { t - 1.0 } else { t } + 1.0;
            for _ in 0..(MAX_SAMPLES_PER_STEP as usize + 2) {
                let tk = self.start_time + k * sp;
                if tk >= end - 1e-9 * end.abs().max(1.0) {
                    break;
                }
                if tk > current_time + 1e-9 * current_time.abs().max(1.0) {
                    self.time = tk;
                    self.ctrl.save_checkpoint(&mut self.checkpoint);
                    self.sampled_at = Some(tk);
                    self.dirty = false;
                    self.sample(tk).map_err(ModelError::Error)?;
                }
                k += 1.0;
            }
        }
        self.time = end;
        Ok(())
    }

    fn save_state(&self, out: &mut Vec<u8>) {
        for w in self.words() {
            out.extend_from_slice(&w.to_le_bytes());
        }
    }

    fn restore_state(&mut self, bytes: &[u8]) -> ModelResult<()> {
        if !bytes.len().is_multiple_of(8) {
            return Err(err(
                "controller state: length is not a whole number of words",
            ));
        }
        let mut w = std::mem::take(&mut self.words_scratch);
        w.clear();
        w.reserve_exact(self.state_words.max(bytes.len() / 8));
        w.extend(
            (bytes.chunks_exact(8)).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))),
        );
        let res = self.restore_words(&w);
        self.words_scratch = w;
        res
    }
}

impl ControllerFmu {
    /// fmi2SetFMUstate on the decoded words.
    fn restore_words(&mut self, w: &[f64]) -> ModelResult<()> {
        let m = self.cfg.m();
        let head = 6 + Inputs::BLOCKS * m + m;
        if w.len() < head || w[0] != STATE_VERSION {
            return Err(err("controller state: unknown version or truncated"));
        }
        let windows = &w[6 + Inputs::BLOCKS * m..head];
        let same_structure = !self.rebuild
            && w[5].to_bits() == self.cfg.sample_period.to_bits()
            && (self.cfg.channel.iter())
                .zip(windows)
                .all(|(c, win)| c.estimator.window.to_bits() == win.to_bits());
        if same_structure {
            // The common case (a master rolling back a step): the taps, the moment fit and the
            // stability report are those of this instance already; only the dynamic state and
            // the tunables are copied in.
            return self.apply_words(w);
        }
        // Windows or sample period differ from this instance's: rebuild for the saved ones.
        let mut cfg = self.cfg.clone();
        for (c, win) in cfg.channel.iter_mut().zip(windows) {
            c.estimator.window = *win;
        }
        cfg.sample_period = w[5];
        let margins = stability::report(&cfg);
        let mut next =
            ControllerFmu::build(cfg, self.config_text.clone(), self.logger.clone(), &margins)?;
        next.apply_words(w)?;
        next.warned_step = self.warned_step;
        *self = next;
        Ok(())
    }
}

fmi2_slave::export_fmi2!(crate::ControllerFmu);
