//! Writing the plant FMUs: model description, documentation, `resources/plant.toml` and a copy
//! of the shared library named after the model identifier, zipped by the shared packager
//! ([`model_description::package_fmu`]).

use crate::description::{description, documentation, model_identifier};
use crate::CONFIG_FILE;
use model_description::{FmiVersion, Platform};
use modelfree_plant_models::{PlantConfig, PlantKind};
use std::io;
use std::path::{Path, PathBuf};

/// File name of this crate's shared library on Linux.
pub const SHARED_LIBRARY: &str = "libmodelfree_plant_fmu.so";

/// The plant's shared library for each platform: the path of the library to copy there.
pub type Libraries = [(Platform, PathBuf)];

/// The libraries to package: `linux64` at `so_path`, plus every platform folder of `cross`
/// (a directory written by scripts/build-cross: one sub-folder per platform, holding exactly
/// that platform's library) when given.
pub fn libraries(so_path: &Path, cross: Option<&Path>) -> io::Result<Vec<(Platform, PathBuf)>> {
    let mut v = vec![(Platform::Linux64, so_path.to_path_buf())];
    let Some(dir) = cross else { return Ok(v) };
    let read = |d: &Path| {
        std::fs::read_dir(d).map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", d.display())))
    };
    for e in read(dir)? {
        let e = e?;
        let folder = e.file_name().to_string_lossy().into_owned();
        // Hidden folders are scripts/build-cross's unfinished copies.
        if folder.starts_with('.') || !e.path().is_dir() {
            continue;
        }
        let files: Vec<PathBuf> = read(&e.path())?
            .map(|f| f.map(|f| f.path()))
            .collect::<io::Result<_>>()?;
        let path = e.path();
        let platform = folder.parse::<Platform>().map_err(|why| {
            io::Error::new(
                io::ErrorKind::InvalidData,
                format!("{}: {why}", path.display()),
            )
        });
        match files.as_slice() {
            [one] => v.push((platform?, one.clone())),
            _ => {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidData,
                    format!("{}: expected exactly one library", e.path().display()),
                ))
            }
        }
    }
    v.sort_by_key(|(p, _)| p.folder());
    Ok(v)
}

/// Writes the FMI `version` FMU of `config` to `out` with the shared libraries `libraries`
/// (built for that version: `--features fmi3` for 3.0).
pub fn package(
    config: &PlantConfig,
    version: FmiVersion,
    libraries: &Libraries,
    out: &Path,
) -> io::Result<()> {
    let err = |e: String| io::Error::new(io::ErrorKind::InvalidInput, e);
    // Refuse configurations that would not instantiate.
    config.build().map_err(|e| err(e.to_string()))?;
    let (info, vars) = description(config).map_err(err)?;
    let xml = match version {
        FmiVersion::Fmi2 => {
            model_description::write_model_description_with_guid(&info, vars.table()).0
        }
        FmiVersion::Fmi3 => {
            model_description::write_model_description_fmi3_with_token(&info, vars.table())
                .map_err(err)?
                .0
        }
    };
    let html = documentation(config).map_err(err)?;
    let toml = config.to_toml_string();
    let bytes: Vec<(Platform, Vec<u8>)> = libraries
        .iter()
        .map(|(p, path)| Ok((*p, model_description::read_binary(path)?)))
        .collect::<io::Result<_>>()?;
    let binaries: Vec<model_description::Binary<'_>> = bytes
        .iter()
        .map(|(platform, bytes)| model_description::Binary {
            platform: *platform,
            bytes,
        })
        .collect();
    model_description::package_fmu(
        out,
        &model_description::FmuContents {
            fmi_version: version,
            model_identifier: model_identifier(config).map_err(err)?,
            model_description_xml: &xml,
            binaries: &binaries,
            resources: &[(CONFIG_FILE, toml.as_bytes())],
            documentation_html: Some(&html),
            documentation_files: &modelfree_licenses::FILES,
        },
    )
}

/// Writes `linear2x2.fmu` and `three_tanks.fmu` (default parameters, no noise) into `out_dir`;
/// returns their paths.
pub fn package_defaults(
    version: FmiVersion,
    libraries: &Libraries,
    out_dir: &Path,
) -> io::Result<Vec<PathBuf>> {
    let mut paths = Vec::new();
    for kind in [PlantKind::Linear2x2, PlantKind::ThreeTanks] {
        let config = PlantConfig::new(kind);
        let id = model_identifier(&config)
            .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
        let path = out_dir.join(format!("{id}.fmu"));
        package(&config, version, libraries, &path)?;
        paths.push(path);
    }
    Ok(paths)
}
