//! A minimal FMI 2.0 co-simulation host on `libloading`: extract the FMU, load
//! `binaries/linux64/<modelIdentifier>.so`, resolve the functions once, and call them through
//! plain function pointers (what any C master does), so that a benchmark cycle measures the FMU
//! and not the host.

use std::collections::HashMap;
use std::ffi::{c_char, CString};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use fmi2_slave::sys;
use libloading::Library;

type InstantiateFn = unsafe extern "C" fn(
    sys::fmi2String,
    sys::fmi2Type,
    sys::fmi2String,
    sys::fmi2String,
    *const sys::fmi2CallbackFunctions,
    sys::fmi2Boolean,
    sys::fmi2Boolean,
) -> sys::fmi2Component;
type FreeFn = unsafe extern "C" fn(sys::fmi2Component);
type SetupFn = unsafe extern "C" fn(
    sys::fmi2Component,
    sys::fmi2Boolean,
    f64,
    f64,
    sys::fmi2Boolean,
    f64,
) -> sys::fmi2Status;
type ComponentFn = unsafe extern "C" fn(sys::fmi2Component) -> sys::fmi2Status;
type SetRealFn = unsafe extern "C" fn(
    sys::fmi2Component,
    *const sys::fmi2ValueReference,
    usize,
    *const f64,
) -> sys::fmi2Status;
type GetRealFn = unsafe extern "C" fn(
    sys::fmi2Component,
    *const sys::fmi2ValueReference,
    usize,
    *mut f64,
) -> sys::fmi2Status;
type SetIntegerFn = unsafe extern "C" fn(
    sys::fmi2Component,
    *const sys::fmi2ValueReference,
    usize,
    *const i32,
) -> sys::fmi2Status;
type DoStepFn =
    unsafe extern "C" fn(sys::fmi2Component, f64, f64, sys::fmi2Boolean) -> sys::fmi2Status;
/// fmi2GetFMUstate and fmi2FreeFMUstate.
type StatePtrFn =
    unsafe extern "C" fn(sys::fmi2Component, *mut sys::fmi2FMUstate) -> sys::fmi2Status;
type SetStateFn = unsafe extern "C" fn(sys::fmi2Component, sys::fmi2FMUstate) -> sys::fmi2Status;

/// The FMU-state functions (absent from the C pass-through, which has no state to save).
#[derive(Clone, Copy)]
struct StateApi {
    get: StatePtrFn,
    set: SetStateFn,
    free: StatePtrFn,
}

/// The FMI functions a co-simulation master needs, resolved once.
#[derive(Clone, Copy)]
struct Api {
    instantiate: InstantiateFn,
    free_instance: FreeFn,
    setup_experiment: SetupFn,
    enter_initialization_mode: ComponentFn,
    exit_initialization_mode: ComponentFn,
    terminate: ComponentFn,
    set_real: SetRealFn,
    get_real: GetRealFn,
    set_integer: SetIntegerFn,
    do_step: DoStepFn,
    state: Option<StateApi>,
}

/// An extracted and loaded FMU.
pub struct Fmu {
    /// Where it was extracted.
    pub dir: PathBuf,
    /// `modelIdentifier` of the co-simulation interface.
    pub model_identifier: String,
    /// `guid` of modelDescription.xml.
    pub guid: String,
    vars: Variables,
    api: Api,
    _lib: Library,
    remove_dir: bool,
}

static EXTRACTED: AtomicUsize = AtomicUsize::new(0);

fn attr<'a>(element: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = element.find(&key)? + key.len();
    let len = element[start..].find('"')?;
    Some(&element[start..start + len])
}

/// (name → (value reference, type element)) of every ScalarVariable, plus guid and
/// modelIdentifier, from modelDescription.xml text.
type Variables = HashMap<String, (u32, String)>;

