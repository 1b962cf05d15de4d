//! Writing the loop as an SSP 1.0 archive.

use std::io::{Cursor, Write as _};
use std::path::Path;

use fmi_host::description::{Causality, ModelDescription, ScalarType};
use fmi_host::FmiVersion;
use hard_xml::XmlWrite as _;
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, DateTime, ZipWriter};

use super::xml::*;
use super::{fmu_entry, PARAMETER_SET, SIDES, SSD_FILE};
use crate::error::SimError;
use crate::master::{Coupling, Run};
use crate::names::{Side, Var};
use crate::plan::Plan;

/// Writes the loop that `coupling` simulates with `run` as an SSP 1.0 archive at `out`: both
/// FMUs (read from `fmus`, the controller's and the plant's file or extracted folder), every
/// connection of the coupling, the run's start values and its experiment. The run is resolved
/// as for a simulation first, so a start value it would refuse is refused here, and nothing is
/// written. The archive's bytes depend only on its contents.
pub fn export(
    coupling: &Coupling,
    run: &Run,
    fmus: [&Path; 2],
    out: &Path,
) -> Result<(), SimError> {
    for side in SIDES {
        let md = &coupling.fmu(side).description;
        if md.fmi_version != FmiVersion::Fmi2 {
            return Err(SimError::Usage(format!(
                "--export-ssp: the {side} ({}) is an FMI 3.0 FMU; SSP 1.0 components are FMI 2.0 \
                 FMUs, whose variables its connectors name (export the loop with the FMI 2.0 FMUs)",
                md.model_name
            )));
        }
    }
    if let Some(t) = &run.inputs {
        return Err(SimError::Usage(format!(
            "--export-ssp: SSP 1.0 has no place for an input table ({}); give constant inputs as \
             start values instead, e.g. --start-value 'controller.setpoint[1]' 1",
            t.source
        )));
    }
    let plan = Plan::new(coupling, run)?;
    let ssd = description(coupling, run, &plan);
    let xml = ssd
        .to_string()
        .map_err(|e| SimError::Io(format!("{}: {e}", out.display())))?;
    let text = format!("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{xml}\n");

    let at = |e: &dyn std::fmt::Display| SimError::Io(format!("{}: {e}", out.display()));
    let mut zip = ZipWriter::new(Cursor::new(Vec::new()));
    let options = SimpleFileOptions::default()
        .last_modified_time(DateTime::default())
        .unix_permissions(0o644);
    zip.start_file(
        SSD_FILE,
        options.compression_method(CompressionMethod::Deflated),
    )
    .map_err(|e| at(&e))?;
    zip.write_all(text.as_bytes()).map_err(|e| at(&e))?;
    zip.add_directory("resources/", options.unix_permissions(0o755))
        .map_err(|e| at(&e))?;
    for (side, path) in SIDES.into_iter().zip(fmus) {
        let bytes = fmu_bytes(side, path)?;
        // An FMU is compressed already.
        zip.start_file(
            fmu_entry(side),
            options.compression_method(CompressionMethod::Stored),
        )
        .map_err(|e| at(&e))?;
        zip.write_all(&bytes).map_err(|e| at(&e))?;
    }
    let bytes = zip.finish().map_err(|e| at(&e))?.into_inner();
    model_description::package::write_atomically(out, &bytes).map_err(|e| at(&e))
}

/// `SystemStructure.ssd` for the loop.
fn description(coupling: &Coupling, run: &Run, plan: &Plan) -> Ssd {
    let components = SIDES
        .into_iter()
        .zip(&plan.start)
        .map(|(side, start)| Component {
            name: side.prefix().into(),
            kind: Some(FMU_TYPE.into()),
            source: fmu_entry(side),
            implementation: Some("CoSimulation".into()),
            connectors: Some(connectors(&coupling.fmu(side).description)),
            parameter_bindings: parameter_set(start).map(|set| ParameterBindings {
                bindings: vec![ParameterBinding {
                    source: None,
                    prefix: None,
                    values: Some(ParameterValues { set: Some(set) }),
                }],
            }),
        })
        .collect();
    let connections = coupling
        .connections()
        .iter()
        .map(|k| Connection {
            start_element: Some(k.from.side.prefix().into()),
            start_connector: k.from.var.name.clone(),
            end_element: Some(k.to.side.prefix().into()),
            end_connector: k.to.var.name.clone(),
        })
        .collect();
    let mut annotations = vec![Annotation {
        kind: OSP_ANNOTATION.into(),
        body: Some(AnnotationBody::Osp(OspAlgorithm {
            fixed_step: Some(FixedStep {
                base_step_size: plan.h,
            }),
        })),
    }];
    if !run.outputs.is_empty() {
        annotations.push(Annotation {
            kind: MODELFREE_ANNOTATION.into(),
            body: Some(AnnotationBody::Outputs(Outputs {
                outputs: run
                    .outputs
                    .iter()
                    .map(|n| Output { name: n.clone() })
                    .collect(),
            })),
        });
    }
    Ssd {
        xmlns_ssc: Some(NS_SSC.into()),
        xmlns_ssd: Some(NS_SSD.into()),
        xmlns_ssv: Some(NS_SSV.into()),
        xmlns_osp: Some(NS_OSP.into()),
        xmlns_modelfree: (!run.outputs.is_empty()).then(|| NS_MODELFREE.into()),
        version: "1.0".into(),
        name: "loop".into(),
        generation_tool: Some(format!("modelfree {}", env!("CARGO_PKG_VERSION"))),
        system: System {
            name: "loop".into(),
            elements: Some(Elements { components }),
            connections: Some(Connections { connections }),
        },
        default_experiment: Some(DefaultExperiment {
            start_time: Some(plan.t0),
            stop_time: Some(plan.stop),
            annotations: Some(Annotations { annotations }),
        }),
    }
}

