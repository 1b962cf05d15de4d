//! Reproducible additive Gaussian measurement noise.
//!
//! The generator is specified exactly, so that the numbers are the same on every platform and
//! could be reproduced bit for bit elsewhere:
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
use rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// The uniform generator: rand_xoshiro's xoshiro256++, seeded by SplitMix64 from the 64-bit
/// seed (`seed_from_u64`), as steps 1 and 2 of the module docs specify.
pub type Uniform = Xoshiro256PlusPlus;

/// A uniform double in \[0, 1): the top 53 bits of the next output times 2^-53 (step 2; written
/// out so that the conversion is the documented one).
pub fn next_f64(rng: &mut Uniform) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Standard normal generator (Marsaglia polar method on xoshiro256++), see the module docs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gaussian {
    /// The uniform generator.
    pub rng: Uniform,
    /// The second value of the last polar pair, returned by the next call.
    pub spare: Option<f64>,
}

impl Gaussian {
    /// A standard normal generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: Uniform::seed_from_u64(seed),
            spare: None,
        }
    }

    /// The next standard normal draw N(0, 1).
    pub fn next_standard(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        loop {
            let a = 2.0 * next_f64(&mut self.rng) - 1.0;
            let b = 2.0 * next_f64(&mut self.rng) - 1.0;
            let q = a * a + b * b;
            if q > 0.0 && q < 1.0 {
                // libm, not the platform's log: the same draws on every platform the FMU runs on.
                let m = (-2.0 * libm::log(q) / q).sqrt();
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
    /// Seed of the generator (expanded with SplitMix64). Written as the i64 of the same bits,
    /// so that TOML, whose integers are signed 64-bit, holds every seed (-17 is 2^64 - 17: the
    /// FMU's Integer `noise_seed` sign-extends); read from either form.
    #[serde(with = "seed_bits")]
    pub seed: u64,
}

/// A u64 seed as the i64 of the same bits (see [`NoiseParams::seed`]).
mod seed_bits {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &u64, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_i64(*v as i64)
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Bits {
        Signed(i64),
        Unsigned(u64),
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        Ok(match Bits::deserialize(d)? {
            Bits::Signed(v) => v as u64,
            Bits::Unsigned(v) => v,
        })
    }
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

    #[test]
    fn seeding_is_splitmix64_into_the_four_state_words() {
        // Steps 1-2 of the module docs: SplitMix64 from the
        // seed gives s[0..3]; xoshiro256++'s first output is rotl(s0 + s3, 23) + s0.
        fn splitmix(state: &mut u64) -> u64 {
            *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = *state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }
        for seed in [0u64, 42, u64::MAX] {
            let mut st = seed;
            let s: Vec<u64> = (0..4).map(|_| splitmix(&mut st)).collect();
            let first = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
            assert_eq!(
                Uniform::seed_from_u64(seed).next_u64(),
                first,
                "seed {seed}"
            );
        }
    }

    #[test]
    fn uniform_in_unit_interval() {
        let mut x = Uniform::seed_from_u64(7);
        for _ in 0..10_000 {
            let v = next_f64(&mut x);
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
