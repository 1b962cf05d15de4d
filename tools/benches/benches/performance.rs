//! Criterion benchmarks of one control cycle (run by scripts/bench-performance, which writes
//! the tables of reports/performance/ from the results):
//!
//! * `core_step/{steady,moving}/{10,100,1000}`: `Controller::step` of the paper's 2x2
//!   controller, both windows at 10/100/1000 taps;
//! * `c_api/{set-step-get,set-get-step}-{steady,moving}/{taps}`: the same controller packaged as an
//!   FMU, through the C API from a libloading host: fmi2SetReal(y[1], y[2], setpoint[1],
//!   setpoint[2]), fmi2DoStep and fmi2GetReal(u[1], u[2]), in the two orders a master uses;
//! * `c_api/passthrough{,_c}-{set-step-get,set-get-step}/{1in1out,4in2out}`: the same harness on
//!   the pass-through FMUs (the API floor), in Rust on the same generic FMI layer as the
//!   controller, and in C (tools/benches/c/passthrough.c), measured in the same run;
//! * `parts/*`: pieces of the cycle (a full state copy, the FMU's checkpoint, one estimator
//!   push, the reference generator) beside prototypes of the recommended changes (tools/benches/src/proto.rs);
//! * `fmu_state/{get,set}/{taps}`: fmi2GetFMUstate (into a state handle it reuses) and
//!   fmi2SetFMUstate of the controller FMU, what a master that rolls steps back pays;
//! * `fma/*`: the machine's floating-point rate (register-only FMA/mul+add loops), a dot
//!   product with a single running sum, and core's direct FIR (`Taps::apply`) at 1000 taps.
//!
//! The FMUs come from `MODELFREE_BENCH_FMUS` (default target/bench-fmus, made by bench-prepare).
//! Measurement and warm-up times: `MODELFREE_BENCH_MEASURE_S` (default 1), `..._WARMUP_S`
//! (default 0.3).

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use fmi_host::{Fmu, Instance};
use modelfree_bench::setup::{config_with_taps, Inputs, Regime, TAPS};
use modelfree_core::controller::{Controller, Reference, Sample};
use modelfree_fmu::variables::{
    Binding::{Setpoint, U, Y},
    Named,
};

const H: f64 = 0.01;

fn core_step(c: &mut Criterion) {
    let inputs = Inputs::new();
    let mut g = c.benchmark_group("core_step");
    for regime in Regime::ALL {
        for taps in TAPS {
            let cfg = config_with_taps(taps);
            assert_eq!(cfg.sample_period, H);
            let mut ctrl = Controller::new(&cfg).expect("valid configuration");
            let mut k: u64 = 0;
            let cycle = |ctrl: &mut Controller, k: &mut u64| {
                let y = inputs.y(*k);
                let sp = regime.setpoint(*k);
                let s = Sample {
                    t: *k as f64 * H,
                    y: &y,
                    reference: Reference::Setpoint(&sp),
                    u_applied: None,
                };
                ctrl.step(black_box(&s)).expect("step");
                *k += 1;
                black_box(ctrl.u()[0]);
            };
            // Fill the windows (and, for sliding moments, both accumulators) first.
            for _ in 0..3 * taps + 10 {
                cycle(&mut ctrl, &mut k);
            }
            g.bench_function(BenchmarkId::new(regime.name(), taps), |b| {
                b.iter(|| cycle(&mut ctrl, &mut k))
            });
        }
    }
    g.finish();
}

/// Order of the calls in one cycle.
#[derive(Clone, Copy)]
enum Pattern {
    /// set inputs, fmi2DoStep, get outputs (the brief's order; u read after the step is the
    /// sample at the step's end with the inputs held, redone when the next inputs arrive).
    SetStepGet,
    /// set inputs, get outputs (direct feedthrough: u(t) from y(t)), fmi2DoStep: the order of
    /// python/modelfree_py/closed_loop.py.
    SetGetStep,
}

impl Pattern {
    const ALL: [Pattern; 2] = [Pattern::SetStepGet, Pattern::SetGetStep];
    fn name(self) -> &'static str {
        match self {
            Pattern::SetStepGet => "set-step-get",
            Pattern::SetGetStep => "set-get-step",
        }
    }
}

