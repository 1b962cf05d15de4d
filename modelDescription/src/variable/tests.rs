//! Tests of the variable, its rules and the table.

use super::*;

fn table() -> VariableTable {
    let mut t = VariableTable::new();
    t.add(Variable::real_input("y", 1, 0.0)).unwrap();
    t.add(Variable::real_output("u", 2)).unwrap();
    t.add(Variable::real_parameter(
        "gain",
        3,
        Variability::Tunable,
        1.0,
    ))
    .unwrap();
    t
}

#[test]
fn lookups() {
    let t = table();
    assert_eq!(t.by_name("u").unwrap().value_reference, 2);
    assert_eq!(t.by_vr(ScalarType::Real, 3).unwrap().name, "gain");
    assert!(t.by_vr(ScalarType::Integer, 3).is_none());
    assert!(t.by_vr(ScalarType::Real, 99).is_none());
    assert!(t.by_vr(ScalarType::Real, u32::MAX).is_none());
    let mut big = VariableTable::new();
    big.add(Variable::real_input("a", u32::MAX, 0.0)).unwrap();
    big.add(Variable::real_input("b", 70_000, 0.0)).unwrap();
    big.add(Variable::real_input("c", 0, 0.0)).unwrap();
    assert_eq!(big.by_vr(ScalarType::Real, u32::MAX).unwrap().name, "a");
    assert_eq!(big.by_vr(ScalarType::Real, 70_000).unwrap().name, "b");
    assert_eq!(big.position_by_vr(ScalarType::Real, 0), Some(2));
    assert!(big.add(Variable::real_input("d", u32::MAX, 0.0)).is_err());
    assert_eq!(t.vr("y"), Some(1));
    assert_eq!(t.position("gain"), Some(2));
}

#[test]
fn duplicate_refusal() {
    let mut t = table();
    assert!(matches!(
        t.add(Variable::real_input("y", 10, 0.0)),
        Err(TableError::DuplicateName(_))
    ));
    assert!(matches!(
        t.add(Variable::real_input("z", 1, 0.0)),
        Err(TableError::DuplicateValueReference { .. })
    ));
    // Same vr with another type is fine in FMI 2.0.
    t.add(
        Variable::new(
            "n",
            1,
            ScalarType::Integer,
            Causality::Parameter,
            Variability::Fixed,
        )
        .with_start(Start::Integer(3)),
    )
    .unwrap();
    assert_eq!(t.len(), 4);
}

#[test]
fn rule_checks() {
    let mut t = VariableTable::new();
    // input without start
    assert!(t
        .add(Variable::new(
            "a",
            1,
            ScalarType::Real,
            Causality::Input,
            Variability::Continuous
        ))
        .is_err());
    // continuous integer
    assert!(t
        .add(
            Variable::new(
                "b",
                2,
                ScalarType::Integer,
                Causality::Input,
                Variability::Continuous
            )
            .with_start(Start::Integer(0))
        )
        .is_err());
    // calculated output with start
    assert!(t
        .add(Variable::real_output("c", 3).with_start(Start::Real(1.0)))
        .is_err());
    // constant input
    assert!(t
        .add(
            Variable::new(
                "d",
                4,
                ScalarType::Real,
                Causality::Input,
                Variability::Constant
            )
            .with_start(Start::Real(0.0))
        )
        .is_err());
    // parameter with initial approx
    assert!(t
        .add(
            Variable::real_parameter("e", 5, Variability::Fixed, 1.0).with_initial(Initial::Approx)
        )
        .is_err());
    // start out of bounds
    assert!(t
        .add(Variable::real_parameter("f", 6, Variability::Fixed, 5.0).with_max(1.0))
        .is_err());
    // unit on a boolean
    assert!(t
        .add(
            Variable::new(
                "g",
                7,
                ScalarType::Boolean,
                Causality::Parameter,
                Variability::Fixed
            )
            .with_start(Start::Boolean(true))
            .with_unit("m")
        )
        .is_err());
    assert!(t.is_empty());
}

#[test]
fn structure() {
    let mut t = table();
    t.add(
        Variable::new(
            "k",
            4,
            ScalarType::Real,
            Causality::CalculatedParameter,
            Variability::Fixed,
        )
        .with_description("derived"),
    )
    .unwrap();
    t.declare_output_dependencies("u", &["y"]).unwrap();
    t.declare_initial_dependencies("u", &["y", "gain"]).unwrap();
    assert!(t.declare_output_dependencies("u", &["gain"]).is_err());
    assert!(t.declare_output_dependencies("y", &[]).is_err());
    assert!(t.declare_output_dependencies("u", &["nope"]).is_err());
    let ms = t.model_structure();
    assert_eq!(
        ms.outputs,
        vec![Unknown {
            index: 2,
            dependencies: Some(vec![1])
        }]
    );
    assert_eq!(
        ms.initial_unknowns,
        vec![
            Unknown {
                index: 2,
                dependencies: Some(vec![1, 3])
            },
            Unknown {
                index: 4,
                dependencies: None
            }
        ]
    );
}

#[test]
fn settable() {
    let t = table();
    assert!(t.by_name("y").unwrap().is_settable());
    assert!(!t.by_name("u").unwrap().is_settable());
    assert!(t.by_name("gain").unwrap().is_settable());
}

#[test]
fn an_enumeration_is_read_by_hosts_but_not_written() {
    let mut t = table();
    let e = t
        .add(
            Variable::new(
                "colour",
                4,
                ScalarType::Enumeration,
                Causality::Parameter,
                Variability::Fixed,
            )
            .with_start(Start::Integer(1)),
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("colour") && e.contains("Enumeration"), "{e}");
    assert!(t.by_vr(ScalarType::Enumeration, 4).is_none());
    assert_eq!(Start::Boolean(true).as_f64(), Some(1.0));
    assert_eq!(Start::Integer(-3).as_f64(), Some(-3.0));
    assert_eq!(Start::String("x".into()).as_f64(), None);
}
