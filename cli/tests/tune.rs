//! `modelfree tune`: a recorded experiment (`--from-csv`) or one run in simulation on a
//! shipped plant FMU (`--plant`) in, a tuned configuration with its evidence out; a refused
//! experiment writes nothing.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{examples, modelfree, plant_fmu, read_csv, temp_dir, text, MODELFREE};
use modelfree_plant_models::PlantKind;

use modelfree_core::controller::{Controller, ControllerConfig, Mode, Reference, Sample};
use modelfree_plant_models::Gaussian;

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
        text.contains("measured alpha") && text.contains("noise std") && text.contains("margin x3"),
        "{text}"
    );
    let tuned = ControllerConfig::from_toml(&text).unwrap();
    let g = tuned.channel[0].expected_plant_gain.unwrap();
    assert!((g - 2.0).abs() < 0.3, "measured gain {g}");
    // α at the default ×3 tune_margin of the written window, and gains from τ = 2 s: a double pole at -1/τ,
    // Kp = 2/τ, Ki = 1/τ².
    let m = modelfree_core::controller::stability::report(&tuned);
    assert!((m[0].margin.unwrap() - 3.0).abs() < 1e-9, "{:?}", m[0]);
    assert_eq!((tuned.channel[0].kp, tuned.channel[0].ki), (1.0, 0.25));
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

/// A shipped example with alpha = factor × its own and the given tune settings per input.
fn example(dir: &Path, name: &str, factor: f64, input_extra: &[&str]) -> PathBuf {
    let mut cfg =
        ControllerConfig::from_toml(&std::fs::read_to_string(examples().join(name)).unwrap())
            .unwrap();
    for row in &mut cfg.alpha {
        row.iter_mut().for_each(|a| *a *= factor);
    }
    let mut text = cfg.to_toml();
    for (i, extra) in input_extra.iter().enumerate() {
        let at = text
            .match_indices("[[input]]\n")
            .nth(i)
            .map(|(k, s)| k + s.len())
            .unwrap();
        text.insert_str(at, &format!("{extra}\n"));
    }
    let path = dir.join(format!("{factor}_{name}"));
    std::fs::write(&path, text).unwrap();
    path
}

/// The numbers after `key` on the evidence line that contains `line`.
fn numbers_after(text: &str, line: &str, key: &str) -> Vec<f64> {
    let l = text
        .lines()
        .find(|l| l.contains(line))
        .unwrap_or_else(|| panic!("no line with {line:?} in\n{text}"));
    let rest = &l[l.find(key).unwrap_or_else(|| panic!("{key:?} not in {l}")) + key.len()..];
    rest.split(|c: char| !(c.is_ascii_digit() || "+-.e".contains(c)))
        .filter_map(|w| w.parse().ok())
        .collect()
}

/// The linear plant FMU and the shipped example at α ×10 with tune amplitudes 10, in `dir`.
fn linear_case(dir: &Path) -> (PathBuf, PathBuf) {
    let plant = plant_fmu(dir, PlantKind::Linear2x2);
    let cfg = example(
        dir,
        "linear2x2.toml",
        10.0,
        &["tune_amplitude = 10.0", "tune_amplitude = 10.0"],
    );
    (plant, cfg)
}

