//! The paper's two plants, and linear plants of any size, as FMI co-simulation FMUs.
//!
//! One shared library serves every plant: at `fmi2Instantiate` it reads
//! `resources/plant.toml` (a [`PlantConfig`] document: `plant = "linear2x2"`, `"three_tanks"`
//! or `"lti"`, optional `[noise]` and parameter sections), builds the variable table from
//! it and checks that the host's GUID is the GUID of that description. When the host passes no
//! usable resource location, the GUID alone selects the plant if it is the GUID of one of the
//! two default configurations.
//!
//! Variables and value references: see [`description`]. Parameters are `fixed`: set them
//! before `fmi2ExitInitializationMode`, where they are validated. The measured outputs `y[i]`
//! carry noise drawn once per communication point (one draw per output at initialisation and
//! after every `fmi2DoStep`); `y_true[i]` are noise-free.
//!
//! Packaging: `cargo run -p modelfree-plants --bin package-plant-fmus` writes
//! `target/fmus/linear2x2.fmu` and `target/fmus/three_tanks.fmu` (see [`package`]).

#![deny(missing_docs)]

pub mod description;
pub mod package;

use description::{
    seed_from_i32, seed_to_i32, set_tank_param, tank_param, PlantVar, LINEAR_PARAMS, TANK_PARAMS,
};
use fmi2_slave::model::VariableTable;
use fmi2_slave::{FmiVersion, InstantiateContext, Model, ModelError, ModelResult};
use model_description::Declared;
use modelfree_plant_models::{AnyPlant, LtiParams, Plant, PlantConfig, PlantKind};

/// Name of the configuration file in the FMU's `resources/`.
pub const CONFIG_FILE: &str = "plant.toml";

/// The model's part of an FMU state (serde + postcard, inside the layer's versioned,
/// checksummed blob).
#[derive(serde::Serialize, serde::Deserialize)]
struct FmuState {
    /// The parameters as `resources/plant.toml` would hold them.
    config: String,
    /// Whether the parameters changed since the plant was built.
    dirty: bool,
    /// Current inputs.
    u: Vec<f64>,
    /// Current load inputs (a linear plant of any size; empty for the others).
    load: Vec<f64>,
    /// The plant's snapshot, if it was built.
    plant: Option<Vec<u8>>,
}

/// One plant FMU instance.
pub struct PlantFmu {
    /// The FMI variables (fixed for the instance's lifetime).
    vars: Declared<PlantVar>,
    /// Current parameter values (start values, then what the host set).
    config: PlantConfig,
    /// The plant built from `config`, or why it could not be built.
    plant: Result<AnyPlant, String>,
    /// Whether `config` changed since `plant` was built.
    dirty: bool,
    /// Current inputs.
    u: Vec<f64>,
    /// Current load inputs (a linear plant of any size; empty for the others).
    load: Vec<f64>,
    /// u + load, what a plant with load inputs steps with (kept to step without allocating).
    input: Vec<f64>,
}

/// The GUID of the (FMI 2.0) model description of `config`.
pub fn guid_of(config: &PlantConfig) -> Result<String, String> {
    token_of(config, FmiVersion::Fmi2)
}

/// What a host of `standard` passes for `config`: the 2.0 GUID or the 3.0 instantiation token.
pub fn token_of(config: &PlantConfig, version: FmiVersion) -> Result<String, String> {
    let (info, vars) = description::description(config)?;
    model_description::token_for(version, &info, vars.table())
}

/// The configuration an instance must use: `resources/plant.toml`, or else the default
/// configuration whose GUID the host passed.
fn find_config(ctx: &InstantiateContext<'_>) -> ModelResult<PlantConfig> {
    if let Some(dir) = ctx.resource_dir {
        let path = dir.join(CONFIG_FILE);
        match std::fs::read_to_string(&path) {
            Ok(text) => {
                return PlantConfig::from_toml_str(&text)
                    .map_err(|e| ModelError::Error(format!("{}: {e}", path.display())));
            }
            Err(err) => ctx.logger.warning(&format!(
                "cannot read {}: {err}; choosing the plant by GUID",
                path.display()
            )),
        }
    }
    for kind in [PlantKind::Linear2x2, PlantKind::ThreeTanks] {
        let c = PlantConfig::new(kind);
        if token_of(&c, ctx.fmi_version).map_err(ModelError::Error)? == ctx.guid {
            return Ok(c);
        }
    }
    Err(ModelError::Error(format!(
        "no resources/{CONFIG_FILE} and GUID {} is not that of a default plant FMU",
        ctx.guid
    )))
}

