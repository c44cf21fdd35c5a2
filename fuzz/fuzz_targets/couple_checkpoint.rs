//! `checkpoint.json` of `fexdem couple` restored into a one-hex8 model, as
//! it is and re-framed with a valid header.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    fexdem::fuzzing::couple_checkpoint(data);
});
