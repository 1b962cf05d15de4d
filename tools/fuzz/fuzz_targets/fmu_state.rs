//! cargo fuzz target `fmu_state`: see modelfree_fuzz::fmu_state.
#![no_main]

libfuzzer_sys::fuzz_target!(init: modelfree_fuzz::init(), |data: &[u8]| modelfree_fuzz::fmu_state(data));
