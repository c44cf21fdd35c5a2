//! `state.json` read by `fexdem stress`, then every stress formula on it.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    fexdem::fuzzing::state_json(data);
});
