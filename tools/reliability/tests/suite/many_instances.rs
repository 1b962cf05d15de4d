//! 1000 controller instances (500 linear2x2, 500 three_tanks), each with its own inputs and
//! gains from its own seed, stepped concurrently by 8 threads that take (round, instance)
//! tickets from a shared counter — so consecutive steps of one instance usually run on
//! different threads — give bit-identical outputs and final FMU states to the same instances
//! created and stepped one at a time. Any shared mutable state (statics, a shared logger,
//! caches) would show up as a difference.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use fmi2_slave::fmustate::fnv1a64;
use fmi_host::call;
use reliability::host::{Fixture, Inst, Recorder, OK};
use reliability::rng::Rng;

const INSTANCES: usize = 1000;
/// Control cycles per instance (fewer in an unoptimised build, where this is only a smoke test;
/// the figures come from `--release`).
const ROUNDS: usize = if cfg!(debug_assertions) { 20 } else { 150 };
const THREADS: usize = 8;

/// What one instance does, derived from its seed.
struct Plan {
    fixture: usize,
    kp: f64,
    y0: [f64; 2],
    freq: [f64; 2],
    setpoint: [f64; 2],
    noise_seed: u64,
    mode: i32,
}

fn plan(i: usize) -> Plan {
    let mut r = Rng::new(0x5eed_0000 + i as u64);
    Plan {
        fixture: i % 2,
        kp: r.range(0.5, 5.0),
        y0: [r.range(-0.5, 0.5), r.range(-0.5, 0.5)],
        freq: [r.range(0.1, 3.0), r.range(0.1, 3.0)],
        setpoint: [r.range(-1.0, 1.0), r.range(-1.0, 1.0)],
        noise_seed: r.next_u64(),
        mode: if r.chance(0.1) { 2 } else { 0 },
    }
}

/// One instance's run state.
struct Run<'a> {
    inst: Inst<'a>,
    rec: Recorder,
    rng: Rng,
    plan: Plan,
    round: usize,
    hash: u64,
    t: f64,
    last_thread: Option<std::thread::ThreadId>,
}

fn start<'a>(fx: &'a [Fixture; 2], i: usize) -> Run<'a> {
    let p = plan(i);
    let f = &fx[p.fixture];
    let rec = Recorder::new();
    let inst = Inst::ready(f, &format!("inst-{i}"), &rec, 0.0).expect("instance");
    assert_eq!(inst.set_real(&[f.vr("Kp[1]")], &[p.kp]), OK);
    let mode = [f.vr("mode")];
    // SAFETY: live instance, arrays of length 1.
    let s = unsafe { call!(f.fns.set_integer)(inst.c, mode.as_ptr(), 1, &p.mode) };
    assert_eq!(s, OK);
    Run {
        inst,
        rec,
        rng: Rng::new(p.noise_seed),
        plan: p,
        round: 0,
        hash: 0,
        t: 0.0,
        last_thread: None,
    }
}

impl Run<'_> {
    fn step(&mut self) {
        let f = self.inst.fx;
        let h = f.config.sample_period;
        let k = self.round as f64;
        let p = &self.plan;
        let y: Vec<f64> = (0..2)
            .map(|j| p.y0[j] + (p.freq[j] * k * h).sin() + 0.01 * self.rng.normal())
            .collect();
        let vrs = [
            f.vr("y[1]"),
            f.vr("y[2]"),
            f.vr("setpoint[1]"),
            f.vr("setpoint[2]"),
        ];
        let vals = [y[0], y[1], p.setpoint[0], p.setpoint[1]];
        assert_eq!(self.inst.set_real(&vrs, &vals), OK);
        let outs: Vec<u32> = ["u[1]", "u[2]", "F[1]", "F[2]", "y_f[1]", "dy[2]"]
            .iter()
            .map(|n| f.vr(n))
            .collect();
        let mut v = vec![0.0; outs.len()];
        assert_eq!(self.inst.get_real(&outs, &mut v), OK);
        assert_eq!(self.inst.do_step(self.t, h), OK);
        self.t += h;
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_bits().to_le_bytes()).collect();
        self.hash = fnv1a64(&[self.hash.to_le_bytes().as_slice(), &bytes].concat());
        self.round += 1;
    }

    /// Hash of the outputs so far and of the final serialized FMU state, plus log count.
    fn finish(&self) -> (u64, u64, usize) {
        let f = &self.inst.fx.fns;
        let c = self.inst.c;
        let mut st = std::ptr::null_mut();
        let mut size = 0usize;
        // SAFETY: live instance; buffer of the stated size; state freed.
        let blob = unsafe {
            assert_eq!(call!(f.get_fmu_state)(c, &mut st), OK);
            assert_eq!(call!(f.serialized_fmu_state_size)(c, st, &mut size), OK);
            let mut b = vec![0u8; size];
            assert_eq!(
                call!(f.serialize_fmu_state)(c, st, b.as_mut_ptr() as *mut _, size),
                OK
            );
            assert_eq!(call!(f.free_fmu_state)(c, &mut st), OK);
            b
        };
        (self.hash, fnv1a64(&blob), self.rec.len())
    }
}

#[test]
fn thousand_instances_concurrent_equals_one_by_one() {
    let _serial = crate::serial();
    let fx = [
        Fixture::example("linear2x2"),
        Fixture::example("three_tanks"),
    ];
    // One by one: each instance created, stepped to the end, measured, freed.
    let serial: Vec<(u64, u64, usize)> = (0..INSTANCES)
        .map(|i| {
            let mut r = start(&fx, i);
            for _ in 0..ROUNDS {
                r.step();
            }
            r.finish()
        })
        .collect();
    // All alive at once, stepped by THREADS threads in (round, instance) ticket order.
    let runs: Vec<Mutex<Run>> = (0..INSTANCES).map(|i| Mutex::new(start(&fx, i))).collect();
    let ticket = AtomicUsize::new(0);
    let moved = AtomicUsize::new(0);
    let steps = AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..THREADS {
            s.spawn(|| {
                let me = std::thread::current().id();
                loop {
                    let t = ticket.fetch_add(1, Ordering::Relaxed);
                    if t >= INSTANCES * ROUNDS {
                        break;
                    }
                    let (round, i) = (t / INSTANCES, t % INSTANCES);
                    loop {
                        let mut r = runs[i].lock().expect("lock");
                        if r.round == round {
                            r.step();
                            if r.last_thread.is_some_and(|t| t != me) {
                                moved.fetch_add(1, Ordering::Relaxed);
                            }
                            r.last_thread = Some(me);
                            steps.fetch_add(1, Ordering::Relaxed);
                            break;
                        }
                        drop(r);
                        std::thread::yield_now();
                    }
                }
            });
        }
    });
    assert_eq!(steps.load(Ordering::Relaxed), INSTANCES * ROUNDS);
    let moved = moved.load(Ordering::Relaxed);
    eprintln!(
        "{moved} of {} steps ran on another thread than the instance's previous step",
        INSTANCES * ROUNDS
    );
    assert!(
        moved * 10 > INSTANCES * ROUNDS,
        "instances rarely changed threads ({moved})"
    );
    let mut differ = Vec::new();
    for (i, r) in runs.iter().enumerate() {
        let r = r.lock().expect("lock");
        let got = r.finish();
        if got != serial[i] {
            differ.push((i, got, serial[i]));
        }
    }
    drop(runs);
    assert!(
        differ.is_empty(),
        "{} of {INSTANCES} instances differ between concurrent and one-by-one stepping, e.g. {:?}",
        differ.len(),
        &differ[..differ.len().min(5)]
    );
}
