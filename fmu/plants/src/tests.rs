//! Tests of the model logic without the FFI (the FFI is exercised by the pytest suite).

use super::*;
use fmi2_slave::Model;

fn instance(kind: PlantKind) -> PlantFmu {
    let c = PlantConfig::new(kind);
    let guid = guid_of(&c).unwrap();
    PlantFmu::from_config(c, &guid).unwrap()
}

#[test]
fn guid_checked_and_deterministic() {
    let c = PlantConfig::new(PlantKind::ThreeTanks);
    assert_eq!(guid_of(&c).unwrap(), guid_of(&c).unwrap());
    assert_ne!(
        guid_of(&c).unwrap(),
        guid_of(&PlantConfig::new(PlantKind::Linear2x2)).unwrap()
    );
    let mut c2 = c.clone();
    c2.noise.std = 0.01;
    assert_ne!(
        guid_of(&c).unwrap(),
        guid_of(&c2).unwrap(),
        "start values are in the GUID"
    );
    assert!(PlantFmu::from_config(c, "not-the-guid").is_err());
}

#[test]
fn variable_tables() {
    let lin = instance(PlantKind::Linear2x2);
    let t = lin.variables();
    assert!(t.by_name("y[3]").is_none());
    assert_eq!(t.vr("x0[11]"), Some(VR_PARAM + 10));
    let tanks = instance(PlantKind::ThreeTanks);
    let t = tanks.variables();
    for name in [
        "u[1]",
        "u[2]",
        "y[1]",
        "y[2]",
        "y[3]",
        "y_true[3]",
        "u_applied[2]",
    ] {
        assert!(t.by_name(name).is_some(), "{name}");
    }
    for spec in TANK_PARAMS {
        assert!(t.by_name(spec.name).is_some(), "{}", spec.name);
    }
    assert_eq!(t.vr("mu2"), Some(VR_PARAM + 4));
}

#[test]
fn parameters_set_get_and_validated() {
    let mut m = instance(PlantKind::ThreeTanks);
    let vr = m.variables().vr("mu2").unwrap();
    assert_eq!(m.get_real(vr), 0.675);
    m.set_real(vr, 0.3).unwrap();
    assert_eq!(m.get_real(vr), 0.3);
    assert_eq!(m.config().three_tanks_params().mu2, 0.3);
    let x0 = m.variables().vr("x0[2]").unwrap();
    m.set_real(x0, 0.2).unwrap();
    let y2 = m.variables().vr("y[2]").unwrap();
    assert_eq!(m.get_real(y2), 0.2, "outputs follow the initial levels");
    // Height below an initial level: refused at exit of initialisation.
    let h = m.variables().vr("height").unwrap();
    m.set_real(h, 0.1).unwrap();
    assert!(m.exit_initialization().is_err());
    assert!(m.get_real(y2).is_nan());
    m.set_real(h, 0.62).unwrap();
    assert!(m.exit_initialization().is_ok());
    // Seed round trip through the Integer parameter, including negative values.
    m.set_integer(VR_NOISE_SEED, -5).unwrap();
    assert_eq!(m.get_integer(VR_NOISE_SEED).unwrap(), -5);
    assert_eq!(m.config().noise.seed, (-5i64) as u64);
    assert!(m.set_real(VR_Y, 1.0).is_err(), "outputs are not settable");
}

#[test]
fn step_matches_library_plant() {
    let mut m = instance(PlantKind::ThreeTanks);
    let mut p = PlantConfig::new(PlantKind::ThreeTanks).build().unwrap();
    m.exit_initialization().unwrap();
    for k in 0..50 {
        let u = [1e-4 * (k % 3) as f64 / 2.0, 2e-4];
        m.set_real(VR_U, u[0]).unwrap();
        m.set_real(VR_U + 1, u[1]).unwrap();
        m.do_step(k as f64 * 0.1, 0.1).unwrap();
        p.step(&u, 0.1);
        for i in 0..3 {
            assert_eq!(m.get_real(VR_Y + i), p.outputs()[i as usize]);
        }
        assert_eq!(m.get_real(VR_U_APPLIED + 1), 1e-4, "clamped to q_max");
    }
}

#[test]
fn save_restore_bit_identical() {
    for kind in [PlantKind::Linear2x2, PlantKind::ThreeTanks] {
        let mut m = instance(kind);
        m.set_real(VR_NOISE_STD, 0.01).unwrap();
        m.exit_initialization().unwrap();
        let u = [3e-5, 1e-5];
        let run = |m: &mut PlantFmu, n: usize| -> Vec<f64> {
            let mut out = Vec::new();
            for _ in 0..n {
                m.set_real(VR_U, u[0]).unwrap();
                m.set_real(VR_U + 1, u[1]).unwrap();
                m.do_step(0.0, 0.05).unwrap();
                out.extend((0..2).map(|i| m.get_real(VR_Y + i)));
            }
            out
        };
        run(&mut m, 10);
        let mut saved = Vec::new();
        m.save_state(&mut saved);
        let reference = run(&mut m, 20);
        m.restore_state(&saved).unwrap();
        assert_eq!(run(&mut m, 20), reference);
        // Into a fresh instance too.
        let mut fresh = instance(kind);
        fresh.restore_state(&saved).unwrap();
        assert_eq!(fresh.get_real(VR_NOISE_STD), 0.01);
        assert_eq!(run(&mut fresh, 20), reference);
        // Corrupt payloads are refused and change nothing.
        let before = fresh.get_real(VR_Y);
        assert!(fresh.restore_state(&saved[..saved.len() - 3]).is_err());
        assert_eq!(fresh.get_real(VR_Y), before);
    }
}

#[test]
fn packaging_refuses_bad_configs() {
    let mut c = PlantConfig::new(PlantKind::Linear2x2);
    c.noise.seed = u64::MAX / 2;
    assert!(description::description(&c).is_err(), "seed beyond i32");
    let so = std::path::Path::new("/nonexistent.so");
    let mut bad = PlantConfig::new(PlantKind::ThreeTanks);
    bad.noise.std = -1.0;
    let out = std::env::temp_dir().join("modelfree_plant_fmu_bad.fmu");
    assert!(package::package(&bad, so, &out).is_err());
    assert!(!out.exists());
}
