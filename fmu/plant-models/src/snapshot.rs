//! Byte snapshots of a plant's dynamic state (for FMU state save/restore).
//!
//! A snapshot holds everything that evolves during a simulation — states, time, integrator step
//! proposal and statistics, pump flows applied, noise generator state and the current
//! measurement — but not the parameters: restore it into a plant built from the same
//! [`PlantConfig`](crate::PlantConfig). Continuing from a restored snapshot is bit-identical to
//! continuing from the saved plant (the linear plant's cached discretisation is not stored; it
//! is recomputed deterministically from the same step length).
//!
//! The snapshot is plain data ([`Snapshot`], derived serde) encoded with postcard; the FMU
//! wraps it in the FMI layer's versioned, checksummed blob.

use serde::{Deserialize, Serialize};

use crate::config::AnyPlant;
use crate::linear::{Linear2x2, N_STATES};
use crate::lti::Lti;
use crate::noise::{Gaussian, Noisy};
use crate::tanks::{ThreeTanks, ThreeTanksStats};
use crate::{ParamError, Plant};

/// What evolves in the output noise: the generator and the current measurement.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct NoiseState {
    gen: Gaussian,
    measured: Vec<f64>,
}

/// The dynamic state of either plant.
#[derive(Clone, Debug, Serialize, Deserialize)]
enum Snapshot {
    Linear2x2 {
        noise: NoiseState,
        x: Vec<f64>,
        t: f64,
    },
    ThreeTanks {
        noise: NoiseState,
        x: [f64; 3],
        t: f64,
        /// The integrator's next step proposal (s).
        h_next: f64,
        applied: [f64; 2],
        stats: ThreeTanksStats,
    },
    Lti {
        noise: NoiseState,
        x: Vec<f64>,
        t: f64,
        /// The inputs waiting out the dead time, and the step length they were taken at.
        queue: Option<(f64, Vec<Vec<f64>>)>,
    },
}

fn bad(what: &str) -> ParamError {
    ParamError(format!("plant snapshot: {what}"))
}

impl<P: Plant> Noisy<P> {
    fn noise_state(&self) -> NoiseState {
        NoiseState {
            gen: self.gen.clone(),
            measured: self.measured.clone(),
        }
    }

    fn set_noise_state(&mut self, n: NoiseState) -> Result<(), ParamError> {
        if n.measured.len() != self.measured.len() {
            return Err(bad("wrong number of outputs"));
        }
        self.gen = n.gen;
        self.measured = n.measured;
        Ok(())
    }
}

impl AnyPlant {
    fn snapshot(&self) -> Snapshot {
        match self {
            AnyPlant::Linear2x2(p) => Snapshot::Linear2x2 {
                noise: p.noise_state(),
                x: p.inner().state().to_vec(),
                t: p.inner().time(),
            },
            AnyPlant::ThreeTanks(p) => {
                let q: &ThreeTanks = p.inner();
                Snapshot::ThreeTanks {
                    noise: p.noise_state(),
                    x: q.x,
                    t: q.t,
                    h_next: q.h_next,
                    applied: q.applied,
                    stats: q.stats,
                }
            }
            AnyPlant::Lti(p) => Snapshot::Lti {
                noise: p.noise_state(),
                x: p.inner().state().to_vec(),
                t: p.inner().time(),
                queue: p
                    .inner()
                    .queue
                    .as_ref()
                    .map(|(h, q)| (*h, q.iter().cloned().collect())),
            },
        }
    }

    /// Appends a snapshot of the dynamic state to `out`.
    pub fn save_state(&self, out: &mut Vec<u8>) {
        *out = postcard::to_extend(&self.snapshot(), std::mem::take(out))
            .expect("serialising to a Vec");
    }

