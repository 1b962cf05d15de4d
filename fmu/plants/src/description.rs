//! The FMI variables of the plant FMUs and their model description, derived from a
//! [`PlantConfig`] (its values are the start values, so the XML, its GUID and the instance agree).
//!
//! Every variable is declared with what it stands for ([`PlantVar`]); value references are
//! handed out by [`Declared`] in declaration order: `u[i]` (and, for a linear plant of any size,
//! `load[i]`), `y[i]`, `y_true[i]`, `u_applied[i]`, `noise_std`, `noise_seed` (Integer), then the
//! plant's parameters ([`LINEAR_PARAMS`], [`TANK_PARAMS`]; `x0[i]` and `dead_time`).

use model_description::{
    write_documentation_html, Causality, Declared, DefaultExperiment, DocSection, ModelInfo,
    ScalarType, Start, Unit, Variability, Variable,
};
use modelfree_plant_models::{LtiParams, PlantConfig, PlantKind, ThreeTanksParams};

/// What a value reference of a plant FMU stands for (indices 0-based, 1-based in names).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlantVar {
    /// Input `u[i]` (tanks: pump flow, m³/s).
    U(usize),
    /// Output `y[i]`: measured, with noise.
    Y(usize),
    /// Output `y_true[i]`: noise-free.
    YTrue(usize),
    /// Output `u_applied[i]`: the input as applied (tanks: clamped to [0, q_max]).
    UApplied(usize),
    /// Parameter `noise_std`.
    NoiseStd,
    /// Integer parameter `noise_seed`.
    NoiseSeed,
    /// Plant parameter `i` of [`LINEAR_PARAMS`] or [`TANK_PARAMS`].
    Param(usize),
    /// Input `load[i]` of a linear plant of any size: a load disturbance, added to `u[i]`
    /// before the dead time.
    Load(usize),
    /// Parameter `x0[i]` of a linear plant of any size: its initial state.
    X0(usize),
    /// Parameter `dead_time` of a linear plant of any size (s).
    DeadTime,
}

impl PlantVar {
    /// The variable's name in the plant FMU of `kind`, e.g. `y_true[2]`: made here only.
    pub fn name(self, kind: PlantKind) -> String {
        let element = |base: &str, i: usize| model_description::element_name(base, &[i + 1]);
        match self {
            PlantVar::U(i) => element("u", i),
            PlantVar::Y(i) => element("y", i),
            PlantVar::YTrue(i) => element("y_true", i),
            PlantVar::UApplied(i) => element("u_applied", i),
            PlantVar::NoiseStd => "noise_std".into(),
            PlantVar::NoiseSeed => "noise_seed".into(),
            PlantVar::Param(i) => match kind {
                PlantKind::Linear2x2 => LINEAR_PARAMS.get(i).map_or("", |n| n).into(),
                PlantKind::ThreeTanks => TANK_PARAMS.get(i).map_or("", |p| p.name).into(),
                PlantKind::Lti => String::new(),
            },
            PlantVar::Load(i) => element("load", i),
            PlantVar::X0(i) => element("x0", i),
            PlantVar::DeadTime => "dead_time".into(),
        }
    }
}

/// A Real plant parameter: name, unit, description.
pub struct ParamSpec {
    /// Variable name.
    pub name: &'static str,
    /// Unit (FMI unit name).
    pub unit: &'static str,
    /// Lower bound enforced by the FMI layer (inclusive), if any.
    pub min: Option<f64>,
    /// Upper bound, if any.
    pub max: Option<f64>,
    /// One-line description.
    pub description: &'static str,
}

/// Shorthand constructor for the tables below.
const fn p(
    name: &'static str,
    unit: &'static str,
    min: Option<f64>,
    description: &'static str,
) -> ParamSpec {
    ParamSpec {
        name,
        unit,
        min,
        max: None,
        description,
    }
}

