//! The progress bar of long runs: `modelfree simulate` (one run or `--batch`) and `modelfree
//! tune --plant` draw it on standard error when that is a terminal, once the work has lasted a
//! second, with the part done and the time left; nothing goes to standard error when it is a
//! pipe, nor with `--quiet`. The terminal is a pseudo-terminal made by util-linux's `script`
//! (Debian's essential package bsdutils).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::{examples, modelfree, plant_fmu, read_csv, temp_dir, text, MODELFREE};
use modelfree_plant_models::PlantKind;

/// `modelfree ARGS` in `dir` with standard output and error on a pseudo-terminal, the bar shown
/// from the first report (`MODELFREE_PROGRESS_AFTER=0`: what the test sees does not depend on
/// the machine's speed): whether it succeeded and what the terminal showed.
fn on_a_terminal(dir: &Path, args: &[&str]) -> (bool, String) {
    let (ok, screen, _) = on_a_terminal_after(dir, args, "0");
    (ok, screen)
}

/// The same, with the bar shown after `after` seconds; also how long it took.
fn on_a_terminal_after(dir: &Path, args: &[&str], after: &str) -> (bool, String, Duration) {
    let quote = |s: &str| format!("'{}'", s.replace('\'', r"'\''"));
    let mut line = quote(MODELFREE);
    for a in args {
        line.push(' ');
        line.push_str(&quote(a));
    }
    let t0 = Instant::now();
    // -e: script exits with the command's status.
    let o = Command::new("script")
        .current_dir(dir)
        .env("MODELFREE_PROGRESS_AFTER", after)
        .args(["-q", "-e", "-c", &line, "/dev/null"])
        .stdin(std::process::Stdio::null())
        .output()
        .expect("util-linux's script (package bsdutils)");
    (o.status.success(), text(&o.stdout), t0.elapsed())
}

/// What a bar line looks like: "simulate [=====>    ]  42%, 3 seconds left".
fn bar_drawn(screen: &str, label: &str) -> bool {
    screen.contains(&format!("{label} [")) && screen.contains("%, ") && screen.contains(" left")
}

/// The last line the terminal shows: after the last carriage return and the escape sequence
/// that cleared the bar's line.
fn last_line(screen: &str) -> &str {
    let line = screen.trim_end().rsplit('\r').next().unwrap();
    line.trim_start_matches("\x1b[2K")
}

/// Anything of a bar: its label, a carriage return or an escape sequence.
fn no_bar(stderr: &str) -> bool {
    !stderr.contains(" left") && !stderr.contains('\r') && !stderr.contains('\x1b')
}

struct Long {
    dir: PathBuf,
    plant: String,
    controller: String,
}

