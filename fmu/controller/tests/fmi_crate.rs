//! The packaged controller FMU loaded by an independent importer, the `fmi` crate: instantiate,
//! step, get, set, and a state save / serialise / restore round trip that continues
//! bit-identically.

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common};
use fmi::traits::FmiStatus;
use fmi2_slave::FmiVersion;
use modelfree_core::controller::ControllerConfig;
use modelfree_fmu::describe;

fn packaged(dir: &std::path::Path) -> (std::path::PathBuf, ControllerConfig) {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/linear2x2.toml"
    ))
    .unwrap();
    let cfg = ControllerConfig::from_toml(&text).unwrap();
    let so = model_description::cdylib_beside_current_exe("modelfree_fmu")
        .expect("the cdylib is built beside the test");
    let out = dir.join("linear.fmu");
    let bytes = model_description::read_binary(&so).unwrap();
    let binaries = [model_description::Binary {
        platform: model_description::Platform::Linux64,
        bytes: &bytes,
    }];
    modelfree_fmu::package_controller(&out, &cfg, FmiVersion::Fmi2, &text, &binaries).unwrap();
    (out, cfg)
}

#[test]
fn the_fmi_crate_runs_the_controller_and_restores_its_state_bit_identically() {
    let dir = std::env::temp_dir().join(format!("modelfree-fmi-crate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (path, cfg) = packaged(&dir);
    let d = describe(&cfg);
    let vr = |name: &str| d.model.vars.table().vr(name).unwrap();
    let import: Fmi2Import = fmi::import::from_path(&path).unwrap();
    let mut inst = import.instantiate_cs("ctrl", false, false).unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.set_real(&[vr("Kp[1]")], &[2.5]).unwrap();
    inst.exit_initialization_mode().unwrap();
    let (ins, outs) = (
        [vr("y[1]"), vr("y[2]"), vr("setpoint[1]"), vr("setpoint[2]")],
        [vr("u[1]"), vr("u[2]"), vr("F[1]"), vr("F[2]")],
    );
    let run = |inst: &mut fmi::fmi2::instance::InstanceCS, k0: usize, k1: usize| -> Vec<[f64; 4]> {
        let mut rec = Vec::new();
        for k in k0..k1 {
            let t = k as f64 * 0.01;
            inst.set_real(&ins, &[0.01 * (t * 3.0).sin(), 0.02 * t, 1.0, 0.5])
                .unwrap();
            let mut u = [0.0; 4];
            inst.get_real(&outs, &mut u).unwrap();
            rec.push(u);
            inst.do_step(t, 0.01, true).unwrap();
        }
        rec
    };
    let first = run(&mut inst, 0, 100);
    assert!(first.iter().all(|r| r.iter().all(|v| v.is_finite())));
    assert!(first[99][0] != 0.0);
    let mut kp = [0.0];
    inst.get_real(&[vr("Kp[1]")], &mut kp).unwrap();
    assert_eq!(kp[0], 2.5);
    let state = inst.get_fmu_state().unwrap();
    let blob = inst.serialize_fmu_state(&state).unwrap();
    let continued = run(&mut inst, 100, 250);
    assert!(inst.set_fmu_state(&state).ok().is_ok());
    assert_eq!(
        run(&mut inst, 100, 250),
        continued,
        "restored state must continue bit-identically"
    );
    let restored = inst.deserialize_fmu_state(&blob).unwrap();
    assert!(inst.set_fmu_state(&restored).ok().is_ok());
    assert_eq!(
        run(&mut inst, 100, 250),
        continued,
        "deserialised state must continue bit-identically"
    );
    let mut corrupt = blob.clone();
    let mid = corrupt.len() / 2;
    corrupt[mid] ^= 0x55;
    assert!(
        inst.deserialize_fmu_state(&corrupt).is_err(),
        "a corrupt blob is refused"
    );
    std::fs::remove_dir_all(&dir).ok();
}
