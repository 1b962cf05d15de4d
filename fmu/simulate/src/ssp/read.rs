//! Reading an SSP 1.0 archive (or its extracted folder) into a loop to run.

use std::path::{Component as PathPart, Path, PathBuf};

use hard_xml::XmlRead as _;

use super::xml::*;
use super::{SIDES, SSD_FILE};
use crate::error::SimError;
use crate::master::{load, Coupling, Run};
use crate::names::{Names, Side};

/// Whether `path` names an SSP: an `.ssp` file, or a folder with a `SystemStructure.ssd`.
pub fn is_ssp(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("ssp"))
        || (path.is_dir() && path.join(SSD_FILE).is_file())
}

/// An SSP read for a run: where its two FMUs are, its connections and its run.
pub struct Opened {
    /// The FMU of each side ([`super::SIDES`] order), inside the archive's folder.
    pub fmus: [PathBuf; 2],
    /// The connections, qualified (`("plant.y[1]", "controller.y[1]")`), each with the
    /// element it comes from, for messages.
    connections: Vec<((String, String), String)>,
    /// Each start value's element, for messages (in the order of `run.start_values`).
    parameters: Vec<String>,
    /// The experiment and the start values.
    pub run: Run,
    /// `SystemStructure.ssd`'s path, for messages.
    ssd: String,
    /// The extracted archive, removed on drop (None for a folder, used in place).
    _dir: Option<tempfile::TempDir>,
}

/// Reads the SSP at `path` (an `.ssp` archive, or a folder with a `SystemStructure.ssd`):
/// its components `controller` and `plant` (FMUs), their parameter bindings (inline, or an
/// `.ssv` file in the archive), its connections and its default experiment. Every error names
/// the file and the element.
pub fn open(path: &Path) -> Result<Opened, SimError> {
    let (root, dir) = if path.is_dir() {
        (path.to_path_buf(), None)
    } else {
        if !path.is_file() {
            return Err(SimError::Io(format!("{}: no such file", path.display())));
        }
        let dir = tempfile::Builder::new()
            .prefix("modelfree-ssp-")
            .tempdir()
            .map_err(|e| SimError::Io(format!("temporary directory: {e}")))?;
        fmi_host::archive::extract(path, dir.path())
            .map_err(|e| SimError::Ssp(format!("{e} (an SSP is a ZIP archive)")))?;
        (dir.path().to_path_buf(), Some(dir))
    };
    let ssd_path = root.join(SSD_FILE);
    let ssd_name = match dir {
        Some(_) => format!("{}: {SSD_FILE}", path.display()),
        None => ssd_path.display().to_string(),
    };
    let text = std::fs::read_to_string(&ssd_path)
        .map_err(|e| SimError::Ssp(format!("{}: no {SSD_FILE} ({e})", path.display())))?;
    let ssd = Ssd::from_str(&text).map_err(|e| SimError::Ssp(format!("{ssd_name}: {e}")))?;
    let reader = Reader {
        root: &root,
        ssd: &ssd_name,
    };
    if !ssd.version.starts_with("1.") {
        return Err(reader.bad(format!(
            "version {}: this reader reads SSP 1.x",
            ssd.version
        )));
    }
    let components = ssd
        .system
        .elements
        .as_ref()
        .map_or(&[][..], |e| &e.components[..]);
    let mut fmus = Vec::new();
    let mut start_values = Vec::new();
    let mut parameters = Vec::new();
    for side in SIDES {
        let (fmu, values) = reader.component(components, side)?;
        fmus.push(fmu);
        for (name, x, element) in values {
            start_values.push((name, x));
            parameters.push(element);
        }
    }
    let connections = ssd
        .system
        .connections
        .as_ref()
        .map_or(&[][..], |c| &c.connections[..])
        .iter()
        .map(|k| reader.connection(k))
        .collect::<Result<_, _>>()?;
    let run = Run {
        start_values,
        ..experiment(ssd.default_experiment.as_ref())
    };
    let [controller, plant]: [PathBuf; 2] = fmus.try_into().expect("one FMU per side");
    Ok(Opened {
        fmus: [controller, plant],
        connections,
        parameters,
        run,
        ssd: ssd_name,
        _dir: dir,
    })
}

