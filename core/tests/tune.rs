//! The identification experiment on simulated plants (no FMI): what it identifies, what it
//! proposes, how long it lasts and how far it moves y, and what it refuses.
#![allow(clippy::needless_range_loop)]

use modelfree_core::controller::{Controller, ControllerConfig, Mode, Reference, Sample, Undo};
use modelfree_core::tune::{self, offline, Failure, Status};
use modelfree_plant_models::{Gaussian, Linear2x2, NoiseParams, Noisy, Plant};

/// ẋ = A x + B u, y = C x (u held over each step, RK4 with 10 substeps), with Gaussian output
/// noise.
pub struct Lti {
    a: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    c: Vec<Vec<f64>>,
    x: Vec<f64>,
    noise: Gaussian,
    std: f64,
}

impl Lti {
    pub fn new(a: Vec<Vec<f64>>, b: Vec<Vec<f64>>, c: Vec<Vec<f64>>, std: f64, seed: u64) -> Self {
        let n = a.len();
        Lti {
            a,
            b,
            c,
            x: vec![0.0; n],
            noise: Gaussian::new(seed),
            std,
        }
    }
    fn deriv(&self, x: &[f64], u: &[f64]) -> Vec<f64> {
        (0..x.len())
            .map(|i| {
                self.a[i].iter().zip(x).map(|(a, x)| a * x).sum::<f64>()
                    + self.b[i].iter().zip(u).map(|(b, u)| b * u).sum::<f64>()
            })
            .collect()
    }
    pub fn truth(&self) -> Vec<f64> {
        self.c
            .iter()
            .map(|r| r.iter().zip(&self.x).map(|(c, x)| c * x).sum())
            .collect()
    }
    pub fn measure(&mut self) -> Vec<f64> {
        let t = self.truth();
        t.iter()
            .map(|v| v + self.std * self.noise.next_standard())
            .collect()
    }
    pub fn step(&mut self, u: &[f64], h: f64) {
        let h = h / 10.0;
        for _ in 0..10 {
            let x = self.x.clone();
            let k1 = self.deriv(&x, u);
            let x2: Vec<f64> = x.iter().zip(&k1).map(|(x, k)| x + 0.5 * h * k).collect();
            let k2 = self.deriv(&x2, u);
            let x3: Vec<f64> = x.iter().zip(&k2).map(|(x, k)| x + 0.5 * h * k).collect();
            let k3 = self.deriv(&x3, u);
            let x4: Vec<f64> = x.iter().zip(&k3).map(|(x, k)| x + h * k).collect();
            let k4 = self.deriv(&x4, u);
            for i in 0..x.len() {
                self.x[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
    }
}

/// What the tests need of a plant.
pub trait Sim {
    fn measure(&mut self) -> Vec<f64>;
    fn truth(&self) -> Vec<f64>;
    fn advance(&mut self, u: &[f64], h: f64);
}
impl Sim for Lti {
    fn measure(&mut self) -> Vec<f64> {
        Lti::measure(self)
    }
    fn truth(&self) -> Vec<f64> {
        Lti::truth(self)
    }
    fn advance(&mut self, u: &[f64], h: f64) {
        self.step(u, h)
    }
}
impl<P: Plant> Sim for Noisy<P> {
    fn measure(&mut self) -> Vec<f64> {
        self.outputs().to_vec()
    }
    fn truth(&self) -> Vec<f64> {
        self.true_outputs().to_vec()
    }
    fn advance(&mut self, u: &[f64], h: f64) {
        self.step(u, h)
    }
}

/// A trace of an experiment: samples run, the true outputs' worst deviation from the start.
pub struct Trace {
    pub samples: usize,
    pub deviation: Vec<f64>,
}

/// Hold u0 for `rest` samples in manual, then tune until the experiment ends.
pub fn run_tune(c: &mut Controller, plant: &mut dyn Sim, u0: &[f64], rest: usize) -> Trace {
    let m = c.m();
    let ts = c.design_period();
    c.set_mode(Mode::Manual);
    for i in 0..m {
        c.set_manual(i, u0[i]).unwrap();
    }
    let sp = vec![0.0; m];
    let mut k = 0usize;
    let mut t = 0.0;
    let mut step = |c: &mut Controller, plant: &mut dyn Sim, k: &mut usize| {
        let y = plant.measure();
        c.step(&Sample {
            t,
            y: &y,
            reference: Reference::Setpoint(&sp),
            u_applied: None,
        })
        .unwrap();
        let u = c.u().to_vec();
        plant.advance(&u, ts);
        t += ts;
        *k += 1;
    };
    for _ in 0..rest {
        step(c, plant, &mut k);
    }
    let y0 = plant.truth();
    c.set_mode(Mode::Tune);
    let mut dev = vec![0.0f64; m];
    let start = k;
    while c.mode() == Mode::Tune && k < start + 10_000_000 {
        step(c, plant, &mut k);
        for (d, (y, y0)) in dev.iter_mut().zip(plant.truth().iter().zip(&y0)) {
            *d = d.max((y - y0).abs());
        }
    }
    Trace {
        samples: k - start,
        deviation: dev,
    }
}

fn siso(order: usize, alpha: f64, window: f64, ts: f64) -> ControllerConfig {
    let text = format!(
        "name = \"t\"\nsample_period = {ts}\nalpha = [[{alpha}]]\nreference = \"generator\"\n\
         [[channel]]\norder = {order}\nKp = 2.0\nKd = 2.0\n[channel.estimator]\nwindow = {window}\n\
         [[input]]\nu_min = -10.0\nu_max = 10.0\ntune_amplitude = 0.2\n"
    );
    ControllerConfig::from_toml(&text).unwrap()
}

fn report(c: &Controller) -> String {
    let mut s = String::new();
    tune::describe(
        c.tune_state(),
        c.design_period(),
        &tune::Setting::key,
        &mut s,
    )
    .unwrap();
    s
}

fn first_order() -> Lti {
    // y' = -0.5 y + 2 u: order 1, high-frequency gain 2.
    Lti::new(vec![vec![-0.5]], vec![vec![2.0]], vec![vec![1.0]], 0.01, 3)
}

fn mass_spring() -> Lti {
    // m y'' = u - c y' - k y, m = 0.5, c = 0.4, k = 2: order 2, high-frequency gain 2.
    Lti::new(
        vec![vec![0.0, 1.0], vec![-4.0, -0.8]],
        vec![vec![0.0], vec![2.0]],
        vec![vec![1.0, 0.0]],
        0.001,
        4,
    )
}

#[test]
fn first_order_plant_identified_and_applied() {
    let mut cfg = siso(1, 0.2, 0.1, 0.01);
    cfg.input[0].tune_amplitude = Some(1.0);
    cfg.channel[0].expected_plant_gain = Some(2.0);
    let mut c = Controller::new(&cfg).unwrap();
    let tr = run_tune(&mut c, &mut first_order(), &[0.0], 50);
    eprintln!(
        "{}\nsamples {} deviation {:?}",
        report(&c),
        tr.samples,
        tr.deviation
    );
    let s = c.tune_state().clone();
    assert_eq!(s.status, Status::Done, "{}", s.failure);
    let p = &s.proposal;
    assert_eq!(p.order, vec![1]);
    assert!(
        (p.alpha_measured[0] - 2.0).abs() < 0.3,
        "alpha {}",
        p.alpha_measured[0]
    );
    // α at the default ×3 tune_margin against r_max of the configured window (10 taps).
    let r_max = c.max_gain_ratios()[0];
    assert!((p.r_max[0] - r_max).abs() < 1e-9 * r_max);
    assert!((p.alpha[0] - 3.0 * p.alpha_measured[0] / r_max).abs() < 1e-9 * p.alpha[0]);
    assert!((p.margin[0] - 3.0).abs() < 1e-9);
    // A stable plant from rest keeps the declared deviation.
    assert_eq!(c.tune_design().deviation_exceeded(&s), None);
    // τ from the configured Kp = 2 (no Ki): 0.5 s; a double pole at -1/τ: Kp = 2/τ = 4,
    // Ki = 1/τ² = 4.
    assert_eq!((p.kp[0], p.ki[0], p.kd[0]), (4.0, 4.0, 0.0));
    assert!(
        p.noise[0] > 0.007 && p.noise[0] < 0.013,
        "noise {}",
        p.noise[0]
    );
    // Declared before the start: duration and deviation.
    assert_eq!(tr.samples, s.plan.samples());
    let predicted = s.plan.deviation[0];
    assert!(
        tr.deviation[0] <= 1.2 * predicted && tr.deviation[0] >= 0.5 * predicted,
        "deviation {} predicted {predicted}",
        tr.deviation[0]
    );
    // Back in manual at u0, nothing applied yet.
    assert_eq!(c.mode(), Mode::Manual);
    assert_eq!(c.u(), &[0.0]);
    assert_eq!(c.alpha_requested(), &[0.2]);
    // mode = 0 accepts it; the next sample applies it (a redone sample would too) and
    // starts the integrators from zero.
    c.set_mode(Mode::Automatic);
    assert_eq!(c.mode(), Mode::Automatic);
    sample_at(&mut c, 10.0, 0.0);
    assert_eq!(c.alpha_requested(), &p.alpha[..]);
    assert_eq!((c.gains(0).kp, c.gains(0).ki), (4.0, 4.0));
    assert_eq!(c.tune_state().status, Status::Applied);
    assert_eq!(c.integrators(), &[0.0]);
}

#[test]
fn the_proposed_alpha_keeps_tune_margin_and_at_least_margin_warning() {
    // (tune_margin, margin_warning) -> the margin α keeps against r_max.
    for (tune_margin, warning, kept) in [(4.0, 2.0, 4.0), (1.5, 1.0, 1.5), (3.0, 5.0, 5.0)] {
        let mut cfg = siso(1, 0.2, 0.1, 0.01);
        cfg.input[0].tune_amplitude = Some(1.0);
        cfg.channel[0].expected_plant_gain = Some(2.0);
        cfg.tune_margin = tune_margin;
        cfg.margin_warning = warning;
        let mut c = Controller::new(&cfg).unwrap();
        run_tune(&mut c, &mut first_order(), &[0.0], 50);
        let s = c.tune_state();
        assert_eq!(s.status, Status::Done, "{}", s.failure);
        let p = &s.proposal;
        assert!(
            (p.margin[0] - kept).abs() < 1e-9,
            "{tune_margin} {warning}: {}",
            p.margin[0]
        );
        let r_max = c.max_gain_ratios()[0];
        assert!((p.alpha[0] - kept * p.alpha_measured[0] / r_max).abs() < 1e-9 * p.alpha[0]);
    }
}

#[test]
fn a_tune_margin_below_1_is_refused_naming_the_key() {
    let mut text = siso(1, 0.2, 0.1, 0.01);
    text.tune_margin = 0.9;
    let e = text.validate().unwrap_err();
    assert_eq!(e.key, "tune_margin", "{e:?}");
}

#[test]
fn tune_apply_applies_at_the_end() {
    let mut cfg = siso(1, 0.2, 0.1, 0.01);
    cfg.input[0].tune_amplitude = Some(1.0);
    let mut c = Controller::new(&cfg).unwrap();
    c.set_tune_apply(true);
    run_tune(&mut c, &mut first_order(), &[0.0], 50);
    // Ended: automatic from now on; the next sample (or a host's commit) applies it.
    assert_eq!(c.mode(), Mode::Automatic, "{}", c.tune_state().failure);
    assert_eq!(c.alpha_requested(), &[0.2]);
    sample_at(&mut c, 100.0, 0.0);
    assert_eq!(c.tune_state().status, Status::Applied);
    assert_eq!(c.mode(), Mode::Automatic);
    assert_eq!(c.alpha_requested(), &c.tune_state().proposal.alpha[..]);
}

#[test]
fn mass_spring_is_second_order() {
    let cfg = siso(1, 1.0, 0.1, 0.01);
    let mut c = Controller::new(&cfg).unwrap();
    let tr = run_tune(&mut c, &mut mass_spring(), &[0.0], 50);
    eprintln!(
        "{}\nsamples {} deviation {:?}",
        report(&c),
        tr.samples,
        tr.deviation
    );
    let s = c.tune_state().clone();
    assert_eq!(s.status, Status::Done, "{}", s.failure);
    assert_eq!(s.proposal.order, vec![2]);
    assert!(
        (s.proposal.alpha_measured[0] - 2.0).abs() < 0.6,
        "{}",
        s.proposal.alpha_measured[0]
    );
    // τ = 1/Kp = 0.5 s (the configured order 1, no K_I); the proposed order 2 puts three poles
    // at -1/τ: Kp = 3/τ² = 12, Ki = 1/τ³ = 8, Kd = 3/τ = 6.
    assert_eq!(
        (s.proposal.kp[0], s.proposal.ki[0], s.proposal.kd[0]),
        (12.0, 8.0, 6.0)
    );
    // The FMU cannot change the order: applying is refused and changes nothing.
    let err = c.apply_proposal().unwrap_err().to_string();
    assert!(err.contains("order 2"), "{err}");
    assert_eq!(c.alpha_requested(), &[1.0]);
    // The configuration written from it has order 2 and a valid order-2 estimator.
    let tuned = offline::tuned_config(&cfg, &s.proposal, true).unwrap();
    assert_eq!(tuned.channel[0].order, 2);
    Controller::new(&tuned).unwrap();
}

#[test]
fn non_minimum_phase_refused() {
    // (1 - s)/(s + 1)²: x1' = x2, x2' = -x1 - 2 x2 + u, y = x1 - x2; high-frequency gain -1,
    // static gain +1.
    let mut plant = Lti::new(
        vec![vec![0.0, 1.0], vec![-1.0, -2.0]],
        vec![vec![0.0], vec![1.0]],
        vec![vec![1.0, -1.0]],
        0.01,
        5,
    );
    let mut cfg = siso(1, 1.0, 0.1, 0.01);
    cfg.channel[0].tune_time_constant = Some(2.0);
    cfg.input[0].tune_amplitude = Some(1.0);
    let mut c = Controller::new(&cfg).unwrap();
    run_tune(&mut c, &mut plant, &[0.0], 50);
    let s = c.tune_state();
    eprintln!("{}", report(&c));
    assert_eq!(s.status, Status::Failed);
    assert!(
        matches!(
            s.failure,
            Failure::WrongDirection {
                channel: 0,
                input: 0,
                ..
            }
        ),
        "{:?}",
        s.failure
    );
    assert!(s.failure.to_string().contains("non-minimum-phase"));
    assert_eq!(c.mode(), Mode::Manual);
    assert_eq!(c.alpha_requested(), &[1.0]);
    c.set_mode(Mode::Automatic);
    assert_eq!(
        c.alpha_requested(),
        &[1.0],
        "a failed experiment changes nothing"
    );
}

fn sample_at(c: &mut Controller, t: f64, y: f64) {
    c.step(&Sample {
        t,
        y: &[y],
        reference: Reference::Setpoint(&[0.0]),
        u_applied: None,
    })
    .unwrap();
}

#[test]
fn no_room_for_the_excitation_is_refused_at_the_first_sample() {
    let cfg = siso(1, 1.0, 0.1, 0.01);
    let mut c = Controller::new(&cfg).unwrap();
    c.set_mode(Mode::Manual);
    c.set_manual(0, 10.0).unwrap();
    sample_at(&mut c, 0.0, 0.0);
    c.set_mode(Mode::Tune);
    assert_eq!(c.mode(), Mode::Tune);
    sample_at(&mut c, 0.01, 0.0);
    assert_eq!(c.mode(), Mode::Manual);
    assert_eq!(c.u(), &[10.0]);
    let s = c.tune_state();
    assert!(
        matches!(s.failure, Failure::Saturated { input: 0, .. }),
        "{:?}",
        s.failure
    );
    assert_eq!(s.status.code(&s.failure), -1);
    assert!(s
        .failure
        .to_string()
        .contains("or lower input[1].tune_amplitude"));
}

#[test]
fn too_small_an_amplitude_gives_no_response() {
    let mut cfg = siso(1, 1.0, 0.1, 0.01);
    cfg.input[0].tune_amplitude = Some(0.01);
    let mut c = Controller::new(&cfg).unwrap();
    run_tune(&mut c, &mut first_order(), &[0.0], 50);
    let s = c.tune_state();
    assert!(
        matches!(s.failure, Failure::NoResponse { channel: 0, .. }),
        "{:?}",
        s.failure
    );
}

#[test]
fn leaving_the_mode_aborts() {
    let cfg = siso(1, 1.0, 0.1, 0.01);
    let mut c = Controller::new(&cfg).unwrap();
    c.set_mode(Mode::Tune);
    sample_at(&mut c, 0.0, 0.0);
    assert_eq!(c.tune_state().status, Status::Running);
    c.set_mode(Mode::Automatic);
    sample_at(&mut c, 0.01, 0.0);
    assert_eq!(c.tune_state().failure, Failure::Aborted);
    assert_eq!(c.alpha_requested(), &[1.0]);
    assert_eq!(c.mode(), Mode::Automatic);
}

/// A sample undone and redone (as the FMU does when inputs or tunables change at the same
/// instant) starts, runs, ends and applies the experiment exactly as the first time: the undo
/// record saves the experiment's state whenever a sample can change it.
#[test]
fn a_redone_sample_starts_and_ends_the_experiment_again() {
    let mut cfg = siso(1, 0.2, 0.1, 0.01);
    cfg.input[0].tune_amplitude = Some(1.0);
    let mut c = Controller::new(&cfg).unwrap();
    c.set_tune_apply(true);
    let mut plant = first_order();
    let ts = c.design_period();
    let mut undo = c.new_undo();
    // One sample at t, undone after a provisional one with a wrong measurement, then redone.
    let redo = |c: &mut Controller, undo: &mut Undo, t: f64, y: f64| {
        let before = c.clone();
        let step = |c: &mut Controller, undo: &mut Undo, y: f64| {
            c.step_undoable(
                &Sample {
                    t,
                    y: &[y],
                    reference: Reference::Setpoint(&[0.0]),
                    u_applied: None,
                },
                undo,
            )
            .unwrap()
        };
        step(c, undo, y + 0.5);
        c.undo(undo).unwrap();
        assert_eq!(
            c.tune_state(),
            before.tune_state(),
            "t = {t}: the experiment's state is undone"
        );
        step(c, undo, y - 0.5);
        let sample = Sample {
            t,
            y: &[y],
            reference: Reference::Setpoint(&[0.0]),
            u_applied: None,
        };
        c.redo(&sample, undo).unwrap();
    };
    c.set_mode(Mode::Tune);
    let y = plant.measure();
    redo(&mut c, &mut undo, 0.0, y[0]);
    assert_eq!(c.tune_state().status, Status::Running);
    assert_eq!(c.tune_state().k, 1);
    plant.step(c.u(), ts);
    let mut k = 1;
    let mut twin = c.clone();
    while c.mode() == Mode::Tune {
        let y = plant.measure();
        redo(&mut c, &mut undo, k as f64 * ts, y[0]);
        sample_at(&mut twin, k as f64 * ts, y[0]);
        assert_eq!((c.u(), c.tune_state()), (twin.u(), twin.tune_state()));
        plant.step(c.u(), ts);
        k += 1;
    }
    assert_eq!(c.tune_state().status, Status::Done);
    // The next sample applies it; redone, it applies it the same way.
    let y = plant.measure();
    redo(&mut c, &mut undo, k as f64 * ts, y[0]);
    sample_at(&mut twin, k as f64 * ts, y[0]);
    assert_eq!(c.tune_state().status, Status::Applied);
    assert_eq!(c.mode(), Mode::Automatic);
    assert_eq!(c.alpha_requested(), &c.tune_state().proposal.alpha[..]);
    assert_eq!(c.u(), twin.u());
    assert_eq!(c.state(), twin.state());
}

/// The shipped linear example with α = I and tune amplitudes 1 and 10.
fn paper_linear_config() -> ControllerConfig {
    let text = std::fs::read_to_string(format!(
        "{}/../examples/linear2x2.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let mut cfg = ControllerConfig::from_toml(&text).unwrap();
    cfg.alpha = vec![vec![1.0, 0.0], vec![0.0, 1.0]];
    cfg.input[0].tune_amplitude = Some(1.0);
    cfg.input[1].tune_amplitude = Some(10.0);
    cfg
}

#[test]
fn paper_linear_plant() {
    let cfg = paper_linear_config();
    let mut c = Controller::new(&cfg).unwrap();
    let mut plant = Noisy::new(Linear2x2::default(), NoiseParams { std: 0.01, seed: 1 });
    let tr = run_tune(&mut c, &mut plant, &[0.0, 0.0], 50);
    eprintln!(
        "{}\nsamples {} deviation {:?}",
        report(&c),
        tr.samples,
        tr.deviation
    );
    let s = c.tune_state();
    assert_eq!(s.status, Status::Done, "{}", s.failure);
    let p = &s.proposal;
    assert_eq!(p.order, vec![1, 2]);
    // The true high-frequency gains are 1 on the diagonal; u1 enters y2 at the third
    // derivative (F absorbs it), y1 does not depend on u2.
    assert!(
        (p.alpha_measured[0] - 1.0).abs() < 0.2,
        "{:?}",
        p.alpha_measured
    );
    // y2/u2 = s²/((s+0.004)(s+0.04)(s-0.4)(s+4)): the pole at -4 (0.25 s) acts within the
    // 0.24 s the measurement spans, so the gain seen at the estimator's time scale is lower
    // (measured 0.66 with seed 1).
    assert!(
        p.alpha_measured[3] > 0.5 && p.alpha_measured[3] < 1.2,
        "{:?}",
        p.alpha_measured
    );
    assert_eq!((p.alpha_measured[1], p.alpha_measured[2]), (0.0, 0.0));
    // y1's pole at +1 carries it far past the declared deviation (the ultra-local model's);
    // y2 keeps its own.
    let x = c
        .tune_design()
        .deviation_exceeded(s)
        .expect("y1 broke the declaration");
    assert_eq!(x.channel, 0, "{x}");
    assert!(x.measured > 2.0 * x.declared && x.band > 0.0, "{x}");
    assert!(s.deviation[1] <= s.plan.deviation[1], "{:?}", s.deviation);
}

/// The experiment is plain data: a controller restored mid-experiment ends with the same proposal.
#[test]
fn saved_mid_experiment_ends_the_same() {
    let mut cfg = siso(1, 0.2, 0.1, 0.01);
    cfg.input[0].tune_amplitude = Some(1.0);
    let mut a = Controller::new(&cfg).unwrap();
    let mut plant = first_order();
    a.set_mode(Mode::Tune);
    let ts = a.design_period();
    let mut t = 0.0;
    for _ in 0..200 {
        let y = plant.measure();
        a.step(&Sample {
            t,
            y: &y,
            reference: Reference::Setpoint(&[0.0]),
            u_applied: None,
        })
        .unwrap();
        plant.step(a.u(), ts);
        t += ts;
    }
    let mut b = Controller::new(&cfg).unwrap();
    b.set_tunables(a.tunables()).unwrap();
    b.set_state(a.state()).unwrap();
    let mut plant_b = Lti {
        x: plant.x.clone(),
        noise: plant.noise.clone(),
        ..first_order()
    };
    while a.mode() == Mode::Tune {
        for (c, p) in [(&mut a, &mut plant), (&mut b, &mut plant_b)] {
            let y = p.measure();
            c.step(&Sample {
                t,
                y: &y,
                reference: Reference::Setpoint(&[0.0]),
                u_applied: None,
            })
            .unwrap();
            p.step(c.u(), ts);
        }
        t += ts;
    }
    assert_eq!(a.tune_state().status, Status::Done);
    assert_eq!(a.tune_state(), b.tune_state());
}

/// The offline analysis of a recorded experiment gives the proposal the controller made.
#[test]
fn offline_analysis_of_the_record_matches() {
    let mut cfg = siso(1, 0.2, 0.1, 0.01);
    cfg.input[0].tune_amplitude = Some(1.0);
    let mut c = Controller::new(&cfg).unwrap();
    let (us, ys) = record_tune(&mut c, &mut first_order());
    let out = offline::analyze(
        &cfg.clone().validated().unwrap(),
        c.tune_settings(),
        &us,
        &ys,
    )
    .unwrap();
    assert!(out.result.is_ok(), "{:?}", out.result);
    assert_eq!(out.state.proposal, c.tune_state().proposal);
}

/// Tune from the first sample until the experiment ends: the record (u applied, y measured).
fn record_tune(c: &mut Controller, plant: &mut dyn Sim) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let (ts, sp) = (c.design_period(), vec![0.0; c.m()]);
    c.set_mode(Mode::Tune);
    let (mut us, mut ys) = (vec![], vec![]);
    let mut t = 0.0;
    while c.mode() == Mode::Tune {
        let y = plant.measure();
        c.step(&Sample {
            t,
            y: &y,
            reference: Reference::Setpoint(&sp),
            u_applied: None,
        })
        .unwrap();
        ys.push(y);
        us.push(c.u().to_vec());
        plant.advance(c.u(), ts);
        t += ts;
    }
    (us, ys)
}

/// The paper's linear plant from rest, tuned with the limit `limit` on y1 (None: none):
/// the controller, and the record (u applied, y measured) of its experiment.
fn linear_tuned_with_limit(
    limit: Option<f64>,
) -> (ControllerConfig, Controller, Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let mut cfg = paper_linear_config();
    cfg.channel[0].tune_deviation_limit = limit;
    let mut c = Controller::new(&cfg).unwrap();
    let mut plant = Noisy::new(Linear2x2::default(), NoiseParams { std: 0.01, seed: 1 });
    let (us, ys) = record_tune(&mut c, &mut plant);
    (cfg, c, us, ys)
}

#[test]
fn a_deviation_limit_stops_the_experiment_with_u_back_at_its_held_value() {
    // Without a limit y1 (pole at +1) drifts to about 9 during the 6.26 s experiment.
    let (_, free, _, _) = linear_tuned_with_limit(None);
    assert_eq!(free.tune_state().status, Status::Done);
    assert!(
        free.tune_state().deviation[0] > 5.0,
        "{:?}",
        free.tune_state().deviation
    );
    let (cfg, c, us, ys) = linear_tuned_with_limit(Some(2.0));
    let s = c.tune_state();
    assert_eq!(s.status, Status::Failed);
    let Failure::DeviationLimit {
        channel,
        deviation,
        limit,
    } = s.failure.clone()
    else {
        panic!("{:?}", s.failure)
    };
    assert_eq!((channel, limit), (0, 2.0));
    assert!(
        deviation > 2.0 && deviation < 2.5,
        "stopped at the first sample past it: {deviation}"
    );
    assert_eq!(s.status.code(&s.failure), -11);
    assert!(
        s.failure
            .to_string()
            .contains("past channel[1].tune_deviation_limit = "),
        "{}",
        s.failure
    );
    // Stopped well before the end, back in manual with u at its held value (0), nothing
    // proposed.
    assert!(
        us.len() < s.plan.samples() * 9 / 10,
        "{} of {}",
        us.len(),
        s.plan.samples()
    );
    assert_eq!(c.mode(), Mode::Manual);
    assert_eq!(c.u(), &[0.0, 0.0]);
    assert_eq!(us.last().unwrap(), &vec![0.0, 0.0]);
    // The analysis of the same record stops at the same sample, for the same reason.
    let settings = tune::Settings::from_config(&cfg);
    let out = offline::analyze(&cfg.clone().validated().unwrap(), &settings, &us, &ys).unwrap();
    assert_eq!(out.result, Err(s.failure.clone()));
}

#[test]
fn a_deviation_limit_the_plant_keeps_changes_nothing() {
    let (_, free, ..) = linear_tuned_with_limit(None);
    // y1's limit above its whole drift: the same experiment, the same proposal.
    let (_, c, ..) = linear_tuned_with_limit(Some(1e3));
    assert_eq!(c.tune_state().status, Status::Done);
    assert_eq!(c.tune_state().proposal, free.tune_state().proposal);
}

#[test]
fn a_negative_or_infinite_deviation_limit_is_refused_naming_it() {
    let mut cfg = siso(1, 0.2, 0.1, 0.01);
    cfg.channel[0].tune_deviation_limit = Some(-1.0);
    assert_eq!(
        cfg.validate().unwrap_err().key,
        "channel[1].tune_deviation_limit"
    );
    cfg.channel[0].tune_deviation_limit = Some(f64::INFINITY);
    assert_eq!(
        cfg.validate().unwrap_err().key,
        "channel[1].tune_deviation_limit"
    );
    let mut c = Controller::new(&siso(1, 0.2, 0.1, 0.01)).unwrap();
    assert!(c.set_tune_deviation_limit(0, -0.5).is_err());
    assert!(c.set_tune_deviation_limit(0, f64::NAN).is_err());
    c.set_tune_deviation_limit(0, 0.3).unwrap();
    assert_eq!(c.tune_settings().deviation_limit, vec![0.3]);
}