impl PlantFmu {
    /// An instance for `config`, refusing a `guid` that is not the GUID (2.0) or instantiation
    /// token (3.0) of its description.
    pub fn from_config(config: PlantConfig, guid: &str, version: FmiVersion) -> ModelResult<Self> {
        let (info, vars) = description::description(&config).map_err(ModelError::Error)?;
        let own = model_description::token_for(version, &info, vars.table())
            .map_err(ModelError::Error)?;
        if own != guid {
            return Err(ModelError::Error(format!(
                "GUID mismatch: the host passed {guid}, resources/{CONFIG_FILE} describes {own}"
            )));
        }
        let plant = config.build().map_err(|e| e.to_string());
        let m = description::n_inputs(&config).map_err(ModelError::Error)?;
        let loads = if config.plant == PlantKind::Lti { m } else { 0 };
        Ok(PlantFmu {
            vars,
            config,
            plant,
            dirty: false,
            u: vec![0.0; m],
            load: vec![0.0; loads],
            input: vec![0.0; m],
        })
    }

    /// The current parameter values as a configuration.
    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// Rebuilds the plant if a parameter changed.
    fn ensure_built(&mut self) {
        if self.dirty {
            self.plant = self.config.build().map_err(|e| e.to_string());
            self.dirty = false;
        }
    }

    /// The plant, or the parameter error as a model error.
    fn plant_mut(&mut self) -> ModelResult<&mut AnyPlant> {
        self.ensure_built();
        self.plant
            .as_mut()
            .map_err(|e| ModelError::Error(format!("invalid parameters: {e}")))
    }

    /// Inputs as applied by the plant: tanks clamp to [0, q_max], the linear plant takes them
    /// as they are.
    fn applied(&self, i: usize) -> f64 {
        match self.config.plant {
            PlantKind::Linear2x2 | PlantKind::Lti => self.u[i],
            PlantKind::ThreeTanks => {
                let q_max = self.config.three_tanks_params().q_max;
                self.u[i].max(0.0).min(q_max)
            }
        }
    }

    /// The value reference of `v` in this instance's table.
    pub fn vr(&self, v: PlantVar) -> Option<u32> {
        self.vars.vr(v)
    }

    /// Value of parameter `i`.
    fn param(&self, i: usize) -> Option<f64> {
        match self.config.plant {
            PlantKind::Linear2x2 => self.config.linear2x2_params().x0.get(i).copied(),
            PlantKind::ThreeTanks => tank_param(&self.config.three_tanks_params(), i),
            PlantKind::Lti => None,
        }
    }

    /// The linear plant's parameters, to change one (the FMU declares them for that plant only).
    fn lti_mut(&mut self) -> ModelResult<&mut LtiParams> {
        self.config
            .lti
            .as_mut()
            .ok_or_else(|| ModelError::Error("not a linear plant of any size".into()))
    }
}

impl Model for PlantFmu {
    fn instantiate(ctx: &InstantiateContext<'_>) -> ModelResult<Self> {
        Self::from_config(find_config(ctx)?, ctx.guid, ctx.fmi_version)
    }

    fn variables(&self) -> &VariableTable {
        self.vars.table()
    }

    fn exit_initialization(&mut self) -> ModelResult<()> {
        self.plant_mut().map(|_| ())
    }

    fn get_real(&mut self, vr: u32) -> f64 {
        let Some(v) = self.vars.binding(vr) else {
            return f64::NAN; // unreachable: the layer validates value references
        };
        match v {
            PlantVar::U(i) => self.u[i],
            PlantVar::UApplied(i) => self.applied(i),
            PlantVar::Y(_) | PlantVar::YTrue(_) => {
                self.ensure_built();
                match (&self.plant, v) {
                    (Ok(p), PlantVar::Y(i)) => p.outputs()[i],
                    (Ok(p), PlantVar::YTrue(i)) => p.true_outputs()[i],
                    // Parameters currently invalid (reported at fmi2ExitInitializationMode).
                    _ => f64::NAN,
                }
            }
            PlantVar::NoiseStd => self.config.noise.std,
            PlantVar::Param(i) => self.param(i).unwrap_or(f64::NAN),
            PlantVar::NoiseSeed => f64::NAN,
            PlantVar::Load(i) => self.load[i],
            PlantVar::X0(i) => self
                .config
                .lti_params()
                .map_or(f64::NAN, |p| p.initial_state()[i]),
            PlantVar::DeadTime => self.config.lti_params().map_or(f64::NAN, |p| p.dead_time),
        }
    }

    fn set_real_cannot_fail(&self, vr: u32) -> bool {
        matches!(
            self.vars.binding(vr),
            Some(PlantVar::U(_) | PlantVar::Load(_))
        )
    }

