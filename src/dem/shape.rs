//! Particle shapes: volume, mass properties and the bounding radius used by
//! the broad phase. Spheres now; tri-axial ellipsoids live in `ellipsoid`.

use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;

/// Volume of a sphere of radius `r` (m³).
pub fn sphere_volume(radius: f64) -> f64 {
    4.0 / 3.0 * PI * radius.powi(3)
}

/// Principal moment of inertia of a solid sphere, `2/5 m r²` (kg m²).
pub fn sphere_inertia(mass: f64, radius: f64) -> f64 {
    0.4 * mass * radius * radius
}

/// Second moment of mass of a solid sphere about its centre,
/// `χ = ∫ρ r⊗r dV = (m r²/5) I` (kg m²), equal to `(tr J/2) I − J`.
pub fn sphere_second_moment(mass: f64, radius: f64) -> Matrix3<f64> {
    Matrix3::identity() * (0.2 * mass * radius * radius)
}

/// `χ = (tr J / 2) I − J` for any inertia tensor J (DESIGN.md convention).
pub fn second_moment_from_inertia(inertia: &Matrix3<f64>) -> Matrix3<f64> {
    Matrix3::identity() * (0.5 * inertia.trace()) - inertia
}

/// Semi-axes `(r, r, r)` of a sphere, the ellipsoid form of its shape.
pub fn sphere_semi_axes(radius: f64) -> Vector3<f64> {
    Vector3::repeat(radius)
}
