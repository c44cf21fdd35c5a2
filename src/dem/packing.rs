//! Specimen generation: random sequential addition of non-overlapping
//! polydisperse spheres in a box (seeded, reproducible), ordered along the
//! cells of a grid so that neighbours are close in memory.
//!
//! Ellipsoids are generated in their bounding spheres (radius = the major
//! semi-axis a), so they never overlap whatever their orientation; the
//! orientations are uniform random rotations ([`random_orientations`]). The
//! loose specimen then settles by deposition.

use crate::error::{FexdemError, Result};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What to generate.
#[derive(Clone, Debug, PartialEq)]
pub struct GenerateSpec {
    pub count: usize,
    pub radius_min: f64,
    pub radius_max: f64,
    /// Box corners (m).
    pub lower: Vector3<f64>,
    pub upper: Vector3<f64>,
    pub seed: u64,
}

/// Attempts per particle before giving up.
const ATTEMPTS_PER_PARTICLE: usize = 2000;

/// Most particles a `generate` request may ask for (memory and run time
/// grow with it; a number read from a file must not exhaust the machine).
pub const MAX_GENERATED_PARTICLES: usize = 10_000_000;

/// Densest packing fraction of equal spheres, π/√18 (Kepler).
const DENSEST_SPHERE_FRACTION: f64 = 0.7405;

/// Refuse requests that cannot be met or would not fit in memory: more
/// than [`MAX_GENERATED_PARTICLES`], or a solid volume of `count` spheres
/// of the smallest radius beyond the densest packing of the box.
fn check_request(spec: &GenerateSpec, extent: &Vector3<f64>) -> Result<()> {
    if spec.count > MAX_GENERATED_PARTICLES {
        return Err(FexdemError::BadInput(format!(
            "[particles] generate: n = {} is more than the {MAX_GENERATED_PARTICLES} particles a generated specimen may have",
            spec.count
        )));
    }
    if let Some(k) = (0..3).find(|&k| !(extent[k].is_finite() && extent[k] > 0.0)) {
        return Err(FexdemError::BadInput(format!(
            "[particles] generate: the box extent along axis {k} is {:e} m, expected a finite positive length",
            extent[k]
        )));
    }
    if !(spec.radius_min.is_finite() && spec.radius_max.is_finite() && spec.radius_min > 0.0) {
        return Err(FexdemError::BadInput(format!(
            "[particles] generate: radii {:e} … {:e} m, expected finite positive radii",
            spec.radius_min, spec.radius_max
        )));
    }
    let volume = extent.x * extent.y * extent.z;
    let solid = spec.count as f64 * super::shape::sphere_volume(spec.radius_min);
    if solid > DENSEST_SPHERE_FRACTION * volume {
        return Err(FexdemError::BadInput(format!(
            "[particles] generate: {} spheres of radius ≥ {:.4e} m need {solid:.4e} m³ of solid, more than the densest packing of the {volume:.4e} m³ box; enlarge `box` or reduce `n`",
            spec.count, spec.radius_min
        )));
    }
    Ok(())
}

/// `count` radii uniform in [radius_min, radius_max], largest first (the
/// first draws of `rng`: the positions follow them).
fn draw_radii(spec: &GenerateSpec, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut radii: Vec<f64> = (0..spec.count)
        .map(|_| {
            if spec.radius_max > spec.radius_min {
                rng.random_range(spec.radius_min..=spec.radius_max)
            } else {
                spec.radius_min
            }
        })
        .collect();
    radii.sort_by(|a, b| b.total_cmp(a));
    radii
}

/// The error when a sphere found no free place after
/// [`ATTEMPTS_PER_PARTICLE`] draws: how many were placed in `space` and the
/// solid fraction they reached.
fn placement_failure(
    placed: &[(Vector3<f64>, f64)],
    spec: &GenerateSpec,
    space: &str,
    what_to_enlarge: &str,
) -> FexdemError {
    let extent = spec.upper - spec.lower;
    let solid: f64 = placed
        .iter()
        .map(|(_, r)| super::shape::sphere_volume(*r))
        .sum();
    FexdemError::BadInput(format!(
        "[particles] generate: could place only {} of {} spheres in {space} (solid fraction {:.3} reached); enlarge {what_to_enlarge} or reduce `n`",
        placed.len(),
        spec.count,
        solid / (extent.x * extent.y * extent.z)
    ))
}

