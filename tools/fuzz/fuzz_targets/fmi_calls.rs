//! cargo fuzz target `fmi_calls`: see modelfree_fuzz::fmi_calls.
#![no_main]

libfuzzer_sys::fuzz_target!(init: modelfree_fuzz::init(), |data: &[u8]| modelfree_fuzz::fmi_calls(data));