/// Reads the parts of one SSP, naming its `SystemStructure.ssd` in every error.
struct Reader<'a> {
    /// The archive's folder, which sources are relative to.
    root: &'a Path,
    /// `SystemStructure.ssd`, as messages name it.
    ssd: &'a str,
}

/// A start value read from an SSP: qualified name, value, and its element (for messages).
type StartValue = (String, f64, String);

impl Reader<'_> {
    fn bad(&self, what: String) -> SimError {
        SimError::Ssp(format!("{}: {what}", self.ssd))
    }

    /// The component of `side`: its FMU's path and its start values.
    fn component(
        &self,
        components: &[Component],
        side: Side,
    ) -> Result<(PathBuf, Vec<StartValue>), SimError> {
        let c = components
            .iter()
            .find(|c| c.name == side.prefix())
            .ok_or_else(|| {
                let found: Vec<&str> = components.iter().map(|c| c.name.as_str()).collect();
                self.bad(format!(
                    "no component named {side}: modelfree simulate runs a system of two FMU \
                     components named controller and plant (found: {})",
                    found.join(", ")
                ))
            })?;
        let element = format!(
            "<ssd:Component name=\"{}\" source=\"{}\">",
            c.name, c.source
        );
        if let Some(k) = c.kind.as_deref().filter(|k| *k != FMU_TYPE) {
            return Err(self.bad(format!("{element}: type {k} is not an FMU ({FMU_TYPE})")));
        }
        let fmu =
            inside(self.root, &c.source).map_err(|why| self.bad(format!("{element}: {why}")))?;
        if !fmu.exists() {
            return Err(self.bad(format!("{element}: the SSP has no file {}", c.source)));
        }
        let mut values = Vec::new();
        let bindings = c
            .parameter_bindings
            .as_ref()
            .map_or(&[][..], |b| &b.bindings[..]);
        for b in bindings {
            values.extend(self.binding(b, side, &element)?);
        }
        Ok((fmu, values))
    }

    /// The start values of one parameter binding: its inline set, or the `.ssv` file it names.
    fn binding(
        &self,
        b: &ParameterBinding,
        side: Side,
        element: &str,
    ) -> Result<Vec<StartValue>, SimError> {
        let (set, file) = match &b.source {
            Some(src) => {
                let here = format!("{element}: <ssd:ParameterBinding source=\"{src}\">");
                let p = inside(self.root, src).map_err(|why| self.bad(format!("{here}: {why}")))?;
                let text = std::fs::read_to_string(&p).map_err(|e| {
                    self.bad(format!("{here}: the SSP has no readable file {src} ({e})"))
                })?;
                let set = ParameterSet::from_str(&text)
                    .map_err(|e| self.bad(format!("{here}: {src}: {e}")))?;
                (set, format!("{src}: "))
            }
            None => match b.values.as_ref().and_then(|v| v.set.clone()) {
                Some(set) => (set, String::new()),
                None => return Ok(Vec::new()),
            },
        };
        let list = set.parameters.map_or(Vec::new(), |p| p.parameters);
        list.into_iter()
            .map(|p| {
                let here = format!("{element}: {file}<ssv:Parameter name=\"{}\">", p.name);
                let name = match &b.prefix {
                    Some(pre) => p.name.strip_prefix(pre.as_str()).ok_or_else(|| {
                        self.bad(format!("{here}: the name lacks the binding's prefix {pre}"))
                    })?,
                    None => p.name.as_str(),
                };
                let x =
                    value(p.value.as_ref()).map_err(|why| self.bad(format!("{here}: {why}")))?;
                Ok((format!("{side}.{name}"), x, here))
            })
            .collect()
    }

    /// One connection, qualified (`("plant.y[1]", "controller.y[1]")`), with its element.
    fn connection(&self, k: &Connection) -> Result<((String, String), String), SimError> {
        let element = format!(
            "<ssd:Connection startElement=\"{}\" startConnector=\"{}\" endElement=\"{}\" \
             endConnector=\"{}\">",
            k.start_element.as_deref().unwrap_or(""),
            k.start_connector,
            k.end_element.as_deref().unwrap_or(""),
            k.end_connector
        );
        let side = |e: &Option<String>| {
            SIDES
                .into_iter()
                .find(|s| e.as_deref() == Some(s.prefix()))
                .ok_or_else(|| {
                    self.bad(format!(
                        "{element}: connects {}, which is neither the controller nor the plant",
                        e.as_deref().map_or("the system's own connector", |n| n)
                    ))
                })
        };
        let (from, to) = (side(&k.start_element)?, side(&k.end_element)?);
        let pair = (
            format!("{from}.{}", k.start_connector),
            format!("{to}.{}", k.end_connector),
        );
        Ok((pair, element))
    }
}

