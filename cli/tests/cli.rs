//! `modelfree` as a user meets it: help, version, errors, default output,
//! platform selection, and packaging from a copy outside the source tree.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const MODELFREE: &str = env!("CARGO_BIN_EXE_modelfree");

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples")
}

fn run(exe: &Path, dir: &Path, args: &[&str]) -> Output {
    // A binary copied by this test can be briefly "busy": another test thread's fork may still
    // hold the copy's write descriptor until its own exec (the fork/exec ETXTBSY race of
    // multithreaded test runners). Retry for up to 2 s rather than fail on the race.
    let mut tries = 0;
    loop {
        match Command::new(exe).current_dir(dir).args(args).output() {
            Err(e) if e.kind() == std::io::ErrorKind::ExecutableFileBusy && tries < 100 => {
                tries += 1;
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
            r => return r.expect("running modelfree"),
        }
    }
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A fresh directory under the system temp dir (outside the source tree).
fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("modelfree-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The FMU extracted beside it (`<fmu>.d/`).
fn extracted(fmu: &Path) -> PathBuf {
    let dir = fmu.with_extension("d");
    let _ = std::fs::remove_dir_all(&dir);
    fmi_host::archive::extract(fmu, &dir).unwrap();
    dir
}

/// The archive's file names (directories end with '/' in a zip; here only files).
fn entries(fmu: &Path) -> BTreeSet<String> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeSet<String>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).unwrap().to_string_lossy().into_owned();
                out.insert(rel);
            }
        }
    }
    let root = extracted(fmu);
    let mut out = BTreeSet::new();
    walk(&root, &root, &mut out);
    out
}

fn entry(fmu: &Path, name: &str) -> Vec<u8> {
    std::fs::read(extracted(fmu).join(name)).unwrap()
}

/// The platforms this build of modelfree embeds FMI 2.0 libraries for (`modelfree platforms`).
fn embedded() -> Vec<String> {
    let o = run(Path::new(MODELFREE), Path::new("."), &["platforms"]);
    assert!(o.status.success());
    text(&o.stdout)
        .lines()
        .filter(|l| l.ends_with("\tFMI 2.0"))
        .map(|l| l.split('\t').next().unwrap().to_string())
        .collect()
}

#[test]
fn help_and_version() {
    let here = Path::new(".");
    let exe = Path::new(MODELFREE);
    let o = run(exe, here, &["--help"]);
    assert!(o.status.success());
    let help = text(&o.stdout);
    for cmd in ["check", "package", "model-description", "platforms"] {
        assert!(help.contains(cmd), "{help}");
    }
    let o = run(exe, here, &["help", "package"]);
    assert!(o.status.success());
    let help = text(&o.stdout);
    for opt in [
        "--output",
        "--platforms",
        "--binary",
        "<name>.fmu",
        "aarch64-linux",
    ] {
        assert!(help.contains(opt), "{opt} missing from:\n{help}");
    }
    // --version names the embedded platforms, -V only the version
    let o = run(exe, here, &["--version"]);
    assert!(o.status.success());
    let version = format!("modelfree {}", env!("CARGO_PKG_VERSION"));
    let long = text(&o.stdout);
    assert!(
        long.starts_with(&format!("{version} (FMU binaries: FMI 2.0 linux64"))
            && long.contains("; FMI 3.0 linux64"),
        "{long}"
    );
    let o = run(exe, here, &["-V"]);
    assert_eq!(text(&o.stdout).trim(), version);
}

#[test]
fn a_wrong_option_gets_the_usage_error_and_a_hint() {
    let o = run(
        Path::new(MODELFREE),
        Path::new("."),
        &["package", "x.toml", "--ouput", "y.fmu"],
    );
    assert_eq!(o.status.code(), Some(2));
    let err = text(&o.stderr);
    assert!(err.contains("unexpected argument '--ouput'"), "{err}");
    assert!(
        err.contains("--output"),
        "clap suggests the right option: {err}"
    );
    assert!(err.contains("--help"), "{err}");
    let o = run(
        Path::new(MODELFREE),
        Path::new("."),
        &["package", "x.toml", "--platforms", "arm"],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("unknown platform 'arm'"));
}

