//! The harnesses of the cargo-fuzz targets (fuzz_targets/*.rs call one function each), over the
//! three inputs a stranger controls:
//!
//! * [`config_check`]: a TOML configuration through what `modelfree check` and
//!   `modelfree model-description` run;
//! * [`config_instantiate`]: the same bytes as the `resources/config.toml` of an FMU, through
//!   `fmi2Instantiate` (with the GUID the configuration gives, so that accepted ones are built);
//! * [`fmu_state`]: a serialized FMU state through `fmi2DeSerializeFMUstate` and
//!   `fmi2SetFMUstate` on a live instance of the paper's 2×2 controller;
//! * [`fmi_calls`]: FMI call sequences with arbitrary arguments: the operations of the
//!   property-based fuzzer (tools/reliability/src/fuzz/), every decision drawn from libFuzzer's bytes.
//!
//! Beyond "no crash, no hang, no leak" (libFuzzer with AddressSanitizer and its leak checker),
//! each harness checks that a refused input leaves nothing behind: the instance (its serialized
//! state, byte for byte), the files (the resources directory, names and contents) and the
//! process (no panic, the same answer when the input is given again). A violation panics, which
//! libFuzzer records as a crash with the input that caused it.
//!
//! With `MODELFREE_FUZZ_STATS=1` each target prints its counters at exit (the report's figures).

use std::ffi::{c_char, CString};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, Once};

use fmi2_slave::model_description::ScalarType;
use fmi2_slave::sys;
use modelfree_core::controller::ControllerConfig;
use reliability::host::call;
use reliability::host::{file_uri, in_process_fns, Fixture, Fns, Recorder, FATAL, OK};

// ---- counters ----------------------------------------------------------------------------------

/// What the harnesses saw; printed at exit with `MODELFREE_FUZZ_STATS=1`.
#[derive(Clone, Copy)]
#[repr(usize)]
enum Count {
    Inputs,
    Accepted,
    Refused,
    /// Refusals after which the instance's serialized state was compared, byte for byte.
    InstanceUnchanged,
    /// Refusals after which the resources directory was compared, names and contents.
    FilesUnchanged,
    /// Inputs given a second time with the same answer.
    Repeated,
    /// Accepted inputs driven further (steps, reads) without an error.
    Driven,
    /// Real values read back as ±inf (reported, not a crash).
    InfiniteReads,
    N,
}

static COUNTS: [AtomicU64; Count::N as usize] = [const { AtomicU64::new(0) }; Count::N as usize];
const NAMES: [&str; Count::N as usize] = [
    "inputs",
    "accepted",
    "refused",
    "refusals with the instance compared unchanged",
    "refusals with the files compared unchanged",
    "inputs repeated with the same answer",
    "accepted inputs driven on",
    "reals read as +-inf",
];
static TARGET: Mutex<&str> = Mutex::new("");
/// Scratch directories to remove at exit.
static SCRATCH: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn bump(c: Count) {
    COUNTS[c as usize].fetch_add(1, Ordering::Relaxed);
}

extern "C" {
    fn atexit(f: extern "C" fn()) -> i32;
}

extern "C" fn at_exit() {
    if std::env::var_os("MODELFREE_FUZZ_STATS").is_some() {
        let target = *TARGET.lock().unwrap_or_else(|e| e.into_inner());
        let line: Vec<String> = NAMES
            .iter()
            .zip(&COUNTS)
            .map(|(n, c)| format!("{n} {}", c.load(Ordering::Relaxed)))
            .collect();
        eprintln!("modelfree-fuzz {target}: {}", line.join(", "));
    }
    for d in SCRATCH.lock().unwrap_or_else(|e| e.into_inner()).iter() {
        let _ = std::fs::remove_dir_all(d);
    }
}

fn start(target: &'static str) {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        *TARGET.lock().unwrap_or_else(|e| e.into_inner()) = target;
        // SAFETY: registers a plain extern "C" function with no arguments, as atexit expects.
        unsafe { atexit(at_exit) };
    });
    bump(Count::Inputs);
}

// ---- helpers -----------------------------------------------------------------------------------

/// The paper's 2×2 controller, in-process, made once per process (leaked: it lives as long as
/// the fuzzer; its scratch directory is removed at exit).
pub fn linear() -> &'static Fixture {
    thread_local! {
        static FX: &'static Fixture = {
            let text = include_str!("../../../examples/linear2x2.toml");
            let fx: &'static Fixture = Box::leak(Box::new(Fixture::in_process(text).expect("example is valid")));
            SCRATCH.lock().unwrap_or_else(|e| e.into_inner()).push(fx.dir.clone());
            fx
        };
    }
    FX.with(|f| *f)
}

