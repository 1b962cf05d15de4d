//! The controller configuration: one serde structure (TOML on disk), validated with errors that
//! name the key, the value and what is allowed. This is the single source of truth for the
//! schema; the FMU's variable table and documentation are derived from it.

use crate::estimator::{Correction, EstimatorSpec, KernelSpec, Rule, Theta, Window};
use crate::tune::Setting;
use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

mod error;
mod validated;
#[cfg(feature = "std")]
use error::toml_error;
pub use error::ConfigError;
pub use validated::Validated;

/// Most taps the estimator windows of one configuration may have, per window and in total over
/// the channels. Design cost is linear in the taps (kernels, estimators, and the stability
/// margin by FFT); at this size the largest accepted design is checked and instantiated in
/// well under a second (reports/performance/design.md). A window of more taps is refused
/// with its key, its taps and this limit.
pub const MAX_TAPS: usize = 20_000;

/// How the unknown term F of the ultra-local model is estimated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FForm {
    /// The paper's F(k) = [y^(n)]_e(k) - α u(k-1) - β.
    #[default]
    Derivative,
    /// Fliess & Join 2013: α·u smoothed by the window that differentiates y, so both are aligned.
    Integral,
}

/// Which output the tracking error is computed from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ErrorFrom {
    /// The raw measurement y.
    #[default]
    Raw,
    /// The denoised output y_f (the estimator's order-0 output), as the paper does for the tanks.
    Denoised,
}

/// Where the reference trajectory y* and its derivatives come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceSource {
    /// Given from outside at every sample: y_ref, dy_ref, ddy_ref.
    #[default]
    External,
    /// Built-in generator: smooth transitions to a setpoint, derivatives exact.
    Generator,
}

/// Anti-windup strategy for the integral terms.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum AntiWindup {
    /// No protection.
    None,
    /// Freeze an integrator while the inputs it drives are saturated in the direction it pushes.
    #[default]
    Conditional,
    /// Feed the saturation excess back into the integrator with tracking time `tracking_time`.
    BackCalculation,
}

/// Operating mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Intelligent PID (model-free control).
    #[default]
    Automatic,
    /// u follows the manual value; the controller keeps estimating for a bumpless return.
    Manual,
    /// Classical PID: F ≡ 0 and no feedforward of y*^(n), for side-by-side studies.
    ClassicalPid,
    /// Identification experiment ([`crate::tune`]): from manual, u excited around the held
    /// value, then back to manual with a proposal. Entered at run time only.
    Tune,
}

/// Derivative estimator of one output channel.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorConfig {
    /// Window length T (s).
    pub window: f64,
    /// κ: weight exponent at the newest end (default: the paper's kernel, κ = n).
    pub kappa: Option<f64>,
    /// μ: weight exponent at the oldest end (default: μ = n).
    pub mu: Option<f64>,
    /// N: truncation order (default 0).
    #[serde(rename = "N", default)]
    pub n_trunc: usize,
    /// Evaluation point: "minimal_delay" (default), "delay_free", or a number in [-1, 1].
    #[serde(default)]
    pub theta: Option<ThetaConfig>,
    /// Quadrature rule (default mid_point).
    #[serde(default = "default_rule")]
    pub rule: Rule,
    /// Discretisation correction (default moments).
    #[serde(default = "default_correction")]
    pub correction: Correction,
}

/// θ in the configuration: a keyword or a number.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ThetaConfig {
    /// "minimal_delay" or "delay_free".
    Named(String),
    /// θ in [-1, 1].
    Value(f64),
}

fn default_rule() -> Rule {
    Rule::MidPoint
}
fn default_correction() -> Correction {
    Correction::Moments
}
fn default_order() -> usize {
    1
}
fn neg_inf() -> f64 {
    f64::NEG_INFINITY
}
fn pos_inf() -> f64 {
    f64::INFINITY
}
fn default_bad_limit() -> u32 {
    10
}
fn default_transition() -> f64 {
    1.0
}
fn default_margin() -> f64 {
    2.0
}
fn default_tune_margin() -> f64 {
    3.0
}