#[test]
fn check_ends_with_a_newline_and_names_the_guid() {
    let o = run(
        Path::new(MODELFREE),
        &examples(),
        &["check", "linear2x2.toml"],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    assert!(out.ends_with('\n'), "{out:?}");
    assert!(out.lines().last().unwrap().starts_with("GUID "), "{out}");
    let o = run(
        Path::new(MODELFREE),
        &examples(),
        &["check", "missing.toml"],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).starts_with("error: missing.toml"));
}

/// A copy of `modelfree` alone in a folder outside the tree packages with
/// its embedded binaries, into `<name>.fmu` in its current folder.
#[test]
fn an_installed_copy_packages_on_its_own() {
    let dir = temp_dir("installed");
    let exe = dir.join("bin/modelfree");
    std::fs::create_dir_all(exe.parent().unwrap()).unwrap();
    std::fs::copy(MODELFREE, &exe).unwrap();
    std::fs::copy(examples().join("linear2x2.toml"), dir.join("loop.toml")).unwrap();
    let work = dir.join("work");
    std::fs::create_dir_all(&work).unwrap();
    let o = run(&exe, &work, &["package", "../loop.toml"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let fmu = work.join("linear2x2_ipid.fmu");
    assert!(
        text(&o.stdout).starts_with("wrote linear2x2_ipid.fmu"),
        "{}",
        text(&o.stdout)
    );
    let names = entries(&fmu);
    for p in embedded() {
        let ext = if p.starts_with("win") { "dll" } else { "so" };
        let lib = format!("binaries/{p}/linear2x2_ipid.{ext}");
        assert!(names.contains(&lib), "{lib} not in {names:?}");
    }
    assert!(names.contains("binaries/linux64/linear2x2_ipid.so"));
    // the embedded linux64 library is a shared object exporting the FMI functions
    let so = entry(&fmu, "binaries/linux64/linear2x2_ipid.so");
    assert_eq!(&so[..4], b"\x7fELF");
    assert!(so.windows(15).any(|w| w == b"fmi2Instantiate"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// modelDescription.xml (hence the GUID) does not depend on the platforms.
#[test]
fn the_platform_set_changes_only_the_binaries() {
    let dir = temp_dir("platforms");
    let cfg = examples().join("linear2x2.toml");
    let cfg = cfg.to_str().unwrap();
    let all = embedded();
    let mut fmus = Vec::new();
    for set in [all.join(","), "linux64".to_string()] {
        let out = dir.join(format!("{}.fmu", set.replace(',', "_")));
        let o = run(
            Path::new(MODELFREE),
            &dir,
            &[
                "package",
                cfg,
                "-o",
                out.to_str().unwrap(),
                "--platforms",
                &set,
            ],
        );
        assert!(o.status.success(), "{}", text(&o.stderr));
        let binaries: BTreeSet<String> = entries(&out)
            .into_iter()
            .filter(|n| n.starts_with("binaries/"))
            .map(|n| n.split('/').nth(1).unwrap().to_string())
            .collect();
        assert_eq!(binaries, set.split(',').map(str::to_owned).collect());
        fmus.push(out);
    }
    assert_eq!(
        entry(&fmus[0], "modelDescription.xml"),
        entry(&fmus[1], "modelDescription.xml")
    );
    // the same run again gives the same bytes
    let again = dir.join("again.fmu");
    let o = run(
        Path::new(MODELFREE),
        &dir,
        &["package", cfg, "-o", again.to_str().unwrap()],
    );
    assert!(o.status.success());
    assert_eq!(
        std::fs::read(&again).unwrap(),
        std::fs::read(&fmus[0]).unwrap()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_platform_that_is_not_embedded_is_refused_with_the_way_out() {
    let missing: Vec<&str> = ["win64", "aarch64-linux"]
        .into_iter()
        .filter(|p| !embedded().iter().any(|e| e == p))
        .collect();
    let dir = temp_dir("missing");
    let cfg = examples().join("linear2x2.toml");
    // with every platform embedded, --binary supplies one from a file instead
    let (platform, extra): (&str, Vec<String>) = match missing.first() {
        Some(p) => (p, vec![]),
        None => (
            "win64",
            vec!["--binary".into(), "win64=/nonexistent/x.dll".into()],
        ),
    };
    let mut args = vec!["package", cfg.to_str().unwrap(), "--platforms", platform];
    args.extend(extra.iter().map(String::as_str));
    let o = run(Path::new(MODELFREE), &dir, &args);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    if missing.is_empty() {
        assert!(err.contains("/nonexistent/x.dll"), "{err}");
    } else {
        assert!(err.contains(&format!("no {platform} binary")), "{err}");
        assert!(err.contains("--binary"), "{err}");
    }
    assert!(
        std::fs::read_dir(&dir).unwrap().next().is_none(),
        "no FMU written"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--fmi-version 3`: the FMI 3.0 FMU (platform tuples, the licences under documentation/, the
/// same description `model-description --fmi-version 3` prints), and a library of the other
/// standard refused by name, with nothing written.
#[test]
fn fmi_version_3_packages_the_3_0_library_and_refuses_a_2_0_one() {
    let dir = temp_dir("fmi3");
    let cfg = examples().join("linear2x2.toml");
    let cfg = cfg.to_str().unwrap();
    let exe = Path::new(MODELFREE);
    let (fmu3, fmu2) = (dir.join("l3.fmu"), dir.join("l2.fmu"));
    let (p3, p2) = (fmu3.to_str().unwrap(), fmu2.to_str().unwrap());
    let o = run(exe, &dir, &["package", cfg, "--fmi-version", "3", "-o", p3]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let said = text(&o.stdout);
    assert!(
        said.contains("FMI 3.0") && said.contains("instantiationToken"),
        "{said}"
    );
    let names = entries(&fmu3);
    for n in [
        "binaries/x86_64-linux/linear2x2_ipid.so",
        "documentation/licenses/LICENSE-MIT",
        "documentation/index.html",
        "resources/config.toml",
    ] {
        assert!(names.contains(n), "{n} missing: {names:?}");
    }
    assert!(!names.iter().any(|n| n.starts_with("binaries/linux64/")));
    let so = entry(&fmu3, "binaries/x86_64-linux/linear2x2_ipid.so");
    let has = |lib: &[u8], s: &[u8]| lib.windows(s.len()).any(|w| w == s);
    assert!(has(&so, b"fmi3DoStep\0") && !has(&so, b"fmi2DoStep\0"));
    let md = text(&entry(&fmu3, "modelDescription.xml"));
    assert!(md.contains("fmiVersion=\"3.0\""), "{md}");
    let o = run(exe, &dir, &["model-description", cfg, "--fmi-version", "3"]);
    assert_eq!(text(&o.stdout), md);

    let o = run(
        exe,
        &dir,
        &["package", cfg, "-o", p2, "--platforms", "linux64"],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let lib2 = dir.join("lib2.so");
    std::fs::write(&lib2, entry(&fmu2, "binaries/linux64/linear2x2_ipid.so")).unwrap();
    let bad = dir.join("bad.fmu");
    let o = run(
        exe,
        &dir,
        &[
            "package",
            cfg,
            "--fmi-version",
            "3",
            "--binary",
            &format!("linux64={}", lib2.display()),
            "-o",
            bad.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(
        err.contains("lib2.so: not an FMI 3.0 library (it does not export fmi3DoStep)"),
        "{err}"
    );
    assert!(!bad.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
