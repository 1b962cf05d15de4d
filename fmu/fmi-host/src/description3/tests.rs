use super::*;
use crate::ModelDescription;

/// What FMI 3.0 allows and fmi-schema 0.8 refuses (`unit` on Float64), arrays of one and two
/// axes, one sized by a structural parameter, and elements a master ignores.
const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="{tok}">
  <CoSimulation modelIdentifier="lib_m" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="1" hasEventMode="false"/>
  <UnitDefinitions><Unit name="s"><BaseUnit s="1"/></Unit></UnitDefinitions>
  <LogCategories><Category name="logAll"/></LogCategories>
  <DefaultExperiment startTime="0" stopTime="3.5" stepSize="0.25"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="y" valueReference="1" causality="input" start="0.5 -1e-3" unit="m" displayUnit="mm" nominal="2">
      <Dimension start="2"/>
    </Float64>
    <UInt64 name="n" valueReference="9" causality="structuralParameter" variability="fixed" start="3"/>
    <Float64 name="alpha" valueReference="2" causality="parameter" variability="tunable" start="1 2 3 4 5 6" description="gains">
      <Dimension start="2"/>
      <Dimension valueReference="9"/>
    </Float64>
    <Int32 name="mode" valueReference="3" causality="parameter" variability="tunable" start="2"/>
    <Boolean name="flags" valueReference="4" causality="output">
      <Dimension start="2"/>
    </Boolean>
    <Boolean name="on" valueReference="5" causality="parameter" variability="fixed" start="true"/>
    <Float32 name="f" valueReference="6" causality="output">
      <Annotations><Annotation type="x"><Tool/></Annotation></Annotations>
    </Float32>
    <String name="label" valueReference="7" causality="parameter" variability="fixed"><Start value="a"/></String>
  </ModelVariables>
  <ModelStructure><Output valueReference="4"/><Output valueReference="6"/></ModelStructure>
</fmiModelDescription>"#;

#[test]
fn arrays_are_flattened_into_the_2_0_element_names_row_major() {
    let md = ModelDescription::parse(XML).unwrap();
    assert_eq!(md.fmi_version, model_description::FmiVersion::Fmi3);
    assert_eq!(md.guid, "{tok}", "the instantiation token");
    assert_eq!(md.co_simulation_id().unwrap(), "lib_m");
    assert!(md.variable_steps && md.can_get_and_set_state);
    assert_eq!(
        (md.default_stop_time, md.default_step),
        (Some(3.5), Some(0.25))
    );
    let names: Vec<&str> = md.variables.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "time",
            "y[1]",
            "y[2]",
            "n",
            "alpha[1,1]",
            "alpha[1,2]",
            "alpha[1,3]",
            "alpha[2,1]",
            "alpha[2,2]",
            "alpha[2,3]",
            "mode",
            "flags[1]",
            "flags[2]",
            "on",
            "f",
            "label"
        ]
    );
    // A host value reference is the position of the element.
    for (k, v) in md.variables.iter().enumerate() {
        assert_eq!(v.value_reference as usize, k, "{}", v.name);
    }
    assert_eq!(md.elements.len(), md.variables.len());
    let a23 = md.variable("alpha[2,3]").unwrap();
    assert_eq!(a23.start, Some(Start::Real(6.0)));
    assert_eq!(
        (a23.causality, a23.variability, a23.description.as_str()),
        (Causality::Parameter, Variability::Tunable, "gains")
    );
    assert_eq!(
        md.elements[a23.value_reference as usize],
        Element {
            vr: 2,
            index: 5,
            len: 6,
            type_name: "Float64"
        }
    );
    let y2 = md.variable("y[2]").unwrap();
    assert_eq!(y2.start, Some(Start::Real(-1e-3)));
    assert_eq!(
        y2.variability,
        Variability::Continuous,
        "the Float64 default"
    );
    let mode = md.variable("mode").unwrap();
    assert_eq!(
        (mode.scalar_type, mode.variability, mode.start.clone()),
        (
            ScalarType::Integer,
            Variability::Tunable,
            Some(Start::Integer(2))
        )
    );
    let flags = md.variable("flags[2]").unwrap();
    assert_eq!(
        (flags.scalar_type, flags.variability),
        (ScalarType::Boolean, Variability::Discrete),
        "the default of a non-float type"
    );
    assert_eq!(md.variable("on").unwrap().start, Some(Start::Boolean(true)));
    let f = md.variable("f").unwrap();
    assert_eq!(f.scalar_type, ScalarType::Real);
    assert_eq!(md.elements[f.value_reference as usize].type_name, "Float32");
    assert_eq!(md.variable("n").unwrap().causality, Causality::Parameter);
    assert_eq!(md.variable("label").unwrap().start, None);
}

#[test]
fn what_cannot_be_read_is_named() {
    let cases = [
        (
            r#"start="0.5 -1e-3""#,
            r#"start="0.5""#,
            "y: start=\"0.5\" has 1 values for 2 elements",
        ),
        (
            r#"start="0.5 -1e-3""#,
            r#"start="0.5 x""#,
            "y: start value 'x' is not a Float64",
        ),
        (
            r#"<Dimension valueReference="9"/>"#,
            r#"<Dimension valueReference="99"/>"#,
            "alpha: a <Dimension> with neither a start nor the value reference",
        ),
        (
            r#"causality="output">"#,
            r#"causality="exit">"#,
            "flags: causality=\"exit\" is not one of FMI 3.0's",
        ),
        (
            r#"variability="tunable" start="2""#,
            r#"variability="often" start="2""#,
            "mode: variability=\"often\"",
        ),
        (
            r#"canGetAndSetFMUState="1""#,
            r#"canGetAndSetFMUState="yes""#,
            "canGetAndSetFMUState=\"yes\" is not a boolean",
        ),
        (
            r#"instantiationToken="{tok}""#,
            "",
            "<fmiModelDescription> has no instantiationToken attribute",
        ),
    ];
    for (from, to, expected) in cases {
        assert!(XML.contains(from), "{from}");
        let e = ModelDescription::parse(&XML.replace(from, to)).unwrap_err();
        assert!(e.contains(expected), "{to}: {e}");
    }
}

#[test]
fn indices_are_row_major_and_one_based() {
    assert_eq!(indices(0, &[]), Vec::<usize>::new());
    assert_eq!(indices(4, &[5]), [5]);
    assert_eq!(indices(5, &[2, 3]), [2, 3]);
    assert_eq!(indices(3, &[2, 3]), [2, 1]);
    assert_eq!(indices(7, &[2, 2, 2]), [2, 2, 2]);
    assert_eq!(indices(1, &[2, 2, 2]), [1, 1, 2]);
}
