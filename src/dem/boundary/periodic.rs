//! The periodic cell: a parallelepiped RVE without walls, deformed by a
//! prescribed velocity gradient L (the homogeneous-deformation cell of
//! Lees–Edwards type used for DEM RVEs, e.g. Thornton's and Kuhn's).
//!
//! # Geometry
//!
//! The cell is `x = origin + h s`, `s ∈ [0, 1)³` the fractional
//! coordinates; the columns of `h` are the three edge vectors (m), the
//! volume is `V = det h` (m³). Every particle has the images
//! `x + h n`, `n ∈ ℤ³`. The perpendicular width of the cell across the
//! faces spanned by the edges l and m is `w_k = V / |h_l × h_m|`.
//!
//! # Kinematics (how L enters)
//!
//! The velocity of a particle is split into the affine field of the cell
//! and a fluctuation, `v = ṽ + L (x − x_c)`, about the cell centre `x_c`,
//! which stays fixed. **The engine stores the fluctuating velocity ṽ** in
//! `Particles::velocity` when a cell is present (the full velocity is
//! `ṽ + L (x − x_c)`), and integrates, with the step map `A = exp(Δt L)`
//! for the cell, `h_{n+1} = A h_n`, and the central difference eq. (29)
//! for the fluctuation:
//!
//! `ṽ_{n+1/2} = (1 − αΔt/2)/(1 + αΔt/2) ṽ_{n−1/2} + Δt/(1 + αΔt/2) (F_n/m + g)`,
//! `x_{n+1} = x_c + A (x_n − x_c) + Δt B ṽ_{n+1/2}`, `B = exp(Δt L / 2)`.
//!
//! So the affine part is imposed kinematically (it carries no inertia, the
//! usual quasi-static choice: the SLLOD term −m L ṽ and the affine
//! acceleration m L² x are left out), the background damping α acts on ṽ
//! only (a sheared cell at rest is not damped toward zero full velocity),
//! and in fractional coordinates the drift is the midpoint rule
//! `s_{n+1} = s_n + Δt h_{n+1/2}⁻¹ ṽ_{n+1/2}` of `ds/dt = h⁻¹ ṽ`
//! (second order, like eq. 29; `h_{n+1} h_{n+1/2}⁻¹ = B`): exact for a
//! constant ṽ in simple shear (L² = 0), i.e. the Lees–Edwards trajectory.
//! A particle with ṽ = 0 keeps its fractional coordinates, i.e. follows
//! `x − x_c = F (x₀ − x_c)` with `F = Π exp(Δt L_k)` (= exp(L t) for a
//! constant L), the same F as the cell's, `h = F h₀`. Changing L between
//! steps keeps ṽ (the affine field is a kinematic driver).
//!
//! Contact kinematics: the relative velocity of two material points at a
//! contact of i with the image `x_j + h n` of j is
//! `ṽ_j + ω_j × r_j − ṽ_i − ω_i × r_i + L l`, with the branch vector
//! `l = x_j + h n − x_i` (the image moves with the cell: `L h n` is its
//! extra velocity). The angular velocity ω is the full one.
//!
//! Momentum: contact forces are pairwise opposite, so with α = 0 and g = 0
//! the fluctuating momentum `Σ m ṽ` is conserved exactly, for any L.
//!
//! Energy: the cell does the work `Σ_c f_c · (L l_c) Δt` per step on the
//! contacts; its absolute value is added to the energy-guard budget.
//!
//! Positions are wrapped into the cell (`s ∈ [0, 1)`) each time the
//! neighbour list is rebuilt (between builds a particle may stray outside
//! by less than half the skin), so the image shift `n` of each listed pair
//! stays valid between builds.
//!
//! The minimum image is unique and found by rounding fractional
//! differences when every width `w_k ≥ 2 (2 r_max + skin)`
//! ([`PeriodicCell::check_thickness`]); a thinner cell stops the run.
//!
//! Guards: NaN/Inf, overlap and time-step checks are unchanged; the
//! "left the domain" check is skipped (a cell has no outside). Stress
//! (`dem::snapshot`): branch vectors through the images, `V = det h`,
//! `x0` = the centre, no external contacts, so Bagi = Weber.
//!
//! Not covered: walls inside a periodic cell (they are not wrapped, and
//! the cell is periodic along all three axes), per-particle image counters
//! (unwrapped trajectories), the SLLOD inertia terms of the affine field.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// A periodic parallelepiped cell deformed by a velocity gradient.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PeriodicCell {
    /// Corner of the cell (m).
    pub origin: Vector3<f64>,
    /// Columns = the three edge vectors (m); volume = det h.
    pub h: Matrix3<f64>,
    /// Velocity gradient L (1/s): dh/dt = L h, the affine velocity field
    /// L (x − x_c) about the centre.
    pub velocity_gradient: Matrix3<f64>,
}

