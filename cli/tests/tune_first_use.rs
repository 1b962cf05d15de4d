//! `modelfree tune` as a new user meets it: the README's commands on the two shipped examples
//! run exactly as written, every refusal names the start value that makes the next run work,
//! the experiment refuses a plant that is not at rest, and the terminal shows the file's
//! evidence lines.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::{examples, modelfree, plant_fmu, temp_dir, text, MODELFREE};
use modelfree_plant_models::PlantKind;

/// A scratch repository layout: `examples/` and `target/fmus/` with the shipped plant FMUs.
fn layout(tag: &str) -> PathBuf {
    let dir = temp_dir(tag);
    let ex = dir.join("examples");
    std::fs::create_dir_all(&ex).unwrap();
    for name in ["linear2x2.toml", "three_tanks.toml"] {
        std::fs::copy(examples().join(name), ex.join(name)).unwrap();
    }
    let fmus = dir.join("target/fmus");
    std::fs::create_dir_all(&fmus).unwrap();
    plant_fmu(&fmus, PlantKind::Linear2x2);
    plant_fmu(&fmus, PlantKind::ThreeTanks);
    dir
}

/// Runs a command line as a shell runs it, in `dir`, with this build's `modelfree` first on
/// the PATH.
fn shell(dir: &Path, line: &str) -> Output {
    let bin = Path::new(MODELFREE).parent().unwrap();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    Command::new("sh")
        .arg("-c")
        .arg(line)
        .current_dir(dir)
        .env("PATH", path)
        .output()
        .unwrap()
}

/// The README's `modelfree tune` lines on the shipped examples.
fn readme_commands() -> Vec<String> {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md"))
            .unwrap();
    readme
        .lines()
        .filter(|l| l.starts_with("modelfree tune examples/"))
        .map(str::to_string)
        .collect()
}

/// The simulated/predicted error RMS ratios of a tuned file's closed-loop check.
fn ratios(t: &str) -> Vec<f64> {
    t.lines()
        .filter(|l| l.starts_with("#   ") && l.contains("(ratio "))
        .map(|l| {
            let r = &l[l.find("(ratio ").unwrap() + 7..];
            r[..r.find(')').unwrap()].parse().unwrap()
        })
        .collect()
}

/// The text after `-o` in a command line.
fn output_of(line: &str) -> &str {
    let w: Vec<&str> = line.split_whitespace().collect();
    w[w.iter().position(|&a| a == "-o").unwrap() + 1]
}

#[test]
fn the_readme_tune_commands_succeed_as_written() {
    let dir = layout("readme");
    let lines = readme_commands();
    assert_eq!(lines.len(), 2, "one command per shipped example: {lines:?}");
    for line in &lines {
        let o = shell(&dir, line);
        assert!(
            o.status.success(),
            "{line}\n{}{}",
            text(&o.stdout),
            text(&o.stderr)
        );
        let t = std::fs::read_to_string(dir.join(output_of(line))).unwrap();
        let r = ratios(&t);
        // Succeeds: a written proposal whose closed-loop check is within 1.5x of its
        // prediction on every channel.
        assert_eq!(r.len(), 2, "{t}");
        assert!(r.iter().all(|&x| x <= 1.5), "{line}: ratios {r:?}\n{t}");
        assert!(
            !t.contains("# WARNING: channel 1 (") && !t.contains("FAILED"),
            "{t}"
        );
        // The check holds its last reference for the runaway diagnostic: the linear
        // example's u[2] grows without bound (its zeros at s = 0), said on the terminal and
        // in the file; the tanks' pumps settle.
        let runaway = "the closed-loop check: u[2] grows without bound";
        if line.contains("linear2x2") {
            assert!(t.contains(&format!("# WARNING: {runaway}")), "{t}");
            let e = text(&o.stderr);
            assert!(e.contains(&format!("warning: {runaway}")), "{e}");
        } else {
            assert!(!t.contains("grows without bound"), "{t}");
            assert!(!text(&o.stderr).contains("grows without bound"));
        }
    }
}

/// Runs `modelfree tune` on a shipped example with the extra start values; returns the output.
fn tune(dir: &Path, example: &str, plant: &str, out: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "tune".to_string(),
        format!("examples/{example}"),
        "--plant".into(),
        format!("target/fmus/{plant}"),
        "-o".into(),
        out.into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    modelfree(dir, &a)
}

/// The start value a refusal says to add: (name, value).
fn suggested(stderr: &str) -> (String, String) {
    let r = &stderr[stderr.find("add --start-value ").expect(stderr) + 18..];
    let w: Vec<&str> = r.split_whitespace().collect();
    (w[0].to_string(), w[1].to_string())
}