/// A connector for every input, output and parameter of the FMU (its variables of other
/// causalities are not part of its interface).
fn connectors(md: &ModelDescription) -> Connectors {
    let connectors = md
        .variables
        .iter()
        .filter(|v| {
            matches!(
                v.causality,
                Causality::Input
                    | Causality::Output
                    | Causality::Parameter
                    | Causality::CalculatedParameter
            )
        })
        .map(|v| Connector {
            name: v.name.clone(),
            kind: v.causality.xml_name().into(),
            ty: match v.scalar_type {
                ScalarType::Real => Some(ConnectorType::Real(RealType {})),
                ScalarType::Integer => Some(ConnectorType::Integer(IntegerType {})),
                ScalarType::Boolean => Some(ConnectorType::Boolean(BooleanType {})),
                ScalarType::String => Some(ConnectorType::String(StringType {})),
                // An enumeration connector names a type the SSD would have to declare.
                ScalarType::Enumeration => None,
            },
        })
        .collect();
    Connectors { connectors }
}

/// One side's start values as a parameter set (None when it has none): each variable once,
/// with the value the run sets last, in the order the run first names them.
fn parameter_set(start: &[(Var, f64)]) -> Option<ParameterSet> {
    let mut parameters: Vec<Parameter> = Vec::new();
    for (v, x) in start {
        let value = match v.var.scalar_type {
            ScalarType::Integer => Value::Integer(IntegerValue {
                value: format!("{}", *x as i64),
            }),
            ScalarType::Boolean => Value::Boolean(BooleanValue {
                value: (*x != 0.0).to_string(),
            }),
            // Rust's shortest form that reads back to the same double.
            _ => Value::Real(RealValue {
                value: format!("{x}"),
            }),
        };
        match parameters.iter_mut().find(|p| p.name == v.var.name) {
            Some(p) => p.value = Some(value),
            None => parameters.push(Parameter {
                name: v.var.name.clone(),
                value: Some(value),
            }),
        }
    }
    (!parameters.is_empty()).then(|| ParameterSet {
        xmlns_ssv: None,
        version: "1.0".into(),
        name: PARAMETER_SET.into(),
        parameters: Some(Parameters { parameters }),
    })
}

/// The bytes of an FMU file, or of an extracted FMU's folder zipped again.
fn fmu_bytes(side: Side, path: &Path) -> Result<Vec<u8>, SimError> {
    let io = |e: &dyn std::fmt::Display| {
        SimError::Io(format!("{}: {e} (the {side} FMU)", path.display()))
    };
    if !path.is_dir() {
        return std::fs::read(path).map_err(|e| io(&e));
    }
    let mut files = Vec::new();
    let mut dirs = vec![path.to_path_buf()];
    while let Some(d) = dirs.pop() {
        for entry in std::fs::read_dir(&d).map_err(|e| io(&e))? {
            let p = entry.map_err(|e| io(&e))?.path();
            if p.is_dir() {
                dirs.push(p);
            } else {
                files.push(p);
            }
        }
    }
    files.sort();
    let mut zip = ZipWriter::new(Cursor::new(Vec::new()));
    let options = SimpleFileOptions::default().last_modified_time(DateTime::default());
    for f in files {
        let name = f.strip_prefix(path).expect("found under the folder");
        let name = name
            .to_str()
            .ok_or_else(|| {
                io(&format!(
                    "{}: a file name that is not UTF-8",
                    name.display()
                ))
            })?
            .replace(std::path::MAIN_SEPARATOR, "/");
        zip.start_file(name, options).map_err(|e| io(&e))?;
        zip.write_all(&std::fs::read(&f).map_err(|e| io(&e))?)
            .map_err(|e| io(&e))?;
    }
    Ok(zip.finish().map_err(|e| io(&e))?.into_inner())
}
