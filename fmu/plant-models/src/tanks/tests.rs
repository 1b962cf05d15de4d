//! Tests of the three tanks: flow law, volume balance, limits, steady state, convergence to a
//! fine reference, step independence, reset and parameter checks.

use super::*;

fn tanks(x0: [f64; 3]) -> ThreeTanks {
    ThreeTanks::new(ThreeTanksParams {
        x0,
        ..Default::default()
    })
    .unwrap()
}

fn run(p: &mut ThreeTanks, u: [f64; 2], h: f64, n: usize) {
    for _ in 0..n {
        p.step(&u, h);
    }
}

#[test]
fn coefficients_match_paper_formula() {
    let p = ThreeTanksParams::default();
    let c = p.coefficients();
    let r = (1.0 / 0.0154) * 5e-5 * (2.0f64 * 9.81).sqrt();
    for (ci, mu) in c.iter().zip([0.5, 0.675, 0.5]) {
        assert!((ci - mu * r).abs() < 1e-15);
    }
    assert!((c[0] - 7.1913e-3).abs() < 1e-6, "{}", c[0]);
}

#[test]
fn volume_balance_of_rhs() {
    // Sum of dx/dt = (q1 + q2)/S - C2 sg(x2) wherever no limit is active.
    let p = ThreeTanks::default();
    let [_, c2, _] = p.params().coefficients();
    use rand_core::SeedableRng;
    let mut rng = crate::noise::Uniform::seed_from_u64(3);
    let mut next = || crate::noise::next_f64(&mut rng);
    for _ in 0..1000 {
        let x = [
            0.01 + 0.6 * next(),
            0.01 + 0.6 * next(),
            0.01 + 0.6 * next(),
        ];
        let q = [1e-4 * next(), 1e-4 * next()];
        let d = p.derivatives(&x, &q);
        let total = d[0] + d[1] + d[2];
        let expected = (q[0] + q[1]) / 0.0154 - c2 * sg(x[1], 1e-6);
        assert!((total - expected).abs() < 1e-15, "{total} vs {expected}");
    }
}

#[test]
fn volume_conserved_with_outlet_closed() {
    let mut p = ThreeTanks::new(ThreeTanksParams {
        mu2: 0.0,
        x0: [0.3, 0.05, 0.1],
        ..Default::default()
    })
    .unwrap();
    let v0: f64 = p.outputs().iter().sum();
    let q = [4e-5, 1e-5];
    run(&mut p, q, 0.1, 1000);
    let v1: f64 = p.outputs().iter().sum();
    let added = (q[0] + q[1]) * 100.0 / 0.0154;
    assert!(
        p.outputs().iter().all(|&x| x < 0.62),
        "no overflow in this run"
    );
    assert!((v1 - v0 - added).abs() < 1e-9, "{} vs {added}", v1 - v0);
    // Levels equalise between tanks 3 and 2 but water moves: x1 > x3 > x2 keeps holding.
    let y = p.outputs();
    assert!(y[0] > y[2] && y[2] > y[1]);
}

#[test]
fn volume_lost_through_outlet_only() {
    // V(0) - V(T) = integral of C2 sqrt(x2) dt (levels, i.e. volume / S), pumps off.
    let mut p = tanks([0.5, 0.3, 0.4]);
    let [_, c2, _] = p.params().coefficients();
    let dt = 0.01;
    let n = 2000; // 20 s, x2 stays well above 0
    let mut samples = vec![sg(p.outputs()[1], 1e-6)];
    let v0: f64 = p.outputs().iter().sum();
    for _ in 0..n {
        p.step(&[0.0, 0.0], dt);
        samples.push(sg(p.outputs()[1], 1e-6));
    }
    let v1: f64 = p.outputs().iter().sum();
    // Simpson's rule (n even).
    let mut integral = samples[0] + samples[n];
    for (i, s) in samples.iter().enumerate().take(n).skip(1) {
        integral += if i % 2 == 1 { 4.0 * s } else { 2.0 * s };
    }
    integral *= dt / 3.0 * c2;
    assert!(v0 - v1 > 0.05, "tanks drain noticeably");
    assert!(
        ((v0 - v1) - integral).abs() < 1e-9,
        "{} vs {integral}",
        v0 - v1
    );
}

