//! Exactness, moments, closed forms, refusals and streaming behaviour of the estimators.

use modelfree_core::estimator::*;

const RULES: [Rule; 4] = [
    Rule::MidPoint,
    Rule::Trapezoidal,
    Rule::Simpson,
    Rule::Analytic,
];

fn spec(kappa: f64, mu: f64, n: usize, theta: Theta, t: f64) -> KernelSpec {
    KernelSpec {
        kappa,
        mu,
        n_trunc: n,
        theta,
        window: Window::Length(t),
    }
}

/// Polynomial sum_d c_d ((s - s0)/T)^d and its n-th derivative.
struct Poly {
    c: Vec<f64>,
    s0: f64,
    t: f64,
}
impl Poly {
    fn deriv(&self, s: f64, n: usize) -> f64 {
        let x = (s - self.s0) / self.t;
        let mut v = 0.0;
        for (d, c) in self.c.iter().enumerate() {
            if d >= n {
                let falling: f64 = ((d - n + 1)..=d).map(|k| k as f64).product();
                v += c * falling * x.powi((d - n) as i32) / self.t.powi(n as i32);
            }
        }
        v
    }
}

/// Estimate of the n-th derivative of `p` at time `now` with the given taps, and the truth at
/// the delayed instant, together with a scale for relative errors.
fn estimate(taps: &Taps, p: &Poly, now: f64) -> (f64, f64, f64) {
    let ts = taps.ts();
    let window: Vec<f64> = (0..taps.len())
        .map(|i| p.deriv(now - i as f64 * ts, 0))
        .collect();
    let est = taps.apply(&window);
    let truth = p.deriv(now - taps.delay(), taps.order());
    let scale = p.c.iter().map(|c| c.abs()).sum::<f64>() / p.t.powi(taps.order() as i32);
    (est, truth, scale)
}

fn grid() -> Vec<KernelSpec> {
    let mut v = Vec::new();
    for &(k, m) in &[(2.0, 2.0), (3.0, 2.0), (2.5, 4.0), (4.0, 4.0)] {
        for n in 0..=2 {
            for th in [Theta::MinimalDelay, Theta::DelayFree, Theta::Given(0.3)] {
                if n == 0 && th != Theta::MinimalDelay {
                    continue;
                }
                v.push(spec(k, m, n, th, 0.05));
            }
        }
    }
    v
}

#[test]
fn moment_corrected_taps_are_exact_up_to_the_claimed_degree_and_not_above() {
    let ts = 0.001;
    for ks in grid() {
        for rule in RULES {
            for n in 0..=2 {
                let kernel = Kernel::new(ks, n, ts).unwrap();
                let taps = Taps::new(&kernel, n, ts, rule, Correction::Moments).unwrap();
                let g = taps.degree_of_exactness();
                for d in 0..=g {
                    let p = Poly {
                        c: (0..=d).map(|i| 1.0 + 0.37 * i as f64).collect(),
                        s0: 0.011,
                        t: kernel.window(),
                    };
                    let (est, truth, scale) = estimate(&taps, &p, 0.2);
                    assert!(
                        (est - truth).abs() <= 1e-9 * scale,
                        "{ks:?} {rule:?} n={n} degree {d}: {est} vs {truth}"
                    );
                }
                let mut c = vec![0.0; g + 2];
                c[g + 1] = 1.0;
                let p = Poly {
                    c,
                    s0: 0.2 - taps.delay(),
                    t: kernel.window(),
                };
                let (est, truth, scale) = estimate(&taps, &p, 0.2);
                assert!(
                    (est - truth).abs() > 1e-6 * scale,
                    "{ks:?} {rule:?} n={n}: unexpectedly exact at degree {}",
                    g + 1
                );
            }
        }
    }
}

