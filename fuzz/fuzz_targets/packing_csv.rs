//! Particle packing CSV (`x,y,z,r[,a,b,c,qw,qx,qy,qz]`).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    fexdem::fuzzing::packing_csv(data);
});