#[test]
fn levels_never_negative_and_tanks_empty() {
    let mut p = tanks([0.3, 0.1, 0.2]);
    for _ in 0..4000 {
        p.step(&[0.0, 0.0], 1.0);
        assert!(p.outputs().iter().all(|&x| x >= 0.0), "{:?}", p.outputs());
    }
    // After 4000 s without inflow the tanks are empty (finite-time emptying with sqrt).
    assert!(p.outputs().iter().all(|&x| x < 1e-9), "{:?}", p.outputs());
    // Empty tanks and closed pumps stay exactly empty.
    let mut e = tanks([0.0; 3]);
    run(&mut e, [0.0, 0.0], 0.5, 100);
    assert_eq!(e.outputs(), &[0.0, 0.0, 0.0]);
}

#[test]
fn overflow_saturates_at_height() {
    let mut p = tanks([0.6, 0.1, 0.3]);
    let mut reached = false;
    for _ in 0..3000 {
        p.step(&[1e-4, 0.0], 0.1);
        let x1 = p.outputs()[0];
        assert!(x1 <= 0.62, "{x1}");
        if x1 == 0.62 {
            reached = true;
        }
    }
    assert!(reached, "tank 1 filled up: {:?}", p.outputs());
    // While full with inflow above outflow, the level stays at the top.
    let x = p.outputs()[0];
    p.step(&[1e-4, 0.0], 1.0);
    assert_eq!(x, 0.62);
    assert_eq!(p.outputs()[0], 0.62);
    // The derivative of a full tank is not positive.
    let d = p.derivatives(&[0.62, 0.1, 0.3], &[1e-4, 0.0]);
    assert_eq!(d[0], 0.0);
    // An empty tank's derivative is not negative.
    let d = p.derivatives(&[0.0, 0.0, 0.3], &[0.0, 0.0]);
    assert!(d[0] >= 0.0 && d[1] >= 0.0);
}

#[test]
fn pump_flows_clamped() {
    let mut a = tanks([0.2, 0.2, 0.2]);
    let mut b = a.clone();
    a.step(&[-1.0, 1.0], 5.0);
    b.step(&[0.0, 1e-4], 5.0);
    assert_eq!(a.applied_flows(), [0.0, 1e-4]);
    assert_eq!(a.outputs(), b.outputs());
}

#[test]
fn steady_state_matches_flow_balance() {
    // q1 = S C1 sqrt(x1 - x3) = S C3 sqrt(x3 - x2), q1 + q2 = S C2 sqrt(x2).
    let q = [3e-5, 3e-5];
    let mut p = tanks([0.0; 3]);
    let [c1, c2, c3] = p.params().coefficients();
    let s = 0.0154;
    let x2 = ((q[0] + q[1]) / (s * c2)).powi(2);
    let x3 = x2 + (q[0] / (s * c3)).powi(2);
    let x1 = x3 + (q[0] / (s * c1)).powi(2);
    run(&mut p, q, 10.0, 1000);
    let y = p.outputs();
    for (got, want) in y.iter().zip([x1, x2, x3]) {
        assert!((got - want).abs() < 1e-6, "{got} vs {want}");
    }
}

/// A reference solution: RK4 with a fixed tiny step (independent of the adaptive code).
fn rk4_reference(p: &ThreeTanks, x0: [f64; 3], q: [f64; 2], t_end: f64, dt: f64) -> [f64; 3] {
    let n = (t_end / dt).round() as usize;
    let mut x = x0;
    for _ in 0..n {
        let k1 = p.derivatives(&x, &q);
        let k2 = p.derivatives(&std::array::from_fn(|i| x[i] + 0.5 * dt * k1[i]), &q);
        let k3 = p.derivatives(&std::array::from_fn(|i| x[i] + 0.5 * dt * k2[i]), &q);
        let k4 = p.derivatives(&std::array::from_fn(|i| x[i] + dt * k3[i]), &q);
        x = std::array::from_fn(|i| {
            (x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])).max(0.0)
        });
    }
    x
}

#[test]
fn converges_to_fine_reference() {
    // Smooth case (levels ordered, no limit): adaptive vs RK4 at dt = 1e-3.
    let x0 = [0.4, 0.1, 0.25];
    let q = [5e-5, 2e-5];
    let mut p = tanks(x0);
    run(&mut p, q, 0.1, 500);
    let r = rk4_reference(&p, x0, q, 50.0, 1e-3);
    for (a, b) in p.outputs().iter().zip(r) {
        assert!((a - b).abs() < 1e-10, "{a} vs {b}");
    }
    // Start from empty (sqrt-like growth of the level differences) vs a much tighter
    // tolerance: the error shrinks with the tolerance and is tiny at the defaults.
    let run_tol = |rtol: f64, atol: f64| {
        let mut p = ThreeTanks::new(ThreeTanksParams {
            rtol,
            atol,
            ..Default::default()
        })
        .unwrap();
        run(&mut p, q, 0.1, 500);
        assert_eq!(p.stats().forced, 0);
        p.outputs().to_vec()
    };
    let fine = run_tol(1e-13, 1e-15);
    let err = |y: &[f64]| {
        y.iter()
            .zip(&fine)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
    };
    let e_default = err(&run_tol(1e-10, 1e-12));
    let e_loose = err(&run_tol(1e-6, 1e-8));
    assert!(e_default < 1e-10, "{e_default}");
    assert!(e_loose > 10.0 * e_default, "{e_loose} vs {e_default}");
}