    /// Restores a snapshot written by [`save_state`](Self::save_state) of a plant of the same
    /// kind and configuration. Atomic: on error `self` is unchanged.
    pub fn restore_state(&mut self, bytes: &[u8]) -> Result<(), ParamError> {
        let (snap, rest): (Snapshot, _) =
            postcard::take_from_bytes(bytes).map_err(|e| bad(&format!("not a snapshot ({e})")))?;
        if !rest.is_empty() {
            return Err(bad("trailing bytes"));
        }
        let mut next = self.clone();
        match (&mut next, snap) {
            (AnyPlant::Linear2x2(p), Snapshot::Linear2x2 { noise, x, t }) => {
                if x.len() != N_STATES {
                    return Err(bad("wrong number of states"));
                }
                p.set_noise_state(noise)?;
                let q: &mut Linear2x2 = p.inner_mut();
                q.set_state(&x);
                q.set_time(t);
            }
            (
                AnyPlant::ThreeTanks(p),
                Snapshot::ThreeTanks {
                    noise,
                    x,
                    t,
                    h_next,
                    applied,
                    stats,
                },
            ) => {
                if !(h_next.is_finite() && h_next > 0.0) {
                    return Err(bad("bad step proposal"));
                }
                p.set_noise_state(noise)?;
                let q = p.inner_mut();
                (q.x, q.t, q.h_next, q.applied, q.stats) = (x, t, h_next, applied, stats);
            }
            (AnyPlant::Lti(p), Snapshot::Lti { noise, x, t, queue }) => {
                let q: &mut Lti = p.inner_mut();
                if x.len() != q.state().len() {
                    return Err(bad("wrong number of states"));
                }
                let m = q.n_inputs();
                if queue
                    .as_ref()
                    .is_some_and(|(_, v)| v.iter().any(|u| u.len() != m))
                {
                    return Err(bad("wrong number of inputs"));
                }
                p.set_noise_state(noise)?;
                let q = p.inner_mut();
                q.set_state(&x, t);
                q.queue = queue.map(|(h, v)| (h, v.into()));
            }
            _ => return Err(bad("other plant kind")),
        }
        *self = next;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::{Plant, PlantConfig, PlantKind};

    fn roundtrip(kind: PlantKind, u: [f64; 2], h: f64) {
        roundtrip_of(PlantConfig::new(kind), &u, h);
    }

    fn roundtrip_of(mut c: PlantConfig, u: &[f64], h: f64) {
        c.noise.std = 0.01;
        c.noise.seed = 11;
        let mut p = c.build().unwrap();
        for k in 0..13 {
            // Inputs that change, so that a dead time's queue holds different ones.
            let v: Vec<f64> = u.iter().map(|x| x * (1.0 + k as f64)).collect();
            p.step(&v, h);
        }
        let mut snap = Vec::new();
        p.save_state(&mut snap);
        let reference: Vec<Vec<f64>> = (0..30)
            .map(|_| {
                p.step(u, h);
                p.outputs().to_vec()
            })
            .collect();
        // Restore into a fresh plant of the same configuration, then into the advanced one.
        for mut q in [c.build().unwrap(), p.clone()] {
            q.restore_state(&snap).unwrap();
            for r in &reference {
                q.step(u, h);
                assert_eq!(q.outputs(), &r[..]);
            }
        }
    }

    #[test]
    fn linear_roundtrip_bit_identical() {
        roundtrip(PlantKind::Linear2x2, [0.1, -0.2], 0.01);
    }

    #[test]
    fn lti_roundtrip_bit_identical_with_its_dead_time_queue() {
        let c = PlantConfig::from_toml_str(
            "plant = \"lti\"\n[lti]\nname = \"SecondOrder\"\na = [[-1.0, 1.0], [0.0, -3.0]]\n\
             b = [[0.0], [2.0]]\nc = [[1.0, 0.0]]\ndead_time = 0.05\n",
        )
        .unwrap();
        roundtrip_of(c, &[0.3], 0.01);
    }

    #[test]
    fn tanks_roundtrip_bit_identical() {
        roundtrip(PlantKind::ThreeTanks, [6e-5, 2e-5], 0.1);
    }

    #[test]
    fn corrupt_snapshots_rejected_atomically() {
        let mut p = PlantConfig::new(PlantKind::ThreeTanks).build().unwrap();
        p.step(&[1e-4, 0.0], 1.0);
        let mut snap = Vec::new();
        p.save_state(&mut snap);
        let before = p.outputs().to_vec();
        let mut other = PlantConfig::new(PlantKind::Linear2x2).build().unwrap();
        assert!(other.restore_state(&snap).is_err(), "other kind");
        assert!(
            p.restore_state(&snap[..snap.len() - 1]).is_err(),
            "truncated"
        );
        let mut longer = snap.clone();
        longer.push(0);
        assert!(p.restore_state(&longer).is_err(), "trailing");
        assert!(p.restore_state(&[0xff; 40]).is_err(), "garbage");
        assert_eq!(p.outputs(), &before[..], "unchanged after failures");
    }
}
