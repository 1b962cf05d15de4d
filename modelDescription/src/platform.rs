//! The platforms an FMU can carry a binary for, and where each goes.
//!
//! FMI 2.0.4 (§2.3, "FMU distribution") standardises `win32`, `win64`,
//! `linux32`, `linux64`, `darwin32` and `darwin64`, where "64" stands for
//! 64-bit x86, and says that any other platform uses the FMI 3.0 platform
//! tuple (`<arch>-<sys>`, FMI 3.0 §2.5.1.4.1). ARM64 Linux is therefore
//! `binaries/aarch64-linux/`. (fmpy, FMI Library and OMSimulator's fmi4c look
//! in `linux64` on any 64-bit Linux, ARM64 included; the README, "Platforms",
//! says what that means for their users.)

use std::fmt;
use std::str::FromStr;

/// The FMI standard an FMU, its description and its libraries follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum FmiVersion {
    /// FMI 2.0.
    Fmi2,
    /// FMI 3.0.
    Fmi3,
}

impl FmiVersion {
    /// `fmiVersion` of modelDescription.xml, and what `fmi2GetVersion` / `fmi3GetVersion` say.
    pub fn number(self) -> &'static str {
        match self {
            FmiVersion::Fmi2 => "2.0",
            FmiVersion::Fmi3 => "3.0",
        }
    }
}

impl FromStr for FmiVersion {
    type Err = String;

    /// Parses `2`, `2.0`, `3` or `3.0`.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "2" | "2.0" => Ok(FmiVersion::Fmi2),
            "3" | "3.0" => Ok(FmiVersion::Fmi3),
            _ => Err(format!("unknown FMI version '{s}' (2 or 3)")),
        }
    }
}

/// A platform an FMU can carry a shared library for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Platform {
    /// 64-bit x86 Linux: `binaries/linux64/<id>.so`.
    Linux64,
    /// 64-bit x86 Windows: `binaries/win64/<id>.dll`.
    Win64,
    /// 64-bit ARM Linux: `binaries/aarch64-linux/<id>.so`.
    Aarch64Linux,
}

impl Platform {
    /// Every platform, in the order an FMU lists them.
    pub const ALL: [Platform; 3] = [Platform::Linux64, Platform::Win64, Platform::Aarch64Linux];

    /// The platform this program runs on, if it is one of [`Platform::ALL`]: where a host looks
    /// for an FMU's library.
    pub fn native() -> Option<Platform> {
        match (std::env::consts::OS, std::env::consts::ARCH) {
            ("linux", "x86_64") => Some(Platform::Linux64),
            ("windows", "x86_64") => Some(Platform::Win64),
            ("linux", "aarch64") => Some(Platform::Aarch64Linux),
            _ => None,
        }
    }

    /// The folder under `binaries/`.
    pub fn folder(self) -> &'static str {
        match self {
            Platform::Linux64 => "linux64",
            Platform::Win64 => "win64",
            Platform::Aarch64Linux => "aarch64-linux",
        }
    }

    /// The folder under `binaries/` in an FMU of `version`: the 2.0 names of [`Platform::folder`],
    /// or the FMI 3.0 platform tuples (`x86_64-linux`, `x86_64-windows`, `aarch64-linux`).
    pub fn folder_for(self, version: FmiVersion) -> &'static str {
        match (version, self) {
            (FmiVersion::Fmi2, _) => self.folder(),
            (FmiVersion::Fmi3, Platform::Linux64) => "x86_64-linux",
            (FmiVersion::Fmi3, Platform::Win64) => "x86_64-windows",
            (FmiVersion::Fmi3, Platform::Aarch64Linux) => "aarch64-linux",
        }
    }

    /// The file name extension of a shared library on this platform.
    pub fn library_extension(self) -> &'static str {
        match self {
            Platform::Win64 => "dll",
            Platform::Linux64 | Platform::Aarch64Linux => "so",
        }
    }

    /// `binaries/<folder>/<model_identifier>.<ext>`: the library's path in a 2.0 FMU.
    pub fn library_path(self, model_identifier: &str) -> String {
        self.library_path_for(FmiVersion::Fmi2, model_identifier)
    }

    /// The library's path in an FMU of `version` ([`Platform::folder_for`]).
    pub fn library_path_for(self, version: FmiVersion, model_identifier: &str) -> String {
        format!(
            "binaries/{}/{model_identifier}.{}",
            self.folder_for(version),
            self.library_extension()
        )
    }
}

impl fmt::Display for Platform {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.folder())
    }
}

impl FromStr for Platform {
    type Err = String;

    /// Parses a folder name (`linux64`, `win64`, `aarch64-linux`).
    fn from_str(s: &str) -> Result<Self, String> {
        Platform::ALL
            .into_iter()
            .find(|p| p.folder() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Platform::ALL.iter().map(|p| p.folder()).collect();
                format!("unknown platform '{s}' (one of: {})", names.join(", "))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folders_round_trip_and_paths() {
        for p in Platform::ALL {
            assert_eq!(p.folder().parse::<Platform>().unwrap(), p);
        }
        assert_eq!(Platform::Win64.library_path("m"), "binaries/win64/m.dll");
        assert_eq!(
            Platform::Aarch64Linux.library_path("m"),
            "binaries/aarch64-linux/m.so"
        );
        assert!(
            Platform::native().is_some(),
            "the platforms built and tested here"
        );
        let e = "arm64".parse::<Platform>().unwrap_err();
        assert!(e.contains("arm64") && e.contains("aarch64-linux"), "{e}");
    }
}
