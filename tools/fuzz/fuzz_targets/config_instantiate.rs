//! cargo fuzz target `config_instantiate`: see modelfree_fuzz::config_instantiate.
#![no_main]

libfuzzer_sys::fuzz_target!(init: modelfree_fuzz::init(), |data: &[u8]| modelfree_fuzz::config_instantiate(data));
