//! The RVE config of `fexdem rve` (TOML, validated into a ready system).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    fexdem::fuzzing::rve_toml(data);
});
