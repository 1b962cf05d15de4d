//! A co-simulation master's view of one FMU of FMI 2.0 or 3.0: extracted, described, its
//! library loaded and its functions resolved once ([`crate::Instance`]s free themselves).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use libloading::Library;
use model_description::{FmiVersion, Platform};

use crate::description::{ModelDescription, ScalarType};
use crate::fns::Fns;
use crate::fns3::Fns3;
use crate::instance::Instance;

/// `file:///...` URI of an absolute directory (percent-encoded by the url crate).
pub fn file_uri(dir: &Path) -> String {
    let abs = std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf());
    url::Url::from_directory_path(&abs)
        .map(|u| u.as_str().trim_end_matches('/').to_string())
        .unwrap_or_else(|()| format!("file://{}", abs.display()))
}

/// Why an FMU could not be loaded: a category a host can act on (e.g. an exit code) and the
/// one-line message naming the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoadErrorKind {
    /// The file is missing or is not a ZIP archive.
    Archive,
    /// modelDescription.xml is missing or invalid.
    Description,
    /// The FMU has no co-simulation interface.
    ModelExchangeOnly,
    /// The FMU carries no binary for the platform this host runs on.
    NoBinary,
    /// The binary would not load, or lacks a function a master calls.
    Library,
}

/// An FMU that could not be loaded.
#[derive(Clone, Debug)]
pub struct LoadError {
    /// What went wrong.
    pub kind: LoadErrorKind,
    /// One line naming the file and the cause.
    pub message: String,
}

impl LoadError {
    fn new(kind: LoadErrorKind, message: impl Into<String>) -> LoadError {
        LoadError {
            kind,
            message: message.into(),
        }
    }
}

impl std::fmt::Display for LoadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for LoadError {}

impl From<LoadError> for String {
    fn from(e: LoadError) -> String {
        e.message
    }
}

/// What a host tells the user who runs a binary exported by PyPI's `pythonfmu`: it does not link
/// libpython (a Python host such as fmpy has it loaded already), so a native host must preload
/// it. The command finds the library of the `python3` on the PATH.
pub const PRELOAD_LIBPYTHON: &str = "LD_PRELOAD=$(python3 -c 'import sysconfig as s; print(s.get_config_var(\"LIBDIR\") + \"/\" + s.get_config_var(\"LDLIBRARY\"))')";

/// The one-line message for a binary `so` that would not load (`error`: the loader's), with
/// the cure where the loader names one: a symbol of the Python C API left undefined (`Py...`,
/// `_Py...`) means a binary that expects libpython in the process.
pub fn library_error(so: &Path, error: &str) -> String {
    // dlerror names the file already.
    let shown = format!("{}: ", so.display());
    let error = error.strip_prefix(&shown).unwrap_or(error);
    let python = error
        .split("undefined symbol: ")
        .skip(1)
        .any(|sym| sym.starts_with("Py") || sym.starts_with("_Py"));
    if python {
        format!(
            "{shown}{error}: the binary needs libpython, which it does not link (pythonfmu exports \
             expect a Python host): run the command again with libpython preloaded, \
             {PRELOAD_LIBPYTHON} <command>"
        )
    } else {
        format!("{shown}{error}")
    }
}

/// An extracted and loaded FMU.
pub struct Fmu {
    /// Where it was extracted.
    pub dir: PathBuf,
    /// `modelIdentifier` of the co-simulation interface.
    pub model_identifier: String,
    /// `guid` of a 2.0 modelDescription.xml, `instantiationToken` of a 3.0 one.
    pub guid: String,
    /// The standard it speaks.
    pub version: FmiVersion,
    /// Its model description.
    pub description: ModelDescription,
    /// Its FMI 2.0 functions, resolved once (valid while `self` lives; all `None` for a 3.0
    /// FMU).
    pub fns: Fns,
    /// Its FMI 3.0 functions (`None` for a 2.0 FMU).
    pub fns3: Option<Fns3>,
    /// The loaded library (kept alive with the table).
    _lib: Library,
    remove_dir: bool,
}

static EXTRACTED: AtomicUsize = AtomicUsize::new(0);