impl PeriodicCell {
    /// The rectangular cell with corners `lower` and `upper` (m), L = 0.
    pub fn new_box(lower: Vector3<f64>, upper: Vector3<f64>) -> Self {
        PeriodicCell {
            origin: lower,
            h: Matrix3::from_diagonal(&(upper - lower)),
            velocity_gradient: Matrix3::zeros(),
        }
    }

    /// A cell with corner `origin` and edge vectors the columns of `h` (m),
    /// L = 0. `None` when `det h ≤ 0` (degenerate or left-handed edges).
    pub fn from_edges(origin: Vector3<f64>, h: Matrix3<f64>) -> Option<Self> {
        (h.determinant() > 0.0 && h.iter().all(|c| c.is_finite())).then_some(PeriodicCell {
            origin,
            h,
            velocity_gradient: Matrix3::zeros(),
        })
    }

    /// V = det h (m³).
    pub fn volume(&self) -> f64 {
        self.h.determinant()
    }

    /// The centre `x_c = origin + h (½, ½, ½)` (m), the fixed point of the
    /// affine field.
    pub fn centre(&self) -> Vector3<f64> {
        self.origin + self.h * Vector3::repeat(0.5)
    }

    /// `h⁻¹` (1/m); the identity for a degenerate cell (never built by
    /// the constructors).
    pub fn inverse(&self) -> Matrix3<f64> {
        self.h.try_inverse().unwrap_or_else(Matrix3::identity)
    }

    /// Fractional coordinates `s = h⁻¹ (x − origin)` with a precomputed `h⁻¹`.
    #[inline]
    pub fn fractional_with(&self, h_inv: &Matrix3<f64>, x: &Vector3<f64>) -> Vector3<f64> {
        h_inv * (x - self.origin)
    }

    /// The image of x inside the cell, `s ∈ [0, 1)³` (m).
    pub fn wrap(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.wrap_with(&self.inverse(), x)
    }

    /// [`Self::wrap`] with a precomputed `h⁻¹`. A point already inside is
    /// returned unchanged (bit for bit).
    #[inline]
    pub fn wrap_with(&self, h_inv: &Matrix3<f64>, x: &Vector3<f64>) -> Vector3<f64> {
        let s = self.fractional_with(h_inv, x);
        let shift = s.map(|c| c.floor());
        if shift == Vector3::zeros() {
            return *x;
        }
        // Round-off can leave a point at s = 1 + ε: inside to within
        // round-off, which is all the broad phase needs.
        x - self.h * shift
    }

    /// Wrap every position into the cell.
    pub fn wrap_all(&self, position: &mut [Vector3<f64>]) {
        let h_inv = self.inverse();
        for x in position.iter_mut() {
            *x = self.wrap_with(&h_inv, x);
        }
    }

    /// The minimum image of a separation d (m): `d − h round(h⁻¹ d)`. It is
    /// the shortest image whenever one image is shorter than half the
    /// smallest width (always the case for a contact, see the module doc).
    pub fn minimum_image(&self, d: &Vector3<f64>) -> Vector3<f64> {
        let s = self.inverse() * d;
        d - self.h * s.map(|c| c.round())
    }

    /// The Cartesian offset `h n` of the image shift n (m).
    #[inline]
    pub fn image_offset(&self, shift: &[i32; 3]) -> Vector3<f64> {
        self.h * Vector3::new(shift[0] as f64, shift[1] as f64, shift[2] as f64)
    }

    /// Perpendicular widths `w_k = V / |h_l × h_m|` across the three pairs
    /// of faces (m).
    pub fn widths(&self) -> Vector3<f64> {
        let volume = self.volume();
        let a = [0, 1, 2].map(|k| self.h.column(k).into_owned());
        Vector3::new(
            volume / a[1].cross(&a[2]).norm(),
            volume / a[2].cross(&a[0]).norm(),
            volume / a[0].cross(&a[1]).norm(),
        )
    }

