//! Reproducible additive Gaussian measurement noise.
//!
//! The generator is specified exactly so that other languages (the Python models in
//! `python/modelfree_py/plants.py`) reproduce the same numbers bit for bit:
//!
//! 1. **Seeding:** SplitMix64 (Steele, Lea & Flood 2014) started at the 64-bit seed produces the
//!    four 64-bit words of the xoshiro256++ state, in order `s[0]..s[3]`.
//! 2. **Uniform:** xoshiro256++ (Blackman & Vigna 2019) gives a `u64`; its top 53 bits times
//!    2^-53 give a uniform double in \[0, 1).
//! 3. **Normal:** Marsaglia's polar method: draw `a = 2 U - 1`, `b = 2 U - 1` until
//!    `0 < q = a² + b² < 1`; with `m = sqrt(-2 ln q / q)` return `a m` now and keep `b m` as the
//!    spare, returned by the next call (the spare is part of the generator state).
//! 4. **Measurement:** at every sample (the initial one and after every step) the measured
//!    outputs are `y_i + std * n`, with one normal draw per output in channel order `y[1]`,
//!    `y[2]`, (`y[3]`). Draws happen even when `std = 0`, so the sequence does not depend on it.
//!
//! Only IEEE-754 `+ - * /`, `sqrt` (correctly rounded) and the C library's `log` are used.

use crate::Plant;
use serde::{Deserialize, Serialize};

/// SplitMix64 generator: used only to expand a seed into a xoshiro256++ state.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SplitMix64 {
    /// The 64-bit counter state.
    pub state: u64,
}

impl SplitMix64 {
    /// A generator whose counter starts at `seed`.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64-bit output.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

/// xoshiro256++ 1.0 pseudo-random generator (Blackman & Vigna).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Xoshiro256pp {
    /// The four 64-bit state words.
    pub s: [u64; 4],
}

impl Xoshiro256pp {
    /// A generator seeded by expanding `seed` with SplitMix64.
    pub fn new(seed: u64) -> Self {
        let mut sm = SplitMix64::new(seed);
        let s = [sm.next_u64(), sm.next_u64(), sm.next_u64(), sm.next_u64()];
        Self { s }
    }

    /// The next 64-bit output.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// A uniform double in \[0, 1): the top 53 bits of the next output times 2^-53.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// Standard normal generator (Marsaglia polar method on xoshiro256++), see the module docs.
#[derive(Clone, Debug, PartialEq)]
pub struct Gaussian {
    /// The uniform generator.
    pub rng: Xoshiro256pp,
    /// The second value of the last polar pair, returned by the next call.
    pub spare: Option<f64>,
}

impl Gaussian {
    /// A standard normal generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: Xoshiro256pp::new(seed),
            spare: None,
        }
    }

    /// The next standard normal draw N(0, 1).
    pub fn next_standard(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        loop {
            let a = 2.0 * self.rng.next_f64() - 1.0;
            let b = 2.0 * self.rng.next_f64() - 1.0;
            let q = a * a + b * b;
            if q > 0.0 && q < 1.0 {
                let m = (-2.0 * q.ln() / q).sqrt();
                self.spare = Some(b * m);
                return a * m;
            }
        }
    }
}

/// Parameters of the additive output noise.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseParams {
    /// Standard deviation of the additive Gaussian noise, in output units (m for the tanks).
    pub std: f64,
    /// Seed of the generator (expanded with SplitMix64).
    pub seed: u64,
}

impl Default for NoiseParams {
    fn default() -> Self {
        Self { std: 0.0, seed: 0 }
    }
}

/// A plant whose outputs carry additive Gaussian measurement noise, sampled once per sample time.
///
/// `outputs()` returns the noisy measurement taken at the current time; `true_outputs()` the
/// noise-free values. A fresh measurement is drawn at construction, after every `step` and after
/// `reset` (which also restarts the generator from its seed).
#[derive(Clone, Debug)]
pub struct Noisy<P: Plant> {
    /// The noise-free plant.
    plant: P,
    /// Noise parameters.
    params: NoiseParams,
    /// The normal generator.
    pub(crate) gen: Gaussian,
    /// Measured outputs at the current time.
    pub(crate) measured: Vec<f64>,
}

impl<P: Plant> Noisy<P> {
    /// Wraps `plant` with noise of standard deviation `params.std` (must be finite and >= 0).
    pub fn new(plant: P, params: NoiseParams) -> Self {
        assert!(
            params.std.is_finite() && params.std >= 0.0,
            "noise std must be finite and >= 0, got {}",
            params.std
        );
        let mut s = Self {
            measured: vec![0.0; plant.n_outputs()],
            gen: Gaussian::new(params.seed),
            plant,
            params,
        };
        s.measure();
        s
    }

