use super::*;
use model_description::{Causality, Variability, Variable};
use modelfree_fmi3_sys::{
    FMI3_COMMON_FUNCTIONS, FMI3_CO_SIMULATION_FUNCTIONS, FMI3_MODEL_EXCHANGE_FUNCTIONS,
    FMI3_SCHEDULED_EXECUTION_FUNCTIONS,
};

#[test]
fn every_function_of_the_headers_has_exactly_one_row() {
    let header: Vec<&str> = [
        FMI3_COMMON_FUNCTIONS,
        FMI3_MODEL_EXCHANGE_FUNCTIONS,
        FMI3_CO_SIMULATION_FUNCTIONS,
        FMI3_SCHEDULED_EXECUTION_FUNCTIONS,
    ]
    .concat();
    for f in &header {
        let rows = FMI3_CALLS.iter().filter(|(n, _)| n == f).count();
        assert_eq!(rows, 1, "{f}");
    }
    assert_eq!(
        FMI3_CALLS.len(),
        header.len(),
        "no row for a function the headers lack"
    );
}

/// The states of the FMI 3.0 co-simulation state machine (without event mode, clocks or
/// structural parameters) in which the standard requires each function to be accepted: what
/// the derived rows must contain at least.
const REQUIRED: &[(&str, &[&str])] = &[
    (
        "fmi3SetDebugLogging",
        &[
            "Instantiated",
            "InitializationMode",
            "StepMode",
            "Terminated",
        ],
    ),
    ("fmi3EnterInitializationMode", &["Instantiated"]),
    ("fmi3ExitInitializationMode", &["InitializationMode"]),
    ("fmi3DoStep", &["StepMode"]),
    ("fmi3Terminate", &["StepMode", "StepDiscarded"]),
    (
        "fmi3Reset",
        &[
            "Instantiated",
            "InitializationMode",
            "StepMode",
            "StepDiscarded",
            "Terminated",
            "Error",
        ],
    ),
    (
        "fmi3GetFloat64",
        &["InitializationMode", "StepMode", "Terminated"],
    ),
    (
        "fmi3GetInt32",
        &["InitializationMode", "StepMode", "Terminated"],
    ),
    (
        "fmi3GetBoolean",
        &["InitializationMode", "StepMode", "Terminated"],
    ),
    (
        "fmi3SetFloat64",
        &["Instantiated", "InitializationMode", "StepMode"],
    ),
    (
        "fmi3SetInt32",
        &["Instantiated", "InitializationMode", "StepMode"],
    ),
    (
        "fmi3GetFMUState",
        &[
            "Instantiated",
            "InitializationMode",
            "StepMode",
            "Terminated",
        ],
    ),
    (
        "fmi3SetFMUState",
        &[
            "Instantiated",
            "InitializationMode",
            "StepMode",
            "Terminated",
        ],
    ),
    (
        "fmi3FreeInstance",
        &[
            "Instantiated",
            "InitializationMode",
            "StepMode",
            "Terminated",
            "Error",
            "Fatal",
        ],
    ),
];

#[test]
fn the_shared_table_accepts_what_the_fmi3_state_machine_requires() {
    for (f, states) in REQUIRED {
        let allowed = allowed_states(f);
        for s in *states {
            assert!(
                allowed.contains(s),
                "{f} must be allowed in {s}; the table gives {allowed:?}"
            );
        }
    }
}

