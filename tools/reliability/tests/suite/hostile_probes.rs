//! Hostile-host cases found by the fuzzer, reduced to the shortest call sequence. Each test
//! states the expected behaviour; the ones that fail document a bug reported to the lead
//! (reports/reliability/README.md, "Bugs found").

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use reliability::host::{Fixture, Inst, Recorder, ERROR, OK};

/// Run `reliability probe ARGS` with a time limit; (finished in time, stdout).
fn probe(args: &[&str], limit: Duration) -> (bool, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_reliability"))
        .arg("probe")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn probe");
    let t0 = Instant::now();
    let done = loop {
        if child.try_wait().expect("wait").is_some() {
            break true;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            break false;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut out = String::new();
    if let Some(mut s) = child.stdout.take() {
        let _ = s.read_to_string(&mut out);
    }
    (done, out)
}

/// fmi2SetReal must be atomic: when the model refuses one value of the array, the values
/// before it must not have been applied (the layer promises "refused calls change nothing").
/// Found by the fuzzer: SetReal([Kd[1], rate_max[2]], [-1.78, -7668.9]) returned fmi2Error
/// ("limits of input 2: need ... rate_max > 0") and left Kd[1] = -1.78.
#[test]
fn refused_set_real_changes_nothing() {
    let _serial = crate::serial();
    let fx = Fixture::example("linear2x2");
    let rec = Recorder::new();
    let inst = Inst::ready(&fx, "atomic", &rec, 0.0).expect("instance");
    let kd = fx.vr("Kd[1]");
    let rate = fx.vr("rate_max[2]");
    let mut before = [0.0];
    assert_eq!(inst.get_real(&[kd], &mut before), OK);
    let s = inst.set_real(&[kd, rate], &[before[0] + 1.5, -7668.9]);
    assert_eq!(s, ERROR, "a negative rate_max must be refused");
    assert!(
        rec.all()
            .iter()
            .any(|r| r.status == ERROR && r.message.contains("fmi2SetReal")),
        "refusal logged"
    );
    let mut after = [0.0];
    assert_eq!(inst.get_real(&[kd], &mut after), OK);
    assert_eq!(
        after[0].to_bits(),
        before[0].to_bits(),
        "the refused fmi2SetReal applied Kd[1] = {} (was {})",
        after[0],
        before[0]
    );
}

/// A communication step of 1e300 s (no stop time) must return — with an error, or after
/// sampling at most what a host can wait for — instead of looping forever (the sampling loop
/// in fmu/controller/src/lib.rs `do_step` steps `k += 1.0`, which stops changing at 2^53).
#[test]
fn huge_step_returns() {
    let _serial = crate::serial();
    let (done, out) = probe(&["huge-step", "1e300"], Duration::from_secs(10));
    assert!(
        done,
        "fmi2DoStep(t = 0, h = 1e300) did not return within 10 s (it never does)"
    );
    assert!(out.contains("status fmi2DoStep"), "{out}");
    if !out.contains("status fmi2DoStep 0") {
        assert!(
            out.contains("log 3") || out.contains("log 2"),
            "refusal logged: {out}"
        );
    }
}

/// An FMU state whose checksum is right but whose content is inconsistent (u_min > u_max,
/// as a host that knows the documented blob format can make) must be refused by
/// fmi2DeSerializeFMUstate or fmi2SetFMUstate with fmi2Error — not accepted and then panic
/// in the next fmi2DoStep (fmi2Fatal, instance unusable, its FMU states unfreeable).
#[test]
fn crafted_state_with_inconsistent_limits_is_refused() {
    let _serial = crate::serial();
    let (done, out) = probe(&["crafted-limits"], Duration::from_secs(20));
    assert!(done, "probe did not finish: {out}");
    assert!(
        out.contains("swapped 1") || out.contains("swapped 2"),
        "probe found the limit words: {out}"
    );
    assert!(
        !out.contains("status fmi2DoStep 4"),
        "crafted state accepted, then fmi2DoStep panicked into fmi2Fatal:\n{out}"
    );
}

/// Reading every tunable parameter and writing the values back (what a host saving and
/// restoring a parameter set does) must succeed. Found while fuzzing: unlimited inputs read
/// u_min = -inf, u_max = +inf, rate_max = +inf (modelDescription.xml says start =
/// ±1.7976931348623157e308), and fmi2SetReal refuses those values as not finite.
#[test]
fn tunable_parameters_round_trip() {
    let _serial = crate::serial();
    use fmi2_slave::model_description::{Causality, ScalarType, Variability};
    let fx = Fixture::example("linear2x2");
    let rec = Recorder::new();
    let inst = Inst::ready(&fx, "round-trip", &rec, 0.0).expect("instance");
    let vrs: Vec<u32> = fx
        .table
        .iter()
        .filter(|v| {
            v.scalar_type == ScalarType::Real
                && v.causality == Causality::Parameter
                && v.variability == Variability::Tunable
        })
        .map(|v| v.value_reference)
        .collect();
    let mut vals = vec![0.0; vrs.len()];
    assert_eq!(inst.get_real(&vrs, &mut vals), OK);
    let s = inst.set_real(&vrs, &vals);
    let errors: Vec<String> = rec
        .all()
        .into_iter()
        .filter(|r| r.status != OK)
        .map(|r| r.message)
        .collect();
    assert_eq!(
        s, OK,
        "writing back the values just read was refused: {errors:?}"
    );
}
