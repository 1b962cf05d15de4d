//! Controller behaviours: plants with known answers, classical PID, limits and anti-windup,
//! modes, applied input, bad samples, stability guard, refusals, reset and state round trip.

use modelfree_core::controller::stability::{max_gain_ratio, pulse_response, report};
use modelfree_core::controller::{
    Controller, ControllerConfig, ControllerError, FForm, Mode, Reference, Sample, State,
    StepStatus, Tunables, Undo,
};
use modelfree_core::estimator::{Estimator, EstimatorSpec, Rule};

/// A SISO configuration: order n, alpha, gains, window, limits.
fn siso(
    n: usize,
    alpha: f64,
    kp: f64,
    ki: f64,
    kd: f64,
    extra_input: &str,
    extra_top: &str,
) -> ControllerConfig {
    let text = format!(
        r#"
name = "test"
sample_period = 0.01
alpha = [[{alpha}]]
{extra_top}
[[channel]]
order = {n}
Kp = {kp}
Ki = {ki}
Kd = {kd}
[channel.estimator]
window = 0.05
[[input]]
{extra_input}
"#
    );
    ControllerConfig::from_toml(&text).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

/// Simple plants integrated exactly enough with fine Euler substeps: x' = f(x, u).
struct Ode {
    x: Vec<f64>,
    f: fn(&[f64], f64) -> Vec<f64>,
    out: fn(&[f64]) -> f64,
}
impl Ode {
    fn step(&mut self, u: f64, h: f64) {
        let sub = 100;
        for _ in 0..sub {
            let d = (self.f)(&self.x, u);
            for (x, d) in self.x.iter_mut().zip(d) {
                *x += h / sub as f64 * d;
            }
        }
    }
}

/// Run a SISO loop against a constant setpoint; returns the final |error| and the trajectory.
fn track(cfg: &ControllerConfig, plant: &mut Ode, r: f64, t_end: f64) -> (f64, Vec<f64>) {
    let mut c = Controller::new(cfg).unwrap();
    let ts = cfg.sample_period;
    let mut ys = Vec::new();
    for k in 0..(t_end / ts) as usize {
        let y = (plant.out)(&plant.x);
        ys.push(y);
        c.step(&Sample {
            t: k as f64 * ts,
            y: &[y],
            reference: Reference::External {
                y: &[r],
                dy: &[0.0],
                ddy: &[0.0],
            },
            u_applied: None,
        })
        .unwrap();
        plant.step(c.u()[0], ts);
    }
    ((r - (plant.out)(&plant.x)).abs(), ys)
}

#[test]
fn ip_tracks_a_first_order_lag_an_unstable_first_order_and_a_double_integrator() {
    // y' = -y + 2u (true gain 2, alpha 10: r = 0.2)
    let mut lag = Ode {
        x: vec![0.0],
        f: |x, u| vec![-x[0] + 2.0 * u],
        out: |x| x[0],
    };
    let (e, _) = track(&siso(1, 10.0, 2.0, 0.0, 0.0, "", ""), &mut lag, 1.0, 10.0);
    assert!(e < 1e-3, "lag: {e}");
    // y' = +y + u (unstable)
    let mut unstable = Ode {
        x: vec![0.0],
        f: |x, u| vec![x[0] + u],
        out: |x| x[0],
    };
    let (e, _) = track(
        &siso(1, 5.0, 2.0, 0.0, 0.0, "", ""),
        &mut unstable,
        1.0,
        10.0,
    );
    assert!(e < 1e-3, "unstable: {e}");
    // y'' = u (double integrator), n = 2, iPD
    let mut dint = Ode {
        x: vec![0.0, 0.0],
        f: |x, u| vec![x[1], u],
        out: |x| x[0],
    };
    let (e, ys) = track(&siso(2, 5.0, 4.0, 0.0, 4.0, "", ""), &mut dint, 1.0, 15.0);
    assert!(e < 1e-3, "double integrator: {e}");
    assert!(ys.iter().all(|y| y.is_finite() && *y < 1.3));
}

#[test]
fn classical_pid_mode_equals_a_textbook_discrete_pid() {
    let (kp, ki, alpha) = (3.0, 1.5, 2.0);
    let mut cfg = siso(1, alpha, kp, ki, 0.0, "", "");
    cfg.mode = Mode::ClassicalPid;
    let mut c = Controller::new(&cfg).unwrap();
    let ts = cfg.sample_period;
    let mut sum = 0.0;
    for k in 0..500 {
        let t = k as f64 * ts;
        let y = (t * 1.3).sin();
        let r = 0.5;
        c.step(&Sample {
            t,
            y: &[y],
            reference: Reference::External {
                y: &[r],
                dy: &[0.0],
                ddy: &[0.0],
            },
            u_applied: None,
        })
        .unwrap();
        let e = r - y;
        sum += e * ts;
        let textbook = (kp * e + ki * sum) / alpha;
        assert!(
            (c.u()[0] - textbook).abs() < 1e-12,
            "k={k}: {} vs {textbook}",
            c.u()[0]
        );
    }
}

#[test]
fn limits_rate_and_conditional_anti_windup_prevent_overshoot_after_saturation() {
    // y' = u, u in [-0.2, 0.2]: a unit step saturates for ~5 s; the integrator must not wind up.
    let run = |aw: &str| {
        let cfg = siso(
            1,
            1.0,
            2.0,
            1.0,
            0.0,
            "u_min = -0.2\nu_max = 0.2\nrate_max = 10.0",
            &format!("anti_windup = \"{aw}\""),
        );
        let mut p = Ode {
            x: vec![0.0],
            f: |_, u| vec![u],
            out: |x| x[0],
        };
        let (_, ys) = track(&cfg, &mut p, 1.0, 20.0);
        ys.iter().fold(0.0f64, |m, y| m.max(*y)) - 1.0
    };
    let none = run("none");
    let cond = run("conditional");
    let back = run("back_calculation");
    assert!(none > 0.1, "no anti-windup should overshoot: {none}");
    assert!(
        cond < 0.02 && back < 0.05,
        "conditional {cond}, back-calculation {back}"
    );
    // Rate limit honoured.
    let cfg = siso(1, 1.0, 50.0, 0.0, 0.0, "rate_max = 1.0", "");
    let mut c = Controller::new(&cfg).unwrap();
    let mut prev = 0.0;
    for k in 0..50 {
        c.step(&Sample {
            t: k as f64 * 0.01,
            y: &[0.0],
            reference: Reference::External {
                y: &[1.0],
                dy: &[0.0],
                ddy: &[0.0],
            },
            u_applied: None,
        })
        .unwrap();
        assert!((c.u()[0] - prev).abs() <= 1.0 * 0.01 + 1e-12);
        prev = c.u()[0];
    }
}

#[test]
fn f_is_computed_from_the_applied_input() {
    // y' = F + 2u with F = 0: if the plant really received u_applied = 0.3, F must be ~0
    // only when computed from u_applied.
    let cfg = siso(1, 2.0, 1.0, 0.0, 0.0, "", "u_applied = true");
    let mut with = Controller::new(&cfg).unwrap();
    let mut without = Controller::new(&cfg).unwrap();
    let mut y: f64 = 0.0;
    for k in 0..200 {
        let t = k as f64 * 0.01;
        let yv = [y];
        let s = |ua| Sample {
            t,
            y: &yv,
            reference: Reference::External {
                y: &[0.0],
                dy: &[0.0],
                ddy: &[0.0],
            },
            u_applied: ua,
        };
        with.step(&s(Some(&[0.3]))).unwrap();
        without.step(&s(None)).unwrap();
        y += 0.01 * 2.0 * 0.3;
    }
    assert!(
        with.f()[0].abs() < 1e-6,
        "F from applied input: {}",
        with.f()[0]
    );
    assert!(
        without.f()[0].abs() > 0.1,
        "F from the computed u is wrong here: {}",
        without.f()[0]
    );
}

#[test]
fn manual_mode_is_bumpless_both_ways() {
    let cfg = siso(1, 2.0, 1.0, 0.5, 0.0, "", "");
    let mut c = Controller::new(&cfg).unwrap();
    let mut y = 0.0;
    let step = |c: &mut Controller, k: usize, y: f64| {
        c.step(&Sample {
            t: k as f64 * 0.01,
            y: &[y],
            reference: Reference::External {
                y: &[1.0],
                dy: &[0.0],
                ddy: &[0.0],
            },
            u_applied: None,
        })
        .unwrap();
        c.u()[0]
    };
    for k in 0..300 {
        let u = step(&mut c, k, y);
        y += 0.01 * (-y + 2.0 * u);
    }
    let u_auto = c.u()[0];
    c.set_mode(Mode::Manual);
    assert_eq!(c.manual(0), u_auto);
    let u_first_manual = step(&mut c, 300, y);
    assert!(
        (u_first_manual - u_auto).abs() < 1e-12,
        "auto -> manual bump: {u_auto} -> {u_first_manual}"
    );
    c.set_manual(0, 0.4).unwrap();
    for k in 301..400 {
        let u = step(&mut c, k, y);
        assert_eq!(u, 0.4);
        y += 0.01 * (-y + 2.0 * u);
    }
    c.set_mode(Mode::Automatic);
    let u_back = step(&mut c, 400, y);
    assert!(
        (u_back - 0.4).abs() < 0.02,
        "manual -> auto bump: 0.4 -> {u_back}"
    );
}

#[test]
fn bad_samples_are_held_flagged_never_output_nan_and_end_in_an_error() {
    let mut cfg = siso(1, 2.0, 1.0, 0.0, 0.0, "", "");
    cfg.bad_sample_limit = 3;
    let mut c = Controller::new(&cfg).unwrap();
    let s = |(t, y): (f64, [f64; 1])| {
        move |c: &mut Controller| {
            c.step(&Sample {
                t,
                y: &y,
                reference: Reference::External {
                    y: &[1.0],
                    dy: &[0.0],
                    ddy: &[0.0],
                },
                u_applied: None,
            })
        }
    };
    let s = |t: f64, y: f64| s((t, [y]));
    for k in 0..20 {
        s(k as f64 * 0.01, 0.1 * k as f64 * 0.01)(&mut c).unwrap();
    }
    let u = c.u()[0];
    let window_before = c.window(0).to_vec();
    assert_eq!(s(0.2, f64::NAN)(&mut c).unwrap(), StepStatus::BadSampleHeld);
    assert_eq!(c.u()[0], u);
    assert!(c.window(0).iter().all(|v| v.is_finite()));
    assert_eq!(
        c.window(0)[0],
        window_before[0],
        "the last good sample stands in for the bad one"
    );
    assert_eq!(c.bad_samples(), 1);
    assert_eq!(
        s(0.21, f64::INFINITY)(&mut c).unwrap(),
        StepStatus::BadSampleHeld
    );
    assert!(matches!(
        s(0.22, f64::NEG_INFINITY)(&mut c),
        Err(ControllerError::TooManyBadSamples { count: 3 })
    ));
    assert!(c.u()[0].is_finite());
    // A good sample clears the count.
    assert_eq!(s(0.23, 0.02)(&mut c).unwrap(), StepStatus::Ok);
    assert_eq!(c.bad_samples(), 0);
    // Non-finite references and wrong lengths are refused without changing anything.
    let before = c.samples();
    assert!(c
        .step(&Sample {
            t: 0.24,
            y: &[0.0],
            reference: Reference::External {
                y: &[f64::NAN],
                dy: &[0.0],
                ddy: &[0.0]
            },
            u_applied: None
        })
        .is_err());
    assert!(matches!(
        c.step(&Sample {
            t: 0.24,
            y: &[0.0, 1.0],
            reference: Reference::Setpoint(&[0.0]),
            u_applied: None
        }),
        Err(ControllerError::Dimension {
            what: "y",
            len: 2,
            expected: 1
        })
    ));
    assert_eq!(c.samples(), before);
}

/// Simulate the bare F loop u_k = u_{k-1} - r Σ c_i u_{k-1-i} (derivative form) and report
/// whether it decays.
fn f_loop_decays(form: FForm, c: &[f64], a: &[f64], r: f64) -> bool {
    let n = 20000;
    let mut u = vec![0.0; n];
    u[c.len() + 1] = 1.0;
    for k in c.len() + 2..n {
        let conv: f64 = (0..c.len()).map(|i| c[i] * u[k - 1 - i]).sum();
        u[k] = match form {
            FForm::Derivative => u[k - 1] - r * conv,
            FForm::Integral => (0..a.len()).map(|i| a[i] * u[k - 1 - i]).sum::<f64>() - r * conv,
        };
    }
    u[n - 200..].iter().all(|v| v.abs() < 1e-3)
}

#[test]
fn stability_guard_matches_simulation_of_the_f_loop() {
    for (form, n, window) in [
        (FForm::Derivative, 1, 0.05),
        (FForm::Derivative, 2, 0.1),
        (FForm::Integral, 1, 0.1),
        (FForm::Derivative, 1, 0.2),
    ] {
        let spec = EstimatorSpec::paper(n, window);
        let est = Estimator::new(&spec, 0.01).unwrap();
        let c = pulse_response(est.taps(n).taps(), n, 0.01);
        let sm = Estimator::new(
            &EstimatorSpec {
                max_order: 0,
                rule: Rule::Analytic,
                ..spec
            },
            0.01,
        )
        .unwrap();
        let a = sm.taps(0).taps();
        let r_max = max_gain_ratio(form, &c, a);
        assert!(
            r_max.is_finite() && r_max > 0.0,
            "{form:?} {n} {window}: {r_max}"
        );
        assert!(
            f_loop_decays(form, &c, a, 0.9 * r_max),
            "{form:?} n={n} T={window}: should decay at 0.9 r_max = {}",
            0.9 * r_max
        );
        assert!(
            !f_loop_decays(form, &c, a, 1.1 * r_max),
            "{form:?} n={n} T={window}: should grow at 1.1 r_max = {}",
            1.1 * r_max
        );
    }
    // NOTES §2: r × lag ≲ 1; the integral form tolerates much more.
    let d = Estimator::new(&EstimatorSpec::paper(1, 0.1), 0.01).unwrap();
    let c = pulse_response(d.taps(1).taps(), 1, 0.01);
    let a = Estimator::new(
        &EstimatorSpec {
            max_order: 0,
            rule: Rule::Analytic,
            ..EstimatorSpec::paper(1, 0.1)
        },
        0.01,
    )
    .unwrap();
    let deriv = max_gain_ratio(FForm::Derivative, &c, &[]);
    let integ = max_gain_ratio(FForm::Integral, &c, a.taps(0).taps());
    assert!(
        deriv < 0.5 && integ > 1.5,
        "derivative {deriv}, integral {integ}"
    );
}

#[test]
fn stability_report_warns_when_the_margin_is_small() {
    let ok = siso(1, 10.0, 1.0, 0.0, 0.0, "", "");
    let mut cfg = ok.clone();
    cfg.channel[0].expected_plant_gain = Some(1.0);
    let r = report(&cfg);
    assert!(r[0].warning.is_none(), "{:?}", r[0]);
    assert!((r[0].max_plant_gain - r[0].r_max * 10.0).abs() < 1e-12);
    cfg.channel[0].expected_plant_gain = Some(10.0 * r[0].r_max * 0.8);
    let r = report(&cfg);
    let w = r[0].warning.as_ref().expect("margin x1.25 < x2 must warn");
    assert!(w.contains("channel 1") && w.contains("alpha[1,1]"), "{w}");
}

/// The text of a shipped configuration, examples/<name>.toml.
fn example_text(name: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/../examples/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

/// Replace the first `from` by `to` in the linear example's configuration and return the error.
fn bad(from: &str, to: &str) -> String {
    let base = example_text("linear2x2");
    assert!(base.contains(from), "{from:?} is not in the example");
    ControllerConfig::from_toml(&base.replacen(from, to, 1))
        .unwrap_err()
        .to_string()
}

#[test]
fn configuration_errors_name_the_key_the_value_and_what_is_allowed() {
    let alpha = "alpha = [[10.0, 0.0], [0.0, 10.0]]";
    let cases = [
        (alpha, "alpha = [[1.0, 2.0], [2.0, 4.0]]", "`alpha`"),
        (
            alpha,
            "alpha = [[1.0, 1.0], [1.0, 1.0000000000001]]",
            "ill-conditioned",
        ),
        (alpha, "alpha = [[10.0, 0.0]]", "`alpha`"),
        (alpha, "alpha = [[10.0], [0.0, 10.0]]", "`alpha[1]`"),
        (
            "sample_period = 0.01",
            "sample_period = -1",
            "`sample_period` = -1",
        ),
        (
            "sample_period = 0.01",
            "sample_period = \"fast\"",
            "`sample_period`",
        ),
        ("sample_period = 0.01\n", "", "sample_period"),
        ("order = 2", "order = 3", "`channel[2].order` = 3"),
        (
            "window = 0.1",
            "window = 0.001",
            "`channel[1].estimator.window`",
        ),
        (
            "window = 0.1",
            "window = 0.1\nkappa = -0.5",
            "`channel[1].estimator.kappa` = -0.5",
        ),
        ("Kp = 50.0", "Kp = \"high\"", "`channel[2].Kp`"),
        ("Kp = 50.0", "Kpp = 50.0", "Kpp"),
        ("[[input]]\nname = \"u2\"\n", "", "`input`"),
        (
            "name = \"u2\"",
            "name = \"u2\"\nu_min = 1.0\nu_max = 0.0",
            "`input[2].u_max`",
        ),
        ("name = \"linear2x2_ipid\"", "name = \"9 bad\"", "`name`"),
        ("f_form = \"derivative\"", "f_form = \"magic\"", "f_form"),
    ];
    for (from, to, expected) in cases {
        let msg = bad(from, to);
        assert!(msg.contains(expected), "expected {expected:?} in: {msg}");
        assert!(!msg.contains('\n'), "one line: {msg}");
    }
}

#[test]
fn reset_and_state_round_trip_are_exact() {
    let cfg = ControllerConfig::from_toml(&example_text("three_tanks")).unwrap();
    for form in [FForm::Derivative, FForm::Integral] {
        let mut cfg = cfg.clone();
        cfg.f_form = form;
        let mut a = Controller::new(&cfg).unwrap();
        let drive = |c: &mut Controller, k0: usize, k1: usize| -> Vec<f64> {
            let mut out = Vec::new();
            for k in k0..k1 {
                let t = k as f64 * 0.1;
                let y = [0.2 + 0.01 * (t * 0.7).sin(), 0.1 + 0.01 * (t * 1.1).cos()];
                c.step(&Sample {
                    t,
                    y: &y,
                    reference: Reference::Setpoint(&[0.3, 0.2]),
                    u_applied: None,
                })
                .unwrap();
                out.extend_from_slice(c.u());
                out.extend_from_slice(c.f());
            }
            out
        };
        let first = drive(&mut a, 0, 500);
        let bytes = postcard::to_allocvec(&(a.tunables(), a.state())).unwrap();
        let mut b = Controller::new(&cfg).unwrap();
        let (mut t, mut s): (Tunables, State) = postcard::from_bytes(&bytes).unwrap();
        b.swap_parts(&mut t, &mut s).unwrap();
        assert_eq!(
            drive(&mut a, 500, 900),
            drive(&mut b, 500, 900),
            "{form:?}: continuation must be bit-identical"
        );
        assert!(postcard::from_bytes::<(Tunables, State)>(&bytes[..bytes.len() - 1]).is_err());
        a.reset();
        assert_eq!(
            drive(&mut a, 0, 500),
            first,
            "{form:?}: reset must give the fresh behaviour"
        );
    }
}

#[test]
fn a_refused_state_changes_nothing_and_a_crafted_one_is_refused() {
    let cfg = ControllerConfig::from_toml(&example_text("linear2x2")).unwrap();
    let sample = |t: f64| Sample {
        t,
        y: &[0.1, -0.2],
        reference: Reference::Setpoint(&[1.0, 0.5]),
        u_applied: None,
    };
    let mut a = Controller::new(&cfg).unwrap();
    for k in 0..50 {
        a.step(&sample(k as f64 * 0.01)).unwrap();
    }
    a.set_transition_time(1, 7.25).unwrap();
    let mut g = a.gains(0);
    g.kd = 3.125;
    a.set_gains(0, g).unwrap();
    let mut l = a.limits(1);
    (l.u_min, l.u_max) = (-123.25, 456.75);
    a.set_limits(1, l).unwrap();
    let (tunables, state) = (a.tunables().clone(), a.state().clone());

    // A mode that does not exist does not even decode.
    let code = |mode: Mode| {
        let mut t = tunables.clone();
        t.mode = mode;
        postcard::to_allocvec(&t).unwrap()
    };
    let (auto, manual) = (code(Mode::Automatic), code(Mode::Manual));
    let at = (0..auto.len()).find(|&i| auto[i] != manual[i]).unwrap();
    let mut bad_mode = manual.clone();
    bad_mode[at] = 4; // 0..=3: automatic, manual, classical PID, tune
    assert!(postcard::from_bytes::<Tunables>(&bad_mode).is_err());

    let edit = |f: &dyn Fn(&mut Tunables)| {
        let mut t = tunables.clone();
        f(&mut t);
        t
    };
    let crafted_tunables = [
        ("K_D NaN", edit(&|t| t.gains[0].kd = f64::NAN)),
        ("transition time 0", edit(&|t| t.transition_time[1] = 0.0)),
        ("transition time -1", edit(&|t| t.transition_time[1] = -1.0)),
        (
            "transition time NaN",
            edit(&|t| t.transition_time[1] = f64::NAN),
        ),
        (
            "transition time inf",
            edit(&|t| t.transition_time[1] = f64::INFINITY),
        ),
        ("u_max below u_min", edit(&|t| t.limits[1].u_max = -200.0)),
        ("u_min NaN", edit(&|t| t.limits[1].u_min = f64::NAN)),
        ("alpha inf", edit(&|t| t.alpha[3] = f64::INFINITY)),
        ("one gain short", edit(&|t| _ = t.gains.pop())),
    ];
    // States of other designs: a longer window, the integral form (u smoothers), one channel.
    let other = |text: &str| {
        let c = Controller::new(&ControllerConfig::from_toml(text).unwrap()).unwrap();
        c.state().clone()
    };
    let linear = example_text("linear2x2");
    let crafted_states = [
        (
            "another window",
            other(&linear.replace("window = 0.1", "window = 0.2")),
        ),
        (
            "integral form",
            other(&linear.replace("f_form = \"derivative\"", "f_form = \"integral\"")),
        ),
        ("another number of channels", other(&example_text_siso())),
    ];

    // The target has a history of its own; every refusal must leave it exactly as it was.
    let mut b = Controller::new(&cfg).unwrap();
    for k in 0..20 {
        b.step(&sample(k as f64 * 0.02)).unwrap();
    }
    let bytes = |c: &Controller| postcard::to_allocvec(&(c.tunables(), c.state())).unwrap();
    let before = bytes(&b);
    for (what, t) in &crafted_tunables {
        let (mut t, mut s) = (t.clone(), state.clone());
        assert!(
            b.swap_parts(&mut t, &mut s).is_err(),
            "{what}: must be refused"
        );
        assert!(
            bytes(&b) == before,
            "{what}: a refused state changed the controller"
        );
    }
    for (what, s) in &crafted_states {
        let (mut t, mut s) = (tunables.clone(), s.clone());
        assert!(
            b.swap_parts(&mut t, &mut s).is_err(),
            "{what}: must be refused"
        );
        assert!(b.set_state(&s).is_err(), "{what}: must be refused");
        assert!(
            bytes(&b) == before,
            "{what}: a refused state changed the controller"
        );
    }
    // The genuine parts are taken, tunables included, and the runs continue identically.
    let (mut t, mut s) = (tunables.clone(), state.clone());
    b.swap_parts(&mut t, &mut s).unwrap();
    assert_eq!(b.transition_time(1), 7.25);
    assert_eq!(b.gains(0).kd, 3.125);
    assert_eq!(b.limits(1).u_max, 456.75);
    for k in 50..80 {
        a.step(&sample(k as f64 * 0.01)).unwrap();
        b.step(&sample(k as f64 * 0.01)).unwrap();
        assert_eq!(a.u(), b.u(), "k={k}");
    }
}

/// A one-channel configuration.
fn example_text_siso() -> String {
    "name = \"siso\"\nsample_period = 0.01\nalpha = [[2.0]]\n[[channel]]\norder = 1\nKp = 1.0\n[channel.estimator]\nwindow = 0.1\n[[input]]\n".to_string()
}

/// Undoing a sample ([`Controller::undo`] of what [`Controller::step_undoable`] saved) and
/// taking it again with other inputs leaves the state a controller that only took the second
/// one has, to the bit (the rings included), in every engine and mode, and from the first
/// sample on. Restoring a whole saved state does the same.
#[test]
fn undo_takes_back_exactly_one_step() {
    let base = ControllerConfig::from_toml(&example_text("linear2x2")).unwrap();
    for (form, window, mode) in [
        (FForm::Derivative, 0.1, Mode::Automatic),
        (FForm::Integral, 0.1, Mode::Automatic),
        (FForm::Derivative, 1.0, Mode::Automatic),
        (FForm::Derivative, 0.1, Mode::Manual),
        (FForm::Derivative, 0.1, Mode::ClassicalPid),
    ] {
        let mut cfg = base.clone();
        cfg.f_form = form;
        cfg.mode = mode;
        cfg.channel
            .iter_mut()
            .for_each(|c| c.estimator.window = window);
        let mut c = Controller::new(&cfg).unwrap();
        let mut undo = c.new_undo();
        let step = |c: &mut Controller, undo: &mut Undo, k: usize, y: [f64; 2]| {
            c.step_undoable(
                &Sample {
                    t: k as f64 * 0.01,
                    y: &y,
                    reference: Reference::Setpoint(&[1.0, 0.5]),
                    u_applied: None,
                },
                undo,
            )
            .unwrap();
            postcard::to_allocvec(c.state()).unwrap()
        };
        let mut twin = Controller::new(&cfg).unwrap();
        let mut twin_undo = twin.new_undo();
        for k in 0..300 {
            let y = [
                0.01 * (k as f64 * 0.1).sin(),
                0.02 * (k as f64 * 0.07).cos(),
            ];
            let sample = Sample {
                t: k as f64 * 0.01,
                y: &y,
                reference: Reference::Setpoint(&[1.0, 0.5]),
                u_applied: None,
            };
            let ours = if k % 7 == 3 {
                // The whole state restored instead.
                let saved = c.state().clone();
                step(&mut c, &mut undo, k, [y[0] - 2.0, y[1]]);
                c.set_state(&saved).unwrap();
                step(&mut c, &mut undo, k, y)
            } else if k % 5 == 1 {
                // Redone twice: the record stays that of the instant.
                step(&mut c, &mut undo, k, [y[0] + 1.0, y[1] - 1.0]);
                c.redo(
                    &Sample {
                        y: &[y[0], 3.0],
                        ..sample
                    },
                    &mut undo,
                )
                .unwrap();
                c.redo(&sample, &mut undo).unwrap();
                postcard::to_allocvec(c.state()).unwrap()
            } else {
                step(&mut c, &mut undo, k, [y[0] + 1.0, y[1] - 1.0]);
                c.undo(&undo).unwrap();
                step(&mut c, &mut undo, k, y)
            };
            assert_eq!(
                ours,
                step(&mut twin, &mut twin_undo, k, y),
                "{form:?} T={window} {mode:?} k={k}"
            );
        }
    }
}

/// An undo record of another shape (a single-channel controller's) is refused and changes
/// nothing.
#[test]
fn a_foreign_undo_record_is_refused() {
    let cfg = ControllerConfig::from_toml(&example_text("linear2x2")).unwrap();
    let mut c = Controller::new(&cfg).unwrap();
    let siso = "name = \"siso\"\nsample_period = 0.01\nalpha = [[2.0]]\n[[channel]]\norder = 1\nKp = 1.0\n[channel.estimator]\nwindow = 0.1\n[[input]]\n";
    let other = Controller::new(&ControllerConfig::from_toml(siso).unwrap()).unwrap();
    let foreign = other.new_undo();
    let kept = postcard::to_allocvec(c.state()).unwrap();
    let err = c.undo(&foreign).unwrap_err().to_string();
    assert!(err.contains("undo record does not match"), "{err}");
    assert_eq!(postcard::to_allocvec(c.state()).unwrap(), kept);
}

#[test]
fn undoing_a_sample_keeps_tunables_set_since() {
    // A redone sample uses the tunables set since the state was saved: restoring it must not
    // undo a transition time (or gains) changed between the provisional sample and the redo.
    let cfg = ControllerConfig::from_toml(&example_text("linear2x2")).unwrap();
    let mut c = Controller::new(&cfg).unwrap();
    let sample = |t: f64| Sample {
        t,
        y: &[0.1, -0.2],
        reference: Reference::Setpoint(&[1.0, 0.5]),
        u_applied: None,
    };
    c.step(&sample(0.0)).unwrap();
    let mut undo = c.new_undo();
    c.step_undoable(&sample(0.01), &mut undo).unwrap();
    c.set_transition_time(0, 7.5).unwrap();
    let mut g = c.gains(1);
    g.kp = 3.25;
    c.set_gains(1, g).unwrap();
    c.undo(&undo).unwrap();
    assert_eq!(c.transition_time(0), 7.5);
    assert_eq!(c.gains(1).kp, 3.25);
    // The generator's transition itself (set by the sample's setpoint) is undone.
    let mut twin = Controller::new(&cfg).unwrap();
    twin.step(&sample(0.0)).unwrap();
    twin.set_transition_time(0, 7.5).unwrap();
    twin.set_gains(1, g).unwrap();
    c.step(&sample(0.01)).unwrap();
    twin.step(&sample(0.01)).unwrap();
    assert_eq!(c.u(), twin.u());
    assert_eq!(c.reference(0), twin.reference(0));
}
