//! The harness's seeded generator: rand_xoshiro's xoshiro256** (seeded through SplitMix64 by
//! `seed_from_u64`), with the few draws the fuzzer and the soak runs need.

use rand_xoshiro::rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256StarStar;

/// A reproducible generator: the same seed gives the same sequence.
#[derive(Clone, Debug)]
pub struct Rng {
    gen: Xoshiro256StarStar,
    /// Bytes drawn before the generator (a coverage-guided fuzzer's input): each draw of 64
    /// bits takes the next 8, so that mutating a byte changes one decision.
    tape: std::sync::Arc<[u8]>,
    at: usize,
}

impl Rng {
    /// A generator from a seed (any value, 0 included).
    pub fn new(seed: u64) -> Rng {
        Rng {
            gen: Xoshiro256StarStar::seed_from_u64(seed),
            tape: std::sync::Arc::from([]),
            at: 0,
        }
    }

    /// A generator that draws `bytes` first, then continues as [`Rng::new`] seeded from them
    /// (so that every input, however short, drives a whole sequence, reproducibly).
    pub fn from_bytes(bytes: &[u8]) -> Rng {
        let seed = bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
            (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
        });
        Rng {
            tape: std::sync::Arc::from(bytes),
            ..Rng::new(seed)
        }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        if self.at < self.tape.len() {
            let mut w = [0u8; 8];
            let chunk = &self.tape[self.at..self.tape.len().min(self.at + 8)];
            w[..chunk.len()].copy_from_slice(chunk);
            self.at += 8;
            return u64::from_le_bytes(w);
        }
        self.gen.next_u64()
    }

    /// Uniform in [0, n) (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// True with probability p.
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    /// One element of a non-empty slice.
    pub fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.unit().max(f64::MIN_POSITIVE);
        let u2 = self.unit();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::Rng;

    #[test]
    fn reproducible_and_spread() {
        let a: Vec<u64> = (0..8)
            .scan(Rng::new(1), |r, _| Some(r.next_u64()))
            .collect();
        let b: Vec<u64> = (0..8)
            .scan(Rng::new(1), |r, _| Some(r.next_u64()))
            .collect();
        assert_eq!(a, b);
        let mut r = Rng::new(2);
        let mean = (0..10_000).map(|_| r.unit()).sum::<f64>() / 10_000.0;
        assert!((mean - 0.5).abs() < 0.02);
        assert!((0..1000).all(|_| r.below(7) < 7));
    }
}
