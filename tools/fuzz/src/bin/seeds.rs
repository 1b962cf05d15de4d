//! Writes the committed seed corpora (tools/fuzz/seeds/<target>/), from real inputs:
//! * config_check, config_instantiate: the shipped examples and variants of them (integral
//!   form, SISO, a refused one);
//! * fmu_state: FMU states serialized by live instances of the paper's controller in each
//!   state of the FMI state machine (run again after the state format changes);
//! * fmi_calls: a few fixed byte strings (every decision comes from the bytes).
//!
//! Usage (from the repository root): cargo run --manifest-path tools/fuzz/Cargo.toml --bin seeds

use std::path::Path;

use modelfree_fuzz::{linear, serialized, state_target};
use reliability::host::call;
use reliability::host::Recorder;

fn write(dir: &Path, name: &str, bytes: &[u8]) {
    std::fs::create_dir_all(dir).expect("seed directory");
    std::fs::write(dir.join(name), bytes).expect("write seed");
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let seeds = root.join("seeds");
    let linear_toml = include_str!("../../../../examples/linear2x2.toml");
    let tanks_toml = include_str!("../../../../examples/three_tanks.toml");
    let integral = linear_toml.replace("f_form = \"derivative\"", "f_form = \"integral\"");
    let siso = "name = \"siso\"\nsample_period = 0.001\nalpha = [[5.0]]\n[[channel]]\norder = 2\nKp = 1.0\nKi = 0.5\n[channel.estimator]\nwindow = 0.05\nkappa = 2.5\nN = 2\nrule = \"analytic\"\ntheta = 0.5\n[[input]]\nu_min = -1.0\nu_max = 1.0\n";
    let refused = linear_toml.replace("sample_period = 0.01", "sample_period = 0.0000001");
    for target in ["config_check", "config_instantiate"] {
        let d = seeds.join(target);
        for (name, text) in [
            ("linear2x2.toml", linear_toml),
            ("three_tanks.toml", tanks_toml),
            ("integral.toml", integral.as_str()),
            ("siso_analytic.toml", siso),
            ("too_many_taps.toml", refused.as_str()),
        ] {
            write(&d, name, text.as_bytes());
        }
    }

    // FMU states of the linear example: instantiated, initialised, stepped, terminated.
    let fx = linear();
    let f = fx.fns;
    let d = seeds.join("fmu_state");
    let rec = Recorder::new();
    let c = fx.instantiate("seeds", &rec, false);
    assert!(!c.is_null());
    write(
        &d,
        "instantiated.bin",
        &serialized(&f, c).expect("serializes"),
    );
    // SAFETY: `c` is live; freed once.
    unsafe {
        call!(f.setup_experiment)(c, 0, 0.0, 0.0, 0, 0.0);
        call!(f.enter_initialization_mode)(c);
        write(
            &d,
            "initialising.bin",
            &serialized(&f, c).expect("serializes"),
        );
        call!(f.exit_initialization_mode)(c);
        call!(f.free_instance)(c);
    }
    let c = state_target(&f, fx, &rec);
    write(&d, "stepped.bin", &serialized(&f, c).expect("serializes"));
    // SAFETY: `c` is live; freed once.
    unsafe {
        for k in 2..50 {
            call!(f.do_step)(c, k as f64 * 0.01, 0.01, 1);
        }
        write(
            &d,
            "stepped_50.bin",
            &serialized(&f, c).expect("serializes"),
        );
        call!(f.terminate)(c);
        write(
            &d,
            "terminated.bin",
            &serialized(&f, c).expect("serializes"),
        );
        call!(f.free_instance)(c);
    }

    // Call sequences: fixed pseudo-random bytes of a few lengths.
    let d = seeds.join("fmi_calls");
    let mut x = 0x2545_f491_4f6c_dd1du64;
    for len in [0usize, 64, 256, 1024] {
        let bytes: Vec<u8> = (0..len)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 24) as u8
            })
            .collect();
        write(&d, &format!("bytes_{len}.bin"), &bytes);
    }
    println!("wrote {}", seeds.display());
}
