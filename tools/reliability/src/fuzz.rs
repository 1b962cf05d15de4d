//! Property-based fuzzer over the FMI 2.0 C API of the controller FMU.
//!
//! Each *sequence* (its own seed, derived from the run seed and the sequence number) drives one
//! instance with a mix of
//! * **legal calls**, generated from a shadow of the FMI state machine (state, time, stop time):
//!   inputs and tunables with sane values, steps, output reads, FMU-state save/restore and
//!   serialisation round trips, terminate/reset; and
//! * **hostile calls**: any function in any state with random arguments — unknown or wrong-type
//!   value references, NULL arrays with non-zero lengths, NaN/inf/huge/subnormal values, bad
//!   times and step sizes, foreign instance and state pointers, NULL out-pointers, undersized
//!   buffers, corrupted/truncated/extended/random/crafted (checksum recomputed) state blobs,
//!   unknown or non-UTF-8 log categories, bad fmi2Instantiate arguments.
//!
//! Properties checked:
//! 1. no call panics into `fmi2Fatal` and none crashes or hangs (a watchdog aborts the process
//!    with the call on stderr if one takes longer than [`Options::call_timeout`]);
//! 2. every status other than fmi2OK on a live instance comes with at least one log message
//!    of status > OK naming the function, passed through a `"%s"` format;
//! 3. a *refused* call (the layer's "`<function>: <problem> (state <S>)`", or any fmi2Error
//!    of a call that does not change the state machine) changes nothing: at the end a fresh
//!    instance is driven by the same sequence without the refused calls and every output of
//!    every call (statuses, all values read, every serialized FMU state) must be bit-identical;
//! 4. memory: everything is freed at the end of each sequence (the caller measures heap/RSS).
//!
//! Reproduce one sequence: `reliability fuzz --seed S --only N --trace`.

use std::ffi::{c_char, c_void, CString};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use fmi2_slave::fmustate::{self, checksum, HEADER_LEN, TRAILER_LEN};
use fmi2_slave::model_description::{Causality, ScalarType, Variability};
use fmi2_slave::sys;

use crate::host::{Fixture, Recorder, DISCARD, ERROR, FATAL, OK, WARNING};
use crate::rng::Rng;
use fmi_host::call;

/// Run settings.
#[derive(Clone, Debug)]
pub struct Options {
    /// Number of sequences.
    pub sequences: u64,
    /// Run seed (sequence k uses a seed derived from this and k).
    pub seed: u64,
    /// Calls per sequence (before the final checkpoint), at most.
    pub max_ops: usize,
    /// Probability that a call is hostile.
    pub hostile: f64,
    /// Also use values that make a single call cost a lot (windows of 1e6 taps, steps of
    /// 1e6 s or more): off for the bounded run, see the report.
    pub expensive: bool,
    /// Run only this sequence number (for reproducing a finding).
    pub only: Option<u64>,
    /// Print every call of every sequence to stderr.
    pub trace: bool,
    /// A call taking longer than this aborts the process (a hang); zero: no watchdog (the
    /// caller has its own).
    pub call_timeout: Duration,
    /// Draw every decision of the sequences from these bytes first ([`Rng::from_bytes`]):
    /// how a coverage-guided fuzzer (tools/fuzz/) drives this generator.
    pub tape: Option<Vec<u8>>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            sequences: 1000,
            seed: 1,
            max_ops: 80,
            hostile: 0.35,
            expensive: false,
            only: None,
            trace: false,
            call_timeout: Duration::from_secs(20),
            tape: None,
        }
    }
}

/// A property violation.
#[derive(Clone, Debug)]
pub struct Finding {
    pub sequence: u64,
    pub what: String,
    /// The last calls before the violation.
    pub trace: Vec<String>,
}

/// Figures of a run.
#[derive(Clone, Debug, Default)]
pub struct Stats {
    pub sequences: u64,
    /// FMI calls made (fuzzed instances, replays, instantiations).
    pub calls: u64,
    pub hostile_calls: u64,
    pub legal_calls: u64,
    /// Calls per returned status (OK, Warning, Discard, Error, Fatal, Pending/other).
    pub by_status: [u64; 6],
    /// Calls classified as refusals (dropped from the replay).
    pub refusals: u64,
    /// Model failures kept in the replay (e.g. too many NaN samples in a row).
    pub model_failures: u64,
    pub instantiations_refused: u64,
    pub blobs_refused: u64,
    pub blobs_accepted_crafted: u64,
    pub replays: u64,
    pub replayed_calls: u64,
    /// f64/i32/byte values compared bit for bit between fuzzed and replay instances.
    pub values_compared: u64,
    /// Refused fmi2GetReal/GetInteger calls that took the pending sample first (benign).
    pub refused_reads_that_sampled: u64,
    pub findings: Vec<Finding>,
}

impl Stats {
    fn add(&mut self, o: &Stats) {
        self.sequences += o.sequences;
        self.calls += o.calls;
        self.hostile_calls += o.hostile_calls;
        self.legal_calls += o.legal_calls;
        for i in 0..6 {
            self.by_status[i] += o.by_status[i];
        }
        self.refusals += o.refusals;
        self.model_failures += o.model_failures;
        self.instantiations_refused += o.instantiations_refused;
        self.blobs_refused += o.blobs_refused;
        self.blobs_accepted_crafted += o.blobs_accepted_crafted;
        self.replays += o.replays;
        self.replayed_calls += o.replayed_calls;
        self.values_compared += o.values_compared;
        self.refused_reads_that_sampled += o.refused_reads_that_sampled;
        self.findings.extend(o.findings.iter().cloned());
    }

    /// One-paragraph summary.
    pub fn summary(&self) -> String {
        format!(
            "{} sequences, {} FMI calls ({} legal, {} hostile; by status OK {} / Warning {} / Discard {} / Error {} / Fatal {}), {} refusals (all logged unless listed), {} model failures, {} instantiations refused, {} state blobs refused, {} crafted blobs accepted, {} replays ({} calls, {} values compared bit for bit), {} refused reads that took the pending sample first, {} findings",
            self.sequences,
            self.calls,
            self.legal_calls,
            self.hostile_calls,
            self.by_status[0],
            self.by_status[1],
            self.by_status[2],
            self.by_status[3],
            self.by_status[4],
            self.refusals,
            self.model_failures,
            self.instantiations_refused,
            self.blobs_refused,
            self.blobs_accepted_crafted,
            self.replays,
            self.replayed_calls,
            self.values_compared,
            self.refused_reads_that_sampled,
            self.findings.len()
        )
    }
}

// ---- operations ------------------------------------------------------------------------------

/// A pointer argument: NULL, or an array (always at least as long as the length passed).
#[derive(Clone, Debug)]
enum Ptr<T> {
    Null,
    Arr(Vec<T>),
}

impl<T> Ptr<T> {
    fn ptr(&self) -> *const T {
        match self {
            Ptr::Null => std::ptr::null(),
            Ptr::Arr(v) => v.as_ptr(),
        }
    }
}

/// What a state-handle argument points to.
#[derive(Clone, Copy, Debug)]
enum Handle {
    Slot(usize),
    Null,
    /// A readable buffer that is not an FMU state.
    Foreign,
}

/// Functions called on a foreign (non-instance) or NULL component pointer.
const FOREIGN_FUNCS: usize = 12;

#[derive(Clone, Debug)]
enum Op {
    SetDebugLogging {
        on: bool,
        n: usize,
        cats: Ptr<Option<Vec<u8>>>,
    },
    Setup {
        tol_def: i32,
        tol: f64,
        start: f64,
        stop_def: i32,
        stop: f64,
    },
    EnterInit,
    ExitInit,
    Terminate,
    Reset,
    GetReal {
        vrs: Ptr<u32>,
        n: usize,
        out: bool,
    },
    GetInteger {
        vrs: Ptr<u32>,
        n: usize,
        out: bool,
    },
    GetBoolean {
        vrs: Ptr<u32>,
        n: usize,
        out: bool,
    },
    GetString {
        vrs: Ptr<u32>,
        n: usize,
        out: bool,
    },
    SetReal {
        vrs: Ptr<u32>,
        n: usize,
        vals: Ptr<f64>,
    },
    SetInteger {
        vrs: Ptr<u32>,
        n: usize,
        vals: Ptr<i32>,
    },
    SetBoolean {
        vrs: Ptr<u32>,
        n: usize,
        vals: Ptr<i32>,
    },
    SetString {
        vrs: Ptr<u32>,
        n: usize,
        vals: Ptr<Option<Vec<u8>>>,
    },
    DoStep {
        t: f64,
        h: f64,
        nsp: i32,
    },
    CancelStep,
    /// kind of status function (0 GetStatus .. 4 GetStringStatus), status kind, NULL value?
    Status {
        func: u8,
        kind: u32,
        null_value: bool,
    },
    /// 0 directional derivative, 1 set input derivatives, 2 get output derivatives.
    Unsupported {
        func: u8,
        n: usize,
    },
    GetState {
        out: Handle,
        null_ptr: bool,
    },
    SetState(Handle),
    FreeState {
        h: Handle,
        null_ptr: bool,
    },
    /// SerializedFMUstateSize then SerializeFMUstate into a buffer of size + `delta` bytes
    /// (or a NULL buffer, or a NULL size pointer).
    Serialize {
        h: Handle,
        delta: i64,
        null_buf: bool,
        null_size: bool,
    },
    Deserialize {
        bytes: Vec<u8>,
        null_data: bool,
        null_state: bool,
        slot: usize,
        crafted: bool,
    },
    /// A function called with a foreign or NULL component pointer.
    Foreign {
        func: u8,
        null: bool,
    },
    /// fmi2Instantiate with one bad argument (0..9); a returned instance is freed at once.
    BadInstantiate {
        which: u8,
    },
}

