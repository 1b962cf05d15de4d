//! The controller FMU's variables, derived from a controller configuration: the one source of
//! truth for names, value references, causality, variability, start values and units (what a
//! Reference FMU keeps in its `config.h`). The FMU dispatches value references through
//! [`ControllerModel::bindings`].

use fmi2_slave::model_description::{
    Causality, Declared, DefaultExperiment, Initial, ModelInfo, ScalarType, Start, Unit,
    Variability, Variable,
};
use modelfree_core::controller::config::{channel_label, input_label};
use modelfree_core::controller::{ControllerConfig, Mode, ReferenceSource};

mod names;
/// What names a variable: `Binding::U(1).name()` is `u[2]`.
pub use fmi2_slave::model_description::Named;
pub use names::setting_name;
mod tune;
use tune::tune_variables;

/// What a value reference stands for (channel j and input i are 0-based here, 1-based in names).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Binding {
    /// Input `y[j]`: measured output.
    Y(usize),
    /// Input `y_ref[j]`: external reference.
    YRef(usize),
    /// Input `dy_ref[j]`.
    DyRef(usize),
    /// Input `ddy_ref[j]` (n_j = 2).
    DdyRef(usize),
    /// Input `setpoint[j]` (built-in generator).
    Setpoint(usize),
    /// Input `u_applied[i]`.
    UApplied(usize),
    /// Input `u_manual[i]`: the value used in manual mode.
    UManual(usize),
    /// Output `u[i]`.
    U(usize),
    /// Output `F[j]`.
    F(usize),
    /// Output `y_f[j]`: denoised output.
    Yf(usize),
    /// Output `dy[j]`.
    Dy(usize),
    /// Output `ddy[j]` (n_j = 2).
    Ddy(usize),
    /// Output `y_ref_used[j]`: the reference the controller tracks (generator or external).
    RefUsed(usize),
    /// Integer output `bad_samples`.
    BadSamples,
    /// Boolean output `u_runaway[i]`: u_i grows without bound while the references are steady.
    URunaway(usize),
    /// Tunable `alpha[j,i]`.
    Alpha(usize, usize),
    /// Tunable `beta[j]`.
    Beta(usize),
    /// Tunable `Kp[j]`.
    Kp(usize),
    /// Tunable `Ki[j]`.
    Ki(usize),
    /// Tunable `Kd[j]`.
    Kd(usize),
    /// Tunable `transition_time[j]`.
    TransitionTime(usize),
    /// Fixed `window[j]` (settable before initialisation).
    Window(usize),
    /// Tunable `u_min[i]`.
    UMin(usize),
    /// Tunable `u_max[i]`.
    UMax(usize),
    /// Tunable `rate_max[i]`.
    RateMax(usize),
    /// Fixed `sample_period`.
    SamplePeriod,
    /// Tunable Integer `mode`: 0 automatic, 1 manual, 2 classical PID, 3 tune.
    Mode,
    /// Calculated parameter `r_max[j]`: largest α_true/α the F loop tolerates.
    RMax(usize),
    /// Tunable `tune_amplitude[i]`: size of the experiment's excitation of u_i.
    TuneAmplitude(usize),
    /// Tunable `tune_time_constant[j]`: closed-loop time constant the gains are placed at.
    TuneTimeConstant(usize),
    /// Tunable `tune_deviation_limit[j]`: largest move of y_j the experiment may cause (0: none).
    TuneDeviationLimit(usize),
    /// Tunable `tune_rest_time`: longest wait for y to be still before the excitation (s).
    TuneRestTime,
    /// Tunable Boolean `tune_apply`: apply a successful experiment's proposal at once.
    TuneApply,
    /// Integer output `tune_status`.
    TuneStatus,
    /// Output `tune_duration`: the experiment's length (s), declared before it starts.
    TuneDuration,
    /// Output `tune_deviation[j]`: its predicted worst deviation of y_j.
    TuneDeviation(usize),
    /// Output `tune_deviation_measured[j]`: the worst deviation of y_f,j measured.
    TuneDeviationMeasured(usize),
    /// Integer output `tune_order[j]`: proposed n_j.
    TuneOrder(usize),
    /// Output `tune_alpha_measured[j,i]`: measured high-frequency gain.
    TuneAlphaMeasured(usize, usize),
    /// Output `tune_alpha[j,i]`: proposed α.
    TuneAlpha(usize, usize),
    /// Output `tune_window[j]`: the window the noise rule advises (s).
    TuneWindow(usize),
    /// Output `tune_noise[j]`: measured noise std of y_j.
    TuneNoise(usize),
    /// Output `tune_Kp[j]`: proposed K_P.
    TuneKp(usize),
    /// Output `tune_Ki[j]`: proposed K_I.
    TuneKi(usize),
    /// Output `tune_Kd[j]`: proposed K_D.
    TuneKd(usize),
    /// Output `tune_dead_time[j]`: measured dead time θ_j (s).
    TuneDeadTime(usize),
    /// Output `tune_tau[j]`: the closed-loop τ the proposed gains are placed at (s).
    TuneTau(usize),
}