#[test]
fn continuous_kernel_integrates_to_one_and_has_the_right_moments() {
    // Fine Gauss–Legendre-free check: composite Simpson with 20000 intervals on a smooth kernel.
    for ks in grid() {
        let k = Kernel::new(ks, 2, 1e-4).unwrap();
        assert!((k.integral(k.window()) - 1.0).abs() < 1e-12, "{ks:?}");
        let t = k.window();
        let m = 20000;
        let h = t / m as f64;
        let simpson = |f: &dyn Fn(f64) -> f64| {
            (0..=m)
                .map(|i| {
                    let w = if i == 0 || i == m {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    w * f(i as f64 * h)
                })
                .sum::<f64>()
                * h
                / 3.0
        };
        // ∫ g^(n)(a) (-a)^n/n! da = 1 and the mean age of g is the delay for N = 0.
        let i1 = simpson(&|a| k.eval(a, 1) * -a);
        let i2 = simpson(&|a| k.eval(a, 2) * a * a / 2.0);
        assert!((i1 - 1.0).abs() < 1e-7, "{ks:?}: {i1}");
        assert!((i2 - 1.0).abs() < 1e-6, "{ks:?}: {i2}");
        if ks.n_trunc == 0 {
            let mean_age = simpson(&|a| k.eval(a, 0) * a);
            assert!((mean_age - k.delay()).abs() < 1e-9, "{ks:?}");
        }
        // Integral is the antiderivative of eval(·, 0).
        let a = 0.37 * t;
        let num = (k.integral(a + 1e-6) - k.integral(a - 1e-6)) / 2e-6;
        assert!((num - k.eval(a, 0)).abs() < 1e-5 * k.eval(a, 0).abs().max(1.0));
    }
}

#[test]
fn paper_kernels_are_the_closed_forms_of_the_paper() {
    let t = 0.08;
    let k1 = Kernel::new(KernelSpec::paper(1, t), 1, 0.001).unwrap();
    let k2 = Kernel::new(KernelSpec::paper(2, t), 2, 0.001).unwrap();
    for i in 0..=16 {
        let a = t * i as f64 / 16.0;
        // age a = T - τ in the paper's variable
        let tau = t - a;
        let slope = 6.0 / t.powi(3) * (2.0 * tau - t);
        let second = 60.0 / t.powi(5) * (6.0 * tau * tau - 6.0 * t * tau + t * t);
        assert!((k1.eval(a, 1) - slope).abs() < 1e-9 * slope.abs().max(1.0 / t.powi(2)));
        assert!((k2.eval(a, 2) - second).abs() < 1e-9 * second.abs().max(1.0 / t.powi(3)));
        let w1 = 6.0 * tau * (t - tau) / t.powi(3);
        let w2 = 30.0 * tau * tau * (t - tau).powi(2) / t.powi(5);
        assert!((k1.eval(a, 0) - w1).abs() < 1e-9 * (1.0 / t));
        assert!((k2.eval(a, 0) - w2).abs() < 1e-9 * (1.0 / t));
    }
    assert_eq!(
        KernelSpec::by_name("paper1", t),
        Some(KernelSpec::paper(1, t))
    );
    assert_eq!(
        KernelSpec::by_name("paper2", t),
        Some(KernelSpec::paper(2, t))
    );
    assert!(KernelSpec::by_name("nope", t).is_none());
    assert!((k1.delay() - t / 2.0).abs() < 1e-15);
}

#[test]
fn tap_sums_match_the_theory_for_every_rule_and_correction() {
    let ts = 0.001;
    let k = Kernel::new(spec(2.0, 3.0, 1, Theta::MinimalDelay, 0.1), 2, ts).unwrap();
    for rule in RULES {
        for corr in [Correction::DcGain, Correction::Moments] {
            for n in 0..=2 {
                let taps = Taps::new(&k, n, ts, rule, corr).unwrap();
                let m: f64 = taps
                    .taps()
                    .iter()
                    .enumerate()
                    .map(|(i, w)| w * (-(i as f64) * ts).powi(n as i32))
                    .sum::<f64>()
                    / (1..=n).product::<usize>() as f64;
                assert!((m - 1.0).abs() < 1e-10, "{rule:?} {corr:?} n={n}: {m}");
                for lower in (0..n).filter(|_| corr == Correction::Moments) {
                    let ml: f64 = taps
                        .taps()
                        .iter()
                        .enumerate()
                        .map(|(i, w)| w * (i as f64 * ts).powi(lower as i32))
                        .sum();
                    assert!(
                        ml.abs() < 1e-6 * taps.noise_gain(),
                        "{rule:?} {corr:?} n={n} moment {lower}: {ml}"
                    );
                }
            }
            // Raw taps are within the discretisation error of the corrected ones.
            let raw = Taps::new(&k, 1, ts, rule, Correction::None).unwrap();
            let cor = Taps::new(&k, 1, ts, rule, corr).unwrap();
            let diff = raw
                .taps()
                .iter()
                .zip(cor.taps())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let big = cor.taps().iter().fold(0.0f64, |m, w| m.max(w.abs()));
            assert!(diff < 0.05 * big, "{rule:?} {corr:?}");
        }
    }
}

#[test]
fn reported_figures_match_theory() {
    let (ts, t) = (0.001, 0.1);
    let k = Kernel::new(KernelSpec::paper(1, t), 1, ts).unwrap();
    let taps = Taps::new(&k, 1, ts, Rule::MidPoint, Correction::DcGain).unwrap();
    let expected = (12.0 * ts / t.powi(3)).sqrt();
    assert!(
        (taps.noise_gain() - expected).abs() < 1e-3 * expected,
        "{} {}",
        taps.noise_gain(),
        expected
    );
    assert!((taps.delay() - (t / 2.0 - ts / 2.0)).abs() < 1e-15);
    assert_eq!(taps.degree_of_exactness(), 2);
    assert_eq!(taps.len(), 100);
    // Delay-free N = 1 kernel: exactness n + N, delay zero.
    let df = Kernel::new(spec(2.0, 2.0, 1, Theta::DelayFree, t), 1, ts).unwrap();
    assert_eq!(df.delay(), 0.0);
    assert_eq!(df.degree_of_exactness(1), 2);
    // Cutoff round trip: a window derived from a cutoff reproduces it within one sample.
    let wc = k.cutoff();
    let from_wc = Kernel::new(
        KernelSpec {
            window: Window::Cutoff(wc * (1.0 + 1e-9)),
            ..KernelSpec::paper(1, t)
        },
        1,
        ts,
    )
    .unwrap();
    assert!(
        (from_wc.window() - t).abs() <= ts + 1e-12,
        "{}",
        from_wc.window()
    );
}

#[test]
fn invalid_settings_are_refused_with_the_setting_named() {
    let ok = KernelSpec::paper(1, 0.1);
    let err = |r: Result<Kernel, EstimatorError>| r.unwrap_err();
    assert_eq!(err(Kernel::new(ok, 1, 0.0)).setting, "Ts");
    assert_eq!(err(Kernel::new(ok, 1, -1.0)).setting, "Ts");
    assert_eq!(err(Kernel::new(ok, 1, f64::NAN)).setting, "Ts");
    assert_eq!(err(Kernel::new(ok, 1, 1.0)).setting, "window");
    let e = err(Kernel::new(KernelSpec { kappa: 0.5, ..ok }, 2, 0.001));
    assert_eq!(e.setting, "kappa");
    assert!(
        e.to_string().contains("0.5") && e.to_string().contains("> 1"),
        "{e}"
    );
    assert_eq!(
        err(Kernel::new(KernelSpec { mu: -2.0, ..ok }, 0, 0.001)).setting,
        "mu"
    );
    assert_eq!(
        err(Kernel::new(
            KernelSpec {
                kappa: f64::INFINITY,
                ..ok
            },
            0,
            0.001
        ))
        .setting,
        "kappa"
    );
    assert_eq!(
        err(Kernel::new(KernelSpec { n_trunc: 9, ..ok }, 1, 0.001)).setting,
        "N"
    );
    assert_eq!(
        err(Kernel::new(
            KernelSpec {
                theta: Theta::Given(1.5),
                ..ok
            },
            1,
            0.001
        ))
        .setting,
        "theta"
    );
    assert_eq!(err(Kernel::new(ok, 6, 0.001)).setting, "order");
    assert_eq!(
        err(Kernel::new(
            KernelSpec {
                window: Window::Cutoff(-1.0),
                ..ok
            },
            1,
            0.001
        ))
        .setting,
        "cutoff"
    );
    assert_eq!(
        err(Kernel::new(
            KernelSpec {
                window: Window::Cutoff(1e9),
                ..ok
            },
            1,
            0.001
        ))
        .setting,
        "cutoff"
    );
    // A window too short for the taps the moment correction needs (degree 2 needs 3 taps).
    let k = Kernel::new(KernelSpec::paper(1, 0.002), 1, 0.001).unwrap();
    let e = Taps::new(&k, 1, 0.001, Rule::MidPoint, Correction::Moments).unwrap_err();
    assert_eq!(e.setting, "window");
    assert!(
        e.to_string().contains("3 taps") && e.to_string().contains("at least 0.003 s"),
        "{e}"
    );
    assert!(Taps::new(
        &Kernel::new(KernelSpec::paper(1, 0.003), 1, 0.001).unwrap(),
        1,
        0.001,
        Rule::MidPoint,
        Correction::Moments
    )
    .is_ok());
    // Trapezoidal rule on a kernel that is infinite at the window ends.
    let k = Kernel::new(
        KernelSpec {
            kappa: 0.5,
            mu: 0.5,
            ..ok
        },
        1,
        0.001,
    )
    .unwrap();
    assert!(Taps::new(&k, 1, 0.001, Rule::Trapezoidal, Correction::DcGain).is_err());
    assert!(Taps::new(&k, 1, 0.001, Rule::MidPoint, Correction::DcGain).is_ok());
}

fn noise(seed: &mut u64) -> f64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    (*seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
}

#[test]
fn sliding_moments_agree_with_the_direct_fir_over_many_restarts() {
    for (n, len_s, rule) in [
        (1, 0.1, Rule::MidPoint),
        (2, 0.5, Rule::Analytic),
        (2, 1.0, Rule::Trapezoidal),
        (1, 0.05, Rule::MidPoint),
    ] {
        let ts = 0.001;
        let mut direct_spec = EstimatorSpec::paper(n, len_s);
        direct_spec.rule = rule;
        direct_spec.evaluation = Evaluation::Direct;
        let moment_spec = EstimatorSpec {
            evaluation: Evaluation::SlidingMoments,
            ..direct_spec
        };
        let mut d = Estimator::new(&direct_spec, ts).unwrap();
        let mut m = Estimator::new(&moment_spec, ts).unwrap();
        assert!(m.uses_sliding_moments() && !d.uses_sliding_moments());
        let mut seed = 0x9e3779b97f4a7c15;
        let steps = 12 * d.len() + 17;
        let mut worst = [0.0f64; 3];
        for k in 0..steps {
            let y = (k as f64 * ts * 3.0).sin() * 2.0 + 5.0 + 0.01 * noise(&mut seed);
            let a = d.push(y).unwrap().to_vec();
            let b = m.push(y).unwrap();
            for o in 0..=n {
                worst[o] = worst[o].max((a[o] - b[o]).abs() / d.taps(o).noise_gain());
            }
        }
        for (o, w) in worst.iter().enumerate().take(n + 1) {
            assert!(*w < 1e-9, "n={n} {rule:?} order {o}: {w}");
        }
    }
    // Simpson taps alternate: not polynomial, so sliding moments are refused and Auto is direct.
    let mut s = EstimatorSpec::paper(1, 0.5);
    s.rule = Rule::Simpson;
    assert!(!Estimator::new(&s, 0.001).unwrap().uses_sliding_moments());
    s.evaluation = Evaluation::SlidingMoments;
    assert_eq!(Estimator::new(&s, 0.001).unwrap_err().setting, "evaluation");
    // Polynomial taps but a window too short for a reliable fit: the window is named.
    let short = EstimatorSpec {
        evaluation: Evaluation::SlidingMoments,
        ..EstimatorSpec::paper(1, 0.005)
    };
    let e = Estimator::new(&short, 0.001).unwrap_err();
    assert_eq!(e.setting, "window");
    assert!(e.to_string().contains("taps for sliding moments"), "{e}");
}

#[test]
fn a_large_constant_level_costs_the_sliding_moments_no_accuracy() {
    let spec = EstimatorSpec {
        kernel: KernelSpec {
            kappa: 2.0,
            mu: 2.0,
            n_trunc: 1,
            theta: Theta::DelayFree,
            window: Window::Length(1.0),
        },
        max_order: 2,
        rule: Rule::MidPoint,
        correction: Correction::Moments,
        evaluation: Evaluation::SlidingMoments,
    };
    let mut d = Estimator::new(
        &EstimatorSpec {
            evaluation: Evaluation::Direct,
            ..spec
        },
        0.001,
    )
    .unwrap();
    let mut m = Estimator::new(&spec, 0.001).unwrap();
    let mut worst = 0.0f64;
    for k in 0..5000 {
        let t = k as f64 * 0.001;
        let y = 1e6 + (3.0 * t).sin();
        let (a, b) = (d.push(y).unwrap()[2], m.push(y).unwrap()[2]);
        if k > 1000 {
            worst = worst.max((a - b).abs());
        }
    }
    assert!(
        worst < 1e-6,
        "engines differ by {worst} on y'' with an offset of 1e6"
    );
}

#[test]
fn start_up_behaves_as_a_constant_past_and_bad_samples_change_nothing() {
    let mut e = Estimator::new(&EstimatorSpec::paper(2, 0.05), 0.001).unwrap();
    assert_eq!(e.estimates(), &[0.0, 0.0, 0.0]);
    let first = e.push(3.0).unwrap().to_vec();
    assert!(
        (first[0] - 3.0).abs() < 1e-12 && first[1].abs() < 1e-9 && first[2].abs() < 1e-6,
        "{first:?}"
    );
    assert!(!e.is_warm());
    for k in 1..e.len() {
        e.push(3.0 + 0.5 * k as f64 * 0.001).unwrap();
    }
    assert!(e.is_warm());
    let before = e.estimates().to_vec();
    assert!(e.push(f64::NAN).is_err());
    assert!(e.push(f64::INFINITY).is_err());
    assert_eq!(e.estimates(), &before[..]);
    // After a full window of a ramp the slope is exact.
    assert!((e.estimates()[1] - 0.5).abs() < 1e-9, "{:?}", e.estimates());
    let saved = e.state().clone();
    let mut f = e.clone();
    f.reset();
    assert!(!f.is_warm());
    f.set_state(&saved).unwrap();
    assert_eq!(f.push(7.0).unwrap(), e.push(7.0).unwrap());
    // A state of another window length is refused and changes nothing.
    let other = Estimator::new(&EstimatorSpec::paper(2, 0.1), 0.001).unwrap();
    assert_ne!(other.len(), f.len());
    let kept = f.state().clone();
    assert!(f.set_state(other.state()).is_err());
    assert_eq!(f.state(), &kept);
}

/// A state that no design made (the default, empty one) reads as an empty window, not a panic.
#[test]
fn an_empty_state_has_an_empty_window() {
    let s = modelfree_core::estimator::State::default();
    assert!(s.window().is_empty());
    assert!(s.estimates().is_empty());
}
