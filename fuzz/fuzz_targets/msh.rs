//! Gmsh MSH 4.1 (ASCII and binary): any bytes give a mesh or a bad-input
//! error, never a panic, a hang or an unbounded allocation.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    fexdem::fuzzing::msh(data);
});
