//! Packages the pass-through FMU.
//!
//! `cargo run --release -p modelfree-passthrough --example package_fmu [-- OUT.fmu]`
//!
//! Default output: `<workspace>/target/fmus/passthrough.fmu`. The shared
//! library is the `libpassthrough.so` Cargo built for the same profile.

use std::path::PathBuf;

use fmi2_slave::model_description::{
    cdylib_beside_current_exe, package_fmu, read_binary, Binary, FmiVersion, FmuContents, Platform,
};

fn main() -> std::process::ExitCode {
    let out = std::env::args_os()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/fmus/passthrough.fmu")
        });
    let result = cdylib_beside_current_exe("passthrough").and_then(|so| {
        let bytes = read_binary(&so)?;
        package_fmu(
            &out,
            &FmuContents {
                fmi_version: FmiVersion::Fmi2,
                model_identifier: passthrough::MODEL_IDENTIFIER,
                model_description_xml: &passthrough::model_description_xml(),
                binaries: &[Binary {
                    platform: Platform::Linux64,
                    bytes: &bytes,
                }],
                resources: &[],
                documentation_html: Some(&passthrough::documentation_html()),
                documentation_files: &[],
            },
        )
    });
    match result {
        Ok(()) => {
            println!("{}", out.display());
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("packaging failed: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