struct Cycle<'a> {
    inst: Instance<'a>,
    vr_in: Vec<u32>,
    vr_out: Vec<u32>,
    values: Vec<f64>,
    out: Vec<f64>,
    k: u64,
}

impl Cycle<'_> {
    #[inline]
    fn run(&mut self, pattern: Pattern) {
        let t = self.k as f64 * H;
        match pattern {
            Pattern::SetStepGet => {
                self.inst.set(&self.vr_in, &self.values);
                self.inst.step(t, H);
                self.inst.get(&self.vr_out, &mut self.out);
            }
            Pattern::SetGetStep => {
                self.inst.set(&self.vr_in, &self.values);
                self.inst.get(&self.vr_out, &mut self.out);
                self.inst.step(t, H);
            }
        }
        self.k += 1;
        black_box(&self.out);
    }
}

fn c_api(c: &mut Criterion) {
    let dir = modelfree_bench::fmu_dir();
    let inputs = Inputs::new();
    let mut g = c.benchmark_group("c_api");
    // The API floor first, then the controller, all in this one run.
    let rust_floor =
        Fmu::load(&dir.join("passthrough.fmu")).expect("passthrough.fmu (run bench-prepare)");
    let c_floor =
        Fmu::load_dir(&dir.join("passthrough_c")).expect("passthrough_c (run bench-prepare)");
    for (floor, pt) in [("passthrough", &rust_floor), ("passthrough_c", &c_floor)] {
        for pattern in Pattern::ALL {
            for (label, vr_in, vr_out) in [
                ("1in1out", vec!["y"], vec!["u"]),
                ("4in2out", vec!["y", "gain", "y", "gain"], vec!["u", "u"]),
            ] {
                let inst = pt.instance("floor", &[]).expect("instantiate passthrough");
                let n_in = vr_in.len();
                let mut cy = Cycle {
                    inst,
                    vr_in: pt.vrs(&vr_in),
                    vr_out: pt.vrs(&vr_out),
                    values: vec![0.0; n_in],
                    out: vec![0.0; vr_out.len()],
                    k: 0,
                };
                g.bench_function(
                    BenchmarkId::new(format!("{floor}-{}", pattern.name()), label),
                    |b| {
                        b.iter(|| {
                            let y = inputs.y(cy.k);
                            cy.values[0] = y[0];
                            if n_in == 4 {
                                cy.values[1] = 1.0;
                                cy.values[2] = y[1];
                                cy.values[3] = 1.0;
                            }
                            cy.run(pattern)
                        })
                    },
                );
            }
        }
    }
    for taps in TAPS {
        let fmu = Fmu::load(&dir.join(format!("controller_taps{taps}.fmu")))
            .expect("controller FMU (run bench-prepare)");
        // One instance for every order and regime: fmi2Instantiate computes the stability
        // report, which takes seconds at 1000 taps. Criterion's warm-up absorbs each switch.
        let inst = fmu
            .instance("controller", &[])
            .expect("instantiate controller");
        let mut cy = Cycle {
            inst,
            vr_in: fmu.vrs(&[Y(0), Y(1), Setpoint(0), Setpoint(1)].map(|b| b.name())),
            vr_out: fmu.vrs(&[U(0), U(1)].map(|b| b.name())),
            values: vec![0.0; 4],
            out: vec![0.0; 2],
            k: 0,
        };
        for pattern in Pattern::ALL {
            for regime in Regime::ALL {
                let run = |cy: &mut Cycle| {
                    let y = inputs.y(cy.k);
                    let sp = regime.setpoint(cy.k);
                    cy.values.copy_from_slice(&[y[0], y[1], sp[0], sp[1]]);
                    cy.run(pattern);
                };
                for _ in 0..3 * taps + 10 {
                    run(&mut cy);
                }
                g.bench_function(
                    BenchmarkId::new(format!("{}-{}", pattern.name(), regime.name()), taps),
                    |b| b.iter(|| run(&mut cy)),
                );
            }
        }
    }
    g.finish();
}

