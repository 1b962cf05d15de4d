//! FMI model description for the modelfree FMUs: the variable table, its FMI 2.0 and FMI 3.0
//! `modelDescription.xml` renderings ([`fmi3`]), the `documentation/index.html` writer, a
//! deterministic GUID, and reproducible `.fmu` packaging.
//!
//! This crate knows the FMI variable table and XML and nothing of control.

mod declared;
mod doc;
pub mod fmi3;
mod guid;
mod info;
mod naming;
pub mod package;
mod platform;
mod variable;
mod xml;

pub use declared::{Declared, Named};
pub use doc::{write_documentation_html, write_documentation_page, DocSection, VariableGroup};
pub use fmi3::{
    instantiation_token_for, write_model_description_fmi3, write_model_description_fmi3_with_token,
};

/// What a host of `version` passes to instantiate a model described by `info` and `table`: the
/// GUID of its 2.0 modelDescription.xml ([`guid_for`]) or the instantiation token of its 3.0
/// one ([`instantiation_token_for`]).
pub fn token_for(
    version: FmiVersion,
    info: &ModelInfo,
    table: &VariableTable,
) -> Result<String, String> {
    match version {
        FmiVersion::Fmi2 => Ok(guid_for(info, table)),
        FmiVersion::Fmi3 => instantiation_token_for(info, table),
    }
}
pub use guid::guid_from;
pub use info::{BaseUnit, CoSimulationCapabilities, DefaultExperiment, ModelInfo, Unit};
pub use naming::{element_name, parse_element};
pub use package::{
    cdylib_beside_current_exe, fmu_bytes, package_fmu, read_binary, write_atomically, Binary,
    FmuContents,
};
pub use platform::{FmiVersion, Platform};
pub use variable::{
    default_initial, Causality, Initial, ModelStructure, ScalarType, Start, TableError, Unknown,
    Variability, Variable, VariableTable,
};
pub use xml::{
    escape_xml, guid_for, validate_model_info, write_model_description,
    write_model_description_with_guid,
};