/// What a call returned: its status and every value it produced, as bits.
#[derive(Clone, Debug, PartialEq)]
struct Outcome {
    status: u32,
    values: Vec<u64>,
}

/// A state-table shadow of the instance (what the legal generator needs).
#[derive(Clone, Copy, Debug, PartialEq)]
enum St {
    Instantiated,
    Init,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
    Fatal,
}

#[derive(Clone, Copy, Debug)]
struct Shadow {
    st: St,
    time: f64,
    stop: Option<f64>,
    set_up: bool,
    /// Inputs may hold NaN measurements: bad samples can make a step fail (model failure).
    risky: bool,
}

impl Shadow {
    fn new() -> Shadow {
        Shadow {
            st: St::Instantiated,
            time: 0.0,
            stop: None,
            set_up: false,
            risky: false,
        }
    }

    /// The shadow of a state blob of the fixture's FMU, read through the layer's decoder.
    fn from_blob(b: &[u8], fx: &Fixture) -> Option<Shadow> {
        use fmi2_slave::state::State as L;
        let (l, _) = fmustate::decode(b, fmustate::fnv1a64(fx.guid.as_bytes())).ok()?;
        let st = match l.state {
            L::Instantiated => St::Instantiated,
            L::InitializationMode => St::Init,
            L::StepComplete => St::StepComplete,
            L::StepFailed => St::StepFailed,
            L::Terminated => St::Terminated,
            L::Error => St::Error,
            _ => return None,
        };
        Some(Shadow {
            st,
            time: l.time,
            stop: l.stop_time,
            set_up: l.experiment_set_up,
            risky: true,
        })
    }
}

const SLOTS: usize = 3;

/// Buffers that stand in for foreign pointers (zeroed, far larger than any of our structs).
struct Junk {
    buf: Vec<u64>,
}

impl Junk {
    fn new(rng: &mut Rng) -> Junk {
        let mut buf = vec![0u64; 1024];
        for w in buf.iter_mut().skip(8) {
            *w = rng.next_u64();
        }
        Junk { buf }
    }
    fn ptr(&mut self) -> *mut c_void {
        self.buf.as_mut_ptr() as *mut c_void
    }
}

/// One live instance and its FMU-state slots.
struct Env<'a> {
    fx: &'a Fixture,
    rec: Recorder,
    c: sys::fmi2Component,
    slots: [sys::fmi2FMUstate; SLOTS],
    slot_shadow: [Option<Shadow>; SLOTS],
    junk: Junk,
}

