//! Bounded design: the tap limit of a configuration (named key, taps, limit), the O(1) check
//! that validation runs instead of building estimators, and the linear-cost stability margin.

use modelfree_core::controller::config::MAX_TAPS;
use modelfree_core::controller::{Controller, ControllerConfig};
use modelfree_core::estimator::{
    Correction, Estimator, EstimatorSpec, KernelSpec, Rule, Theta, Window,
};

/// A configuration of `windows.len()` channels of order 2 with these windows (s).
fn config(sample_period: f64, windows: &[f64], rule: &str) -> String {
    let m = windows.len();
    let alpha: Vec<String> = (0..m)
        .map(|j| {
            let row: Vec<&str> = (0..m)
                .map(|i| if i == j { "10.0" } else { "0.0" })
                .collect();
            format!("[{}]", row.join(", "))
        })
        .collect();
    let mut t = format!(
        "name = \"t\"\nsample_period = {sample_period}\nalpha = [{}]\n",
        alpha.join(", ")
    );
    for w in windows {
        t.push_str(&format!(
            "[[channel]]\norder = 2\nKp = 1.0\n[channel.estimator]\nwindow = {w}\nrule = \"{rule}\"\n"
        ));
    }
    for _ in windows {
        t.push_str("[[input]]\n");
    }
    t
}

#[test]
fn a_window_of_too_many_taps_is_refused_naming_key_taps_and_limit() {
    // The typo: sample_period = 1e-7 with a 0.1 s window makes 1,000,000 taps.
    let e = ControllerConfig::from_toml(&config(1e-7, &[0.1], "mid_point")).unwrap_err();
    assert_eq!(e.key, "channel[1].estimator.window");
    assert!(e.allowed.contains("makes 1000000 taps"), "{e}");
    assert!(
        e.allowed.contains(&format!("at most {MAX_TAPS} taps")),
        "{e}"
    );
    assert!(e.allowed.contains("sample_period"), "{e}");
    // Far beyond the estimators' own limit of 1e6 taps, the same error.
    let e = ControllerConfig::from_toml(&config(1e-12, &[0.1], "mid_point")).unwrap_err();
    assert_eq!(e.key, "channel[1].estimator.window");
    assert!(e.allowed.contains("makes 100000000000 taps"), "{e}");
    // Trapezoidal windows have one tap more than intervals.
    let ts = 1e-4;
    let at_limit = MAX_TAPS as f64 * ts;
    assert!(ControllerConfig::from_toml(&config(ts, &[at_limit], "mid_point")).is_ok());
    let e = ControllerConfig::from_toml(&config(ts, &[at_limit], "trapezoidal")).unwrap_err();
    assert!(
        e.allowed.contains(&format!("makes {} taps", MAX_TAPS + 1)),
        "{e}"
    );
}

#[test]
fn the_limit_holds_for_the_taps_of_all_channels_together() {
    let ts = 1e-4;
    let half = (MAX_TAPS / 2) as f64 * ts;
    let cfg = ControllerConfig::from_toml(&config(ts, &[half, half], "mid_point")).unwrap();
    assert_eq!(Controller::new(&cfg).unwrap().max_gain_ratios().len(), 2);
    let e = ControllerConfig::from_toml(&config(ts, &[half, half, 10.0 * ts], "mid_point"))
        .unwrap_err();
    assert_eq!(e.key, "channel[3].estimator.window");
    assert!(
        e.allowed.contains("makes 10 taps")
            && e.allowed
                .contains(&format!("{} with the channels before it", MAX_TAPS + 10)),
        "{e}"
    );
    // The controller (which validates again) refuses the same.
    let mut cfg = cfg;
    cfg.channel.push(cfg.channel[0].clone());
    cfg.input.push(cfg.input[0].clone());
    cfg.alpha = vec![
        vec![10.0, 0.0, 0.0],
        vec![0.0, 10.0, 0.0],
        vec![0.0, 0.0, 10.0],
    ];
    assert_eq!(
        Controller::new(&cfg).err().map(|e| e.key),
        Some("channel[3].estimator.window".to_string())
    );
}

