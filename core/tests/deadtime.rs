//! Dead time and the identification experiment (no FMI): the experiment with `tune_apply` on
//! plants with a transport delay, then a reference step and a load step in the applied loop.
//! Each case must end in one of two ways: a stable loop that tracks (the error after the step
//! bounded and decaying), or a refusal that names the dead time. Never an unstable loop.
#![allow(clippy::needless_range_loop)]

use modelfree_core::controller::{Controller, ControllerConfig, Mode, Reference, Sample};
use modelfree_core::tune::{Failure, Status};
use modelfree_plant_models::Gaussian;

const TS: f64 = 0.01;

/// A SISO plant K/(s(τ2 s + 1)) (integrating) or K/((τ1 s + 1)(τ2 s + 1)), each lag exact over
/// a sample (u held), its input delayed by a whole number of samples, with output noise.
struct Plant {
    k: f64,
    tau1: Option<f64>,
    tau2: Option<f64>,
    x: [f64; 2],
    fifo: Vec<f64>,
    noise: Gaussian,
    std: f64,
    load: f64,
}

impl Plant {
    fn new(k: f64, tau1: Option<f64>, tau2: Option<f64>, dead: f64) -> Self {
        let d = (dead / TS).round() as usize;
        Plant {
            k,
            tau1,
            tau2,
            x: [0.0; 2],
            fifo: vec![0.0; d],
            noise: Gaussian::new(1),
            std: 0.01,
            load: 0.0,
        }
    }
    fn truth(&self) -> f64 {
        self.x[1]
    }
    fn measure(&mut self) -> f64 {
        self.truth() + self.std * self.noise.next_standard()
    }
    /// One sample of u (held): x0 is the first stage (a lag of τ1, or an integrator), x1 the
    /// second (a lag of τ2, or none).
    fn advance(&mut self, u: f64) {
        self.fifo.push(u + self.load);
        let v = self.fifo.remove(0);
        let h = TS / 20.0;
        for _ in 0..20 {
            let dx0 = match self.tau1 {
                Some(t) => (self.k * v - self.x[0]) / t,
                None => self.k * v,
            };
            self.x[0] += h * dx0;
            self.x[1] = match self.tau2 {
                Some(t) => self.x[1] + h * (self.x[0] - self.x[1]) / t,
                None => self.x[0],
            };
        }
    }
}

fn config(tau: f64, order: usize) -> ControllerConfig {
    config_amp(tau, order, 2.0)
}

fn config_amp(tau: f64, order: usize, amplitude: f64) -> ControllerConfig {
    ControllerConfig::from_toml(&format!(
        "name = \"dt\"\nsample_period = {TS}\nalpha = [[1.0]]\nreference = \"external\"\nmode = \"manual\"\n\
         [[channel]]\norder = {order}\nKp = 2.0\ntune_time_constant = {tau}\n[channel.estimator]\nwindow = 0.1\n\
         [[input]]\nu_min = -10.0\nu_max = 10.0\ntune_amplitude = {amplitude}\n"
    ))
    .unwrap()
}

/// What a case ended with.
#[derive(Debug)]
enum Outcome {
    /// Applied: the worst |e| in the second and last quarters after the reference step, then
    /// the same after the load step, and the dead time and τ the proposal had.
    Tracked {
        ref_mid: f64,
        ref_end: f64,
        load_mid: f64,
        load_end: f64,
        dead_time: f64,
        tau: f64,
    },
    Refused(Failure),
    /// Proposed for another order than the configured one (not applied by the controller).
    OtherOrder(usize),
}

fn run(plant: &mut Plant, tau: f64) -> Outcome {
    run_order(plant, tau, 1)
}

fn run_order(plant: &mut Plant, tau: f64, order: usize) -> Outcome {
    run_cfg(plant, &config(tau, order))
}

