//! Soak runs: many control cycles through the controller FMU's C API (in-process), with RSS
//! sampled, the estimates checked against a fresh estimator fed the last window, and every
//! output checked for NaN; plus the same drift check on a bare sliding-moment estimator.

use std::collections::VecDeque;
use std::time::Instant;

use modelfree_core::controller::{Controller, ControllerConfig};
use modelfree_core::estimator::streaming::Evaluation;
use modelfree_core::estimator::{Estimator, EstimatorSpec};

use crate::host::{Fixture, Inst, Recorder, OK};
use crate::mem::rss_bytes;
use crate::rng::Rng;
use modelfree_fmu::variables::{
    Binding::{Ddy, Dy, Setpoint, Yf, F, U, Y},
    Named,
};

/// The soak configuration: examples/linear2x2.toml with long windows (3 s and 2 s, 300 and
/// 200 taps at Ts = 0.01 s), so that the estimators run on the sliding-moment engine, and
/// input limits of +-50 so that u stays bounded in open loop.
pub fn soak_config() -> String {
    let text = std::fs::read_to_string(crate::example("linear2x2")).expect("example");
    let text = text
        .replacen("window = 0.1\n", "window = 3.0\n", 1)
        .replacen("window = 0.08\n", "window = 2.0\n", 1)
        .replace(
            "[[input]]\nname = \"u1\"",
            "[[input]]\nname = \"u1\"\nu_min = -50.0\nu_max = 50.0",
        )
        .replace(
            "[[input]]\nname = \"u2\"",
            "[[input]]\nname = \"u2\"\nu_min = -50.0\nu_max = 50.0",
        );
    assert!(text.contains("window = 3.0") && text.contains("u_max = 50.0"));
    text
}

/// Figures of a soak run.
#[derive(Debug, Clone, Default)]
pub struct SoakReport {
    pub cycles: u64,
    pub seconds: f64,
    pub sliding_moments: Vec<bool>,
    /// (cycle, RSS bytes) at each checkpoint.
    pub rss: Vec<(u64, u64)>,
    /// Per checkpoint: max |FMU estimate - fresh direct estimate| over channels, per order.
    pub drift: Vec<(u64, [f64; 3])>,
    pub nan_outputs: u64,
    pub max_abs_u: f64,
    /// Bare estimator (SlidingMoments, offset 100): (pushes, max |difference| per checkpoint).
    pub bare_drift: Vec<(u64, f64)>,
}

/// Measured signal of channel j at time t (offsets, several frequencies, noise).
fn signal(j: usize, t: f64, rng: &mut Rng) -> f64 {
    let base = if j == 0 { 2.0 } else { -1.0 };
    base + (0.7 * t + j as f64).sin() + 0.3 * (3.1 * t).sin() + 0.01 * rng.normal()
}

