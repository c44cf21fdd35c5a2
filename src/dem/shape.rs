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

/// `R diag(d) Rᵀ`: a tensor given by its principal values `d` in the body
/// frame, turned to the global frame by the rotation `R` (the inertia
/// `J = R diag(I) Rᵀ`, the shape matrix `M = R A² Rᵀ`). Symmetric by
/// construction, `(R diag(d) Rᵀ)_ij = Σ_k (R_ik d_k) R_jk` taken once per
/// pair i ≤ j: 27 products, where the two matrix products take 36.
#[inline]
pub fn rotated_diagonal(r: &Matrix3<f64>, d: &Vector3<f64>) -> Matrix3<f64> {
    let row = |i: usize| Vector3::new(r[(i, 0)], r[(i, 1)], r[(i, 2)]);
    let (r0, r1, r2) = (row(0), row(1), row(2));
    let (s0, s1, s2) = (
        r0.component_mul(d),
        r1.component_mul(d),
        r2.component_mul(d),
    );
    let (xx, xy, xz) = (s0.dot(&r0), s0.dot(&r1), s0.dot(&r2));
    let (yy, yz, zz) = (s1.dot(&r1), s1.dot(&r2), s2.dot(&r2));
    Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
}

/// Semi-axes `(r, r, r)` of a sphere, the ellipsoid form of its shape.
pub fn sphere_semi_axes(radius: f64) -> Vector3<f64> {
    Vector3::repeat(radius)
}