fn bits_f(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn cstrings(v: &[Option<Vec<u8>>]) -> (Vec<Option<CString>>, Vec<*const c_char>) {
    let owned: Vec<Option<CString>> = v
        .iter()
        .map(|o| {
            o.as_ref()
                .map(|b| CString::new(b.clone()).unwrap_or_else(|_| c"nul".to_owned()))
        })
        .collect();
    let ptrs = owned
        .iter()
        .map(|o| o.as_ref().map_or(std::ptr::null(), |c| c.as_ptr()))
        .collect();
    (owned, ptrs)
}

impl<'a> Env<'a> {
    fn new(fx: &'a Fixture, name: &CString, logging_on: bool, junk: Junk) -> Env<'a> {
        let rec = Recorder::new();
        let cb = rec.callbacks();
        // SAFETY: valid arguments for the duration of the call.
        let c = unsafe {
            call!(fx.fns.instantiate)(
                name.as_ptr(),
                sys::fmi2Type_fmi2CoSimulation,
                fx.guid.as_ptr(),
                fx.resources_uri.as_ptr(),
                &cb,
                0,
                logging_on as i32,
            )
        };
        Env {
            fx,
            rec,
            c,
            slots: [std::ptr::null_mut(); SLOTS],
            slot_shadow: [None; SLOTS],
            junk,
        }
    }

    fn handle(&mut self, h: Handle) -> sys::fmi2FMUstate {
        match h {
            Handle::Slot(i) => self.slots[i],
            Handle::Null => std::ptr::null_mut(),
            Handle::Foreign => self.junk.ptr(),
        }
    }

    /// Execute one call. Every pointer passed is either NULL, a live object of ours, a junk
    /// buffer, or an array at least as long as the length passed.
    fn exec(&mut self, op: &Op, shadow: &Shadow) -> Outcome {
        let f = self.fx.fns;
        let c = self.c;
        let mut values = Vec::new();
        // SAFETY (whole block): see the function comment; `c` is live (never freed before the
        // end of the sequence).
        let status = unsafe {
            match op {
                Op::SetDebugLogging { on, n, cats } => match cats {
                    Ptr::Null => call!(f.set_debug_logging)(c, *on as i32, *n, std::ptr::null()),
                    Ptr::Arr(v) => {
                        let (_owned, ptrs) = cstrings(v);
                        call!(f.set_debug_logging)(c, *on as i32, *n, ptrs.as_ptr())
                    }
                },
                Op::Setup {
                    tol_def,
                    tol,
                    start,
                    stop_def,
                    stop,
                } => call!(f.setup_experiment)(c, *tol_def, *tol, *start, *stop_def, *stop),
                Op::EnterInit => call!(f.enter_initialization_mode)(c),
                Op::ExitInit => call!(f.exit_initialization_mode)(c),
                Op::Terminate => call!(f.terminate)(c),
                Op::Reset => call!(f.reset)(c),
                Op::GetReal { vrs, n, out } => {
                    let mut buf = vec![f64::from_bits(0x7ff4_dead_beef_0001); *n.min(&64)];
                    let p = if *out {
                        buf.as_mut_ptr()
                    } else {
                        std::ptr::null_mut()
                    };
                    let s = call!(f.get_real)(c, vrs.ptr(), *n, p);
                    if s == OK {
                        values = bits_f(&buf);
                    }
                    s
                }
                Op::GetInteger { vrs, n, out } | Op::GetBoolean { vrs, n, out } => {
                    let mut buf = vec![-7_777_777i32; *n.min(&64)];
                    let p = if *out {
                        buf.as_mut_ptr()
                    } else {
                        std::ptr::null_mut()
                    };
                    let s = if matches!(op, Op::GetInteger { .. }) {
                        call!(f.get_integer)(c, vrs.ptr(), *n, p)
                    } else {
                        call!(f.get_boolean)(c, vrs.ptr(), *n, p)
                    };
                    if s == OK {
                        values = buf.iter().map(|&x| x as u32 as u64).collect();
                    }
                    s
                }
                Op::GetString { vrs, n, out } => {
                    let mut buf = vec![std::ptr::null::<c_char>(); *n.min(&64)];
                    let p = if *out {
                        buf.as_mut_ptr()
                    } else {
                        std::ptr::null_mut()
                    };
                    call!(f.get_string)(c, vrs.ptr(), *n, p)
                }
                Op::SetReal { vrs, n, vals } => call!(f.set_real)(c, vrs.ptr(), *n, vals.ptr()),
                Op::SetInteger { vrs, n, vals } => {
                    call!(f.set_integer)(c, vrs.ptr(), *n, vals.ptr())
                }
                Op::SetBoolean { vrs, n, vals } => {
                    call!(f.set_boolean)(c, vrs.ptr(), *n, vals.ptr())
                }
                Op::SetString { vrs, n, vals } => match vals {
                    Ptr::Null => call!(f.set_string)(c, vrs.ptr(), *n, std::ptr::null()),
                    Ptr::Arr(v) => {
                        let (_owned, ptrs) = cstrings(v);
                        call!(f.set_string)(c, vrs.ptr(), *n, ptrs.as_ptr())
                    }
                },
                Op::DoStep { t, h, nsp } => call!(f.do_step)(c, *t, *h, *nsp),
                Op::CancelStep => call!(f.cancel_step)(c),
                Op::Status {
                    func,
                    kind,
                    null_value,
                } => {
                    let mut word = [0u64; 2];
                    let p = if *null_value {
                        std::ptr::null_mut()
                    } else {
                        word.as_mut_ptr() as *mut c_void
                    };
                    let s = match func {
                        0 => call!(f.get_status)(c, *kind, p as *mut sys::fmi2Status),
                        1 => call!(f.get_real_status)(c, *kind, p as *mut f64),
                        2 => call!(f.get_integer_status)(c, *kind, p as *mut i32),
                        3 => call!(f.get_boolean_status)(c, *kind, p as *mut i32),
                        _ => call!(f.get_string_status)(c, *kind, p as *mut sys::fmi2String),
                    };
                    if s == OK && *func != 4 {
                        values.push(word[0]);
                    }
                    s
                }
                Op::Unsupported { func, n } => {
                    let vr = [0u32; 8];
                    let mut d = [0f64; 8];
                    let ord = [1i32; 8];
                    let n = *n.min(&8);
                    match func {
                        0 => call!(f.get_directional_derivative)(
                            c,
                            vr.as_ptr(),
                            n,
                            vr.as_ptr(),
                            n,
                            d.as_ptr(),
                            d.as_mut_ptr(),
                        ),
                        1 => call!(f.set_real_input_derivatives)(
                            c,
                            vr.as_ptr(),
                            n,
                            ord.as_ptr(),
                            d.as_ptr(),
                        ),
                        _ => call!(f.get_real_output_derivatives)(
                            c,
                            vr.as_ptr(),
                            n,
                            ord.as_ptr(),
                            d.as_mut_ptr(),
                        ),
                    }
                }
                Op::GetState { out, null_ptr } => {
                    if *null_ptr {
                        call!(f.get_fmu_state)(c, std::ptr::null_mut())
                    } else {
                        match out {
                            Handle::Slot(i) => {
                                let s = call!(f.get_fmu_state)(c, &mut self.slots[*i]);
                                if s == OK {
                                    self.slot_shadow[*i] = Some(*shadow);
                                }
                                s
                            }
                            Handle::Null => {
                                // Not used by the generator (a slot is always given).
                                ERROR
                            }
                            Handle::Foreign => {
                                let mut p = self.junk.ptr();
                                call!(f.get_fmu_state)(c, &mut p)
                            }
                        }
                    }
                }
                Op::SetState(h) => {
                    let p = self.handle(*h);
                    call!(f.set_fmu_state)(c, p)
                }
                Op::FreeState { h, null_ptr } => {
                    if *null_ptr {
                        call!(f.free_fmu_state)(c, std::ptr::null_mut())
                    } else {
                        match h {
                            Handle::Slot(i) => {
                                let s = call!(f.free_fmu_state)(c, &mut self.slots[*i]);
                                if s == OK {
                                    self.slot_shadow[*i] = None;
                                }
                                s
                            }
                            Handle::Null => {
                                let mut p: sys::fmi2FMUstate = std::ptr::null_mut();
                                call!(f.free_fmu_state)(c, &mut p)
                            }
                            Handle::Foreign => {
                                let mut p = self.junk.ptr();
                                call!(f.free_fmu_state)(c, &mut p)
                            }
                        }
                    }
                }
                Op::Serialize {
                    h,
                    delta,
                    null_buf,
                    null_size,
                } => {
                    let p = self.handle(*h);
                    let mut size = 0usize;
                    let sp = if *null_size {
                        std::ptr::null_mut()
                    } else {
                        &mut size as *mut usize
                    };
                    let s = call!(f.serialized_fmu_state_size)(c, p, sp);
                    values.push(s as u64);
                    if s != OK {
                        s
                    } else {
                        values.push(size as u64);
                        let want = (size as i64 + delta).max(0) as usize;
                        let mut buf = vec![0u8; want];
                        let bp = if *null_buf {
                            std::ptr::null_mut()
                        } else {
                            buf.as_mut_ptr() as *mut sys::fmi2Byte
                        };
                        let s2 = call!(f.serialize_fmu_state)(c, p, bp, want);
                        if s2 == OK {
                            values.extend(buf[..size.min(want)].iter().map(|&b| b as u64));
                        }
                        s2
                    }
                }
                Op::Deserialize {
                    bytes,
                    null_data,
                    null_state,
                    slot,
                    ..
                } => {
                    let mut fresh: sys::fmi2FMUstate = self.junk.ptr();
                    let dp = if *null_data {
                        std::ptr::null()
                    } else {
                        bytes.as_ptr() as *const sys::fmi2Byte
                    };
                    let stp = if *null_state {
                        std::ptr::null_mut()
                    } else {
                        &mut fresh as *mut sys::fmi2FMUstate
                    };
                    let s = call!(f.deserialize_fmu_state)(c, dp, bytes.len(), stp);
                    if s == OK && !*null_state {
                        if !self.slots[*slot].is_null() {
                            let s2 = call!(f.free_fmu_state)(c, &mut self.slots[*slot]);
                            values.push(s2 as u64);
                        }
                        self.slots[*slot] = fresh;
                        self.slot_shadow[*slot] = Shadow::from_blob(bytes, self.fx);
                    }
                    s
                }
                Op::Foreign { func, null } => {
                    let fc = if *null {
                        std::ptr::null_mut()
                    } else {
                        self.junk.ptr()
                    };
                    foreign_call(&f, fc, *func)
                }
                Op::BadInstantiate { which } => self.bad_instantiate(*which),
            }
        };
        Outcome { status, values }
    }

    /// fmi2Instantiate with one bad argument. Returns OK if it (wrongly or rightly) gave an
    /// instance — which is then freed — and ERROR if it returned NULL.
    ///
    /// # Safety
    /// Only valid pointers or NULL are passed.
    unsafe fn bad_instantiate(&mut self, which: u8) -> u32 {
        let f = self.fx.fns;
        let name = c"bad-instantiate";
        let mut cb = self.rec.callbacks();
        let wrong_guid = c"{00000000-0000-0000-0000-000000000000}";
        let (mut n, mut ty, mut g, mut r) = (
            name.as_ptr(),
            sys::fmi2Type_fmi2CoSimulation,
            self.fx.guid.as_ptr(),
            self.fx.resources_uri.as_ptr(),
        );
        let mut null_callbacks = false;
        let empty_dir = crate::scratch_dir("empty-res");
        let empty_uri = CString::new(crate::host::file_uri(&empty_dir)).expect("no NUL");
        match which {
            0 => n = std::ptr::null(),
            1 => n = c"   ".as_ptr(),
            2 => ty = sys::fmi2Type_fmi2ModelExchange,
            3 => ty = 7,
            4 => g = std::ptr::null(),
            5 => g = wrong_guid.as_ptr(),
            6 => r = std::ptr::null(),
            7 => r = c"http://example.invalid/resources".as_ptr(),
            8 => r = c"file:///no/such/dir%zz".as_ptr(),
            9 => r = empty_uri.as_ptr(),
            10 => null_callbacks = true,
            _ => cb.logger = None,
        }
        let cbp: *const sys::fmi2CallbackFunctions = if null_callbacks {
            std::ptr::null()
        } else {
            &cb
        };
        let inst = unsafe { call!(f.instantiate)(n, ty, g, r, cbp, 0, 0) };
        let _ = std::fs::remove_dir_all(&empty_dir);
        if inst.is_null() {
            ERROR
        } else {
            unsafe { call!(f.free_instance)(inst) };
            OK
        }
    }

    /// The instance's complete serialized FMU state, through a private handle (GetFMUstate
    /// and SerializeFMUstate have no side effects); None where the state table forbids it.
    fn snapshot(&mut self) -> Option<Vec<u8>> {
        let f = self.fx.fns;
        let mut h: sys::fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: live instance; `h` is ours and freed before returning.
        unsafe {
            if call!(f.get_fmu_state)(self.c, &mut h) != OK {
                return None;
            }
            let mut size = 0usize;
            let mut out = None;
            if call!(f.serialized_fmu_state_size)(self.c, h, &mut size) == OK {
                let mut buf = vec![0u8; size];
                if call!(f.serialize_fmu_state)(
                    self.c,
                    h,
                    buf.as_mut_ptr() as *mut sys::fmi2Byte,
                    size,
                ) == OK
                {
                    out = Some(buf);
                }
            }
            call!(f.free_fmu_state)(self.c, &mut h);
            out
        }
    }

    /// Free every FMU state and the instance.
    fn free_all(&mut self, stats: &mut Stats) {
        if self.c.is_null() {
            return;
        }
        let f = self.fx.fns;
        for i in 0..SLOTS {
            if !self.slots[i].is_null() {
                // SAFETY: a live state of this instance.
                let s = unsafe { call!(f.free_fmu_state)(self.c, &mut self.slots[i]) };
                stats.calls += 1;
                if s != OK {
                    // Only possible in state Fatal (the state table allows nothing but
                    // fmi2FreeInstance there): the state object leaks; reported as a finding
                    // by the Fatal check already.
                    self.slots[i] = std::ptr::null_mut();
                }
            }
        }
        // SAFETY: live instance, freed once.
        unsafe { call!(f.free_instance)(self.c) };
        stats.calls += 1;
        self.c = std::ptr::null_mut();
    }
}

/// One of [`FOREIGN_FUNCS`] functions on a bogus component.
///
/// # Safety
/// `c` is NULL or a readable junk buffer; every other pointer is valid.
unsafe fn foreign_call(f: &crate::host::Fns, c: sys::fmi2Component, func: u8) -> u32 {
    let vr = [0u32; 2];
    let mut d = [0f64; 2];
    let mut st: sys::fmi2FMUstate = std::ptr::null_mut();
    unsafe {
        match func {
            0 => call!(f.setup_experiment)(c, 0, 0.0, 0.0, 0, 0.0),
            1 => call!(f.enter_initialization_mode)(c),
            2 => call!(f.exit_initialization_mode)(c),
            3 => call!(f.get_real)(c, vr.as_ptr(), 2, d.as_mut_ptr()),
            4 => call!(f.set_real)(c, vr.as_ptr(), 2, d.as_ptr()),
            5 => call!(f.do_step)(c, 0.0, 0.01, 1),
            6 => call!(f.get_fmu_state)(c, &mut st),
            7 => call!(f.terminate)(c),
            8 => call!(f.reset)(c),
            9 => call!(f.set_debug_logging)(c, 1, 0, std::ptr::null()),
            10 => {
                call!(f.free_instance)(c);
                ERROR
            }
            _ => call!(f.cancel_step)(c),
        }
    }
}

fn op_name(op: &Op) -> &'static str {
    match op {
        Op::SetDebugLogging { .. } => "fmi2SetDebugLogging",
        Op::Setup { .. } => "fmi2SetupExperiment",
        Op::EnterInit => "fmi2EnterInitializationMode",
        Op::ExitInit => "fmi2ExitInitializationMode",
        Op::Terminate => "fmi2Terminate",
        Op::Reset => "fmi2Reset",
        Op::GetReal { .. } => "fmi2GetReal",
        Op::GetInteger { .. } => "fmi2GetInteger",
        Op::GetBoolean { .. } => "fmi2GetBoolean",
        Op::GetString { .. } => "fmi2GetString",
        Op::SetReal { .. } => "fmi2SetReal",
        Op::SetInteger { .. } => "fmi2SetInteger",
        Op::SetBoolean { .. } => "fmi2SetBoolean",
        Op::SetString { .. } => "fmi2SetString",
        Op::DoStep { .. } => "fmi2DoStep",
        Op::CancelStep => "fmi2CancelStep",
        Op::Status { func, .. } => match func {
            0 => "fmi2GetStatus",
            1 => "fmi2GetRealStatus",
            2 => "fmi2GetIntegerStatus",
            3 => "fmi2GetBooleanStatus",
            _ => "fmi2GetStringStatus",
        },
        Op::Unsupported { func, .. } => match func {
            0 => "fmi2GetDirectionalDerivative",
            1 => "fmi2SetRealInputDerivatives",
            _ => "fmi2GetRealOutputDerivatives",
        },
        Op::GetState { .. } => "fmi2GetFMUstate",
        Op::SetState(_) => "fmi2SetFMUstate",
        Op::FreeState { .. } => "fmi2FreeFMUstate",
        // Either of the two calls may have refused.
        Op::Serialize { .. } => "fmi2Serialize",
        Op::Deserialize { .. } => "fmi2DeSerializeFMUstate",
        Op::Foreign { .. } => "(foreign component)",
        Op::BadInstantiate { .. } => "fmi2Instantiate",
    }
}

/// Calls that move the state machine when the model fails (the layer's `state_changing`).
fn state_changing(op: &Op) -> bool {
    matches!(
        op,
        Op::Setup { .. }
            | Op::EnterInit
            | Op::ExitInit
            | Op::Terminate
            | Op::Reset
            | Op::DoStep { .. }
    )
}

fn short(op: &Op) -> String {
    let mut s = format!("{op:?}");
    if s.len() > 300 {
        let mut cut = 300;
        while !s.is_char_boundary(cut) {
            cut -= 1;
        }
        s.truncate(cut);
        s.push_str("...");
    }
    s
}

// ---- generation ------------------------------------------------------------------------------

/// What the generator knows about the variables.
struct Vars {
    real_all: Vec<u32>,
    real_outputs: Vec<u32>,
    y: Vec<u32>,
    inputs_other: Vec<u32>,
    tunables: Vec<(u32, String)>,
    fixed: Vec<(u32, String)>,
    int_all: Vec<u32>,
    mode: Option<u32>,
    bool_all: Vec<u32>,
    string_all: Vec<u32>,
    max_vr: u32,
    m: usize,
}

impl Vars {
    fn new(fx: &Fixture) -> Vars {
        let mut v = Vars {
            real_all: vec![],
            real_outputs: vec![],
            y: vec![],
            inputs_other: vec![],
            tunables: vec![],
            fixed: vec![],
            int_all: vec![],
            mode: None,
            bool_all: vec![],
            string_all: vec![],
            max_vr: 0,
            m: fx.config.m(),
        };
        for var in fx.table.iter() {
            let vr = var.value_reference;
            v.max_vr = v.max_vr.max(vr);
            match var.scalar_type {
                ScalarType::Real => {
                    v.real_all.push(vr);
                    match var.causality {
                        Causality::Output => v.real_outputs.push(vr),
                        Causality::Input if var.name.starts_with("y[") => v.y.push(vr),
                        Causality::Input => v.inputs_other.push(vr),
                        Causality::Parameter if var.variability == Variability::Tunable => {
                            v.tunables.push((vr, var.name.clone()))
                        }
                        Causality::Parameter => v.fixed.push((vr, var.name.clone())),
                        _ => {}
                    }
                }
                ScalarType::Integer => {
                    v.int_all.push(vr);
                    if var.name == "mode" {
                        v.mode = Some(vr);
                    }
                }
                ScalarType::Boolean => v.bool_all.push(vr),
                ScalarType::String => v.string_all.push(vr),
            }
        }
        v
    }
}

const SPECIAL: [f64; 22] = [
    f64::NAN,
    -f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    0.0,
    -0.0,
    1e-300,
    -1e-300,
    5e-324,
    f64::MAX,
    f64::MIN,
    1e300,
    -1e300,
    1e20,
    -1e20,
    1.0,
    -1.0,
    0.01,
    0.1,
    10.0,
    1e6,
    9007199254740992.0,
];

struct Gen {
    rng: Rng,
    opts: Options,
    /// y random walk.
    y: Vec<f64>,
    /// Blobs serialized so far (for deserialisation and corruption).
    blobs: Vec<Vec<u8>>,
    /// The GUID hash the layer puts in the fixture's blobs.
    guid_hash: u64,
}

impl Gen {
    fn any_f64(&mut self) -> f64 {
        match self.rng.below(4) {
            0 | 1 => *self.rng.pick(&SPECIAL),
            2 => self.rng.normal() * 10f64.powi(self.rng.below(13) as i32 - 6),
            _ => f64::from_bits(self.rng.next_u64()),
        }
    }

    /// A value for a structural parameter (window, sample_period): hostile but affordable
    /// unless `expensive`.
    fn structural(&mut self, is_window: bool) -> f64 {
        if self.opts.expensive && self.rng.chance(0.3) {
            return *self
                .rng
                .pick(&[1e4, 1e5, 1e300, f64::MAX, 1e-7, 1e-300, 5e-324]);
        }
        if is_window {
            *self.rng.pick(&[
                f64::NAN,
                f64::INFINITY,
                -1.0,
                0.0,
                1e-9,
                0.005,
                0.01,
                0.03,
                0.2,
                1.0,
                5.0,
            ])
        } else {
            *self.rng.pick(&[
                f64::NAN,
                f64::INFINITY,
                -1.0,
                0.0,
                -0.0,
                1e-3,
                0.005,
                0.01,
                0.02,
                0.05,
                1.0,
            ])
        }
    }

    fn vr_any(&mut self, v: &Vars) -> u32 {
        match self.rng.below(6) {
            0 => v.max_vr + 1 + self.rng.below(5) as u32,
            1 => *self.rng.pick(&[u32::MAX, u32::MAX - 1, 1 << 31, 1000]),
            2 if !v.int_all.is_empty() => *self.rng.pick(&v.int_all),
            _ => self.rng.below(v.max_vr as usize + 1) as u32,
        }
    }

    /// A length and (vr array, value array presence) with the safety invariant: a non-NULL
    /// array is at least as long as the length passed; huge lengths only with NULL vr.
    fn lens(&mut self) -> (usize, bool, bool) {
        let r = self.rng.below(10);
        match r {
            0 => (usize::MAX, false, self.rng.chance(0.5)),
            1 => (1 << 62, false, false),
            2 => (self.rng.below(4) + 1, false, true),
            3 => (self.rng.below(4) + 1, true, false),
            4 => (0, self.rng.chance(0.5), self.rng.chance(0.5)),
            _ => (self.rng.below(6) + 1, true, true),
        }
    }

    fn vr_array(&mut self, v: &Vars, n: usize, present: bool, pool: &[u32]) -> Ptr<u32> {
        if !present {
            return Ptr::Null;
        }
        let n = n.min(64);
        Ptr::Arr(
            (0..n)
                .map(|_| {
                    if !pool.is_empty() && self.rng.chance(0.6) {
                        *self.rng.pick(pool)
                    } else {
                        self.vr_any(v)
                    }
                })
                .collect(),
        )
    }

    fn hostile(&mut self, v: &Vars, sh: &Shadow) -> Op {
        match self.rng.below(26) {
            0 => {
                let cats = [
                    "logStatusWarning",
                    "logStatusError",
                    "logCalls",
                    "logAll",
                    "logController",
                    "nonsense",
                    "",
                ];
                let n = self.rng.below(4);
                let arr = if self.rng.chance(0.1) && n > 0 {
                    Ptr::Null
                } else {
                    Ptr::Arr(
                        (0..n)
                            .map(|_| match self.rng.below(8) {
                                0 => None,
                                1 => Some(vec![0xff, 0xfe, b'x']),
                                _ => Some(self.rng.pick(&cats).as_bytes().to_vec()),
                            })
                            .collect(),
                    )
                };
                Op::SetDebugLogging {
                    on: self.rng.chance(0.5),
                    n,
                    cats: arr,
                }
            }
            1 => Op::Setup {
                tol_def: *self.rng.pick(&[0, 1, 2, -1]),
                tol: self.any_f64(),
                start: if self.rng.chance(0.5) {
                    self.rng.range(-10.0, 10.0)
                } else {
                    self.any_f64()
                },
                stop_def: *self.rng.pick(&[0, 1, 5]),
                stop: self.any_f64(),
            },
            2 => Op::EnterInit,
            3 => Op::ExitInit,
            4 => Op::Terminate,
            5 => Op::Reset,
            6 | 7 => {
                let (n, a, b) = self.lens();
                let pool = v.real_all.clone();
                Op::GetReal {
                    vrs: self.vr_array(v, n, a, &pool),
                    n,
                    out: b,
                }
            }
            8 => {
                let (n, a, b) = self.lens();
                let pool = v.int_all.clone();
                let vrs = self.vr_array(v, n, a, &pool);
                if self.rng.chance(0.5) {
                    Op::GetInteger { vrs, n, out: b }
                } else {
                    Op::GetBoolean { vrs, n, out: b }
                }
            }
            9 => {
                let (n, a, b) = self.lens();
                let pool = v.string_all.clone();
                Op::GetString {
                    vrs: self.vr_array(v, n, a, &pool),
                    n,
                    out: b,
                }
            }
            10..=12 => {
                let (n, a, b) = self.lens();
                let pool = v.real_all.clone();
                let vrs = self.vr_array(v, n, a, &pool);
                let vals = if b {
                    let names: Vec<Option<bool>> = match &vrs {
                        Ptr::Arr(xs) => xs
                            .iter()
                            .map(|vr| {
                                v.fixed
                                    .iter()
                                    .find(|(x, _)| x == vr)
                                    .map(|(_, nm)| nm.starts_with("window"))
                            })
                            .collect(),
                        Ptr::Null => vec![],
                    };
                    let len = n.min(64);
                    Ptr::Arr(
                        (0..len)
                            .map(|i| match names.get(i).copied().flatten() {
                                Some(w) => self.structural(w),
                                None => self.any_f64(),
                            })
                            .collect(),
                    )
                } else {
                    Ptr::Null
                };
                // Keep the structural values affordable whatever the vr array holds.
                Op::SetReal { vrs, n, vals }
            }
            13 => {
                let (n, a, b) = self.lens();
                let pool = v.int_all.clone();
                let vrs = self.vr_array(v, n, a, &pool);
                let len = n.min(64);
                let vals = if b {
                    Ptr::Arr(
                        (0..len)
                            .map(|_| *self.rng.pick(&[0, 1, 2, 3, -1, i32::MAX, i32::MIN, 7, 100]))
                            .collect(),
                    )
                } else {
                    Ptr::Null
                };
                if self.rng.chance(0.7) {
                    Op::SetInteger { vrs, n, vals }
                } else {
                    Op::SetBoolean { vrs, n, vals }
                }
            }
            14 => {
                let (n, a, b) = self.lens();
                let pool = v.string_all.clone();
                let vrs = self.vr_array(v, n, a, &pool);
                let len = n.min(64);
                let vals = if b {
                    Ptr::Arr(
                        (0..len)
                            .map(|_| match self.rng.below(3) {
                                0 => None,
                                1 => Some(vec![0xc3, 0x28]),
                                _ => Some(b"text".to_vec()),
                            })
                            .collect(),
                    )
                } else {
                    Ptr::Null
                };
                Op::SetString { vrs, n, vals }
            }
            15..=17 => {
                let t = match self.rng.below(6) {
                    0 | 1 => sh.time,
                    2 => sh.time + 1e-12,
                    3 => sh.time + 0.003,
                    _ => self.any_f64(),
                };
                let mut h = match self.rng.below(3) {
                    0 => self.any_f64(),
                    _ => *self.rng.pick(&[
                        0.0,
                        -0.01,
                        f64::NAN,
                        f64::INFINITY,
                        1e-300,
                        5e-324,
                        1e-12,
                        0.01,
                        0.5,
                        3.0,
                    ]),
                };
                // Steps longer than 5 s are capped: a step of 1e300 s never returns (a known
                // bug, tests/suite/hostile_probes.rs) and would stop the run.
                if h.is_finite() && h.abs() > 5.0 {
                    h = h.signum() * 5.0;
                }
                if self.opts.expensive && self.rng.chance(0.05) {
                    // Long but finite: 1e5 samples at Ts = 0.01 s. Steps of 1e300 s never
                    // return (see tests/suite/hostile_probes.rs).
                    h = 1e3;
                }
                Op::DoStep {
                    t,
                    h,
                    nsp: *self.rng.pick(&[0, 1, 2, -1]),
                }
            }
            18 => Op::CancelStep,
            19 => Op::Status {
                func: self.rng.below(5) as u8,
                kind: *self.rng.pick(&[0, 1, 2, 3, 4, 99, u32::MAX]),
                null_value: self.rng.chance(0.3),
            },
            20 => Op::Unsupported {
                func: self.rng.below(3) as u8,
                n: self.rng.below(3),
            },
            21 => {
                let h = self.handle_any();
                match self.rng.below(4) {
                    0 => Op::GetState {
                        out: match h {
                            Handle::Null => Handle::Slot(0),
                            x => x,
                        },
                        null_ptr: self.rng.chance(0.3),
                    },
                    1 => Op::SetState(h),
                    2 => Op::FreeState {
                        h,
                        null_ptr: self.rng.chance(0.3),
                    },
                    _ => Op::Serialize {
                        h,
                        delta: *self.rng.pick(&[0, -1, -8, 1, 100]),
                        null_buf: self.rng.chance(0.2),
                        null_size: self.rng.chance(0.1),
                    },
                }
            }
            22 | 23 => self.bad_blob(),
            24 => Op::Foreign {
                func: self.rng.below(FOREIGN_FUNCS) as u8,
                null: self.rng.chance(0.5),
            },
            _ => Op::BadInstantiate {
                which: self.rng.below(12) as u8,
            },
        }
    }

    fn handle_any(&mut self) -> Handle {
        match self.rng.below(5) {
            0 => Handle::Null,
            1 => Handle::Foreign,
            _ => Handle::Slot(self.rng.below(SLOTS)),
        }
    }

    /// A corrupted, truncated, extended, random, or crafted (checksum fixed) state blob.
    fn bad_blob(&mut self) -> Op {
        let slot = self.rng.below(SLOTS);
        let null_data = self.rng.chance(0.05);
        let null_state = self.rng.chance(0.05);
        let mut crafted = false;
        let bytes = if self.blobs.is_empty() || self.rng.chance(0.1) {
            let n = self.rng.below(200);
            (0..n).map(|_| self.rng.next_u64() as u8).collect()
        } else {
            let mut b = self.rng.pick(&self.blobs).clone();
            let len = b.len();
            match self.rng.below(9) {
                0 => b.truncate(self.rng.below(len)),
                1 => b.extend((0..self.rng.below(16) + 1).map(|_| self.rng.next_u64() as u8)),
                2 => {
                    let i = self.rng.below(len);
                    b[i] ^= 1 << self.rng.below(8);
                }
                3 => b.clear(),
                4 => {
                    // Model payload edited through the FMU's own decoder and encoder, checksum
                    // recomputed: a hostile host that knows the format.
                    crafted = true;
                    if let Some(edited) = self.crafted_payload(&b) {
                        b = edited;
                    }
                }
                5 => {
                    crafted = true;
                    b[20] = self.rng.below(10) as u8;
                }
                6 => {
                    crafted = true;
                    let at = *self.rng.pick(&[24usize, 32, 40, 48]);
                    let x = *self.rng.pick(&SPECIAL);
                    b[at..at + 8].copy_from_slice(&x.to_le_bytes());
                }
                7 => {
                    crafted = true;
                    b[12] ^= 0x5a;
                }
                _ => {
                    crafted = true;
                    b[21] = self.rng.below(16) as u8;
                }
            }
            if crafted && b.len() >= HEADER_LEN + TRAILER_LEN {
                let end = b.len() - TRAILER_LEN;
                let sum = checksum(&b[..end]);
                b[end..].copy_from_slice(&sum.to_le_bytes());
            }
            b
        };
        Op::Deserialize {
            bytes,
            null_data,
            null_state,
            slot,
            crafted,
        }
    }

    /// Blob `b` with one field of its controller payload replaced (decoded and encoded again by
    /// the FMU's own `fmu_state`). The structural fields (the sample period and the windows)
    /// get affordable values unless `expensive`; anything else, 8 bytes at any offset of the
    /// payload (a field, or the middle of two).
    fn crafted_payload(&mut self, b: &[u8]) -> Option<Vec<u8>> {
        use modelfree_fmu::fmu_state;
        let (layer, payload) = fmustate::decode(b, self.guid_hash).ok()?;
        let mut d = fmu_state::Decoded::default();
        fmu_state::decode(payload, &mut d).ok()?;
        let mut payload = match self.rng.below(4) {
            0 => {
                d.1.structure.sample_period = self.structural(false);
                fmu_state::encode(&d)
            }
            1 => {
                let j = self.rng.below(d.1.structure.windows.len().max(1));
                let x = self.structural(true);
                if let Some(w) = d.1.structure.windows.get_mut(j) {
                    *w = x;
                }
                fmu_state::encode(&d)
            }
            _ => payload.to_vec(),
        };
        if payload.len() >= 8 && self.rng.chance(0.6) {
            let at = self.rng.below(payload.len() - 7);
            let x = match self.rng.below(3) {
                0 => *self.rng.pick(&SPECIAL),
                1 => self.rng.below(40) as f64 - 5.0,
                _ => self.any_f64(),
            };
            payload[at..at + 8].copy_from_slice(&x.to_le_bytes());
        }
        let mut out = Vec::new();
        fmustate::encode(&mut out, self.guid_hash, &layer, |o| {
            o.extend_from_slice(&payload)
        });
        Some(out)
    }

    fn legal(&mut self, v: &Vars, sh: &Shadow, occ: [bool; SLOTS]) -> Option<Op> {
        let r = self.rng.below(100);
        Some(match sh.st {
            St::Instantiated => match r {
                0..=14 => self.legal_tunable(v),
                15..=24 => self.legal_structural(v),
                25..=29 => self.legal_inputs(v),
                30..=59 if !sh.set_up => Op::Setup {
                    tol_def: self.rng.below(2) as i32,
                    tol: 1e-6,
                    start: *self.rng.pick(&[0.0, 0.0, 1.5, -3.0, 100.0]),
                    stop_def: self.rng.below(2) as i32,
                    stop: 1e4,
                },
                _ => Op::EnterInit,
            },
            St::Init => match r {
                0..=14 => self.legal_tunable(v),
                15..=24 => self.legal_structural(v),
                25..=44 => self.legal_inputs(v),
                45..=59 => self.legal_read(v),
                60..=64 => self.legal_state_op(occ),
                _ => Op::ExitInit,
            },
            St::StepComplete => match r {
                0..=29 => self.legal_inputs(v),
                30..=59 => {
                    let h = *self
                        .rng
                        .pick(&[0.01, 0.01, 0.005, 0.02, 0.0137, 0.05, 0.1, 0.3, 1e-6]);
                    if sh.stop.is_some_and(|s| sh.time + h > s) {
                        return None;
                    }
                    Op::DoStep {
                        t: sh.time,
                        h,
                        nsp: self.rng.below(2) as i32,
                    }
                }
                60..=74 => self.legal_read(v),
                75..=81 => self.legal_tunable(v),
                82..=91 => self.legal_state_op(occ),
                92 | 93 => Op::Status {
                    func: *self.rng.pick(&[1u8, 3]),
                    kind: if self.rng.chance(0.5) { 2 } else { 3 },
                    null_value: false,
                },
                94 => Op::Terminate,
                95 => Op::Reset,
                _ => Op::SetInteger {
                    vrs: Ptr::Arr(vec![v.mode?]),
                    n: 1,
                    vals: Ptr::Arr(vec![self.rng.below(3) as i32]),
                },
            },
            St::StepFailed | St::Terminated | St::Error => match r {
                0..=39 => self.legal_read(v),
                40..=59 => self.legal_state_op(occ),
                _ => Op::Reset,
            },
            St::Fatal => return None,
        })
    }

    fn legal_read(&mut self, v: &Vars) -> Op {
        if self.rng.chance(0.8) {
            let k = self.rng.below(v.real_all.len()) + 1;
            let vrs: Vec<u32> = (0..k)
                .map(|_| {
                    if self.rng.chance(0.7) {
                        *self.rng.pick(&v.real_outputs)
                    } else {
                        *self.rng.pick(&v.real_all)
                    }
                })
                .collect();
            Op::GetReal {
                n: vrs.len(),
                vrs: Ptr::Arr(vrs),
                out: true,
            }
        } else {
            Op::GetInteger {
                n: v.int_all.len(),
                vrs: Ptr::Arr(v.int_all.clone()),
                out: true,
            }
        }
    }

    fn legal_inputs(&mut self, v: &Vars) -> Op {
        let mut vrs = Vec::new();
        let mut vals = Vec::new();
        for (j, &vr) in v.y.iter().enumerate() {
            if self.rng.chance(0.8) {
                self.y[j] += 0.01 * self.rng.normal();
                vrs.push(vr);
                vals.push(if self.rng.chance(0.03) {
                    f64::NAN
                } else {
                    self.y[j]
                });
            }
        }
        if self.rng.chance(0.3) && !v.inputs_other.is_empty() {
            vrs.push(*self.rng.pick(&v.inputs_other));
            vals.push(self.rng.range(-1.0, 1.0));
        }
        if vrs.is_empty() {
            vrs.push(v.y[0]);
            vals.push(self.y[0]);
        }
        Op::SetReal {
            n: vrs.len(),
            vrs: Ptr::Arr(vrs),
            vals: Ptr::Arr(vals),
        }
    }

    fn legal_tunable(&mut self, v: &Vars) -> Op {
        let (vr, name) = self.rng.pick(&v.tunables).clone();
        let x = if name.starts_with("alpha") {
            let diag = name.as_bytes().get(6) == name.as_bytes().get(8);
            if diag {
                self.rng.range(5.0, 15.0)
            } else {
                self.rng.range(-0.5, 0.5)
            }
        } else if name.starts_with("transition_time") {
            self.rng.range(0.5, 5.0)
        } else if name.starts_with("u_min") {
            self.rng.range(-1e3, -10.0)
        } else if name.starts_with("u_max") {
            self.rng.range(10.0, 1e3)
        } else if name.starts_with("rate_max") {
            *self.rng.pick(&[f64::MAX, 1e3, 1e4])
        } else {
            self.rng.range(0.0, 20.0)
        };
        Op::SetReal {
            vrs: Ptr::Arr(vec![vr]),
            n: 1,
            vals: Ptr::Arr(vec![x]),
        }
    }

    fn legal_structural(&mut self, v: &Vars) -> Op {
        let (vr, name) = self.rng.pick(&v.fixed).clone();
        let x = if name.starts_with("window") {
            self.rng.range(0.03, 0.3)
        } else {
            *self.rng.pick(&[0.01, 0.005, 0.02])
        };
        Op::SetReal {
            vrs: Ptr::Arr(vec![vr]),
            n: 1,
            vals: Ptr::Arr(vec![x]),
        }
    }

    fn legal_state_op(&mut self, occ: [bool; SLOTS]) -> Op {
        let slot = self.rng.below(SLOTS);
        match self.rng.below(6) {
            2 | 3 if !occ[slot] => Op::GetState {
                out: Handle::Slot(slot),
                null_ptr: false,
            },
            0 | 1 => Op::GetState {
                out: Handle::Slot(slot),
                null_ptr: false,
            },
            2 => Op::SetState(Handle::Slot(slot)),
            3 => Op::Serialize {
                h: Handle::Slot(slot),
                delta: 0,
                null_buf: false,
                null_size: false,
            },
            4 if !self.blobs.is_empty() => Op::Deserialize {
                bytes: self.rng.pick(&self.blobs).clone(),
                null_data: false,
                null_state: false,
                slot,
                crafted: false,
            },
            _ => Op::FreeState {
                h: Handle::Slot(slot),
                null_ptr: false,
            },
        }
    }
}

// ---- driver ----------------------------------------------------------------------------------

/// Sequence seed from the run seed and the sequence number.
pub fn sequence_seed(seed: u64, k: u64) -> u64 {
    let mut r = Rng::new(seed ^ k.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    r.next_u64()
}

/// Watchdog: aborts the process when the current call takes too long.
struct Watchdog {
    started: Arc<AtomicU64>,
    what: Arc<std::sync::Mutex<String>>,
    stop: Arc<std::sync::atomic::AtomicBool>,
    t0: Instant,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Watchdog {
    fn new(timeout: Duration) -> Watchdog {
        let started = Arc::new(AtomicU64::new(u64::MAX));
        let what = Arc::new(std::sync::Mutex::new(String::new()));
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let t0 = Instant::now();
        if timeout.is_zero() {
            // The caller watches for hangs itself (libFuzzer's -timeout).
            return Watchdog {
                started,
                what,
                stop,
                t0,
                handle: None,
            };
        }
        let (s2, w2, st2) = (started.clone(), what.clone(), stop.clone());
        let handle = std::thread::spawn(move || {
            while !st2.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(100));
                let s = s2.load(Ordering::Relaxed);
                if s != u64::MAX {
                    let now = t0.elapsed().as_millis() as u64;
                    if now.saturating_sub(s) > timeout.as_millis() as u64 {
                        let w = w2.lock().map(|g| g.clone()).unwrap_or_default();
                        eprintln!(
                            "HANG: one FMI call has run for more than {timeout:?}: {w}\naborting"
                        );
                        std::process::abort();
                    }
                }
            }
        });
        Watchdog {
            started,
            what,
            stop,
            t0,
            handle: Some(handle),
        }
    }
    fn enter(&self, what: impl FnOnce() -> String) {
        if let Ok(mut g) = self.what.lock() {
            *g = what();
        }
        self.started
            .store(self.t0.elapsed().as_millis() as u64, Ordering::Relaxed);
    }
    fn leave(&self) {
        self.started.store(u64::MAX, Ordering::Relaxed);
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// An entry of the replayable history: a call that was not refused, and what it returned.
struct Entry {
    op: Op,
    shadow: Shadow,
    out: Outcome,
}

/// Run the fuzzer on a fixture; returns the figures (findings included).
pub fn run(fx: &Fixture, opts: &Options) -> Stats {
    let wd = Watchdog::new(opts.call_timeout);
    let vars = Vars::new(fx);
    let mut total = Stats::default();
    let range: Vec<u64> = match opts.only {
        Some(k) => vec![k],
        None => (0..opts.sequences).collect(),
    };
    for k in range {
        let s = sequence(fx, opts, &vars, k, &wd);
        total.add(&s);
    }
    total
}

fn sequence(fx: &Fixture, opts: &Options, vars: &Vars, k: u64, wd: &Watchdog) -> Stats {
    let mut stats = Stats {
        sequences: 1,
        ..Default::default()
    };
    let mut rng = match &opts.tape {
        Some(bytes) => Rng::from_bytes(bytes),
        None => Rng::new(sequence_seed(opts.seed, k)),
    };
    let logging_on = rng.chance(0.3);
    let name = CString::new(format!("fuzz-{k}")).expect("no NUL");
    let junk = Junk::new(&mut rng);
    let mut gen = Gen {
        rng,
        opts: opts.clone(),
        y: vec![0.0; vars.m],
        blobs: Vec::new(),
        guid_hash: fmustate::fnv1a64(fx.guid.as_bytes()),
    };
    let mut env = Env::new(fx, &name, logging_on, junk);
    stats.calls += 1;
    let mut trace: Vec<String> = Vec::new();
    let find = |stats: &mut Stats, what: String, trace: &[String]| {
        stats.findings.push(Finding {
            sequence: k,
            what,
            trace: trace.iter().rev().take(25).rev().cloned().collect(),
        });
    };
    if env.c.is_null() {
        let msgs: Vec<String> = env.rec.all().into_iter().map(|r| r.message).collect();
        find(
            &mut stats,
            format!("valid fmi2Instantiate returned NULL: {msgs:?}"),
            &trace,
        );
        return stats;
    }
    let mut shadow = Shadow::new();
    let mut history: Vec<Entry> = Vec::new();
    let n_ops = opts.max_ops / 2 + gen.rng.below(opts.max_ops / 2 + 1);
    let mut i = 0;
    let mut final_checkpoint = false;
    let mut checkpoint = std::collections::VecDeque::new();
    loop {
        if shadow.st == St::Fatal {
            break;
        }
        let (op, hostile) = if i >= n_ops {
            if !final_checkpoint {
                final_checkpoint = true;
                checkpoint.extend(checkpoint_ops(vars, &shadow));
            }
            match checkpoint.pop_front() {
                Some(op) => (op, false),
                None => break,
            }
        } else if gen.rng.chance(opts.hostile) {
            (gen.hostile(vars, &shadow), true)
        } else {
            let occ = std::array::from_fn(|j| !env.slots[j].is_null());
            match gen.legal(vars, &shadow, occ) {
                Some(op) => (op, false),
                None => continue,
            }
        };
        i += 1;
        let line = format!("#{i} {} {}", if hostile { "H" } else { "L" }, short(&op));
        if opts.trace {
            eprintln!("seq {k} {line}");
        }
        let on_instance = !matches!(op, Op::Foreign { .. } | Op::BadInstantiate { .. });
        let snap_before = if hostile && on_instance {
            stats.calls += 4;
            env.snapshot()
        } else {
            None
        };
        let before = env.rec.len();
        wd.enter(|| format!("sequence {k} (seed {}), call {line}", opts.seed));
        let out = env.exec(&op, &shadow);
        wd.leave();
        stats.calls += 1 + matches!(op, Op::Serialize { .. }) as u64;
        if hostile {
            stats.hostile_calls += 1;
        } else {
            stats.legal_calls += 1;
        }
        stats.by_status[(out.status as usize).min(5)] += 1;
        let new = env.rec.since(before);
        trace.push(format!(
            "{line} -> {}{}",
            out.status,
            new.iter()
                .filter(|r| r.status != OK)
                .map(|r| format!(" [{}] {}", r.category, r.message))
                .collect::<String>()
        ));
        if opts.trace {
            eprintln!("   -> {}", trace.last().map(|s| s.as_str()).unwrap_or(""));
        }
        for r in &new {
            if r.format != "%s" {
                find(
                    &mut stats,
                    format!("log message passed with format {:?}", r.format),
                    &trace,
                );
            }
        }
        // Property 2: every non-OK status is explained in the log.
        if out.status != OK {
            let explained = new.iter().any(|r| r.status != OK);
            let exempt = matches!(op, Op::Foreign { .. })
                || matches!(op, Op::BadInstantiate { which } if which >= 10);
            if !explained && !exempt {
                find(
                    &mut stats,
                    format!(
                        "{} returned status {} without a log message of status > OK",
                        op_name(&op),
                        out.status
                    ),
                    &trace,
                );
            }
            if explained && on_instance {
                let named = new.iter().any(|r| {
                    r.status != OK
                        && (r.message.starts_with(op_name(&op))
                            || (matches!(op, Op::Serialize { .. })
                                && r.message.starts_with("fmi2Serialize")))
                });
                if !named {
                    find(
                        &mut stats,
                        format!(
                            "{} refused without naming the function: {:?}",
                            op_name(&op),
                            new.iter().map(|r| &r.message).collect::<Vec<_>>()
                        ),
                        &trace,
                    );
                }
            }
        }
        if matches!(op, Op::BadInstantiate { .. }) {
            if out.status == OK {
                find(
                    &mut stats,
                    format!("fmi2Instantiate accepted a bad argument: {op:?}"),
                    &trace,
                );
            } else {
                stats.instantiations_refused += 1;
            }
            continue;
        }
        if matches!(op, Op::Foreign { .. }) {
            if out.status != ERROR {
                find(
                    &mut stats,
                    format!("call on a foreign/NULL component returned {}", out.status),
                    &trace,
                );
            }
            continue;
        }
        if out.status == FATAL {
            find(
                &mut stats,
                format!("{} returned fmi2Fatal (panic or fatal error)", op_name(&op)),
                &trace,
            );
            shadow.st = St::Fatal;
            break;
        }
        if !hostile && out.status == ERROR && shadow.st != St::Error {
            let refused_by_layer = new.iter().any(|r| r.message.contains(" (state "));
            if refused_by_layer && !shadow.risky {
                find(
                    &mut stats,
                    format!("legal call {} refused", op_name(&op)),
                    &trace,
                );
            }
        }
        // Classify: refused (dropped from the replay) or taken (kept).
        let refused = match out.status {
            OK | WARNING => false,
            DISCARD => !matches!(op, Op::DoStep { .. }),
            _ => {
                let by_layer = new.iter().any(|r| r.message.contains(" (state "));
                by_layer || !state_changing(&op)
            }
        };
        if let Op::Deserialize { crafted, .. } = &op {
            if out.status == OK && *crafted {
                stats.blobs_accepted_crafted += 1;
            } else if out.status != OK {
                stats.blobs_refused += 1;
            }
        }
        // A refused read may have taken the pending sample before meeting the bad value
        // reference (reported, low severity): such reads stay in the replay so that both
        // instances sample at the same calls.
        let read_with_effect = refused
            && matches!(op, Op::GetReal { .. } | Op::GetInteger { .. })
            && !new
                .iter()
                .any(|r| r.message.contains("illegal call sequence"));
        if refused {
            stats.refusals += 1;
            if let Some(b) = &snap_before {
                stats.calls += 4;
                if let Some(a) = env.snapshot() {
                    if &a != b && matches!(op, Op::GetReal { .. } | Op::GetInteger { .. }) {
                        // A read of [output, bad vr] takes the pending sample before it meets
                        // the bad vr: the sampling bookkeeping differs, the answers do not
                        // (the replay checks them). Counted, not a finding.
                        stats.refused_reads_that_sampled += 1;
                    } else if &a != b {
                        let at = a.iter().zip(b).position(|(x, y)| x != y);
                        find(
                            &mut stats,
                            format!(
                                "refused {} changed the instance: serialized FMU state differs (lengths {} vs {}, first differing byte {at:?})",
                                op_name(&op),
                                b.len(),
                                a.len()
                            ),
                            &trace,
                        );
                    }
                }
            }
            if read_with_effect {
                history.push(Entry {
                    op: op.clone(),
                    shadow,
                    out: out.clone(),
                });
            }
            continue;
        }
        if out.status == ERROR || out.status == DISCARD {
            stats.model_failures += 1;
        }
        if let (Op::Serialize { .. }, OK) = (&op, out.status) {
            if out.values.len() > 2 {
                let blob: Vec<u8> = out.values[2..].iter().map(|&b| b as u8).collect();
                gen.blobs.push(blob);
            }
        }
        history.push(Entry {
            op: op.clone(),
            shadow,
            out: out.clone(),
        });
        shadow = advance(&op, &out, shadow, &env);
        if matches!(&op, Op::SetReal { vals: Ptr::Arr(v), .. } if v.iter().any(|x| !x.is_finite()))
        {
            shadow.risky = true;
        }
    }
    // Property 3: replay the kept calls on a fresh instance; everything must match.
    if shadow.st != St::Fatal {
        let junk = Junk::new(&mut gen.rng);
        let mut re = Env::new(fx, &name, logging_on, junk);
        stats.calls += 1;
        stats.replays += 1;
        if re.c.is_null() {
            find(
                &mut stats,
                "replay instance: fmi2Instantiate NULL".into(),
                &trace,
            );
        } else {
            for (idx, e) in history.iter().enumerate() {
                wd.enter(|| format!("replay of sequence {k}, entry {idx}: {}", short(&e.op)));
                let out = re.exec(&e.op, &e.shadow);
                wd.leave();
                stats.calls += 1;
                stats.replayed_calls += 1;
                stats.values_compared += out.values.len() as u64;
                if out != e.out {
                    let diff = out
                        .values
                        .iter()
                        .zip(&e.out.values)
                        .position(|(a, b)| a != b);
                    let shown = diff.map(|d| {
                        (
                            f64::from_bits(out.values[d]),
                            f64::from_bits(e.out.values[d]),
                        )
                    });
                    find(
                        &mut stats,
                        format!(
                            "replay without the refused calls differs at kept call {idx} ({}): status {} vs {}, first differing value index {diff:?} of {} (replay, fuzzed as f64: {shown:?}) (refused calls changed the instance?)",
                            short(&e.op),
                            out.status,
                            e.out.status,
                            out.values.len()
                        ),
                        &trace,
                    );
                    break;
                }
            }
        }
        re.free_all(&mut stats);
    }
    env.free_all(&mut stats);
    stats
}

/// The final reads: all Reals and Integers (where the state allows), and a serialized FMU
/// state (compared byte for byte by the replay).
fn checkpoint_ops(v: &Vars, sh: &Shadow) -> Vec<Op> {
    let mut ops = Vec::new();
    if matches!(
        sh.st,
        St::Init | St::StepComplete | St::StepFailed | St::Terminated | St::Error
    ) {
        ops.push(Op::GetReal {
            n: v.real_all.len(),
            vrs: Ptr::Arr(v.real_all.clone()),
            out: true,
        });
        ops.push(Op::GetInteger {
            n: v.int_all.len(),
            vrs: Ptr::Arr(v.int_all.clone()),
            out: true,
        });
    }
    if sh.st != St::Fatal {
        ops.push(Op::GetState {
            out: Handle::Slot(0),
            null_ptr: false,
        });
        ops.push(Op::Serialize {
            h: Handle::Slot(0),
            delta: 0,
            null_buf: false,
            null_size: false,
        });
    }
    ops
}

/// The shadow after a kept call.
fn advance(op: &Op, out: &Outcome, mut sh: Shadow, env: &Env<'_>) -> Shadow {
    let ok = out.status == OK || out.status == WARNING;
    if !ok {
        // A model failure of a state-changing call.
        if out.status == DISCARD {
            sh.st = St::StepFailed;
        } else {
            sh.st = St::Error;
        }
        return sh;
    }
    match op {
        Op::Setup {
            start,
            stop_def,
            stop,
            ..
        } => {
            sh.time = *start;
            sh.stop = (*stop_def != 0).then_some(*stop);
            sh.set_up = true;
        }
        Op::EnterInit => {
            if !sh.set_up {
                sh.time = 0.0;
            }
            sh.st = St::Init;
        }
        Op::ExitInit => sh.st = St::StepComplete,
        Op::DoStep { t, h, .. } => sh.time = t + h,
        Op::Terminate => sh.st = St::Terminated,
        Op::Reset => {
            sh = Shadow::new();
        }
        Op::SetState(Handle::Slot(i)) => {
            if let Some(s) = env.slot_shadow[*i] {
                sh = s;
            }
        }
        _ => {}
    }
    sh
}
