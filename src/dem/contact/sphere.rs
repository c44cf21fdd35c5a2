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
    let distance_squared = branch.norm_squared();
    if distance_squared >= reach * reach {
        return None;
    }
    if distance_squared == 0.0 {
        // Coincident centres: no normal exists; report the full overlap so
        // the overlap guard stops the run with a message.
        return Some(SphereContact {
            overlap: reach,
            normal: Vector3::x(),
            distance: 0.0,
        });
    }
    let distance = distance_squared.sqrt();
    Some(SphereContact {
        overlap: reach - distance,
        // One division, not three.
        normal: branch * (1.0 / distance),
        distance,
    })
}
