//! Finds the controller FMU's binaries that `modelfree` embeds, and writes
//! `$OUT_DIR/embedded.rs` with one `include_bytes!` per platform and FMI version
//! (`EMBEDDED` for 2.0, `EMBEDDED_FMI3` for 3.0: a library speaks one standard, the 3.0
//! one is the controller crate built with `--features fmi3`), so that an installed
//! `modelfree` packages on its own (README, "Platforms").
//!
//! - linux64: built here, by a nested `cargo build --release -p modelfree-controller`
//!   into its own target directory (`<target>/embedded-fmu`, and `embedded-fmu3` for 3.0,
//!   shared by every profile, so it is rebuilt only when its sources change). It cannot share
//!   the outer build's directory, whose lock the outer cargo holds. The
//!   wheels' builds (scripts/dist) name those libraries in `MODELFREE_FMU_LINUX64` and
//!   `MODELFREE_FMU3_LINUX64` instead, so that every platform's `modelfree` embeds the very same bytes
//!   (a cross build would otherwise build it with the cross toolchain's rustc).
//! - the other platforms: the cross-built libraries that `scripts/build-cross`
//!   left in the cache directory for these very sources
//!   (`scripts/fmu-binaries-dir`). They are never built here: a cross build
//!   takes minutes. Without them `modelfree` carries linux64 only, and this
//!   script says so in one warning line.

use std::env;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

fn main() {
    let manifest = PathBuf::from(env::var_os("CARGO_MANIFEST_DIR").expect("set by cargo"));
    let root = manifest
        .parent()
        .expect("cli/ is inside the workspace")
        .to_path_buf();
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("set by cargo"));
    for p in [
        "core",
        "modelDescription",
        "fmu",
        "Cargo.toml",
        "Cargo.lock",
    ] {
        println!("cargo:rerun-if-changed={}", root.join(p).display());
    }
    println!(
        "cargo:rerun-if-changed={}",
        root.join("scripts/fmu-binaries-dir").display()
    );
    for v in [
        "MODELFREE_CACHE",
        "XDG_CACHE_HOME",
        "HOME",
        "MODELFREE_FMU_LINUX64",
        "MODELFREE_FMU3_LINUX64",
        "MODELFREE_EMBED_ALL",
    ] {
        println!("cargo:rerun-if-env-changed={v}");
    }

    let mut src = String::new();
    let mut summary = Vec::new();
    for v in &VERSIONS {
        let binaries = embedded(&root, &out, v);
        writeln!(
            src,
            "/// `(folder under binaries/ in a 2.0 FMU, library bytes)` of each platform's FMI {} \
             library embedded by build.rs.\npub const {}: &[(&str, &[u8])] = &[",
            v.number, v.constant
        )
        .expect("writing to a String");
        for (folder, path) in &binaries {
            writeln!(
                src,
                "    ({folder:?}, include_bytes!({:?})),",
                path.display().to_string()
            )
            .expect("writing to a String");
        }
        src.push_str("];\n");
        let names: Vec<&str> = binaries.iter().map(|b| b.0.as_str()).collect();
        summary.push(format!("FMI {} {}", v.number, names.join(", ")));
    }
    fs::write(out.join("embedded.rs"), src).expect("writing embedded.rs");
    println!(
        "cargo:rustc-env=MODELFREE_LONG_VERSION={} (FMU binaries: {})",
        env::var("CARGO_PKG_VERSION").expect("set by cargo"),
        summary.join("; ")
    );
}

/// One standard's libraries: where they come from and what the generated constant is called.
struct Version {
    /// "2.0" or "3.0".
    number: &'static str,
    /// The constant of embedded.rs.
    constant: &'static str,
    /// The variable naming a prebuilt linux64 library.
    env_linux64: &'static str,
    /// scripts/fmu-binaries-dir's product of the cross-built libraries.
    product: &'static str,
    /// The nested build's target directory (under the outer one) and features.
    target_dir: &'static str,
    features: &'static [&'static str],
}

const VERSIONS: [Version; 2] = [
    Version {
        number: "2.0",
        constant: "EMBEDDED",
        env_linux64: "MODELFREE_FMU_LINUX64",
        product: "controller",
        target_dir: "embedded-fmu",
        features: &[],
    },
    Version {
        number: "3.0",
        constant: "EMBEDDED_FMI3",
        env_linux64: "MODELFREE_FMU3_LINUX64",
        product: "controller-fmi3",
        target_dir: "embedded-fmu3",
        features: &["--features", "fmi3"],
    },
];