/// One output channel j: its ultra-local model order, offset, gains, estimator and reference.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelConfig {
    /// Channel name (used in documentation only).
    #[serde(default)]
    pub name: String,
    /// n_j: order of the ultra-local model y^(n) = F + α u + β (1 or 2).
    #[serde(default = "default_order")]
    pub order: usize,
    /// β_j: offset of the ultra-local model (nonzero only when u enters nonlinearly).
    #[serde(default)]
    pub beta: f64,
    /// K_P: proportional gain (1/s^n).
    #[serde(rename = "Kp", default)]
    pub kp: f64,
    /// K_I: integral gain (1/s^(n+1)).
    #[serde(rename = "Ki", default)]
    pub ki: f64,
    /// K_D: derivative gain (1/s^(n-1)).
    #[serde(rename = "Kd", default)]
    pub kd: f64,
    /// Back-calculation tracking time T_t (s); default: the estimator window.
    pub tracking_time: Option<f64>,
    /// Derivative estimator.
    pub estimator: EstimatorConfig,
    /// Transition time (s) of the built-in reference generator.
    #[serde(default = "default_transition")]
    pub transition_time: f64,
    /// Initial setpoint / reference value.
    #[serde(default)]
    pub initial_reference: f64,
    /// Expected true control gain of this channel (optional): enables the margin warning.
    pub expected_plant_gain: Option<f64>,
    /// Closed-loop time constant τ (s) the tuner places the gains at (default: what Kp, Kd imply).
    pub tune_time_constant: Option<f64>,
    /// Largest move of the denoised y_j from its start (units of y) the experiment may cause:
    /// beyond it, it stops with u back at its held value (default: no limit).
    pub tune_deviation_limit: Option<f64>,
    /// θ_j: the plant's dead time (s) as this channel sees it (what `modelfree tune` measured):
    /// the F-loop margin r_max includes it as extra loop lag (default: none).
    pub dead_time: Option<f64>,
}

/// One control input i: limits and start value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputConfig {
    /// Input name (used in documentation only).
    #[serde(default)]
    pub name: String,
    /// u_min: lower limit of u_i.
    #[serde(default = "neg_inf")]
    pub u_min: f64,
    /// u_max: upper limit of u_i.
    #[serde(default = "pos_inf")]
    pub u_max: f64,
    /// Largest rate of change of u_i (units/s); infinite = none.
    #[serde(default = "pos_inf")]
    pub rate_max: f64,
    /// Initial value u_i(0).
    #[serde(default)]
    pub u0: f64,
    /// Size of the tuner's excitation of u_i (units of u; default: 5 % of [u_min, u_max], else 1).
    pub tune_amplitude: Option<f64>,
}

impl InputConfig {
    /// `tune_amplitude`, or its default.
    pub fn tune_amplitude_or_default(&self) -> f64 {
        self.tune_amplitude.unwrap_or_else(|| {
            let range = self.u_max - self.u_min;
            if range.is_finite() {
                0.05 * range
            } else {
                1.0
            }
        })
    }
}

