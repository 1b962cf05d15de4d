//! The names the master connects by are the ones the controller's variable table declares:
//! each is written once, in its table, and the master's default rule (`FED_BY_PLANT`,
//! `FEEDS_PLANT`, `SAMPLE_PERIOD`) is checked against it here (and against the plants' table in
//! `plant_names.rs`: one test binary cannot link both FMU libraries, which export the same C
//! symbols).

use model_description::{parse_element, Named};
use modelfree_core::controller::ControllerConfig;
use modelfree_fmu::variables::{controller_model, Binding};
use modelfree_simulate::master::{FED_BY_PLANT, FEEDS_PLANT, SAMPLE_PERIOD};

fn linear_controller() -> ControllerConfig {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/linear2x2.toml"),
    )
    .unwrap();
    let mut cfg = ControllerConfig::from_toml(&text).unwrap();
    cfg.u_applied = true;
    cfg
}

#[test]
fn the_default_rule_names_what_both_tables_declare() {
    assert_eq!(
        FED_BY_PLANT,
        [Binding::Y(0).base(), Binding::UApplied(0).base()]
    );
    assert_eq!(FEEDS_PLANT, [Binding::U(0).base()]);
    assert_eq!(SAMPLE_PERIOD, Binding::SamplePeriod.name());
    assert_eq!(Binding::UApplied(1).name(), "u_applied[2]");
}

#[test]
fn every_declared_name_is_its_bindings_and_parses_back() {
    let model = controller_model(&linear_controller());
    let table = model.vars.table();
    assert!(table.variables().len() > 50);
    for (vr, b) in model.vars.bindings().iter().enumerate() {
        let var = table
            .by_name(&b.name())
            .expect("declared by its binding's name");
        assert_eq!(var.value_reference, vr as u32, "{}", var.name);
        let (base, ix) = parse_element(&var.name);
        let (want_base, want_ix) = b.parts();
        assert_eq!(base, want_base, "{}", var.name);
        assert_eq!(ix, want_ix.iter().map(|k| k + 1).collect::<Vec<_>>());
    }
}
