//! Tests of the model logic without the FFI (the FFI is exercised by the pytest suite).

use super::*;
use fmi2_slave::Model;

/// The value reference of `v` in `m`'s table.
fn vr(m: &PlantFmu, v: PlantVar) -> u32 {
    m.vr(v).expect("declared")
}

fn instance(kind: PlantKind) -> PlantFmu {
    let c = PlantConfig::new(kind);
    let guid = guid_of(&c).unwrap();
    PlantFmu::from_config(c, &guid, FmiVersion::Fmi2).unwrap()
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
    assert!(PlantFmu::from_config(c, "not-the-guid", FmiVersion::Fmi2).is_err());
}

#[test]
fn variable_tables() {
    let lin = instance(PlantKind::Linear2x2);
    let t = lin.variables();
    assert!(t.by_name("y[3]").is_none());
    assert_eq!(t.vr("x0[11]"), lin.vr(PlantVar::Param(10)));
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
    assert_eq!(t.vr("mu2"), tanks.vr(PlantVar::Param(4)));
}

#[test]
fn parameters_set_get_and_validated() {
    let mut m = instance(PlantKind::ThreeTanks);
    let mu2 = m.variables().vr("mu2").unwrap();
    assert_eq!(m.get_real(mu2), 0.675);
    m.set_real(mu2, 0.3).unwrap();
    assert_eq!(m.get_real(mu2), 0.3);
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
    let seed = vr(&m, PlantVar::NoiseSeed);
    m.set_integer(seed, -5).unwrap();
    assert_eq!(m.get_integer(seed).unwrap(), -5);
    assert_eq!(m.config().noise.seed, (-5i64) as u64);
    assert!(
        m.set_real(vr(&m, PlantVar::Y(0)), 1.0).is_err(),
        "outputs are not settable"
    );
}

#[test]
fn step_matches_library_plant() {
    let mut m = instance(PlantKind::ThreeTanks);
    let mut p = PlantConfig::new(PlantKind::ThreeTanks).build().unwrap();
    m.exit_initialization().unwrap();
    let u_vr = vr(&m, PlantVar::U(0));
    let applied = vr(&m, PlantVar::UApplied(1));
    for k in 0..50 {
        let u = [1e-4 * (k % 3) as f64 / 2.0, 2e-4];
        m.set_real(u_vr, u[0]).unwrap();
        m.set_real(vr(&m, PlantVar::U(1)), u[1]).unwrap();
        m.do_step(k as f64 * 0.1, 0.1).unwrap();
        p.step(&u, 0.1);
        for i in 0..3 {
            assert_eq!(m.get_real(vr(&m, PlantVar::Y(i))), p.outputs()[i]);
        }
        assert_eq!(m.get_real(applied), 1e-4, "clamped to q_max");
    }
}

