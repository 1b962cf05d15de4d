//! Finds the controller FMU's binaries that `modelfree` embeds, and writes
//! `$OUT_DIR/embedded.rs` with one `include_bytes!` per platform, so that an
//! installed `modelfree` packages on its own (README, "Platforms").
//!
//! - linux64: built here, by a nested `cargo build --release -p modelfree-controller`
//!   into its own target directory (`<target>/embedded-fmu`, shared by every
//!   profile, so it is rebuilt only when its sources change). It cannot share
//!   the outer build's directory, whose lock the outer cargo holds. The
//!   wheels' builds (scripts/dist) name that library in `MODELFREE_FMU_LINUX64`
//!   instead, so that every platform's `modelfree` embeds the very same bytes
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
        "MODELFREE_EMBED_ALL",
    ] {
        println!("cargo:rerun-if-env-changed={v}");
    }

    let linux64 = match env::var_os("MODELFREE_FMU_LINUX64") {
        Some(p) => {
            let p = PathBuf::from(p);
            assert!(
                p.is_file(),
                "MODELFREE_FMU_LINUX64={} is not a file",
                p.display()
            );
            println!("cargo:rerun-if-changed={}", p.display());
            p
        }
        None => {
            let (host, target) = (env::var("HOST"), env::var("TARGET"));
            assert!(
                host == target,
                "cross-building modelfree for {target:?}: set MODELFREE_FMU_LINUX64 to the \
                 host-built libmodelfree_fmu.so to embed (scripts/dist does)"
            );
            build_linux64(&root, &out)
        }
    };
    let mut binaries = vec![("linux64".to_string(), linux64)];
    let cross = cross_built(&root);
    let note = match &cross {
        Ok((_, found)) if !found.is_empty() => None,
        Ok((dir, _)) => Some(format!(
            "no cross-built binaries in {} (scripts/build-cross makes them)",
            dir.display()
        )),
        Err(e) => Some(e.clone()),
    };
    if let Ok((_, found)) = cross {
        binaries.extend(found);
    }
    if let Some(note) = note {
        // scripts/dist builds the wheels with the cross-built binaries there: a wheel whose
        // executable carried linux64 only would be a silent step back.
        assert!(
            env::var_os("MODELFREE_EMBED_ALL").is_none(),
            "MODELFREE_EMBED_ALL is set, but {note}"
        );
        println!("cargo:warning=modelfree embeds the linux64 FMU binary only: {note}");
    }

    let mut src = String::from(
        "/// `(folder under binaries/, library bytes)` of each platform embedded by build.rs.\n\
         pub const EMBEDDED: &[(&str, &[u8])] = &[\n",
    );
    for (folder, path) in &binaries {
        writeln!(
            src,
            "    ({folder:?}, include_bytes!({:?})),",
            path.display().to_string()
        )
        .expect("writing to a String");
    }
    src.push_str("];\n");
    fs::write(out.join("embedded.rs"), src).expect("writing embedded.rs");
    let names: Vec<&str> = binaries.iter().map(|b| b.0.as_str()).collect();
    println!(
        "cargo:rustc-env=MODELFREE_LONG_VERSION={} (FMU binaries: {})",
        env::var("CARGO_PKG_VERSION").expect("set by cargo"),
        names.join(", ")
    );
}

/// Builds the linux64 cdylib in release and returns its path.
fn build_linux64(root: &Path, out: &Path) -> PathBuf {
    // The outer target directory is the ancestor of OUT_DIR that cargo
    // marks with CACHEDIR.TAG; fall back to OUT_DIR itself.
    let target = out
        .ancestors()
        .find(|d| d.join("CACHEDIR.TAG").is_file())
        .unwrap_or(out)
        .join("embedded-fmu");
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
        "cargo build --release -p modelfree-controller failed ({status})"
    );
    target.join("release/libmodelfree_fmu.so")
}

/// The cache directory for these sources and the platforms found in it:
/// each complete sub-folder (no leading dot) holding exactly one file.
type Found = (PathBuf, Vec<(String, PathBuf)>);

fn cross_built(root: &Path) -> Result<Found, String> {
    let script = root.join("scripts/fmu-binaries-dir");
    let res = Command::new("bash")
        .arg(&script)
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