impl Fmu {
    /// Extract `fmu` into a fresh temporary directory (removed on drop) and load it.
    pub fn load(fmu: &Path) -> Result<Fmu, LoadError> {
        let n = EXTRACTED.fetch_add(1, Ordering::Relaxed);
        let stem = fmu
            .file_stem()
            .map(|s| s.to_string_lossy())
            .unwrap_or_default();
        let dir = std::env::temp_dir().join(format!("fmi-host-{}-{n}-{stem}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        if let Err(e) = crate::archive::extract(fmu, &dir) {
            let _ = std::fs::remove_dir_all(&dir);
            return Err(LoadError::new(LoadErrorKind::Archive, e.to_string()));
        }
        match Fmu::load_dir(&dir) {
            Ok(mut f) => {
                f.remove_dir = true;
                Ok(f)
            }
            Err(e) => {
                let _ = std::fs::remove_dir_all(&dir);
                Err(LoadError::new(e.kind, format!("{}: {e}", fmu.display())))
            }
        }
    }

    /// Load an already extracted FMU (the directory is left in place).
    pub fn load_dir(dir: &Path) -> Result<Fmu, LoadError> {
        let description = ModelDescription::read(dir)
            .map_err(|e| LoadError::new(LoadErrorKind::Description, e))?;
        let id = description
            .co_simulation_id()
            .map_err(|e| LoadError::new(LoadErrorKind::ModelExchangeOnly, e))?
            .to_string();
        let Some(platform) = Platform::native() else {
            return Err(LoadError::new(
                LoadErrorKind::NoBinary,
                format!(
                    "{}: this host ({} {}) is not one of modelfree's platforms ({})",
                    dir.display(),
                    std::env::consts::OS,
                    std::env::consts::ARCH,
                    Platform::ALL.map(Platform::folder).join(", ")
                ),
            ));
        };
        let version = description.fmi_version;
        let so = dir.join(platform.library_path_for(version, &id));
        let platform = platform.folder_for(version);
        if !so.is_file() {
            let mut present: Vec<String> = std::fs::read_dir(dir.join("binaries"))
                .map(|d| {
                    d.filter_map(|e| e.ok())
                        .map(|e| e.file_name().to_string_lossy().into_owned())
                        .collect()
                })
                .unwrap_or_default();
            present.sort();
            return Err(LoadError::new(
                LoadErrorKind::NoBinary,
                format!(
                    "no binary for this platform: binaries/{platform}/ has no {id} library (the FMU carries: {})",
                    if present.is_empty() { "none".to_string() } else { present.join(", ") }
                ),
            ));
        }
        // SAFETY: loading a library runs its initialisers; an FMU's binary is code the user
        // chose to run, and FMI forbids initialisers with side effects on the host.
        let lib = unsafe { Library::new(&so) }.map_err(|e| {
            LoadError::new(LoadErrorKind::Library, library_error(&so, &e.to_string()))
        })?;
        // SAFETY: an FMI co-simulation library exports its standard's signatures; the tables
        // live in `Fmu` beside the library.
        let fns = unsafe { Fns::from_library_lenient(&lib) };
        let fns3 = (version == FmiVersion::Fmi3)
            // SAFETY: as above.
            .then(|| unsafe { Fns3::from_library_lenient(&lib) });
        let missing = match &fns3 {
            Some(f3) => f3.missing(),
            None => fns.missing(),
        };
        if let Some(name) = missing {
            return Err(LoadError::new(
                LoadErrorKind::Library,
                format!("{}: does not export {name}", so.display()),
            ));
        }
        Ok(Fmu {
            dir: dir.to_path_buf(),
            model_identifier: id,
            guid: description.guid.clone(),
            version,
            description,
            fns,
            fns3,
            _lib: lib,
            remove_dir: false,
        })
    }

    /// Value reference of a variable, or an error naming it.
    pub fn try_vr(&self, name: &str) -> Result<u32, String> {
        self.description
            .variable(name)
            .map(|v| v.value_reference)
            .ok_or_else(|| format!("{}: no variable {name}", self.model_identifier))
    }

    /// Value reference of a variable (panics if there is none: for benchmarks and tests).
    pub fn vr(&self, name: &str) -> u32 {
        self.try_vr(name).unwrap_or_else(|e| panic!("{e}"))
    }

    /// Value references of several variables.
    pub fn vrs<S: AsRef<str>>(&self, names: &[S]) -> Vec<u32> {
        names.iter().map(|n| self.vr(n.as_ref())).collect()
    }

    /// Instantiate (co-simulation, logging off), set up at t = 0 (no stop time), set `start`
    /// values (Real, or Integer when the variable is one) in initialization mode, and exit it.
    pub fn instance(&self, name: &str, start: &[(&str, f64)]) -> Result<Instance<'_>, String> {
        let mut inst = Instance::instantiate(self, name)?;
        let check = |what: &str, status: u32| {
            if status == crate::OK {
                Ok(())
            } else {
                Err(format!(
                    "{}: {what} returned status {status}",
                    self.model_identifier
                ))
            }
        };
        check(
            self.function_name("fmi2SetupExperiment"),
            inst.setup_experiment(0.0, None),
        )?;
        check(
            self.function_name("fmi2EnterInitializationMode"),
            inst.enter_initialization_mode(),
        )?;
        for (n, v) in start {
            let var = self
                .description
                .variable(n)
                .ok_or_else(|| format!("{}: no variable {n}", self.model_identifier))?;
            let vr = [var.value_reference];
            let st = if var.scalar_type == ScalarType::Integer {
                inst.set_integer(&vr, &[*v as i32])
            } else {
                inst.set_real(&vr, &[*v])
            };
            check(n, st)?;
        }
        check(
            self.function_name("fmi2ExitInitializationMode"),
            inst.exit_initialization_mode(),
        )?;
        Ok(inst)
    }

