//! The binary RVE checkpoint (header, CRC-32, postcard state) as read at a
//! restart, as it is and re-framed with a valid header.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    fexdem::fuzzing::rve_checkpoint(data);
});