/// Names and contents of every file under `dir`, sorted.
fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let bytes = std::fs::read(&p).unwrap_or_default();
                out.push((p, bytes));
            }
        }
    }
    out.sort();
    out
}

/// The serialized FMU state of a live instance (None if it cannot be taken in its state).
pub fn serialized(f: &Fns, c: sys::fmi2Component) -> Option<Vec<u8>> {
    let mut h: sys::fmi2FMUstate = std::ptr::null_mut();
    // SAFETY: `c` is a live instance; `h` is ours and freed before returning.
    unsafe {
        if call!(f.get_fmu_state)(c, &mut h) != OK {
            return None;
        }
        let mut size = 0usize;
        let mut out = None;
        if call!(f.serialized_fmu_state_size)(c, h, &mut size) == OK {
            let mut buf = vec![0u8; size];
            if call!(f.serialize_fmu_state)(c, h, buf.as_mut_ptr() as *mut sys::fmi2Byte, size)
                == OK
            {
                out = Some(buf);
            }
        }
        call!(f.free_fmu_state)(c, &mut h);
        out
    }
}

/// fmi2Instantiate (co-simulation, logging on) with these strings; NULL on refusal.
fn instantiate(f: &Fns, guid: &CString, uri: &CString, rec: &Recorder) -> sys::fmi2Component {
    let cb = rec.callbacks();
    // SAFETY: valid NUL-terminated strings and a callback table that outlive the call; the
    // recorder outlives the instance (callers free it first).
    unsafe {
        call!(f.instantiate)(
            c"fuzz".as_ptr() as *const c_char,
            sys::fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            uri.as_ptr(),
            &cb,
            0,
            1,
        )
    }
}

/// Initialise a live instance and take `steps` steps of `h` s, reading every Real after each;
/// counts ±inf reads. Panics on fmi2Fatal (a panic or a fatal error inside the FMU).
fn drive(f: &Fns, c: sys::fmi2Component, reals: &[u32], h: f64, steps: usize) -> bool {
    let mut out = vec![0.0; reals.len()];
    let mut t = 0.0;
    // SAFETY: `c` is a live instance; arrays are as long as the lengths passed.
    unsafe {
        let s = [
            call!(f.setup_experiment)(c, 0, 0.0, 0.0, 0, 0.0),
            call!(f.enter_initialization_mode)(c),
            call!(f.exit_initialization_mode)(c),
        ];
        assert!(
            !s.contains(&FATAL),
            "initialisation returned fmi2Fatal: {s:?}"
        );
        if s.iter().any(|&x| x != OK) {
            return false;
        }
        for _ in 0..steps {
            let s = call!(f.do_step)(c, t, h, 1);
            assert_ne!(s, FATAL, "fmi2DoStep returned fmi2Fatal");
            if s != OK {
                return false;
            }
            t += h;
            let s = call!(f.get_real)(c, reals.as_ptr(), reals.len(), out.as_mut_ptr());
            assert_ne!(s, FATAL, "fmi2GetReal returned fmi2Fatal");
            if out.iter().any(|v| v.is_infinite()) {
                bump(Count::InfiniteReads);
            }
        }
    }
    true
}

fn real_vrs(cfg: &ControllerConfig) -> Vec<u32> {
    modelfree_fmu::describe(cfg)
        .model
        .vars
        .table()
        .iter()
        .filter(|v| v.scalar_type == ScalarType::Real)
        .map(|v| v.value_reference)
        .collect()
}

// ---- the harnesses -----------------------------------------------------------------------------

/// What `modelfree check CONFIG.toml` prints (or its error), and the model description.
fn check_text(text: &str) -> Result<(String, String), String> {
    let cfg = ControllerConfig::from_toml(text).map_err(|e| {
        assert!(!e.key.is_empty(), "a refusal names no key: {e}");
        e.to_string()
    })?;
    let mut report = modelfree_fmu::settings_report(&cfg);
    report.push_str(&modelfree_fmu::describe(&cfg).guid);
    for r in modelfree_core::controller::stability::report(&cfg) {
        if let Some(w) = r.warning {
            report.push_str(&w);
        }
    }
    Ok((report, modelfree_fmu::model_description_xml(&cfg)))
}

/// A TOML configuration through the check path: parse, validate, settings report with the
/// stability margins, GUID, model description. A refusal names its key; the answer is the same
/// when asked twice (nothing was left behind in the process).
pub fn config_check(data: &[u8]) {
    start("config_check");
    // The CLI and the FMU read the file as UTF-8 text; other bytes are refused there.
    let Ok(text) = std::str::from_utf8(data) else {
        bump(Count::Refused);
        return;
    };
    let first = check_text(text);
    bump(if first.is_ok() {
        Count::Accepted
    } else {
        Count::Refused
    });
    // A second run on a fraction of the inputs (it doubles their cost).
    if data.len() % 8 == 0 {
        assert_eq!(
            first,
            check_text(text),
            "the same configuration answered differently"
        );
        bump(Count::Repeated);
    }
}

