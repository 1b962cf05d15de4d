//! Element-wise get and set on an FMI 3.0 instance. The master addresses a 3.0 FMU as a 2.0 one,
//! by the value reference of each element; an FMI 3.0 array is read and written whole
//! (`nValues` = its size), so a get reads each array once and picks the elements asked for, and a
//! set writes each array once, first reading the elements it is not given.

use std::ffi::c_void;

use crate::description::ModelDescription;
use crate::logger::Recorder;
use crate::{Element, ERROR, OK, WARNING};

/// fmi3GetFloat64, fmi3GetInt32, fmi3GetBoolean, ...: one shape, one value type each.
pub(crate) type Get3<T> =
    unsafe extern "C" fn(*mut c_void, *const u32, usize, *mut T, usize) -> u32;
/// fmi3SetFloat64, fmi3SetInt32, fmi3SetBoolean, ...
pub(crate) type Set3<T> =
    unsafe extern "C" fn(*mut c_void, *const u32, usize, *const T, usize) -> u32;

/// What the element-wise calls need of an instance.
pub(crate) struct Values<'i> {
    /// The live fmi3Instance.
    pub c: *mut c_void,
    pub description: &'i ModelDescription,
    pub log: &'i Recorder,
}

impl Values<'_> {
    /// The elements of these host value references, each of 3.0 type `ty`; None (with the reason
    /// in the log) when one is not an element or has another type.
    fn elements(&self, ty: &str, vrs: &[u32]) -> Option<Vec<&Element>> {
        let d = self.description;
        vrs.iter()
            .map(|&vr| {
                let Some(e) = d.elements.get(vr as usize) else {
                    self.log.note(
                        ERROR,
                        format!("{}: no variable has value reference {vr}", d.model_name),
                    );
                    return None;
                };
                if e.type_name != ty {
                    self.log.note(
                        ERROR,
                        format!(
                            "{} is a {} variable: this host reads and writes {ty} through this \
                             call, and only Float64, Int32 and Boolean variables of an FMI 3.0 FMU",
                            d.variables[vr as usize].name, e.type_name
                        ),
                    );
                    return None;
                }
                Some(e)
            })
            .collect()
    }

    /// Reads the elements `vrs` into `out`, each array once.
    pub fn get<T: Copy + Default>(
        &self,
        ty: &str,
        get: Get3<T>,
        vrs: &[u32],
        out: &mut [T],
    ) -> u32 {
        let Some(elements) = self.elements(ty, vrs) else {
            return ERROR;
        };
        let mut worst = OK;
        let mut values: Vec<T> = Vec::new();
        let mut held = None;
        for (o, e) in out.iter_mut().zip(elements) {
            if held != Some(e.vr) {
                values.clear();
                values.resize(e.len, T::default());
                // SAFETY: a live instance; one value reference and a buffer of the variable's
                // size.
                let s = unsafe { get(self.c, &e.vr, 1, values.as_mut_ptr(), e.len) };
                if s > WARNING {
                    return s;
                }
                worst = worst.max(s);
                held = Some(e.vr);
            }
            *o = values[e.index];
        }
        worst
    }

    /// Writes `v` to the elements `vrs`, each array once: an array only partly given is read
    /// first, so that its other elements keep their values.
    pub fn set<T: Copy + Default>(
        &self,
        ty: &str,
        get: Get3<T>,
        set: Set3<T>,
        vrs: &[u32],
        v: &[T],
    ) -> u32 {
        let Some(elements) = self.elements(ty, vrs) else {
            return ERROR;
        };
        let mut worst = OK;
        let mut done = vec![false; elements.len()];
        for k in 0..elements.len() {
            if done[k] {
                continue;
            }
            let array = elements[k];
            let mut values = vec![T::default(); array.len];
            let mut given = vec![false; array.len];
            for (j, e) in elements.iter().enumerate().skip(k) {
                if e.vr == array.vr {
                    values[e.index] = v[j];
                    given[e.index] = true;
                    done[j] = true;
                }
            }
            if given.contains(&false) {
                let mut current = vec![T::default(); array.len];
                // SAFETY: as in `get`.
                let s = unsafe { get(self.c, &array.vr, 1, current.as_mut_ptr(), array.len) };
                if s > WARNING {
                    return s;
                }
                for ((x, c), g) in values.iter_mut().zip(current).zip(&given) {
                    if !g {
                        *x = c;
                    }
                }
            }
            // SAFETY: a live instance; one value reference and the variable's values.
            let s = unsafe { set(self.c, &array.vr, 1, values.as_ptr(), array.len) };
            if s > WARNING {
                return s;
            }
            worst = worst.max(s);
        }
        worst
    }
}
