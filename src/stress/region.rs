//! A sub-region of a state as an RVE of its own: the particles whose
//! centroids lie in an axis-aligned box, with the contacts that cross the
//! box boundary turned into external contacts.
//!
//! Rules (see [`restrict_to_region`]):
//! * particles with `min ≤ x_p ≤ max` (componentwise, inclusive) are kept
//!   and re-indexed in their original order;
//! * an internal contact with both particles inside stays internal; with one
//!   inside it becomes an [`ExternalContact`] with `source: Region` on the
//!   inside particle: its force is the force **on** that particle, its point
//!   the contact point (so Bagi's gap `l^e = x^e − x_p` is the half branch
//!   vector for equal spheres);
//! * wall and load contacts of inside particles stay;
//! * a wall is kept only if an inside particle touches it; kept walls are
//!   re-indexed, their `force` becomes the force of the inside particles on
//!   them, and their `area` the area of the wall plane inside the box;
//! * `volume` is the box volume and `origin` the box centre.

use nalgebra::Vector3;
use thiserror::Error;

use super::input::{ExternalContact, ExternalSource, StressInput, WallView};

/// Why a region cannot be cut.
#[derive(Debug, Error, PartialEq)]
pub enum RegionError {
    #[error("region: bounds must be finite, got min {min:?}, max {max:?}")]
    NotFinite { min: [f64; 3], max: [f64; 3] },
    #[error("region: min must be below max in every component, got min {min:?}, max {max:?} (axis {axis})")]
    Inverted {
        min: [f64; 3],
        max: [f64; 3],
        axis: usize,
    },
    #[error("region: no particle centroid lies inside min {min:?}, max {max:?}")]
    Empty { min: [f64; 3], max: [f64; 3] },
}

/// The sub-state of `input` inside the box `[min, max]` (m).
pub fn restrict_to_region(
    input: &StressInput,
    min: Vector3<f64>,
    max: Vector3<f64>,
) -> Result<StressInput, RegionError> {
    let (lo, hi) = ([min.x, min.y, min.z], [max.x, max.y, max.z]);
    if !(min.iter().chain(max.iter()).all(|x| x.is_finite())) {
        return Err(RegionError::NotFinite { min: lo, max: hi });
    }
    if let Some(axis) = (0..3).find(|&i| min[i] >= max[i]) {
        return Err(RegionError::Inverted {
            min: lo,
            max: hi,
            axis,
        });
    }
    let inside = |x: &Vector3<f64>| (0..3).all(|i| min[i] <= x[i] && x[i] <= max[i]);

    let mut new_index = vec![None; input.particles.len()];
    let mut particles = Vec::new();
    for (old, p) in input.particles.iter().enumerate() {
        if inside(&p.position) {
            new_index[old] = Some(particles.len());
            particles.push(p.clone());
        }
    }
    if particles.is_empty() {
        return Err(RegionError::Empty { min: lo, max: hi });
    }

    let mut internal = Vec::new();
    let mut external = Vec::new();
    for c in &input.internal {
        match (new_index[c.a], new_index[c.b]) {
            (Some(a), Some(b)) => {
                let mut kept = c.clone();
                (kept.a, kept.b) = (a, b);
                internal.push(kept);
            }
            (Some(a), None) => external.push(cut(a, c.force, c.point)),
            (None, Some(b)) => external.push(cut(b, -c.force, c.point)),
            (None, None) => {}
        }
    }

    let mut new_wall = vec![None; input.walls.len()];
    let mut walls: Vec<WallView> = Vec::new();
    for e in &input.external {
        let Some(particle) = new_index[e.particle] else {
            continue;
        };
        let source = match e.source {
            ExternalSource::Wall(old) => {
                let k = *new_wall[old].get_or_insert_with(|| {
                    let w = &input.walls[old];
                    walls.push(WallView {
                        point: w.point,
                        normal: w.normal,
                        area: plane_area_in_box(&w.point, &w.normal, &min, &max),
                        force: Vector3::zeros(),
                    });
                    walls.len() - 1
                });
                walls[k].force -= e.force; // reaction: force on the wall
                ExternalSource::Wall(k)
            }
            other => other,
        };
        external.push(ExternalContact {
            particle,
            force: e.force,
            point: e.point,
            source,
        });
    }

    let size = max - min;
    Ok(StressInput {
        time: input.time,
        step: input.step,
        particles,
        internal,
        external,
        walls,
        volume: size.x * size.y * size.z,
        origin: (min + max) * 0.5,
        gravity: input.gravity,
    })
}

fn cut(particle: usize, force: Vector3<f64>, point: Vector3<f64>) -> ExternalContact {
    ExternalContact {
        particle,
        force,
        point,
        source: ExternalSource::Region,
    }
}

/// Area (m^2) of the polygon in which the plane through `point` with unit
/// `normal` cuts the box `[min, max]`; 0 when they do not meet.
///
/// The polygon's vertices are the plane's crossings of the 12 box edges
/// (box corners on the plane count, duplicates merged); sorted by angle
/// about their centroid, the shoelace sum gives the area.
pub fn plane_area_in_box(
    point: &Vector3<f64>,
    normal: &Vector3<f64>,
    min: &Vector3<f64>,
    max: &Vector3<f64>,
) -> f64 {
    let n = normal.normalize();
    let tol = 1e-12 * (max - min).norm();
    let corner = |k: usize| {
        Vector3::new(
            if k & 1 == 0 { min.x } else { max.x },
            if k & 2 == 0 { min.y } else { max.y },
            if k & 4 == 0 { min.z } else { max.z },
        )
    };
    let mut vertices: Vec<Vector3<f64>> = Vec::with_capacity(12);
    let mut add = |v: Vector3<f64>| {
        if vertices.iter().all(|u| (u - v).norm() > tol) {
            vertices.push(v);
        }
    };
    for a in 0..8usize {
        for bit in [1usize, 2, 4] {
            let b = a | bit;
            if b == a {
                continue;
            }
            let (va, vb) = (corner(a), corner(b));
            let (da, db) = (n.dot(&(va - point)), n.dot(&(vb - point)));
            if da.abs() <= tol {
                add(va);
            }
            if db.abs() <= tol {
                add(vb);
            }
            if (da > tol && db < -tol) || (da < -tol && db > tol) {
                add(va + (vb - va) * (da / (da - db)));
            }
        }
    }
    if vertices.len() < 3 {
        return 0.0;
    }
    let centroid = vertices.iter().sum::<Vector3<f64>>() / vertices.len() as f64;
    let u = (vertices[0] - centroid).normalize();
    let w = n.cross(&u);
    let angle = |v: &Vector3<f64>| (v - centroid).dot(&w).atan2((v - centroid).dot(&u));
    vertices.sort_by(|p, q| angle(p).total_cmp(&angle(q)));
    let m = vertices.len();
    let twice_area: f64 = (0..m)
        .map(|i| {
            let (p, q) = (vertices[i] - centroid, vertices[(i + 1) % m] - centroid);
            n.dot(&p.cross(&q))
        })
        .sum();
    0.5 * twice_area.abs()
}
