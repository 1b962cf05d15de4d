//! Run many cycles of one benchmark case, for a profiler (valgrind --tool=callgrind, perf record):
//!
//! ```text
//! bench-profile core    TAPS steady|moving CYCLES
//! bench-profile capi    TAPS steady|moving set-step-get|set-get-step CYCLES
//! bench-profile floor   set-step-get|set-get-step CYCLES
//! ```
//! FMUs from MODELFREE_BENCH_FMUS (default target/bench-fmus). Prints ns per cycle (meaningless
//! under valgrind).

use std::hint::black_box;
use std::time::Instant;

use fmi_host::{Fmu, Instance};
use modelfree_bench::setup::{config_with_taps, Inputs, Regime};
use modelfree_core::controller::{Controller, Reference, Sample};
use modelfree_fmu::variables::{
    Binding::{Setpoint, U, Y},
    Named,
};

const H: f64 = 0.01;

/// The input sequence: setpoints at rest or moving.
#[derive(Clone, Copy, clap::ValueEnum)]
enum RegimeArg {
    Steady,
    Moving,
}

impl From<RegimeArg> for Regime {
    fn from(r: RegimeArg) -> Regime {
        match r {
            RegimeArg::Steady => Regime::Steady,
            RegimeArg::Moving => Regime::Moving,
        }
    }
}

/// The order of the C-API calls in one cycle.
#[derive(Clone, Copy, PartialEq, clap::ValueEnum)]
enum Pattern {
    SetStepGet,
    SetGetStep,
}

/// Many cycles of one benchmark case, for a profiler.
#[derive(clap::Parser)]
#[command(about)]
enum Case {
    /// The core controller step.
    Core {
        taps: usize,
        regime: RegimeArg,
        cycles: u64,
    },
    /// The controller FMU through the C API (controller_taps<TAPS>.fmu).
    Capi {
        taps: usize,
        regime: RegimeArg,
        pattern: Pattern,
        cycles: u64,
    },
    /// The pass-through FMU through the C API (passthrough.fmu).
    Floor { pattern: Pattern, cycles: u64 },
}

/// One cycle of the core (not inlined: `valgrind --tool=callgrind --toggle-collect='*core_cycle*'`
/// counts exactly the cycles).
#[inline(never)]
fn core_cycle(c: &mut Controller, inputs: &Inputs, r: Regime, k: u64) {
    let y = inputs.y(k);
    let sp = r.setpoint(k);
    let s = Sample {
        t: k as f64 * H,
        y: &y,
        reference: Reference::Setpoint(&sp),
        u_applied: None,
    };
    c.step(black_box(&s)).expect("step");
    black_box(c.u()[0]);
}

/// One cycle through the C API (not inlined, for `--toggle-collect='*capi_cycle*'`).
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn capi_cycle(
    inst: &mut Instance,
    vr_in: &[u32],
    vr_out: &[u32],
    out: &mut [f64],
    inputs: &Inputs,
    r: Regime,
    k: u64,
    step_first: bool,
) {
    let y = inputs.y(k);
    let sp = r.setpoint(k);
    let v = [y[0], y[1], sp[0], sp[1]];
    let t = k as f64 * H;
    inst.set(vr_in, &v[..vr_in.len()]);
    if step_first {
        inst.step(t, H);
        inst.get(vr_out, out);
    } else {
        inst.get(vr_out, out);
        inst.step(t, H);
    }
    black_box(&out);
}

fn main() {
    let inputs = Inputs::new();
    match <Case as clap::Parser>::parse() {
        Case::Core {
            taps,
            regime,
            cycles: n,
        } => {
            let r = regime.into();
            let mut c = Controller::new(&config_with_taps(taps)).expect("valid configuration");
            let t0 = Instant::now();
            for k in 0..n {
                core_cycle(&mut c, &inputs, r, k);
            }
            println!("{:.1} ns/cycle", t0.elapsed().as_nanos() as f64 / n as f64);
        }
        Case::Floor { pattern, cycles } => {
            fmu_cycles("passthrough.fmu", Regime::Steady, pattern, cycles, &inputs)
        }
        Case::Capi {
            taps,
            regime,
            pattern,
            cycles,
        } => fmu_cycles(
            &format!("controller_taps{taps}.fmu"),
            regime.into(),
            pattern,
            cycles,
            &inputs,
        ),
    }
}

/// Many C-API cycles of one FMU of the benchmark folder (the pass-through or a controller).
fn fmu_cycles(fmu_name: &str, r: Regime, pattern: Pattern, n: u64, inputs: &Inputs) {
    let floor = fmu_name == "passthrough.fmu";
    // An extracted FMU directory of the same name without .fmu is used if present (to
    // profile a library built with debug information in place of the packaged one).
    let path = modelfree_bench::fmu_dir().join(fmu_name);
    let extracted = path.with_extension("");
    let fmu = if extracted.is_dir() {
        Fmu::load_dir(&extracted)
    } else {
        Fmu::load(&path)
    }
    .expect("load FMU");
    let mut inst = fmu.instance("profile", &[]).expect("instantiate");
    let (vr_in, vr_out) = if floor {
        (fmu.vrs(&["y"]), fmu.vrs(&["u"]))
    } else {
        (
            fmu.vrs(&[Y(0), Y(1), Setpoint(0), Setpoint(1)].map(|b| b.name())),
            fmu.vrs(&[U(0), U(1)].map(|b| b.name())),
        )
    };
    let mut out = vec![0.0; vr_out.len()];
    let step_first = pattern == Pattern::SetStepGet;
    let t0 = Instant::now();
    for k in 0..n {
        capi_cycle(
            &mut inst, &vr_in, &vr_out, &mut out, inputs, r, k, step_first,
        );
    }
    println!("{:.1} ns/cycle", t0.elapsed().as_nanos() as f64 / n as f64);
}
