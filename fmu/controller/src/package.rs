//! The controller FMU of one configuration: the one place that puts its model description,
//! documentation, configuration and binaries together (`modelfree package`, tests, tools).

use std::path::Path;

use fmi2_slave::model_description::{self as md, Binary, FmiVersion, FmuContents};
use modelfree_core::controller::ControllerConfig;

use crate::{documentation_html, model_description_xml, model_description_xml_fmi3, CONFIG_FILE};

/// The FMI `version` FMU's bytes for a validated configuration, its TOML text and one library
/// per platform (each built for `version`: `--features fmi3` for 3.0).
pub fn controller_fmu_bytes(
    cfg: &ControllerConfig,
    version: FmiVersion,
    config_text: &str,
    binaries: &[Binary<'_>],
) -> std::io::Result<Vec<u8>> {
    let xml = match version {
        FmiVersion::Fmi2 => model_description_xml(cfg),
        FmiVersion::Fmi3 => model_description_xml_fmi3(cfg)
            .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e))?,
    };
    md::fmu_bytes(&FmuContents {
        fmi_version: version,
        model_identifier: &cfg.name,
        model_description_xml: &xml,
        binaries,
        resources: &[(CONFIG_FILE, config_text.as_bytes())],
        documentation_html: Some(&documentation_html(cfg, config_text)),
        documentation_files: &modelfree_licenses::FILES,
    })
}

/// Writes the FMU to `out` (atomically: a failure leaves no partial file).
pub fn package_controller(
    out: &Path,
    cfg: &ControllerConfig,
    version: FmiVersion,
    config_text: &str,
    binaries: &[Binary<'_>],
) -> std::io::Result<()> {
    md::write_atomically(
        out,
        &controller_fmu_bytes(cfg, version, config_text, binaries)?,
    )
}