/// The run the default experiment describes: start and stop time, the step of the OSP's
/// fixed-step annotation, and the recorded variables of this project's annotation.
fn experiment(e: Option<&DefaultExperiment>) -> Run {
    let mut run = Run {
        start_time: e.and_then(|e| e.start_time).unwrap_or(0.0),
        stop_time: e.and_then(|e| e.stop_time),
        ..Run::default()
    };
    let annotations = e
        .and_then(|e| e.annotations.as_ref())
        .map_or(&[][..], |a| &a.annotations[..]);
    for a in annotations {
        match &a.body {
            Some(AnnotationBody::Osp(o)) if a.kind == OSP_ANNOTATION => {
                run.step = o.fixed_step.as_ref().map(|f| f.base_step_size);
            }
            Some(AnnotationBody::Outputs(o)) if a.kind == MODELFREE_ANNOTATION => {
                run.outputs = o.outputs.iter().map(|o| o.name.clone()).collect();
            }
            _ => {}
        }
    }
    run
}

impl Opened {
    /// The FMU of one side.
    pub fn fmu(&self, side: Side) -> &Path {
        match side {
            Side::Controller => &self.fmus[0],
            Side::Plant => &self.fmus[1],
        }
    }

    /// Loads both FMUs and connects them as the SSP does, and nothing more (no default
    /// rule), then `extra` (`--connect`). A connector or parameter that its FMU does not have
    /// is an error naming the SSP's element.
    pub fn coupling(&self, extra: &[(String, String)]) -> Result<Coupling, SimError> {
        let controller = load(Side::Controller, self.fmu(Side::Controller))?;
        let plant = load(Side::Plant, self.fmu(Side::Plant))?;
        // Resolved as every other name of the master is, the SSP's element named in the error.
        let names = Names {
            controller: &controller.description,
            plant: &plant.description,
        };
        let check = |name: &str, element: &str| {
            names
                .resolve(name)
                .map(|_| ())
                .map_err(|e| SimError::Ssp(format!("{}: {element}: {e}", self.ssd)))
        };
        for ((from, to), element) in &self.connections {
            check(from, element)?;
            check(to, element)?;
        }
        for ((name, _), element) in self.run.start_values.iter().zip(&self.parameters) {
            check(name, element)?;
        }
        let mut connect: Vec<(String, String)> =
            self.connections.iter().map(|(k, _)| k.clone()).collect();
        connect.extend_from_slice(extra);
        Coupling::as_given(controller, plant, &connect)
    }
}

