//! Sensor faults in closed loop on the three-tank example (examples/three_tanks.toml, the
//! Rust plant of modelfree_plant_models with measurement noise σ = 0.01 m): dropouts (NaN samples,
//! short bursts and one longer than bad_sample_limit), stuck sensors, and spikes of 100 σ.
//! The controller must stay bounded (u always finite and in the pump range [0, 1e-4] m³/s,
//! levels finite) and recover: 200 s after the faults end, the level error is back within a
//! few mm. Modelled on core/tests/closed_loop.rs.

use modelfree_core::controller::{Controller, ControllerConfig, Reference, Sample};
use modelfree_plant_models::{NoiseParams, Noisy, Plant, ThreeTanks, ThreeTanksParams};

const SIGMA: f64 = 0.01;
const FAULT_START: f64 = 700.0;
const FAULT_END: f64 = 800.0;
const T_END: f64 = 1100.0;
/// The recovery window: errors are measured over [RECOVERED, T_END].
const RECOVERED: f64 = 1000.0;
const U_MAX: f64 = 1e-4;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Fault {
    None,
    /// Bursts of 5 NaN samples (below bad_sample_limit = 10) every 10 s on both channels.
    Dropouts,
    /// 3 s of NaN on channel 1 (30 samples, beyond bad_sample_limit: the controller reports
    /// an error from the 10th on; the host holds u and goes on sampling).
    LongDropout,
    /// Both sensors stuck at their last value for 100 s.
    Stuck,
    /// One-sample spikes of ±100 σ = ±1 m every 5 s, alternating channels.
    Spikes,
    /// All of the above in turn within the fault window.
    Mixed,
}

struct Outcome {
    /// RMS of y* - x_true per channel over the recovery window.
    recovered_err: [f64; 2],
    /// Max |y* - x_true| per channel over the recovery window.
    recovered_max: [f64; 2],
    /// Largest |y* - x_true| during and after the faults.
    worst_err: f64,
    errors_reported: usize,
    held_samples: usize,
}

fn faulty(fault: Fault, k: usize, t: f64, y: [f64; 2], stuck: &mut Option<[f64; 2]>) -> [f64; 2] {
    if !(FAULT_START..FAULT_END).contains(&t) {
        *stuck = None;
        return y;
    }
    let since = t - FAULT_START;
    let mode = match fault {
        Fault::Mixed => match ((since / 25.0) as usize).min(3) {
            0 => Fault::Dropouts,
            1 => Fault::Spikes,
            2 => Fault::Stuck,
            _ => Fault::LongDropout,
        },
        f => f,
    };
    if mode != Fault::Stuck {
        *stuck = None;
    }
    match mode {
        Fault::None | Fault::Mixed => y,
        Fault::Dropouts => {
            if k % 100 < 5 {
                [f64::NAN, f64::NAN]
            } else {
                y
            }
        }
        Fault::LongDropout => {
            if (since % 25.0) < 3.0 {
                [f64::NAN, y[1]]
            } else {
                y
            }
        }
        Fault::Stuck => *stuck.get_or_insert(y),
        Fault::Spikes => {
            let mut y = y;
            if k.is_multiple_of(50) {
                let j = (k / 50) % 2;
                y[j] += if j == 0 {
                    100.0 * SIGMA
                } else {
                    -100.0 * SIGMA
                };
            }
            y
        }
    }
}

