//! `modelfree simulate` as a user meets it, without a plant FMU built by cargo (those tests,
//! on the shipped plants, are in tests/simulate/): the master's mechanics with a second
//! controller FMU standing in as the plant, and every error a user will make, each one line
//! with its own exit code.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::{examples, read_csv, text, MODELFREE};
use model_description::{package_fmu, Binary, FmuContents, Platform};

/// A fresh folder holding the linear example's controller, packaged (`ctl.fmu`): the
/// controller of every run here, and the "plant" of most.
struct Fixture {
    dir: PathBuf,
    controller: String,
}

impl Fixture {
    fn new(tag: &str) -> Fixture {
        let dir = std::env::temp_dir().join(format!("modelfree-sim-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let f = Fixture {
            controller: dir.join("ctl.fmu").to_str().unwrap().to_string(),
            dir,
        };
        let cfg = examples().join("linear2x2.toml");
        let o = f.modelfree(&["package", cfg.to_str().unwrap(), "-o", &f.controller]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        f
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    fn write(&self, name: &str, contents: &str) {
        std::fs::write(self.path(name), contents).unwrap();
    }

    /// `modelfree ARGS`, run in the folder.
    fn modelfree(&self, args: &[&str]) -> Output {
        Command::new(MODELFREE)
            .current_dir(&self.dir)
            .args(args)
            .output()
            .expect("running modelfree")
    }

    /// `modelfree simulate CONTROLLER ARGS`.
    fn simulate(&self, args: &[&str]) -> Output {
        let mut all = vec!["simulate", &self.controller];
        all.extend_from_slice(args);
        self.modelfree(&all)
    }

    /// A run whose "plant" is a second controller: controller.u[1] -> plant.y[1] and back.
    fn two_controllers(&self, extra: &[&str]) -> Output {
        let mut args = vec![
            "--plant",
            &self.controller,
            "--connect",
            "controller.u[1]=plant.y[1]",
            "--connect",
            "plant.u[1]=controller.y[1]",
        ];
        args.extend_from_slice(extra);
        self.simulate(&args)
    }

    /// The error line of a `--quiet` run of two controllers that fails with exit code `code`.
    fn refused(&self, extra: &[&str], code: i32) -> String {
        let mut args = vec!["-q"];
        args.extend_from_slice(extra);
        failure(&self.two_controllers(&args), code)
    }
}

/// The error line (`error: ...`) of a failed `--quiet` run, which is all of its standard
/// error, after checking the exit code.
fn failure(o: &Output, code: i32) -> String {
    let err = text(&o.stderr);
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.starts_with("error: "), "{err}");
    assert_eq!(o.status.code(), Some(code), "{err}");
    err.trim_end().to_string()
}

#[test]
fn the_csv_holds_the_asked_variables_on_the_step_grid_with_inputs_held() {
    let f = Fixture::new("grid");
    f.write(
        "ref.csv",
        "time,controller.setpoint[1]\n0,0\n0.05,1\n0.08,-2\n",
    );
    fn recording(last: &str) -> Vec<&str> {
        let mut args = vec!["--stop-time", "0.1", "--input-file", "ref.csv"];
        for v in [
            "controller.setpoint[1]",
            "plant.y[1]",
            "controller.u[1]",
            last,
        ] {
            args.extend(["--output-variable", v]);
        }
        args.extend(["--output-file", "out.csv"]);
        args
    }
    // `bad_samples` is in both FMUs: ambiguous without a prefix.
    let e = f.refused(&recording("bad_samples"), 3);
    assert!(
        e.contains("write controller.bad_samples or plant.bad_samples"),
        "{e}"
    );

    let o = f.two_controllers(&recording("plant.bad_samples"));
    assert!(o.status.success(), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(
        err.contains(
            "controller.u[1] -> plant.y[1] (given), plant.u[1] -> controller.y[1] (given)"
        ),
        "{err}"
    );
    assert!(err.contains("11 points, step 0.01 s"), "{err}");
    let (head, rows) = read_csv(&f.path("out.csv"));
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

/// An FMI 3.0 controller, as controller and as "plant", in every mix with its 2.0 build: the
/// CSV is the same text. One element of an array is connected (`plant.y[1]`) and one element of
/// the 2-D `alpha` is given a start value, so the host writes whole 3.0 arrays whose other
/// elements it first reads back.
#[test]
fn a_3_0_fmu_runs_as_its_2_0_build_with_single_elements_of_its_arrays_set() {
    let f = Fixture::new("fmi3");
    let cfg = examples().join("linear2x2.toml");
    let o = f.modelfree(&[
        "package",
        cfg.to_str().unwrap(),
        "--fmi-version",
        "3",
        "-o",
        "ctl3.fmu",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    f.write("ref.csv", "time,controller.setpoint[1]\n0,0\n0.05,1\n");
    let run = |controller: &str, plant: &str| {
        let mut args = vec![
            "simulate",
            controller,
            "--plant",
            plant,
            "--connect",
            "controller.u[1]=plant.y[1]",
            "--connect",
            "plant.u[1]=controller.y[1]",
            "--start-value",
            "controller.alpha[1,2]",
            "0.5",
            "--start-value",
            "plant.mode",
            "1",
            "--start-value",
            "plant.u_manual[2]",
            "0.25",
            "--stop-time",
            "0.3",
            "--input-file",
            "ref.csv",
            "-q",
        ];
        for v in [
            "plant.y[1]",
            "plant.y[2]",
            "controller.u[1]",
            "controller.u[2]",
            "plant.u[2]",
            "controller.bad_samples",
            "plant.u_runaway[1]",
        ] {
            args.extend(["--output-variable", v]);
        }
        let o = f.modelfree(&args);
        assert!(
            o.status.success(),
            "{controller} / {plant}: {}",
            text(&o.stderr)
        );
        text(&o.stdout)
    };
    let two = run("ctl.fmu", "ctl.fmu");
    assert_eq!(two.lines().count(), 32);
    let (_, rows) = {
        f.write("two.csv", &two);
        read_csv(&f.path("two.csv"))
    };
    assert!(rows.iter().any(|r| r[3] != 0.0), "the loop moved");
    assert!(
        rows.iter().all(|r| r[5] == 0.25),
        "the manual u[2] of the plant"
    );
    for (c, p) in [
        ("ctl3.fmu", "ctl3.fmu"),
        ("ctl3.fmu", "ctl.fmu"),
        ("ctl.fmu", "ctl3.fmu"),
    ] {
        assert_eq!(run(c, p), two, "{c} / {p}");
    }
}

#[test]
fn the_step_defaults_to_the_sample_period_and_a_horizon_off_the_grid_ends_with_a_short_step() {
    let f = Fixture::new("step");
    let o = f.two_controllers(&[
        "--stop-time",
        "0.105",
        "--step",
        "0.02",
        "-q",
        "--output-file",
        "a.csv",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(o.stderr.is_empty(), "--quiet: {}", text(&o.stderr));
    let (_, rows) = read_csv(&f.path("a.csv"));
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    assert_eq!(t, [0.0, 0.02, 0.04, 0.06, 0.08, 0.1, 0.105]);
    // The sample period of the controller (a start value overrides the declared 0.01).
    let o = f.two_controllers(&[
        "--stop-time",
        "0.1",
        "--start-value",
        "controller.sample_period",
        "0.02",
        "--output-file",
        "b.csv",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(read_csv(&f.path("b.csv")).1.len(), 6);
    // Standard output by default.
    let o = f.two_controllers(&["--stop-time", "0.02", "-q"]);
    let out = text(&o.stdout);
    assert!(out.starts_with("time,controller.u[1],"), "{out}");
    assert_eq!(out.lines().count(), 4, "{out}");
}

#[test]
fn an_extracted_fmu_folder_runs_as_its_fmu_does() {
    let f = Fixture::new("folder");
    let dir = f.path("ctl.extracted");
    fmi_host::archive::extract(Path::new(&f.controller), &dir).unwrap();
    let run = |fmu: &str| {
        let args = ["--plant", fmu, "--stop-time", "0.5", "-q"];
        let o = f.modelfree(&[&["simulate", fmu][..], &args].concat());
        assert!(o.status.success(), "{}", text(&o.stderr));
        text(&o.stdout)
    };
    let from_folder = run(dir.to_str().unwrap());
    assert_eq!(from_folder.lines().count(), 52);
    assert_eq!(from_folder, run(&f.controller));
    // The folder is used in place, not removed.
    assert!(dir.join("modelDescription.xml").is_file());
    std::fs::remove_dir_all(dir.join("binaries")).unwrap();
    let e = failure(&f.simulate(&["--plant", "ctl.extracted", "-q"]), 6);
    assert!(
        e.starts_with("error: ctl.extracted: no binary for this platform"),
        "{e}"
    );
}

#[test]
fn a_name_that_is_in_neither_fmu_is_named() {
    let f = Fixture::new("name");
    let e = f.refused(&["--start-value", "plant.Kq[1]", "2"], 3);
    assert!(
        e.ends_with("plant.Kq[1]: the plant FMU (linear2x2_ipid) has no variable Kq[1]"),
        "{e}"
    );
    let e = f.refused(&["--output-variable", "nope"], 3);
    assert!(e.contains("nope: neither the controller (linear2x2_ipid) nor the plant (linear2x2_ipid) has a variable nope"), "{e}");
    let e = f.refused(&["--connect", "plant.u[9]=controller.y[2]"], 3);
    assert!(e.contains("plant.u[9]"), "{e}");
}

#[test]
fn a_causality_mismatch_is_named() {
    let f = Fixture::new("causality");
    let e = f.refused(&["--connect", "controller.y[2]=plant.y[2]"], 4);
    assert_eq!(e, "error: controller.y[2]=plant.y[2]: controller.y[2] is an input, not an output (a connection reads an output and sets an input)");
    let e = f.refused(&["--start-value", "controller.u[1]", "1"], 4);
    assert!(
        e.contains("controller.u[1]: an output of the controller"),
        "{e}"
    );
    let e = f.refused(&["--connect", "controller.u[2]=controller.y[2]"], 4);
    assert!(e.contains("a connection joins the two FMUs"), "{e}");
}

#[test]
fn a_model_exchange_only_plant_is_named() {
    let f = Fixture::new("me");
    let md = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="bouncer" guid="{1}">
  <ModelExchange modelIdentifier="bouncer"/>
  <ModelVariables><ScalarVariable name="h" valueReference="0" causality="output"><Real/></ScalarVariable></ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/></Outputs></ModelStructure>
</fmiModelDescription>"#;
    package_fmu(
        &f.path("me.fmu"),
        &FmuContents {
            fmi_version: model_description::FmiVersion::Fmi2,
            model_identifier: "bouncer",
            model_description_xml: md,
            binaries: &[Binary {
                platform: Platform::Linux64,
                bytes: b"not a library",
            }],
            resources: &[],
            documentation_html: None,
            documentation_files: &[],
        },
    )
    .unwrap();
    let e = failure(&f.simulate(&["--plant", "me.fmu", "-q"]), 5);
    assert_eq!(
        e,
        "error: me.fmu: bouncer: not a co-simulation FMU (model exchange only)"
    );
}

#[test]
fn a_plant_without_a_binary_for_this_platform_is_named() {
    let f = Fixture::new("nobin");
    // Not a library, but it names the entry point `modelfree package` looks for.
    f.write("fake.dll", "MZ fmi2DoStep\0");
    let cfg = examples().join("linear2x2.toml");
    let o = f.modelfree(&[
        "package",
        cfg.to_str().unwrap(),
        "-o",
        "win.fmu",
        "--platforms",
        "win64",
        "--binary",
        "win64=fake.dll",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let e = failure(&f.simulate(&["--plant", "win.fmu", "-q"]), 6);
    assert!(
        e.starts_with("error: win.fmu: no binary for this platform: binaries/linux64/ has no linear2x2_ipid library (the FMU carries: win64)"),
        "{e}"
    );
}

#[test]
fn an_input_file_column_that_is_not_a_variable_is_named() {
    let f = Fixture::new("csvcol");
    let run = ["--stop-time", "0.1", "--input-file", "ref.csv"];
    f.write("ref.csv", "time,controller.setpoint[1],setpont[2]\n0,1,2\n");
    let e = f.refused(&run, 7);
    assert!(
        e.starts_with("error: ref.csv: column setpont[2] is not a variable: "),
        "{e}"
    );
    // An output in the input file is a causality mismatch.
    f.write("ref.csv", "time,controller.u[1]\n0,1\n");
    let e = f.refused(&run, 4);
    assert!(
        e.contains("ref.csv: column controller.u[1]: controller.u[1] is a Real output"),
        "{e}"
    );
}

#[test]
fn bad_option_values_and_missing_files_are_usage_and_io_errors() {
    let f = Fixture::new("usage");
    let e = f.refused(&["--step", "-1", "--stop-time", "-0.5"], 2);
    assert!(e.contains("step -1: must be positive"), "{e}");
    let e = f.refused(&["--stop-time", "-0.5"], 2);
    assert!(
        e.contains("stop time -0.5: must be finite and not before the start time 0"),
        "{e}"
    );
    // A negative start value is a value, not an option.
    let o = f.two_controllers(&[
        "-q",
        "--stop-time",
        "0.02",
        "--start-value",
        "controller.u_min[1]",
        "-5",
        "--output-file",
        "neg.csv",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let e = f.refused(&["--start-value", "Kp[1]", "fast"], 2);
    assert!(e.contains("`fast` is not a number"), "{e}");
    let e = failure(&f.simulate(&["--plant", "absent.fmu", "-q"]), 1);
    assert!(
        e.contains("absent.fmu: no such file (the plant FMU)"),
        "{e}"
    );
    f.write("bad.toml", "name = 3\n");
    let e = failure(
        &f.modelfree(&["simulate", "bad.toml", "--plant", &f.controller, "-q"]),
        1,
    );
    assert!(e.starts_with("error: bad.toml: "), "{e}");
}

/// The image of a PNG file: width, height and RGB pixels (decoding checks every chunk's CRC
/// and the compressed stream).
fn read_png(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{path:?}");
    let pixels = buf[..info.buffer_size()]
        .chunks(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width, info.height, pixels)
}

#[test]
fn the_plot_draws_y_the_reference_and_u_of_each_channel_and_a_bad_path_fails_before_the_run() {
    let f = Fixture::new("plot");
    f.write(
        "ref.csv",
        "time,controller.setpoint[1],controller.setpoint[2]\n0,0,0\n0.2,1,-1\n",
    );
    let o = f.two_controllers(&[
        "-q",
        "--stop-time",
        "2",
        "--input-file",
        "ref.csv",
        "--output-variable",
        "controller.u[1]",
        "--output-file",
        "p.csv",
        "--plot",
        "p.png",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    // The CSV holds what was asked for, not what the plot needed besides.
    let (head, rows) = read_csv(&f.path("p.csv"));
    assert_eq!(head, ["time", "controller.u[1]"]);
    assert_eq!(rows.len(), 201);
    // Two channels (linear2x2): a y / y* panel of 300 px and a u panel of 200 px each.
    let (w, h, pixels) = read_png(&f.path("p.png"));
    assert_eq!((w, h), (1200, 1000));
    let size = std::fs::metadata(f.path("p.png")).unwrap().len();
    assert!((10_000..5_000_000).contains(&size), "{size} bytes");
    // The first line of a panel (y, u) and the second (y*) are drawn in their colours.
    for colour in [[230, 25, 75], [60, 180, 75]] {
        let n = pixels.iter().filter(|&&p| p == colour).count();
        assert!(n > 1000, "{n} pixels of {colour:?}");
    }

    // A path that cannot be written fails at once, in one line, and runs nothing.
    let bad = |png: &str, code: i32| {
        let args = ["--stop-time", "2", "--output-file", "q.csv", "--plot", png];
        let e = f.refused(&args, code);
        assert!(!f.path("q.csv").exists(), "{png}: the run did not start");
        e
    };
    assert_eq!(
        bad("absent/p.png", 1),
        "error: absent/p.png: cannot write the plot: the folder absent does not exist"
    );
    std::fs::create_dir(f.path("d.png")).unwrap();
    assert_eq!(
        bad("d.png", 1),
        "error: d.png: cannot write the plot: it is a folder"
    );
    assert_eq!(
        bad("p.svg", 2),
        "error: --plot p.svg: the plot is a PNG image; give a file name ending in .png"
    );
}

#[test]
fn a_batch_gives_one_result_per_run_and_reusing_instances_changes_nothing() {
    let f = Fixture::new("batch");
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
    f.write("runs.jsonl", &(lines.join("\n") + "\n"));
    let reused = f.two_controllers(&["-q", "--batch", "runs.jsonl"]);
    assert!(reused.status.success(), "{}", text(&reused.stderr));
    let fresh = f.two_controllers(&["-q", "--batch", "runs.jsonl", "--fresh-instances"]);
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
    let (head, rows) = read_csv(&f.path("four.csv"));
    assert_eq!(head[0], "time");
    assert_eq!(rows.len(), 51);
    // A malformed line refuses the batch, naming the line.
    f.write("bad.jsonl", &format!("{}\n{{\"stop\": 1}}\n", lines[0]));
    let e = f.refused(&["--batch", "bad.jsonl"], 7);
    assert!(e.contains("bad.jsonl line 2: unknown field `stop`"), "{e}");
}