/// fmi2GetFMUstate and fmi2SetFMUstate on a running controller (a master rolling a step back).
fn fmu_state(c: &mut Criterion) {
    let dir = modelfree_bench::fmu_dir();
    let inputs = Inputs::new();
    let mut g = c.benchmark_group("fmu_state");
    for taps in TAPS {
        let fmu = Fmu::load(&dir.join(format!("controller_taps{taps}.fmu")))
            .expect("controller FMU (run bench-prepare)");
        let mut inst = fmu
            .instance("controller", &[])
            .expect("instantiate controller");
        let vr_in = fmu.vrs(&[Y(0), Y(1), Setpoint(0), Setpoint(1)].map(|b| b.name()));
        let vr_out = fmu.vrs(&[U(0), U(1)].map(|b| b.name()));
        let mut u = [0.0; 2];
        for k in 0..3 * taps + 10 {
            let y = inputs.y(k as u64);
            inst.set(&vr_in, &[y[0], y[1], 1.0, 0.5]);
            inst.get(&vr_out, &mut u);
            inst.step(k as f64 * H, H);
        }
        inst.save_state();
        g.bench_function(BenchmarkId::new("get", taps), |b| {
            b.iter(|| inst.save_state())
        });
        g.bench_function(BenchmarkId::new("set", taps), |b| {
            b.iter(|| inst.restore_state())
        });
    }
    g.finish();
}

/// A dot product with a single running sum (each addition waits for the previous one).
fn dot_sequential(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(target_arch = "x86_64")]
mod peak {
    use std::arch::x86_64::*;

    /// Register-only multiply-adds per call of each kernel.
    pub const REPS: usize = 1024;

    /// Scalar mulsd + addsd, 16 independent chains (what scalar code can reach).
    pub fn scalar(x: f64, y: f64) -> f64 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe {
            let (vx, vy) = (_mm_set_sd(x), _mm_set_sd(y));
            let mut acc = [_mm_set_sd(1.0); 16];
            for _ in 0..REPS {
                for a in acc.iter_mut() {
                    *a = _mm_add_sd(_mm_mul_sd(*a, vx), vy);
                }
            }
            acc.iter().map(|a| _mm_cvtsd_f64(*a)).sum()
        }
    }
    pub const SCALAR_FMA: usize = REPS * 16;

    /// SSE2 mulpd + addpd, 16 independent 2-wide chains (the x86-64 baseline the FMUs are
    /// built for: no FMA instruction, 2 lanes).
    pub fn sse2(x: f64, y: f64) -> f64 {
        // SAFETY: SSE2 is part of the x86-64 baseline.
        unsafe {
            let (vx, vy) = (_mm_set1_pd(x), _mm_set1_pd(y));
            let mut acc = [_mm_set1_pd(1.0); 16];
            for _ in 0..REPS {
                for a in acc.iter_mut() {
                    *a = _mm_add_pd(_mm_mul_pd(*a, vx), vy);
                }
            }
            let mut s = _mm_setzero_pd();
            for a in acc {
                s = _mm_add_pd(s, a);
            }
            let mut out = [0.0; 2];
            _mm_storeu_pd(out.as_mut_ptr(), s);
            out[0] + out[1]
        }
    }
    pub const SSE2_FMA: usize = REPS * 16 * 2;

    /// AVX2 FMA, 12 independent 4-wide chains.
    #[target_feature(enable = "avx2,fma")]
    unsafe fn avx2_inner(x: f64, y: f64) -> f64 {
        let (vx, vy) = (_mm256_set1_pd(x), _mm256_set1_pd(y));
        let mut acc = [_mm256_set1_pd(1.0); 12];
        for _ in 0..REPS {
            for a in acc.iter_mut() {
                *a = _mm256_fmadd_pd(*a, vx, vy);
            }
        }
        let mut s = _mm256_setzero_pd();
        for a in acc {
            s = _mm256_add_pd(s, a);
        }
        let mut out = [0.0; 4];
        _mm256_storeu_pd(out.as_mut_ptr(), s);
        out.iter().sum()
    }
    pub fn avx2(x: f64, y: f64) -> Option<f64> {
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            // SAFETY: the features were detected at run time.
            Some(unsafe { avx2_inner(x, y) })
        } else {
            None
        }
    }
    pub const AVX2_FMA: usize = REPS * 12 * 4;

    /// AVX-512 FMA, 16 independent 8-wide chains.
    #[target_feature(enable = "avx512f")]
    unsafe fn avx512_inner(x: f64, y: f64) -> f64 {
        let (vx, vy) = (_mm512_set1_pd(x), _mm512_set1_pd(y));
        let mut acc = [_mm512_set1_pd(1.0); 16];
        for _ in 0..REPS {
            for a in acc.iter_mut() {
                *a = _mm512_fmadd_pd(*a, vx, vy);
            }
        }
        let mut s = _mm512_setzero_pd();
        for a in acc {
            s = _mm512_add_pd(s, a);
        }
        _mm512_reduce_add_pd(s)
    }
    pub fn avx512(x: f64, y: f64) -> Option<f64> {
        if is_x86_feature_detected!("avx512f") {
            // SAFETY: the feature was detected at run time.
            Some(unsafe { avx512_inner(x, y) })
        } else {
            None
        }
    }
    pub const AVX512_FMA: usize = REPS * 16 * 8;
}

