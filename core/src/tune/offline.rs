//! The same experiment analysed from a record (t, u, y at a uniform sampling period), and the
//! configuration written from its proposal.

use super::{Design, Failure, Margins, Proposal, Settings, State};
use crate::controller::stability;
use crate::controller::{ControllerConfig, Validated};
use crate::estimator;

/// The result of analysing a record.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The experiment's state after the record (analysis, proposal, measured deviation).
    pub state: State,
    /// The proposal, or why there is none.
    pub result: Result<(), Failure>,
    /// The experiment's design the record was analysed with.
    pub design: Design,
}

impl Outcome {
    /// The declaration (`state.plan.deviation`, which a record alone does not have) checked
    /// against the measured deviation, as [`Design::deviation_exceeded`].
    pub fn deviation_exceeded(&self) -> Option<super::Exceeded> {
        self.design.deviation_exceeded(&self.state)
    }
}

/// Analyse a record: `u[k]` is what the plant received from t_k on, `y[k]` the measurement at
/// t_k (rows of m values), sampled every `cfg.design_period()` s. The estimators are the
/// configuration's (as the controller runs them).
pub fn analyze(
    cfg: &Validated,
    settings: &Settings,
    u: &[alloc::vec::Vec<f64>],
    y: &[alloc::vec::Vec<f64>],
) -> Result<Outcome, crate::controller::config::ConfigError> {
    analyze_with(cfg, settings, None, u, y)
}

/// [`analyze`] of a record of the controller's own experiment, whose `plan` is known: its rest
/// is judged as the experiment judged it (held while y drifted, refused when y never came to
/// rest; see [`Design::rest`]), so that both conclude alike.
pub fn analyze_experiment(
    cfg: &Validated,
    settings: &Settings,
    plan: &super::Plan,
    u: &[alloc::vec::Vec<f64>],
    y: &[alloc::vec::Vec<f64>],
) -> Result<Outcome, crate::controller::config::ConfigError> {
    analyze_with(cfg, settings, Some(plan), u, y)
}

fn analyze_with(
    cfg: &Validated,
    settings: &Settings,
    plan: Option<&super::Plan>,
    u: &[alloc::vec::Vec<f64>],
    y: &[alloc::vec::Vec<f64>],
) -> Result<Outcome, crate::controller::config::ConfigError> {
    let ts = cfg.design_period();
    let mut designs = alloc::vec::Vec::new();
    for c in &cfg.channel {
        let spec = c.estimator.spec(c.order)?;
        designs.push(estimator::Design::new(&spec, ts).map_err(|e| {
            crate::controller::config::ConfigError::new(e.setting, e.value, e.allowed)
        })?);
    }
    let design = Design::new(cfg, &designs);
    let mut est_states: alloc::vec::Vec<_> = designs
        .iter()
        .map(estimator::Design::initial_state)
        .collect();
    let mut state = design.initial_state();
    if let Some(p) = plan {
        state.plan.clone_from(p);
    }
    let m = cfg.m();
    let mut est = alloc::vec![[0.0; 3]; m];
    let mut result = settings.check(m).map_err(Failure::Settings);
    for k in 0..y.len().min(u.len()) {
        if result.is_err() {
            break;
        }
        if y[k].iter().any(|v| !v.is_finite()) || u[k].iter().any(|v| !v.is_finite()) {
            result = Err(Failure::BadSample);
            break;
        }
        for j in 0..m {
            let _ = designs[j].push(&mut est_states[j], y[k][j]);
            let e = est_states[j].estimates();
            est[j] = [
                e[0],
                e.get(1).copied().unwrap_or(0.0),
                e.get(2).copied().unwrap_or(0.0),
            ];
        }
        let u_prev = if k == 0 { &u[0] } else { &u[k - 1] };
        design.observe(&mut state.analysis, u_prev, &est);
        if let Err(f) = super::track_deviation(settings, &mut state, &est) {
            result = Err(f);
            break;
        }
        if plan.is_none() {
            state.k = k + 1;
            continue;
        }
        match design.rest(settings, &mut state, &est) {
            Ok(true) => state.waited += 1,
            Ok(false) => state.k += 1,
            Err(f) => {
                result = Err(f);
                break;
            }
        }
    }
    design.finish(&mut state.analysis);
    if result.is_ok() {
        let margins: &Margins = &Margins::at_configured_windows(cfg);
        result = design.conclude(settings, &state.analysis, margins, &mut state.proposal);
    }
    state.status = if result.is_ok() {
        super::Status::Done
    } else {
        super::Status::Failed
    };
    if let Err(f) = &result {
        state.failure = f.clone();
    }
    Ok(Outcome {
        state,
        result,
        design,
    })
}

/// The configuration `cfg` with the proposal in it: each channel's order, the advised window
/// (`advised = true`) or the configured one, α at the margin for that window (r_max computed
/// exactly there), the gains, and the measured gain as `expected_plant_gain` so that
/// `modelfree check` reports the margin.
pub fn tuned_config(
    cfg: &ControllerConfig,
    p: &Proposal,
    advised: bool,
) -> Result<Validated, crate::controller::config::ConfigError> {
    let mut out = cfg.clone();
    let m = cfg.m();
    let ts = cfg.design_period();
    for j in 0..m {
        let c = &mut out.channel[j];
        c.order = p.order[j];
        if advised {
            c.estimator.window = p.window_advice[j];
        }
        c.kp = p.kp[j];
        c.ki = p.ki[j];
        c.kd = p.kd[j];
        c.expected_plant_gain = Some(p.alpha_measured[j * m + j]);
        let theta = p.dead_time_high(j);
        c.dead_time = (theta > 0.0).then_some(theta);
        let spec = c.estimator.spec(c.order)?;
        let dead = stability::dead_samples(theta, ts);
        let r_max = stability::channel_margin(cfg.f_form, &spec, ts, dead).ok_or_else(|| {
            crate::controller::config::ConfigError::new(
                alloc::format!("channel[{}].estimator.window", j + 1),
                c.estimator.window,
                "too short for the proposed order",
            )
        })?;
        for i in 0..m {
            out.alpha[j][i] = p.alpha_measured[j * m + i] * cfg.tuner_margin() / r_max;
        }
    }
    out.validated()
}

/// The configuration `modelfree tune` writes: with the advised windows when `advised`, its
/// gains slowed down for them as the experiment's were for the configured ones
/// ([`super::propose::slowed_down`], from the requested τ again, since a shorter window lags
/// less); else, or when that fails, the configured windows' (the one the experiment checked),
/// with the reason.
pub fn checked_config(
    cfg: &ControllerConfig,
    p: &Proposal,
    advised: bool,
) -> Result<(Validated, Option<alloc::string::String>), crate::controller::config::ConfigError> {
    if advised {
        match super::propose::slowed_down(cfg, &mut p.clone(), true) {
            Ok(out) => return Ok((out, None)),
            Err(f) => {
                return Ok((
                    tuned_config(cfg, p, false)?,
                    Some(alloc::format!(
                        "the advised windows fail the closed-loop check on the identified model ({f}): the configured windows kept"
                    )),
                ))
            }
        }
    }
    Ok((tuned_config(cfg, p, false)?, None))
}