#[test]
fn regularised_law_keeps_equal_levels_cheap() {
    // Pump 1 off: the levels settle towards x1 = x3 = x2, where sqrt has infinite slope.
    let count = |delta: f64| {
        let mut p = ThreeTanks::new(ThreeTanksParams {
            x0: [0.4, 0.1, 0.2],
            delta,
            ..Default::default()
        })
        .unwrap();
        run(&mut p, [0.0, 5e-5], 0.1, 20_000);
        let y = p.outputs().to_vec();
        (p.stats().accepted + p.stats().rejected, y)
    };
    let (n_reg, y_reg) = count(1e-6);
    let (n_exact, y_exact) = count(0.0);
    assert!(n_reg <= 20_010, "one step per communication point: {n_reg}");
    assert!(n_exact > 3 * n_reg, "exact law is stiff here: {n_exact}");
    // Equilibrium: all levels equal with C2 sqrt(x2) = q2 / S.
    let [_, c2, _] = ThreeTanksParams::default().coefficients();
    let x_eq = (5e-5 / 0.0154 / c2).powi(2);
    for (a, b) in y_reg.iter().zip(&y_exact) {
        assert!(
            (a - b).abs() < 1e-6,
            "regularisation barely moves the levels"
        );
        assert!((a - x_eq).abs() < 1e-4, "{a} vs {x_eq}");
    }
}

#[test]
fn regularised_flow_law() {
    for d in [1e-3, 0.01, 0.1, 0.5] {
        for sgn in [1.0, -1.0] {
            let exact = sgn * f64::sqrt(d);
            let rel = (sg(sgn * d, 1e-6) - exact) / exact;
            assert!(
                rel <= 0.0 && -rel <= 1e-12 / (4.0 * d * d) * 1.01,
                "{d}: {rel}"
            );
        }
        assert_eq!(sg(d, 0.0), d.sqrt());
        assert_eq!(sg(-d, 0.0), -d.sqrt());
    }
    assert_eq!(sg(0.0, 0.0), 0.0);
    assert_eq!(sg(0.0, 1e-6), 0.0);
    // Slope near zero is 1/sqrt(delta).
    let slope = sg(1e-12, 1e-6) / 1e-12;
    assert!((slope - 1e3).abs() < 1e-6, "{slope}");
}

#[test]
fn independent_of_communication_step() {
    let x0 = [0.1, 0.0, 0.05];
    let q = [8e-5, 1e-5];
    let mut a = tanks(x0);
    let mut b = tanks(x0);
    run(&mut a, q, 0.01, 3000);
    run(&mut b, q, 1.5, 20);
    assert!((a.time() - 30.0).abs() < 1e-9 && b.time() == 30.0);
    for (ya, yb) in a.outputs().iter().zip(b.outputs()) {
        assert!((ya - yb).abs() < 1e-9, "{ya} vs {yb}");
    }
}

#[test]
fn reset_restarts_identically() {
    let mut p = tanks([0.1, 0.2, 0.3]);
    run(&mut p, [5e-5, 5e-5], 0.1, 50);
    let first = p.outputs().to_vec();
    p.reset();
    assert_eq!(p.outputs(), &[0.1, 0.2, 0.3]);
    assert_eq!(p.time(), 0.0);
    run(&mut p, [5e-5, 5e-5], 0.1, 50);
    assert_eq!(p.outputs(), &first[..]);
}

#[test]
fn invalid_params_rejected() {
    let bad = [
        ThreeTanksParams {
            s: 0.0,
            ..Default::default()
        },
        ThreeTanksParams {
            q_max: -1.0,
            ..Default::default()
        },
        ThreeTanksParams {
            x0: [0.0, 0.7, 0.0],
            ..Default::default()
        },
        ThreeTanksParams {
            rtol: f64::NAN,
            ..Default::default()
        },
    ];
    for p in bad {
        assert!(ThreeTanks::new(p).is_err());
    }
}
