//! A seeded sequence fuzzer of the FMI 3.0 entry points: random calls, legal and hostile (wrong
//! states, unknown and wrongly typed value references, wrong `nValues`, NULL arrays with
//! non-zero sizes, bad times and steps, unsupported functions, foreign FMU states, a panic),
//! checked after each call against what the standard and the layer promise:
//! * every status is an `fmi3Status`;
//! * in state Fatal every call answers `fmi3Fatal`;
//! * a call its row of the state table does not allow, and every unsupported function,
//!   answers `fmi3Error` and leaves the state as it was;
//! * no panic crosses the boundary (a panic would abort this test).

use std::ffi::c_char;
use std::ptr::{null, null_mut};

use super::*;
use crate::fmi3::{allowed_states, call, state_of, Fmi3Call};
use crate::instance::Instance;
use crate::state::State;

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[self.below(xs.len() as u64) as usize]
    }
}

fn state(h: &Host) -> State {
    // SAFETY: `h.inst` is a live instance of this library's `Twin` (made by Host::new).
    unsafe { &*(h.inst as *const Instance<Twin>) }.state()
}

/// One random call on `h`: the 3.0 function's name and its status.
fn one_call(
    h: &Host,
    rng: &mut Rng,
    time: f64,
    states: &mut Vec<fmi3FMUState>,
) -> (&'static str, fmi3Status) {
    let i = h.inst;
    let vrs = [
        vr("y"),
        vr("u"),
        vr("gain"),
        vr("steps"),
        vr("enabled"),
        vr("label"),
        0,
        999,
    ];
    let nvr = rng.below(3) as usize;
    let picked: Vec<u32> = (0..nvr).map(|_| rng.pick(&vrs)).collect();
    let n = rng.below(5) as usize;
    let null_vr = rng.below(8) == 0;
    let null_values = rng.below(8) == 0;
    let vr_ptr = if null_vr { null() } else { picked.as_ptr() };
    let mut f = [0.5f64; 4];
    let mut k = [1i32; 4];
    let mut b = [true; 4];
    let mut s: [*const c_char; 4] = [c"x".as_ptr(); 4];
    let fp = if null_values {
        null_mut()
    } else {
        f.as_mut_ptr()
    };
    // SAFETY: every array is NULL (what is being tested: the FMU must not read it) or holds 4
    // elements, at least `n`; the FMU states are this library's or NULL.
    unsafe {
        // Steps weigh most (the sequences must get deep); a panic is asked for rarely.
        let op = match rng.below(96) {
            x @ 0..=14 => x,
            15..=19 => 0,
            20..=24 => 1,
            25..=94 => 2,
            _ => 15,
        };
        match op {
            0 => (
                "fmi3EnterInitializationMode",
                api::fmi3EnterInitializationMode(i, false, 0.0, 0.0, rng.below(2) == 0, 4.0),
            ),
            1 => (
                "fmi3ExitInitializationMode",
                api::fmi3ExitInitializationMode(i),
            ),
            2 | 3 => {
                let t = if rng.below(6) == 0 { time + 1.0 } else { time };
                let step = rng.pick(&[0.1, 0.1, 0.25, 0.0, -1.0, f64::NAN, 5.0]);
                let (mut e, mut term, mut early, mut last) = (false, false, false, 0.0);
                let nul = rng.below(10) == 0;
                let e_ptr: *mut bool = if nul { null_mut() } else { &mut e };
                (
                    "fmi3DoStep",
                    api::fmi3DoStep(i, t, step, true, e_ptr, &mut term, &mut early, &mut last),
                )
            }
            4 => ("fmi3SetFloat64", api::fmi3SetFloat64(i, vr_ptr, nvr, fp, n)),
            5 => ("fmi3GetFloat64", api::fmi3GetFloat64(i, vr_ptr, nvr, fp, n)),
            6 => {
                k[0] = rng.pick(&[0, 1, 3, 7]);
                (
                    "fmi3SetInt32",
                    api::fmi3SetInt32(i, vr_ptr, nvr, k.as_ptr(), n),
                )
            }
            7 => (
                "fmi3GetInt32",
                api::fmi3GetInt32(i, vr_ptr, nvr, k.as_mut_ptr(), n),
            ),
            8 => (
                "fmi3SetBoolean",
                api::fmi3SetBoolean(i, vr_ptr, nvr, b.as_ptr(), n),
            ),
            9 => (
                "fmi3GetBoolean",
                api::fmi3GetBoolean(i, vr_ptr, nvr, b.as_mut_ptr(), n),
            ),
            10 => (
                "fmi3GetString",
                api::fmi3GetString(i, vr_ptr, nvr, s.as_mut_ptr(), n),
            ),
            11 => ("fmi3Terminate", api::fmi3Terminate(i)),
            12 => ("fmi3Reset", api::fmi3Reset(i)),
            13 => match rng.below(4) {
                0 => {
                    let mut st = null_mut();
                    let r = api::fmi3GetFMUState(i, &mut st);
                    if !st.is_null() {
                        states.push(st);
                    }
                    ("fmi3GetFMUState", r)
                }
                1 => {
                    let st = if states.is_empty() || rng.below(4) == 0 {
                        // A foreign handle: the FMU must refuse it without reading it.
                        f.as_mut_ptr() as fmi3FMUState
                    } else {
                        states[rng.below(states.len() as u64) as usize]
                    };
                    ("fmi3SetFMUState", api::fmi3SetFMUState(i, st))
                }
                2 => {
                    let st = states.last().copied().unwrap_or(null_mut());
                    let mut size = 0usize;
                    (
                        "fmi3SerializedFMUStateSize",
                        api::fmi3SerializedFMUStateSize(i, st, &mut size),
                    )
                }
                _ => {
                    let cats = [c"logAll".as_ptr(), c"nope".as_ptr()];
                    (
                        "fmi3SetDebugLogging",
                        api::fmi3SetDebugLogging(i, true, rng.below(3) as usize, cats.as_ptr()),
                    )
                }
            },
            14 => {
                let name = rng.pick(&[
                    "fmi3GetFloat32",
                    "fmi3EnterEventMode",
                    "fmi3EnterStepMode",
                    "fmi3UpdateDiscreteStates",
                    "fmi3GetClock",
                ]);
                let r = match name {
                    "fmi3GetFloat32" => api::fmi3GetFloat32(i, vr_ptr, nvr, null_mut(), n),
                    "fmi3EnterEventMode" => api::fmi3EnterEventMode(i),
                    "fmi3EnterStepMode" => api::fmi3EnterStepMode(i),
                    "fmi3GetClock" => api::fmi3GetClock(i, vr_ptr, nvr, null_mut()),
                    // NULL outputs: a refused call touches no argument.
                    _ => api::fmi3UpdateDiscreteStates(
                        i,
                        null_mut(),
                        null_mut(),
                        null_mut(),
                        null_mut(),
                        null_mut(),
                        null_mut(),
                    ),
                };
                (name, r)
            }
            _ => {
                // Ask for a panic at a near step (the layer must turn it into fmi3Fatal).
                let at = [rng.pick(&[1i32, 2, 3])];
                (
                    "fmi3SetInt32",
                    api::fmi3SetInt32(i, &vr("panic_at_step"), 1, at.as_ptr(), 1),
                )
            }
        }
    }
}