/// Parameters of the three tanks ([`PlantVar::Param`] index = position).
pub const TANK_PARAMS: &[ParamSpec] = &[
    p("S", "m2", Some(0.0), "Cross-section of each tank"),
    p(
        "Sp",
        "m2",
        Some(0.0),
        "Cross-section of the connecting pipes and the outlet",
    ),
    p("g", "m/s2", Some(0.0), "Gravitational acceleration"),
    p(
        "mu1",
        "1",
        Some(0.0),
        "Outflow coefficient, pipe between tanks 1 and 3",
    ),
    p(
        "mu2",
        "1",
        Some(0.0),
        "Outflow coefficient, outlet of tank 2",
    ),
    p(
        "mu3",
        "1",
        Some(0.0),
        "Outflow coefficient, pipe between tanks 3 and 2",
    ),
    p(
        "height",
        "m",
        Some(0.0),
        "Tank height: levels saturate there (overflow)",
    ),
    p(
        "q_max",
        "m3/s",
        Some(0.0),
        "Maximum pump flow; flows are clamped to [0, q_max]",
    ),
    p("x0[1]", "m", Some(0.0), "Initial level of tank 1"),
    p("x0[2]", "m", Some(0.0), "Initial level of tank 2"),
    p("x0[3]", "m", Some(0.0), "Initial level of tank 3"),
    p(
        "delta",
        "m",
        Some(0.0),
        "Head below which the sqrt flow law is regularised (0 = exact)",
    ),
    p(
        "rtol",
        "1",
        Some(0.0),
        "Relative tolerance of the Dormand-Prince 5(4) integrator",
    ),
    p(
        "atol",
        "m",
        Some(0.0),
        "Absolute tolerance of the integrator",
    ),
    p("h_init", "s", Some(0.0), "First internal integration step"),
];

/// Names of the linear plant's parameters (initial state; [`PlantVar::Param`] index = position).
pub const LINEAR_PARAMS: [&str; 11] = [
    "x0[1]", "x0[2]", "x0[3]", "x0[4]", "x0[5]", "x0[6]", "x0[7]", "x0[8]", "x0[9]", "x0[10]",
    "x0[11]",
];

/// Value of tank parameter `i` (index into [`TANK_PARAMS`]).
pub fn tank_param(p: &ThreeTanksParams, i: usize) -> Option<f64> {
    Some(match i {
        0 => p.s,
        1 => p.sp,
        2 => p.g,
        3 => p.mu1,
        4 => p.mu2,
        5 => p.mu3,
        6 => p.height,
        7 => p.q_max,
        8..=10 => p.x0[i - 8],
        11 => p.delta,
        12 => p.rtol,
        13 => p.atol,
        14 => p.h_init,
        _ => return None,
    })
}

/// Sets tank parameter `i`; false if there is no such parameter.
pub fn set_tank_param(p: &mut ThreeTanksParams, i: usize, v: f64) -> bool {
    match i {
        0 => p.s = v,
        1 => p.sp = v,
        2 => p.g = v,
        3 => p.mu1 = v,
        4 => p.mu2 = v,
        5 => p.mu3 = v,
        6 => p.height = v,
        7 => p.q_max = v,
        8..=10 => p.x0[i - 8] = v,
        11 => p.delta = v,
        12 => p.rtol = v,
        13 => p.atol = v,
        14 => p.h_init = v,
        _ => return false,
    }
    true
}

/// The linear plant of any size of `config` (its section is required, [`PlantConfig::build`]).
fn lti(config: &PlantConfig) -> Result<&LtiParams, String> {
    config
        .lti_params()
        .ok_or_else(|| "plant = \"lti\" needs an [lti] section".to_string())
}

/// Number of inputs of the plant of `config`.
pub fn n_inputs(config: &PlantConfig) -> Result<usize, String> {
    Ok(match config.plant {
        PlantKind::Linear2x2 | PlantKind::ThreeTanks => 2,
        PlantKind::Lti => lti(config)?.n_inputs(),
    })
}

/// Number of outputs of the plant of `config`.
pub fn n_outputs(config: &PlantConfig) -> Result<usize, String> {
    Ok(match config.plant {
        PlantKind::Linear2x2 => 2,
        PlantKind::ThreeTanks => 3,
        PlantKind::Lti => lti(config)?.n_outputs(),
    })
}

/// The model identifier (and FMU file stem) of the plant of `config`: the kind's, or a linear
/// plant's own name.
pub fn model_identifier(config: &PlantConfig) -> Result<&str, String> {
    Ok(match config.plant {
        PlantKind::Linear2x2 => "linear2x2",
        PlantKind::ThreeTanks => "three_tanks",
        PlantKind::Lti => &lti(config)?.name,
    })
}

