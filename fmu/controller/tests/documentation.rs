//! documentation/index.html of the controller FMU: its variables in groups a reader looks for
//! (the loop's inputs, outputs and parameters; the tuning experiment's settings and outputs),
//! every variable once. Its layout in a browser is tested in tests/controller.

use modelfree_core::controller::ControllerConfig;
use modelfree_fmu::{describe, documentation_html};

fn page(name: &str) -> (String, ControllerConfig) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/");
    let text = std::fs::read_to_string(format!("{path}{name}.toml")).unwrap();
    let cfg = ControllerConfig::from_toml(&text).unwrap();
    (documentation_html(&cfg, &text), cfg)
}

/// The group each variable is listed in (the last `<h2>` before its row), by name.
fn groups(html: &str) -> Vec<(String, String)> {
    let mut heading = String::new();
    let mut out = Vec::new();
    for line in html.lines() {
        if let Some(rest) = line.strip_prefix("<h2 id=\"") {
            let title = &rest[rest.find('>').unwrap() + 1..];
            heading = title.split(" <span").next().unwrap().to_string();
        }
        if let Some(rest) = line.strip_prefix("<tr><td><code>") {
            out.push((
                rest[..rest.find("</code>").unwrap()].to_string(),
                heading.clone(),
            ));
        }
    }
    out
}

#[test]
fn variables_are_grouped_for_reading_each_once() {
    for name in ["linear2x2", "three_tanks"] {
        let (html, cfg) = page(name);
        let listed = groups(&html);
        let table = describe(&cfg).model.vars;
        let names: Vec<String> = table
            .table()
            .iter()
            .map(|v| v.name.replace('<', "&lt;"))
            .collect();
        let mut seen: Vec<String> = listed.iter().map(|(n, _)| n.clone()).collect();
        seen.sort();
        let mut all = names.clone();
        all.sort();
        assert_eq!(seen, all, "{name}: every variable once");
        let group_of = |v: &str| listed.iter().find(|(n, _)| n == v).unwrap().1.as_str();
        assert_eq!(group_of("y[1]"), "Inputs", "{name}");
        assert_eq!(group_of("u[1]"), "Outputs", "{name}");
        assert_eq!(group_of("Kp[1]"), "Tunable parameters", "{name}");
        assert_eq!(group_of("mode"), "Tunable parameters", "{name}");
        assert_eq!(group_of("window[1]"), "Fixed parameters", "{name}");
        assert_eq!(group_of("r_max[1]"), "Calculated parameters", "{name}");
        assert_eq!(group_of("tune_amplitude[1]"), "Tuning experiment: settings");
        assert_eq!(group_of("tune_apply"), "Tuning experiment: settings");
        assert_eq!(group_of("tune_status"), "Tuning experiment: outputs");
        assert_eq!(group_of("tune_Kp[1]"), "Tuning experiment: outputs");
        assert!(
            listed
                .iter()
                .all(|(n, g)| n.starts_with("tune_") == g.starts_with("Tuning experiment")),
            "{name}: {listed:?}"
        );
        // The overview first, the settings report and the configuration after the tables.
        let at = |s: &str| html.find(s).unwrap_or_else(|| panic!("{name}: {s}"));
        assert!(at(">What this FMU does</h2>") < at(">Inputs <span"));
        assert!(at(">Tuning experiment: outputs <span") < at(">Settings</h2>"));
        assert!(at(">Settings</h2>") < at(">Configuration (resources/config.toml)</h2>"));
    }
}
