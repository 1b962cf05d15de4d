//! A recording fmi2CallbackLogger: the variadic C function (c/logger.c) formats each message
//! and hands it to the [`Recorder`] passed as `componentEnvironment`.

use std::ffi::{c_char, c_int, c_void, CStr};
use std::sync::Mutex;

use modelfree_fmi2_sys as sys;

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