#[test]
fn a_refusal_names_the_start_value_that_makes_the_next_run_work() {
    let dir = layout("remedy");
    // The linear example's y2 does not answer the default doublet.
    let noise = ["--start-value", "plant.noise_std", "0.01"];
    let o = tune(&dir, "linear2x2.toml", "linear2x2.fmu", "a.toml", &noise);
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("no measurable response"), "{e}");
    let (name, value) = suggested(&e);
    assert_eq!(name, "controller.tune_amplitude[2]", "{e}");
    assert!(e.contains("(signal/noise 0.8782 at 1, needs 5)"), "{e}");
    assert!(!dir.join("a.toml").exists());
    // Adding exactly what it says gives a proposal.
    let mut extra = noise.to_vec();
    extra.extend(["--start-value", &name, &value]);
    let o = tune(&dir, "linear2x2.toml", "linear2x2.fmu", "a.toml", &extra);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(dir.join("a.toml").exists());

    // The tanks' pumps start at 0, on u_min: no room for the doublet.
    let o = tune(&dir, "three_tanks.toml", "three_tanks.fmu", "b.toml", &[]);
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert_eq!(
        suggested(&e),
        ("controller.u_manual[1]".to_string(), "5e-5".to_string()),
        "{e}"
    );
    assert!(!dir.join("b.toml").exists());
}

#[test]
fn an_experiment_from_a_plant_not_at_rest_is_refused_naming_the_drift() {
    let dir = layout("rest");
    // Empty tanks filling at 5e-5 m³/s each: they drift for minutes.
    let pumps = [
        "--start-value",
        "controller.u_manual[1]",
        "5e-5",
        "--start-value",
        "controller.u_manual[2]",
        "5e-5",
    ];
    let o = tune(
        &dir,
        "three_tanks.toml",
        "three_tanks.fmu",
        "t.toml",
        &pumps,
    );
    let e = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("tune refused, nothing written: not at rest: y1 drifts at ")
            && e.contains(" per s after u was held for 48 s"),
        "{e}"
    );
    let (name, value) = suggested(&e);
    assert_eq!(name, "controller.tune_rest_time", "{e}");
    assert!(value.parse::<f64>().unwrap() > 48.0, "{e}");
    assert!(!dir.join("t.toml").exists());
    // A longer wait is used: it waits up to tune_rest_time, then refuses again (the tanks
    // at these flows would overflow: they never come to rest).
    let mut extra = pumps.to_vec();
    extra.extend(["--start-value", "controller.tune_rest_time", "200"]);
    let o = tune(
        &dir,
        "three_tanks.toml",
        "three_tanks.fmu",
        "t.toml",
        &extra,
    );
    let e = text(&o.stderr);
    assert!(e.contains("not at rest: y1 drifts at "), "{e}");
    let held: f64 = {
        let r = &e[e.find("held for ").unwrap() + 9..];
        r[..r.find(' ').unwrap()].parse().unwrap()
    };
    assert!((184.0..=200.0).contains(&held), "held {held} s: {e}");
}

#[test]
fn the_terminal_shows_the_evidence_lines_the_file_holds() {
    let dir = layout("summary");
    let line = &readme_commands()[0];
    let o = shell(&dir, line);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    let t = std::fs::read_to_string(dir.join(output_of(line))).unwrap();
    let comments: Vec<&str> = t
        .lines()
        .filter_map(|l| l.strip_prefix("# ").or(l.strip_prefix("#")))
        .collect();
    let shown: Vec<&str> = out.lines().filter(|l| !l.starts_with("wrote ")).collect();
    assert_eq!(shown, comments);
    // The window advice and the rescaled alpha, as applied, in both.
    let tuned = modelfree_core::controller::ControllerConfig::from_toml(&t).unwrap();
    let w = tuned.channel[0].estimator.window;
    assert!(
        out.contains(&format!("window 0.1 s -> {w} s (the noise's advice)")),
        "{out}"
    );
    let a = tuned.alpha[0][0];
    assert!(out.contains(&format!("-> [{a}, 0] (rescaled")), "{out}");
    // Channel 2 keeps its window: its alpha is said once, as applied.
    let a2 = tuned.alpha[1][1];
    assert!(
        out.contains(&format!("window 0.08 s; alpha [0, {a2}]: ")),
        "{out}"
    );
    assert!(
        out.contains(&format!(
            "Kp {}, Ki {}",
            tuned.channel[1].kp, tuned.channel[1].ki
        )),
        "{out}"
    );
    // No exponent padding anywhere.
    for bad in ["e0,", "e0 ", "e0]", ".0000"] {
        assert!(!out.contains(bad), "{bad:?} in {out}");
    }
}

#[test]
fn a_check_much_worse_than_predicted_is_said_on_the_terminal_and_in_the_file() {
    let dir = layout("worse");
    // The README's tanks command, with 5 cm check steps: the pumps saturate, the loop is
    // slower than the placed poles.
    let line = format!("{} --check-step 0.05,0.05", readme_commands()[1]);
    let o = shell(&dir, &line);
    let e = text(&o.stderr);
    assert!(o.status.success(), "{e}");
    let t = std::fs::read_to_string(dir.join(output_of(&line))).unwrap();
    let r = ratios(&t);
    assert!(r.iter().all(|&x| x > 1.5), "{r:?}");
    for j in 1..=2 {
        let w = format!("channel {j} (x{j}): the closed-loop check's error RMS is ");
        assert!(e.contains(&format!("warning: {w}")), "{e}");
        assert!(t.contains(&format!("# WARNING: {w}")), "{t}");
    }
}
