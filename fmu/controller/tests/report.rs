//! The settings report printed by `modelfree check` (and copied into documentation/index.html).

use modelfree_core::controller::ControllerConfig;
use modelfree_fmu::settings_report;

fn example(name: &str) -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/");
    std::fs::read_to_string(format!("{path}{name}.toml")).unwrap()
}

#[test]
fn channels_are_named_by_number_and_by_name_when_they_have_one() {
    let text = example("linear2x2");
    let named = settings_report(&ControllerConfig::from_toml(&text).unwrap());
    assert!(named.contains("\nchannel 1 (y1): n = 1"), "{named}");
    let unnamed_text = text.replace("name = \"y1\"", "");
    let unnamed = settings_report(&ControllerConfig::from_toml(&unnamed_text).unwrap());
    assert!(unnamed.contains("\nchannel 1: n = 1"), "{unnamed}");
    assert!(!unnamed.contains("\"\""), "{unnamed}");
}

#[test]
fn numbers_are_printed_at_their_significant_digits() {
    let r = settings_report(&ControllerConfig::from_toml(&example("linear2x2")).unwrap());
    // The paper's kernel evaluates at the window's end (theta = 0) with a 4.5-sample delay.
    assert!(r.contains("theta = 0,"), "{r}");
    assert!(r.contains("delay 0.045 s"), "{r}");
    assert!(r.contains("noise gain 11.01,"), "{r}");
    assert!(r.contains("r_max = 0.472 "), "{r}");
    assert!(!r.contains("0.000000"), "{r}");
    assert!(r.ends_with('\n'));
}

#[test]
fn the_shipped_examples_give_no_margin_warning() {
    for name in ["linear2x2", "three_tanks"] {
        let r = settings_report(&ControllerConfig::from_toml(&example(name)).unwrap());
        assert!(!r.contains("WARNING"), "{name}: {r}");
    }
    // The same tanks file held to the default x2 rule warns, so the check above can fail.
    let strict = example("three_tanks").replace("margin_warning = 1.4", "");
    let r = settings_report(&ControllerConfig::from_toml(&strict).unwrap());
    assert!(r.contains("WARNING: channel 1"), "{r}");
}
