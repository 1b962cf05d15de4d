//! The controller FMU on every platform it carries, through a small C host
//! (tests/host/closed_loop.c) built for each platform and run natively
//! (linux64), under wine (win64) and under qemu-aarch64 (aarch64-linux): the
//! linear example's closed loop, the same with a coupled α, and the three-tank
//! example's inputs as `modelfree simulate` recorded them (its plant is not
//! linear: the host replays them). The control signals must equal the native
//! FMI 2.0 run's bit for bit, and the FMI 3.0 FMU of each configuration,
//! driven through the FMI 3.0 functions by the same host built with `-DFMI3`,
//! must print the same bits on every platform too. And each binary exports
//! exactly the functions of its standard.
//!
//! A platform is tested when the packaged FMU carries it and its compiler and
//! runner are installed; set `MODELFREE_REQUIRE_PLATFORMS=all` (scripts/test
//! does when the cross toolchains are there) to make a missing one a failure.
//! The symbol test also keeps the README's minimum glibc true.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

use common::{examples, read_csv};
use model_description::{FmiVersion, Platform};
use modelfree_plant_models::linear::{continuous_realisation, zoh};
use modelfree_plant_models::PlantKind;

const MODELFREE: &str = env!("CARGO_BIN_EXE_modelfree");
const HOST: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/host");
/// Closed-loop steps (6 s at the example's 10 ms sample period).
const STEPS: usize = 600;

/// The FMI 2.0 common and co-simulation functions (FMI 2.0.4 §2.1.2, §4.2), as the host
/// crate loads them.
const FMI2_CS_FUNCTIONS: [&str; 34] = fmi_host::Fns::NAMES;

/// How to build and run a host program for one platform.
struct Toolchain {
    cc: &'static str,
    /// The command that runs a program of that platform here.
    runner: &'static [&'static str],
    /// Lists the exported symbols of a library (the output is parsed per platform).
    symbols: &'static [&'static str],
}

fn toolchain(p: Platform) -> Toolchain {
    match p {
        Platform::Linux64 => Toolchain {
            cc: "cc",
            runner: &[],
            symbols: &["nm", "-D", "--defined-only"],
        },
        Platform::Win64 => Toolchain {
            cc: "x86_64-w64-mingw32-gcc",
            runner: &["wine"],
            symbols: &["x86_64-w64-mingw32-objdump", "-p"],
        },
        Platform::Aarch64Linux => Toolchain {
            cc: "aarch64-linux-gnu-gcc",
            runner: &["qemu-aarch64", "-L", "/usr/aarch64-linux-gnu"],
            symbols: &["aarch64-linux-gnu-nm", "-D", "--defined-only"],
        },
    }
}

