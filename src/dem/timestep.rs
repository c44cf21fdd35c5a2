//! Stable time-step estimates.
//!
//! * Rayleigh step (a conservative reference, reported at start-up):
//!   `Δt_R = π r_min sqrt(ρ/G) / (0.1631 ν + 0.8766)`, G = E / (2(1+ν)).
//! * The real limit of the central-difference scheme for a contact of
//!   Hertz tangent stiffness `k_n = 2E* sqrt(R* δ)` is `2 sqrt(m*/k_n)`; the
//!   run stops when Δt exceeds 0.3 of it for the stiffest live contact
//!   (`system::CRITICAL_STEP_FRACTION`), unless `force_dt = true`.

use super::material::Material;
use std::f64::consts::PI;

/// Rayleigh time step (s) of the smallest particle of a material.
pub fn rayleigh_step(material: &Material, radius_min: f64) -> f64 {
    let shear = material.young / (2.0 * (1.0 + material.poisson));
    PI * radius_min * (material.density / shear).sqrt() / (0.1631 * material.poisson + 0.8766)
}

/// Critical central-difference step 2 sqrt(m*/k) (s) of a spring k on m*.
pub fn critical_step(mass_effective: f64, stiffness: f64) -> f64 {
    2.0 * (mass_effective / stiffness).sqrt()
}