/// The whole controller configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// Name; the FMU's model identifier is derived from it.
    pub name: String,
    /// Free-text description.
    #[serde(default)]
    pub description: String,
    /// Ts (s): sampling period; 0 = sample at every communication point (then `nominal_step` is
    /// the period the estimators are designed for).
    pub sample_period: f64,
    /// Communication step (s) the host is expected to use; default = sample_period.
    pub nominal_step: Option<f64>,
    /// α: m×m control-gain matrix of the ultra-local model, row j = output channel.
    pub alpha: Vec<Vec<f64>>,
    /// Form of the F estimate.
    #[serde(default)]
    pub f_form: FForm,
    /// Error computed from the raw or denoised output.
    #[serde(default)]
    pub error_from: ErrorFrom,
    /// Reference source.
    #[serde(default)]
    pub reference: ReferenceSource,
    /// Anti-windup strategy.
    #[serde(default)]
    pub anti_windup: AntiWindup,
    /// Whether `u_applied` inputs exist (F computed from what the plant really received).
    #[serde(default)]
    pub u_applied: bool,
    /// Initial mode.
    #[serde(default)]
    pub mode: Mode,
    /// Consecutive bad (NaN/inf) samples tolerated before an error is reported.
    #[serde(default = "default_bad_limit")]
    pub bad_sample_limit: u32,
    /// Warn when the F-loop gain margin (r_max over the expected gain ratio) is below this.
    #[serde(default = "default_margin")]
    pub margin_warning: f64,
    /// F-loop gain margin (×, r_max over α_true/α) at which the tuner proposes α; it keeps at
    /// least `margin_warning`. ×3 by default: the tracking optimum of reports/tuning's margin
    /// sweep lies at ×3–×4 on every plant there, ×2 leaves the F loop lightly damped.
    #[serde(default = "default_tune_margin")]
    pub tune_margin: f64,
    /// Longest time (s) the tune experiment holds u waiting for every y to be still before it
    /// refuses ("not at rest"); unset: as long as the experiment itself.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tune_rest_time: Option<f64>,
    /// Output channels j = 1..m.
    pub channel: Vec<ChannelConfig>,
    /// Control inputs i = 1..m.
    pub input: Vec<InputConfig>,
}

fn finite(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::new(key, v, "must be a finite number"))
    }
}

impl EstimatorConfig {
    /// The estimator this channel runs, for a model of order n.
    pub fn spec(&self, n: usize) -> Result<EstimatorSpec, ConfigError> {
        let theta = match &self.theta {
            None => Theta::MinimalDelay,
            Some(ThetaConfig::Named(s)) if s == "minimal_delay" => Theta::MinimalDelay,
            Some(ThetaConfig::Named(s)) if s == "delay_free" => Theta::DelayFree,
            Some(ThetaConfig::Named(s)) => {
                return Err(ConfigError::new(
                    "theta",
                    s,
                    "\"minimal_delay\", \"delay_free\" or a number in [-1, 1]",
                ))
            }
            Some(ThetaConfig::Value(v)) => Theta::Given(*v),
        };
        Ok(EstimatorSpec {
            kernel: KernelSpec {
                kappa: self.kappa.unwrap_or(n as f64),
                mu: self.mu.unwrap_or(n as f64),
                n_trunc: self.n_trunc,
                theta,
                window: Window::Length(self.window),
            },
            max_order: n,
            rule: self.rule,
            correction: self.correction,
            evaluation: Default::default(),
        })
    }
}

/// "channel 2" or "channel 2 (x2)": how reports and documentation name an output channel.
pub fn channel_label(cfg: &ControllerConfig, j: usize) -> String {
    label("channel", j, &cfg.channel[j].name)
}

/// "input 1" or "input 1 (u1)": how reports and documentation name a control input.
pub fn input_label(cfg: &ControllerConfig, i: usize) -> String {
    label("input", i, &cfg.input[i].name)
}

fn label(kind: &str, index: usize, name: &str) -> String {
    if name.is_empty() {
        format!("{kind} {}", index + 1)
    } else {
        format!("{kind} {} ({name})", index + 1)
    }
}

impl ControllerConfig {
    /// Number of channels m.
    pub fn m(&self) -> usize {
        self.channel.len()
    }

    /// The margin (×) the tuner's α keeps against r_max: `tune_margin`, and never less than
    /// `margin_warning`, so that `modelfree check` does not warn of a tuned configuration.
    pub fn tuner_margin(&self) -> f64 {
        self.tune_margin.max(self.margin_warning).max(1.0)
    }

    /// Ts (s) the estimators are designed for.
    pub fn design_period(&self) -> f64 {
        if self.sample_period > 0.0 {
            self.sample_period
        } else {
            self.nominal_step.unwrap_or(0.0)
        }
    }