fn installed(cmd: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {cmd}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

fn required() -> BTreeSet<Platform> {
    match std::env::var("MODELFREE_REQUIRE_PLATFORMS").as_deref() {
        Ok("all") => Platform::ALL.into_iter().collect(),
        Ok(list) if !list.is_empty() => list.split(',').map(|p| p.parse().unwrap()).collect(),
        _ => BTreeSet::from([Platform::Linux64]),
    }
}

/// The FMI 3.0 functions: every one of the headers, by interface type (fmpy's `FMU3Slave`
/// loads them all).
fn fmi3_functions() -> BTreeSet<String> {
    use fmi_host::sys3;
    [
        sys3::FMI3_COMMON_FUNCTIONS,
        sys3::FMI3_MODEL_EXCHANGE_FUNCTIONS,
        sys3::FMI3_CO_SIMULATION_FUNCTIONS,
        sys3::FMI3_SCHEDULED_EXECUTION_FUNCTIONS,
    ]
    .concat()
    .into_iter()
    .map(str::to_string)
    .collect()
}

/// The FMU of `config` for `version`, packaged with every embedded platform, extracted into
/// a fresh directory; returns (directory, platforms it carries).
fn packaged(tag: &str, config: &Path, version: FmiVersion) -> (PathBuf, Vec<Platform>) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("platforms-{tag}-{}", version.number()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let fmu = dir.join(format!("{tag}.fmu"));
    let o = Command::new(MODELFREE)
        .arg("package")
        .arg(config)
        .args(["--fmi-version", version.number()])
        .arg("-o")
        .arg(&fmu)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let unzipped = dir.join("fmu");
    fmi_host::archive::extract(&fmu, &unzipped).unwrap();
    let carried = Platform::ALL
        .into_iter()
        .filter(|&p| library(&unzipped, p, version).is_file())
        .collect();
    (unzipped, carried)
}

/// The library of an extracted FMU for platform `p`.
fn library(fmu: &Path, p: Platform, version: FmiVersion) -> PathBuf {
    let md = fmi_host::ModelDescription::read(fmu).unwrap();
    fmu.join(p.library_path_for(version, md.co_simulation_id().unwrap()))
}

/// The linear example with a coupled α (off-diagonal terms), written into the target's
/// scratch directory.
fn coupled_config() -> PathBuf {
    let text = std::fs::read_to_string(examples().join("linear2x2.toml")).unwrap();
    let coupled = text.replace(
        "alpha = [[10.0, 0.0], [0.0, 10.0]]",
        "alpha = [[10.0, 2.0], [1.0, 10.0]]",
    );
    assert_ne!(coupled, text, "the example's alpha line moved");
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("platforms-coupled.toml");
    std::fs::write(&path, coupled).unwrap();
    path
}

/// What the host feeds the controller.
enum Inputs {
    /// The linear plant in closed loop (its exact discretisation), [`STEPS`] steps.
    LinearPlant,
    /// Recorded inputs, one row per step: y[1], y[2], setpoint[1], setpoint[2]; step `h` (s).
    Replay { h: f64, rows: Vec<[f64; 4]> },
}

/// The three-tank example's closed loop as `modelfree simulate` runs it here (its 2.0 FMUs, the
/// paper's setpoint steps, noise on): the inputs the controller received at each step, and the
/// u it answered.
fn tanks_recording() -> (Inputs, Vec<[f64; 2]>) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("platforms-tanks-run");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let plant = common::plant_fmu(&dir, PlantKind::ThreeTanks);
    std::fs::write(
        dir.join("ref.csv"),
        "time,controller.setpoint[1],controller.setpoint[2]\n0,0.2,0.1\n100,0.45,0.1\n400,0.45,0.3\n",
    )
    .unwrap();
    let cfg = examples().join("three_tanks.toml");
    let mut args = vec![
        "simulate".to_string(),
        cfg.display().to_string(),
        "--plant".into(),
        plant.display().to_string(),
    ];
    for a in [
        "--stop-time 500 --step 0.1 --input-file ref.csv --output-file run.csv -q",
        "--start-value plant.x0[1] 0.2 --start-value plant.x0[2] 0.1 --start-value plant.x0[3] 0.15",
        "--start-value plant.noise_std 0.002 --start-value plant.noise_seed 3",
    ] {
        args.extend(a.split(' ').map(str::to_string));
    }
    for v in [
        "plant.y[1]",
        "plant.y[2]",
        "controller.setpoint[1]",
        "controller.setpoint[2]",
        "controller.u[1]",
        "controller.u[2]",
    ] {
        args.extend(["--output-variable".into(), v.into()]);
    }
    run(Command::new(MODELFREE).current_dir(&dir).args(&args));
    let (_, rows) = read_csv(&dir.join("run.csv"));
    assert_eq!(rows.len(), 5001);
    let inputs = rows.iter().map(|r| [r[1], r[2], r[3], r[4]]).collect();
    let u = rows.iter().map(|r| [r[5], r[6]]).collect();
    (
        Inputs::Replay {
            h: 0.1,
            rows: inputs,
        },
        u,
    )
}

/// The platforms to test: carried and runnable here. Fails when a required
/// one is not; prints the ones skipped.
fn testable(carried: &[Platform], what: &str) -> Vec<Platform> {
    let need = required();
    let mut out = Vec::new();
    for p in Platform::ALL {
        let t = toolchain(p);
        let mut missing: Vec<&str> = Vec::new();
        if !carried.contains(&p) {
            missing.push("its binary in the FMU (scripts/build-cross)");
        }
        for cmd in [t.cc, t.symbols[0]]
            .into_iter()
            .chain(t.runner.first().copied())
        {
            if !installed(cmd) {
                missing.push(cmd);
            }
        }
        if missing.is_empty() {
            out.push(p);
        } else {
            assert!(
                !need.contains(&p),
                "{what} on {p} is required but needs {missing:?}"
            );
            eprintln!("{what}: {p} skipped (needs {missing:?})");
        }
    }
    out
}

