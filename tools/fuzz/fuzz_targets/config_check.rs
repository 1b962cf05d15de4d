//! cargo fuzz target `config_check`: see modelfree_fuzz::config_check.
#![no_main]

libfuzzer_sys::fuzz_target!(init: modelfree_fuzz::init(), |data: &[u8]| modelfree_fuzz::config_check(data));
