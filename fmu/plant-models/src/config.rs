//! A plant, chosen and parametrised by a small TOML document (the plant FMU reads one from its
//! `resources/`).
//!
//! ```toml
//! plant = "three_tanks"        # or "linear2x2"
//!
//! [noise]                      # optional; defaults std = 0, seed = 0
//! std = 0.01                   # output units (m for the tanks)
//! seed = 42                    # any u64; above 2^63 - 1 written as the negative i64 of the same bits
//!
//! [three_tanks]                # optional; only for plant = "three_tanks"; fields of ThreeTanksParams
//! q_max = 1e-4
//! x0 = [0.1, 0.05, 0.08]
//!
//! # [linear2x2]                # only for plant = "linear2x2"; fields of Linear2x2Params
//! # x0 = [0.0, ...]            # 11 values
//! ```
//!
//! A linear plant of any size (`plant = "lti"`, [`LtiParams`]):
//!
//! ```toml
//! plant = "lti"
//! [lti]
//! name = "FirstOrderDeadTime"
//! a = [[-1.0]]
//! b = [[2.0]]
//! c = [[1.0]]
//! dead_time = 0.2              # s, whole communication steps
//! ```
//!
//! Unknown keys are errors.

use crate::{Linear2x2, Linear2x2Params, Lti, LtiParams, NoiseParams, Noisy, ParamError, Plant};
use crate::{ThreeTanks, ThreeTanksParams};
use serde::{Deserialize, Serialize};

/// Which plant.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum PlantKind {
    /// The paper's linear 2x2 system ([`Linear2x2`]).
    #[serde(rename = "linear2x2")]
    Linear2x2,
    /// The three tanks ([`ThreeTanks`]).
    #[serde(rename = "three_tanks")]
    ThreeTanks,
    /// A linear plant of any size with an input dead time ([`Lti`]).
    #[serde(rename = "lti")]
    Lti,
}

/// A plant choice with its parameters and output noise (the TOML document above).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    /// Which plant.
    pub plant: PlantKind,
    /// Output noise parameters.
    #[serde(default)]
    pub noise: NoiseParams,
    /// Parameters of the linear plant (only with `plant = "linear2x2"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub linear2x2: Option<Linear2x2Params>,
    /// Parameters of the three tanks (only with `plant = "three_tanks"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub three_tanks: Option<ThreeTanksParams>,
    /// The linear plant (required with `plant = "lti"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lti: Option<LtiParams>,
}

impl PlantConfig {
    /// The default configuration of `kind` (paper parameters, no noise).
    pub fn new(kind: PlantKind) -> Self {
        Self {
            plant: kind,
            noise: NoiseParams::default(),
            linear2x2: None,
            three_tanks: None,
            lti: None,
        }
    }

    /// The configuration of the linear plant `params` (no noise).
    pub fn lti(params: LtiParams) -> Self {
        Self {
            lti: Some(params),
            ..Self::new(PlantKind::Lti)
        }
    }

    /// Parses and checks a TOML document.
    pub fn from_toml_str(text: &str) -> Result<Self, ParamError> {
        let c: Self = toml::from_str(text).map_err(|e| ParamError(format!("plant TOML: {e}")))?;
        c.check_sections()?;
        Ok(c)
    }

