//! `modelfree simulate` as a user meets it, without a plant FMU built by cargo (those tests,
//! on the shipped plants, are in tests/simulate/): the master's mechanics with a second
//! controller FMU standing in as the plant, and every error a user will make, each one line
//! with its own exit code.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use model_description::{package_fmu, Binary, FmuContents};

const MODELFREE: &str = env!("CARGO_BIN_EXE_modelfree");

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples")
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("modelfree-sim-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn modelfree(dir: &Path, args: &[&str]) -> Output {
    Command::new(MODELFREE)
        .current_dir(dir)
        .args(args)
        .output()
        .expect("running modelfree")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The linear example's controller packaged in `dir` (also standing in as a plant).
fn controller(dir: &Path) -> PathBuf {
    let out = dir.join("ctl.fmu");
    if !out.exists() {
        let cfg = examples().join("linear2x2.toml");
        let o = modelfree(
            dir,
            &[
                "package",
                cfg.to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
            ],
        );
        assert!(o.status.success(), "{}", text(&o.stderr));
    }
    out
}

/// Reads a CSV written by simulate: header and rows of numbers.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let head = r.headers().unwrap().iter().map(str::to_string).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(|c| c.parse().unwrap()).collect())
        .collect();
    (head, rows)
}

/// A run whose "plant" is a second controller: controller.u[1] -> plant.y[1] and back.
fn two_controllers(dir: &Path, extra: &[&str]) -> Output {
    let c = controller(dir);
    let c = c.to_str().unwrap();
    let mut args = vec![
        "simulate",
        c,
        "--plant",
        c,
        "--connect",
        "controller.u[1]=plant.y[1]",
        "--connect",
        "plant.u[1]=controller.y[1]",
    ];
    args.extend_from_slice(extra);
    modelfree(dir, &args)
}

