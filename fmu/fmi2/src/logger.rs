//! The instance logger: forwards messages to the host's `fmi2CallbackLogger` (FMI 2.0) or
//! `fmi3LogMessageCallback` (FMI 3.0), and knows which of the two standards the instance
//! speaks ([`FmiVersion`]), so that messages name the host's functions and states.
//!
//! At instantiate the layer copies the host's logger function pointer and its
//! `componentEnvironment` / `instanceEnvironment` (which is only ever passed back, never
//! dereferenced), and copies the instance name. No other host pointer is
//! kept. An FMI 3.0 host may pass no callback: its instance then logs nothing.
//!
//! Filtering: messages with status `OK` are *debug logging* in the sense of
//! the standard and are delivered only when their category is enabled
//! (`loggingOn` of `fmi2Instantiate`, then `fmi2SetDebugLogging`). Messages
//! with any other status (warnings, discards, errors) report a problem and are
//! always delivered.
//!
//! The message is always passed as the argument of a `"%s"` format, never as
//! the format itself, so `%` in a message is harmless.

use std::ffi::{c_char, CString};
use std::fmt::{self, Write as _};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use crate::sys;
use model_description::FmiVersion;

/// The host's name of `call` in `version`.
pub fn call_name(version: FmiVersion, call: crate::state::Call) -> &'static str {
    match version {
        FmiVersion::Fmi2 => call.name(),
        FmiVersion::Fmi3 => crate::fmi3::function_of(call),
    }
}

/// The name of state `s` in `version`.
pub fn state_name(version: FmiVersion, s: crate::state::State) -> &'static str {
    match version {
        FmiVersion::Fmi2 => s.name(),
        FmiVersion::Fmi3 => crate::fmi3::state_of(s),
    }
}

/// The function that creates a co-simulation instance in `version`.
pub fn instantiate_name(version: FmiVersion) -> &'static str {
    match version {
        FmiVersion::Fmi2 => "fmi2Instantiate",
        FmiVersion::Fmi3 => "fmi3InstantiateCoSimulation",
    }
}

/// The FMI 3.0 log callback with the `Option` removed.
pub type Fmi3LogFn = unsafe extern "C" fn(
    modelfree_fmi3_sys::fmi3InstanceEnvironment,
    modelfree_fmi3_sys::fmi3Status,
    modelfree_fmi3_sys::fmi3String,
    modelfree_fmi3_sys::fmi3String,
);

/// Where messages go: the host's callback of either standard, or nowhere (an FMI 3.0 host that
/// passed no callback).
#[derive(Clone, Copy)]
enum Sink {
    Fmi2(crate::ffi::LoggerFn),
    Fmi3(Option<Fmi3LogFn>),
}

/// Status attached to a log message (FMI `fmi2Status` without `Pending`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum LogStatus {
    Ok,
    Warning,
    Discard,
    Error,
    Fatal,
}

impl LogStatus {
    fn to_sys(self) -> sys::fmi2Status {
        match self {
            LogStatus::Ok => sys::fmi2Status_fmi2OK,
            LogStatus::Warning => sys::fmi2Status_fmi2Warning,
            LogStatus::Discard => sys::fmi2Status_fmi2Discard,
            LogStatus::Error => sys::fmi2Status_fmi2Error,
            LogStatus::Fatal => sys::fmi2Status_fmi2Fatal,
        }
    }
}

/// Log categories of the layer itself, always listed first in
/// modelDescription.xml (see [`crate::log_categories`]).
pub const LAYER_LOG_CATEGORIES: &[(&str, &str)] = &[
    // Named without the standard's prefix: the 2.0 and 3.0 descriptions list the same categories.
    ("logStatusWarning", "Messages with status Warning"),
    ("logStatusDiscard", "Messages with status Discard"),
    ("logStatusError", "Messages with status Error"),
    ("logStatusFatal", "Messages with status Fatal"),
    ("logCalls", "Trace of every FMI function call"),
    ("logAll", "All messages"),
];

/// Index of "logAll" in [`LAYER_LOG_CATEGORIES`]: enabling it enables all.
const LOG_ALL: usize = 5;

struct Inner {
    /// Copied from the host's callbacks at instantiate.
    sink: Sink,
    /// Opaque host pointer, passed back to the callback unchanged.
    env: sys::fmi2ComponentEnvironment,
    instance_name: CString,
    /// Category names: layer categories, then the model's.
    categories: Vec<&'static str>,
    /// Bit i set: category i enabled for debug (status OK) messages.
    mask: AtomicU64,
}

// SAFETY: `env` (`fmi2ComponentEnvironment` or `fmi3InstanceEnvironment`, both `void*`) is an opaque token owned by the host that we never
// dereference; we only hand it back to the host's own callback. The callback
// is a plain C function pointer. FMI 2.0 allows an instance to be used from
// one thread at a time, which may change between calls, so moving the
// logger between threads is what the standard permits.
unsafe impl Send for Inner {}
// SAFETY: shared access only reads the immutable fields and the atomic mask;
// the host callback is required by FMI to be callable for this instance.
unsafe impl Sync for Inner {}

