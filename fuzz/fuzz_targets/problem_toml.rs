//! The problem file of `fexdem couple` (TOML, validated).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    fexdem::fuzzing::problem_toml(data);
});