#[test]
fn the_csv_holds_the_asked_variables_on_the_step_grid_with_inputs_held() {
    let d = temp_dir("grid");
    std::fs::write(
        d.join("ref.csv"),
        "time,controller.setpoint[1]\n0,0\n0.05,1\n0.08,-2\n",
    )
    .unwrap();
    let o = two_controllers(
        &d,
        &[
            "--stop-time",
            "0.1",
            "--input-file",
            "ref.csv",
            "--output-variable",
            "controller.setpoint[1]",
            "--output-variable",
            "plant.y[1]",
            "--output-variable",
            "controller.u[1]",
            "--output-variable",
            "bad_samples",
            "--output-file",
            "out.csv",
        ],
    );
    // `bad_samples` is in both FMUs: ambiguous without a prefix.
    assert_eq!(o.status.code(), Some(3), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("write controller.bad_samples or plant.bad_samples"));

    let o = two_controllers(
        &d,
        &[
            "--stop-time",
            "0.1",
            "--input-file",
            "ref.csv",
            "--output-variable",
            "controller.setpoint[1]",
            "--output-variable",
            "plant.y[1]",
            "--output-variable",
            "controller.u[1]",
            "--output-variable",
            "plant.bad_samples",
            "--output-file",
            "out.csv",
        ],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(
        err.contains(
            "controller.u[1] -> plant.y[1] (given), plant.u[1] -> controller.y[1] (given)"
        ),
        "{err}"
    );
    assert!(err.contains("11 points, step 0.01 s"), "{err}");
    let (head, rows) = read_csv(&d.join("out.csv"));
    assert_eq!(
        head,
        [
            "time",
            "controller.setpoint[1]",
            "plant.y[1]",
            "controller.u[1]",
            "plant.bad_samples"
        ]
    );
    assert_eq!(rows.len(), 11);
    for (k, r) in rows.iter().enumerate() {
        // t_k = k h exactly, and the setpoint is the last row at or before t_k.
        assert_eq!(r[0], k as f64 * 0.01);
        let want = if r[0] >= 0.08 {
            -2.0
        } else if r[0] >= 0.05 {
            1.0
        } else {
            0.0
        };
        assert_eq!(r[1], want, "t = {}", r[0]);
        // The connection: the plant's y[1] is the controller's u[1] at the same point.
        assert_eq!(r[2], r[3], "t = {}", r[0]);
    }
    assert!(rows.iter().any(|r| r[3] != 0.0), "the loop moved");
}

#[test]
fn the_step_defaults_to_the_sample_period_and_a_horizon_off_the_grid_ends_with_a_short_step() {
    let d = temp_dir("step");
    let o = two_controllers(
        &d,
        &[
            "--stop-time",
            "0.105",
            "--step",
            "0.02",
            "-q",
            "--output-file",
            "a.csv",
        ],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(o.stderr.is_empty(), "--quiet: {}", text(&o.stderr));
    let (_, rows) = read_csv(&d.join("a.csv"));
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    assert_eq!(t, [0.0, 0.02, 0.04, 0.06, 0.08, 0.1, 0.105]);
    // The sample period of the controller (a start value overrides the declared 0.01).
    let o = two_controllers(
        &d,
        &[
            "--stop-time",
            "0.1",
            "--start-value",
            "controller.sample_period",
            "0.02",
            "--output-file",
            "b.csv",
        ],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(read_csv(&d.join("b.csv")).1.len(), 6);
    // Standard output by default.
    let o = two_controllers(&d, &["--stop-time", "0.02", "-q"]);
    let out = text(&o.stdout);
    assert!(out.starts_with("time,controller.u[1],"), "{out}");
    assert_eq!(out.lines().count(), 4, "{out}");
}

/// The error line (`error: ...`) of a failed run and its exit code; the run is `--quiet`, so
/// that line is all of standard error.
fn failure(o: &Output) -> (i32, String) {
    let err = text(&o.stderr);
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.starts_with("error: "), "{err}");
    (o.status.code().unwrap(), err.trim_end().to_string())
}

#[test]
fn a_name_that_is_in_neither_fmu_is_named() {
    let d = temp_dir("name");
    let (code, e) = failure(&two_controllers(
        &d,
        &["-q", "--start-value", "plant.Kq[1]", "2"],
    ));
    assert_eq!(code, 3);
    assert!(
        e.ends_with("plant.Kq[1]: the plant FMU (linear2x2_ipid) has no variable Kq[1]"),
        "{e}"
    );
    let (code, e) = failure(&two_controllers(&d, &["-q", "--output-variable", "nope"]));
    assert_eq!(code, 3);
    assert!(e.contains("nope: neither the controller (linear2x2_ipid) nor the plant (linear2x2_ipid) has a variable nope"), "{e}");
    let (code, e) = failure(&two_controllers(
        &d,
        &["-q", "--connect", "plant.u[9]=controller.y[2]"],
    ));
    assert_eq!(code, 3);
    assert!(e.contains("plant.u[9]"), "{e}");
}

#[test]
fn a_causality_mismatch_is_named() {
    let d = temp_dir("causality");
    let (code, e) = failure(&two_controllers(
        &d,
        &["-q", "--connect", "controller.y[2]=plant.y[2]"],
    ));
    assert_eq!(code, 4);
    assert_eq!(e, "error: controller.y[2]=plant.y[2]: controller.y[2] is an input, not an output (a connection reads an output and sets an input)");
    let (code, e) = failure(&two_controllers(
        &d,
        &["-q", "--start-value", "controller.u[1]", "1"],
    ));
    assert_eq!(code, 4);
    assert!(
        e.contains("controller.u[1]: an output of the controller"),
        "{e}"
    );
    let (code, e) = failure(&two_controllers(
        &d,
        &["-q", "--connect", "controller.u[2]=controller.y[2]"],
    ));
    assert_eq!(code, 4);
    assert!(e.contains("a connection joins the two FMUs"), "{e}");
}

#[test]
fn a_model_exchange_only_plant_is_named() {
    let d = temp_dir("me");
    let md = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="bouncer" guid="{1}">
  <ModelExchange modelIdentifier="bouncer"/>
  <ModelVariables><ScalarVariable name="h" valueReference="0" causality="output"><Real/></ScalarVariable></ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/></Outputs></ModelStructure>
</fmiModelDescription>"#;
    package_fmu(
        &d.join("me.fmu"),
        &FmuContents {
            model_identifier: "bouncer",
            model_description_xml: md,
            binaries: &[Binary {
                platform: "linux64",
                bytes: b"not a library",
            }],
            resources: &[],
            documentation_html: None,
        },
    )
    .unwrap();
    let c = controller(&d);
    let (code, e) = failure(&modelfree(
        &d,
        &["simulate", c.to_str().unwrap(), "--plant", "me.fmu", "-q"],
    ));
    assert_eq!(code, 5);
    assert_eq!(
        e,
        "error: me.fmu: bouncer: not a co-simulation FMU (model exchange only)"
    );
}

#[test]
fn a_plant_without_a_binary_for_this_platform_is_named() {
    let d = temp_dir("nobin");
    std::fs::write(d.join("fake.dll"), b"MZ").unwrap();
    let cfg = examples().join("linear2x2.toml");
    let o = modelfree(
        &d,
        &[
            "package",
            cfg.to_str().unwrap(),
            "-o",
            "win.fmu",
            "--platforms",
            "win64",
            "--binary",
            "win64=fake.dll",
        ],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let c = controller(&d);
    let (code, e) = failure(&modelfree(
        &d,
        &["simulate", c.to_str().unwrap(), "--plant", "win.fmu", "-q"],
    ));
    assert_eq!(code, 6);
    assert!(
        e.starts_with("error: win.fmu: no binary for this platform: binaries/linux64/ has no linear2x2_ipid library (the FMU carries: win64)"),
        "{e}"
    );
}

#[test]
fn an_input_file_column_that_is_not_a_variable_is_named() {
    let d = temp_dir("csvcol");
    std::fs::write(
        d.join("ref.csv"),
        "time,controller.setpoint[1],setpont[2]\n0,1,2\n",
    )
    .unwrap();
    let (code, e) = failure(&two_controllers(
        &d,
        &["-q", "--stop-time", "0.1", "--input-file", "ref.csv"],
    ));
    assert_eq!(code, 7);
    assert!(
        e.starts_with("error: ref.csv: column setpont[2] is not a variable: "),
        "{e}"
    );
    std::fs::write(d.join("ref.csv"), "time,controller.u[1]\n0,1\n").unwrap();
    let (code, e) = failure(&two_controllers(
        &d,
        &["-q", "--stop-time", "0.1", "--input-file", "ref.csv"],
    ));
    assert_eq!(
        code, 4,
        "an output in the input file is a causality mismatch"
    );
    assert!(
        e.contains("ref.csv: column controller.u[1]: controller.u[1] is a Real output"),
        "{e}"
    );
}

#[test]
fn bad_option_values_and_missing_files_are_usage_and_io_errors() {
    let d = temp_dir("usage");
    let (code, e) = failure(&two_controllers(
        &d,
        &["-q", "--step", "-1", "--stop-time", "-0.5"],
    ));
    assert_eq!(code, 2);
    assert!(e.contains("step -1: must be positive"), "{e}");
    let (code, e) = failure(&two_controllers(&d, &["-q", "--stop-time", "-0.5"]));
    assert_eq!(code, 2);
    assert!(
        e.contains("stop time -0.5: must be finite and not before the start time 0"),
        "{e}"
    );
    // A negative start value is a value, not an option.
    let o = two_controllers(
        &d,
        &[
            "-q",
            "--stop-time",
            "0.02",
            "--start-value",
            "controller.u_min[1]",
            "-5",
            "--output-file",
            "neg.csv",
        ],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let (code, e) = failure(&two_controllers(
        &d,
        &["-q", "--start-value", "Kp[1]", "fast"],
    ));
    assert_eq!(code, 2);
    assert!(e.contains("`fast` is not a number"), "{e}");
    let c = controller(&d);
    let (code, e) = failure(&modelfree(
        &d,
        &[
            "simulate",
            c.to_str().unwrap(),
            "--plant",
            "absent.fmu",
            "-q",
        ],
    ));
    assert_eq!(code, 1);
    assert!(
        e.contains("absent.fmu: no such file (the plant FMU)"),
        "{e}"
    );
    std::fs::write(d.join("bad.toml"), "name = 3\n").unwrap();
    let (code, e) = failure(&modelfree(
        &d,
        &["simulate", "bad.toml", "--plant", c.to_str().unwrap(), "-q"],
    ));
    assert_eq!(code, 1);
    assert!(e.starts_with("error: bad.toml: "), "{e}");
}

#[test]
fn a_batch_gives_one_result_per_run_and_reusing_instances_changes_nothing() {
    let d = temp_dir("batch");
    let run = |id: u32, extra: &str| {
        format!(
            r#"{{"id": {id}, "stop_time": 0.5, "metrics": {{"rms": {{"rms": ["controller.u[1]"]}}, "max": {{"max_abs": ["controller.u[1]", "plant.u[1]"]}}}}{extra}}}"#
        )
    };
    let lines = [
        run(
            0,
            r#", "inputs": {"time": [0, 0.2], "controller.setpoint[1]": [0, 1]}"#,
        ),
        run(1, r#", "start_values": {"controller.window[1]": 0}"#),
        run(
            2,
            r#", "inputs": {"time": [0, 0.1], "controller.setpoint[1]": [0, 2]}, "start_values": {"controller.Kp[1]": 3}"#,
        ),
        run(
            3,
            r#", "inputs": {"time": [0], "controller.setpoint[1]": [1]}, "diverged_if": {"limit": 0.001, "abs_above": ["controller.y_ref_used[1]"]}"#,
        ),
        run(
            4,
            r#", "inputs": {"time": [0, 0.2], "controller.setpoint[1]": [0, 1]}, "output_file": "four.csv""#,
        ),
    ];
    std::fs::write(d.join("runs.jsonl"), lines.join("\n") + "\n").unwrap();
    let reused = two_controllers(&d, &["-q", "--batch", "runs.jsonl"]);
    assert!(reused.status.success(), "{}", text(&reused.stderr));
    let fresh = two_controllers(&d, &["-q", "--batch", "runs.jsonl", "--fresh-instances"]);
    assert!(fresh.status.success(), "{}", text(&fresh.stderr));
    assert_eq!(text(&reused.stdout), text(&fresh.stdout));
    let results: Vec<serde_json::Value> = text(&reused.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let status: Vec<&str> = results
        .iter()
        .map(|r| r["status"].as_str().unwrap())
        .collect();
    assert_eq!(status, ["ok", "error", "ok", "diverged", "ok"]);
    assert_eq!(
        results[0]["points"], 50,
        "the stop time's point is not counted"
    );
    assert!(results[0]["metrics"]["rms"].as_f64().unwrap() > 0.0);
    assert_eq!(
        results[0],
        {
            let mut r = results[4].clone();
            r["id"] = 0.into();
            r
        },
        "run 4 is run 0 with a file"
    );
    assert_eq!(results[1]["exit_code"], 9);
    assert!(results[1]["error"]
        .as_str()
        .unwrap()
        .contains("window[1] = 0"));
    assert_ne!(results[0]["metrics"], results[2]["metrics"]);
    // The reference leaves 0 for 1 smoothly: it passes 0.001 within the 0.5 s.
    let p = results[3]["points"].as_u64().unwrap();
    assert!(p > 0 && p < 50, "{p}");
    let (head, rows) = read_csv(&d.join("four.csv"));
    assert_eq!(head[0], "time");
    assert_eq!(rows.len(), 51);
    // A malformed line refuses the batch, naming the line.
    std::fs::write(
        d.join("bad.jsonl"),
        format!("{}\n{{\"stop\": 1}}\n", lines[0]),
    )
    .unwrap();
    let (code, e) = failure(&two_controllers(&d, &["-q", "--batch", "bad.jsonl"]));
    assert_eq!(code, 7);
    assert!(e.contains("bad.jsonl line 2: unknown field `stop`"), "{e}");
}