/// Edge of the search grid: one diameter 2 r_max, doubled while a sparse
/// request in a large (or long and thin) box would need more than
/// max(8 n, 2²⁰) cells, so the grid stays O(n) in memory. The extents are
/// finite and positive ([`check_request`]).
fn grid_cell(extent: &Vector3<f64>, r_max: f64, count: usize) -> f64 {
    let max_cells = (8 * count).max(1 << 20) as f64;
    let cells = |cell: f64| -> f64 {
        (0..3)
            .map(|k| (extent[k] / cell).ceil().max(1.0))
            .product::<f64>()
    };
    let mut cell = 2.0 * r_max;
    while cells(cell) > max_cells {
        cell *= 2.0;
    }
    cell
}

/// Centres and radii of `count` non-overlapping spheres, radii uniform in
/// [radius_min, radius_max], centres uniform in the box shrunk by the radius.
/// Radii are drawn first and placed largest first, which lets dense
/// requests succeed. Fails with a message when the box is too small.
pub fn random_spheres(spec: &GenerateSpec) -> Result<Vec<(Vector3<f64>, f64)>> {
    check_request(spec, &(spec.upper - spec.lower))?;
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let radii = draw_radii(spec, &mut rng);
    let extent = spec.upper - spec.lower;
    let cell = grid_cell(&extent, spec.radius_max, spec.count);
    let dims = [0, 1, 2].map(|k| ((extent[k] / cell).ceil() as usize).max(1));
    let cell_of = |x: &Vector3<f64>| -> [usize; 3] {
        [0, 1, 2].map(|k| (((x[k] - spec.lower[k]) / cell) as usize).min(dims[k] - 1))
    };
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); dims[0] * dims[1] * dims[2]];
    let mut placed: Vec<(Vector3<f64>, f64)> = Vec::with_capacity(spec.count);
    for &r in &radii {
        let mut done = false;
        for _ in 0..ATTEMPTS_PER_PARTICLE {
            let mut x = Vector3::zeros();
            for k in 0..3 {
                let (lo, hi) = (spec.lower[k] + r, spec.upper[k] - r);
                if hi < lo {
                    return Err(FexdemError::BadInput(format!(
                        "[particles] generate: box extent {:.4e} m along axis {k} is smaller than a particle diameter {:.4e} m",
                        extent[k], 2.0 * r
                    )));
                }
                x[k] = if hi > lo {
                    rng.random_range(lo..hi)
                } else {
                    lo
                };
            }
            let c = cell_of(&x);
            let mut free = true;
            'search: for i in c[0].saturating_sub(1)..=(c[0] + 1).min(dims[0] - 1) {
                for j in c[1].saturating_sub(1)..=(c[1] + 1).min(dims[1] - 1) {
                    for k in c[2].saturating_sub(1)..=(c[2] + 1).min(dims[2] - 1) {
                        for &m in &grid[(i * dims[1] + j) * dims[2] + k] {
                            let (y, s) = placed[m as usize];
                            if (x - y).norm_squared() < (r + s) * (r + s) {
                                free = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
            if free {
                grid[(c[0] * dims[1] + c[1]) * dims[2] + c[2]].push(placed.len() as u32);
                placed.push((x, r));
                done = true;
                break;
            }
        }
        if !done {
            return Err(placement_failure(&placed, spec, "the box", "`box`"));
        }
    }
    Ok(sort_along_cells(placed, spec.lower, cell))
}

/// Centres and radii of `count` spheres that do not overlap in the
/// rectangular **periodic** cell `[lower, upper)` (m): centres uniform in
/// the whole cell (no wall gap), overlap tested against the nearest image
/// along each axis (`d_k − L_k round(d_k / L_k)`, exact for a box), radii
/// as in [`random_spheres`]. Fails when an edge is below two diameters
/// `4 r_max` (a sphere would meet its own images; the engine needs more,
/// see `PeriodicCell::check_thickness`) or the cell is too full.
pub fn random_spheres_periodic(spec: &GenerateSpec) -> Result<Vec<(Vector3<f64>, f64)>> {
    check_request(spec, &(spec.upper - spec.lower))?;
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let radii = draw_radii(spec, &mut rng);
    let extent = spec.upper - spec.lower;
    let r_max = radii.first().copied().unwrap_or(spec.radius_max);
    if let Some(k) = (0..3).find(|&k| extent[k].is_nan() || extent[k] < 4.0 * r_max) {
        return Err(FexdemError::BadInput(format!(
            "[particles] generate: periodic cell edge {:.4e} m along axis {k} is below two particle diameters {:.4e} m",
            extent[k],
            4.0 * r_max
        )));
    }
    let cell = grid_cell(&extent, r_max, spec.count);
    let dims = [0, 1, 2].map(|k| ((extent[k] / cell).floor() as usize).max(1));
    let cell_of = |x: &Vector3<f64>| -> [usize; 3] {
        [0, 1, 2].map(|k| {
            ((((x[k] - spec.lower[k]) / extent[k]) * dims[k] as f64) as usize).min(dims[k] - 1)
        })
    };
    // The distinct cells c − 1, c, c + 1 (mod n) along one axis.
    let around = |c: usize, n: usize| -> ([usize; 3], usize) {
        match n {
            1 => ([0, 0, 0], 1),
            2 => ([0, 1, 0], 2),
            _ => ([(c + n - 1) % n, c, (c + 1) % n], 3),
        }
    };
    let nearest_image = |d: Vector3<f64>| -> Vector3<f64> {
        Vector3::from_fn(|k, _| d[k] - extent[k] * (d[k] / extent[k]).round())
    };
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); dims[0] * dims[1] * dims[2]];
    let mut placed: Vec<(Vector3<f64>, f64)> = Vec::with_capacity(spec.count);
    for &r in &radii {
        let mut done = false;
        for _ in 0..ATTEMPTS_PER_PARTICLE {
            let x = Vector3::from_fn(|k, _| spec.lower[k] + rng.random_range(0.0..extent[k]));
            let c = cell_of(&x);
            let mut free = true;
            let ([xs, ys, zs], [nx, ny, nz]) = {
                let (a, b, z) = (
                    around(c[0], dims[0]),
                    around(c[1], dims[1]),
                    around(c[2], dims[2]),
                );
                ([a.0, b.0, z.0], [a.1, b.1, z.1])
            };
            'search: for &i in &xs[..nx] {
                for &j in &ys[..ny] {
                    for &k in &zs[..nz] {
                        for &m in &grid[(i * dims[1] + j) * dims[2] + k] {
                            let (y, s) = placed[m as usize];
                            if nearest_image(x - y).norm_squared() < (r + s) * (r + s) {
                                free = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
            if free {
                grid[(c[0] * dims[1] + c[1]) * dims[2] + c[2]].push(placed.len() as u32);
                placed.push((x, r));
                done = true;
                break;
            }
        }
        if !done {
            return Err(placement_failure(
                &placed,
                spec,
                "the periodic cell",
                "the cell",
            ));
        }
    }
    Ok(sort_along_cells(placed, spec.lower, cell))
}

/// `count` rotations uniformly distributed on SO(3) (Shoemake's method:
/// `q = (sqrt(1−u₁) sin 2πu₂, sqrt(1−u₁) cos 2πu₂, sqrt(u₁) sin 2πu₃,
/// sqrt(u₁) cos 2πu₃)` with u uniform in [0, 1)³), seeded. The stream is
/// separate from the positions' (seed offset), so adding orientations does
/// not change where the particles are.
pub fn random_orientations(count: usize, seed: u64) -> Vec<UnitQuaternion<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15);
    (0..count).map(|_| uniform_rotation(&mut rng)).collect()
}

/// One rotation uniformly distributed over SO(3) (Shoemake's subgroup
/// algorithm, the formula of [`random_orientations`]), drawn from `rng`.
pub fn uniform_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    use std::f64::consts::TAU;
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let (s1, s2) = ((1.0 - u1).sqrt(), u1.sqrt());
    UnitQuaternion::from_quaternion(Quaternion::new(
        s2 * (TAU * u3).cos(),
        s1 * (TAU * u2).sin(),
        s1 * (TAU * u2).cos(),
        s2 * (TAU * u3).sin(),
    ))
}

/// Order particles by their cell on a grid of side `cell`, z-order
/// (Morton) over the cells, so that contact partners sit close in memory.
pub fn sort_along_cells(
    mut spheres: Vec<(Vector3<f64>, f64)>,
    lower: Vector3<f64>,
    cell: f64,
) -> Vec<(Vector3<f64>, f64)> {
    // (cells below the corner count as the first, 2²¹ cells per axis at most)
    let grid = [(1 << 21, cell); 3];
    spheres.sort_by_key(|(x, _)| grid_morton_key(x, &lower, &grid));
    spheres
}

/// The Morton keys of `positions` on a grid over their bounding box of
/// 2^m_k cells along each axis k, each cell at most `cell` (m) long: the
/// cells are the smallest power-of-two division of the box, so that the
/// curve's first halves are halves of the box (a split of the particles
/// into contiguous blocks, as the threads take them, then falls near a
/// plane, not across the curve's fractal seams).
pub fn cell_morton_keys(positions: &[Vector3<f64>], cell: f64) -> Vec<u64> {
    let (lower, upper) = positions.iter().fold(
        (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        ),
        |(lower, upper), x| (lower.inf(x), upper.sup(x)),
    );
    // (cells along each axis, a power of two, and their length)
    let grid: [(u64, f64); 3] = [0, 1, 2].map(|k| {
        let extent = upper[k] - lower[k];
        if !(extent > 0.0 && extent.is_finite()) {
            return (1, cell);
        }
        let cells = (extent / cell).ceil().clamp(1.0, f64::from(1 << 21));
        let cells = (cells as u64).next_power_of_two();
        (cells, extent / cells as f64)
    });
    // (the upper face belongs to the last cell)
    positions
        .iter()
        .map(|x| grid_morton_key(x, &lower, &grid))
        .collect()
}

/// The z-order (Morton) key of the cell that holds `x` on a grid from the
/// corner `lower` with `grid[k] = (cells, length)` along axis k (at most
/// 2²¹ cells, of `length` m): a point outside the grid counts in its
/// nearest cell.
fn grid_morton_key(x: &Vector3<f64>, lower: &Vector3<f64>, grid: &[(u64, f64); 3]) -> u64 {
    let c = [0, 1, 2].map(|k| {
        let (cells, length) = grid[k];
        (((x[k] - lower[k]) / length).max(0.0) as u64).min(cells - 1)
    });
    morton(c)
}

/// Interleave the bits of three 21-bit cell coordinates.
fn morton(c: [u64; 3]) -> u64 {
    let spread = |mut v: u64| {
        v &= 0x1f_ffff;
        v = (v | v << 32) & 0x1f00000000ffff;
        v = (v | v << 16) & 0x1f0000ff0000ff;
        v = (v | v << 8) & 0x100f00f00f00f00f;
        v = (v | v << 4) & 0x10c30c30c30c30c3;
        v = (v | v << 2) & 0x1249249249249249;
        v
    };
    spread(c[0]) | spread(c[1]) << 1 | spread(c[2]) << 2
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points at the centres of 24 × 24 × 5 unit cubes, on Morton cells of
    /// at most 1: the points span 23 × 23 × 4, divided into 32 × 32 × 4
    /// cells. The first half of the curve is one half of the box (the
    /// split of the highest bit, in y), so that two contiguous blocks of
    /// the order meet in a plane.
    #[test]
    fn the_first_half_of_the_curve_is_half_of_the_box() {
        let mut points = Vec::new();
        for z in 0..5 {
            for y in 0..24 {
                for x in 0..24 {
                    points.push(Vector3::new(x as f64, y as f64, z as f64) + Vector3::repeat(0.5));
                }
            }
        }
        let keys = cell_morton_keys(&points, 1.0);
        let mut order: Vec<usize> = (0..points.len()).collect();
        order.sort_by_key(|&i| (keys[i], i));
        let (first, second) = order.split_at(points.len() / 2);
        // the box spans 0.5 … 23.5 in y: its middle is y = 12
        assert!(first.iter().all(|&i| points[i].y < 12.0));
        assert!(second.iter().all(|&i| points[i].y > 12.0));
    }
}
