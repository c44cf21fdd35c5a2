//! The RVE state decoder behind the checksum: the input framed with a
//! valid RVE checkpoint header (forged files).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    fexdem::fuzzing::rve_state(data);
});
