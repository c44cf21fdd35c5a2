//! Sphere–sphere narrow phase: exact overlap, normal and contact point.

use nalgebra::Vector3;

/// Geometry of two touching spheres.
#[derive(Clone, Copy, Debug)]
pub struct SphereContact {
    /// Overlap δ = r_a + r_b − |x_b − x_a| > 0 (m).
    pub overlap: f64,
    /// Unit normal from a to b.
    pub normal: Vector3<f64>,
    /// Centre distance |x_b − x_a| (m).
    pub distance: f64,
}

/// The contact of spheres (x_a, r_a) and (x_b, r_b), if they overlap.
/// `branch = x_b − x_a` (through the periodic image when there is one).
#[inline]
pub fn sphere_sphere(branch: Vector3<f64>, radius_a: f64, radius_b: f64) -> Option<SphereContact> {
    let reach = radius_a + radius_b;
    if branch.norm_squared() >= reach * reach {
        return None;
    }
    Some(overlapping_spheres(branch, radius_a, radius_b))
}

/// The contact of two spheres known to overlap, `|branch| < r_a + r_b`,
/// without a branch on the data (the pair loop runs it in SIMD lanes):
/// δ = r_a + r_b − |l|, n = l / |l|. Coincident centres have no normal;
/// they get n = x̂ (and the full overlap r_a + r_b), so the overlap guard
/// stops the run with a message.
#[inline(always)]
pub fn overlapping_spheres(branch: Vector3<f64>, radius_a: f64, radius_b: f64) -> SphereContact {
    let reach = radius_a + radius_b;
    let distance = branch.norm_squared().sqrt();
    let coincident = distance == 0.0;
    // One division, not three.
    let normal = branch * (1.0 / distance);
    SphereContact {
        overlap: reach - distance,
        normal: if coincident { Vector3::x() } else { normal },
        distance,
    }
}