    /// Parse TOML text and validate it.
    #[cfg(feature = "std")]
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let cfg = Self::parse_toml(text)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Parse TOML text without validating it (see [`ControllerConfig::validated`]).
    #[cfg(feature = "std")]
    pub fn parse_toml(text: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| toml_error(text, &e))
    }

    /// TOML text of this configuration.
    #[cfg(feature = "std")]
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Check every key; the first problem found is returned.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let m = self.m();
        if self.name.is_empty()
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_')
            || self.name.starts_with(|c: char| c.is_ascii_digit())
        {
            return Err(ConfigError::new(
                "name",
                &self.name,
                "a non-empty identifier: letters, digits and _, not starting with a digit",
            ));
        }
        if m == 0 || m > 16 {
            return Err(ConfigError::new("channel", m, "1 to 16 [[channel]] tables"));
        }
        if self.input.len() != m {
            return Err(ConfigError::new("input", self.input.len(), format!("as many [[input]] tables as [[channel]] tables ({m}): the system must be square")));
        }
        finite("sample_period", self.sample_period)?;
        if self.sample_period < 0.0 {
            return Err(ConfigError::new(
                "sample_period",
                self.sample_period,
                "must be >= 0 s (0 = every communication point)",
            ));
        }
        if let Some(h) = self.nominal_step {
            if !(h.is_finite() && h > 0.0) {
                return Err(ConfigError::new(
                    "nominal_step",
                    h,
                    "must be a finite number > 0 s",
                ));
            }
        }
        if self.design_period() <= 0.0 {
            return Err(ConfigError::new(
                "nominal_step",
                "missing",
                "required (> 0 s) when sample_period = 0",
            ));
        }
        if self.alpha.len() != m {
            return Err(ConfigError::new(
                "alpha",
                format!("{} rows", self.alpha.len()),
                format!("an {m}x{m} matrix (one row per channel)"),
            ));
        }
        for (j, row) in self.alpha.iter().enumerate() {
            if row.len() != m {
                return Err(ConfigError::new(
                    format!("alpha[{}]", j + 1),
                    format!("{} entries", row.len()),
                    format!("{m} entries (one per input)"),
                ));
            }
            for (i, v) in row.iter().enumerate() {
                finite(&format!("alpha[{},{}]", j + 1, i + 1), *v)?;
            }
        }
        crate::controller::linalg::Factored::new(&self.alpha)
            .map_err(|why| ConfigError::new("alpha", format!("{:?}", self.alpha), why))?;
        if self.mode == Mode::Tune {
            return Err(ConfigError::new(
                "mode",
                "\"tune\"",
                "\"automatic\", \"manual\" or \"classical_pid\": a tune is started at run time (mode = 3)",
            ));
        }
        if self.bad_sample_limit == 0 {
            return Err(ConfigError::new("bad_sample_limit", 0, "must be >= 1"));
        }
        finite("margin_warning", self.margin_warning)?;
        if !(self.tune_margin.is_finite() && self.tune_margin >= 1.0) {
            return Err(ConfigError::new(
                "tune_margin",
                self.tune_margin,
                "a finite margin >= 1 (x, r_max over alpha_true/alpha)",
            ));
        }
        if let Some(t) = self.tune_rest_time {
            if !(t.is_finite() && t > 0.0) {
                return Err(ConfigError::new(
                    "tune_rest_time",
                    t,
                    "a time > 0 s (leave it out for as long as the experiment)",
                ));
            }
        }
        let ts = self.design_period();
        let mut total_taps = 0;
        for (j, c) in self.channel.iter().enumerate() {
            let key = |k: &str| format!("channel[{}].{k}", j + 1);
            if !(1..=2).contains(&c.order) {
                return Err(ConfigError::new(key("order"), c.order, "1 or 2"));
            }
            for (k, v) in [
                ("beta", c.beta),
                ("Kp", c.kp),
                ("Ki", c.ki),
                ("Kd", c.kd),
                ("initial_reference", c.initial_reference),
            ] {
                finite(&key(k), v)?;
            }
            if !(c.transition_time.is_finite() && c.transition_time > 0.0) {
                return Err(ConfigError::new(
                    key("transition_time"),
                    c.transition_time,
                    "must be a finite number > 0 s",
                ));
            }
            if let Some(t) = c.tracking_time {
                if !(t.is_finite() && t > 0.0) {
                    return Err(ConfigError::new(
                        key("tracking_time"),
                        t,
                        "must be a finite number > 0 s",
                    ));
                }
            }
            if let Some(g) = c.expected_plant_gain {
                finite(&key("expected_plant_gain"), g)?;
            }
            if let Some(t) = c.tune_time_constant {
                if let Some(why) = Setting::TimeConstant(j).refuses(t) {
                    return Err(ConfigError::new(key("tune_time_constant"), t, why));
                }
            }
            if let Some(d) = c.dead_time {
                if !(d.is_finite() && d >= 0.0) {
                    return Err(ConfigError::new(
                        key("dead_time"),
                        d,
                        "a finite number >= 0 s",
                    ));
                }
            }
            if let Some(d) = c.tune_deviation_limit {
                if !(d.is_finite() && d > 0.0) {
                    return Err(ConfigError::new(
                        key("tune_deviation_limit"),
                        d,
                        "a finite number > 0 (units of y), or no key for no limit",
                    ));
                }
            }
            let spec = c.estimator.spec(c.order).map_err(|e| {
                ConfigError::new(key(&format!("estimator.{}", e.key)), e.value, e.allowed)
            })?;
            for order_spec in [
                spec,
                EstimatorSpec {
                    max_order: 0,
                    rule: Rule::Analytic,
                    ..spec
                },
            ] {
                // Refused before any check that could mention another limit.
                let intervals = crate::estimator::discrete::intervals(c.estimator.window, ts);
                let taps = intervals
                    .saturating_add(
                        matches!(c.estimator.rule, Rule::Trapezoidal | Rule::Simpson) as usize,
                    );
                let taps = if c.estimator.window.is_finite()
                    && c.estimator.window > 0.0
                    && taps > MAX_TAPS
                {
                    taps
                } else {
                    order_spec.check(ts).map_err(|e| {
                        let k = match e.setting {
                            "Ts" => "sample_period".to_string(),
                            "order" => key("order"),
                            s => key(&format!("estimator.{s}")),
                        };
                        ConfigError::new(k, e.value, e.allowed)
                    })?
                };
                if order_spec.max_order == c.order {
                    total_taps += taps;
                }
                if taps > MAX_TAPS || total_taps > MAX_TAPS {
                    return Err(ConfigError::new(
                        key("estimator.window"),
                        c.estimator.window,
                        format!(
                            "makes {taps} taps at sample period {ts} s{}; at most {MAX_TAPS} taps per window and in total over the channels (so that the design is checked and built in well under a second): lengthen sample_period or shorten the window",
                            if total_taps > taps {
                                format!(" ({total_taps} with the channels before it)")
                            } else {
                                String::new()
                            }
                        ),
                    ));
                }
            }
        }
        for (i, u) in self.input.iter().enumerate() {
            let key = |k: &str| format!("input[{}].{k}", i + 1);
            for (k, v) in [
                ("u_min", u.u_min),
                ("u_max", u.u_max),
                ("rate_max", u.rate_max),
            ] {
                if v.is_nan() {
                    return Err(ConfigError::new(
                        key(k),
                        v,
                        "must be a number (inf allowed)",
                    ));
                }
            }
            finite(&key("u0"), u.u0)?;
            if let Some(a) = u.tune_amplitude {
                if let Some(why) = Setting::Amplitude(i).refuses(a) {
                    return Err(ConfigError::new(key("tune_amplitude"), a, why));
                }
            }
            if u.u_min >= u.u_max {
                return Err(ConfigError::new(
                    key("u_max"),
                    u.u_max,
                    format!("must be > u_min = {}", u.u_min),
                ));
            }
            if u.rate_max <= 0.0 {
                return Err(ConfigError::new(
                    key("rate_max"),
                    u.rate_max,
                    "must be > 0 (units/s)",
                ));
            }
            if u.u0 < u.u_min || u.u0 > u.u_max {
                return Err(ConfigError::new(
                    key("u0"),
                    u.u0,
                    format!("must lie in [u_min, u_max] = [{}, {}]", u.u_min, u.u_max),
                ));
            }
        }
        Ok(())
    }
}
