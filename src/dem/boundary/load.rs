//! Applied external forces on chosen particles (`[[load]]`), e.g. the
//! paper's constant 0.05 N boundary forces on a 10×10 sphere matrix.

use nalgebra::Vector3;

/// A constant force on one particle, applied at `offset` from its centroid.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AppliedLoad {
    pub particle: usize,
    /// Force on the particle (N).
    pub force: Vector3<f64>,
    /// Application point relative to the centroid (m): the boundary-radius
    /// gap l^e of Bagi's formula.
    pub offset: Vector3<f64>,
}

impl AppliedLoad {
    /// Torque of the load about the centroid (N m).
    pub fn torque(&self) -> Vector3<f64> {
        self.offset.cross(&self.force)
    }

    /// Default application point of a force on a sphere of radius `r`: the
    /// surface point opposite the force (where a push enters the particle).
    pub fn default_offset(force: &Vector3<f64>, radius: f64) -> Vector3<f64> {
        let magnitude = force.norm();
        if magnitude == 0.0 {
            Vector3::zeros()
        } else {
            -force * (radius / magnitude)
        }
    }
}