/// The noise seed as the FMU's Integer parameter (the u64 seed sign-extended from i32).
pub fn seed_to_i32(seed: u64) -> Result<i32, String> {
    i32::try_from(seed as i64).map_err(|_| {
        format!("noise seed {seed} does not fit the FMU's Integer parameter (i32, sign-extended)")
    })
}

/// The u64 seed of an FMU Integer seed value (sign extension: -1 -> 2^64 - 1).
pub fn seed_from_i32(v: i32) -> u64 {
    v as i64 as u64
}

/// Log categories written into the model description (the layer's and the model's).
pub fn log_categories() -> Vec<(String, String)> {
    fmi2_slave::log_categories::<crate::PlantFmu>()
        .iter()
        .map(|(n, d)| (n.to_string(), d.to_string()))
        .collect()
}

/// Model info and variables of the FMU for `config` (start values from the config).
pub fn description(config: &PlantConfig) -> Result<(ModelInfo, Declared<PlantVar>), String> {
    let kind = config.plant;
    let (m, n) = (n_inputs(config)?, n_outputs(config)?);
    let tanks = kind == PlantKind::ThreeTanks;
    let mut info = ModelInfo::new(
        match kind {
            PlantKind::Linear2x2 => "Linear2x2",
            PlantKind::ThreeTanks => "ThreeTanks",
            PlantKind::Lti => model_identifier(config)?,
        },
        model_identifier(config)?,
    );
    info.description = match kind {
        PlantKind::Linear2x2 => {
            "Linear 2x2 plant of Fliess, Join, Mboup & Sira-Ramirez (CIFA 2006), \
            minimal realisation, exact zero-order hold"
                .into()
        }
        PlantKind::ThreeTanks => {
            "Three-tank plant of Fliess, Join, Mboup & Sira-Ramirez (CIFA 2006), \
            Dormand-Prince 5(4), pump and level limits"
                .into()
        }
        PlantKind::Lti => {
            let p = lti(config)?;
            let what = "x' = A x + B (u + load)(t - dead_time), y = C x, exact zero-order hold";
            if p.description.is_empty() {
                what.into()
            } else {
                format!("{}; {what}", p.description)
            }
        }
    };
    info.license = Some("MIT OR Apache-2.0".into());
    info.log_categories = log_categories();
    info.default_experiment = Some(match kind {
        PlantKind::Linear2x2 => DefaultExperiment {
            start_time: 0.0,
            stop_time: 10.0,
            step_size: 0.01,
            tolerance: None,
        },
        PlantKind::ThreeTanks => DefaultExperiment {
            start_time: 0.0,
            stop_time: 1000.0,
            step_size: 0.1,
            tolerance: None,
        },
        PlantKind::Lti => DefaultExperiment {
            start_time: 0.0,
            stop_time: 10.0,
            step_size: 0.01,
            tolerance: None,
        },
    });
    info.units = if tanks {
        vec![
            Unit::si("m", [0, 1, 0, 0, 0, 0, 0, 0]),
            Unit::si("m2", [0, 2, 0, 0, 0, 0, 0, 0]),
            Unit::si("m3/s", [0, 3, -1, 0, 0, 0, 0, 0]),
            Unit::si("m/s2", [0, 1, -2, 0, 0, 0, 0, 0]),
            Unit::si("s", [0, 0, 1, 0, 0, 0, 0, 0]),
            Unit::si("1", [0; 8]),
        ]
    } else if kind == PlantKind::Lti {
        vec![
            Unit::si("1", [0; 8]),
            Unit::si("s", [0, 0, 1, 0, 0, 0, 0, 0]),
        ]
    } else {
        vec![Unit::si("1", [0; 8])]
    };

    let e = |e: model_description::TableError| e.to_string();
    let mut t = Declared::new();
    // Every variable is named by its binding, whatever name it was built with.
    let named = |b: PlantVar, v: Variable| Variable {
        name: b.name(kind),
        ..v
    };
    let (u_unit, y_unit) = if tanks { ("m3/s", "m") } else { ("1", "1") };
    for i in 0..m {
        let desc = if tanks {
            format!("Pump flow {} (clamped to [0, q_max])", i + 1)
        } else {
            format!("Input u{}", i + 1)
        };
        t.declare(
            PlantVar::U(i),
            named(PlantVar::U(i), Variable::real_input("", 0, 0.0))
                .with_unit(u_unit)
                .with_description(desc),
        )
        .map_err(e)?;
    }
    if kind == PlantKind::Lti {
        for i in 0..m {
            t.declare(
                PlantVar::Load(i),
                named(PlantVar::Load(i), Variable::real_input("", 0, 0.0))
                    .with_unit(u_unit)
                    .with_description(format!(
                        "Load disturbance on input {}: added to u[{}] before the dead time",
                        i + 1,
                        i + 1
                    )),
            )
            .map_err(e)?;
        }
    }
    for i in 0..n {
        t.declare(
            PlantVar::Y(i),
            named(PlantVar::Y(i), Variable::real_output("", 0))
                .with_unit(y_unit)
                .with_description(format!(
                    "Measured output {} (true value + noise, drawn once per communication point)",
                    i + 1
                )),
        )
        .map_err(e)?;
    }
    for i in 0..n {
        t.declare(
            PlantVar::YTrue(i),
            named(PlantVar::YTrue(i), Variable::real_output("", 0))
                .with_unit(y_unit)
                .with_description(format!("Noise-free output {}", i + 1)),
        )
        .map_err(e)?;
    }
    for i in 0..m {
        t.declare(
            PlantVar::UApplied(i),
            named(PlantVar::UApplied(i), Variable::real_output("", 0))
                .with_unit(u_unit)
                .with_description(format!(
                    "Input {} as applied to the plant (after the pump limits)",
                    i + 1
                )),
        )
        .map_err(e)?;
    }
    t.declare(
        PlantVar::NoiseStd,
        named(
            PlantVar::NoiseStd,
            Variable::real_parameter("", 0, Variability::Fixed, config.noise.std),
        )
        .with_unit(y_unit)
        .with_min(0.0)
        .with_description("Standard deviation of the additive Gaussian output noise"),
    )
    .map_err(e)?;
    t.declare(
        PlantVar::NoiseSeed,
        named(
            PlantVar::NoiseSeed,
            Variable::new(
                "",
                0,
                ScalarType::Integer,
                Causality::Parameter,
                Variability::Fixed,
            )
            .with_start(Start::Integer(seed_to_i32(config.noise.seed)?))
            .with_description(
                "Seed of the noise generator (SplitMix64 + xoshiro256++, polar method)",
            ),
        ),
    )
    .map_err(e)?;
    match kind {
        PlantKind::Linear2x2 => {
            let x0 = config.linear2x2_params().x0;
            if x0.len() != LINEAR_PARAMS.len() {
                return Err(format!(
                    "linear2x2: x0 must have 11 values, got {}",
                    x0.len()
                ));
            }
            for (i, name) in LINEAR_PARAMS.iter().enumerate() {
                t.declare(
                    PlantVar::Param(i),
                    named(
                        PlantVar::Param(i),
                        Variable::real_parameter(*name, 0, Variability::Fixed, x0[i]),
                    )
                    .with_unit("1")
                    .with_description(format!(
                        "Initial state {} of the minimal realisation (controller canonical \
                             form per entry: x[1..3] G11, x[4..7] G21, x[8..11] G22)",
                        i + 1
                    )),
                )
                .map_err(e)?;
            }
        }
        PlantKind::ThreeTanks => {
            let tp = config.three_tanks_params();
            for (i, spec) in TANK_PARAMS.iter().enumerate() {
                let mut v = Variable::real_parameter(
                    spec.name,
                    0,
                    Variability::Fixed,
                    tank_param(&tp, i).expect("index in table"),
                )
                .with_unit(spec.unit)
                .with_description(spec.description);
                if let Some(m) = spec.min {
                    v = v.with_min(m);
                }
                if let Some(m) = spec.max {
                    v = v.with_max(m);
                }
                t.declare(PlantVar::Param(i), named(PlantVar::Param(i), v))
                    .map_err(e)?;
            }
        }
        PlantKind::Lti => {
            let p = lti(config)?;
            for (i, x) in p.initial_state().into_iter().enumerate() {
                t.declare(
                    PlantVar::X0(i),
                    named(
                        PlantVar::X0(i),
                        Variable::real_parameter("", 0, Variability::Fixed, x),
                    )
                    .with_unit("1")
                    .with_description(format!("Initial state {}", i + 1)),
                )
                .map_err(e)?;
            }
            t.declare(
                PlantVar::DeadTime,
                named(
                    PlantVar::DeadTime,
                    Variable::real_parameter("", 0, Variability::Fixed, p.dead_time),
                )
                .with_unit("s")
                .with_min(0.0)
                .with_description(
                    "Input dead time: a whole number of communication steps (checked at each step)",
                ),
            )
            .map_err(e)?;
        }
    }
    // No direct feedthrough to y and y_true (strictly proper / states); u_applied = limits(u).
    let deps = t.table_mut();
    for i in 0..n {
        for out in [PlantVar::Y(i), PlantVar::YTrue(i)] {
            deps.declare_output_dependencies(&out.name(kind), &[])
                .map_err(e)?;
        }
    }
    for i in 0..m {
        let (name, input) = (PlantVar::UApplied(i).name(kind), PlantVar::U(i).name(kind));
        deps.declare_output_dependencies(&name, &[input.as_str()])
            .map_err(e)?;
    }
    Ok((info, t))
}

