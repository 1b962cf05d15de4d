//! The pass-through FMU written in C (tools/benches/c/passthrough.c), built into an unpacked FMU
//! directory that [`fmi_host::Fmu::load_dir`] loads: the FMI floor of a C implementation,
//! measured beside the Rust pass-through and the controller.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Build `<dir>/passthrough_c/` (modelDescription.xml, resources/, binaries/linux64/
/// passthrough_c.so) with the system C compiler (`$CC`, default `cc`, -O2); returns the FMU
/// directory.
pub fn build_c_passthrough(dir: &Path) -> Result<PathBuf, String> {
    let src = crate::workspace_root().join("tools/benches/c");
    let fmu = dir.join("passthrough_c");
    let bin = fmu.join("binaries/linux64");
    std::fs::create_dir_all(&bin).map_err(|e| format!("{}: {e}", bin.display()))?;
    std::fs::create_dir_all(fmu.join("resources")).map_err(|e| e.to_string())?;
    std::fs::copy(
        src.join("modelDescription.xml"),
        fmu.join("modelDescription.xml"),
    )
    .map_err(|e| format!("modelDescription.xml: {e}"))?;
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = Command::new(&cc)
        .args(["-O2", "-shared", "-fPIC", "-fvisibility=hidden", "-o"])
        .arg(bin.join("passthrough_c.so"))
        .arg(src.join("passthrough.c"))
        .arg("-lm")
        .output()
        .map_err(|e| format!("{cc}: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "{cc} passthrough.c failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(fmu)
}