/// The instance's logger. Cheap to clone; clones share the category filter.
#[derive(Clone)]
pub struct Logger {
    inner: Arc<Inner>,
}

impl fmt::Debug for Logger {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Logger")
            .field("instance_name", &self.inner.instance_name)
            .field("mask", &self.inner.mask.load(Ordering::Relaxed))
            .finish()
    }
}

/// Error returned by [`Logger::set_debug_logging`] for an unknown category.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownCategory(pub String);

impl Logger {
    /// Builds a logger from the host callback (already checked non-null; a model crate's
    /// tests may pass e.g. fmi-sys's `callback_logger_handler` to drive a model through
    /// [`crate::Instance`]).
    pub fn new(
        callback: crate::ffi::LoggerFn,
        env: sys::fmi2ComponentEnvironment,
        instance_name: &str,
        model_categories: &'static [(&'static str, &'static str)],
        logging_on: bool,
    ) -> Logger {
        Logger::with_sink(
            Sink::Fmi2(callback),
            env,
            instance_name,
            model_categories,
            logging_on,
        )
    }

    /// The logger of an FMI 3.0 instance: messages go to `callback` (none when the host passed
    /// NULL), with `env` as `instanceEnvironment`.
    pub fn fmi3(
        callback: Option<Fmi3LogFn>,
        env: modelfree_fmi3_sys::fmi3InstanceEnvironment,
        instance_name: &str,
        model_categories: &'static [(&'static str, &'static str)],
        logging_on: bool,
    ) -> Logger {
        Logger::with_sink(
            Sink::Fmi3(callback),
            env,
            instance_name,
            model_categories,
            logging_on,
        )
    }

    fn with_sink(
        sink: Sink,
        env: sys::fmi2ComponentEnvironment,
        instance_name: &str,
        model_categories: &'static [(&'static str, &'static str)],
        logging_on: bool,
    ) -> Logger {
        let mut categories: Vec<&'static str> =
            LAYER_LOG_CATEGORIES.iter().map(|(n, _)| *n).collect();
        categories.extend(model_categories.iter().map(|(n, _)| *n));
        let logger = Logger {
            inner: Arc::new(Inner {
                sink,
                env,
                instance_name: to_cstring(instance_name),
                categories,
                mask: AtomicU64::new(0),
            }),
        };
        logger.set_all(logging_on);
        logger
    }

    fn all_bits(&self) -> u64 {
        let n = self.inner.categories.len().min(64);
        if n == 64 {
            u64::MAX
        } else {
            (1u64 << n) - 1
        }
    }

    fn set_all(&self, on: bool) {
        let bits = if on { self.all_bits() } else { 0 };
        self.inner.mask.store(bits, Ordering::Relaxed);
    }

    /// The standard the instance speaks.
    pub fn fmi_version(&self) -> FmiVersion {
        match self.inner.sink {
            Sink::Fmi2(_) => FmiVersion::Fmi2,
            Sink::Fmi3(_) => FmiVersion::Fmi3,
        }
    }

    /// The instance name given at instantiate.
    pub fn instance_name(&self) -> &str {
        self.inner.instance_name.to_str().unwrap_or("")
    }

    /// `fmi2SetDebugLogging`: with no categories, switch all on/off;
    /// otherwise only the named ones. Atomic: an unknown name changes nothing.
    pub fn set_debug_logging(&self, on: bool, names: &[&str]) -> Result<(), UnknownCategory> {
        if names.is_empty() {
            self.set_all(on);
            return Ok(());
        }
        let mut bits = 0u64;
        for name in names {
            match self.inner.categories.iter().position(|c| c == name) {
                Some(i) if i < 64 => {
                    if i == LOG_ALL {
                        bits |= self.all_bits();
                    } else {
                        bits |= 1 << i;
                    }
                }
                _ => return Err(UnknownCategory((*name).to_string())),
            }
        }
        if on {
            self.inner.mask.fetch_or(bits, Ordering::Relaxed);
        } else {
            self.inner.mask.fetch_and(!bits, Ordering::Relaxed);
        }
        Ok(())
    }

    /// Whether a message of this status and category would be delivered.
    /// Use it to skip formatting costs on the hot path.
    pub fn enabled(&self, status: LogStatus, category: &str) -> bool {
        if status != LogStatus::Ok {
            return true;
        }
        let mask = self.inner.mask.load(Ordering::Relaxed);
        if mask == 0 {
            return false;
        }
        match self.inner.categories.iter().position(|c| *c == category) {
            Some(i) if i < 64 => mask & (1 << i) != 0,
            // Unknown categories follow "logAll".
            _ => mask & (1 << LOG_ALL) != 0,
        }
    }

    /// Logs a message (formatted only if it will be delivered). Inlined so that a disabled
    /// trace on the hot path costs one load and a compare.
    #[inline]
    pub fn log_fmt(&self, status: LogStatus, category: &str, args: fmt::Arguments<'_>) {
        if status == LogStatus::Ok && self.inner.mask.load(Ordering::Relaxed) == 0 {
            return;
        }
        self.log_fmt_checked(status, category, args);
    }

