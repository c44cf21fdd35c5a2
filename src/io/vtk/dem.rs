//! Convenience `.vtp` writers for DEM snapshots: particles, contact force
//! chains, walls, and point clouds (e.g. Gauss points). They take plain
//! slices, not engine types, so the DEM engine and the FEM solver can both
//! call them.

use super::xml::{write_vtp, CellArray, DataArray, PolyData};
use crate::io::error::{IoError, Result};
use nalgebra::{Matrix3, Vector3};
use std::path::Path;

/// One DEM snapshot, structure-of-arrays: entry `k` of every slice belongs
/// to particle `k`. All slices must have the same length.
#[derive(Debug, Clone, Copy)]
pub struct ParticleFrame<'a> {
    /// Centroids x_p (m).
    pub position: &'a [Vector3<f64>],
    /// Sphere radius (m); by the `particles.csv` convention 0 for ellipsoids.
    pub radius: &'a [f64],
    /// Semi-axes (a, b, c) along the body axes (m); (r, r, r) for spheres.
    pub semi_axes: &'a [Vector3<f64>],
    /// Rotation body → global frame (its columns are the body axes expressed
    /// in the global frame), e.g. `quaternion.to_rotation_matrix().into_inner()`.
    pub rotation: &'a [Matrix3<f64>],
    /// Translational velocity (m/s).
    pub velocity: &'a [Vector3<f64>],
    /// Angular velocity Ω in the global frame (rad/s).
    pub angular_velocity: &'a [Vector3<f64>],
    /// Resultant force on the particle (N).
    pub force: &'a [Vector3<f64>],
    /// Number of contacts of the particle.
    pub coordination: &'a [i32],
    /// Particle id (numbered from 0 in input order).
    pub id: &'a [i64],
}

/// The ellipsoid glyph tensor of one particle: `O = R · diag(a, b, c)`, whose
/// column k is body axis k scaled by semi-axis k (m).
pub fn orientation_tensor(rotation: &Matrix3<f64>, semi_axes: &Vector3<f64>) -> Matrix3<f64> {
    rotation * Matrix3::from_diagonal(semi_axes)
}

/// Write `particles_NNNNN.vtp`: one vertex per particle with point data
/// `radius`, `semi_axes`, `orientation`, `velocity`, `angular_velocity`,
/// `force`, `coordination` (Int32) and `id` (Int64).
///
/// `orientation` is [`orientation_tensor`] stored **column after column**
/// (components 0–2 = a·e₁, 3–5 = b·e₂, 6–8 = c·e₃). This is the layout
/// `vtkTensorGlyph` reads when *Extract Eigenvalues* is off: it takes the
/// three columns as the glyph axes and their lengths as the scale factors,
/// so a unit-diameter sphere source becomes the particle's ellipsoid once the
/// scale factor is 2 (ParaView's sphere glyph has radius 0.5). In ParaView:
/// *Filters → Tensor Glyph*, Tensors = `orientation`, Glyph Type = Sphere,
/// untick *Extract Eigenvalues*, Scale Factor = 2, then colour by `force`
/// (see `docs/paraview/README.md`).
pub fn write_particles_vtp(path: &Path, frame: &ParticleFrame<'_>) -> Result<()> {
    let n = frame.position.len();
    let lengths = [
        ("radius", frame.radius.len()),
        ("semi_axes", frame.semi_axes.len()),
        ("rotation", frame.rotation.len()),
        ("velocity", frame.velocity.len()),
        ("angular_velocity", frame.angular_velocity.len()),
        ("force", frame.force.len()),
        ("coordination", frame.coordination.len()),
        ("id", frame.id.len()),
    ];
    check_lengths(path, "position", n, &lengths)?;
    let glyph_columns: Vec<Matrix3<f64>> = frame
        .rotation
        .iter()
        .zip(frame.semi_axes)
        .map(|(r, s)| orientation_tensor(r, s).transpose())
        .collect();
    let data = PolyData {
        points: frame.position,
        verts: CellArray::vertices(n),
        point_data: &[
            DataArray::scalars("radius", frame.radius),
            DataArray::vectors("semi_axes", frame.semi_axes),
            // Row-major of Oᵀ = column-major of O, as vtkTensorGlyph expects.
            DataArray::tensors("orientation", &glyph_columns),
            DataArray::vectors("velocity", frame.velocity),
            DataArray::vectors("angular_velocity", frame.angular_velocity),
            DataArray::vectors("force", frame.force),
            DataArray::scalars_i32("coordination", frame.coordination),
            DataArray::scalars_i64("id", frame.id),
        ],
        ..PolyData::default()
    };
    write_vtp(path, &data)
}