/// `cycles` control cycles (fmi2SetReal y and setpoints, fmi2DoStep, fmi2GetReal of every
/// output), `checkpoints` evenly spaced checks.
pub fn soak_fmu(cycles: u64, checkpoints: u64) -> SoakReport {
    let text = soak_config();
    let cfg = ControllerConfig::from_toml(&text).expect("soak config");
    let fx = Fixture::in_process(&text).expect("fixture");
    let ctrl = Controller::new(&cfg).expect("controller");
    let m = cfg.m();
    let ts = cfg.sample_period;
    let mut fresh_specs = Vec::new();
    let mut lens = Vec::new();
    for j in 0..m {
        let mut spec = cfg.channel[j]
            .estimator
            .spec(cfg.channel[j].order)
            .expect("spec");
        spec.evaluation = Evaluation::Direct;
        lens.push(ctrl.estimator(j).len());
        fresh_specs.push(spec);
    }
    let mut rep = SoakReport {
        sliding_moments: (0..m)
            .map(|j| ctrl.estimator(j).uses_sliding_moments())
            .collect(),
        ..Default::default()
    };
    let rec = Recorder::new();
    let inst = Inst::ready(&fx, "soak", &rec, 0.0).expect("instance");
    let in_vrs = [
        fx.vr(&Y(0).name()),
        fx.vr(&Y(1).name()),
        fx.vr(&Setpoint(0).name()),
        fx.vr(&Setpoint(1).name()),
    ];
    let out_names = [U(0), U(1), F(0), F(1), Yf(0), Dy(0), Yf(1), Dy(1), Ddy(1)].map(|b| b.name());
    let out_vrs: Vec<u32> = out_names.iter().map(|n| fx.vr(n)).collect();
    let mut out = vec![0.0; out_vrs.len()];
    let mut hist: Vec<VecDeque<f64>> = lens.iter().map(|&l| VecDeque::with_capacity(l)).collect();
    let mut rng = Rng::new(2024);
    let every = (cycles / checkpoints.max(1)).max(1);
    let t0 = Instant::now();
    let mut t = 0.0f64;
    for k in 0..cycles {
        let y = [signal(0, t, &mut rng), signal(1, t, &mut rng)];
        let sp = if (k / 5000) % 2 == 0 {
            [1.0, 0.5]
        } else {
            [-1.0, 0.0]
        };
        let s = inst.set_real(&in_vrs, &[y[0], y[1], sp[0], sp[1]]);
        assert_eq!(s, OK, "fmi2SetReal at cycle {k}");
        for j in 0..m {
            if hist[j].len() == lens[j] {
                hist[j].pop_front();
            }
            hist[j].push_back(y[j]);
        }
        let s = inst.get_real(&out_vrs, &mut out);
        assert_eq!(s, OK, "fmi2GetReal at cycle {k}");
        if out.iter().any(|v| !v.is_finite()) {
            rep.nan_outputs += 1;
        }
        rep.max_abs_u = rep.max_abs_u.max(out[0].abs()).max(out[1].abs());
        if (k + 1) % every == 0 && k + 1 >= lens.iter().copied().max().unwrap_or(1) as u64 {
            let mut worst = [0.0f64; 3];
            let fmu_est = [[out[4], out[5], 0.0], [out[6], out[7], out[8]]];
            for j in 0..m {
                let mut e = Estimator::new(&fresh_specs[j], ts).expect("fresh estimator");
                for &v in &hist[j] {
                    let _ = e.push(v);
                }
                for (n, w) in worst.iter_mut().enumerate().take(cfg.channel[j].order + 1) {
                    *w = w.max((e.estimates()[n] - fmu_est[j][n]).abs());
                }
            }
            rep.drift.push((k + 1, worst));
            rep.rss.push((k + 1, rss_bytes()));
        }
        let s = inst.do_step(t, ts);
        assert_eq!(s, OK, "fmi2DoStep at cycle {k}");
        t += ts;
        rep.cycles += 1;
    }
    rep.seconds = t0.elapsed().as_secs_f64();
    rep.bare_drift = bare_estimator_drift(cycles, checkpoints);
    rep
}

/// A bare estimator on the sliding-moment engine (EstimatorSpec.evaluation =
/// SlidingMoments), second order, 5 s window at Ts = 0.01 s (500 taps), fed a signal with an
/// offset of 100 (the moments' worst case for rounding); at each checkpoint its estimates are
/// compared with a fresh direct-FIR estimator fed the last window. Returns (pushes, max
/// |difference| over orders, relative to the order-0 scale 100).
pub fn bare_estimator_drift(pushes: u64, checkpoints: u64) -> Vec<(u64, f64)> {
    let ts = 0.01;
    let mut spec = EstimatorSpec::paper(2, 5.0);
    spec.evaluation = Evaluation::SlidingMoments;
    let mut direct = spec;
    direct.evaluation = Evaluation::Direct;
    let mut e = Estimator::new(&spec, ts).expect("sliding-moment estimator");
    assert!(e.uses_sliding_moments());
    let len = e.len();
    let mut hist = VecDeque::with_capacity(len);
    let mut rng = Rng::new(7);
    let every = (pushes / checkpoints.max(1)).max(1);
    let mut out = Vec::new();
    for k in 0..pushes {
        let t = k as f64 * ts;
        let y = 100.0 + (0.9 * t).sin() + 0.05 * rng.normal();
        let _ = e.push(y);
        if hist.len() == len {
            hist.pop_front();
        }
        hist.push_back(y);
        if (k + 1) % every == 0 && k + 1 >= len as u64 {
            let mut f = Estimator::new(&direct, ts).expect("direct");
            for &v in &hist {
                let _ = f.push(v);
            }
            let d = (0..3)
                .map(|n| (f.estimates()[n] - e.estimates()[n]).abs())
                .fold(0.0, f64::max);
            out.push((k + 1, d));
        }
    }
    out
}