    fn log_fmt_checked(&self, status: LogStatus, category: &str, args: fmt::Arguments<'_>) {
        if !self.enabled(status, category) {
            return;
        }
        let mut msg = String::new();
        let _ = msg.write_fmt(args);
        self.deliver(status, category, &msg);
    }

    /// Logs a plain message.
    pub fn log(&self, status: LogStatus, category: &str, message: &str) {
        if !self.enabled(status, category) {
            return;
        }
        self.deliver(status, category, message);
    }

    pub fn warning(&self, message: &str) {
        self.log(LogStatus::Warning, "logStatusWarning", message);
    }

    pub fn error(&self, message: &str) {
        self.log(LogStatus::Error, "logStatusError", message);
    }

    fn deliver(&self, status: LogStatus, category: &str, message: &str) {
        let category = to_cstring(category);
        let message = to_cstring(message);
        match self.inner.sink {
            // SAFETY: `callback` is the non-null logger function the host gave in
            // fmi2Instantiate, valid for the instance's lifetime (FMI 2.0 2.1.5).
            // All string arguments are NUL-terminated CStrings alive for the
            // call; the format is the constant "%s" with exactly one `char*`
            // vararg, so the host's printf-style expansion reads exactly one
            // string argument. `env` is passed back untouched.
            Sink::Fmi2(callback) => unsafe {
                callback(
                    self.inner.env,
                    self.inner.instance_name.as_ptr(),
                    status.to_sys(),
                    category.as_ptr(),
                    c"%s".as_ptr(),
                    message.as_ptr() as *const c_char,
                );
            },
            // SAFETY: the non-null `fmi3LogMessageCallback` of fmi3InstantiateCoSimulation,
            // valid for the instance's lifetime (FMI 3.0 2.3.1); both strings are
            // NUL-terminated CStrings alive for the call (3.0 passes the message as it is, no
            // format); `env` is passed back untouched.
            Sink::Fmi3(Some(callback)) => unsafe {
                callback(
                    self.inner.env,
                    status.to_sys(),
                    category.as_ptr(),
                    message.as_ptr(),
                );
            },
            Sink::Fmi3(None) => {}
        }
    }
}

/// CString from text, replacing interior NULs so nothing is lost silently.
fn to_cstring(s: &str) -> CString {
    match CString::new(s) {
        Ok(c) => c,
        Err(_) => CString::new(s.replace('\0', "\\0")).unwrap_or_default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // The variadic C logger that fmi-sys compiles (its logger.c): it
    // expands the format with vsnprintf and forwards to a `log` record. A
    // real variadic C callee, so the "%s" + argument convention is exercised.
    use fmi_sys::fmi2::logger::callback_logger_handler;

    fn logger(on: bool) -> Logger {
        Logger::new(
            callback_logger_handler,
            std::ptr::null_mut(),
            "inst",
            &[("logModel", "model messages")],
            on,
        )
    }

    #[test]
    fn filter() {
        let l = logger(false);
        assert!(!l.enabled(LogStatus::Ok, "logCalls"));
        assert!(l.enabled(LogStatus::Error, "logCalls"));
        assert!(l.enabled(LogStatus::Warning, "logModel"));
        l.set_debug_logging(true, &["logModel"]).unwrap();
        assert!(l.enabled(LogStatus::Ok, "logModel"));
        assert!(!l.enabled(LogStatus::Ok, "logCalls"));
        assert_eq!(
            l.set_debug_logging(true, &["logCalls", "nope"]),
            Err(UnknownCategory("nope".into()))
        );
        assert!(!l.enabled(LogStatus::Ok, "logCalls"), "atomic on error");
        l.set_debug_logging(true, &[]).unwrap();
        assert!(l.enabled(LogStatus::Ok, "logCalls"));
        l.set_debug_logging(false, &["logCalls"]).unwrap();
        assert!(!l.enabled(LogStatus::Ok, "logCalls"));
        assert!(l.enabled(LogStatus::Ok, "logModel"));
        l.set_debug_logging(false, &[]).unwrap();
        assert!(!l.enabled(LogStatus::Ok, "logModel"));
        l.set_debug_logging(true, &["logAll"]).unwrap();
        assert!(l.enabled(LogStatus::Ok, "logCalls") && l.enabled(LogStatus::Ok, "logModel"));
        let l2 = logger(true);
        assert!(l2.enabled(LogStatus::Ok, "logCalls"));
        let c = l2.clone();
        l2.set_debug_logging(false, &[]).unwrap();
        assert!(
            !c.enabled(LogStatus::Ok, "logCalls"),
            "clones share the filter"
        );
    }

    #[test]
    fn delivers_percent_safely() {
        // A '%' in the message must not be read as a format directive; this
        // would crash or print garbage if the message were the format.
        let l = logger(true);
        l.log(LogStatus::Ok, "logCalls", "100%s %n %d done");
        l.log(LogStatus::Error, "logStatusError", "nul\0inside");
        assert_eq!(l.instance_name(), "inst");
    }
}
