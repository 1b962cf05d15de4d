//! The FMU-state entry points: `fmi2GetFMUstate`, `fmi2SetFMUstate`, `fmi2FreeFMUstate` and
//! the three serialization calls, with the handle the host holds ([`FmuStateBox`]) (safety
//! contract: the parent module's).

use std::ffi::c_void;

use super::{slice, slice_mut, with_instance};
use crate::instance::{Instance, Status};
use crate::model::Model;
use crate::state::Call;
use crate::sys;

/// An FMU state object handed to the host as `fmi2FMUstate`.
pub(crate) struct FmuStateBox {
    magic: u64,
    blob: Vec<u8>,
}

const FMUSTATE_MAGIC: u64 = 0x4d46_5246_4d55_3253;

/// Validates an `fmi2FMUstate` handle.
///
/// # Safety
/// `s` is NULL or a handle returned by this library and not yet freed.
unsafe fn state_box<'a>(s: sys::fmi2FMUstate) -> Option<&'a mut FmuStateBox> {
    if s.is_null() {
        return None;
    }
    let p = s as *mut FmuStateBox;
    // SAFETY: by contract a live, aligned Box<FmuStateBox>; the magic is a
    // best-effort guard against foreign or freed handles.
    let ok = unsafe { std::ptr::addr_of!((*p).magic).read() } == FMUSTATE_MAGIC;
    // SAFETY: live and, by contract, not used concurrently.
    ok.then(|| unsafe { &mut *p })
}

fn new_state_handle(blob: Vec<u8>) -> sys::fmi2FMUstate {
    Box::into_raw(Box::new(FmuStateBox {
        magic: FMUSTATE_MAGIC,
        blob,
    })) as *mut c_void
}

/// # Safety
/// Module contract; `state` is NULL or writable; `*state` is NULL or a
/// handle from this library (then it is overwritten in place, as the
/// standard prescribes).
pub unsafe fn get_fmu_state<M: Model>(
    c: sys::fmi2Component,
    state: *mut sys::fmi2FMUstate,
) -> sys::fmi2Status {
    let call = Call::GetFMUstate;
    let body = |inst: &mut Instance<M>| {
        if state.is_null() {
            return inst.refuse(call, format_args!("FMUstate is NULL"));
        }
        // SAFETY: non-NULL and readable (contract).
        let existing = unsafe { state.read() };
        if existing.is_null() {
            let mut blob = Vec::new();
            let s = inst.save_state(call, &mut blob);
            if s == Status::Ok {
                // SAFETY: non-NULL and writable (contract).
                unsafe { state.write(new_state_handle(blob)) };
            }
            return s;
        }
        // SAFETY: a non-NULL `*state` is a handle of ours (contract).
        match unsafe { state_box(existing) } {
            Some(b) => inst.save_state(call, &mut b.blob),
            None => inst.refuse(
                call,
                format_args!("*FMUstate is not NULL and not an FMU state of this FMU"),
            ),
        }
    };
    // SAFETY: `c` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(c, call, body) }
}

/// # Safety
/// Module contract; `state` is NULL or a handle from this library.
pub unsafe fn set_fmu_state<M: Model>(
    c: sys::fmi2Component,
    state: sys::fmi2FMUstate,
) -> sys::fmi2Status {
    let call = Call::SetFMUstate;
    let body = |inst: &mut Instance<M>| {
        // SAFETY: `state` is NULL or a handle of ours (contract).
        match unsafe { state_box(state) } {
            Some(b) => inst.restore_state(&b.blob),
            None => {
                if let Err(s) = inst.check_call(call) {
                    return s;
                }
                inst.refuse(
                    call,
                    format_args!("FMUstate is NULL or not an FMU state of this FMU"),
                )
            }
        }
    };
    // SAFETY: `c` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(c, call, body) }
}

/// # Safety
/// Module contract; `state` is NULL or writable, `*state` NULL or a handle.
pub unsafe fn free_fmu_state<M: Model>(
    c: sys::fmi2Component,
    state: *mut sys::fmi2FMUstate,
) -> sys::fmi2Status {
    let call = Call::FreeFMUstate;
    let body = |inst: &mut Instance<M>| {
        if let Err(s) = inst.check_call(call) {
            return s;
        }
        if state.is_null() {
            return Status::Ok; // the standard: a NULL state is ignored
        }
        // SAFETY: non-NULL and readable (contract).
        let handle = unsafe { state.read() };
        if handle.is_null() {
            return Status::Ok;
        }
        // SAFETY: a non-NULL `*state` is a handle of ours (contract).
        match unsafe { state_box(handle) } {
            Some(b) => {
                b.magic = 0;
                // SAFETY: `b` is the Box leaked by `new_state_handle`,
                // reconstructed once (magic cleared to catch a double free).
                drop(unsafe { Box::from_raw(b as *mut FmuStateBox) });
                // SAFETY: non-NULL and writable (contract).
                unsafe { state.write(std::ptr::null_mut()) };
                Status::Ok
            }
            None => inst.refuse(
                call,
                format_args!("*FMUstate is not an FMU state of this FMU"),
            ),
        }
    };
    // SAFETY: `c` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(c, call, body) }
}