/// The libraries of `v` to embed: linux64 (named by its variable, else built here, except in a
/// build that names the 2.0 one but not this, which embeds none: `scripts/build-fmus --demo`),
/// then the cross-built ones found in the cache.
fn embedded(root: &Path, out: &Path, v: &Version) -> Vec<(String, PathBuf)> {
    let mut binaries = Vec::new();
    let mut notes = Vec::new();
    match env::var_os(v.env_linux64) {
        Some(p) => {
            let p = PathBuf::from(p);
            assert!(
                p.is_file(),
                "{}={} is not a file",
                v.env_linux64,
                p.display()
            );
            println!("cargo:rerun-if-changed={}", p.display());
            binaries.push(("linux64".to_string(), p));
        }
        None if env::var_os("MODELFREE_FMU_LINUX64").is_some() => notes.push(format!(
            "MODELFREE_FMU_LINUX64 is set but {} is not: no linux64 FMI {} library",
            v.env_linux64, v.number
        )),
        None => {
            let (host, target) = (env::var("HOST"), env::var("TARGET"));
            assert!(
                host == target,
                "cross-building modelfree for {target:?}: set {} to the host-built \
                 libmodelfree_fmu.so to embed (scripts/dist does)",
                v.env_linux64
            );
            binaries.push(("linux64".to_string(), build_linux64(root, out, v)));
        }
    }
    match cross_built(root, v.product) {
        Ok((_, found)) if !found.is_empty() => binaries.extend(found),
        Ok((dir, _)) => notes.push(format!(
            "no cross-built FMI {} binaries in {} (scripts/build-cross makes them)",
            v.number,
            dir.display()
        )),
        Err(e) => notes.push(e),
    }
    for note in notes {
        // scripts/dist builds the wheels with the cross-built binaries there: a wheel whose
        // executable carried linux64 only would be a silent step back.
        assert!(
            env::var_os("MODELFREE_EMBED_ALL").is_none(),
            "MODELFREE_EMBED_ALL is set, but {note}"
        );
        println!("cargo:warning=modelfree embeds fewer FMU binaries: {note}");
    }
    binaries
}

/// Builds the linux64 cdylib of `v` in release and returns its path.
fn build_linux64(root: &Path, out: &Path, v: &Version) -> PathBuf {
    // The outer target directory is the ancestor of OUT_DIR that cargo
    // marks with CACHEDIR.TAG; fall back to OUT_DIR itself.
    let target = out
        .ancestors()
        .find(|d| d.join("CACHEDIR.TAG").is_file())
        .unwrap_or(out)
        .join(v.target_dir);
    let cargo = env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let status = Command::new(cargo)
        .current_dir(root)
        .args([
            "build",
            "--release",
            "-q",
            "-p",
            "modelfree-controller",
            "--lib",
        ])
        .args(v.features)
        .arg("--target-dir")
        .arg(&target)
        // What the outer cargo set for this build script is not for the
        // nested build: clippy's wrapper, this target's flags.
        .env_remove("RUSTC_WORKSPACE_WRAPPER")
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .env_remove("CARGO_TARGET_DIR")
        .env_remove("CARGO_BUILD_TARGET")
        .status()
        .expect("running cargo for the embedded linux64 FMU binary");
    assert!(
        status.success(),
        "cargo build --release -p modelfree-controller {:?} failed ({status})",
        v.features
    );
    target.join("release/libmodelfree_fmu.so")
}

/// The cache directory for these sources and the platforms found in it:
/// each complete sub-folder (no leading dot) holding exactly one file.
type Found = (PathBuf, Vec<(String, PathBuf)>);

fn cross_built(root: &Path, product: &str) -> Result<Found, String> {
    let script = root.join("scripts/fmu-binaries-dir");
    let res = Command::new("bash")
        .arg(&script)
        .arg(product)
        .output()
        .map_err(|e| format!("cannot run {}: {e}", script.display()))?;
    if !res.status.success() {
        return Err(format!(
            "{} failed: {}",
            script.display(),
            String::from_utf8_lossy(&res.stderr).trim()
        ));
    }
    let dir = PathBuf::from(String::from_utf8_lossy(&res.stdout).trim());
    // Rerun when scripts/build-cross adds a platform: watch the parent of
    // every key's directory (created here if need be, so it can be watched).
    if let Some(parent) = dir.parent() {
        let _ = fs::create_dir_all(parent);
        println!("cargo:rerun-if-changed={}", parent.display());
    }
    let mut found = Vec::new();
    let Ok(entries) = fs::read_dir(&dir) else {
        return Ok((dir, found));
    };
    for e in entries.flatten() {
        let folder = e.file_name().to_string_lossy().into_owned();
        if folder.starts_with('.') || folder == "linux64" || !e.path().is_dir() {
            continue;
        }
        let files: Vec<PathBuf> = fs::read_dir(e.path())
            .map(|it| it.flatten().map(|f| f.path()).collect())
            .unwrap_or_default();
        if let [one] = files.as_slice() {
            found.push((folder, one.clone()));
        }
    }
    found.sort();
    Ok((dir, found))
}