    fn set_real(&mut self, vr: u32, value: f64) -> ModelResult<()> {
        match self.vars.binding(vr) {
            Some(PlantVar::U(i)) => {
                self.u[i] = value;
                return Ok(());
            }
            Some(PlantVar::Load(i)) => {
                self.load[i] = value;
                return Ok(());
            }
            Some(PlantVar::X0(i)) => {
                let p = self.lti_mut()?;
                let mut x0 = p.initial_state();
                x0[i] = value;
                p.x0 = x0;
            }
            Some(PlantVar::DeadTime) => self.lti_mut()?.dead_time = value,
            Some(PlantVar::NoiseStd) => self.config.noise.std = value,
            Some(PlantVar::Param(i)) => match self.config.plant {
                PlantKind::Linear2x2 if i < LINEAR_PARAMS.len() => {
                    let mut p = self.config.linear2x2_params();
                    p.x0[i] = value;
                    self.config.linear2x2 = Some(p);
                }
                PlantKind::ThreeTanks if i < TANK_PARAMS.len() => {
                    let mut p = self.config.three_tanks_params();
                    set_tank_param(&mut p, i, value);
                    self.config.three_tanks = Some(p);
                }
                _ => return Err(ModelError::Error(format!("Real {vr} cannot be set"))),
            },
            _ => return Err(ModelError::Error(format!("Real {vr} cannot be set"))),
        }
        self.dirty = true;
        Ok(())
    }

    fn get_integer(&mut self, vr: u32) -> ModelResult<i32> {
        match self.vars.binding(vr) {
            Some(PlantVar::NoiseSeed) => {
                seed_to_i32(self.config.noise.seed).map_err(ModelError::Error)
            }
            _ => Err(ModelError::Error(format!("no Integer variable {vr}"))),
        }
    }

    fn set_integer(&mut self, vr: u32, value: i32) -> ModelResult<()> {
        match self.vars.binding(vr) {
            Some(PlantVar::NoiseSeed) => {
                self.config.noise.seed = seed_from_i32(value);
                self.dirty = true;
                Ok(())
            }
            _ => Err(ModelError::Error(format!("no Integer variable {vr}"))),
        }
    }

    fn do_step(&mut self, _current_time: f64, step: f64) -> ModelResult<()> {
        self.plant_mut()?
            .check_step(step)
            .map_err(ModelError::Error)?;
        let Self {
            plant,
            u,
            load,
            input,
            ..
        } = self;
        let plant = plant.as_mut().expect("built by plant_mut");
        if load.is_empty() {
            plant.step(u, step);
        } else {
            for ((x, u), l) in input.iter_mut().zip(u.iter()).zip(load.iter()) {
                *x = u + l;
            }
            plant.step(input, step);
        }
        Ok(())
    }

    fn save_state(&self, out: &mut Vec<u8>) {
        let state = FmuState {
            config: self.config.to_toml_string(),
            dirty: self.dirty,
            u: self.u.clone(),
            load: self.load.clone(),
            plant: self.plant.as_ref().ok().map(|p| {
                let mut snap = Vec::new();
                p.save_state(&mut snap);
                snap
            }),
        };
        *out = postcard::to_extend(&state, std::mem::take(out)).expect("serialising to a Vec");
    }

    fn restore_state(&mut self, bytes: &[u8]) -> ModelResult<()> {
        let bad = |m: &str| ModelError::Error(format!("plant FMU state: {m}"));
        let (s, rest): (FmuState, _) =
            postcard::take_from_bytes(bytes).map_err(|e| bad(&e.to_string()))?;
        if !rest.is_empty() {
            return Err(bad("trailing bytes"));
        }
        let config = PlantConfig::from_toml_str(&s.config).map_err(|e| bad(&e.to_string()))?;
        if config.plant != self.config.plant
            || s.u.len() != self.u.len()
            || s.load.len() != self.load.len()
        {
            return Err(bad("state of another plant"));
        }
        let (plant, dirty) = match s.plant {
            Some(snap) => {
                let mut p = config.build().map_err(|e| bad(&e.to_string()))?;
                p.restore_state(&snap).map_err(|e| bad(&e.to_string()))?;
                (Ok(p), s.dirty)
            }
            // No plant at save time (invalid parameters): rebuilt from the config when needed.
            None => (Err("not built".to_string()), true),
        };
        self.config = config;
        self.dirty = dirty;
        self.u = s.u;
        self.load = s.load;
        self.plant = plant;
        Ok(())
    }
}

// A library speaks one standard: the FMI 3.0 one is this crate built with `--features fmi3`.
#[cfg(not(feature = "fmi3"))]
fmi2_slave::export_fmi2!(crate::PlantFmu);
#[cfg(feature = "fmi3")]
fmi2_slave::export_fmi3!(crate::PlantFmu);

#[cfg(test)]
mod tests;
