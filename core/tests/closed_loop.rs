//! Closed-loop tests on the paper's two examples, Rust plants, no FMI; output noise std 0.01,
//! fixed seeds.

use modelfree_core::controller::{
    AntiWindup, Controller, ControllerConfig, Mode, Reference, Sample,
};
use modelfree_plant_models::{
    Linear2x2, Linear2x2Params, NoiseParams, Noisy, Plant, ThreeTanks, ThreeTanksParams,
};

fn load(name: &str) -> ControllerConfig {
    let path = format!("{}/../examples/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    ControllerConfig::from_toml(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Result of a run: RMS tracking error per output (true output vs reference), max |error|,
/// and the largest |u|.
#[derive(Debug)]
pub struct Run {
    pub rms: Vec<f64>,
    pub max_err: Vec<f64>,
    pub max_u: f64,
    pub y: Vec<Vec<f64>>,
    pub r: Vec<Vec<f64>>,
}

fn run<P: Plant>(
    cfg: &ControllerConfig,
    plant: &mut Noisy<P>,
    mode: Mode,
    t_end: f64,
    setpoint: &dyn Fn(f64) -> [f64; 2],
) -> Run {
    let mut c = Controller::new(cfg).unwrap();
    c.set_mode(mode);
    let ts = cfg.sample_period;
    let steps = (t_end / ts).round() as usize;
    let mut sq = [0.0; 2];
    let mut mx = [0.0f64; 2];
    let mut max_u = 0.0f64;
    let (mut ys, mut rs) = (vec![vec![]; 2], vec![vec![]; 2]);
    let mut counted = 0;
    for k in 0..steps {
        let t = k as f64 * ts;
        let y = plant.outputs()[..2].to_vec();
        let sp = setpoint(t);
        c.step(&Sample {
            t,
            y: &y,
            reference: Reference::Setpoint(&sp),
            u_applied: None,
        })
        .unwrap();
        let truth = &plant.true_outputs()[..2];
        for j in 0..2 {
            let r = c.reference(j)[0];
            let e = r - truth[j];
            if !e.is_finite() || e.abs() > 1e6 {
                return Run {
                    rms: vec![f64::INFINITY; 2],
                    max_err: vec![f64::INFINITY; 2],
                    max_u,
                    y: ys,
                    r: rs,
                };
            }
            sq[j] += e * e;
            mx[j] = mx[j].max(e.abs());
            ys[j].push(truth[j]);
            rs[j].push(r);
        }
        counted += 1;
        max_u = c.u().iter().fold(max_u, |m, u| m.max(u.abs()));
        let u = c.u().to_vec();
        plant.step(&u, ts);
    }
    Run {
        rms: sq.iter().map(|s| (s / counted as f64).sqrt()).collect(),
        max_err: mx.to_vec(),
        max_u,
        y: ys,
        r: rs,
    }
}

fn linear_setpoints(t: f64) -> [f64; 2] {
    [
        if (1.0..11.0).contains(&t) { 1.0 } else { 0.0 },
        if (4.0..14.0).contains(&t) { 0.5 } else { 0.0 },
    ]
}

fn linear_plant(seed: u64) -> Noisy<Linear2x2> {
    Noisy::new(
        Linear2x2::new(&Linear2x2Params::default()).unwrap(),
        NoiseParams { std: 0.01, seed },
    )
}

#[test]
fn linear_example_tracks_and_classical_pid_fails() {
    let cfg = load("linear2x2");
    for seed in 1..=3 {
        let ipid = run(
            &cfg,
            &mut linear_plant(seed),
            Mode::Automatic,
            20.0,
            &linear_setpoints,
        );
        eprintln!(
            "seed {seed} iPID: rms {:?} max {:?} max|u| {}",
            ipid.rms, ipid.max_err, ipid.max_u
        );
        assert!(ipid.rms[0] <= 0.02 && ipid.rms[1] <= 0.02, "{:?}", ipid.rms);
        let pid = run(
            &cfg,
            &mut linear_plant(seed),
            Mode::ClassicalPid,
            20.0,
            &linear_setpoints,
        );
        eprintln!("seed {seed} PID: rms {:?}", pid.rms);
        for j in 0..2 {
            assert!(
                !pid.rms[j].is_finite() || pid.rms[j] >= 20.0 * ipid.rms[j],
                "channel {j}: {:?} vs {:?}",
                pid.rms,
                ipid.rms
            );
        }
    }
}

fn tank_setpoints(t: f64) -> [f64; 2] {
    [
        if t >= 100.0 { 0.45 } else { 0.2 },
        if t >= 400.0 { 0.3 } else { 0.1 },
    ]
}

fn tanks(seed: u64) -> Noisy<ThreeTanks> {
    let p = ThreeTanksParams {
        x0: [0.2, 0.1, 0.15],
        ..Default::default()
    };
    Noisy::new(ThreeTanks::new(p).unwrap(), NoiseParams { std: 0.01, seed })
}

#[test]
fn three_tanks_track_with_pump_limits_and_anti_windup() {
    let cfg = load("three_tanks");
    for seed in [7, 8] {
        let r = run(
            &cfg,
            &mut tanks(seed),
            Mode::Automatic,
            1000.0,
            &tank_setpoints,
        );
        eprintln!(
            "seed {seed} tanks: rms {:?} max {:?} max|u| {}",
            r.rms, r.max_err, r.max_u
        );
        assert!(r.rms[0] <= 0.005 && r.rms[1] <= 0.005, "{:?}", r.rms);
        assert!(r.max_u <= 1e-4 + 1e-15);
    }
}

/// A transition too fast for the pumps (0.25 m in 20 s needs about 4e-4 m³/s against 1e-4):
/// the pump saturates for a long while; with anti-windup the level joins the setpoint without
/// overshoot, without it the integrator winds up and the level overshoots.
#[test]
fn three_tanks_no_windup_overshoot_after_saturation() {
    let overshoot = |aw: AntiWindup| {
        let mut cfg = load("three_tanks");
        cfg.anti_windup = aw;
        for c in cfg.channel.iter_mut() {
            c.transition_time = 20.0;
            c.ki = 0.5;
        }
        let r = run(&cfg, &mut tanks(9), Mode::Automatic, 600.0, &|t| {
            [if t >= 10.0 { 0.45 } else { 0.2 }, 0.1]
        });
        let peak = r.y[0].iter().fold(0.0f64, |m, y| m.max(*y));
        (peak - 0.45, r.max_u)
    };
    let (with, max_u) = overshoot(AntiWindup::Conditional);
    let (back, _) = overshoot(AntiWindup::BackCalculation);
    let (without, _) = overshoot(AntiWindup::None);
    eprintln!(
        "overshoot: conditional {with:.4} m, back-calculation {back:.4} m, none {without:.4} m"
    );
    assert!(max_u <= 1e-4 + 1e-15);
    // Measured: conditional 7 mm (mostly the noise-driven wander), back-calculation 2 cm with the
    // default tracking time (one window), none 14 cm.
    assert!(
        with < 0.01 && back < 0.03,
        "conditional {with}, back-calculation {back}"
    );
    assert!(
        without > 5.0 * with.max(0.005) && without > 2.0 * back,
        "without anti-windup the level should overshoot: {without}"
    );
}