/// Model info, variable table and bindings of one controller configuration.
#[derive(Clone, Debug)]
pub struct ControllerModel {
    /// modelDescription header data.
    pub info: ModelInfo,
    /// The variables, each with what it stands for.
    pub vars: Declared<Binding>,
}

/// Log categories of the controller FMU (besides the generic layer's).
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    (
        "logController",
        "Controller events: bad samples, margin warnings, mode changes",
    ),
    (
        "logRunaway",
        "An input growing without bound while the references are steady (u_runaway)",
    ),
];

/// The codes of the Integer variable `mode`: code = index.
const MODES: [Mode; 4] = [
    Mode::Automatic,
    Mode::Manual,
    Mode::ClassicalPid,
    Mode::Tune,
];

/// Integer code of a mode in the `mode` variable.
pub fn mode_code(m: Mode) -> i32 {
    MODES.iter().position(|&x| x == m).unwrap_or(0) as i32
}

/// Mode of an integer code.
pub fn mode_from_code(c: i32) -> Option<Mode> {
    usize::try_from(c).ok().and_then(|i| MODES.get(i).copied())
}

/// A limit (`u_min`, `u_max`, `rate_max`) as FMI sees it: "no limit", ±inf in the
/// configuration and the controller, is ±f64::MAX, the finite value a host reads and the start
/// modelDescription.xml declares (a host must never read ±inf).
pub fn limit_to_fmi(v: f64) -> f64 {
    v.clamp(-f64::MAX, f64::MAX)
}

/// A limit set by a host, as the controller holds it: ±f64::MAX (what the host read for "no
/// limit") and ±inf both mean no limit.
pub fn limit_from_fmi(v: f64) -> f64 {
    if v.abs() == f64::MAX {
        v * f64::INFINITY
    } else {
        v
    }
}

/// A variable of type `t`, to be named and numbered by [`Declared::add_named`] from its binding.
fn unnamed(t: ScalarType, c: Causality, v: Variability) -> Variable {
    Variable::new(String::new(), 0, t, c, v)
}

/// A Real variable (see [`unnamed`]).
fn real(c: Causality, v: Variability, start: Option<f64>, desc: String) -> Variable {
    let mut var = unnamed(ScalarType::Real, c, v).with_description(desc);
    if let Some(s) = start {
        var = var.with_start(Start::Real(s));
    }
    var
}