// The scratch resources directory of config_instantiate and its URI.
thread_local! {
    static DIR: (PathBuf, CString) = {
        let dir = std::env::temp_dir().join(format!("modelfree-fuzz-{}", std::process::id()));
        let res = dir.join("resources");
        std::fs::create_dir_all(&res).expect("scratch resources directory");
        SCRATCH.lock().unwrap_or_else(|e| e.into_inner()).push(dir);
        let uri = CString::new(file_uri(&res)).expect("no NUL");
        (res, uri)
    };
}

/// The bytes as `resources/config.toml` through fmi2Instantiate, with the GUID the
/// configuration gives when it is valid (a fixed one otherwise). The FMU accepts exactly what
/// the check path accepts; an accepted instance is initialised and stepped; a refusal leaves
/// the resources directory as it was.
pub fn config_instantiate(data: &[u8]) {
    start("config_instantiate");
    let (res, uri) = DIR.with(|d| d.clone());
    let path = res.join(modelfree_fmu::CONFIG_FILE);
    std::fs::write(&path, data).expect("write config.toml");
    let cfg = std::str::from_utf8(data)
        .ok()
        .and_then(|t| ControllerConfig::from_toml(t).ok());
    let guid = cfg.as_ref().map_or_else(
        || "{00000000-0000-0000-0000-000000000000}".to_string(),
        |c| modelfree_fmu::describe(c).guid,
    );
    let guid = CString::new(guid).expect("no NUL");
    let before = files(&res);
    let f = in_process_fns();
    let rec = Recorder::new();
    let c = instantiate(&f, &guid, &uri, &rec);
    assert_eq!(
        c.is_null(),
        cfg.is_none(),
        "fmi2Instantiate and the check path disagree (FMU log: {:?})",
        rec.all().iter().map(|r| &r.message).collect::<Vec<_>>()
    );
    match cfg {
        None => {
            bump(Count::Refused);
            assert!(
                rec.all()
                    .iter()
                    .any(|r| r.status != OK && r.message.contains("config.toml")),
                "a refused configuration without a log message naming config.toml"
            );
        }
        Some(cfg) => {
            bump(Count::Accepted);
            let h = match cfg.design_period() {
                ts if ts > 0.0 => ts,
                _ => 1e-3,
            };
            if drive(&f, c, &real_vrs(&cfg), h, 3) {
                bump(Count::Driven);
            }
            // SAFETY: `c` is live and freed once.
            unsafe { call!(f.free_instance)(c) };
        }
    }
    assert!(
        files(&res) == before,
        "fmi2Instantiate changed the resources directory"
    );
    bump(Count::FilesUnchanged);
}

/// A live instance of the paper's controller, initialised and stepped: its state is what a
/// blob tries to replace.
pub fn state_target(f: &Fns, fx: &Fixture, rec: &Recorder) -> sys::fmi2Component {
    let c = instantiate(f, &fx.guid, &fx.resources_uri, rec);
    assert!(!c.is_null(), "the example instantiates");
    let reals: Vec<u32> = fx
        .table
        .iter()
        .filter(|v| v.scalar_type == ScalarType::Real)
        .map(|v| v.value_reference)
        .collect();
    assert!(drive(f, c, &reals, 0.01, 2), "the example steps");
    c
}

// One instance for the process, brought back to the same stepped state before every input
// (through its own saved state, compared byte for byte), so that an input's outcome does
// not depend on the inputs before it.
// The fmu_state instance's logger: a static (not a leaked box), as the leak checker scans
// statics. Each input's messages are forgotten at its end (see fmu_state).
static STATE_REC: std::sync::OnceLock<Recorder> = std::sync::OnceLock::new();
thread_local! {
    static STATE_TARGET: (sys::fmi2Component, sys::fmi2FMUstate, Vec<u8>) = {
        let rec = STATE_REC.get_or_init(Recorder::new);
        let fx = linear();
        let c = state_target(&fx.fns, fx, rec);
        let mut base: sys::fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: `c` is live; `base` is ours (kept for the process).
        assert_eq!(unsafe { call!(fx.fns.get_fmu_state)(c, &mut base) }, OK);
        let bytes = serialized(&fx.fns, c).expect("a stepped instance serializes");
        (c, base, bytes)
    };
}

/// Make what the harnesses keep for the whole process (fixtures, the fmu_state instance, the
/// scratch directory) before the first input, so that the leak checker, which looks at each
/// input, does not count them (libFuzzer's init hook calls this).
pub fn init() {
    let _ = linear();
    STATE_TARGET.with(|_| ());
    DIR.with(|_| ());
}