/// The O(1) check agrees with building the estimator: the same taps, the same refusals.
#[test]
fn spec_check_agrees_with_building() {
    let mut compared = (0, 0);
    for rule in [
        Rule::MidPoint,
        Rule::Trapezoidal,
        Rule::Simpson,
        Rule::Analytic,
    ] {
        for correction in [Correction::None, Correction::DcGain, Correction::Moments] {
            for (kappa, mu, n_trunc) in [(1.0, 1.0, 0), (2.0, 2.0, 1), (0.5, 3.0, 2), (2.5, 1.5, 8)]
            {
                for taps in [1usize, 2, 3, 5, 9, 12, 40] {
                    for order in 0..=2 {
                        let spec = EstimatorSpec {
                            kernel: KernelSpec {
                                kappa,
                                mu,
                                n_trunc,
                                theta: Theta::MinimalDelay,
                                window: Window::Length(taps as f64 * 0.01),
                            },
                            max_order: order,
                            rule,
                            correction,
                            evaluation: Default::default(),
                        };
                        match (spec.check(0.01), Estimator::new(&spec, 0.01)) {
                            (Ok(n), Ok(e)) => {
                                assert_eq!(n, e.len(), "{spec:?}");
                                compared.0 += 1;
                            }
                            (Err(a), Err(b)) => {
                                assert_eq!(a, b, "{spec:?}");
                                compared.1 += 1;
                            }
                            (a, b) => {
                                panic!("{spec:?}: check {a:?}, build {:?}", b.map(|e| e.len()))
                            }
                        }
                    }
                }
            }
        }
    }
    assert!(compared.0 > 200 && compared.1 > 100, "{compared:?}");
}

#[test]
fn shipped_examples_keep_their_margins() {
    // r_max of the shipped examples before the FFT sweep (printed by `modelfree check` to four
    // decimals; here to 1e-12 relative).
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    for (name, expected) in [
        (
            "linear2x2",
            [0.472_006_940_877_577_55, 0.559_563_687_265_942_7],
        ),
        (
            "three_tanks",
            [0.472_006_940_877_577_55, 0.472_006_940_877_577_55],
        ),
    ] {
        let text = std::fs::read_to_string(root.join(format!("examples/{name}.toml"))).unwrap();
        let cfg = ControllerConfig::from_toml(&text).unwrap();
        let r = modelfree_core::controller::stability::report(&cfg);
        for (got, want) in r.iter().map(|c| c.r_max).zip(expected) {
            assert!(
                (got - want).abs() <= 1e-12 * want,
                "{name}: r_max {got} vs {want}"
            );
        }
    }
}

/// Found by the config_check fuzz target (tools/fuzz/regressions/config_check/): a line that is
/// neither `key = value` nor a header, before any table, was refused with an empty key.
#[test]
fn a_syntax_error_before_any_table_names_what_was_written() {
    let e =
        ControllerConfig::from_toml("name = \"siso\"\nsample_periol]]\norder = 2\n").unwrap_err();
    assert_eq!(e.key, "sample_periol]]", "{e}");
    assert!(e.allowed.contains("line 2"), "{e}");
    for text in ["x\n", "[[channel]]\n]\n", "a = 1\n\u{0}\n", " \n=\n"] {
        let e = ControllerConfig::from_toml(text).unwrap_err();
        assert!(!e.key.is_empty(), "{text:?}: {e}");
    }
}

/// Found by the config_check fuzz target (tools/fuzz/regressions/config_check/): an empty quoted
/// key (`""`) whose array is left open was refused with an empty key.
#[test]
fn an_empty_quoted_key_is_named_as_written() {
    let e = ControllerConfig::from_toml("\"\" = [1,\nname = \"x\"\n").unwrap_err();
    assert_eq!(e.key, "\"\"", "{e}");
    let e = ControllerConfig::from_toml("\"\" = 1\nname = \"x\"\n").unwrap_err();
    assert!(!e.key.is_empty(), "{e}");
    for text in ["= [1,\nname = \"x\"\n", "\"\"=[\n", "x = 1\n\"\" = [2,\n"] {
        let e = ControllerConfig::from_toml(text).unwrap_err();
        assert!(!e.key.is_empty(), "{text:?}: {e}");
    }
}
