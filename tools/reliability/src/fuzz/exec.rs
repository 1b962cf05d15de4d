//! The executor: one live instance and its FMU-state slots, and how each operation is called.

use crate::host::{Fixture, Recorder, ERROR, OK};
use crate::rng::Rng;
use fmi2_slave::sys;
use fmi_host::call;
use std::ffi::{c_char, c_void, CString};

use super::ops::*;
use super::shadow::*;
use super::*;

/// What a call returned: its status and every value it produced, as bits.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Outcome {
    pub(crate) status: u32,
    pub(crate) values: Vec<u64>,
}

pub(crate) const SLOTS: usize = 3;

/// Buffers that stand in for foreign pointers (zeroed, far larger than any of our structs).
pub(crate) struct Junk {
    pub(crate) buf: Vec<u64>,
}

impl Junk {
    pub(crate) fn new(rng: &mut Rng) -> Junk {
        let mut buf = vec![0u64; 1024];
        for w in buf.iter_mut().skip(8) {
            *w = rng.next_u64();
        }
        Junk { buf }
    }
    pub(crate) fn ptr(&mut self) -> *mut c_void {
        self.buf.as_mut_ptr() as *mut c_void
    }
}

/// One live instance and its FMU-state slots.
pub(crate) struct Env<'a> {
    pub(crate) fx: &'a Fixture,
    pub(crate) rec: Recorder,
    pub(crate) c: sys::fmi2Component,
    pub(crate) slots: [sys::fmi2FMUstate; SLOTS],
    pub(crate) slot_shadow: [Option<Shadow>; SLOTS],
    pub(crate) junk: Junk,
}

pub(crate) fn bits_f(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

pub(crate) fn cstrings(v: &[Option<Vec<u8>>]) -> (Vec<Option<CString>>, Vec<*const c_char>) {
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
    pub(crate) fn new(fx: &'a Fixture, name: &CString, logging_on: bool, junk: Junk) -> Env<'a> {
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

    pub(crate) fn handle(&mut self, h: Handle) -> sys::fmi2FMUstate {
        match h {
            Handle::Slot(i) => self.slots[i],
            Handle::Null => std::ptr::null_mut(),
            Handle::Foreign => self.junk.ptr(),
        }
    }

    /// Execute one call. Every pointer passed is either NULL, a live object of ours, a junk
    /// buffer, or an array at least as long as the length passed.
    pub(crate) fn exec(&mut self, op: &Op, shadow: &Shadow) -> Outcome {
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
                    let mut buf = vec![f64::from_bits(0x7ff4_dead_beef_0001); vrs.out_len(*n)];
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
                    let mut buf = vec![-7_777_777i32; vrs.out_len(*n)];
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
                    let mut buf = vec![std::ptr::null::<c_char>(); vrs.out_len(*n)];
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
    pub(crate) fn snapshot(&mut self) -> Option<Vec<u8>> {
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
    pub(crate) fn free_all(&mut self, stats: &mut Stats) {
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