/// The bytes as a serialized FMU state: fmi2DeSerializeFMUstate, then fmi2SetFMUstate on a live
/// instance. A refusal at either call leaves the instance's state byte for byte as it was; an
/// accepted state must let the instance step on.
pub fn fmu_state(data: &[u8]) {
    start("fmu_state");
    let fx = linear();
    let f = fx.fns;
    let (c, base, before) = STATE_TARGET.with(|t| (t.0, t.1, t.2.clone()));
    // SAFETY: `base` was taken from `c`.
    assert_eq!(
        unsafe { call!(f.set_fmu_state)(c, base) },
        OK,
        "the baseline state restores"
    );
    assert!(
        serialized(&f, c).as_deref() == Some(&before[..]),
        "the baseline state restores exactly"
    );
    let mut h: sys::fmi2FMUstate = std::ptr::null_mut();
    // SAFETY: `c` is live; `data` is a readable buffer of `data.len()` bytes; `h` is ours.
    let s = unsafe {
        call!(f.deserialize_fmu_state)(c, data.as_ptr() as *const sys::fmi2Byte, data.len(), &mut h)
    };
    assert_ne!(s, FATAL, "fmi2DeSerializeFMUstate returned fmi2Fatal");
    let accepted = s == OK && {
        assert!(
            !h.is_null(),
            "fmi2DeSerializeFMUstate returned OK and no state"
        );
        // SAFETY: `h` was made by this instance's fmi2DeSerializeFMUstate.
        let s = unsafe { call!(f.set_fmu_state)(c, h) };
        assert_ne!(s, FATAL, "fmi2SetFMUstate returned fmi2Fatal");
        s == OK
    };
    if accepted {
        bump(Count::Accepted);
        let reals: Vec<u32> = fx
            .table
            .iter()
            .filter(|v| v.scalar_type == ScalarType::Real)
            .map(|v| v.value_reference)
            .collect();
        let mut out = vec![0.0; reals.len()];
        assert!(
            serialized(&f, c).is_some(),
            "an accepted state cannot be serialized again"
        );
        // SAFETY: live instance, arrays as long as the lengths passed.
        unsafe {
            // Wherever the restored state allows a step, it must not fail fatally.
            for t in [0.0, 0.02, 1.0] {
                let s = call!(f.do_step)(c, t, 0.01, 1);
                assert_ne!(
                    s, FATAL,
                    "fmi2DoStep after an accepted state returned fmi2Fatal"
                );
            }
            let s = call!(f.get_real)(c, reals.as_ptr(), reals.len(), out.as_mut_ptr());
            assert_ne!(
                s, FATAL,
                "fmi2GetReal after an accepted state returned fmi2Fatal"
            );
        }
        bump(Count::Driven);
    } else {
        bump(Count::Refused);
        let after = serialized(&f, c).expect("the instance still serializes");
        assert!(after == before, "a refused FMU state changed the instance");
        bump(Count::InstanceUnchanged);
    }
    if !h.is_null() {
        // SAFETY: `h` belongs to `c`; freed once.
        unsafe { call!(f.free_fmu_state)(c, &mut h) };
    }
    // Forget this input's log messages (a refused state logs its reason). Kept, they grew with
    // every input: reachable, so no leak, but more allocations than frees in each input, which
    // makes libFuzzer run the leak checker's whole-heap scan after every input (66 executions
    // per second instead of 2,300).
    if let Some(rec) = STATE_REC.get() {
        rec.clear();
    }
}

/// One FMI call sequence of the property-based fuzzer with every decision drawn from the bytes
/// (reliability::rng::Rng::from_bytes): legal and hostile calls, each refusal checked to change
/// nothing (serialized state before and after, and a replay without the refused calls that must
/// agree bit for bit). A finding of the fuzzer is a crash here.
pub fn fmi_calls(data: &[u8]) {
    start("fmi_calls");
    let opts = reliability::fuzz::Options {
        sequences: 1,
        only: Some(0),
        max_ops: 60,
        tape: Some(data.to_vec()),
        // libFuzzer's -timeout watches for hangs.
        call_timeout: std::time::Duration::ZERO,
        ..Default::default()
    };
    let s = reliability::fuzz::run(linear(), &opts);
    for f in &s.findings {
        panic!("fuzzer finding: {}\n{}", f.what, f.trace.join("\n"));
    }
    // Counted in calls: refused ones, and the rest; a replay per sequence.
    COUNTS[Count::Refused as usize].fetch_add(s.refusals, Ordering::Relaxed);
    COUNTS[Count::Accepted as usize]
        .fetch_add(s.calls.saturating_sub(s.refusals), Ordering::Relaxed);
    COUNTS[Count::Repeated as usize].fetch_add(s.replays, Ordering::Relaxed);
}