/// A parameter's value as the master sets it (Booleans as 1 and 0).
fn value(v: Option<&Value>) -> Result<f64, String> {
    let number = |s: &str, kind: &str| {
        let x: Option<f64> = match kind {
            "Integer" => s.trim().parse::<i32>().ok().map(f64::from),
            _ => s.trim().parse::<f64>().ok(),
        };
        x.ok_or_else(|| {
            format!(
                "value {s:?} is not a{} {kind}",
                if kind == "Integer" { "n" } else { "" }
            )
        })
    };
    match v {
        Some(Value::Real(r)) => number(&r.value, "Real"),
        Some(Value::Integer(i)) => number(&i.value, "Integer"),
        Some(Value::Boolean(b)) => match b.value.trim() {
            "true" | "1" => Ok(1.0),
            "false" | "0" => Ok(0.0),
            s => Err(format!(
                "value {s:?} is not a Boolean (true, false, 1 or 0)"
            )),
        },
        None => Err("no value (this reader takes Real, Integer and Boolean values)".into()),
    }
}

/// `source` (a path relative to the SSP's root, with `/` separators) inside `root`; a path
/// that is absolute, a URI, or leaves the root is refused.
fn inside(root: &Path, source: &str) -> Result<PathBuf, String> {
    let rel = source.strip_prefix("./").unwrap_or(source);
    let p = Path::new(rel);
    let plain = !rel.contains(':')
        && p.components()
            .all(|c| matches!(c, PathPart::Normal(_) | PathPart::CurDir));
    if rel.is_empty() || !plain {
        return Err(format!(
            "{source}: this reader takes paths inside the SSP (e.g. resources/plant.fmu)"
        ));
    }
    Ok(root.join(p))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sources_stay_inside_the_archive() {
        let root = Path::new("/ssp");
        assert_eq!(
            inside(root, "resources/plant.fmu").unwrap(),
            root.join("resources/plant.fmu")
        );
        assert_eq!(
            inside(root, "./resources/a.ssv").unwrap(),
            root.join("resources/a.ssv")
        );
        for bad in [
            "../plant.fmu",
            "/etc/plant.fmu",
            "file:///plant.fmu",
            "a/../../b",
            "",
        ] {
            let e = inside(root, bad).unwrap_err();
            assert!(e.contains("inside the SSP"), "{bad}: {e}");
        }
    }

    #[test]
    fn values_read_as_the_master_sets_them() {
        let real = |s: &str| Value::Real(RealValue { value: s.into() });
        let int = |s: &str| Value::Integer(IntegerValue { value: s.into() });
        let boolean = |s: &str| Value::Boolean(BooleanValue { value: s.into() });
        assert_eq!(value(Some(&real("1e-4"))), Ok(1e-4));
        assert_eq!(value(Some(&int(" 7 "))), Ok(7.0));
        assert_eq!(value(Some(&boolean("true"))), Ok(1.0));
        assert_eq!(value(Some(&boolean("0"))), Ok(0.0));
        assert!(value(Some(&int("1.5")))
            .unwrap_err()
            .contains("not an Integer"));
        assert!(value(Some(&boolean("yes")))
            .unwrap_err()
            .contains("not a Boolean"));
        assert!(value(Some(&real("x"))).unwrap_err().contains("not a Real"));
        assert!(value(None).unwrap_err().contains("no value"));
    }

    #[test]
    fn the_model_reads_back_what_it_writes() {
        let set = ParameterSet {
            xmlns_ssv: Some(NS_SSV.into()),
            version: "1.0".into(),
            name: super::super::PARAMETER_SET.into(),
            parameters: Some(Parameters {
                parameters: vec![Parameter {
                    name: "alpha[1,2]".into(),
                    value: Some(Value::Real(RealValue {
                        value: "0.25".into(),
                    })),
                }],
            }),
        };
        let text = hard_xml::XmlWrite::to_string(&set).unwrap();
        assert_eq!(ParameterSet::from_str(&text).unwrap(), set);
    }
}
