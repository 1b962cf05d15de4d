//! Byte snapshots of a plant's dynamic state (for FMU state save/restore).
//!
//! A snapshot holds everything that evolves during a simulation — states, time, integrator step
//! proposal and statistics, pump flows applied, noise generator state and the current
//! measurement — but not the parameters: restore it into a plant built from the same
//! [`PlantConfig`](crate::PlantConfig). Continuing from a restored snapshot is bit-identical to
//! continuing from the saved plant (the linear plant's cached discretisation is not stored; it
//! is recomputed deterministically from the same step length).
//!
//! Format (little-endian): `b"MFPS"`, version byte 1, plant kind byte (0 linear2x2,
//! 1 three_tanks), the noise block (4 x u64 generator words, 1 byte spare flag, f64 spare,
//! u32 count + f64 measured outputs), then the plant block (linear: u32 count + f64 states, f64
//! time; tanks: 3 f64 levels, f64 time, f64 step proposal, 2 f64 applied flows, 4 u64 stats).

use crate::config::AnyPlant;
use crate::linear::{Linear2x2, N_STATES};
use crate::noise::Noisy;
use crate::tanks::{ThreeTanks, ThreeTanksStats};
use crate::{ParamError, Plant};

const MAGIC: &[u8; 4] = b"MFPS";
const VERSION: u8 = 1;

/// Little-endian reader over a byte slice with bounds checks.
struct Reader<'a> {
    /// Remaining bytes.
    bytes: &'a [u8],
}

impl<'a> Reader<'a> {
    /// Takes `n` bytes.
    fn take(&mut self, n: usize) -> Result<&'a [u8], ParamError> {
        if self.bytes.len() < n {
            return Err(ParamError("plant snapshot: truncated".into()));
        }
        let (head, tail) = self.bytes.split_at(n);
        self.bytes = tail;
        Ok(head)
    }
    /// Reads one byte.
    fn u8(&mut self) -> Result<u8, ParamError> {
        Ok(self.take(1)?[0])
    }
    /// Reads a u32.
    fn u32(&mut self) -> Result<u32, ParamError> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    /// Reads a u64.
    fn u64(&mut self) -> Result<u64, ParamError> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    /// Reads an f64.
    fn f64(&mut self) -> Result<f64, ParamError> {
        Ok(f64::from_bits(self.u64()?))
    }
    /// Reads a u32 count then that many f64, checking the count.
    fn f64s(&mut self, expected: usize) -> Result<Vec<f64>, ParamError> {
        let n = self.u32()? as usize;
        if n != expected {
            return Err(ParamError(format!(
                "plant snapshot: expected {expected} values, found {n}"
            )));
        }
        (0..n).map(|_| self.f64()).collect()
    }
}

