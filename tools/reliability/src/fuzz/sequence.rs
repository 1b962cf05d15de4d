//! The sequence builder: one sequence of calls, its replay without the refused calls, and the run.

use crate::host::{Fixture, DISCARD, ERROR, FATAL, OK, WARNING};
use crate::rng::Rng;
use fmi2_slave::fmustate;
use std::ffi::CString;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use super::exec::*;
use super::gen::*;
use super::ops::*;
use super::shadow::*;
use super::*;

// ---- driver ----------------------------------------------------------------------------------

/// Sequence seed from the run seed and the sequence number.
pub fn sequence_seed(seed: u64, k: u64) -> u64 {
    let mut r = Rng::new(seed ^ k.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    r.next_u64()
}

/// Watchdog: aborts the process when the current call takes too long.
pub(crate) struct Watchdog {
    pub(crate) started: Arc<AtomicU64>,
    pub(crate) what: Arc<std::sync::Mutex<String>>,
    pub(crate) stop: Arc<std::sync::atomic::AtomicBool>,
    pub(crate) t0: Instant,
    pub(crate) handle: Option<std::thread::JoinHandle<()>>,
}

impl Watchdog {
    pub(crate) fn new(timeout: Duration) -> Watchdog {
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
    pub(crate) fn enter(&self, what: impl FnOnce() -> String) {
        if let Ok(mut g) = self.what.lock() {
            *g = what();
        }
        self.started
            .store(self.t0.elapsed().as_millis() as u64, Ordering::Relaxed);
    }
    pub(crate) fn leave(&self) {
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
pub(crate) struct Entry {
    pub(crate) op: Op,
    pub(crate) shadow: Shadow,
    pub(crate) out: Outcome,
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

pub(crate) fn sequence(fx: &Fixture, opts: &Options, vars: &Vars, k: u64, wd: &Watchdog) -> Stats {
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
        // instances sample at the same calls. Every output type samples: Real, Integer
        // (bad_samples, tune_status) and Boolean (u_runaway).
        let read_with_effect = refused
            && matches!(
                op,
                Op::GetReal { .. } | Op::GetInteger { .. } | Op::GetBoolean { .. }
            )
            && !new
                .iter()
                .any(|r| r.message.contains("illegal call sequence"));
        if refused {
            stats.refusals += 1;
            if let Some(b) = &snap_before {
                stats.calls += 4;
                if let Some(a) = env.snapshot() {
                    if &a != b
                        && matches!(
                            op,
                            Op::GetReal { .. } | Op::GetInteger { .. } | Op::GetBoolean { .. }
                        )
                    {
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
pub(crate) fn checkpoint_ops(v: &Vars, sh: &Shadow) -> Vec<Op> {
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