/// Write `contacts_NNNNN.vtp`: contact k is the line from `points_a[k]` to
/// `points_b[k]` (typically the two centroids, a force chain; across a
/// periodic boundary pass `x_a + l^c`, the image of B, so the line is the
/// branch vector and does not span the cell), with cell data
/// `normal_force` (|f_n|, N) and `force` (vector, N). `normal_force` is also
/// given as point data on both ends so ParaView's *Tube* filter can vary the
/// tube radius with it.
pub fn write_contacts_vtp(
    path: &Path,
    points_a: &[Vector3<f64>],
    points_b: &[Vector3<f64>],
    normal_force: &[f64],
    force: &[Vector3<f64>],
) -> Result<()> {
    let n = points_a.len();
    let lengths = [
        ("points_b", points_b.len()),
        ("normal_force", normal_force.len()),
        ("force", force.len()),
    ];
    check_lengths(path, "points_a", n, &lengths)?;
    let points: Vec<Vector3<f64>> = points_a
        .iter()
        .zip(points_b)
        .flat_map(|(a, b)| [*a, *b])
        .collect();
    let mut lines = CellArray::default();
    for k in 0..n {
        lines.push(&[2 * k, 2 * k + 1]);
    }
    let end_force: Vec<f64> = normal_force.iter().flat_map(|&f| [f, f]).collect();
    let data = PolyData {
        points: &points,
        lines,
        point_data: &[DataArray::scalars("normal_force", &end_force)],
        cell_data: &[
            DataArray::scalars("normal_force", normal_force),
            DataArray::vectors("force", force),
        ],
        ..PolyData::default()
    };
    write_vtp(path, &data)
}

/// Write `walls_NNNNN.vtp`: wall k is the quadrilateral with corners
/// `corners[k]` (in order around its boundary), with cell data `force` (the
/// force exerted by the particles on the wall, N) and `id` (Int64).
pub fn write_walls_vtp(
    path: &Path,
    corners: &[[Vector3<f64>; 4]],
    force: &[Vector3<f64>],
    id: &[i64],
) -> Result<()> {
    let n = corners.len();
    check_lengths(
        path,
        "corners",
        n,
        &[("force", force.len()), ("id", id.len())],
    )?;
    let points: Vec<Vector3<f64>> = corners.iter().flatten().copied().collect();
    let mut polys = CellArray::default();
    for k in 0..n {
        polys.push(&[4 * k, 4 * k + 1, 4 * k + 2, 4 * k + 3]);
    }
    let data = PolyData {
        points: &points,
        polys,
        cell_data: &[
            DataArray::vectors("force", force),
            DataArray::scalars_i64("id", id),
        ],
        ..PolyData::default()
    };
    write_vtp(path, &data)
}

/// Write a point cloud (one vertex per point) with the given point data,
/// e.g. the Gauss points of a mesh with their stress, strain, p, q, RAI.
pub fn write_point_cloud_vtp(
    path: &Path,
    points: &[Vector3<f64>],
    point_data: &[DataArray],
) -> Result<()> {
    let data = PolyData {
        points,
        verts: CellArray::vertices(points.len()),
        point_data,
        ..PolyData::default()
    };
    write_vtp(path, &data)
}

/// All `lengths` must equal `n`, the length of `reference`.
fn check_lengths(path: &Path, reference: &str, n: usize, lengths: &[(&str, usize)]) -> Result<()> {
    match lengths.iter().find(|(_, len)| *len != n) {
        Some((name, len)) => Err(IoError::invalid(
            path,
            format!("`{name}` has {len} entries but `{reference}` has {n}"),
        )),
        None => Ok(()),
    }
}
