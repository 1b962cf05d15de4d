//! `modelfree tune --from-csv`: a recorded experiment in, a tuned configuration with its
//! evidence out; a refused experiment writes nothing.

use std::path::{Path, PathBuf};
use std::process::Command;

use modelfree_core::controller::{Controller, ControllerConfig, Mode, Reference, Sample};
use modelfree_plants::Gaussian;

const MODELFREE: &str = env!("CARGO_BIN_EXE_modelfree");

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("modelfree-tune-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const CONFIG: &str =
    "name = \"t\"\nsample_period = 0.01\nalpha = [[0.2]]\nreference = \"generator\"\n\
    [[channel]]\nKp = 2.0\ntune_time_constant = 2.0\n[channel.estimator]\nwindow = 0.1\n\
    [[input]]\nu_min = -10.0\nu_max = 10.0\ntune_amplitude = 1.0\n";

/// Run the controller's tune mode on x' = a x + b u (2 states, y = c x, noise std 0.01) and
/// write the record t, u, y.
fn record(dir: &Path, a: [[f64; 2]; 2], b: [f64; 2], c: [f64; 2]) -> (PathBuf, PathBuf) {
    let cfg_path = dir.join("c.toml");
    std::fs::write(&cfg_path, CONFIG).unwrap();
    let cfg = ControllerConfig::from_toml(CONFIG).unwrap();
    let mut ctrl = Controller::new(&cfg).unwrap();
    ctrl.set_mode(Mode::Tune);
    let (mut x, mut noise, h) = ([0.0f64; 2], Gaussian::new(9), 0.01);
    let mut csv = String::from("t,u1,y1\n");
    let mut k = 0;
    while ctrl.mode() == Mode::Tune {
        let t = k as f64 * h;
        let y = c[0] * x[0] + c[1] * x[1] + 0.01 * noise.next_standard();
        let s = Sample {
            t,
            y: &[y],
            reference: Reference::Setpoint(&[0.0]),
            u_applied: None,
        };
        ctrl.step(&s).unwrap();
        let u = ctrl.u()[0];
        csv.push_str(&format!("{t},{u},{y}\n"));
        for _ in 0..100 {
            let dx = [
                a[0][0] * x[0] + a[0][1] * x[1] + b[0] * u,
                a[1][0] * x[0] + a[1][1] * x[1] + b[1] * u,
            ];
            x = [x[0] + h / 100.0 * dx[0], x[1] + h / 100.0 * dx[1]];
        }
        k += 1;
    }
    let data = dir.join("rec.csv");
    std::fs::write(&data, csv).unwrap();
    (cfg_path, data)
}

#[test]
fn a_recorded_experiment_gives_a_tuned_configuration_with_its_evidence() {
    let dir = temp_dir("ok");
    // y' = -0.5 y + 2 u.
    let (cfg, data) = record(&dir, [[-0.5, 0.0], [0.0, -1.0]], [2.0, 0.0], [1.0, 0.0]);
    let out = dir.join("tuned.toml");
    let r = Command::new(MODELFREE)
        .args([
            "tune",
            cfg.to_str().unwrap(),
            "--from-csv",
            data.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(
        r.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.starts_with("# Tuned by `modelfree tune`"), "{text}");
    assert!(
        text.contains("measured alpha")
            && text.contains("noise std")
            && text.contains("margin x2.00"),
        "{text}"
    );
    let tuned = ControllerConfig::from_toml(&text).unwrap();
    let g = tuned.channel[0].expected_plant_gain.unwrap();
    assert!((g - 2.0).abs() < 0.3, "measured gain {g}");
    // α at the ×2 margin of the written window, and gains from τ = 2 s.
    let m = modelfree_core::controller::stability::report(&tuned);
    assert!((m[0].margin.unwrap() - 2.0).abs() < 1e-9, "{:?}", m[0]);
    assert_eq!(tuned.channel[0].kp, 0.5);
    // --keep-window keeps 0.1 s.
    let r = Command::new(MODELFREE)
        .args([
            "tune",
            cfg.to_str().unwrap(),
            "--from-csv",
            data.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--keep-window",
        ])
        .output()
        .unwrap();
    assert!(r.status.success());
    let kept = ControllerConfig::from_toml(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(kept.channel[0].estimator.window, 0.1);
}

#[test]
fn a_non_minimum_phase_record_is_refused_and_nothing_is_written() {
    let dir = temp_dir("nmp");
    // (1 - s)/(s + 1)².
    let (cfg, data) = record(&dir, [[0.0, 1.0], [-1.0, -2.0]], [0.0, 1.0], [1.0, -1.0]);
    let out = dir.join("tuned.toml");
    let r = Command::new(MODELFREE)
        .args([
            "tune",
            cfg.to_str().unwrap(),
            "--from-csv",
            data.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains("tune refused, nothing written") && err.contains("non-minimum-phase"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn a_badly_sampled_record_names_the_line() {
    let dir = temp_dir("bad");
    std::fs::write(dir.join("c.toml"), CONFIG).unwrap();
    std::fs::write(dir.join("rec.csv"), "t,u1,y1\n0,0,0\n0.01,0,0\n0.03,0,0\n").unwrap();
    let r = Command::new(MODELFREE)
        .current_dir(&dir)
        .args(["tune", "c.toml", "--from-csv", "rec.csv", "-o", "x.toml"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1));
    assert!(
        err.contains("line 4") && err.contains("sampled every"),
        "{err}"
    );
}