#[test]
fn tune_plant_identifies_the_linear_plant_from_alpha_x10_and_checks_the_proposal_in_closed_loop() {
    let dir = temp_dir("tune-linear");
    let (plant, cfg) = linear_case(&dir);
    let o = modelfree(
        &dir,
        &[
            "tune",
            cfg.to_str().unwrap(),
            "--plant",
            plant.to_str().unwrap(),
            "-o",
            "tuned.toml",
            "--start-value",
            "plant.noise_std",
            "0.01",
            "--record-experiment",
            "exp.csv",
        ],
    );
    let out = text(&o.stdout);
    assert!(o.status.success(), "{out}{}", text(&o.stderr));
    let t = std::fs::read_to_string(dir.join("tuned.toml")).unwrap();
    let tuned = ControllerConfig::from_toml(&t).unwrap();
    // y1's unstable pole carries it past the declared deviation: said on stderr and in the
    // evidence, for channel 1 only; the configuration is written all the same.
    let err = text(&o.stderr);
    assert!(
        err.contains("warning: channel 1: y moved ") && !err.contains("channel 2: y moved"),
        "{err}"
    );
    assert!(t.contains("# WARNING: channel 1: y moved "), "{t}");
    // The true high-frequency gains are 1 (y1' and y2'' per unit of u1 and u2).
    let g1 = tuned.channel[0].expected_plant_gain.unwrap();
    let g2 = tuned.channel[1].expected_plant_gain.unwrap();
    assert!((g1 - 1.0).abs() < 0.15, "measured alpha_11 {g1}");
    assert!(0.5 < g2 && g2 < 1.2, "measured alpha_22 {g2}");
    assert_eq!(
        (tuned.channel[0].order, tuned.channel[1].order),
        (1, 2),
        "{t}"
    );
    // The FMU's own analysis and that of its record are one implementation.
    assert!(
        t.contains(
            "mode = 3 concluded alike: tune_status 2, tune_alpha_measured within 0 (relative)"
        ),
        "{t}"
    );
    // The declared duration is the measured one, sample for sample, and the record has it.
    let declared = numbers_after(&t, "# Declared before", "experiment: ");
    let lasted = numbers_after(&t, "# Declared before", "it lasted ");
    assert_eq!(declared[0], lasted[0], "{t}");
    let (_, rows) = read_csv(&dir.join("exp.csv"));
    assert_eq!(rows.len() as f64 * 0.01, declared[0]);
    // Predicted vs simulated tracking: the closed loop with the proposal follows the pole
    // placement (error RMS within 25 %, time to 1/e within 20 %).
    for ch in ["channel 1 (y1): step", "channel 2 (y2): step"] {
        let ratio = numbers_after(&t, ch, "(ratio ")[0];
        assert!(
            (0.75..1.25).contains(&ratio),
            "{ch}: RMS ratio {ratio}\n{t}"
        );
        let pred = numbers_after(&t, ch, "1/e in ")[0];
        let sim = numbers_after(&t, ch, "predicted, ")[0];
        assert!((sim / pred - 1.0).abs() < 0.2, "{ch}: {pred} vs {sim}");
    }
    assert!(out.contains("Closed-loop check"), "{out}");
}

#[test]
fn tune_plant_on_the_tanks_at_equilibrium_keeps_the_declared_deviation() {
    let dir = temp_dir("tune-tanks");
    let plant = plant_fmu(&dir, PlantKind::ThreeTanks);
    let cfg = example(
        &dir,
        "three_tanks.toml",
        0.1,
        &["tune_amplitude = 2e-5", "tune_amplitude = 2e-5"],
    );
    // The levels 0.2 / 0.1 / 0.15 m are the equilibrium of the flows 2.476e-5 / 2.251e-5 m³/s
    // (q1 = mu1 Sp sqrt(2 g (x1 - x3)), q1 + q2 = mu2 Sp sqrt(2 g x2)); level noise 0.1 mm.
    let o = modelfree(
        &dir,
        &[
            "tune",
            cfg.to_str().unwrap(),
            "--plant",
            plant.to_str().unwrap(),
            "-o",
            "tuned.toml",
            "--start-value",
            "plant.x0[1]",
            "0.2",
            "--start-value",
            "plant.x0[2]",
            "0.1",
            "--start-value",
            "plant.x0[3]",
            "0.15",
            "--start-value",
            "plant.noise_std",
            "1e-4",
            "--start-value",
            "controller.u_manual[1]",
            "2.476e-5",
            "--start-value",
            "controller.u_manual[2]",
            "2.251e-5",
            "--no-check",
        ],
    );
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    let t = std::fs::read_to_string(dir.join("tuned.toml")).unwrap();
    let tuned = ControllerConfig::from_toml(&t).unwrap();
    for j in 0..2 {
        // 1 / S = 64.94 m/m³.
        let g = tuned.channel[j].expected_plant_gain.unwrap();
        assert!((g / 64.94 - 1.0).abs() < 0.1, "channel {j}: {g}");
        assert!(tuned.alpha[j][1 - j] == 0.0, "{t}");
    }
    assert_eq!(tuned.input[0].u0, 2.476e-5);
    // A stable plant at its equilibrium: the worst deviation stays below the declared one.
    let declared = numbers_after(&t, "# Declared before", "deviation of y [")[..2].to_vec();
    let measured = numbers_after(&t, "The experiment's worst deviation", ": [");
    assert_eq!((declared.len(), measured.len()), (2, 2), "{t}");
    for j in 0..2 {
        assert!(
            measured[j] > 0.0 && measured[j] <= declared[j],
            "{measured:?} > {declared:?}"
        );
    }
    assert!(!t.contains("Closed-loop check"), "--no-check: {t}");
    assert!(
        !t.contains("WARNING") && !text(&o.stderr).contains("warning"),
        "{t}"
    );
}

