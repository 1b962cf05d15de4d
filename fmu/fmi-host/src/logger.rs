//! A recording logger: for FMI 2.0 the variadic fmi2CallbackLogger in C (c/logger.c) formats
//! each message and hands it to the [`Recorder`] passed as `componentEnvironment`; for FMI 3.0
//! the fmi3LogMessageCallback below, which receives a formatted message, does the same with the
//! `instanceEnvironment`.

use std::ffi::{c_char, c_int, c_void, CStr};
use std::sync::Mutex;

use modelfree_fmi2_sys as sys;
use modelfree_fmi3_sys as sys3;

extern "C" {
    /// c/logger.c: formats and forwards to the sink in `env`.
    fn fmi_host_logger(
        env: sys::fmi2ComponentEnvironment,
        instance: sys::fmi2String,
        status: sys::fmi2Status,
        category: sys::fmi2String,
        format: sys::fmi2String,
        ...
    );
}

/// One message received by the logger.
#[derive(Clone, Debug)]
pub struct Record {
    /// The instance name the FMU passed (FMI 3.0 passes none: empty).
    pub instance: String,
    pub status: u32,
    pub category: String,
    /// The format string the FMU passed (the project's FMUs always pass "%s").
    pub format: String,
    pub message: String,
}

type RecordFn = unsafe extern "C" fn(
    *mut c_void,
    *const c_char,
    c_int,
    *const c_char,
    *const c_char,
    *const c_char,
);

/// Layout shared with `rel_sink` in c/logger.c.
#[repr(C)]
struct Sink {
    ctx: *const Mutex<Vec<Record>>,
    record: RecordFn,
}

fn lossy(p: *const c_char) -> String {
    if p.is_null() {
        "(NULL)".to_string()
    } else {
        // SAFETY: the C side passes NUL-terminated strings or NULL.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

unsafe extern "C" fn record(
    ctx: *mut c_void,
    instance: *const c_char,
    status: c_int,
    category: *const c_char,
    format: *const c_char,
    message: *const c_char,
) {
    // SAFETY: `ctx` is the Mutex owned by the Recorder that owns this sink (alive while any
    // instance using it is).
    let m = unsafe { &*(ctx as *const Mutex<Vec<Record>>) };
    let r = Record {
        instance: lossy(instance),
        status: status as u32,
        category: lossy(category),
        format: lossy(format),
        message: lossy(message),
    };
    if let Ok(mut v) = m.lock() {
        v.push(r);
    }
}

/// The fmi3LogMessageCallback: `env` is the [`Sink`] of a [`Recorder`] (or NULL: dropped).
unsafe extern "C" fn log_message3(
    env: sys3::fmi3InstanceEnvironment,
    status: sys3::fmi3Status,
    category: sys3::fmi3String,
    message: sys3::fmi3String,
) {
    if env.is_null() {
        return;
    }
    // SAFETY: a non-NULL `env` is the Sink of a Recorder that outlives the instance
    // (Recorder::fmi3_logger); the strings are NUL-terminated or NULL (handled by `lossy`).
    unsafe {
        let sink = &*(env as *const Sink);
        (sink.record)(
            sink.ctx as *mut c_void,
            c"".as_ptr(),
            status as c_int,
            category,
            c"%s".as_ptr(),
            message,
        );
    }
}

/// A recording logger: the callbacks to pass to fmi2Instantiate and the messages received.
/// Each Recorder is its own `componentEnvironment`, so instances never share one by accident.
pub struct Recorder {
    records: Box<Mutex<Vec<Record>>>,
    sink: Box<Sink>,
}

// SAFETY: the raw pointer in `sink` points into `records`, owned by the same Recorder; access
// to the records goes through the Mutex.
unsafe impl Send for Recorder {}
// SAFETY: as above.
unsafe impl Sync for Recorder {}

impl Default for Recorder {
    fn default() -> Self {
        Self::new()
    }
}

impl Recorder {
    /// A recorder with no message yet.
    pub fn new() -> Recorder {
        let records = Box::new(Mutex::new(Vec::new()));
        let sink = Box::new(Sink {
            ctx: &*records as *const _,
            record,
        });
        Recorder { records, sink }
    }

    /// The callback struct for fmi2Instantiate (the FMU copies it).
    pub fn callbacks(&self) -> sys::fmi2CallbackFunctions {
        sys::fmi2CallbackFunctions {
            logger: Some(fmi_host_logger),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*self.sink as *const Sink as *mut c_void,
        }
    }

    /// The logger and environment to pass to fmi3InstantiateCoSimulation.
    pub fn fmi3_logger(&self) -> (sys3::fmi3LogMessageCallback, sys3::fmi3InstanceEnvironment) {
        (
            Some(log_message3),
            &*self.sink as *const Sink as *mut c_void,
        )
    }

    /// Records a message of the host's own about the instance (category `fmi_host`), e.g. a
    /// call it refused before reaching the FMU.
    pub fn note(&self, status: u32, message: String) {
        if let Ok(mut v) = self.records.lock() {
            v.push(Record {
                instance: String::new(),
                status,
                category: "fmi_host".into(),
                format: "%s".into(),
                message,
            });
        }
    }

    /// Number of messages received.
    pub fn len(&self) -> usize {
        self.records.lock().map(|v| v.len()).unwrap_or(0)
    }
    /// True before the first message.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Records from index `from` on.
    pub fn since(&self, from: usize) -> Vec<Record> {
        self.records
            .lock()
            .map(|v| v.get(from..).map(|s| s.to_vec()).unwrap_or_default())
            .unwrap_or_default()
    }
    /// Every message received.
    pub fn all(&self) -> Vec<Record> {
        self.since(0)
    }
    /// Forgets the messages received so far.
    pub fn clear(&self) {
        if let Ok(mut v) = self.records.lock() {
            v.clear();
        }
    }
}

/// Callbacks whose logger drops every message unread (benchmarks: nothing is formatted).
pub fn silent_callbacks() -> sys::fmi2CallbackFunctions {
    sys::fmi2CallbackFunctions {
        logger: Some(fmi_host_logger),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        // A NULL sink: c/logger.c returns before formatting.
        componentEnvironment: std::ptr::null_mut(),
    }
}