/// Appends a u32 count and the values.
fn put_f64s(out: &mut Vec<u8>, v: &[f64]) {
    out.extend_from_slice(&(v.len() as u32).to_le_bytes());
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

/// Appends an f64.
fn put_f64(out: &mut Vec<u8>, x: f64) {
    out.extend_from_slice(&x.to_le_bytes());
}

/// Appends a u64.
fn put_u64(out: &mut Vec<u8>, x: u64) {
    out.extend_from_slice(&x.to_le_bytes());
}

impl<P: Plant> Noisy<P> {
    /// Appends the noise block.
    fn save_noise(&self, out: &mut Vec<u8>) {
        for w in self.gen.rng.s {
            put_u64(out, w);
        }
        out.push(u8::from(self.gen.spare.is_some()));
        put_f64(out, self.gen.spare.unwrap_or(0.0));
        put_f64s(out, &self.measured);
    }

    /// Reads the noise block into `self`.
    fn restore_noise(&mut self, r: &mut Reader<'_>) -> Result<(), ParamError> {
        let mut s = [0u64; 4];
        for w in &mut s {
            *w = r.u64()?;
        }
        let has_spare = r.u8()?;
        let spare = r.f64()?;
        let measured = r.f64s(self.measured.len())?;
        self.gen.rng.s = s;
        self.gen.spare = match has_spare {
            0 => None,
            1 => Some(spare),
            _ => return Err(ParamError("plant snapshot: bad spare flag".into())),
        };
        self.measured = measured;
        Ok(())
    }
}

impl Linear2x2 {
    /// Appends the plant block.
    fn save_block(&self, out: &mut Vec<u8>) {
        put_f64s(out, self.state());
        put_f64(out, self.time());
    }

    /// Reads the plant block into `self`.
    fn restore_block(&mut self, r: &mut Reader<'_>) -> Result<(), ParamError> {
        let x = r.f64s(N_STATES)?;
        let t = r.f64()?;
        self.set_state(&x);
        self.set_time(t);
        Ok(())
    }
}

impl ThreeTanks {
    /// Appends the plant block.
    fn save_block(&self, out: &mut Vec<u8>) {
        for v in self.x {
            put_f64(out, v);
        }
        put_f64(out, self.t);
        put_f64(out, self.h_next);
        for v in self.applied {
            put_f64(out, v);
        }
        for v in [
            self.stats.accepted,
            self.stats.rejected,
            self.stats.forced,
            self.stats.evaluations,
        ] {
            put_u64(out, v);
        }
    }

    /// Reads the plant block into `self`.
    fn restore_block(&mut self, r: &mut Reader<'_>) -> Result<(), ParamError> {
        let x = [r.f64()?, r.f64()?, r.f64()?];
        let t = r.f64()?;
        let h_next = r.f64()?;
        let applied = [r.f64()?, r.f64()?];
        let stats = ThreeTanksStats {
            accepted: r.u64()?,
            rejected: r.u64()?,
            forced: r.u64()?,
            evaluations: r.u64()?,
        };
        if !(h_next.is_finite() && h_next > 0.0) {
            return Err(ParamError("plant snapshot: bad step proposal".into()));
        }
        self.x = x;
        self.t = t;
        self.h_next = h_next;
        self.applied = applied;
        self.stats = stats;
        Ok(())
    }
}

impl AnyPlant {
    /// Appends a snapshot of the dynamic state to `out` (format in the module docs).
    pub fn save_state(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(MAGIC);
        out.push(VERSION);
        match self {
            AnyPlant::Linear2x2(p) => {
                out.push(0);
                p.save_noise(out);
                p.inner().save_block(out);
            }
            AnyPlant::ThreeTanks(p) => {
                out.push(1);
                p.save_noise(out);
                p.inner().save_block(out);
            }
        }
    }

    /// Restores a snapshot written by [`save_state`](Self::save_state) of a plant of the same
    /// kind and configuration. Atomic: on error `self` is unchanged.
    pub fn restore_state(&mut self, bytes: &[u8]) -> Result<(), ParamError> {
        let mut r = Reader { bytes };
        if r.take(4)? != MAGIC {
            return Err(ParamError("plant snapshot: bad magic".into()));
        }
        let v = r.u8()?;
        if v != VERSION {
            return Err(ParamError(format!(
                "plant snapshot: version {v}, expected {VERSION}"
            )));
        }
        let kind = r.u8()?;
        let mut next = self.clone();
        match (&mut next, kind) {
            (AnyPlant::Linear2x2(p), 0) => {
                p.restore_noise(&mut r)?;
                p.inner_mut().restore_block(&mut r)?;
            }
            (AnyPlant::ThreeTanks(p), 1) => {
                p.restore_noise(&mut r)?;
                p.inner_mut().restore_block(&mut r)?;
            }
            _ => return Err(ParamError("plant snapshot: other plant kind".into())),
        }
        if !r.bytes.is_empty() {
            return Err(ParamError("plant snapshot: trailing bytes".into()));
        }
        *self = next;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::{Plant, PlantConfig, PlantKind};

    fn roundtrip(kind: PlantKind, u: [f64; 2], h: f64) {
        let mut c = PlantConfig::new(kind);
        c.noise.std = 0.01;
        c.noise.seed = 11;
        let mut p = c.build().unwrap();
        for _ in 0..13 {
            p.step(&u, h);
        }
        let mut snap = Vec::new();
        p.save_state(&mut snap);
        let reference: Vec<Vec<f64>> = (0..30)
            .map(|_| {
                p.step(&u, h);
                p.outputs().to_vec()
            })
            .collect();
        // Restore into a fresh plant of the same configuration, then into the advanced one.
        for mut q in [c.build().unwrap(), p.clone()] {
            q.restore_state(&snap).unwrap();
            for r in &reference {
                q.step(&u, h);
                assert_eq!(q.outputs(), &r[..]);
            }
        }
    }

    #[test]
    fn linear_roundtrip_bit_identical() {
        roundtrip(PlantKind::Linear2x2, [0.1, -0.2], 0.01);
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
        let mut bad = snap.clone();
        bad[0] = b'X';
        assert!(p.restore_state(&bad).is_err(), "magic");
        assert_eq!(p.outputs(), &before[..], "unchanged after failures");
    }
}
