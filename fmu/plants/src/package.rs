//! Writing the plant FMUs: model description, documentation, `resources/plant.toml` and a copy
//! of the shared library named after the model identifier, zipped by the shared packager
//! ([`model_description::package_fmu`]).

use crate::description::{description, documentation, model_identifier};
use crate::CONFIG_FILE;
use modelfree_plants::{PlantConfig, PlantKind};
use std::io;
use std::path::{Path, PathBuf};

/// File name of this crate's shared library on Linux.
pub const SHARED_LIBRARY: &str = "libmodelfree_plant_fmu.so";

/// Writes the FMU of `config` to `out` using the shared library at `so_path`.
pub fn package(config: &PlantConfig, so_path: &Path, out: &Path) -> io::Result<()> {
    let err = |e: String| io::Error::new(io::ErrorKind::InvalidInput, e);
    // Refuse configurations that would not instantiate.
    config.build().map_err(|e| err(e.to_string()))?;
    let (info, vars) = description(config).map_err(err)?;
    let (xml, _guid) = model_description::write_model_description_with_guid(&info, vars.table());
    let html = documentation(config).map_err(err)?;
    let toml = config.to_toml_string();
    let bytes = model_description::read_binary(so_path)?;
    model_description::package_fmu(
        out,
        &model_description::FmuContents {
            model_identifier: model_identifier(config.plant),
            model_description_xml: &xml,
            binaries: &[model_description::Binary {
                platform: "linux64",
                bytes: &bytes,
            }],
            resources: &[(CONFIG_FILE, toml.as_bytes())],
            documentation_html: Some(&html),
        },
    )
}

/// Writes `linear2x2.fmu` and `three_tanks.fmu` (default parameters, no noise) into `out_dir`;
/// returns their paths.
pub fn package_defaults(so_path: &Path, out_dir: &Path) -> io::Result<Vec<PathBuf>> {
    let mut paths = Vec::new();
    for kind in [PlantKind::Linear2x2, PlantKind::ThreeTanks] {
        let path = out_dir.join(format!("{}.fmu", model_identifier(kind)));
        package(&PlantConfig::new(kind), so_path, &path)?;
        paths.push(path);
    }
    Ok(paths)
}