    /// `Err` naming the widths when a width is below `2 reach` (m), where
    /// `reach = 2 r_max + skin` is the broad-phase cutoff: the minimum
    /// image of a pair would not be unique.
    pub fn check_thickness(&self, reach: f64) -> Result<(), String> {
        let w = self.widths();
        if self.volume() > 0.0 && w.iter().all(|&c| c.is_finite() && c >= 2.0 * reach) {
            return Ok(());
        }
        Err(format!(
            "the periodic cell is too thin: perpendicular widths ({:.4e}, {:.4e}, {:.4e}) m, volume {:.4e} m³, but every width must be at least 2 (largest bounding diameter + skin) = {:.4e} m (use a larger cell or fewer, smaller particles; a strongly sheared cell thins)",
            w.x,
            w.y,
            w.z,
            self.volume(),
            2.0 * reach
        ))
    }

    /// The step map `A = exp(Δt L)` (dimensionless).
    pub fn step_map(&self, dt: f64) -> Matrix3<f64> {
        if self.velocity_gradient == Matrix3::zeros() {
            return Matrix3::identity();
        }
        (self.velocity_gradient * dt).exp()
    }

    /// Deform the cell over one step about its fixed centre:
    /// `h ← A h`, `origin ← x_c − h (½, ½, ½)`. Returns A.
    pub fn advance(&mut self, dt: f64) -> Matrix3<f64> {
        let map = self.step_map(dt);
        if map != Matrix3::identity() {
            let centre = self.centre();
            self.h = map * self.h;
            self.origin = centre - self.h * Vector3::repeat(0.5);
        }
        map
    }

    /// The deformation gradient `F = h h_ref⁻¹` from an earlier state of
    /// the cell (dimensionless).
    pub fn deformation_gradient_since(&self, reference: &PeriodicCell) -> Matrix3<f64> {
        self.h * reference.inverse()
    }

    /// The full velocity `ṽ + L (x − x_c)` of a particle at x with the
    /// fluctuating velocity ṽ (m/s).
    pub fn full_velocity(&self, x: &Vector3<f64>, fluctuation: &Vector3<f64>) -> Vector3<f64> {
        fluctuation + self.velocity_gradient * (x - self.centre())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sheared() -> PeriodicCell {
        let h = Matrix3::new(1.0, 0.3, 0.1, 0.0, 1.2, -0.2, 0.0, 0.0, 0.9);
        PeriodicCell::from_edges(Vector3::new(-0.5, 0.1, 2.0), h).unwrap()
    }

    #[test]
    fn wrap_lands_inside_and_differs_by_a_lattice_vector() {
        let cell = sheared();
        let x = Vector3::new(3.7, -2.2, 5.1);
        let y = cell.wrap(&x);
        let s = cell.inverse() * (y - cell.origin);
        assert!(s.iter().all(|&c| (-1e-12..1.0 + 1e-12).contains(&c)));
        let n = cell.inverse() * (x - y);
        for c in n.iter() {
            assert!((c - c.round()).abs() < 1e-12);
        }
    }

    #[test]
    fn minimum_image_is_the_shortest_image() {
        let cell = sheared();
        let d = Vector3::new(0.9, -1.1, 0.8);
        let m = cell.minimum_image(&d);
        for a in -2..=2 {
            for b in -2..=2 {
                for c in -2..=2 {
                    let image = d + cell.image_offset(&[a, b, c]);
                    assert!(image.norm() >= m.norm() - 1e-12);
                }
            }
        }
    }

    #[test]
    fn widths_of_a_box_are_its_edges_and_volume_is_preserved_by_a_traceless_gradient() {
        let mut cell = PeriodicCell::new_box(Vector3::zeros(), Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(cell.widths(), Vector3::new(1.0, 2.0, 3.0));
        cell.velocity_gradient = Matrix3::new(0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let centre = cell.centre();
        for _ in 0..100 {
            cell.advance(1e-3);
        }
        assert!((cell.volume() - 6.0).abs() < 1e-12);
        assert!((cell.centre() - centre).norm() < 1e-12);
        // Simple shear γ = L_xy t = 0.5: the x width is 1/sqrt(1 + γ²).
        let gamma: f64 = 0.5;
        assert!((cell.widths().x - 1.0 / (1.0 + gamma * gamma).sqrt()).abs() < 1e-12);
    }
}