/// # Safety
/// Module contract; `size` NULL or writable; `state` NULL or a handle.
pub unsafe fn serialized_fmu_state_size<M: Model>(
    c: sys::fmi2Component,
    state: sys::fmi2FMUstate,
    size: *mut usize,
) -> sys::fmi2Status {
    let call = Call::SerializedFMUstateSize;
    let body = |inst: &mut Instance<M>| {
        if let Err(s) = inst.check_call(call) {
            return s;
        }
        if size.is_null() {
            return inst.refuse(call, format_args!("size is NULL"));
        }
        // SAFETY: `state` is NULL or a handle of ours (contract).
        match unsafe { state_box(state) } {
            Some(b) => {
                // SAFETY: non-NULL and writable (contract).
                unsafe { size.write(b.blob.len()) };
                Status::Ok
            }
            None => inst.refuse(
                call,
                format_args!("FMUstate is NULL or not an FMU state of this FMU"),
            ),
        }
    };
    // SAFETY: `c` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(c, call, body) }
}

/// # Safety
/// Module contract; `out` NULL or `size` writable bytes; `state` NULL or a
/// handle.
pub unsafe fn serialize_fmu_state<M: Model>(
    c: sys::fmi2Component,
    state: sys::fmi2FMUstate,
    out: *mut sys::fmi2Byte,
    size: usize,
) -> sys::fmi2Status {
    let call = Call::SerializeFMUstate;
    let body = |inst: &mut Instance<M>| {
        if let Err(s) = inst.check_call(call) {
            return s;
        }
        // SAFETY: `state` is NULL or a handle of ours (contract).
        let Some(b) = (unsafe { state_box(state) }) else {
            return inst.refuse(
                call,
                format_args!("FMUstate is NULL or not an FMU state of this FMU"),
            );
        };
        if size < b.blob.len() {
            return inst.refuse(
                call,
                format_args!(
                    "size = {size} is smaller than the serialized size {}",
                    b.blob.len()
                ),
            );
        }
        // SAFETY: `out` is NULL or has `size` >= blob length writable bytes
        // (contract), not aliasing the blob (which is ours).
        let dst = match unsafe {
            slice_mut(
                inst,
                call,
                "serializedState",
                out as *mut u8,
                ("size", b.blob.len()),
            )
        } {
            Ok(d) => d,
            Err(s) => return s,
        };
        dst.copy_from_slice(&b.blob);
        Status::Ok
    };
    // SAFETY: `c` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(c, call, body) }
}

/// # Safety
/// Module contract; `data` NULL or `size` readable bytes; `state` NULL or
/// writable (its previous content is ignored).
pub unsafe fn deserialize_fmu_state<M: Model>(
    c: sys::fmi2Component,
    data: *const sys::fmi2Byte,
    size: usize,
    state: *mut sys::fmi2FMUstate,
) -> sys::fmi2Status {
    let call = Call::DeSerializeFMUstate;
    let body = |inst: &mut Instance<M>| {
        if let Err(s) = inst.check_call(call) {
            return s;
        }
        if state.is_null() {
            return inst.refuse(call, format_args!("FMUstate is NULL"));
        }
        if data.is_null() {
            return inst.refuse(call, format_args!("serializedState is NULL"));
        }
        // SAFETY: `data` is non-NULL with `size` readable bytes (contract).
        let bytes = match unsafe {
            slice(
                inst,
                call,
                "serializedState",
                data as *const u8,
                ("size", size),
            )
        } {
            Ok(b) => b,
            Err(s) => return s,
        };
        let s = inst.check_blob(call, bytes);
        if s != Status::Ok {
            return s;
        }
        // Always a new state object: the standard does not define reuse of
        // `*state` here, and hosts may leave garbage in it.
        // SAFETY: non-NULL and writable (contract).
        unsafe { state.write(new_state_handle(bytes.to_vec())) };
        Status::Ok
    };
    // SAFETY: `c` satisfies the module contract (forwarded).
    unsafe { with_instance::<M>(c, call, body) }
}
