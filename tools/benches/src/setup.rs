//! What every benchmark runs: the paper's 2x2 controller (examples/linear2x2.toml) with both
//! channels' estimator windows set to `taps × sample_period`, fed with one deterministic input
//! sequence.

use modelfree_core::controller::ControllerConfig;

/// The window lengths benchmarked (taps per channel, every derivative order).
pub const TAPS: [usize; 3] = [10, 100, 1000];

/// Length of the precomputed input table (a power of two; indices wrap).
pub const TABLE_LEN: usize = 4096;

/// Setpoints change every this many cycles in [`Regime::Moving`] (1 s at Ts = 0.01 s, shorter
/// than the 2 s transition time, so the reference generator is always in a transition).
pub const MOVING_PERIOD: u64 = 100;

/// The paper's controller configuration, as shipped.
pub fn paper_config() -> ControllerConfig {
    let path = crate::workspace_root().join("examples/linear2x2.toml");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    ControllerConfig::from_toml(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The paper's configuration with both windows at `taps` samples (`taps × sample_period` s),
/// renamed `linear2x2_ipid_taps{taps}` (so that its FMU has its own model identifier).
pub fn config_with_taps(taps: usize) -> ControllerConfig {
    let mut cfg = paper_config();
    cfg.name = format!("linear2x2_ipid_taps{taps}");
    let ts = cfg.sample_period;
    for c in cfg.channel.iter_mut() {
        c.estimator.window = taps as f64 * ts;
    }
    cfg.validate()
        .unwrap_or_else(|e| panic!("{taps} taps: {e}"));
    cfg
}

/// The configuration as TOML text that parses back to the same configuration (what goes into
/// the FMU's resources/config.toml).
pub fn config_text(cfg: &ControllerConfig) -> String {
    let text = cfg.to_toml();
    let back = ControllerConfig::from_toml(&text).expect("to_toml output parses");
    assert_eq!(&back, cfg, "TOML round trip changes the configuration");
    text
}

/// What the reference generator is asked to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Regime {
    /// Setpoints held at the initial reference (0): the generator at rest, the common case.
    Steady,
    /// Setpoints toggling every [`MOVING_PERIOD`] cycles: the generator always mid-transition
    /// (its degree-7 polynomial and derivatives evaluated at every sample), the worst case.
    Moving,
}

impl Regime {
    /// Both regimes.
    pub const ALL: [Regime; 2] = [Regime::Steady, Regime::Moving];

    /// Name used in benchmark ids and tables.
    pub fn name(self) -> &'static str {
        match self {
            Regime::Steady => "steady",
            Regime::Moving => "moving",
        }
    }

    /// The setpoints at cycle k.
    #[inline]
    pub fn setpoint(self, k: u64) -> [f64; 2] {
        match self {
            Regime::Steady => [0.0, 0.0],
            Regime::Moving => {
                if (k / MOVING_PERIOD).is_multiple_of(2) {
                    [0.5, -0.25]
                } else {
                    [-0.5, 0.25]
                }
            }
        }
    }
}

/// A fixed table of measured outputs: two slow sinusoids plus uniform pseudo-noise, the same
/// in every benchmark (and written out for the numpy comparison).
pub struct Inputs {
    y: Vec<[f64; 2]>,
}

impl Default for Inputs {
    fn default() -> Self {
        Self::new()
    }
}

impl Inputs {
    /// Build the table.
    pub fn new() -> Self {
        let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut noise = move || {
            // xorshift64*: deterministic, no dependency.
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            let r = state.wrapping_mul(0x2545_F491_4F6C_DD1D);
            (r >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let y = (0..TABLE_LEN)
            .map(|k| {
                let x = 2.0 * std::f64::consts::PI * k as f64 / TABLE_LEN as f64;
                [
                    0.3 * (3.0 * x).sin() + 0.01 * noise(),
                    0.2 * (5.0 * x).cos() + 0.01 * noise(),
                ]
            })
            .collect();
        Inputs { y }
    }

    /// y at cycle k (the table wraps).
    #[inline]
    pub fn y(&self, k: u64) -> [f64; 2] {
        self.y[(k as usize) & (TABLE_LEN - 1)]
    }
}
