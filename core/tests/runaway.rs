//! The runaway diagnostic (core::controller::runaway) in closed loop: it warns where an input
//! grows without bound while the references are steady (the paper's linear example, a double
//! zero at s = 0, an unstable zero), and stays silent where u settles, however slowly or far,
//! follows a moving reference, sits at a limit, or drifts inside its range (reports/runaway).

use modelfree_core::controller::{
    Controller, ControllerConfig, Limits, Reference, Runaway, Sample,
};
use modelfree_plant_models::{
    Linear2x2, Linear2x2Params, NoiseParams, Noisy, Plant, ThreeTanks, ThreeTanksParams,
};

fn example(name: &str) -> ControllerConfig {
    let path = format!("{}/../examples/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    ControllerConfig::from_toml(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A single-channel iPI (order 1, K_P = 2, K_I = 1: both poles at -1, τ = 1 s) sampled at
/// 10 ms; α = 10 against the
/// plants' high-frequency gain 1, the linear example's ratio (the F loop's margin).
fn siso(reference: &str) -> ControllerConfig {
    ControllerConfig::from_toml(&format!(
        r#"
name = "siso"
sample_period = 0.01
alpha = [[10.0]]
f_form = "derivative"
error_from = "raw"
reference = "{reference}"
[[channel]]
name = "y"
order = 1
Kp = 2.0
Ki = 1.0
transition_time = 1.0
expected_plant_gain = 1.0
[channel.estimator]
window = 0.1
[[input]]
name = "u"
"#
    ))
    .unwrap()
}

/// A single-input single-output plant x' = A x + B (u + d(t)), y = C x, integrated with RK4 in
/// ten substeps per step (u and d held over each step).
struct Lti {
    a: Vec<[f64; 3]>,
    b: [f64; 3],
    c: [f64; 3],
    x: [f64; 3],
    y: [f64; 1],
    t: f64,
    disturbance: fn(f64) -> f64,
}

impl Lti {
    /// From the transfer function (n2 s² + n1 s + n0) / (s³ + a2 s² + a1 s + a0), in
    /// controllable canonical form.
    fn new(num: [f64; 3], den: [f64; 3], disturbance: fn(f64) -> f64) -> Self {
        let [n2, n1, n0] = num;
        let [a2, a1, a0] = den;
        Lti {
            a: vec![[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-a0, -a1, -a2]],
            b: [0.0, 0.0, 1.0],
            c: [n0, n1, n2],
            x: [0.0; 3],
            y: [0.0],
            t: 0.0,
            disturbance,
        }
    }

    fn deriv(&self, x: &[f64; 3], u: f64) -> [f64; 3] {
        let mut d = [0.0; 3];
        for (r, di) in d.iter_mut().enumerate() {
            *di = (0..3).map(|k| self.a[r][k] * x[k]).sum::<f64>() + self.b[r] * u;
        }
        d
    }
}

impl Plant for Lti {
    fn n_inputs(&self) -> usize {
        1
    }
    fn n_outputs(&self) -> usize {
        1
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn outputs(&self) -> &[f64] {
        &self.y
    }
    fn state(&self) -> &[f64] {
        &self.x
    }
    fn step(&mut self, u: &[f64], h: f64) {
        let u = u[0] + (self.disturbance)(self.t);
        let dt = h / 10.0;
        let add = |x: &[f64; 3], k: &[f64; 3], s: f64| {
            [x[0] + s * k[0], x[1] + s * k[1], x[2] + s * k[2]]
        };
        for _ in 0..10 {
            let x = self.x;
            let k1 = self.deriv(&x, u);
            let k2 = self.deriv(&add(&x, &k1, dt / 2.0), u);
            let k3 = self.deriv(&add(&x, &k2, dt / 2.0), u);
            let k4 = self.deriv(&add(&x, &k3, dt), u);
            for i in 0..3 {
                self.x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        self.t += h;
        self.y[0] = (0..3).map(|k| self.c[k] * self.x[k]).sum();
    }
    fn reset(&mut self) {
        self.x = [0.0; 3];
        self.y = [0.0];
        self.t = 0.0;
    }
}

fn no_disturbance(_: f64) -> f64 {
    0.0
}

/// The reference of a sample at time t: setpoints for the generator, or (y*, y*', y*'').
enum Ref {
    Setpoint(fn(f64) -> Vec<f64>),
    External(fn(f64) -> [f64; 3]),
}

/// What a run showed: each input's finding (the first, with a check that it stayed latched),
/// the largest |u| and the largest |y_true − y*| after `settle` s.
struct Outcome {
    found: Vec<Option<Runaway>>,
    max_u: Vec<f64>,
    max_error_after: f64,
}

fn run<P: Plant>(
    cfg: &ControllerConfig,
    plant: &mut Noisy<P>,
    reference: Ref,
    t_end: f64,
    limits: Option<Limits>,
    settle: f64,
) -> Outcome {
    let mut c = Controller::new(cfg).unwrap();
    if let Some(l) = limits {
        c.set_limits(0, l).unwrap();
    }
    let (m, ts) = (cfg.m(), cfg.sample_period);
    let mut out = Outcome {
        found: vec![None; m],
        max_u: vec![0.0; m],
        max_error_after: 0.0,
    };
    for k in 0..(t_end / ts).round() as usize {
        let t = k as f64 * ts;
        let y = plant.outputs()[..m].to_vec();
        let (sp, ext);
        let reference = match &reference {
            Ref::Setpoint(f) => {
                sp = f(t);
                Reference::Setpoint(&sp)
            }
            Ref::External(f) => {
                ext = f(t);
                Reference::External {
                    y: &ext[0..1],
                    dy: &ext[1..2],
                    ddy: &ext[2..3],
                }
            }
        };
        c.step(&Sample {
            t,
            y: &y,
            reference,
            u_applied: None,
        })
        .unwrap();
        for i in 0..m {
            match (out.found[i], c.runaway(i)) {
                (None, now) => out.found[i] = now,
                (Some(first), now) => assert_eq!(now, Some(first), "input {i}: not latched at {t}"),
            }
            out.max_u[i] = out.max_u[i].max(c.u()[i].abs());
        }
        if t >= settle {
            for j in 0..m {
                let e = (plant.true_outputs()[j] - c.reference(j)[0]).abs();
                out.max_error_after = out.max_error_after.max(e);
            }
        }
        plant.step(c.u(), ts);
    }
    out
}

fn noisy<P: Plant>(p: P, std: f64, seed: u64) -> Noisy<P> {
    Noisy::new(p, NoiseParams { std, seed })
}

/// y* = 1 from 1 s.
fn step(t: f64) -> Vec<f64> {
    vec![if t >= 1.0 { 1.0 } else { 0.0 }]
}

/// The iPI of [`siso`] on `plant`, noise std 0.01; y's error measured from 5 s.
fn siso_run(plant: Lti, seed: u64, reference: Ref, t_end: f64, limits: Option<Limits>) -> Outcome {
    let kind = match reference {
        Ref::Setpoint(_) => "generator",
        Ref::External(_) => "external",
    };
    let mut plant = noisy(plant, 0.01, seed);
    run(&siso(kind), &mut plant, reference, t_end, limits, 5.0)
}

/// The issue's run: setpoints 1 from t = 1 s and 0.5 from t = 5 s, noise 0.01.
fn linear_steps(t: f64) -> Vec<f64> {
    vec![
        if t >= 1.0 { 1.0 } else { 0.0 },
        if t >= 5.0 { 0.5 } else { 0.0 },
    ]
}

#[test]
fn linear_example_warns_on_u2_while_y_tracks() {
    for seed in 1..=3 {
        let mut plant = noisy(
            Linear2x2::new(&Linear2x2Params::default()).unwrap(),
            0.01,
            seed,
        );
        let out = run(
            &example("linear2x2"),
            &mut plant,
            Ref::Setpoint(linear_steps),
            30.0,
            None,
            8.0,
        );
        let r = out.found[1].unwrap_or_else(|| panic!("seed {seed}: u[2] not reported"));
        // The references hold from 7 s (5 s + the 2 s transition); blocks of 1.5 s (3 × τ =
        // 0.5 s of channel 1): block 0 ends at 8.5 s, the growth is seen at two blocks in a row
        // from the fourth block's end, 13 s, or at the fifth's, 14.5 s.
        assert!(
            (12.9..=16.0).contains(&r.t),
            "seed {seed}: found at {} s",
            r.t
        );
        assert!(r.u < -20.0 && r.rate < 0.0, "seed {seed}: {r:?}");
        assert!(
            (1.0..4.0).contains(&r.doubling),
            "seed {seed}: doubling {}",
            r.doubling
        );
        assert!(r.exponent >= 1.5, "seed {seed}: exponent {}", r.exponent);
        // u[1] ramps (about -0.13 per s, the exponent near 1): a ramp is not called runaway.
        assert!(
            out.found[0].is_none(),
            "seed {seed}: u[1] {:?}",
            out.found[0]
        );
        // y tracks all along: that is why the warning is needed.
        assert!(
            out.max_error_after < 0.1,
            "seed {seed}: error {}",
            out.max_error_after
        );
        let text = r.describe("u[2]").to_string();
        assert!(text.starts_with("u[2] grows without bound while the references are steady ("));
        assert!(
            text.contains("doubling every") && text.contains("u_min/u_max"),
            "{text}"
        );
    }
}

#[test]
fn three_tanks_over_1000_s_stay_silent() {
    // The demo's schedule: x1 0.2 -> 0.45 m at 100 s, x3 0.1 -> 0.3 m at 400 s.
    fn schedule(t: f64) -> Vec<f64> {
        vec![
            if t >= 100.0 { 0.45 } else { 0.2 },
            if t >= 400.0 { 0.3 } else { 0.1 },
        ]
    }
    for seed in 1..=5 {
        let p = ThreeTanksParams {
            x0: [0.2, 0.1, 0.15],
            ..Default::default()
        };
        let mut plant = noisy(ThreeTanks::new(p).unwrap(), 0.01, seed);
        let out = run(
            &example("three_tanks"),
            &mut plant,
            Ref::Setpoint(schedule),
            1000.0,
            None,
            1e9,
        );
        assert_eq!(out.found, [None, None], "seed {seed}");
    }
}

#[test]
fn a_double_zero_at_the_origin_is_reported() {
    // s²/(s+1)³: y = 1 needs u ∝ t² (exponent 2).
    let out = siso_run(
        Lti::new([1.0, 0.0, 0.0], [3.0, 3.0, 1.0], no_disturbance),
        1,
        Ref::Setpoint(step),
        60.0,
        None,
    );
    let r = out.found[0].expect("u not reported");
    eprintln!("double zero: {r:?}");
    // Held from 2 s, blocks of 3 s: found at 23 s (u = 270 from 10 settled, exponent 1.62).
    assert!(r.t < 40.0 && r.rate > 0.0 && r.exponent >= 1.5, "{r:?}");
    // y holds 0.91 (F lags the parabola of u) the whole time.
    assert!(out.max_error_after < 0.15, "error {}", out.max_error_after);
}

#[test]
fn an_unstable_zero_is_reported() {
    // (s - 0.05)/(s+1)², with a cancelled pole at -2: holding y needs u ∝ e^{0.05 t}.
    // (s - 0.05)(s + 2) / ((s+1)²(s+2)) = (s² + 1.95 s - 0.1) / (s³ + 4 s² + 5 s + 2)
    let out = siso_run(
        Lti::new([1.0, 1.95, -0.1], [4.0, 5.0, 2.0], no_disturbance),
        1,
        Ref::Setpoint(step),
        60.0,
        None,
    );
    let r = out.found[0].expect("u not reported");
    eprintln!("unstable zero: {r:?}");
    // Found at 29 s (u = 66 from 4.3 settled, exponent 1.66); y within 0.1 of its reference
    // until 60 s (lost past 100 s).
    assert!(r.t < 45.0 && r.rate > 0.0, "{r:?}");
    assert!(out.max_error_after < 0.1, "error {}", out.max_error_after);
}

#[test]
fn a_u_that_settles_slowly_and_far_is_not_reported() {
    // (s + 0.02)(s + 2)/((s+1)²(s+2)): y = 1 needs u = 50, reached with a 50 s time constant
    // from about 1 after the step: u travels 50 times its step, slowly.
    let out = siso_run(
        Lti::new([1.0, 2.02, 0.04], [4.0, 5.0, 2.0], no_disturbance),
        1,
        Ref::Setpoint(step),
        400.0,
        None,
    );
    assert!(out.max_u[0] > 40.0, "u only reached {}", out.max_u[0]);
    assert_eq!(out.found, [None]);
}

/// 1/(s+1) with a third-order denominator (a pole at -2 and -3 cancelled by the zeros).
fn lag(d: fn(f64) -> f64) -> Lti {
    // (s+2)(s+3)/((s+1)(s+2)(s+3)) = (s² + 5 s + 6)/(s³ + 6 s² + 11 s + 6)
    Lti::new([1.0, 5.0, 6.0], [6.0, 11.0, 6.0], d)
}

#[test]
fn steps_and_ramps_of_the_reference_are_not_reported() {
    // Steps every 20 s between four levels, 300 s.
    fn steps(t: f64) -> Vec<f64> {
        vec![[0.0, 1.0, -0.5, 2.0][(t / 20.0) as usize % 4]]
    }
    let out = siso_run(lag(no_disturbance), 2, Ref::Setpoint(steps), 300.0, None);
    assert_eq!(out.found, [None], "steps");
    // A ramp y* = 0.05 t for 200 s, then held: u ramps with it (legitimately), then settles.
    fn ramp(t: f64) -> [f64; 3] {
        if t < 200.0 {
            [0.05 * t, 0.05, 0.0]
        } else {
            [10.0, 0.0, 0.0]
        }
    }
    let out = siso_run(lag(no_disturbance), 3, Ref::External(ramp), 300.0, None);
    assert!(out.max_u[0] > 9.0, "u only reached {}", out.max_u[0]);
    assert_eq!(out.found, [None], "ramp");
}

#[test]
fn a_u_held_at_its_limit_is_not_reported() {
    // y* = 1 needs u = 1; u_max = 0.5 holds it there for 300 s.
    let limits = Limits {
        u_min: -0.5,
        u_max: 0.5,
        rate_max: f64::INFINITY,
    };
    let out = siso_run(
        lag(no_disturbance),
        4,
        Ref::Setpoint(step),
        300.0,
        Some(limits),
    );
    assert_eq!(out.max_u[0], 0.5);
    assert_eq!(out.found, [None]);
}

#[test]
fn slow_drifts_and_noise_are_not_reported() {
    // A disturbance 0.3 (1 - cos(2π t / 400)) that u takes up: it starts as a parabola (the
    // exponent 2 at first) but stays inside the span of the reference step (1).
    fn drift(t: f64) -> f64 {
        0.3 * (1.0 - (2.0 * std::f64::consts::PI * t / 400.0).cos())
    }
    let out = siso_run(lag(drift), 5, Ref::Setpoint(step), 400.0, None);
    assert!(
        out.max_u[0] > 1.5,
        "the drift did not move u: {}",
        out.max_u[0]
    );
    assert_eq!(out.found, [None], "drift");
    // Noise alone, five times the above, at a constant reference for 1000 s.
    fn hold(_: f64) -> Vec<f64> {
        vec![0.5]
    }
    for seed in 6..=8 {
        let mut plant = noisy(lag(no_disturbance), 0.05, seed);
        let out = run(
            &siso("generator"),
            &mut plant,
            Ref::Setpoint(hold),
            1000.0,
            None,
            1e9,
        );
        assert_eq!(out.found, [None], "noise, seed {seed}");
    }
}