/// The FMU's `documentation/index.html` for `config`.
pub fn documentation(config: &PlantConfig) -> Result<String, String> {
    let (info, vars) = description(config)?;
    let lti_text;
    let model_text = match config.plant {
        PlantKind::Linear2x2 => {
            "y1 = s^3/((s+0.01)(s+0.1)(s-1)s) u1; y2 = (s+1)/((s+0.003)(s-0.03)(s+0.3)(s+3)) u1 \
             + s^2/((s+0.004)(s+0.04)(s-0.4)(s+4)) u2. The factor s common to the numerator and \
             denominator of y1/u1 is cancelled: the realisation is minimal (11 states, \
             controller canonical form per transfer-matrix entry, D = 0). Each communication \
             step is exact for inputs held constant over the step (zero-order hold through the \
             matrix exponential, cached per step length).\n\n\
             Unstable poles at s = 1, 0.03 and 0.4: the open-loop outputs grow without bound."
        }
        PlantKind::ThreeTanks => {
            "dx1/dt = -C1 sg(x1-x3) + q1/S; dx2/dt = C3 sg(x3-x2) - C2 sg(x2) + q2/S; \
             dx3/dt = C1 sg(x1-x3) - C3 sg(x3-x2), with C_n = mu_n Sp sqrt(2g)/S and \
             sg(d) = sign(d) sqrt|d| regularised below |d| = delta as d/(d^2+delta^2)^(1/4). \
             Pump flows u are clamped to [0, q_max]; levels stay in [0, height] (an empty tank \
             cannot drain further, a full one overflows). Integration: Dormand-Prince 5(4) with \
             error control (rtol, atol), steps cut at the communication points."
        }
        PlantKind::Lti => {
            let p = lti(config)?;
            lti_text = format!(
                "x' = A x + B (u + load)(t - dead_time), y = C x, with A = {:?}, B = {:?}, \
                 C = {:?}. Each communication step is exact for inputs held constant over the step \
                 (zero-order hold through the matrix exponential, cached per step length). The \
                 dead time is a whole number of communication steps: the input applied during a \
                 step is the one taken that many steps earlier, and before the start the first one \
                 was held. u_applied = u (no limits).",
                p.a, p.b, p.c
            );
            &lti_text
        }
    };
    let sections = [
        DocSection::text("Model", model_text),
        DocSection::text(
            "Noise",
            "y = y_true + noise_std * n, with n standard normal from SplitMix64-seeded \
             xoshiro256++ and the Marsaglia polar method, one draw per output per communication \
             point (at initialisation and after every fmi2DoStep), in output order; log from \
             libm, so that the draws are the same bits on every platform.",
        ),
        DocSection::preformatted("resources/plant.toml", &config.to_toml_string()),
    ];
    Ok(write_documentation_html(&info, vars.table(), &sections))
}

/// The FMI 3.0 modelDescription.xml of `config`: the same table as the 2.0 one, rendered with
/// arrays and an instantiation token derived as the GUID is.
pub fn model_description_xml_fmi3(config: &PlantConfig) -> Result<String, String> {
    let (info, vars) = description(config)?;
    model_description::fmi3::write_model_description_fmi3_with_token(&info, vars.table())
        .map(|(xml, _)| xml)
}
