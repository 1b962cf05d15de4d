//! The generators: legal calls from the shadow, hostile calls with any arguments.

use crate::host::Fixture;
use crate::rng::Rng;
use fmi2_slave::fmustate::{self, checksum, HEADER_LEN, TRAILER_LEN};
use fmi2_slave::model_description::{parse_element, Causality, ScalarType, Variability};
use modelfree_fmu::variables::{Binding, Named};

use super::exec::*;
use super::ops::*;
use super::shadow::*;
use super::*;

// ---- generation ------------------------------------------------------------------------------

/// What the generator knows about the variables.
pub(crate) struct Vars {
    pub(crate) real_all: Vec<u32>,
    pub(crate) real_outputs: Vec<u32>,
    pub(crate) y: Vec<u32>,
    pub(crate) inputs_other: Vec<u32>,
    pub(crate) tunables: Vec<(u32, String)>,
    pub(crate) fixed: Vec<(u32, String)>,
    pub(crate) int_all: Vec<u32>,
    pub(crate) mode: Option<u32>,
    pub(crate) bool_all: Vec<u32>,
    pub(crate) string_all: Vec<u32>,
    pub(crate) max_vr: u32,
    pub(crate) m: usize,
}

impl Vars {
    pub(crate) fn new(fx: &Fixture) -> Vars {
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
                        Causality::Input if parse_element(&var.name).0 == Binding::Y(0).base() => {
                            v.y.push(vr)
                        }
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
                    if var.name == Binding::Mode.name() {
                        v.mode = Some(vr);
                    }
                }
                ScalarType::Boolean => v.bool_all.push(vr),
                ScalarType::String => v.string_all.push(vr),
                // The writer refuses Enumeration: no modelfree FMU has one.
                ScalarType::Enumeration => {}
            }
        }
        v
    }
}

pub(crate) const SPECIAL: [f64; 22] = [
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

pub(crate) struct Gen {
    pub(crate) rng: Rng,
    pub(crate) opts: Options,
    /// y random walk.
    pub(crate) y: Vec<f64>,
    /// Blobs serialized so far (for deserialisation and corruption).
    pub(crate) blobs: Vec<Vec<u8>>,
    /// The GUID hash the layer puts in the fixture's blobs.
    pub(crate) guid_hash: u64,
}

impl Gen {
    pub(crate) fn any_f64(&mut self) -> f64 {
        match self.rng.below(4) {
            0 | 1 => *self.rng.pick(&SPECIAL),
            2 => self.rng.normal() * 10f64.powi(self.rng.below(13) as i32 - 6),
            _ => f64::from_bits(self.rng.next_u64()),
        }
    }

    /// A value for a structural parameter (window, sample_period): hostile but affordable
    /// unless `expensive`.
    pub(crate) fn structural(&mut self, is_window: bool) -> f64 {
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

    pub(crate) fn vr_any(&mut self, v: &Vars) -> u32 {
        match self.rng.below(6) {
            0 => v.max_vr + 1 + self.rng.below(5) as u32,
            1 => *self.rng.pick(&[u32::MAX, u32::MAX - 1, 1 << 31, 1000]),
            2 if !v.int_all.is_empty() => *self.rng.pick(&v.int_all),
            _ => self.rng.below(v.max_vr as usize + 1) as u32,
        }
    }

    /// A length and (vr array, value array presence) with the safety invariant: a non-NULL
    /// array is at least as long as the length passed; huge lengths only with NULL vr.
    pub(crate) fn lens(&mut self) -> (usize, bool, bool) {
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

    pub(crate) fn vr_array(&mut self, v: &Vars, n: usize, present: bool, pool: &[u32]) -> Ptr<u32> {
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

    pub(crate) fn hostile(&mut self, v: &Vars, sh: &Shadow) -> Op {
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

    pub(crate) fn handle_any(&mut self) -> Handle {
        match self.rng.below(5) {
            0 => Handle::Null,
            1 => Handle::Foreign,
            _ => Handle::Slot(self.rng.below(SLOTS)),
        }
    }

    /// A corrupted, truncated, extended, random, or crafted (checksum fixed) state blob.
    pub(crate) fn bad_blob(&mut self) -> Op {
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
    pub(crate) fn crafted_payload(&mut self, b: &[u8]) -> Option<Vec<u8>> {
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

    pub(crate) fn legal(&mut self, v: &Vars, sh: &Shadow, occ: [bool; SLOTS]) -> Option<Op> {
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
                    vals: Ptr::Arr(vec![self.rng.below(4) as i32]),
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

    pub(crate) fn legal_read(&mut self, v: &Vars) -> Op {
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

    pub(crate) fn legal_inputs(&mut self, v: &Vars) -> Op {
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

    pub(crate) fn legal_tunable(&mut self, v: &Vars) -> Op {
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

    pub(crate) fn legal_structural(&mut self, v: &Vars) -> Op {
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

    pub(crate) fn legal_state_op(&mut self, occ: [bool; SLOTS]) -> Op {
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
