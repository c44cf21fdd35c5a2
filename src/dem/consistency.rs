//! Consistency of a DEM state that did not come from this engine's own
//! set-up: a decoded checkpoint. The checksum of a checkpoint catches a
//! damaged file, but a file written by something else (or forged) can
//! carry a well-formed encoding of an impossible state — arrays of
//! different lengths, a pair naming particle 10⁹, a NaN mass, a cell with
//! zero volume — on which the engine would index out of bounds, divide by
//! zero or loop. [`check_consistency`] refuses such a state with the first
//! violation it finds, before any step runs.

use super::system::DemSystem;
use nalgebra::Vector3;

/// Coordinates beyond this magnitude (m) are refused: the broad phase's
/// grid over the bounding box must stay finite.
const MAX_COORDINATE: f64 = 1e12;

/// Check the invariants the engine relies on (module doc). `Err` says
/// which one fails.
pub fn check_consistency(s: &DemSystem) -> Result<(), String> {
    check_particles(s)?;
    check_laws(s)?;
    check_walls_and_loads(s)?;
    check_pairs(s)?;
    check_run(s)?;
    Ok(())
}

fn finite(v: &Vector3<f64>) -> bool {
    v.iter().all(|c| c.is_finite())
}

/// Finite and > 0 (false for NaN).
fn positive(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

/// Finite and ≥ 0 (false for NaN).
fn non_negative(x: f64) -> bool {
    x.is_finite() && x >= 0.0
}

fn in_range(v: &Vector3<f64>) -> bool {
    v.iter().all(|c| c.abs() <= MAX_COORDINATE)
}

fn check_particles(s: &DemSystem) -> Result<(), String> {
    let p = &s.particles;
    let n = p.len();
    let lengths = [
        ("orientation", p.orientation.len()),
        ("velocity", p.velocity.len()),
        ("angular_velocity", p.angular_velocity.len()),
        ("force", p.force.len()),
        ("torque", p.torque.len()),
        ("acceleration", p.acceleration.len()),
        ("angular_acceleration", p.angular_acceleration.len()),
        ("radius", p.radius.len()),
        ("semi_axes", p.semi_axes.len()),
        ("shape", p.shape.len()),
        ("mass", p.mass.len()),
        ("inertia", p.inertia.len()),
        ("material", p.material.len()),
        ("fixed", p.fixed.len()),
        ("id", p.id.len()),
    ];
    if let Some((name, len)) = lengths.iter().find(|(_, len)| *len != n) {
        return Err(format!(
            "{n} particle positions but {len} entries of {name}"
        ));
    }
    let mut seen = vec![false; n];
    for &id in &p.id {
        match seen.get_mut(id as usize) {
            Some(seen) if !*seen => *seen = true,
            _ => {
                return Err(format!(
                    "particle id {id} is repeated or not below the {n} particles (the ids must be 0..{n} in some order)"
                ))
            }
        }
    }
    let n_materials = s.materials.len();
    for i in 0..n {
        let bad = |what: &str| Err(format!("particle {}: {what}", p.id[i]));
        if !in_range(&p.position[i]) || !finite(&p.position[i]) {
            return bad("position not finite or beyond 1e12 m");
        }
        if !finite(&p.velocity[i]) || !finite(&p.angular_velocity[i]) {
            return bad("velocity not finite");
        }
        if !p.orientation[i].coords.iter().all(|c| c.is_finite()) {
            return bad("orientation not finite");
        }
        if !positive(p.radius[i]) || !positive(p.mass[i]) {
            return bad("radius and mass must be finite and > 0");
        }
        if !p.semi_axes[i]
            .iter()
            .all(|&a| positive(a) && a <= p.radius[i] * (1.0 + 1e-9))
            || !p.inertia[i].iter().all(|&x| positive(x))
        {
            return bad(
                "semi-axes and inertia must be finite, > 0, semi-axes ≤ the bounding radius",
            );
        }
        if p.material[i] >= n_materials {
            return bad(&format!(
                "material {} but only {n_materials} materials",
                p.material[i]
            ));
        }
    }
    Ok(())
}

fn check_laws(s: &DemSystem) -> Result<(), String> {
    let m = s.materials.len();
    if s.pair_laws.len() != m * m {
        return Err(format!(
            "{m} materials need {} particle–particle laws, found {}",
            m * m,
            s.pair_laws.len()
        ));
    }
    if s.wall_laws.len() != s.walls.len() * m {
        return Err(format!(
            "{} walls × {m} materials need {} particle–wall laws, found {}",
            s.walls.len(),
            s.walls.len() * m,
            s.wall_laws.len()
        ));
    }
    for (k, law) in s.pair_laws.iter().chain(&s.wall_laws).enumerate() {
        let ok = law.effective_young.is_finite()
            && law.effective_young > 0.0
            && law.effective_shear.is_finite()
            && law.effective_shear > 0.0
            && [
                law.friction,
                law.normal_damping_ratio,
                law.tangential_damping_ratio,
            ]
            .iter()
            .all(|x| non_negative(*x));
        if !ok {
            return Err(format!(
                "contact law {k}: moduli must be finite and > 0, friction and damping finite and ≥ 0"
            ));
        }
    }
    Ok(())
}

fn check_walls_and_loads(s: &DemSystem) -> Result<(), String> {
    let m = s.materials.len();
    for (w, wall) in s.walls.iter().enumerate() {
        let unit = (wall.normal.norm() - 1.0).abs() < 1e-6;
        if !finite(&wall.point) || !in_range(&wall.point) || !unit || !finite(&wall.velocity) {
            return Err(format!(
                "wall {w}: point and velocity must be finite, the normal a unit vector"
            ));
        }
        if wall.material >= m {
            return Err(format!("wall {w}: material {} of {m}", wall.material));
        }
    }
    let slots = s.particles.len() * s.walls.len();
    if s.wall_history.len() != slots || s.wall_results.len() != slots {
        return Err(format!(
            "{slots} particle–wall slots expected, found {} histories and {} results",
            s.wall_history.len(),
            s.wall_results.len()
        ));
    }
    for (k, load) in s.loads.iter().enumerate() {
        if load.particle >= s.particles.len() || !finite(&load.force) || !finite(&load.offset) {
            return Err(format!(
                "load {k}: particle {} of {}, force and offset must be finite",
                // (by id, as every message, when the index is in range)
                s.particles
                    .id
                    .get(load.particle)
                    .map_or(load.particle, |&id| id as usize),
                s.particles.len()
            ));
        }
    }
    Ok(())
}

fn check_pairs(s: &DemSystem) -> Result<(), String> {
    let list = &s.neighbours;
    let n = s.particles.len();
    let pairs = list.pair_i.len();
    if list.pair_j.len() != pairs {
        return Err(format!(
            "neighbour list: {pairs} first and {} second particles",
            list.pair_j.len()
        ));
    }
    let periodic_shifts = if s.periodic.is_some() { pairs } else { 0 };
    if list.pair_shift.len() != periodic_shifts {
        return Err(format!(
            "neighbour list: {pairs} pairs but {} image shifts",
            list.pair_shift.len()
        ));
    }
    let mut previous: Option<(u32, u32)> = None;
    for (&i, &j) in list.pair_i.iter().zip(&list.pair_j) {
        if i >= j || j as usize >= n || previous.is_some_and(|p| p >= (i, j)) {
            return Err(format!(
                "neighbour list: pair ({i}, {j}) is not i < j < {n} in increasing order"
            ));
        }
        previous = Some((i, j));
    }
    if list
        .pair_shift
        .iter()
        .any(|shift| shift.iter().any(|c| c.abs() > 1))
    {
        return Err("neighbour list: an image shift beyond the neighbouring cells".into());
    }
    if !positive(list.skin) {
        return Err(format!(
            "neighbour list: skin {} must be finite and > 0",
            list.skin
        ));
    }
    let c = &s.contacts;
    if c.history.len() != pairs || c.result.len() != pairs {
        return Err(format!(
            "{pairs} pairs but {} histories and {} results",
            c.history.len(),
            c.result.len()
        ));
    }
    if !c.warm_normal.is_empty() && c.warm_normal.len() != pairs {
        return Err(format!(
            "{pairs} pairs but {} warm-start normals",
            c.warm_normal.len()
        ));
    }
    let history_finite = c.history.iter().chain(&s.wall_history).all(finite);
    let results_finite = c
        .result
        .iter()
        .chain(&s.wall_results)
        .all(|r| non_negative(r.overlap) && finite(&r.force) && finite(&r.point));
    if !history_finite || !results_finite {
        return Err("contact histories and results must be finite".into());
    }
    Ok(())
}

fn check_run(s: &DemSystem) -> Result<(), String> {
    if !positive(s.dt) || !s.time.is_finite() {
        return Err(format!("time step {} must be finite and > 0", s.dt));
    }
    if !finite(&s.gravity) || !non_negative(s.background_damping) {
        return Err("gravity and background damping must be finite (damping ≥ 0)".into());
    }
    let (lower, upper) = s.domain;
    if !finite(&lower) || !finite(&upper) || (0..3).any(|k| lower[k] >= upper[k]) {
        return Err("the domain box must be finite with lower < upper".into());
    }
    if !s.poses.is_empty() && s.poses.len() != s.particles.len() {
        return Err(format!(
            "{} particles but {} poses",
            s.particles.len(),
            s.poses.len()
        ));
    }
    if let Some(cell) = &s.periodic {
        let h = &cell.h;
        let volume = h.determinant();
        if !h.iter().all(|c| c.is_finite())
            || !positive(volume)
            || !finite(&cell.origin)
            || !cell.velocity_gradient.iter().all(|c| c.is_finite())
        {
            return Err("periodic cell: h must be finite with det h > 0, L finite".into());
        }
        let r_max = s.particles.radius.iter().cloned().fold(0.0, f64::max);
        cell.check_thickness(2.0 * r_max + s.neighbours.skin)?;
    }
    Ok(())
}