    /// The TOML text of this configuration.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("plant configuration serialises")
    }

    /// The section each kind reads.
    fn section(kind: PlantKind) -> &'static str {
        match kind {
            PlantKind::Linear2x2 => "linear2x2",
            PlantKind::ThreeTanks => "three_tanks",
            PlantKind::Lti => "lti",
        }
    }

    /// Errors if a parameter section of another plant is present, or `[lti]` is missing.
    fn check_sections(&self) -> Result<(), ParamError> {
        let given = [
            (PlantKind::Linear2x2, self.linear2x2.is_some()),
            (PlantKind::ThreeTanks, self.three_tanks.is_some()),
            (PlantKind::Lti, self.lti.is_some()),
        ];
        let plant = Self::section(self.plant);
        for (kind, present) in given {
            if present && kind != self.plant {
                let other = Self::section(kind);
                return Err(ParamError(format!(
                    "plant TOML: [{other}] given but plant = \"{plant}\""
                )));
            }
        }
        if self.plant == PlantKind::Lti && self.lti.is_none() {
            return Err(ParamError(
                "plant TOML: plant = \"lti\" needs an [lti] section (name, a, b, c)".into(),
            ));
        }
        Ok(())
    }

    /// Parameters of the linear plant of any size (None unless `plant = "lti"`).
    pub fn lti_params(&self) -> Option<&LtiParams> {
        self.lti.as_ref()
    }

    /// Parameters of the linear plant (defaults where the section is absent).
    pub fn linear2x2_params(&self) -> Linear2x2Params {
        self.linear2x2.clone().unwrap_or_default()
    }

    /// Parameters of the three tanks (defaults where the section is absent).
    pub fn three_tanks_params(&self) -> ThreeTanksParams {
        self.three_tanks.clone().unwrap_or_default()
    }

    /// Builds the plant (with its noise wrapper); errors on invalid parameters.
    pub fn build(&self) -> Result<AnyPlant, ParamError> {
        self.check_sections()?;
        if !(self.noise.std.is_finite() && self.noise.std >= 0.0) {
            return Err(ParamError(format!(
                "noise std must be finite and >= 0, got {}",
                self.noise.std
            )));
        }
        Ok(match self.plant {
            PlantKind::Linear2x2 => AnyPlant::Linear2x2(Box::new(Noisy::new(
                Linear2x2::new(&self.linear2x2_params())?,
                self.noise,
            ))),
            PlantKind::ThreeTanks => AnyPlant::ThreeTanks(Box::new(Noisy::new(
                ThreeTanks::new(self.three_tanks_params())?,
                self.noise,
            ))),
            PlantKind::Lti => AnyPlant::Lti(Box::new(Noisy::new(
                Lti::new(self.lti.as_ref().expect("checked by check_sections"))?,
                self.noise,
            ))),
        })
    }
}

/// Either plant with its output noise; `Clone` gives a complete snapshot (FMU state save).
#[derive(Clone, Debug)]
pub enum AnyPlant {
    /// The linear 2x2 plant.
    Linear2x2(Box<Noisy<Linear2x2>>),
    /// The three tanks.
    ThreeTanks(Box<Noisy<ThreeTanks>>),
    /// A linear plant of any size.
    Lti(Box<Noisy<Lti>>),
}

impl AnyPlant {
    /// The plant as a trait object.
    fn dyn_ref(&self) -> &dyn Plant {
        match self {
            AnyPlant::Linear2x2(p) => p.as_ref(),
            AnyPlant::ThreeTanks(p) => p.as_ref(),
            AnyPlant::Lti(p) => p.as_ref(),
        }
    }

    /// The plant as a mutable trait object.
    fn dyn_mut(&mut self) -> &mut dyn Plant {
        match self {
            AnyPlant::Linear2x2(p) => p.as_mut(),
            AnyPlant::ThreeTanks(p) => p.as_mut(),
            AnyPlant::Lti(p) => p.as_mut(),
        }
    }

    /// Which plant this is.
    pub fn kind(&self) -> PlantKind {
        match self {
            AnyPlant::Linear2x2(_) => PlantKind::Linear2x2,
            AnyPlant::ThreeTanks(_) => PlantKind::ThreeTanks,
            AnyPlant::Lti(_) => PlantKind::Lti,
        }
    }

    /// Why a step of `h` s cannot be taken (the linear plant's dead time is whole steps of
    /// one step length); [`Plant::step`] panics where this refuses.
    pub fn check_step(&self, h: f64) -> Result<(), String> {
        match self {
            AnyPlant::Lti(p) => p.inner().check_step(h).map(|_| ()),
            _ => Ok(()),
        }
    }

    /// Noise-free outputs at the current time.
    pub fn true_outputs(&self) -> &[f64] {
        match self {
            AnyPlant::Linear2x2(p) => p.true_outputs(),
            AnyPlant::ThreeTanks(p) => p.true_outputs(),
            AnyPlant::Lti(p) => p.true_outputs(),
        }
    }
}