fn run_cfg(plant: &mut Plant, cfg: &ControllerConfig) -> Outcome {
    let order = cfg.channel[0].order;
    let mut ctrl = Controller::new(cfg).unwrap();
    ctrl.set_tune_apply(true);
    ctrl.set_mode(Mode::Tune);
    let zero = [0.0];
    let mut k = 0usize;
    let step = |ctrl: &mut Controller, plant: &mut Plant, r: f64, k: &mut usize| {
        let y = [plant.measure()];
        let s = Sample {
            t: *k as f64 * TS,
            y: &y,
            reference: Reference::External {
                y: &[r],
                dy: &zero,
                ddy: &zero,
            },
            u_applied: None,
        };
        ctrl.step(&s).unwrap();
        plant.advance(ctrl.u()[0]);
        *k += 1;
    };
    while matches!(ctrl.tune_state().status, Status::Idle | Status::Running) {
        step(&mut ctrl, plant, 0.0, &mut k);
        assert!(k < 200_000, "the experiment did not end");
    }
    let st = ctrl.tune_state().clone();
    if st.status == Status::Failed {
        return Outcome::Refused(st.failure);
    }
    // One more sample applies it; then hold the reference at the present output for a while.
    step(&mut ctrl, plant, plant.truth(), &mut k);
    if st.proposal.order[0] != order {
        assert_eq!(ctrl.tune_state().status, Status::Done);
        return Outcome::OtherOrder(st.proposal.order[0]);
    }
    assert_eq!(ctrl.tune_state().status, Status::Applied);
    let y0 = plant.truth();
    let p = st.proposal;
    let phase = (12.0 * p.time_constant[0] / TS) as usize + 1000;
    for _ in 0..phase / 2 {
        step(&mut ctrl, plant, y0, &mut k);
    }
    let r = y0 + 1.0;
    let mut err = Vec::new();
    for _ in 0..phase {
        step(&mut ctrl, plant, r, &mut k);
        err.push((r - plant.truth()).abs());
    }
    plant.load = 0.2;
    for _ in 0..phase {
        step(&mut ctrl, plant, r, &mut k);
        err.push((r - plant.truth()).abs());
    }
    let worst = |a: usize, b: usize| err[a..b].iter().copied().fold(0.0, f64::max);
    let q = phase / 4;
    Outcome::Tracked {
        ref_mid: worst(q, 2 * q),
        ref_end: worst(3 * q, phase),
        load_mid: worst(phase + q, phase + 2 * q),
        load_end: worst(phase + 3 * q, 2 * phase),
        dead_time: p.dead_time[0],
        tau: p.time_constant[0],
    }
}

/// Stable and tracking, or refused naming the dead time; returns the outcome for the caller's
/// own checks.
fn stable_or_refused(plant: &mut Plant, tau: f64, what: &str) -> Outcome {
    let out = run(plant, tau);
    check(&out, what);
    out
}

fn check(out: &Outcome, what: &str) {
    match out {
        Outcome::Tracked {
            ref_mid,
            ref_end,
            load_mid,
            load_end,
            ..
        } => {
            // Settled within 5 % of the step, and not growing (beyond the noise's own wander).
            assert!(
                ref_end.is_finite() && *ref_end < 0.05 && *ref_end <= ref_mid + 0.02,
                "{what}: {out:?}"
            );
            assert!(
                *load_end < 0.05 && *load_end <= load_mid + 0.02,
                "{what}: {out:?}"
            );
        }
        Outcome::Refused(f) => {
            assert!(f.to_string().contains("dead time"), "{what}: {f}");
        }
        Outcome::OtherOrder(n) => panic!("{what}: a proposal of order {n}"),
    }
    eprintln!("{what}: {out:?}");
}

#[test]
fn a_first_order_plant_with_dead_time_is_never_given_an_unstable_loop() {
    for theta in [0.0, 0.05, 0.1, 0.2, 0.3, 0.5] {
        let mut plant = Plant::new(2.0, Some(1.0), None, theta);
        let out = stable_or_refused(&mut plant, 1.0, &format!("FOPDT, dead time {theta} s"));
        if let Outcome::Tracked { dead_time, tau, .. } = out {
            // The dead time is measured within two samples, and the loop slowed for it.
            assert!(
                (dead_time - theta).abs() <= 0.02 + 0.1 * theta,
                "{theta}: {dead_time}"
            );
            assert!(tau >= theta / 0.266 - 1e-9, "{theta}: tau {tau}");
        }
    }
}

#[test]
fn an_integrating_plant_and_a_second_order_plant_with_dead_time() {
    let mut integ = Plant::new(0.5, None, None, 0.2);
    let out = stable_or_refused(&mut integ, 1.0, "integrating, dead time 0.2 s");
    assert!(matches!(out, Outcome::Tracked { .. }), "{out:?}");
    // Read as the order it measures after the dead time: the controller configured with it.
    let mut second = Plant::new(2.0, Some(1.0), Some(0.3), 0.2);
    let order = match run(&mut second, 1.0) {
        Outcome::OtherOrder(n) => n,
        _ => 1,
    };
    let mut second = Plant::new(2.0, Some(1.0), Some(0.3), 0.2);
    let out = run_order(&mut second, 1.0, order);
    let what = format!("second order, dead time 0.2 s, order {order}");
    check(&out, &what);
    // With a small excitation the same plant reads as order 1 with a lag after its dead time:
    // the applied loop must still be stable.
    for seed in 1..4 {
        let mut second = Plant::new(2.0, Some(1.0), Some(0.3), 0.2);
        second.noise = Gaussian::new(seed);
        let out = run_cfg(&mut second, &config_amp(1.0, 1, 0.5));
        if !matches!(out, Outcome::OtherOrder(_)) {
            check(
                &out,
                &format!("second order, small excitation, seed {seed}"),
            );
        }
    }
}

#[test]
fn a_dead_time_longer_than_the_blocks_is_a_refusal_that_says_so() {
    // τ = 0.3 s gives blocks of 0.34 s: a 0.5 s dead time is beyond them.
    let mut plant = Plant::new(2.0, Some(1.0), None, 0.5);
    let out = run(&mut plant, 0.3);
    match out {
        Outcome::Refused(f) => assert!(f.to_string().contains("dead time"), "{f}"),
        other => panic!("{other:?}"),
    }
}