    /// Draws a new measurement from the plant's current true outputs.
    fn measure(&mut self) {
        let std = self.params.std;
        for (m, y) in self.measured.iter_mut().zip(self.plant.outputs()) {
            *m = y + std * self.gen.next_standard();
        }
    }

    /// The noise-free plant.
    pub fn inner(&self) -> &P {
        &self.plant
    }

    /// The noise-free plant, mutably (changing it does not redraw the current measurement).
    pub fn inner_mut(&mut self) -> &mut P {
        &mut self.plant
    }

    /// Noise-free outputs at the current time.
    pub fn true_outputs(&self) -> &[f64] {
        self.plant.outputs()
    }

    /// The noise parameters.
    pub fn noise_params(&self) -> NoiseParams {
        self.params
    }
}

impl<P: Plant> Plant for Noisy<P> {
    fn n_inputs(&self) -> usize {
        self.plant.n_inputs()
    }
    fn n_outputs(&self) -> usize {
        self.plant.n_outputs()
    }
    fn time(&self) -> f64 {
        self.plant.time()
    }
    fn outputs(&self) -> &[f64] {
        &self.measured
    }
    fn state(&self) -> &[f64] {
        self.plant.state()
    }
    fn step(&mut self, u: &[f64], h: f64) {
        self.plant.step(u, h);
        self.measure();
    }
    fn reset(&mut self) {
        self.plant.reset();
        self.gen = Gaussian::new(self.params.seed);
        self.measure();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use rand_core::{RngCore, SeedableRng};

    #[test]
    fn splitmix64_matches_rand_xoshiro() {
        // rand_xoshiro's SplitMix64 is an independent implementation of the same algorithm.
        for seed in [0u64, 1, 1_234_567, u64::MAX] {
            let mut ours = SplitMix64::new(seed);
            let mut theirs = rand_xoshiro::SplitMix64::seed_from_u64(seed);
            for _ in 0..100 {
                assert_eq!(ours.next_u64(), theirs.next_u64());
            }
        }
    }

    #[test]
    fn xoshiro_matches_rand_xoshiro() {
        // Explicit state [1, 2, 3, 4], then SplitMix64 seeding (rand_xoshiro seeds the same way).
        let mut bytes = [0u8; 32];
        for (i, w) in [1u64, 2, 3, 4].iter().enumerate() {
            bytes[8 * i..8 * i + 8].copy_from_slice(&w.to_le_bytes());
        }
        let mut ours = Xoshiro256pp { s: [1, 2, 3, 4] };
        let mut theirs = rand_xoshiro::Xoshiro256PlusPlus::from_seed(bytes);
        for _ in 0..1000 {
            assert_eq!(ours.next_u64(), theirs.next_u64());
        }
        for seed in [0u64, 42, u64::MAX] {
            let mut ours = Xoshiro256pp::new(seed);
            let mut theirs = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
            for _ in 0..1000 {
                assert_eq!(ours.next_u64(), theirs.next_u64());
            }
        }
    }

    #[test]
    fn xoshiro_first_output_by_hand() {
        // result = rotl(s0 + s3, 23) + s0 = rotl(5, 23) + 1 = 5 * 2^23 + 1.
        let mut x = Xoshiro256pp { s: [1, 2, 3, 4] };
        assert_eq!(x.next_u64(), 5 * (1 << 23) + 1);
    }

    #[test]
    fn uniform_in_unit_interval() {
        let mut x = Xoshiro256pp::new(7);
        for _ in 0..10_000 {
            let v = x.next_f64();
            assert!((0.0..1.0).contains(&v));
        }
    }

    #[test]
    fn gaussian_moments() {
        let mut g = Gaussian::new(42);
        let n = 200_000;
        let (mut s1, mut s2, mut s4) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let z = g.next_standard();
            s1 += z;
            s2 += z * z;
            s4 += z * z * z * z;
        }
        let nf = n as f64;
        let mean = s1 / nf;
        let var = s2 / nf - mean * mean;
        let kurt = s4 / nf;
        // Standard errors: mean 1/sqrt(n) = 0.0022, var sqrt(2/n) = 0.0032, E z^4 ~ 0.017.
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.015, "var {var}");
        assert!((kurt - 3.0).abs() < 0.08, "E z^4 {kurt}");
    }

    #[test]
    fn gaussian_reproducible_and_seed_dependent() {
        let a: Vec<f64> = {
            let mut g = Gaussian::new(5);
            (0..7).map(|_| g.next_standard()).collect()
        };
        let b: Vec<f64> = {
            let mut g = Gaussian::new(5);
            (0..7).map(|_| g.next_standard()).collect()
        };
        let c: Vec<f64> = {
            let mut g = Gaussian::new(6);
            (0..7).map(|_| g.next_standard()).collect()
        };
        assert_eq!(a, b);
        assert_ne!(a, c);
    }
}
