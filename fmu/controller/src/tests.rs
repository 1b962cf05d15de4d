//! The sampling logic and the FMU state through the generic layer ([`fmi2_slave::Instance`]
//! over this crate's [`Model`](fmi2_slave::Model)), in process.

use fmi2_slave::{Instance, Logger, Model, Status};
use modelfree_core::controller::ControllerConfig;

use crate::{describe, ControllerFmu, CONFIG_FILE};

const H: f64 = 0.01;

/// An initialised instance of examples/linear2x2.toml (with `edit` applied to its text).
fn instance(edit: impl Fn(String) -> String) -> Instance<ControllerFmu> {
    let text = edit(
        std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../examples/linear2x2.toml"
        ))
        .unwrap(),
    );
    let cfg = ControllerConfig::from_toml(&text).unwrap();
    // One directory per instance: tests run in parallel.
    static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("modelfree-sampling-{}-{n}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(CONFIG_FILE), &text).unwrap();
    let uri = format!("file://{}", dir.display());
    let logger = Logger::new(
        fmi_sys::fmi2::logger::callback_logger_handler,
        std::ptr::null_mut(),
        "t",
        crate::variables::LOG_CATEGORIES,
        false,
    );
    let mut i = Instance::new(
        "t",
        &describe(&cfg).guid,
        Some(fmi2_slave::ResourceLocation::Uri(&uri)),
        logger,
    )
    .unwrap();
    assert_eq!(i.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    i
}

fn vr(i: &Instance<ControllerFmu>, name: &str) -> u32 {
    i.model().variables().vr(name).unwrap()
}

fn set(i: &mut Instance<ControllerFmu>, names: &[&str], v: &[f64]) {
    let vrs: Vec<u32> = names.iter().map(|n| vr(i, n)).collect();
    assert_eq!(i.set_real(&vrs, v), Status::Ok);
}

fn get(i: &mut Instance<ControllerFmu>, names: &[&str]) -> Vec<f64> {
    let vrs: Vec<u32> = names.iter().map(|n| vr(i, n)).collect();
    let mut out = vec![0.0; vrs.len()];
    assert_eq!(i.get_real(&vrs, &mut out), Status::Ok);
    out
}

const OUT: [&str; 4] = ["u[1]", "u[2]", "F[1]", "F[2]"];

/// Time of communication point k, as a master stepping by H reaches it.
fn t(k: usize) -> f64 {
    (0..k).fold(0.0, |t, _| t + H)
}

fn y(k: usize) -> [f64; 2] {
    [0.1 * (3.0 * t(k)).sin(), 0.05 * t(k)]
}

/// Set y, read the outputs, step: the direct-feedthrough order.
fn cycle(i: &mut Instance<ControllerFmu>, k: usize) -> Vec<f64> {
    set(
        i,
        &["y[1]", "y[2]", "setpoint[1]"],
        &[y(k)[0], y(k)[1], 1.0],
    );
    let out = get(i, &OUT);
    assert_eq!(i.do_step(t(k), H, false), Status::Ok);
    out
}

fn samples(i: &Instance<ControllerFmu>) -> u64 {
    i.model().ctrl.samples()
}

#[test]
fn a_read_takes_the_sample_and_setting_again_redoes_it_never_pushing_twice() {
    let (mut a, mut b) = (instance(|t| t), instance(|t| t));
    for k in 0..50 {
        cycle(&mut a, k);
        cycle(&mut b, k);
    }
    // a: a wrong y read, then the right one (redo); b: the right y once.
    set(&mut a, &["y[1]", "y[2]"], &[5.0, -5.0]);
    let wrong = get(&mut a, &OUT);
    assert_eq!(samples(&a), 51);
    let redone = cycle(&mut a, 50);
    assert_eq!(samples(&a), 51, "the redo replaced the sample");
    assert_ne!(wrong, redone);
    assert_eq!(redone, cycle(&mut b, 50));
    // Reading again, or setting an input back to the value the sample used, redoes nothing.
    set(&mut a, &["y[1]", "y[2]"], &[y(51)[0], y(51)[1]]);
    get(&mut a, &OUT);
    assert_eq!(samples(&a), 52);
    set(&mut a, &["y[1]"], &[9.0]);
    set(&mut a, &["y[1]"], &[y(51)[0]]);
    get(&mut a, &OUT);
    assert_eq!(samples(&a), 52);
    for k in 51..80 {
        assert_eq!(cycle(&mut a, k), cycle(&mut b, k), "k={k}");
    }
}

#[test]
fn a_tunable_set_after_the_read_redoes_the_sample_and_set_back_does_not() {
    let (mut a, mut b) = (instance(|t| t), instance(|t| t));
    for k in 0..30 {
        cycle(&mut a, k);
        cycle(&mut b, k);
    }
    set(
        &mut a,
        &["y[1]", "y[2]", "setpoint[1]"],
        &[y(30)[0], y(30)[1], 1.0],
    );
    let before = get(&mut a, &OUT);
    set(&mut a, &["Kp[1]"], &[7.0]);
    let after = get(&mut a, &OUT);
    assert_ne!(before, after, "the sample is redone with the new gain");
    set(&mut b, &["Kp[1]"], &[7.0]);
    assert_eq!(cycle(&mut b, 30), after);
    assert_eq!(a.do_step(t(30), H, false), Status::Ok);
    // Set and set back: no change, no redo.
    cycle(&mut a, 31);
    cycle(&mut b, 31);
    get(&mut a, &OUT);
    let n = samples(&a);
    set(&mut a, &["Ki[2]"], &[1.0]);
    set(&mut a, &["Ki[2]"], &[50.0]);
    get(&mut a, &OUT);
    assert_eq!(samples(&a), n);
}

#[test]
fn the_plain_order_step_then_read_takes_the_same_samples() {
    let (mut a, mut b) = (instance(|t| t), instance(|t| t));
    for k in 0..60 {
        let direct = cycle(&mut a, k);
        set(
            &mut b,
            &["y[1]", "y[2]", "setpoint[1]"],
            &[y(k)[0], y(k)[1], 1.0],
        );
        assert_eq!(b.do_step(t(k), H, false), Status::Ok);
        let _ = direct;
    }
    // After the step, b's read at the new instant is a provisional sample, redone when the
    // inputs of that instant arrive.
    assert_eq!(cycle(&mut a, 60), cycle(&mut b, 60));
}

#[test]
fn an_fmu_state_restores_in_place_and_a_crafted_one_is_refused_leaving_the_instance_as_it_was() {
    let mut a = instance(|t| t);
    for k in 0..40 {
        cycle(&mut a, k);
    }
    set(&mut a, &["y[1]"], &[0.3]);
    let mut blob = Vec::new();
    assert_eq!(
        a.save_state(fmi2_slave::state::Call::GetFMUstate, &mut blob),
        Status::Ok
    );
    let first: Vec<Vec<f64>> = (40..70).map(|k| cycle(&mut a, k)).collect();
    assert_eq!(a.restore_state(&blob), Status::Ok);
    let again: Vec<Vec<f64>> = (40..70).map(|k| cycle(&mut a, k)).collect();
    assert_eq!(first, again);
    // A payload with swapped limits (u_min > u_max), its checksum made right, is refused.
    let (layer, payload) = fmi2_slave::fmustate::decode(
        &blob,
        fmi2_slave::fmustate::fnv1a64(describe_guid(&a).as_bytes()),
    )
    .unwrap();
    let mut d = crate::fmu_state::Decoded::default();
    crate::fmu_state::decode(payload, &mut d).unwrap();
    let mut swapped = d.clone();
    swapped.3.limits[0].u_min = 2.0;
    swapped.3.limits[0].u_max = 1.0;
    let mut wrong_shape = d.clone();
    wrong_shape.1.before = ControllerFmu::other_undo();
    let mut other_format = d.clone();
    other_format.0 += 1;
    let mut before = Vec::new();
    a.save_state(fmi2_slave::state::Call::GetFMUstate, &mut before);
    for bad in [swapped, wrong_shape, other_format] {
        let mut crafted = Vec::new();
        fmi2_slave::fmustate::encode(
            &mut crafted,
            fmi2_slave::fmustate::fnv1a64(describe_guid(&a).as_bytes()),
            &layer,
            |o| o.extend_from_slice(&crate::fmu_state::encode(&bad)),
        );
        assert_eq!(a.restore_state(&crafted), Status::Error);
        let mut now = Vec::new();
        a.save_state(fmi2_slave::state::Call::GetFMUstate, &mut now);
        assert!(now == before, "a refused state changed the instance");
    }
}

fn describe_guid(i: &Instance<ControllerFmu>) -> String {
    describe(&i.model().cfg).guid
}

impl ControllerFmu {
    /// A controller state of another design (one channel).
    fn other_undo() -> modelfree_core::controller::Undo {
        let text = "name = \"siso\"\nsample_period = 0.01\nalpha = [[2.0]]\n[[channel]]\norder = 1\nKp = 1.0\n[channel.estimator]\nwindow = 0.1\n[[input]]\n";
        let c = modelfree_core::controller::Controller::new(
            &ControllerConfig::from_toml(text).unwrap(),
        )
        .unwrap();
        c.new_undo()
    }
}
