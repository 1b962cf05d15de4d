//! Single hostile call sequences that can hang or kill the process, run by
//! tests/suite/hostile_probes.rs in a child process with a time limit.
//!
//! `reliability probe huge-step H`: a ready linear2x2 instance (no stop time), fmi2DoStep(0, H).
//! `reliability probe crafted-limits`: an FMU state whose limits were swapped (u_min > u_max) with the
//! checksum recomputed, then fmi2SetFMUstate and fmi2DoStep.
//! Prints `status <call> <n>` lines and the log; exit 0 when every call returned.

use fmi_host::call;
use modelfree_fmu::variables::{
    Binding::{UMax, UMin, Y},
    Named,
};
use reliability::host::{Fixture, Inst, Recorder};

/// The hostile sequences.
#[derive(clap::Subcommand)]
pub enum Case {
    /// A ready linear2x2 instance (no stop time), then fmi2DoStep(0, H).
    HugeStep {
        /// The communication step (s).
        #[arg(default_value_t = 1e300, allow_negative_numbers = true)]
        h: f64,
    },
    /// An FMU state whose limits were swapped (u_min > u_max) with its checksum recomputed,
    /// then fmi2SetFMUstate and fmi2DoStep.
    CraftedLimits,
}

pub fn main(case: Case) {
    let fx = Fixture::example("linear2x2");
    let rec = Recorder::new();
    let inst = Inst::ready(&fx, "probe", &rec, 0.0).expect("instance");
    match case {
        Case::HugeStep { h } => {
            let s = inst.do_step(0.0, h);
            println!("status fmi2DoStep {s}");
        }
        Case::CraftedLimits => crafted_limits(&fx, &inst),
    }
    for r in rec.all() {
        println!("log {} [{}] {}", r.status, r.category, r.message);
    }
}

fn crafted_limits(fx: &Fixture, inst: &Inst<'_>) {
    let (lo, hi) = (-123.25f64, 456.75f64);
    let vrs = [fx.vr(&UMin(0).name()), fx.vr(&UMax(0).name())];
    println!("status fmi2SetReal {}", inst.set_real(&vrs, &[lo, hi]));
    let f = &fx.fns;
    let mut st = std::ptr::null_mut();
    let mut size = 0usize;
    // SAFETY: live instance; buffers of the stated sizes; states freed at the end.
    unsafe {
        call!(f.get_fmu_state)(inst.c, &mut st);
        call!(f.serialized_fmu_state_size)(inst.c, st, &mut size);
        let mut blob = vec![0u8; size];
        call!(f.serialize_fmu_state)(inst.c, st, blob.as_mut_ptr() as *mut _, size);
        // Swap every (lo, hi) pair of adjacent f64s, at any byte offset of the payload (its
        // encoding packs integers, so fields are not word-aligned): u_min > u_max.
        let mut swapped = 0;
        for at in 64..=(blob.len() - 8).saturating_sub(16) {
            let a = f64::from_le_bytes(blob[at..at + 8].try_into().unwrap());
            let b = f64::from_le_bytes(blob[at + 8..at + 16].try_into().unwrap());
            if a == lo && b == hi {
                blob[at..at + 8].copy_from_slice(&hi.to_le_bytes());
                blob[at + 8..at + 16].copy_from_slice(&lo.to_le_bytes());
                swapped += 1;
            }
        }
        let end = blob.len() - 8;
        let sum = fmi2_slave::fmustate::checksum(&blob[..end]);
        blob[end..].copy_from_slice(&sum.to_le_bytes());
        println!("swapped {swapped}");
        let mut crafted = std::ptr::null_mut();
        let s = call!(f.deserialize_fmu_state)(
            inst.c,
            blob.as_ptr() as *const _,
            blob.len(),
            &mut crafted,
        );
        println!("status fmi2DeSerializeFMUstate {s}");
        if s == 0 {
            println!(
                "status fmi2SetFMUstate {}",
                call!(f.set_fmu_state)(inst.c, crafted)
            );
            inst.set_real(&[fx.vr(&Y(0).name())], &[0.5]);
            println!("status fmi2DoStep {}", inst.do_step(0.0, 0.01));
            call!(f.free_fmu_state)(inst.c, &mut crafted);
        }
        call!(f.free_fmu_state)(inst.c, &mut st);
    }
}
