//! The paper's two plants as FMI 2.0 co-simulation FMUs.
//!
//! One shared library serves both plants: at `fmi2Instantiate` it reads
//! `resources/plant.toml` (a [`PlantConfig`] document: `plant = "linear2x2"` or
//! `"three_tanks"`, optional `[noise]` and parameter sections), builds the variable table from
//! it and checks that the host's GUID is the GUID of that description. When the host passes no
//! usable resource location, the GUID alone selects the plant if it is the GUID of one of the
//! two default configurations.
//!
//! Variables and value references: see [`description`]. Parameters are `fixed`: set them
//! before `fmi2ExitInitializationMode`, where they are validated. The measured outputs `y[i]`
//! carry noise drawn once per communication point (one draw per output at initialisation and
//! after every `fmi2DoStep`); `y_true[i]` are noise-free.
//!
//! Packaging: `cargo run -p modelfree-plant-fmu --bin package-plant-fmus` writes
//! `target/fmus/linear2x2.fmu` and `target/fmus/three_tanks.fmu` (see [`package`]).

#![deny(missing_docs)]

pub mod description;
pub mod package;

use description::{
    n_outputs, seed_from_i32, seed_to_i32, set_tank_param, tank_param, LINEAR_PARAMS, TANK_PARAMS,
    VR_NOISE_SEED, VR_NOISE_STD, VR_PARAM, VR_U, VR_U_APPLIED, VR_Y, VR_Y_TRUE,
};
use fmi2_slave::model::VariableTable;
use fmi2_slave::{InstantiateContext, Model, ModelError, ModelResult};
use modelfree_plants::{AnyPlant, Plant, PlantConfig, PlantKind};

/// Name of the configuration file in the FMU's `resources/`.
pub const CONFIG_FILE: &str = "plant.toml";

/// Version byte of the model part of an FMU state.
const STATE_VERSION: u8 = 1;

/// One plant FMU instance.
pub struct PlantFmu {
    /// The FMI variables (fixed for the instance's lifetime).
    table: VariableTable,
    /// Current parameter values (start values, then what the host set).
    config: PlantConfig,
    /// The plant built from `config`, or why it could not be built.
    plant: Result<AnyPlant, String>,
    /// Whether `config` changed since `plant` was built.
    dirty: bool,
    /// Current inputs.
    u: [f64; 2],
}

/// The GUID of the model description of `config`.
pub fn guid_of(config: &PlantConfig) -> Result<String, String> {
    let (info, table) = description::description(config)?;
    Ok(model_description::guid_for(&info, &table))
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
        if guid_of(&c).map_err(ModelError::Error)? == ctx.guid {
            return Ok(c);
        }
    }
    Err(ModelError::Error(format!(
        "no resources/{CONFIG_FILE} and GUID {} is not that of a default plant FMU",
        ctx.guid
    )))
}

impl PlantFmu {
    /// An instance for `config`, refusing a `guid` that is not the GUID of its description.
    pub fn from_config(config: PlantConfig, guid: &str) -> ModelResult<Self> {
        let (info, table) = description::description(&config).map_err(ModelError::Error)?;
        let own = model_description::guid_for(&info, &table);
        if own != guid {
            return Err(ModelError::Error(format!(
                "GUID mismatch: the host passed {guid}, resources/{CONFIG_FILE} describes {own}"
            )));
        }
        let plant = config.build().map_err(|e| e.to_string());
        Ok(PlantFmu {
            table,
            config,
            plant,
            dirty: false,
            u: [0.0; 2],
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
            PlantKind::Linear2x2 => self.u[i],
            PlantKind::ThreeTanks => {
                let q_max = self.config.three_tanks_params().q_max;
                self.u[i].max(0.0).min(q_max)
            }
        }
    }

    /// Parameter value by Real value reference.
    fn param(&self, vr: u32) -> Option<f64> {
        if vr == VR_NOISE_STD {
            return Some(self.config.noise.std);
        }
        let i = vr.checked_sub(VR_PARAM)? as usize;
        match self.config.plant {
            PlantKind::Linear2x2 => self.config.linear2x2_params().x0.get(i).copied(),
            PlantKind::ThreeTanks => tank_param(&self.config.three_tanks_params(), i),
        }
    }
}

impl Model for PlantFmu {
    fn instantiate(ctx: &InstantiateContext<'_>) -> ModelResult<Self> {
        Self::from_config(find_config(ctx)?, ctx.guid)
    }

    fn variables(&self) -> &VariableTable {
        &self.table
    }

    fn exit_initialization(&mut self) -> ModelResult<()> {
        self.plant_mut().map(|_| ())
    }