fn bits(x: f64) -> String {
    format!("{:016x}", x.to_bits())
}

/// The valueReference of variable `name` in modelDescription.xml (2.0 or 3.0).
fn value_reference(xml: &str, name: &str) -> u32 {
    let at = xml
        .find(&format!(" name=\"{name}\""))
        .unwrap_or_else(|| panic!("{name} not in modelDescription.xml"));
    let start = xml[..at].rfind('<').unwrap();
    let element = &xml[start..start + xml[start..].find('>').unwrap()];
    let v = element.split("valueReference=\"").nth(1).unwrap();
    v[..v.find('"').unwrap()].parse().unwrap()
}

/// The host's input: GUID (instantiation token), resource URI (path), steps, value references,
/// h, and the plant's exact discretisation or the recorded inputs (bit patterns).
fn spec(fmu: &Path, resource: &str, version: FmiVersion, inputs: &Inputs) -> String {
    let xml = std::fs::read_to_string(fmu.join("modelDescription.xml")).unwrap();
    let (token, names) = match version {
        FmiVersion::Fmi2 => (
            "guid=\"",
            ["y[1]", "y[2]", "setpoint[1]", "setpoint[2]", "u[1]", "u[2]"],
        ),
        FmiVersion::Fmi3 => (
            "instantiationToken=\"",
            ["y", "y", "setpoint", "setpoint", "u", "u"],
        ),
    };
    let guid = xml.split(token).nth(1).unwrap().split('"').next().unwrap();
    let vrs: Vec<String> = names
        .iter()
        .map(|n| value_reference(&xml, n).to_string())
        .collect();
    let vrs = vrs.join(" ");
    if let Inputs::Replay { h, rows } = inputs {
        let mut s = format!("{guid} {resource} {} 0\n{vrs}\n{}\n", rows.len(), bits(*h));
        for r in rows {
            let row: Vec<String> = r.iter().map(|&x| bits(x)).collect();
            writeln!(s, "{}", row.join(" ")).unwrap();
        }
        return s;
    }
    let (a, b, c) = continuous_realisation();
    let h = 0.01;
    let (ad, bd) = zoh(&a, &b, h);
    let n = a.nrows();
    let mut s = format!("{guid} {resource} {STEPS} {n}\n{vrs}\n{}\n", bits(h));
    for i in 0..n {
        let row: Vec<String> = (0..n).map(|j| bits(ad[(i, j)])).collect();
        writeln!(s, "{}", row.join(" ")).unwrap();
    }
    for i in 0..n {
        writeln!(s, "{} {}", bits(bd[(i, 0)]), bits(bd[(i, 1)])).unwrap();
    }
    for j in 0..2 {
        let row: Vec<String> = (0..n).map(|i| bits(c[(j, i)])).collect();
        writeln!(s, "{}", row.join(" ")).unwrap();
    }
    s
}

/// A path as the platform's program sees it: wine maps `/` to drive Z:.
fn native_path(p: Platform, path: &Path) -> String {
    match p {
        Platform::Win64 => format!("Z:{}", path.display()).replace('/', "\\"),
        _ => path.display().to_string(),
    }
}

/// The resources as a host of `version` on `p` names them: a `file:` URI (2.0), a native path
/// with a trailing separator (3.0).
fn resource_location(p: Platform, fmu: &Path, version: FmiVersion) -> String {
    let dir = fmu.join("resources");
    match (version, p) {
        (FmiVersion::Fmi2, Platform::Win64) => format!("file:///Z:{}", dir.display()),
        (FmiVersion::Fmi2, _) => format!("file://{}", dir.display()),
        (FmiVersion::Fmi3, Platform::Win64) => format!("{}\\", native_path(p, &dir)),
        (FmiVersion::Fmi3, _) => format!("{}/", dir.display()),
    }
}