    /// The name of the function that stands for FMI 2.0 call `fmi2` in this FMU's standard
    /// (`fmi2GetReal` is `fmi3GetFloat64` in a 3.0 FMU), for messages.
    pub fn function_name(&self, fmi2: &'static str) -> &'static str {
        match self.version {
            FmiVersion::Fmi2 => fmi2,
            FmiVersion::Fmi3 => Fns3::name_for(fmi2).unwrap_or(fmi2),
        }
    }

    /// The name of a status value in this FMU's standard (`fmi2OK`, `fmi3Discard`).
    pub fn status_name(&self, s: u32) -> &'static str {
        crate::status_name(self.version, s)
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        if self.remove_dir {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_uris_are_percent_encoded() {
        assert_eq!(file_uri(Path::new("/tmp/a b/r")), "file:///tmp/a%20b/r");
        assert_eq!(file_uri(Path::new("/tmp/x%y")), "file:///tmp/x%25y");
    }

    #[test]
    fn an_undefined_python_symbol_names_the_cure() {
        let so = Path::new("/x/binaries/linux64/FirstOrder.so");
        let e = library_error(
            so,
            "/x/binaries/linux64/FirstOrder.so: undefined symbol: _Py_NoneStruct",
        );
        // The file named once, then the loader's words, then the cure, on one line.
        assert!(
            e.starts_with("/x/binaries/linux64/FirstOrder.so: undefined symbol: _Py_NoneStruct: the binary needs libpython"),
            "{e}"
        );
        assert!(
            e.ends_with(&format!("preloaded, {PRELOAD_LIBPYTHON} <command>")),
            "{e}"
        );
        assert!(!e.contains('\n'));
        let e = library_error(so, "undefined symbol: PyLong_FromLong");
        assert!(e.contains("LD_PRELOAD="), "{e}");
        // Other failures are reported as the loader says them, without the advice.
        for other in [
            "undefined symbol: cblas_dgemm",
            "cannot open shared object file: No such file or directory",
            "libfoo_Py.so: wrong ELF class: ELFCLASS32",
        ] {
            let e = format!("/x/binaries/linux64/FirstOrder.so: {other}");
            assert_eq!(library_error(so, &e), e);
            assert_eq!(library_error(so, other), e);
        }
    }

    /// A real binary with an undefined `_Py_NoneStruct` (what a pythonfmu export refers to),
    /// compiled here with the C compiler this crate's build uses, fails to load with the cure.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_binary_that_expects_libpython_fails_to_load_with_the_cure() {
        let d = std::env::temp_dir().join(format!("fmi-host-nopython-{}", std::process::id()));
        let bin = d
            .join("binaries")
            .join(Platform::native().unwrap().folder());
        std::fs::create_dir_all(&bin).unwrap();
        std::fs::write(
            d.join("modelDescription.xml"),
            r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{g}"><CoSimulation modelIdentifier="m"/><ModelVariables/><ModelStructure/></fmiModelDescription>"#,
        )
        .unwrap();
        let c = d.join("m.c");
        std::fs::write(
            &c,
            "extern int _Py_NoneStruct;\nint *fmi2_none(void) { return &_Py_NoneStruct; }\n",
        )
        .unwrap();
        let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
        let built = std::process::Command::new(cc)
            .args(["-shared", "-fPIC", "-o"])
            .arg(bin.join("m.so"))
            .arg(&c)
            .status()
            .expect("a C compiler (the build of this crate needs one)");
        assert!(built.success());
        let e = Fmu::load_dir(&d).err().expect("libpython is not loaded");
        assert_eq!(e.kind, LoadErrorKind::Library);
        assert!(
            e.message.contains("undefined symbol: _Py_NoneStruct"),
            "{}",
            e.message
        );
        assert!(e.message.contains(PRELOAD_LIBPYTHON), "{}", e.message);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_missing_platform_binary_is_named() {
        let d = std::env::temp_dir().join(format!("fmi-host-noplat-{}", std::process::id()));
        std::fs::create_dir_all(d.join("binaries/win64")).unwrap();
        std::fs::write(
            d.join("modelDescription.xml"),
            r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{g}"><CoSimulation modelIdentifier="m"/><ModelVariables/><ModelStructure/></fmiModelDescription>"#,
        )
        .unwrap();
        let e = Fmu::load_dir(&d)
            .err()
            .expect("no binary for this platform");
        assert_eq!(e.kind, LoadErrorKind::NoBinary);
        let e = e.to_string();
        assert!(
            e.contains(&format!(
                "binaries/{}/",
                Platform::native().unwrap().folder()
            )),
            "{e}"
        );
        assert!(e.contains("carries: win64"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
