//! The controller FMU of one configuration: the one place that puts its model description,
//! documentation, configuration and binaries together (`modelfree package`, tests, tools).

use std::path::Path;

use fmi2_slave::model_description::{self as md, Binary, FmuContents};
use modelfree_core::controller::ControllerConfig;

use crate::{documentation_html, model_description_xml, CONFIG_FILE};

/// The FMU's bytes for a validated configuration, its TOML text and one library per platform.
pub fn controller_fmu_bytes(
    cfg: &ControllerConfig,
    config_text: &str,
    binaries: &[Binary<'_>],
) -> std::io::Result<Vec<u8>> {
    md::fmu_bytes(&FmuContents {
        model_identifier: &cfg.name,
        model_description_xml: &model_description_xml(cfg),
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
    config_text: &str,
    binaries: &[Binary<'_>],
) -> std::io::Result<()> {
    md::write_atomically(out, &controller_fmu_bytes(cfg, config_text, binaries)?)
}
