//! The binary RVE checkpoint (header, CRC-32, postcard state) as read at a
//! restart.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    fexdem::fuzzing::rve_checkpoint(data);
});