fn run(cmd: &mut Command) -> String {
    let o = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(
        o.status.success(),
        "{cmd:?} failed ({}):\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).replace("\r\n", "\n")
}

/// Builds the host for `p` and `version`, runs the closed loop, returns its output lines.
fn closed_loop(
    p: Platform,
    fmu: &Path,
    work: &Path,
    version: FmiVersion,
    inputs: &Inputs,
) -> Vec<String> {
    let t = toolchain(p);
    let dir = work.join(format!("{}-{}", p.folder(), version.number()));
    std::fs::create_dir_all(&dir).unwrap();
    let exe = dir.join(if p == Platform::Win64 {
        "closed_loop.exe"
    } else {
        "closed_loop"
    });
    let mut cc = Command::new(t.cc);
    cc.args([
        "-std=c99",
        "-O2",
        "-ffp-contract=off",
        "-Wall",
        "-Werror",
        "-o",
    ])
    .arg(&exe)
    .arg(Path::new(HOST).join("closed_loop.c"));
    if version == FmiVersion::Fmi3 {
        cc.arg("-DFMI3");
    }
    if p != Platform::Win64 {
        cc.arg("-ldl");
    }
    run(&mut cc);
    let spec_file = dir.join("spec.txt");
    std::fs::write(
        &spec_file,
        spec(fmu, &resource_location(p, fmu, version), version, inputs),
    )
    .unwrap();
    let lib = library(fmu, p, version);
    let mut cmd = match t.runner {
        [] => Command::new(&exe),
        [runner, args @ ..] => {
            let mut c = Command::new(runner);
            c.args(args).arg(native_path(p, &exe));
            c
        }
    };
    if p == Platform::Win64 {
        // Wine 8 has no bcryptprimitives.dll; the stand-in goes beside the host.
        run(Command::new(t.cc)
            .args(["-O2", "-shared", "-o"])
            .arg(dir.join("bcryptprimitives.dll"))
            .arg(Path::new(HOST).join("bcryptprimitives.c"))
            .arg("-ladvapi32"));
        cmd.env(
            "WINEPREFIX",
            Path::new(env!("CARGO_TARGET_TMPDIR")).join("wineprefix"),
        )
        .env("WINEDEBUG", "-all");
    }
    cmd.arg(native_path(p, &lib))
        .arg(native_path(p, &spec_file));
    run(&mut cmd).lines().map(str::to_owned).collect()
}

fn value(hex: &str) -> f64 {
    f64::from_bits(u64::from_str_radix(hex, 16).unwrap())
}

/// The control signals of `config` with `inputs` on every platform and standard, each equal to
/// `native` (the FMI 2.0 FMU's on linux64) at every step.
fn same_bits_everywhere(tag: &str, config: &Path, inputs: &Inputs, native: &[String]) {
    for version in [FmiVersion::Fmi2, FmiVersion::Fmi3] {
        let (fmu, carried) = packaged(tag, config, version);
        let work = fmu.parent().unwrap().join("hosts");
        let v = version.number();
        for p in testable(&carried, &format!("{tag}: FMI {v} closed loop")) {
            let out = closed_loop(p, &fmu, &work, version, inputs);
            assert_eq!(out.len(), native.len(), "{tag}: FMI {v} on {p}");
            if let Some(k) = (0..out.len()).find(|&k| out[k] != native[k]) {
                panic!(
                    "{tag}: FMI {v} on {p} differs from FMI 2.0 on linux64 first at step {k}: {} vs {}",
                    out[k], native[k]
                );
            }
            eprintln!(
                "closed loop: {tag}, FMI {v} on {p} equals FMI 2.0 on linux64 bit for bit over {} steps",
                out.len()
            );
        }
    }
}

/// The native FMI 2.0 run of `config` with `inputs`: the reference of every other.
fn native_run(tag: &str, config: &Path, inputs: &Inputs) -> Vec<String> {
    let (fmu, _) = packaged(&format!("{tag}-native"), config, FmiVersion::Fmi2);
    let work = fmu.parent().unwrap().join("hosts");
    closed_loop(Platform::Linux64, &fmu, &work, FmiVersion::Fmi2, inputs)
}

#[test]
fn the_closed_loop_is_bit_identical_on_every_platform() {
    let linear = examples().join("linear2x2.toml");
    let native = native_run("loop", &linear, &Inputs::LinearPlant);
    assert_eq!(native.len(), STEPS);
    // a real closed loop: both outputs reach their setpoints (1 and 0.5)
    let last: Vec<f64> = native[STEPS - 1].split(' ').map(value).collect();
    assert!(
        (last[2] - 1.0).abs() < 0.05 && (last[3] - 0.5).abs() < 0.05,
        "{last:?}"
    );
    assert!(native
        .iter()
        .all(|l| l.split(' ').map(value).all(f64::is_finite)));
    same_bits_everywhere("loop", &linear, &Inputs::LinearPlant, &native);
}

#[test]
fn the_coupled_alpha_closed_loop_is_bit_identical_on_every_platform() {
    let coupled = coupled_config();
    let native = native_run("coupled", &coupled, &Inputs::LinearPlant);
    let uncoupled = native_run(
        "uncoupled",
        &examples().join("linear2x2.toml"),
        &Inputs::LinearPlant,
    );
    assert_ne!(native, uncoupled, "the coupling changes u");
    same_bits_everywhere("coupled", &coupled, &Inputs::LinearPlant, &native);
}

/// The three-tank example: the host replays what `modelfree simulate` fed the controller, and
/// every platform and standard answers the u that simulate recorded.
#[test]
fn the_three_tank_controller_is_bit_identical_on_every_platform() {
    let (inputs, recorded_u) = tanks_recording();
    let tanks = examples().join("three_tanks.toml");
    let native = native_run("tanks", &tanks, &inputs);
    for (k, (line, u)) in native.iter().zip(&recorded_u).enumerate() {
        let got: Vec<f64> = line.split(' ').map(value).collect();
        assert_eq!(
            (got[0].to_bits(), got[1].to_bits()),
            (u[0].to_bits(), u[1].to_bits()),
            "step {k}: the replayed controller answers simulate's u"
        );
    }
    assert!(
        recorded_u.iter().any(|u| u[0] > 0.0 && u[1] > 0.0),
        "the pumps ran"
    );
    same_bits_everywhere("tanks", &tanks, &inputs, &native);
}

/// The names a library exports, from `nm -D` (ELF) or `objdump -p` (PE).
fn exported(p: Platform, lib: &Path) -> BTreeSet<String> {
    let t = toolchain(p);
    let out = run(Command::new(t.symbols[0]).args(&t.symbols[1..]).arg(lib));
    if p == Platform::Win64 {
        let table = out
            .split("[Ordinal/Name Pointer] Table")
            .nth(1)
            .expect("objdump printed no export table");
        table
            .lines()
            .skip(1)
            .take_while(|l| l.trim_start().starts_with('['))
            .map(|l| l.split(']').nth(1).unwrap().trim().to_string())
            .collect()
    } else {
        out.lines()
            .filter_map(|l| l.split_whitespace().last().map(str::to_owned))
            .collect()
    }
}

/// The newest glibc symbol version a Linux library needs (strong references
/// only: a weak one is looked up at run time and may be absent).
fn glibc_needed(p: Platform, lib: &Path) -> (u32, u32) {
    let nm = toolchain(p).symbols[0];
    let out = run(Command::new(nm).args(["-D", "--undefined-only"]).arg(lib));
    out.lines()
        .filter(|l| l.split_whitespace().next() == Some("U"))
        .filter_map(|l| l.split("@GLIBC_").nth(1))
        .map(|v| {
            let mut it = v.split('.').map(|n| n.parse::<u32>().unwrap());
            (it.next().unwrap(), it.next().unwrap_or(0))
        })
        .max()
        .expect("a Linux library that needs no glibc symbol?")
}

#[test]
fn every_binary_exports_exactly_the_functions_of_its_standard() {
    for version in [FmiVersion::Fmi2, FmiVersion::Fmi3] {
        let (fmu, carried) = packaged("symbols", &examples().join("linear2x2.toml"), version);
        let want: BTreeSet<String> = match version {
            FmiVersion::Fmi2 => FMI2_CS_FUNCTIONS.iter().map(|s| s.to_string()).collect(),
            FmiVersion::Fmi3 => fmi3_functions(),
        };
        let v = version.number();
        for p in testable(&carried, &format!("FMI {v} symbol check")) {
            let lib = library(&fmu, p, version);
            assert_eq!(exported(p, &lib), want, "FMI {v} on {p}: exported symbols");
            if p != Platform::Win64 {
                // README, "Platforms": both Linux binaries need glibc 2.34 or later.
                assert_eq!(glibc_needed(p, &lib), (2, 34), "{p}: update the README");
            }
        }
    }
}