    fn get_real(&mut self, vr: u32) -> f64 {
        let n = n_outputs(self.config.plant) as u32;
        if (VR_U..VR_U + 2).contains(&vr) {
            return self.u[(vr - VR_U) as usize];
        }
        if (VR_U_APPLIED..VR_U_APPLIED + 2).contains(&vr) {
            return self.applied((vr - VR_U_APPLIED) as usize);
        }
        if (VR_Y..VR_Y + n).contains(&vr) || (VR_Y_TRUE..VR_Y_TRUE + n).contains(&vr) {
            self.ensure_built();
            return match &self.plant {
                Ok(p) if vr < VR_Y_TRUE => p.outputs()[(vr - VR_Y) as usize],
                Ok(p) => p.true_outputs()[(vr - VR_Y_TRUE) as usize],
                // Parameters currently invalid (reported at fmi2ExitInitializationMode).
                Err(_) => f64::NAN,
            };
        }
        self.param(vr).unwrap_or(f64::NAN)
    }

    fn set_real_cannot_fail(&self, vr: u32) -> bool {
        (VR_U..VR_U + 2).contains(&vr)
    }

    fn set_real(&mut self, vr: u32, value: f64) -> ModelResult<()> {
        if (VR_U..VR_U + 2).contains(&vr) {
            self.u[(vr - VR_U) as usize] = value;
            return Ok(());
        }
        if vr == VR_NOISE_STD {
            self.config.noise.std = value;
            self.dirty = true;
            return Ok(());
        }
        let i = vr
            .checked_sub(VR_PARAM)
            .map(|i| i as usize)
            .ok_or_else(|| ModelError::Error(format!("Real {vr} cannot be set")))?;
        match self.config.plant {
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
        }
        self.dirty = true;
        Ok(())
    }

    fn get_integer(&mut self, vr: u32) -> ModelResult<i32> {
        if vr == VR_NOISE_SEED {
            return seed_to_i32(self.config.noise.seed).map_err(ModelError::Error);
        }
        Err(ModelError::Error(format!("no Integer variable {vr}")))
    }

    fn set_integer(&mut self, vr: u32, value: i32) -> ModelResult<()> {
        if vr == VR_NOISE_SEED {
            self.config.noise.seed = seed_from_i32(value);
            self.dirty = true;
            return Ok(());
        }
        Err(ModelError::Error(format!("no Integer variable {vr}")))
    }

    fn do_step(&mut self, _current_time: f64, step: f64) -> ModelResult<()> {
        let u = self.u;
        let plant = self.plant_mut()?;
        plant.step(&u, step);
        Ok(())
    }

    fn save_state(&self, out: &mut Vec<u8>) {
        // version, config TOML (u64 length + UTF-8), dirty flag, u (2 x f64), plant flag +
        // plant snapshot.
        out.push(STATE_VERSION);
        let toml = self.config.to_toml_string();
        out.extend_from_slice(&(toml.len() as u64).to_le_bytes());
        out.extend_from_slice(toml.as_bytes());
        out.push(u8::from(self.dirty));
        for v in self.u {
            out.extend_from_slice(&v.to_le_bytes());
        }
        match &self.plant {
            Ok(p) => {
                out.push(1);
                p.save_state(out);
            }
            Err(_) => out.push(0),
        }
    }

    fn restore_state(&mut self, bytes: &[u8]) -> ModelResult<()> {
        let bad = |m: &str| ModelError::Error(format!("plant FMU state: {m}"));
        let take = |b: &mut &[u8], n: usize| -> ModelResult<Vec<u8>> {
            if b.len() < n {
                return Err(bad("truncated"));
            }
            let (h, t) = b.split_at(n);
            *b = t;
            Ok(h.to_vec())
        };
        let mut b = bytes;
        if take(&mut b, 1)?[0] != STATE_VERSION {
            return Err(bad("unknown version"));
        }
        let len = u64::from_le_bytes(take(&mut b, 8)?.try_into().expect("8 bytes"));
        let len = usize::try_from(len).map_err(|_| bad("bad length"))?;
        let toml = String::from_utf8(take(&mut b, len)?).map_err(|_| bad("config not UTF-8"))?;
        let config = PlantConfig::from_toml_str(&toml).map_err(|e| bad(&e.to_string()))?;
        if config.plant != self.config.plant {
            return Err(bad("state of the other plant"));
        }
        let dirty = match take(&mut b, 1)?[0] {
            0 => false,
            1 => true,
            _ => return Err(bad("bad flag")),
        };
        let mut u = [0.0; 2];
        for v in &mut u {
            *v = f64::from_le_bytes(take(&mut b, 8)?.try_into().expect("8 bytes"));
        }
        let (plant, dirty) = match take(&mut b, 1)?[0] {
            1 => {
                let mut p = config.build().map_err(|e| bad(&e.to_string()))?;
                p.restore_state(b).map_err(|e| bad(&e.to_string()))?;
                (Ok(p), dirty)
            }
            // No plant at save time (invalid parameters): rebuild from the config when needed.
            0 if b.is_empty() => (Err("not built".to_string()), true),
            _ => return Err(bad("bad plant flag or trailing bytes")),
        };
        self.config = config;
        self.dirty = dirty;
        self.u = u;
        self.plant = plant;
        Ok(())
    }
}

fmi2_slave::export_fmi2!(crate::PlantFmu);

#[cfg(test)]
mod tests;