#[test]
fn random_call_sequences_keep_every_promise() {
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let mut by_status = [0usize; 5];
    let mut steps_ok = 0;
    for _ in 0..300 {
        let h = Host::new();
        let mut states = Vec::new();
        for _ in 0..60 {
            let before = state(&h);
            // SAFETY: a live instance.
            let time = unsafe { &*(h.inst as *const Instance<Twin>) }.time();
            let (name, status) = one_call(&h, &mut rng, time, &mut states);
            assert!(status <= fmi3Status_fmi3Fatal, "{name}: status {status}");
            by_status[status as usize] += 1;
            let after = state(&h);
            if before == State::Fatal {
                assert_eq!(status, fmi3Status_fmi3Fatal, "{name} in Fatal");
                continue;
            }
            let refused = matches!(call(name), Some(Fmi3Call::Refused(_)));
            if refused || !allowed_states(name).contains(&state_of(before)) {
                assert_eq!(
                    status,
                    fmi3Status_fmi3Error,
                    "{name} in {before:?}: {}",
                    h.last()
                );
                assert_eq!(after, before, "{name} refused but changed the state");
            }
            if name == "fmi3DoStep" && status == fmi3Status_fmi3OK {
                steps_ok += 1;
            }
        }
        for mut st in states {
            // SAFETY: handles of this instance, freed once.
            unsafe { api::fmi3FreeFMUState(h.inst, &mut st) };
        }
    }
    // The sequences reach deep: many steps done, and every status but Warning and Discard seen.
    // (seed 0x2545f4914f6cdd1d: 18 000 calls, 1506 steps done; OK 2660, Error 14 343, Fatal 997)
    assert!(steps_ok > 1000, "{steps_ok} steps");
    assert!(
        by_status[0] > 2000 && by_status[3] > 5000 && by_status[4] > 100,
        "{by_status:?}"
    );
}