fn parse_model_description(xml: &str) -> Result<(String, String, Variables), String> {
    let root = xml
        .find("<fmiModelDescription")
        .map(|i| &xml[i..])
        .ok_or("no <fmiModelDescription>")?;
    let guid = attr(&root[..root.find('>').unwrap_or(root.len())], "guid")
        .ok_or("no guid")?
        .to_string();
    let cs = xml.find("<CoSimulation").ok_or("not a co-simulation FMU")?;
    let cs = &xml[cs..cs + xml[cs..].find('>').unwrap_or(0)];
    let id = attr(cs, "modelIdentifier")
        .ok_or("no modelIdentifier")?
        .to_string();
    let mut vars = HashMap::new();
    for chunk in xml.split("<ScalarVariable").skip(1) {
        let body = &chunk[..chunk.find("</ScalarVariable>").unwrap_or(chunk.len())];
        let head = &body[..body.find('>').unwrap_or(body.len())];
        let name = attr(head, "name").ok_or("ScalarVariable without name")?;
        let vr: u32 = attr(head, "valueReference")
            .ok_or("ScalarVariable without valueReference")?
            .parse()
            .map_err(|e| format!("valueReference of {name}: {e}"))?;
        let ty = ["Real", "Integer", "Boolean", "String", "Enumeration"]
            .into_iter()
            .find(|t| body.contains(&format!("<{t}")))
            .unwrap_or("?");
        vars.insert(name.to_string(), (vr, ty.to_string()));
    }
    Ok((guid, id, vars))
}

/// `file:///...` URI of an absolute directory, percent-encoding everything but unreserved
/// characters and `/`.
pub fn file_uri(path: &Path) -> String {
    let mut s = String::from("file://");
    for b in path.to_string_lossy().bytes() {
        if b.is_ascii_alphanumeric() || b"-._~/".contains(&b) {
            s.push(b as char);
        } else {
            s.push_str(&format!("%{b:02X}"));
        }
    }
    s
}

