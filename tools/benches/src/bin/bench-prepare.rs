//! Package the benchmark FMUs into `MODELFREE_BENCH_FMUS` (default target/bench-fmus/):
//! `controller_taps{10,100,1000}.fmu` from temporary configurations (the paper's
//! examples/linear2x2.toml with both windows at taps × Ts) with `target/release/modelfree
//! package`, and copies of target/fmus/{passthrough,linear2x2,controller_linear2x2}.fmu
//! (built by scripts/build-fmus and the pass-through packager), and the C pass-through FMU
//! (tools/benches/c, unpacked in `passthrough_c/`).
//!
//! Usage: bench-prepare   (run from anywhere; needs target/release/modelfree)

use modelfree_bench::setup::{config_text, config_with_taps, TAPS};
use modelfree_bench::{fmu_dir, workspace_root};
use modelfree_core::controller::Controller;

fn main() {
    let root = workspace_root();
    let out = fmu_dir();
    let cfg_dir = out.join("configs");
    std::fs::create_dir_all(&cfg_dir).expect("create the FMU directory");
    let cli = root.join("target/release/modelfree");
    assert!(
        cli.is_file(),
        "{} missing: cargo build --release -p modelfree-cli -p modelfree-controller",
        cli.display()
    );
    for taps in TAPS {
        let cfg = config_with_taps(taps);
        let ctrl = Controller::new(&cfg).expect("valid configuration");
        let engines: Vec<String> = (0..ctrl.m())
            .map(|j| {
                let e = ctrl.estimator(j);
                format!(
                    "channel {} {} taps {}",
                    j + 1,
                    e.len(),
                    if e.uses_sliding_moments() {
                        "sliding moments"
                    } else {
                        "direct FIR"
                    }
                )
            })
            .collect();
        let path = cfg_dir.join(format!("linear2x2_taps{taps}.toml"));
        std::fs::write(&path, config_text(&cfg)).expect("write the configuration");
        let fmu = out.join(format!("controller_taps{taps}.fmu"));
        let st = std::process::Command::new(&cli)
            .arg("package")
            .arg(&path)
            .arg("-o")
            .arg(&fmu)
            .stderr(std::process::Stdio::null())
            .status()
            .expect("run modelfree package");
        assert!(st.success(), "modelfree package {} failed", path.display());
        println!("{}: {}", fmu.display(), engines.join(", "));
    }
    for name in [
        "passthrough.fmu",
        "linear2x2.fmu",
        "controller_linear2x2.fmu",
    ] {
        let src = root.join("target/fmus").join(name);
        std::fs::copy(&src, out.join(name)).unwrap_or_else(|e| {
            panic!(
                "{}: {e} (run scripts/build-fmus and the pass-through packager first)",
                src.display()
            )
        });
        println!("{}", out.join(name).display());
    }
    let c = modelfree_bench::cfmu::build_c_passthrough(&out).expect("the C pass-through FMU");
    println!("{}", c.display());
}
