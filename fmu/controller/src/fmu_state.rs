//! The controller FMU's part of an FMU state, derived with serde and encoded with postcard:
//! [`STATE_FORMAT`], the FMU's [`Data`], where the current instant's sample stands, and the
//! controller's tunables and state. The generic layer wraps it with its own header (magic,
//! format version, GUID hash) and checksum (fmu/fmi2/src/fmustate.rs). [`decode`] reads the
//! payload (tools that inspect FMU states use it too); [`ControllerFmu::validate`] is the one
//! check a decoded state passes before anything of it is taken.

use modelfree_core::controller::{ControllerConfig, State, Tunables, Undo};

use crate::sampling::{Inputs, Sampling};
use crate::ControllerFmu;

/// Format of the payload; a state of another format is refused.
pub const STATE_FORMAT: u32 = 5;

/// The settings an instance's structure is built from (settable before initialisation): a
/// state saved with others is restored by rebuilding for them.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Structure {
    /// `sample_period` (s).
    pub sample_period: f64,
    /// `window[j]` (s).
    pub windows: Vec<f64>,
}

impl Structure {
    /// The structure of a configuration.
    pub fn of(cfg: &ControllerConfig) -> Self {
        Structure {
            sample_period: cfg.sample_period,
            windows: cfg.channel.iter().map(|c| c.estimator.window).collect(),
        }
    }

    /// Equal to the bit.
    fn same(&self, o: &Structure) -> bool {
        self.sample_period.to_bits() == o.sample_period.to_bits()
            && self.windows.len() == o.windows.len()
            && (self.windows.iter().zip(&o.windows)).all(|(a, b)| a.to_bits() == b.to_bits())
    }
}

modelfree_core::plain_data! {
    /// The FMU's own data: everything an FMU state holds besides the controller's parts.
    pub struct Data {
        /// What the controller was built for.
        pub structure: Structure,
        /// Start time of the experiment (s): sampling instants are counted from it.
        pub start_time: f64,
        /// The current instant (s).
        pub time: f64,
        /// The input values held (see `sampling::Inputs`).
        pub inputs: Vec<f64>,
        /// What undoing the sample of the current instant needs, to redo it.
        pub before: Undo,
    }
}

/// Where the current instant's sample stands, as saved: its instant, and whether a change
/// since must redo it.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Taken {
    /// Instant of the sample last taken.
    pub at: Option<f64>,
    /// Inputs or tunables differ from those it used.
    pub redo: bool,
}

/// A decoded payload: (format, data, sample, controller tunables, controller state).
pub type Decoded = (u32, Data, Taken, Tunables, State);

/// Decode a payload into `place`, reusing its storage (no allocation when the shapes agree).
/// Nothing is checked beyond the encoding: see [`ControllerFmu::validate`].
pub fn decode(bytes: &[u8], place: &mut Decoded) -> Result<(), String> {
    use serde::Deserialize;
    let mut de = postcard::Deserializer::from_bytes(bytes);
    Decoded::deserialize_in_place(&mut de, place).map_err(|e| e.to_string())?;
    let rest = de.finalize().map_err(|e| e.to_string())?;
    if !rest.is_empty() {
        return Err(format!("{} bytes after the end", rest.len()));
    }
    Ok(())
}

/// The payload of a decoded state (what [`decode`] reads back).
pub fn encode(d: &Decoded) -> Vec<u8> {
    postcard::to_allocvec(d).expect("serialising to a Vec")
}

impl ControllerFmu {
    /// The payload of an FMU state of this instance.
    pub(crate) fn encode(&self, out: &mut Vec<u8>) {
        let taken = Taken {
            at: self.sampling.at(),
            redo: self.sampling.at().is_some() && self.changed_since_sample(&mut Vec::new()),
        };
        let value = (
            STATE_FORMAT,
            &self.data,
            taken,
            self.ctrl.tunables(),
            self.ctrl.state(),
        );
        *out = postcard::to_extend(&value, std::mem::take(out)).expect("serialising to a Vec");
    }

    /// The one check of a decoded state against this instance (built for `d`'s structure):
    /// its format, its times, the number of inputs, and the controller's parts (tunables as
    /// the setters accept them, states its estimators can continue from).
    pub(crate) fn validate(&self, d: &Decoded) -> Result<(), String> {
        let (format, data, taken, tunables, state) = d;
        if *format != STATE_FORMAT {
            return Err(format!(
                "format {format}, this FMU reads format {STATE_FORMAT}"
            ));
        }
        let finite = data.start_time.is_finite()
            && data.time.is_finite()
            && taken.at.is_none_or(f64::is_finite);
        if !finite {
            return Err("a time is not finite".into());
        }
        if data.inputs.len() != Inputs::len(self.cfg.m()) {
            return Err("inputs of another number of channels".into());
        }
        self.ctrl
            .check_tunables(tunables)
            .map_err(|e| e.to_string())?;
        self.ctrl.check_state(state).map_err(|e| e.to_string())?;
        self.ctrl
            .check_undo(&data.before)
            .map_err(|e| e.to_string())?;
        Ok(())
    }

    /// Take a decoded state, checked by [`ControllerFmu::validate`] first: exchanged with this
    /// instance's (no allocation; `d` then holds the old one). On error nothing changes.
    pub(crate) fn take(&mut self, d: &mut Decoded) -> Result<(), String> {
        self.validate(d)?;
        let (_, data, taken, tunables, state) = d;
        self.ctrl
            .swap_parts(tunables, state)
            .map_err(|e| e.to_string())?;
        std::mem::swap(&mut self.data, data);
        self.sampled_inputs.copy_from_slice(&self.data.inputs);
        self.sampling = match (taken.at, taken.redo) {
            (None, _) => Sampling::Due,
            (Some(at), false) => Sampling::Taken { at },
            (Some(at), true) => Sampling::Stale { at },
        };
        self.failure = None;
        Ok(())
    }

    /// The structure a decoded state was saved with, if it differs from this instance's
    /// (then it is restored by rebuilding).
    pub(crate) fn other_structure<'a>(&self, d: &'a Decoded) -> Option<&'a Structure> {
        let saved = &d.1.structure;
        (self.rebuild || !saved.same(&self.data.structure)).then_some(saved)
    }
}