#[test]
fn save_restore_bit_identical() {
    for kind in [PlantKind::Linear2x2, PlantKind::ThreeTanks] {
        let mut m = instance(kind);
        let (std_vr, u_vr) = (vr(&m, PlantVar::NoiseStd), vr(&m, PlantVar::U(0)));
        let y_vr = vr(&m, PlantVar::Y(0));
        m.set_real(std_vr, 0.01).unwrap();
        m.exit_initialization().unwrap();
        let u = [3e-5, 1e-5];
        let run = |m: &mut PlantFmu, n: usize| -> Vec<f64> {
            let mut out = Vec::new();
            for _ in 0..n {
                m.set_real(u_vr, u[0]).unwrap();
                m.set_real(vr(m, PlantVar::U(1)), u[1]).unwrap();
                m.do_step(0.0, 0.05).unwrap();
                out.extend((0..2).map(|i| m.get_real(vr(m, PlantVar::Y(i)))));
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
        assert_eq!(fresh.get_real(std_vr), 0.01);
        assert_eq!(run(&mut fresh, 20), reference);
        // Corrupt payloads are refused and change nothing.
        let before = fresh.get_real(y_vr);
        assert!(fresh.restore_state(&saved[..saved.len() - 3]).is_err());
        assert_eq!(fresh.get_real(y_vr), before);
    }
}

#[test]
fn a_negative_seed_saves_and_restores() {
    // -17 sign-extends to 2^64 - 17, past TOML's i64: saving the state once panicked.
    let mut m = instance(PlantKind::ThreeTanks);
    let seed = vr(&m, PlantVar::NoiseSeed);
    m.set_integer(seed, -17).unwrap();
    m.set_real(vr(&m, PlantVar::NoiseStd), 0.01).unwrap();
    m.exit_initialization().unwrap();
    m.do_step(0.0, 0.1).unwrap();
    let mut saved = Vec::new();
    m.save_state(&mut saved);
    let mut fresh = instance(PlantKind::ThreeTanks);
    fresh.restore_state(&saved).unwrap();
    assert_eq!(fresh.get_integer(seed).unwrap(), -17);
    let y = vr(&m, PlantVar::Y(0));
    m.do_step(0.1, 0.1).unwrap();
    fresh.do_step(0.1, 0.1).unwrap();
    assert_eq!(fresh.get_real(y), m.get_real(y));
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
    assert!(package::package(
        &bad,
        FmiVersion::Fmi2,
        &[(model_description::Platform::Linux64, so.to_path_buf())],
        &out
    )
    .is_err());
    assert!(!out.exists());
}

fn lti_instance() -> PlantFmu {
    let c = PlantConfig::from_toml_str(
        "plant = \"lti\"\n[lti]\nname = \"TwoByOne\"\na = [[-1.0, 0.0], [0.0, -2.0]]\n\
         b = [[1.0], [1.0]]\nc = [[1.0, 0.0], [0.0, 1.0]]\ndead_time = 0.02\n",
    )
    .unwrap();
    let guid = guid_of(&c).unwrap();
    PlantFmu::from_config(c, &guid, FmiVersion::Fmi2).unwrap()
}

#[test]
fn a_linear_plant_of_any_size_declares_its_sizes_loads_and_dead_time() {
    let m = lti_instance();
    let t = m.variables();
    for name in [
        "u[1]",
        "load[1]",
        "y[1]",
        "y[2]",
        "y_true[2]",
        "u_applied[1]",
        "x0[2]",
        "dead_time",
        "noise_std",
        "noise_seed",
    ] {
        assert!(t.by_name(name).is_some(), "{name}");
    }
    for absent in ["u[2]", "load[2]", "y[3]", "x0[3]"] {
        assert!(t.by_name(absent).is_none(), "{absent}");
    }
    assert_eq!(
        description::model_identifier(m.config()).unwrap(),
        "TwoByOne"
    );
}

#[test]
fn a_load_adds_to_u_before_the_dead_time() {
    let mut m = lti_instance();
    let (u, load, y) = (
        vr(&m, PlantVar::U(0)),
        vr(&m, PlantVar::Load(0)),
        vr(&m, PlantVar::YTrue(0)),
    );
    m.exit_initialization().unwrap();
    // The first input taken (0) is what was held before the start.
    m.do_step(0.0, 0.01).unwrap_or_else(|_| panic!("step 0"));
    m.set_real(u, 0.5).unwrap();
    m.set_real(load, 0.5).unwrap();
    // Two steps of dead time: y_true moves in the third step after u + load changed.
    for k in 1..4 {
        assert_eq!(m.get_real(y), 0.0, "step {k}");
        m.do_step(k as f64 * 0.01, 0.01)
            .unwrap_or_else(|_| panic!("step {k}"));
    }
    let exact = 1.0 - (-0.01f64).exp();
    assert!((m.get_real(y) - exact).abs() < 1e-15, "{}", m.get_real(y));
    // A step of another length, while inputs wait: refused, with the reason.
    match m.do_step(0.04, 0.02) {
        Err(ModelError::Error(e)) => assert!(e.contains("one communication step size"), "{e}"),
        _ => panic!("a changed step was taken"),
    }
}

#[test]
fn a_linear_plant_of_any_size_saves_and_restores_its_queue() {
    let mut m = lti_instance();
    let (u, y) = (vr(&m, PlantVar::U(0)), vr(&m, PlantVar::Y(1)));
    m.exit_initialization().unwrap();
    for k in 0..4 {
        m.set_real(u, k as f64).unwrap();
        m.do_step(k as f64 * 0.01, 0.01)
            .unwrap_or_else(|_| panic!("step {k}"));
    }
    let mut state = Vec::new();
    m.save_state(&mut state);
    let run = |m: &mut PlantFmu| -> Vec<f64> {
        (4..9)
            .map(|k| {
                m.do_step(k as f64 * 0.01, 0.01)
                    .unwrap_or_else(|_| panic!("step {k}"));
                m.get_real(y)
            })
            .collect()
    };
    let reference = run(&mut m);
    let mut fresh = lti_instance();
    fresh.restore_state(&state).unwrap();
    assert_eq!(run(&mut fresh), reference);
}