impl Fmu {
    /// Extract `fmu` into a fresh temporary directory (removed on drop) and load it.
    pub fn load(fmu: &Path) -> Result<Fmu, String> {
        let n = EXTRACTED.fetch_add(1, Ordering::Relaxed);
        let stem = fmu
            .file_stem()
            .map(|s| s.to_string_lossy())
            .unwrap_or_default();
        let dir =
            std::env::temp_dir().join(format!("modelfree-bench-{}-{n}-{stem}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        fmi_host::archive::extract(fmu, &dir).map_err(|e| format!("{}: {e}", fmu.display()))?;
        let mut f = Fmu::load_dir(&dir)?;
        f.remove_dir = true;
        Ok(f)
    }

    /// Load an already extracted FMU.
    pub fn load_dir(dir: &Path) -> Result<Fmu, String> {
        let xml = std::fs::read_to_string(dir.join("modelDescription.xml"))
            .map_err(|e| format!("{}: {e}", dir.display()))?;
        let (guid, model_identifier, vars) = parse_model_description(&xml)?;
        let so = dir.join(format!("binaries/linux64/{model_identifier}.so"));
        // SAFETY: loading the FMU's shared library runs its initialisers; the FMUs benchmarked
        // here are this project's own Rust cdylibs, whose initialisers are Rust's defaults.
        let lib = unsafe { Library::new(&so) }.map_err(|e| format!("{}: {e}", so.display()))?;
        macro_rules! sym {
            ($name:literal) => {
                // SAFETY: the symbol is the FMI 2.0 function of that name, whose C type is the
                // one declared above (checked against the standard's typedefs in fmi2-slave).
                *unsafe { lib.get(concat!($name, "\0").as_bytes()) }
                    .map_err(|e| format!("{}: {}: {e}", so.display(), $name))?
            };
        }
        let api = Api {
            instantiate: sym!("fmi2Instantiate"),
            free_instance: sym!("fmi2FreeInstance"),
            setup_experiment: sym!("fmi2SetupExperiment"),
            enter_initialization_mode: sym!("fmi2EnterInitializationMode"),
            exit_initialization_mode: sym!("fmi2ExitInitializationMode"),
            terminate: sym!("fmi2Terminate"),
            set_real: sym!("fmi2SetReal"),
            get_real: sym!("fmi2GetReal"),
            set_integer: sym!("fmi2SetInteger"),
            do_step: sym!("fmi2DoStep"),
            state: (|| -> Result<StateApi, String> {
                Ok(StateApi {
                    get: sym!("fmi2GetFMUstate"),
                    set: sym!("fmi2SetFMUstate"),
                    free: sym!("fmi2FreeFMUstate"),
                })
            })()
            .ok(),
        };
        Ok(Fmu {
            dir: dir.to_path_buf(),
            model_identifier,
            guid,
            vars,
            api,
            _lib: lib,
            remove_dir: false,
        })
    }

    /// Value reference of a variable.
    pub fn vr(&self, name: &str) -> u32 {
        self.vars
            .get(name)
            .unwrap_or_else(|| panic!("{}: no variable {name}", self.model_identifier))
            .0
    }

    /// Value references of several variables.
    pub fn vrs(&self, names: &[&str]) -> Vec<u32> {
        names.iter().map(|n| self.vr(n)).collect()
    }

    /// Instantiate, set up at t = 0 (no stop time), set `start` values (Real, or Integer when
    /// the variable is one) in initialization mode, and exit initialization mode.
    pub fn instance(&self, name: &str, start: &[(&str, f64)]) -> Result<Instance<'_>, String> {
        let inst = Instance::instantiate(self, name)?;
        inst.check("fmi2SetupExperiment", unsafe {
            // SAFETY: live instance.
            (self.api.setup_experiment)(inst.c, 0, 0.0, 0.0, 0, 0.0)
        })?;
        inst.check("fmi2EnterInitializationMode", unsafe {
            // SAFETY: live instance.
            (self.api.enter_initialization_mode)(inst.c)
        })?;
        for (n, v) in start {
            let (vr, ty) = self
                .vars
                .get(*n)
                .ok_or_else(|| format!("no variable {n}"))?;
            let st = if ty == "Integer" {
                let x = *v as i32;
                // SAFETY: one value reference, one value.
                unsafe { (self.api.set_integer)(inst.c, vr, 1, &x) }
            } else {
                // SAFETY: one value reference, one value.
                unsafe { (self.api.set_real)(inst.c, vr, 1, v) }
            };
            inst.check(n, st)?;
        }
        inst.check("fmi2ExitInitializationMode", unsafe {
            // SAFETY: live instance.
            (self.api.exit_initialization_mode)(inst.c)
        })?;
        Ok(inst)
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        if self.remove_dir {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// One instance of an [`Fmu`], freed on drop.
pub struct Instance<'a> {
    fmu: &'a Fmu,
    c: sys::fmi2Component,
    _name: CString,
    _guid: CString,
    _uri: CString,
    _callbacks: Box<sys::fmi2CallbackFunctions>,
    /// The state of [`Instance::save_state`] (null until then).
    saved: sys::fmi2FMUstate,
}

impl<'a> Instance<'a> {
    fn instantiate(fmu: &'a Fmu, name: &str) -> Result<Instance<'a>, String> {
        let name = CString::new(name).map_err(|e| e.to_string())?;
        let guid = CString::new(fmu.guid.as_str()).map_err(|e| e.to_string())?;
        let uri = CString::new(file_uri(&fmu.dir.join("resources"))).map_err(|e| e.to_string())?;
        let callbacks = Box::new(sys::fmi2CallbackFunctions {
            logger: Some(fmi_sys::fmi2::logger::callback_logger_handler),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        });
        // SAFETY: NUL-terminated strings and a callback struct that outlive the instance.
        let c = unsafe {
            (fmu.api.instantiate)(
                name.as_ptr(),
                sys::fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                uri.as_ptr() as *const c_char,
                &*callbacks,
                0,
                0,
            )
        };
        if c.is_null() {
            return Err(format!(
                "{}: fmi2Instantiate returned NULL",
                fmu.model_identifier
            ));
        }
        Ok(Instance {
            fmu,
            c,
            _name: name,
            _guid: guid,
            _uri: uri,
            _callbacks: callbacks,
            saved: std::ptr::null_mut(),
        })
    }

    fn check(&self, what: &str, status: sys::fmi2Status) -> Result<(), String> {
        if status == sys::fmi2Status_fmi2OK {
            Ok(())
        } else {
            Err(format!(
                "{}: {what} returned status {status}",
                self.fmu.model_identifier
            ))
        }
    }

    /// fmi2SetReal.
    #[inline]
    pub fn set_real(&mut self, vr: &[u32], v: &[f64]) -> sys::fmi2Status {
        debug_assert_eq!(vr.len(), v.len());
        // SAFETY: live instance, arrays of the stated length.
        unsafe { (self.fmu.api.set_real)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }

    /// fmi2GetReal.
    #[inline]
    pub fn get_real(&mut self, vr: &[u32], out: &mut [f64]) -> sys::fmi2Status {
        debug_assert_eq!(vr.len(), out.len());
        // SAFETY: live instance, arrays of the stated length.
        unsafe { (self.fmu.api.get_real)(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) }
    }

    /// fmi2DoStep (noSetFMUStatePriorToCurrentPoint = true).
    #[inline]
    pub fn do_step(&mut self, t: f64, h: f64) -> sys::fmi2Status {
        // SAFETY: live instance.
        unsafe { (self.fmu.api.do_step)(self.c, t, h, 1) }
    }

    fn state_api(&self) -> StateApi {
        self.fmu
            .api
            .state
            .unwrap_or_else(|| panic!("{}: no fmi2GetFMUstate", self.fmu.model_identifier))
    }

    /// fmi2GetFMUstate into the instance's one saved state (allocated by the first call,
    /// overwritten by the next ones, freed with the instance), panicking unless fmi2OK.
    pub fn save_state(&mut self) {
        // SAFETY: live instance; `saved` is null or a state this instance returned.
        let s = unsafe { (self.state_api().get)(self.c, &mut self.saved) };
        assert_eq!(s, 0, "fmi2GetFMUstate returned {s}");
    }

    /// fmi2SetFMUstate of the state saved by [`Instance::save_state`], panicking unless fmi2OK.
    pub fn restore_state(&mut self) {
        assert!(!self.saved.is_null(), "no state saved");
        // SAFETY: live instance and a state it returned, not yet freed.
        let s = unsafe { (self.state_api().set)(self.c, self.saved) };
        assert_eq!(s, 0, "fmi2SetFMUstate returned {s}");
    }

    /// fmi2SetReal that panics unless it returns fmi2OK.
    #[inline]
    pub fn set(&mut self, vr: &[u32], v: &[f64]) {
        let s = self.set_real(vr, v);
        assert_eq!(s, 0, "fmi2SetReal returned {s}");
    }

    /// fmi2GetReal that panics unless it returns fmi2OK.
    #[inline]
    pub fn get(&mut self, vr: &[u32], out: &mut [f64]) {
        let s = self.get_real(vr, out);
        assert_eq!(s, 0, "fmi2GetReal returned {s}");
    }

    /// fmi2DoStep that panics unless it returns fmi2OK.
    #[inline]
    pub fn step(&mut self, t: f64, h: f64) {
        let s = self.do_step(t, h);
        assert_eq!(s, 0, "fmi2DoStep({t}, {h}) returned {s}");
    }
}

impl Drop for Instance<'_> {
    fn drop(&mut self) {
        if let (false, Some(api)) = (self.saved.is_null(), self.fmu.api.state) {
            // SAFETY: live instance and the state it returned, freed once, before the instance.
            unsafe { (api.free)(self.c, &mut self.saved) };
        }
        // SAFETY: live instance, freed exactly once.
        unsafe {
            (self.fmu.api.terminate)(self.c);
            (self.fmu.api.free_instance)(self.c);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_variables_and_uri() {
        let xml = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{abc}">
  <CoSimulation modelIdentifier="lib_m" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="y[1]" valueReference="0" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="3" causality="parameter"><Integer start="0"/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#;
        let (guid, id, vars) = parse_model_description(xml).unwrap();
        assert_eq!(guid, "{abc}");
        assert_eq!(id, "lib_m");
        assert_eq!(vars["y[1]"], (0, "Real".to_string()));
        assert_eq!(vars["mode"], (3, "Integer".to_string()));
        assert_eq!(file_uri(Path::new("/tmp/a b/r")), "file:///tmp/a%20b/r");
    }
}