#[test]
fn tune_plant_refusals_name_the_cause_and_write_nothing() {
    let dir = temp_dir("tune-refused");
    let plant = plant_fmu(&dir, PlantKind::ThreeTanks);
    let cfg = example(&dir, "three_tanks.toml", 1.0, &["", ""]);
    let cfg = cfg.to_str().unwrap();
    let plant = plant.to_str().unwrap();
    // u0 = 0: no room below it for the excitation.
    let o = modelfree(&dir, &["tune", cfg, "--plant", plant, "-o", "t.toml"]);
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains(
            "tune refused, nothing written: input 1: the experiment needs u0 ± tune_amplitude"
        ),
        "{e}"
    );
    assert!(!dir.join("t.toml").exists());
    // The controller's settings belong in the configuration.
    let o = modelfree(
        &dir,
        &[
            "tune",
            cfg,
            "--plant",
            plant,
            "-o",
            "t.toml",
            "--start-value",
            "Kp[1]",
            "3",
        ],
    );
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("controller.Kp[1]: set it in the configuration"),
        "{e}"
    );
    // One source of data.
    let o = modelfree(&dir, &["tune", cfg, "-o", "t.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!dir.join("t.toml").exists());
    // The linear plant's unstable y1 past a deviation limit given as a start value: the FMU
    // stops the experiment, and the refusal names the limit.
    let (linear, lcfg) = linear_case(&dir);
    let o = modelfree(
        &dir,
        &[
            "tune",
            lcfg.to_str().unwrap(),
            "--plant",
            linear.to_str().unwrap(),
            "-o",
            "t.toml",
            "--start-value",
            "controller.tune_deviation_limit[1]",
            "20",
        ],
    );
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("tune refused, nothing written: channel 1: y moved ")
            && e.contains("past tune_deviation_limit[1] = 20:"),
        "{e}"
    );
    assert!(!dir.join("t.toml").exists());
}

/// The controller FMU itself, driven by the project's FMI host (fmi-host) against the shipped
/// linear plant FMU: the plant's unstable pole (+1) carries y1 far past the deviation declared
/// when mode = 3 started, and the FMU says so with one fmi2Warning naming the channel; y2 keeps
/// its declaration.
#[test]
fn the_controller_fmu_warns_when_the_plant_breaks_the_declared_deviation() {
    let dir = temp_dir("deviation-warning");
    let cfg = std::fs::read_to_string(examples().join("linear2x2.toml"))
        .unwrap()
        .replace(
            "alpha = [[10.0, 0.0], [0.0, 10.0]]",
            "alpha = [[1.0, 0.0], [0.0, 1.0]]",
        )
        .replace("name = \"u1\"", "name = \"u1\"\ntune_amplitude = 1.0")
        .replace("name = \"u2\"", "name = \"u2\"\ntune_amplitude = 10.0");
    std::fs::write(dir.join("c.toml"), &cfg).unwrap();
    let r = modelfree(&dir, &["package", "c.toml", "-o", "c.fmu"]);
    assert!(r.status.success(), "{}", text(&r.stderr));
    let plant_path = plant_fmu(&dir, PlantKind::Linear2x2);
    let cf = fmi_host::Fmu::load(&dir.join("c.fmu")).unwrap();
    let pf = fmi_host::Fmu::load(&plant_path).unwrap();
    let mut c = cf.instance("c", &[("mode", 3.0)]).unwrap();
    let mut p = pf
        .instance("p", &[("noise_std", 0.01), ("noise_seed", 1.0)])
        .unwrap();
    let (y, u) = (pf.vrs(&["y[1]", "y[2]"]), cf.vrs(&["u[1]", "u[2]"]));
    let (cy, pu) = (cf.vrs(&["y[1]", "y[2]"]), pf.vrs(&["u[1]", "u[2]"]));
    let (status, declared) = (
        cf.vr("tune_status"),
        cf.vrs(&["tune_deviation[1]", "tune_deviation[2]"]),
    );
    let mut d = [0.0; 2];
    c.get(&declared, &mut d);
    let (h, mut t, mut v) = (0.01, 0.0, [0.0; 2]);
    let mut st = [0i32];
    let mut concluded = None;
    for k in 0..2000 {
        p.get(&y, &mut v);
        c.set(&cy, &v);
        c.get(&u, &mut v);
        p.set(&pu, &v);
        assert_eq!(c.get_integer(&[status], &mut st), 0);
        c.step(t, h);
        p.step(t, h);
        t += h;
        if st[0] == 2 {
            concluded = Some(k);
            break;
        }
    }
    assert!(concluded.is_some(), "the experiment did not conclude");
    let log = c.log.all();
    let warned: Vec<_> = log
        .iter()
        .filter(|r| r.status == 1 && r.message.contains("past the worst deviation"))
        .collect();
    assert_eq!(warned.len(), 1, "{log:#?}");
    assert!(
        warned[0].message.starts_with("tune: channel 1: y moved "),
        "{}",
        warned[0].message
    );
    assert!(d[0] > 0.0 && d[1] > 0.0, "declared {d:?}");
}
