//! The C pass-through FMU the benchmark uses as the floor of a C implementation does what it
//! says (u = gain * y) and refuses what a careful FMU refuses, through the same host.

use fmi_host::Fmu;
use modelfree_bench::cfmu::build_c_passthrough;

#[test]
fn c_passthrough_passes_through_and_refuses() {
    let dir = std::env::temp_dir().join(format!("modelfree-cfmu-{}", std::process::id()));
    let fmu = Fmu::load_dir(&build_c_passthrough(&dir).expect("build")).expect("load");
    let mut inst = fmu.instance("t", &[("gain", 2.5)]).expect("instantiate");
    let (y, u, gain) = (fmu.vr("y"), fmu.vr("u"), fmu.vr("gain"));
    let mut out = [0.0; 2];
    for k in 0..5 {
        let x = 0.1 * k as f64 - 0.2;
        assert_eq!(inst.set_real(&[y], &[x]), 0);
        assert_eq!(inst.do_step(0.01 * k as f64, 0.01), 0);
        assert_eq!(inst.get_real(&[u, gain], &mut out), 0);
        assert_eq!(out, [2.5 * x, 2.5]);
    }
    // An output is not settable, a NaN is refused, a step from the wrong time is refused; none
    // of them changes anything.
    assert_ne!(inst.set_real(&[u], &[1.0]), 0);
    assert_ne!(inst.set_real(&[y, gain], &[1.0, f64::NAN]), 0);
    assert_ne!(inst.do_step(7.0, 0.01), 0);
    assert_eq!(inst.get_real(&[y, gain], &mut out), 0);
    assert_eq!(out, [0.2, 2.5]);
    drop(inst);
    drop(fmu);
    let _ = std::fs::remove_dir_all(&dir);
}
