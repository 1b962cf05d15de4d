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

const H: f64 = 0.01;

fn regime(s: &str) -> Regime {
    match s {
        "steady" => Regime::Steady,
        "moving" => Regime::Moving,
        _ => panic!("regime: steady or moving"),
    }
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

fn usage() -> ! {
    eprintln!("usage: bench-profile core TAPS REGIME CYCLES | capi TAPS REGIME PATTERN CYCLES | floor PATTERN CYCLES");
    std::process::exit(2)
}

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let inputs = Inputs::new();
    let arg = |i: usize| a.get(i).cloned().unwrap_or_else(|| usage());
    match a.first().map(String::as_str) {
        Some("core") => {
            let taps: usize = arg(1).parse().unwrap_or_else(|_| usage());
            let r = regime(&arg(2));
            let n: u64 = arg(3).parse().unwrap_or_else(|_| usage());
            let mut c = Controller::new(&config_with_taps(taps)).expect("valid configuration");
            let t0 = Instant::now();
            for k in 0..n {
                core_cycle(&mut c, &inputs, r, k);
            }
            println!("{:.1} ns/cycle", t0.elapsed().as_nanos() as f64 / n as f64);
        }
        Some("capi") | Some("floor") => {
            let floor = a[0] == "floor";
            let (fmu_name, r, pattern, n) = if floor {
                (
                    "passthrough.fmu".to_string(),
                    Regime::Steady,
                    arg(1),
                    arg(2),
                )
            } else {
                (
                    format!("controller_taps{}.fmu", arg(1)),
                    regime(&arg(2)),
                    arg(3),
                    arg(4),
                )
            };
            let n: u64 = n.parse().unwrap_or_else(|_| usage());
            // An extracted FMU directory of the same name without .fmu is used if present (to
            // profile a library built with debug information in place of the packaged one).
            let path = modelfree_bench::fmu_dir().join(&fmu_name);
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
                    fmu.vrs(&["y[1]", "y[2]", "setpoint[1]", "setpoint[2]"]),
                    fmu.vrs(&["u[1]", "u[2]"]),
                )
            };
            let mut out = vec![0.0; vr_out.len()];
            let step_first = pattern == "set-step-get";
            let t0 = Instant::now();
            for k in 0..n {
                capi_cycle(
                    &mut inst, &vr_in, &vr_out, &mut out, &inputs, r, k, step_first,
                );
            }
            println!("{:.1} ns/cycle", t0.elapsed().as_nanos() as f64 / n as f64);
        }
        _ => usage(),
    }
}
