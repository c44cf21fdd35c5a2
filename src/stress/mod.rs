//! Homogenised stress of a DEM RVE: every formula of Yan & Regueiro and
//! their diagnostics. Reads a [`input::StressInput`], never mutates a state.
pub mod input;
