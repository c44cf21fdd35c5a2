//! Exact ellipsoid–plane (wall) contact via the support function.
//!
//! A wall is the half-space `{x : (x - p0)·n ≥ 0}` with unit normal `n`
//! pointing into the specimen. The deepest point of the ellipsoid is its
//! support point along `-n`,
//! `x_d = x_c - M n / sqrt(nᵀ M n)`, `M = R A² Rᵀ`,
//! so the signed distance of the deepest point to the plane is
//! `(x_c - p0)·n - sqrt(nᵀ M n)` and the overlap is its negative,
//! `δ = sqrt(nᵀ M n) - (x_c - p0)·n` (m). At rest on a plane the centre is
//! therefore at height `sqrt(nᵀ M n)` (= `sqrt(nᵀ Q n)` of the issue).
//! The contact point is the foot of the deepest point on the plane,
//! `x_d + δ n` (DESIGN.md convention), the contact normal is `n`, and the
//! Hertz radius is `R* = sqrt(R1 R2)` with `R1`, `R2` the principal radii of
//! curvature of the ellipsoid at `x_d` (a plane has zero curvature).

use super::curvature::{radii_tensor_from, tangent_basis};
use super::shape::EllipsoidPose;
use nalgebra::Vector3;

/// An ellipsoid–plane contact (all in the global frame, SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneContact {
    /// Overlap δ > 0 (m): depth of the deepest point below the plane.
    pub overlap: f64,
    /// Wall normal `n` (unit, pointing into the specimen, i.e. the direction
    /// of the force on the particle).
    pub normal: Vector3<f64>,
    /// Contact point: foot of the deepest point on the plane (m).
    pub point: Vector3<f64>,
    /// Deepest point of the ellipsoid (its support point along `-n`) (m).
    pub deepest_point: Vector3<f64>,
    /// Principal radii of curvature `R1 ≥ R2` at the deepest point (m).
    pub radii: [f64; 2],
    /// Hertz effective radius `sqrt(R1 R2)` (m).
    pub radius_effective: f64,
}

/// Signed overlap `δ = sqrt(nᵀ M n) - (x_c - p0)·n` (m) of the ellipsoid with
/// the plane through `plane_point` with unit normal `plane_normal`
/// (pointing into the specimen); negative values are the gap. Cheap: use it
/// to reject walls before [`ellipsoid_plane_contact`].
#[inline]
pub fn plane_overlap(
    pose: &EllipsoidPose,
    plane_point: &Vector3<f64>,
    plane_normal: &Vector3<f64>,
) -> f64 {
    deepest(pose, plane_point, plane_normal).2
}

/// `M(−n)`, `h = sqrt(nᵀ M n)` and the signed overlap `h − (x_c − p0)·n`:
/// what [`plane_overlap`] and [`ellipsoid_plane_contact`] both start from.
#[inline]
fn deepest(
    pose: &EllipsoidPose,
    plane_point: &Vector3<f64>,
    plane_normal: &Vector3<f64>,
) -> (Vector3<f64>, f64, f64) {
    let mu = pose.m * (-plane_normal);
    let h = (-plane_normal).dot(&mu).sqrt();
    (mu, h, h - (pose.center - plane_point).dot(plane_normal))
}

/// Exact contact of an ellipsoid with a plane (see the module doc), or
/// `None` when the overlap is not positive. `plane_normal` must be a unit
/// vector pointing into the specimen.
pub fn ellipsoid_plane_contact(
    pose: &EllipsoidPose,
    plane_point: &Vector3<f64>,
    plane_normal: &Vector3<f64>,
) -> Option<PlaneContact> {
    debug_assert!(
        (plane_normal.norm() - 1.0).abs() < 1e-12,
        "wall normal must be unit"
    );
    // `M(−n)` and `h` once, for the overlap, the deepest point and the radii.
    let (mu, h, overlap) = deepest(pose, plane_point, plane_normal);
    if overlap <= 0.0 || !overlap.is_finite() {
        return None;
    }
    let down = -plane_normal;
    let deepest_point = pose.center + mu * (1.0 / h);
    let (t1, t2) = tangent_basis(&down);
    let radii_tensor = radii_tensor_from(&pose.m, &mu, h, &t1, &t2);
    let (r1, r2) = radii_tensor.eigenvalues();
    Some(PlaneContact {
        overlap,
        normal: *plane_normal,
        point: deepest_point + plane_normal * overlap,
        deepest_point,
        radii: [r1, r2],
        // R* = 1/sqrt(det W⁻¹) (a plane has no curvature) = sqrt(det W).
        radius_effective: radii_tensor.det().sqrt(),
    })
}