fn fma(c: &mut Criterion) {
    let mut g = c.benchmark_group("fma");
    // x < 1 keeps the chains bounded (a -> a x + y converges).
    let (x, y) = (0.999_999, 1e-6);
    let a: Vec<f64> = (0..1024).map(|i| 1.0 + i as f64 * 1e-3).collect();
    let b: Vec<f64> = (0..1024).map(|i| 0.5 - i as f64 * 1e-4).collect();
    g.bench_function("dot_sequential_1024", |bn| {
        bn.iter(|| dot_sequential(black_box(&a), black_box(&b)))
    });
    // The direct FIR as core evaluates it (`Taps::apply`), 1000 taps.
    {
        use modelfree_core::estimator::streaming::Evaluation;
        use modelfree_core::estimator::Estimator;
        let cfg = config_with_taps(1000);
        let mut spec = cfg.channel[0].estimator.spec(1).expect("valid estimator");
        spec.evaluation = Evaluation::Direct;
        let mut est = Estimator::new(&spec, cfg.sample_period).expect("valid estimator");
        for i in 0..1000 {
            est.push((i as f64 * 0.01).sin()).expect("finite");
        }
        let taps = est.taps(0).clone();
        let window = est.window().to_vec();
        g.bench_function(format!("fir_apply_core_{}", taps.len()), |bn| {
            bn.iter(|| black_box(&taps).apply(black_box(&window)))
        });
    }
    #[cfg(target_arch = "x86_64")]
    {
        g.bench_function(format!("scalar_mul_add_{}", peak::SCALAR_FMA), |bn| {
            bn.iter(|| peak::scalar(black_box(x), black_box(y)))
        });
        g.bench_function(format!("sse2_mul_add_{}", peak::SSE2_FMA), |bn| {
            bn.iter(|| peak::sse2(black_box(x), black_box(y)))
        });
        if peak::avx2(x, y).is_some() {
            g.bench_function(format!("avx2_fma_{}", peak::AVX2_FMA), |bn| {
                bn.iter(|| peak::avx2(black_box(x), black_box(y)))
            });
        }
        if peak::avx512(x, y).is_some() {
            g.bench_function(format!("avx512_fma_{}", peak::AVX512_FMA), |bn| {
                bn.iter(|| peak::avx512(black_box(x), black_box(y)))
            });
        }
    }
    g.finish();
}