/// The linear example's controller (packaged once) and its plant, in a fresh folder.
fn long(tag: &str) -> Long {
    let dir = temp_dir(tag);
    let plant = plant_fmu(&dir, PlantKind::Linear2x2);
    let cfg = examples().join("linear2x2.toml");
    let o = modelfree(&dir, &["package", cfg.to_str().unwrap(), "-o", "ctl.fmu"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    Long {
        plant: plant.to_str().unwrap().to_string(),
        controller: dir.join("ctl.fmu").to_str().unwrap().to_string(),
        dir,
    }
}

/// The stop time (s) of a run of the loop (10 ms steps) that takes about `wall` seconds here:
/// measured, so that the test means the same on a fast machine and a slow one.
fn lasting(l: &Long, wall: f64) -> f64 {
    let time = |stop: &str| {
        let t0 = Instant::now();
        let o = modelfree(
            &l.dir,
            &[
                "simulate",
                &l.controller,
                "--plant",
                &l.plant,
                "--stop-time",
                stop,
                "--output-file",
                "probe.csv",
                "-q",
            ],
        );
        assert!(o.status.success(), "{}", text(&o.stderr));
        t0.elapsed().as_secs_f64()
    };
    // The difference leaves out loading the FMUs.
    let per_second = ((time("400") - time("0.01")) / 400.0).max(1e-7);
    (wall / per_second).ceil()
}

#[test]
fn simulate_draws_the_bar_on_a_terminal_only_and_not_with_quiet() {
    let l = long("progress-simulate");
    let stop = lasting(&l, 1.0).to_string();
    let args = [
        "simulate",
        &l.controller,
        "--plant",
        &l.plant,
        "--stop-time",
        &stop,
        "--output-file",
        "out.csv",
    ];
    let (ok, screen) = on_a_terminal(&l.dir, &args);
    assert!(ok, "{screen}");
    assert!(bar_drawn(&screen, "simulate"), "{screen:?}");
    assert!(
        screen.contains("second"),
        "the time left in seconds: {screen:?}"
    );
    // The bar is cleared at the end: the summary line is the last one, on a clean line.
    let points = (stop.parse::<f64>().unwrap() / 0.01).round() as usize + 1;
    let summary = format!("{points} points, step 0.01 s: out.csv");
    assert_eq!(last_line(&screen), summary, "{screen:?}");
    assert_eq!(read_csv(&l.dir.join("out.csv")).1.len(), points);

    // The same run with standard error a pipe: the connection list and the summary, no bar.
    let o = modelfree(&l.dir, &args);
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(no_bar(&err), "{err:?}");
    assert!(
        err.starts_with("connected: ") && err.ends_with(&format!("{summary}\n")),
        "{err}"
    );

    // --quiet on a terminal: nothing at all.
    let mut quiet = args.to_vec();
    quiet.push("--quiet");
    let (ok, screen) = on_a_terminal(&l.dir, &quiet);
    assert!(ok);
    assert_eq!(screen, "", "{screen:?}");
}

#[test]
fn a_short_run_draws_no_bar() {
    // 100 steps: done in milliseconds, well before a bar would show.
    let l = long("progress-short");
    let args = [
        "simulate",
        &l.controller,
        "--plant",
        &l.plant,
        "--stop-time",
        "1",
        "--output-file",
        "out.csv",
    ];
    // The default delay (1 s): the bar never appears.
    let (ok, screen, _) = on_a_terminal_after(&l.dir, &args, "");
    assert!(
        ok && screen.contains("101 points, step 0.01 s: out.csv"),
        "{screen:?}"
    );
    assert!(no_bar(&screen.replace("\r\n", "\n")), "{screen:?}");
}

#[test]
fn a_batch_draws_one_bar_over_its_runs_and_keeps_its_results_whole() {
    let l = long("progress-batch");
    let stop = lasting(&l, 1.0);
    let runs: String = (0..3)
        .map(|i| format!("{{\"id\": {i}, \"stop_time\": {stop}}}\n"))
        .collect();
    std::fs::write(l.dir.join("runs.jsonl"), runs).unwrap();
    let args = [
        "simulate",
        &l.controller,
        "--plant",
        &l.plant,
        "--batch",
        "runs.jsonl",
    ];
    let (ok, screen) = on_a_terminal(&l.dir, &args);
    assert!(ok && bar_drawn(&screen, "batch"), "{screen:?}");
    // Every result on a line of its own: the bar is taken off the screen to print one.
    for i in 0..3 {
        let line = screen
            .split(['\r', '\n'])
            .find(|s| s.contains(&format!("{{\"id\":{i},")))
            .unwrap_or_else(|| panic!("result {i} in {screen:?}"));
        let tail = &line[line.find('{').unwrap()..];
        let r: serde_json::Value =
            serde_json::from_str(tail).unwrap_or_else(|e| panic!("{e}: {line:?}"));
        assert_eq!(r["status"], "ok", "{line}");
    }
    let o = modelfree(&l.dir, &args);
    assert!(
        o.status.success() && no_bar(&text(&o.stderr)),
        "{}",
        text(&o.stderr)
    );
    let (ok, screen) = on_a_terminal(&l.dir, &[&args[..], &["-q"]].concat());
    assert!(
        ok && !screen.contains(" left") && screen.contains("\"id\":2"),
        "{screen:?}"
    );
}

#[test]
fn tune_draws_the_bar_of_its_experiment_on_a_terminal_only() {
    let l = long("progress-tune");
    // The experiment of the tune tests (cli/tests/tune.rs) at a sample period of 50 µs: a few
    // seconds of work (it is refused in the end, which clears the bar as a success does).
    let cfg = std::fs::read_to_string(examples().join("linear2x2.toml"))
        .unwrap()
        .replace("sample_period = 0.01", "sample_period = 0.00005")
        .replace("[[10.0, 0.0], [0.0, 10.0]]", "[[100.0, 0.0], [0.0, 100.0]]")
        .replace("name = \"u1\"", "name = \"u1\"\ntune_amplitude = 10.0")
        .replace("name = \"u2\"", "name = \"u2\"\ntune_amplitude = 10.0");
    std::fs::write(l.dir.join("slow.toml"), cfg).unwrap();
    let args = ["tune", "slow.toml", "--plant", &l.plant, "-o", "tuned.toml"];
    let (_, screen) = on_a_terminal(&l.dir, &args);
    assert!(bar_drawn(&screen, "tune: experiment"), "{screen:?}");
    let last = last_line(&screen);
    assert!(
        last.starts_with("error: ") && last.contains("tune refused"),
        "{screen:?}"
    );
    let o = modelfree(&l.dir, &args);
    let err = text(&o.stderr);
    assert!(err.starts_with("error: ") && no_bar(&err), "{err:?}");
    let (_, screen) = on_a_terminal(&l.dir, &[&args[..], &["--quiet"]].concat());
    assert!(
        !screen.contains(" left") && screen.starts_with("error: "),
        "{screen:?}"
    );
}