/// Build the controller's model description data from a validated configuration.
pub fn controller_model(cfg: &ControllerConfig) -> ControllerModel {
    let m = cfg.m();
    let mut b = Declared::new();
    let (inp, out, par) = (Causality::Input, Causality::Output, Causality::Parameter);
    let (cont, tun, fixed) = (
        Variability::Continuous,
        Variability::Tunable,
        Variability::Fixed,
    );
    let ch = |j: usize| channel_label(cfg, j);
    let ip = |i: usize| input_label(cfg, i);
    // Inputs.
    for j in 0..m {
        b.add_named(
            Binding::Y(j),
            real(
                inp,
                cont,
                Some(0.0),
                format!("Measured output of {}", ch(j)),
            ),
        );
    }
    for j in 0..m {
        let c = &cfg.channel[j];
        match cfg.reference {
            ReferenceSource::External => {
                b.add_named(
                    Binding::YRef(j),
                    real(
                        inp,
                        cont,
                        Some(c.initial_reference),
                        format!("Reference y* of {}", ch(j)),
                    ),
                );
                b.add_named(
                    Binding::DyRef(j),
                    real(inp, cont, Some(0.0), format!("dy*/dt of {} (1/s)", ch(j))),
                );
                if c.order == 2 {
                    b.add_named(
                        Binding::DdyRef(j),
                        real(
                            inp,
                            cont,
                            Some(0.0),
                            format!("d2y*/dt2 of {} (1/s2)", ch(j)),
                        ),
                    );
                }
            }
            ReferenceSource::Generator => {
                b.add_named(
                    Binding::Setpoint(j),
                    real(
                        inp,
                        cont,
                        Some(c.initial_reference),
                        format!(
                            "Setpoint of {}: the built-in generator moves y* to it smoothly",
                            ch(j)
                        ),
                    ),
                );
            }
        }
    }
    if cfg.u_applied {
        for i in 0..m {
            b.add_named(
                Binding::UApplied(i),
                real(
                    inp,
                    cont,
                    Some(cfg.input[i].u0),
                    format!(
                        "What the plant really received on {} (F is computed from it)",
                        ip(i)
                    ),
                ),
            );
        }
    }
    for i in 0..m {
        b.add_named(
            Binding::UManual(i),
            real(
                inp,
                cont,
                Some(cfg.input[i].u0),
                format!("Manual value of {} (used when mode = 1)", ip(i)),
            ),
        );
    }
    // Outputs.
    for i in 0..m {
        b.add_named(
            Binding::U(i),
            real(out, cont, None, format!("Control of {}", ip(i))),
        );
    }
    for j in 0..m {
        let n = cfg.channel[j].order;
        b.add_named(
            Binding::F(j),
            real(
                out,
                cont,
                None,
                format!(
                    "Estimate of the unknown term F of {} (units of y/s^{n})",
                    ch(j)
                ),
            ),
        );
        b.add_named(
            Binding::Yf(j),
            real(out, cont, None, format!("Denoised output of {}", ch(j))),
        );
        b.add_named(
            Binding::Dy(j),
            real(
                out,
                cont,
                None,
                format!("Estimated dy/dt of {} (1/s)", ch(j)),
            ),
        );
        if n == 2 {
            b.add_named(
                Binding::Ddy(j),
                real(
                    out,
                    cont,
                    None,
                    format!("Estimated d2y/dt2 of {} (1/s2)", ch(j)),
                ),
            );
        }
        b.add_named(
            Binding::RefUsed(j),
            real(
                out,
                cont,
                None,
                format!("Reference y* tracked by {}", ch(j)),
            ),
        );
    }
    b.add_named(
        Binding::BadSamples,
        unnamed(ScalarType::Integer, out, Variability::Discrete)
            .with_description("Consecutive NaN/infinite measurement samples (u is held while > 0)"),
    );
    for i in 0..m {
        b.add_named(
            Binding::URunaway(i),
            unnamed(
                ScalarType::Boolean,
                out,
                Variability::Discrete,
            )
            .with_description(format!(
                "{} grows without bound while the references are steady (the log says by how much and what to do); reset when a reference moves",
                ip(i)
            )),
        );
    }
    // Parameters.
    for j in 0..m {
        for i in 0..m {
            b.add_named(
                Binding::Alpha(j, i),
                real(
                    par,
                    tun,
                    Some(cfg.alpha[j][i]),
                    format!(
                        "alpha: gain of {} in the ultra-local model of {}",
                        ip(i),
                        ch(j)
                    ),
                ),
            );
        }
    }
    for j in 0..m {
        let c = &cfg.channel[j];
        b.add_named(
            Binding::Beta(j),
            real(
                par,
                tun,
                Some(c.beta),
                format!("beta: offset of the ultra-local model of {}", ch(j)),
            ),
        );
        b.add_named(
            Binding::Kp(j),
            real(
                par,
                tun,
                Some(c.kp),
                format!("K_P of {} (1/s^{})", ch(j), c.order),
            ),
        );
        b.add_named(
            Binding::Ki(j),
            real(
                par,
                tun,
                Some(c.ki),
                format!("K_I of {} (1/s^{})", ch(j), c.order + 1),
            ),
        );
        b.add_named(
            Binding::Kd(j),
            real(
                par,
                tun,
                Some(c.kd),
                format!("K_D of {} (1/s^{})", ch(j), c.order - 1),
            ),
        );
        b.add_named(
            Binding::TransitionTime(j),
            real(
                par,
                tun,
                Some(c.transition_time),
                format!("Transition time of the reference generator of {}", ch(j)),
            )
            .with_unit("s")
            .with_min(0.0),
        );
        b.add_named(
            Binding::Window(j),
            real(
                par,
                fixed,
                Some(c.estimator.window),
                format!(
                    "Estimation window T of {} (settable before initialisation)",
                    ch(j)
                ),
            )
            .with_unit("s")
            .with_min(0.0),
        );
    }
    for i in 0..m {
        let u = &cfg.input[i];
        let umin = real(
            par,
            tun,
            Some(limit_to_fmi(u.u_min)),
            format!("Lower limit of {}", ip(i)),
        );
        let umax = real(
            par,
            tun,
            Some(limit_to_fmi(u.u_max)),
            format!("Upper limit of {}", ip(i)),
        );
        let rate = real(
            par,
            tun,
            Some(limit_to_fmi(u.rate_max)),
            format!("Largest |du/dt| of {} (units/s; inf = none)", ip(i)),
        );
        b.add_named(Binding::UMin(i), umin);
        b.add_named(Binding::UMax(i), umax);
        b.add_named(Binding::RateMax(i), rate);
    }
    b.add_named(
        Binding::SamplePeriod,
        real(
            par,
            fixed,
            Some(cfg.sample_period),
            "Sampling period Ts; 0 = sample at every communication point (estimators designed for the nominal step)".into(),
        )
        .with_unit("s")
        .with_min(0.0),
    );
    b.add_named(
        Binding::Mode,
        unnamed(ScalarType::Integer, par, tun)
            .with_start(Start::Integer(mode_code(cfg.mode)))
            .with_min(0.0)
            .with_max(3.0)
            .with_description("0 = automatic (intelligent PID), 1 = manual (u = u_manual, bumpless), 2 = classical PID (F = 0), 3 = tune (identification experiment from the held u, then back to 1; 0 afterwards applies its proposal)"),
    );
    for j in 0..m {
        b.add_named(
            Binding::RMax(j),
            unnamed(ScalarType::Real, Causality::CalculatedParameter, fixed)
                .with_initial(Initial::Calculated)
                .with_description(format!(
                    "Largest alpha_true/alpha the F loop of {} tolerates (stability guard)",
                    ch(j)
                )),
        );
    }
    tune_variables(cfg, &mut b);
    // Direct feedthrough: every output depends on every input.
    let inputs: Vec<String> = b
        .table()
        .iter()
        .filter(|v| v.causality == Causality::Input)
        .map(|v| v.name.clone())
        .collect();
    let input_refs: Vec<&str> = inputs.iter().map(String::as_str).collect();
    let outputs: Vec<String> = b
        .table()
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .map(|v| v.name.clone())
        .collect();
    for o in &outputs {
        b.table_mut()
            .declare_output_dependencies(o, &input_refs)
            .expect("outputs and inputs exist");
    }
    let mut info = ModelInfo::new(cfg.name.clone(), cfg.name.clone());
    info.description = cfg.description.clone();
    info.generation_tool = format!("modelfree {}", env!("CARGO_PKG_VERSION"));
    info.units = vec![Unit::si("s", [0, 0, 1, 0, 0, 0, 0, 0])];
    info.capabilities
        .can_handle_variable_communication_step_size = true;
    info.capabilities.can_get_and_set_fmu_state = true;
    info.capabilities.can_serialize_fmu_state = true;
    let step = cfg.design_period();
    info.default_experiment = Some(DefaultExperiment {
        start_time: 0.0,
        stop_time: 1000.0 * step,
        step_size: step,
        tolerance: None,
    });
    ControllerModel { info, vars: b }
}