#[test]
fn and_refuses_what_it_forbids() {
    // The standard's state machine, in the states this layer has.
    for (f, forbidden) in [
        (
            "fmi3DoStep",
            &[
                "Instantiated",
                "InitializationMode",
                "StepDiscarded",
                "Terminated",
                "Error",
                "Fatal",
            ][..],
        ),
        (
            "fmi3EnterInitializationMode",
            &["InitializationMode", "StepMode", "Terminated"][..],
        ),
        (
            "fmi3ExitInitializationMode",
            &["Instantiated", "StepMode", "Terminated"][..],
        ),
        (
            "fmi3Terminate",
            &["Instantiated", "InitializationMode", "Terminated"][..],
        ),
        ("fmi3GetFloat64", &["Instantiated", "Fatal"][..]),
        ("fmi3SetFloat64", &["Terminated", "Fatal"][..]),
    ] {
        let allowed = allowed_states(f);
        for s in forbidden {
            assert!(
                !allowed.contains(s),
                "{f} must be refused in {s}; the table gives {allowed:?}"
            );
        }
    }
    // In Fatal only fmi3FreeInstance.
    for (f, c) in FMI3_CALLS {
        if *f != "fmi3FreeInstance" && matches!(c, Fmi3Call::Via(_)) {
            assert!(!allowed_states(f).contains(&"Fatal"), "{f}");
        }
    }
    for f in [
        "fmi3EnterEventMode",
        "fmi3EnterStepMode",
        "fmi3EnterConfigurationMode",
        "fmi3GetClock",
        "fmi3SetTime",
    ] {
        assert!(matches!(call(f), Some(Fmi3Call::Refused(_))), "{f}");
        assert!(allowed_states(f).is_empty(), "{f}");
    }
    assert_eq!(call("fmi2DoStep"), None);
}

fn table() -> VariableTable {
    let mut t = VariableTable::new();
    t.add(Variable::real_input("y[1]", 10, 0.0)).unwrap();
    t.add(Variable::real_input("y[2]", 11, 0.0)).unwrap();
    t.add(Variable::real_output("u[1]", 12)).unwrap();
    t.add(Variable::real_output("u[2]", 13)).unwrap();
    t.add(Variable::real_output("ddy[2]", 14)).unwrap();
    t.add(Variable::new(
        "bad_samples",
        3,
        ScalarType::Integer,
        Causality::Output,
        Variability::Discrete,
    ))
    .unwrap();
    t
}

#[test]
fn value_references_expand_to_the_elements_in_order() {
    let m = ValueMap::of(&table());
    assert_eq!(
        m.get(0).unwrap().elements,
        vec![ValueMap::TIME],
        "time: one Real, read from the instance"
    );
    assert_eq!(m.get(1).unwrap().elements, vec![10, 11]);
    assert_eq!(m.total_elements(), 7);
    let mut out = Vec::new();
    m.expand(ScalarType::Real, &[2, 1, 3], 5, &mut out).unwrap();
    assert_eq!(out, vec![12, 13, 10, 11, 14]);
    out.clear();
    m.expand(ScalarType::Integer, &[4], 1, &mut out).unwrap();
    assert_eq!(out, vec![3]);
}

#[test]
fn a_bad_call_is_refused_by_name_and_changes_nothing() {
    let m = ValueMap::of(&table());
    let mut out = vec![99];
    let e = m
        .expand(ScalarType::Real, &[1, 2], 3, &mut out)
        .unwrap_err();
    assert!(
        e.contains("nValues = 3") && e.contains("hold 4 values"),
        "{e}"
    );
    let e = m.expand(ScalarType::Real, &[4], 1, &mut out).unwrap_err();
    assert!(e.contains("is a Int32 variable, not Float64"), "{e}");
    let e = m.expand(ScalarType::Real, &[7], 1, &mut out).unwrap_err();
    assert!(e.contains("unknown value reference 7"), "{e}");
    let e = m
        .expand(ScalarType::Integer, &[0], 1, &mut out)
        .unwrap_err();
    assert!(e.contains("is a Float64 variable, not Int32"), "{e}");
    assert_eq!(out, vec![99]);
}

#[test]
fn expanding_within_the_capacity_does_not_allocate() {
    let m = ValueMap::of(&table());
    let mut out = Vec::with_capacity(m.total_elements());
    let before = out.as_ptr();
    m.expand(ScalarType::Real, &[1, 2, 3], 5, &mut out).unwrap();
    assert_eq!(out.as_ptr(), before);
}