impl Plant for AnyPlant {
    fn n_inputs(&self) -> usize {
        self.dyn_ref().n_inputs()
    }
    fn n_outputs(&self) -> usize {
        self.dyn_ref().n_outputs()
    }
    fn time(&self) -> f64 {
        self.dyn_ref().time()
    }
    fn outputs(&self) -> &[f64] {
        self.dyn_ref().outputs()
    }
    fn state(&self) -> &[f64] {
        self.dyn_ref().state()
    }
    fn step(&mut self, u: &[f64], h: f64) {
        self.dyn_mut().step(u, h)
    }
    fn reset(&mut self) {
        self.dyn_mut().reset()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_three_tanks_with_overrides() {
        let c = PlantConfig::from_toml_str(
            "plant = \"three_tanks\"\n[noise]\nstd = 0.01\nseed = 9\n[three_tanks]\nq_max = 2e-4\nx0 = [0.1, 0.2, 0.3]\n",
        )
        .unwrap();
        assert_eq!(c.plant, PlantKind::ThreeTanks);
        assert_eq!(c.noise.std, 0.01);
        assert_eq!(c.noise.seed, 9);
        let p = c.three_tanks_params();
        assert_eq!(p.q_max, 2e-4);
        assert_eq!(p.mu2, 0.675, "unspecified fields keep their defaults");
        let plant = c.build().unwrap();
        assert_eq!(plant.kind(), PlantKind::ThreeTanks);
        assert_eq!(plant.n_outputs(), 3);
        assert_eq!(plant.true_outputs(), &[0.1, 0.2, 0.3]);
        assert_ne!(plant.outputs(), plant.true_outputs(), "noise is on");
    }

    #[test]
    fn every_seed_serialises_and_reads_back() {
        // The FMU's Integer noise_seed -17 sign-extends to 2^64 - 17, past TOML's i64: the
        // configuration must still serialise (an FMU state holds it).
        for seed in [0, 9, u64::MAX - 16, u64::MAX] {
            let mut c = PlantConfig::new(PlantKind::ThreeTanks);
            c.noise.seed = seed;
            let back = PlantConfig::from_toml_str(&c.to_toml_string()).unwrap();
            assert_eq!(back.noise.seed, seed);
        }
    }

    #[test]
    fn parses_linear_defaults_and_round_trips() {
        let c = PlantConfig::from_toml_str("plant = \"linear2x2\"").unwrap();
        let plant = c.build().unwrap();
        assert_eq!(plant.kind(), PlantKind::Linear2x2);
        assert_eq!(plant.n_outputs(), 2);
        assert_eq!(plant.outputs(), &[0.0, 0.0], "std 0: measured = true");
        let mut c2 = PlantConfig::new(PlantKind::ThreeTanks);
        c2.three_tanks = Some(ThreeTanksParams {
            height: 0.5,
            ..Default::default()
        });
        c2.noise.seed = 77;
        let back = PlantConfig::from_toml_str(&c2.to_toml_string()).unwrap();
        assert_eq!(back, c2);
    }

    #[test]
    fn parses_an_lti_plant_and_round_trips() {
        let text = "plant = \"lti\"\n[lti]\nname = \"FirstOrder\"\na = [[-1.0]]\nb = [[2.0]]\nc = [[1.0]]\ndead_time = 0.2\n";
        let c = PlantConfig::from_toml_str(text).unwrap();
        assert_eq!(c.plant, PlantKind::Lti);
        assert_eq!(c.lti_params().unwrap().dead_time, 0.2);
        assert_eq!(PlantConfig::from_toml_str(&c.to_toml_string()).unwrap(), c);
        let p = c.build().unwrap();
        assert_eq!((p.n_inputs(), p.n_outputs()), (1, 1));
        assert!(p
            .check_step(0.03)
            .unwrap_err()
            .contains("not a whole number"));
        let e = PlantConfig::from_toml_str("plant = \"lti\"\n").unwrap_err();
        assert!(e.0.contains("needs an [lti] section"), "{e}");
        let e = PlantConfig::from_toml_str(&format!("{text}[three_tanks]\n")).unwrap_err();
        assert!(
            e.0.contains("[three_tanks] given but plant = \"lti\""),
            "{e}"
        );
    }

    #[test]
    fn rejects_bad_documents() {
        for text in [
            "plant = \"pendulum\"",
            "plant = \"linear2x2\"\ncolour = 1",
            "plant = \"linear2x2\"\n[three_tanks]\nq_max = 1.0",
            "plant = \"three_tanks\"\n[three_tanks]\nqmax = 1.0",
            "[noise]\nstd = 0.1",
        ] {
            assert!(PlantConfig::from_toml_str(text).is_err(), "{text}");
        }
        let c =
            PlantConfig::from_toml_str("plant = \"linear2x2\"\n[linear2x2]\nx0 = [1.0]").unwrap();
        assert!(c.build().is_err(), "x0 must have 11 values");
        let c = PlantConfig::from_toml_str("plant = \"linear2x2\"\n[noise]\nstd = -1.0").unwrap();
        assert!(c.build().is_err());
    }

    #[test]
    fn snapshot_by_clone_continues_identically() {
        let mut c = PlantConfig::new(PlantKind::ThreeTanks);
        c.noise.std = 0.01;
        let mut p = c.build().unwrap();
        for _ in 0..7 {
            p.step(&[5e-5, 2e-5], 0.1);
        }
        let mut q = p.clone();
        for _ in 0..20 {
            p.step(&[6e-5, 1e-5], 0.1);
            q.step(&[6e-5, 1e-5], 0.1);
            assert_eq!(p.outputs(), q.outputs());
        }
    }
}