// Index loops over the two channels mirror core/tests/closed_loop.rs.
#[allow(clippy::needless_range_loop)]
fn run(fault: Fault, seed: u64) -> Outcome {
    let path = reliability::example("three_tanks");
    let cfg = ControllerConfig::from_toml(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mut c = Controller::new(&cfg).unwrap();
    let p = ThreeTanksParams {
        x0: [0.2, 0.1, 0.15],
        ..Default::default()
    };
    let mut plant = Noisy::new(
        ThreeTanks::new(p).unwrap(),
        NoiseParams { std: SIGMA, seed },
    );
    let ts = cfg.sample_period;
    let steps = (T_END / ts).round() as usize;
    let mut stuck = None;
    let mut out = Outcome {
        recovered_err: [0.0; 2],
        recovered_max: [0.0; 2],
        worst_err: 0.0,
        errors_reported: 0,
        held_samples: 0,
    };
    for k in 0..steps {
        let t = k as f64 * ts;
        let measured = [plant.outputs()[0], plant.outputs()[1]];
        let y = faulty(fault, k, t, measured, &mut stuck);
        let sp = [
            if t >= 100.0 { 0.45 } else { 0.2 },
            if t >= 400.0 { 0.3 } else { 0.1 },
        ];
        match c.step(&Sample {
            t,
            y: &y,
            reference: Reference::Setpoint(&sp),
            u_applied: None,
        }) {
            Ok(modelfree_core::controller::StepStatus::BadSampleHeld) => out.held_samples += 1,
            Ok(_) => {}
            // Too many bad samples in a row: the controller says so and changes nothing; the
            // host keeps applying the last u (what the FMU's outputs do) and goes on.
            Err(_) => out.errors_reported += 1,
        }
        let u = c.u().to_vec();
        for (i, &ui) in u.iter().enumerate() {
            assert!(
                ui.is_finite() && (0.0..=U_MAX).contains(&ui),
                "{fault:?}: t = {t}: u[{i}] = {ui} outside [0, {U_MAX}]"
            );
        }
        let x = plant.true_outputs();
        for j in 0..2 {
            assert!(
                x[j].is_finite() && (0.0..=0.62).contains(&x[j]),
                "{fault:?}: level {j} = {}",
                x[j]
            );
            let e = (c.reference(j)[0] - x[j]).abs();
            assert!(e.is_finite(), "{fault:?}: t = {t}: error not finite");
            if t >= FAULT_START {
                out.worst_err = out.worst_err.max(e);
            }
            if t >= RECOVERED {
                out.recovered_err[j] += e * e;
                out.recovered_max[j] = out.recovered_max[j].max(e);
            }
        }
        plant.step(&u, ts);
    }
    let n = ((T_END - RECOVERED) / ts).round();
    for j in 0..2 {
        out.recovered_err[j] = (out.recovered_err[j] / n).sqrt();
    }
    out
}

#[test]
fn three_tanks_ride_through_sensor_faults_and_recover() {
    let _serial = crate::serial();
    let mut table = String::new();
    for seed in [7, 8] {
        let base = run(Fault::None, seed);
        for fault in [
            Fault::None,
            Fault::Dropouts,
            Fault::LongDropout,
            Fault::Stuck,
            Fault::Spikes,
            Fault::Mixed,
        ] {
            let o = if fault == Fault::None {
                run(Fault::None, seed)
            } else {
                run(fault, seed)
            };
            table.push_str(&format!(
                "seed {seed} {fault:<12?}: worst |e| after {FAULT_START} s {:.4} m; over [{RECOVERED}, {T_END}] s: RMS |e| {:.2} / {:.2} mm, max {:.2} / {:.2} mm (no fault: RMS {:.2} / {:.2}, max {:.2} / {:.2} mm); held samples {}, errors reported {}\n",
                o.worst_err,
                1e3 * o.recovered_err[0],
                1e3 * o.recovered_err[1],
                1e3 * o.recovered_max[0],
                1e3 * o.recovered_max[1],
                1e3 * base.recovered_err[0],
                1e3 * base.recovered_err[1],
                1e3 * base.recovered_max[0],
                1e3 * base.recovered_max[1],
                o.held_samples,
                o.errors_reported
            ));
            // Back within a few mm: RMS error (the measurement noise is 10 mm, its denoised
            // residue a few mm) below 4 mm and no worse than the fault-free run + 1 mm, peaks
            // no worse than the fault-free run's + 3 mm.
            for j in 0..2 {
                assert!(
                    o.recovered_err[j] < 4e-3 && o.recovered_err[j] < base.recovered_err[j] + 1e-3,
                    "{fault:?} seed {seed}: level {} RMS error {:.2} mm after recovery\n{table}",
                    j + 1,
                    1e3 * o.recovered_err[j]
                );
                assert!(
                    o.recovered_max[j] < base.recovered_max[j] + 3e-3,
                    "{fault:?} seed {seed}: level {} peak error {:.2} mm after recovery\n{table}",
                    j + 1,
                    1e3 * o.recovered_max[j]
                );
            }
            match fault {
                Fault::Dropouts => assert!(o.held_samples > 0 && o.errors_reported == 0),
                Fault::LongDropout => assert!(o.errors_reported > 0),
                _ => {}
            }
        }
    }
    eprint!("{table}");
}