/// Parts of the cycle, and prototypes of the recommended changes beside them
/// (tools/benches/src/proto.rs): undoing a sample (`Controller::undo`: what the FMU does to
/// redo one; saving the record costs the same copy the other way), one
/// `Estimator::push` with sliding moments against the same update on fixed arrays, and the
/// reference generator's evaluation against one with its constants cached.
fn parts(c: &mut Criterion) {
    use modelfree_bench::proto::{CachedGenerator, FixedMoments};
    use modelfree_core::controller::reference::Transition;
    use modelfree_core::estimator::Estimator;
    let inputs = Inputs::new();
    let mut g = c.benchmark_group("parts");
    for taps in TAPS {
        let cfg = config_with_taps(taps);
        let mut a = Controller::new(&cfg).expect("valid configuration");
        let mut undo = a.new_undo();
        for k in 0..3 * taps as u64 {
            let (y, sp) = (inputs.y(k), Regime::Moving.setpoint(k));
            let s = Sample {
                t: k as f64 * cfg.sample_period,
                y: &y,
                reference: Reference::Setpoint(&sp),
                u_applied: None,
            };
            a.step_undoable(&s, &mut undo).expect("a normal sample");
        }
        g.bench_function(BenchmarkId::new("undo", taps), |bn| {
            bn.iter(|| {
                black_box(&mut a)
                    .undo(black_box(&undo))
                    .expect("its own record")
            })
        });
    }
    // Channel 2 at 100 taps: order 2, three orders from one window, k = 5 moments.
    let cfg = config_with_taps(100);
    let spec = cfg.channel[1].estimator.spec(2).expect("valid estimator");
    let mut est = Estimator::new(&spec, cfg.sample_period).expect("valid estimator");
    assert!(est.uses_sliding_moments());
    let mut k: u64 = 0;
    for _ in 0..400 {
        est.push(inputs.y(k)[1]).expect("finite");
        k += 1;
    }
    g.bench_function("estimator_push_core/100", |bn| {
        bn.iter(|| {
            let out = est.push(black_box(inputs.y(k)[1])).expect("finite");
            black_box(out[2]);
            k += 1;
        })
    });
    // The same work on fixed arrays: finiteness check, doubled ring buffer, moment update,
    // evaluation of 3 orders, 2 end-tap corrections per order.
    let len = 100;
    let mut buf = vec![inputs.y(0)[1]; 2 * len];
    let mut pos = 0usize;
    let mut fm = FixedMoments::<5>::new(len, [[0.1, 0.2, 0.3, 0.4, 0.5]; 3], 3);
    fm.start(&buf[..len]);
    let sparse: [(usize, usize, f64); 6] = [
        (0, 0, 1e-3),
        (0, len - 1, 1e-3),
        (1, 0, 1e-3),
        (1, len - 1, 1e-3),
        (2, 0, 1e-3),
        (2, len - 1, 1e-3),
    ];
    let mut out = [0.0; 3];
    let mut k: u64 = 1;
    g.bench_function("estimator_push_fixed_arrays/100", |bn| {
        bn.iter(|| {
            let y = black_box(inputs.y(k)[1]);
            assert!(y.is_finite());
            let new_pos = if pos == 0 { len - 1 } else { pos - 1 };
            let oldest = buf[new_pos];
            fm.push(y, oldest);
            buf[new_pos] = y;
            buf[new_pos + len] = y;
            pos = new_pos;
            fm.evaluate(&mut out);
            let window = &buf[pos..pos + len];
            for &(o, j, r) in &sparse {
                out[o] += r * window[j];
            }
            black_box(out[2]);
            k += 1;
        })
    });
    // The reference generator mid-transition.
    let mut gen = Transition::at_rest(0.0);
    gen.set_setpoint(1.0, 0.0, 2.0);
    let cached = CachedGenerator::of(&gen, 2.0);
    let mut i: u64 = 0;
    g.bench_function("generator_eval_core", |bn| {
        bn.iter(|| {
            i += 1;
            black_box(gen.eval(black_box((i % 190) as f64 * 0.01), 2.0))
        })
    });
    g.bench_function("generator_eval_cached", |bn| {
        bn.iter(|| {
            i += 1;
            black_box(cached.eval(black_box((i % 190) as f64 * 0.01)))
        })
    });
    g.finish();
}

fn seconds(var: &str, default: f64) -> Duration {
    let s = std::env::var(var)
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .unwrap_or(default);
    Duration::from_secs_f64(s)
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(seconds("MODELFREE_BENCH_WARMUP_S", 0.3))
        .measurement_time(seconds("MODELFREE_BENCH_MEASURE_S", 1.0))
        .sample_size(30)
}

criterion_group! {
    name = benches;
    config = config();
    targets = fma, core_step, parts, c_api, fmu_state
}
criterion_main!(benches);
