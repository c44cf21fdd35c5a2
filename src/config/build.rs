//! Validation of an RVE config into a ready [`DemSystem`] and scenario.
//! Every error names the file, the key and what was expected.

use super::schema::*;
use crate::dem::boundary::load::AppliedLoad;
use crate::dem::boundary::wall::{Wall, WallMotion, DEFAULT_SERVO_GAIN};
use crate::dem::broadphase::NeighbourList;
use crate::dem::contact::PairContacts;
use crate::dem::material::{Damping, Material, PairLaw};
use crate::dem::packing::{random_orientations, random_spheres, GenerateSpec};
use crate::dem::particles::{ParticleSeed, Particles};
use crate::dem::scenario::Scenario;
use crate::dem::snapshot::StressOverrides;
use crate::dem::system::DemSystem;
use crate::error::{FexdemError, Result};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::path::Path;

/// Everything `fexdem rve` needs to run.
#[derive(Debug)]
pub struct RveSpec {
    pub system: DemSystem,
    pub scenario: Scenario,
    pub stress: StressOverrides,
    /// Steps between history rows and VTK frames.
    pub output_every: u64,
    pub vtk: bool,
    pub contact_history: bool,
    /// Rayleigh step of the smallest particle (s), for the report.
    pub rayleigh_step: f64,
}

/// Read and validate an RVE config file.
pub fn load_rve_config(path: &Path) -> Result<RveSpec> {
    let text = crate::io::read_to_string_capped(path, crate::io::MAX_TEXT_INPUT_BYTES)
        .map_err(|e| FexdemError::BadInput(e.to_string()))?;
    let base = path.parent().unwrap_or(Path::new("."));
    parse_rve_config(&text, &path.display().to_string(), base)
}

/// Parse and validate the text of an RVE config; `file` names it in errors
/// and relative paths (a packing file) are resolved against `base`.
pub fn parse_rve_config(text: &str, file: &str, base: &Path) -> Result<RveSpec> {
    let config: RveConfig =
        toml::from_str(text).map_err(|e| FexdemError::BadInput(format!("{file}: {e}")))?;
    build(config, file, base)
}

/// A bad-input error about `file`.
fn bad(file: &str, message: String) -> FexdemError {
    FexdemError::BadInput(format!("{file}: {message}"))
}

fn vector(a: [f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn positive(file: &str, key: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(bad(
            file,
            format!("`{key}` must be a positive number, got {value}"),
        ))
    }
}

fn finite3(file: &str, key: &str, a: [f64; 3]) -> Result<Vector3<f64>> {
    if a.iter().all(|c| c.is_finite()) {
        Ok(vector(a))
    } else {
        Err(bad(
            file,
            format!("`{key}` must be three finite numbers, got {a:?}"),
        ))
    }
}

fn damping_of(
    file: &str,
    key: &str,
    ratio: Option<f64>,
    restitution: Option<f64>,
) -> Result<Option<Damping>> {
    match (ratio, restitution) {
        (Some(_), Some(_)) => Err(bad(
            file,
            format!("{key}: give either `damping_ratio` or `restitution`, not both"),
        )),
        (Some(xi), None) if xi.is_finite() && xi >= 0.0 => Ok(Some(Damping::Ratio(xi))),
        (Some(xi), None) => Err(bad(
            file,
            format!("{key}: `damping_ratio` must be ≥ 0, got {xi}"),
        )),
        (None, Some(e)) if e > 0.0 && e <= 1.0 => Ok(Some(Damping::Restitution(e))),
        (None, Some(e)) => Err(bad(
            file,
            format!("{key}: `restitution` must be in (0, 1], got {e}"),
        )),
        (None, None) => Ok(None),
    }
}

fn materials(file: &str, sections: &[MaterialSection]) -> Result<Vec<Material>> {
    if sections.is_empty() {
        return Err(bad(
            file,
            "no [[material]] given; at least one is required".into(),
        ));
    }
    let mut out: Vec<Material> = Vec::new();
    for (k, m) in sections.iter().enumerate() {
        let key = format!("[[material]] {k} (`{}`)", m.name);
        if out.iter().any(|o| o.name == m.name) {
            return Err(bad(file, format!("{key}: duplicate material name")));
        }
        positive(file, &format!("{key}.young"), m.young)?;
        positive(file, &format!("{key}.density"), m.density)?;
        if !(m.poisson > -1.0 && m.poisson < 0.5) {
            return Err(bad(
                file,
                format!("{key}: `poisson` must be in (-1, 0.5), got {}", m.poisson),
            ));
        }
        let friction_ok = |f: f64| f.is_finite() && f >= 0.0;
        if !friction_ok(m.friction) || !m.wall_friction.is_none_or(friction_ok) {
            return Err(bad(
                file,
                format!("{key}: friction coefficients must be ≥ 0"),
            ));
        }
        let damping =
            damping_of(file, &key, m.damping_ratio, m.restitution)?.unwrap_or(Damping::Ratio(0.0));
        out.push(Material {
            name: m.name.clone(),
            young: m.young,
            poisson: m.poisson,
            density: m.density,
            friction: m.friction,
            wall_friction: m.wall_friction.unwrap_or(m.friction),
            damping,
        });
    }
    Ok(out)
}

fn material_index(file: &str, key: &str, materials: &[Material], name: &str) -> Result<usize> {
    materials
        .iter()
        .position(|m| m.name == name)
        .ok_or_else(|| {
            let known: Vec<&str> = materials.iter().map(|m| m.name.as_str()).collect();
            bad(
                file,
                format!("{key}: unknown material `{name}` (defined: {known:?})"),
            )
        })
}

fn build(mut config: RveConfig, file: &str, base: &Path) -> Result<RveSpec> {
    let first_cell_wall = match &config.cell {
        Some(cell) => super::cell::add_cell_walls(file, cell, &mut config.wall)?,
        None => None,
    };
    let materials = materials(file, &config.material)?;
    let n_materials = materials.len();
    let run = &config.run;
    let dt = positive(
        file,
        "[run] dt",
        run.dt
            .ok_or_else(|| bad(file, "[run] dt is required (s)".into()))?,
    )?;
    let seed = run.seed.unwrap_or(1);

    let mut particles = Particles::default();
    let mut used = vec![false; n_materials];
    let add = |p: &mut Particles,
               seed: ParticleSeed,
               semi_axes: Option<Vector3<f64>>,
               used: &mut Vec<bool>,
               key: &str|
     -> Result<()> {
        used[seed.material] = true;
        let density = materials[seed.material].density;
        p.push(&seed, semi_axes, density)
            .map_err(|e| bad(file, format!("{key}: {e}")))
    };
    if let Some(section) = &config.particles {
        match (&section.generate, &section.file) {
            (Some(_), Some(_)) => {
                return Err(bad(
                    file,
                    "[particles]: give either `generate` or `file`, not both".into(),
                ))
            }
            (Some(g), None) => {
                let key = "[particles] generate";
                let material =
                    material_index(file, &format!("{key}.material"), &materials, &g.material)?;
                let aspect = generated_aspect(file, key, g)?;
                positive(file, &format!("{key}.radius_min"), g.radius_min)?;
                positive(file, &format!("{key}.radius_max"), g.radius_max)?;
                if g.radius_max < g.radius_min {
                    return Err(bad(
                        file,
                        format!(
                            "{key}: radius_max {} < radius_min {}",
                            g.radius_max, g.radius_min
                        ),
                    ));
                }
                let (lower, upper) = box_of(file, &format!("{key}.box"), g.region)?;
                let spheres = random_spheres(&GenerateSpec {
                    count: g.n,
                    radius_min: g.radius_min,
                    radius_max: g.radius_max,
                    lower,
                    upper,
                    seed,
                })
                .map_err(|e| match e {
                    FexdemError::BadInput(m) => bad(file, m),
                    other => other,
                })?;
                let orientations = match aspect {
                    Some(_) => random_orientations(spheres.len(), seed),
                    None => vec![UnitQuaternion::identity(); spheres.len()],
                };
                for ((x, r), orientation) in spheres.into_iter().zip(orientations) {
                    add(
                        &mut particles,
                        ParticleSeed {
                            position: x,
                            radius: r,
                            orientation,
                            velocity: Vector3::zeros(),
                            angular_velocity: Vector3::zeros(),
                            material,
                            fixed: false,
                        },
                        aspect.map(|s| s * r),
                        &mut used,
                        key,
                    )?;
                }
            }
            (None, Some(csv)) => {
                let key = "[particles] material";
                let name = section.material.as_ref().ok_or_else(|| {
                    bad(
                        file,
                        format!("{key} is required with `file` (the material of the packing)"),
                    )
                })?;
                let material = material_index(file, key, &materials, name)?;
                let path = base.join(csv);
                let entries =
                    crate::io::packing_csv::read_packing(&path, material).map_err(|e| match e {
                        FexdemError::BadInput(m) => bad(file, format!("[particles] file: {m}")),
                        other => other,
                    })?;
                for (row, entry) in entries.into_iter().enumerate() {
                    add(
                        &mut particles,
                        entry.seed,
                        entry.semi_axes,
                        &mut used,
                        &format!("{}: particle {row}", path.display()),
                    )?;
                }
            }
            (None, None) => {
                return Err(bad(
                    file,
                    "[particles]: expected `generate = {...}` or `file = \"packing.csv\"`".into(),
                ))
            }
        }
    }
    for (k, p) in config.particle.iter().enumerate() {
        let key = format!("[[particle]] {k}");
        let material = material_index(file, &format!("{key}.material"), &materials, &p.material)?;
        let (radius, semi_axes) = match (p.radius, p.semi_axes) {
            (Some(_), Some(_)) => {
                return Err(bad(
                    file,
                    format!("{key}: give either `radius` (sphere) or `semi_axes` (ellipsoid), not both"),
                ))
            }
            (Some(r), None) => (positive(file, &format!("{key}.radius"), r)?, None),
            (None, Some(s)) => {
                let axes = finite3(file, &format!("{key}.semi_axes"), s)?;
                (axes.x, Some(axes))
            }
            (None, None) => {
                return Err(bad(
                    file,
                    format!("{key}: `radius` (sphere) or `semi_axes = [a, b, c]` (ellipsoid, a ≥ b ≥ c) is required"),
                ))
            }
        };
        let orientation = match p.orientation {
            None => UnitQuaternion::identity(),
            Some(q) => {
                let quaternion = Quaternion::new(q[0], q[1], q[2], q[3]);
                if quaternion.norm().partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
                    || !q.iter().all(|c| c.is_finite())
                {
                    return Err(bad(
                        file,
                        format!("{key}.orientation: expected a non-zero quaternion [w, x, y, z]"),
                    ));
                }
                UnitQuaternion::from_quaternion(quaternion)
            }
        };
        add(
            &mut particles,
            ParticleSeed {
                position: finite3(file, &format!("{key}.position"), p.position)?,
                radius,
                orientation,
                velocity: finite3(
                    file,
                    &format!("{key}.velocity"),
                    p.velocity.unwrap_or([0.0; 3]),
                )?,
                angular_velocity: finite3(
                    file,
                    &format!("{key}.angular_velocity"),
                    p.angular_velocity.unwrap_or([0.0; 3]),
                )?,
                material,
                fixed: p.fixed,
            },
            semi_axes,
            &mut used,
            &format!("{key}.semi_axes"),
        )?;
    }

    // Pair laws: a material with itself uses its own values; two different
    // materials that both occur among the particles need an [[interaction]].
    let mut explicit: Vec<Option<(f64, Damping)>> = vec![None; n_materials * n_materials];
    for (k, section) in config.interaction.iter().enumerate() {
        let key = format!("[[interaction]] {k}");
        let a = material_index(
            file,
            &format!("{key}.between"),
            &materials,
            &section.between[0],
        )?;
        let b = material_index(
            file,
            &format!("{key}.between"),
            &materials,
            &section.between[1],
        )?;
        let friction = section
            .friction
            .ok_or_else(|| bad(file, format!("{key}: `friction` is required")))?;
        let damping = damping_of(file, &key, section.damping_ratio, section.restitution)?
            .ok_or_else(|| {
                bad(
                    file,
                    format!("{key}: `restitution` or `damping_ratio` is required"),
                )
            })?;
        explicit[a * n_materials + b] = Some((friction, damping));
        explicit[b * n_materials + a] = Some((friction, damping));
    }
    let mut pair_laws = Vec::with_capacity(n_materials * n_materials);
    for a in 0..n_materials {
        for b in 0..n_materials {
            let (friction, damping) = match explicit[a * n_materials + b] {
                Some(given) => given,
                None if a == b => (materials[a].friction, materials[a].damping),
                None => {
                    if used[a] && used[b] {
                        return Err(bad(file, format!(
                            "particles of materials `{}` and `{}` may touch: an [[interaction]] with between = [\"{}\", \"{}\"] is required",
                            materials[a].name, materials[b].name, materials[a].name, materials[b].name
                        )));
                    }
                    (materials[a].friction, materials[a].damping)
                }
            };
            pair_laws.push(PairLaw::new(
                &materials[a],
                &materials[b],
                friction,
                damping,
            ));
        }
    }

    let mut walls = Vec::new();
    let mut wall_laws = Vec::new();
    for (k, w) in config.wall.iter().enumerate() {
        let key = format!("[[wall]] {k}");
        let material = material_index(file, &format!("{key}.material"), &materials, &w.material)?;
        let normal = finite3(file, &format!("{key}.normal"), w.normal)?;
        if normal.norm() < 1e-12 {
            return Err(bad(
                file,
                format!(
                    "{key}.normal: must be a non-zero vector pointing into the specimen, got {:?}",
                    w.normal
                ),
            ));
        }
        let motion = motion_of(file, &key, &w.motion)?;
        let mut wall = Wall::new(
            finite3(file, &format!("{key}.point"), w.point)?,
            normal,
            material,
            motion,
        );
        if let Some(f) = w.friction {
            if !(f.is_finite() && f >= 0.0) {
                return Err(bad(file, format!("{key}.friction must be ≥ 0, got {f}")));
            }
        }
        wall.friction = w.friction;
        if let Some(a) = w.area {
            positive(file, &format!("{key}.area"), a)?;
        }
        wall.area = w.area;
        if crate::dem::system::axis_of(&wall.normal).is_none() && wall.area.is_none() {
            return Err(bad(
                file,
                format!("{key}: a wall not normal to a coordinate axis needs `area` (m²)"),
            ));
        }
        for (m, pm) in materials.iter().enumerate() {
            let friction = wall.friction.unwrap_or(pm.wall_friction);
            let damping = explicit[m * n_materials + material]
                .map(|(_, d)| d)
                .unwrap_or(pm.damping);
            wall_laws.push(PairLaw::new(pm, &materials[material], friction, damping));
        }
        walls.push(wall);
    }

    let mut loads = Vec::new();
    for (k, l) in config.load.iter().enumerate() {
        let key = format!("[[load]] {k}");
        let force = finite3(file, &format!("{key}.force"), l.force)?;
        for &id in &l.ids {
            if id >= particles.len() {
                return Err(bad(
                    file,
                    format!(
                        "{key}.ids: particle {id} does not exist (there are {})",
                        particles.len()
                    ),
                ));
            }
            let offset = match l.point {
                Some(p) => finite3(file, &format!("{key}.point"), p)?,
                None if particles.is_sphere(id) => {
                    AppliedLoad::default_offset(&force, particles.radius[id])
                }
                // An ellipsoid: its surface point opposite the force, the
                // support point along −f (zero offset for a zero force).
                None => {
                    let pose = crate::dem::ellipsoid::EllipsoidPose::new(
                        particles.ellipsoid(id),
                        Vector3::zeros(),
                        particles.orientation[id],
                    );
                    match (-force).try_normalize(0.0) {
                        Some(u) => pose.support(&u),
                        None => Vector3::zeros(),
                    }
                }
            };
            loads.push(AppliedLoad {
                particle: id,
                force,
                offset,
            });
        }
    }
    if particles.is_empty() {
        return Err(bad(
            file,
            "no particles: give [particles] or [[particle]] entries".into(),
        ));
    }

    let gravity = match &config.gravity {
        Some(g) => finite3(file, "[gravity] g", g.g)?,
        None => Vector3::zeros(),
    };
    let background_damping = match &config.damping {
        Some(d) if d.alpha.is_finite() && d.alpha >= 0.0 => d.alpha,
        Some(d) => {
            return Err(bad(
                file,
                format!("[damping] alpha must be ≥ 0 (1/s), got {}", d.alpha),
            ))
        }
        None => 0.0,
    };
    let r_min = particles.min_radius();
    let r_max = particles.max_radius();
    let skin = match run.skin {
        Some(s) => positive(file, "[run] skin", s)?,
        None => 0.25 * r_min,
    };
    let domain = match run.domain {
        Some(d) => box_of(file, "[run] domain", d)?,
        None => default_domain(&particles, &walls),
    };
    let steps = match (run.steps, run.duration) {
        (Some(_), Some(_)) => {
            return Err(bad(
                file,
                "[run]: give either `steps` or `duration`, not both".into(),
            ))
        }
        (Some(s), None) => Some(s),
        (None, Some(d)) => Some((positive(file, "[run] duration", d)? / dt).round() as u64),
        (None, None) => None,
    };
    let scenario = match (&config.cell, config.scenario.kind.as_deref()) {
        (Some(cell), Some("strain_path")) => {
            let path = super::cell::strain_path(file, cell, first_cell_wall, &config.stage)?;
            super::cell::make_affine(&path.cell, &mut walls);
            Scenario::StrainPath(path)
        }
        (Some(_), _) => {
            return Err(bad(
                file,
                "[cell] is for [scenario] kind = \"strain_path\"".into(),
            ))
        }
        (None, _) if !config.stage.is_empty() => {
            return Err(bad(
                file,
                "[[stage]] needs [scenario] kind = \"strain_path\" and a [cell]".into(),
            ))
        }
        (None, _) => Scenario::from_section(file, &config.scenario, steps, &walls)?,
    };
    let output_every = config
        .output
        .every
        .or(run.output_every)
        .unwrap_or(1000)
        .max(1);
    let rayleigh_step = particles
        .material
        .iter()
        .zip(&particles.radius)
        .map(|(&m, &r)| crate::dem::timestep::rayleigh_step(&materials[m], r))
        .fold(f64::INFINITY, f64::min);
    let stress = StressOverrides {
        volume: match config.stress.volume {
            Some(v) => Some(positive(file, "[stress] volume", v)?),
            None => None,
        },
        origin: match config.stress.origin {
            Some(o) => Some(finite3(file, "[stress] origin", o)?),
            None => None,
        },
    };
    let _ = r_max;
    let mut system = DemSystem {
        particles,
        materials,
        pair_laws,
        wall_laws,
        walls,
        loads,
        gravity,
        background_damping,
        dt,
        force_dt: run.force_dt.unwrap_or(false),
        step: 0,
        time: 0.0,
        neighbours: NeighbourList::new(skin).sorting_every(run.sort_every.unwrap_or(0)),
        contacts: PairContacts::default(),
        wall_history: Vec::new(),
        wall_results: Vec::new(),
        wall_results_stale: false,
        wall_energy: Vec::new(),
        wall_touching: Vec::new(),
        near_walls: Default::default(),
        bodies: Vec::new(),
        gather_scratch: Default::default(),
        drift_pending: false,
        drifted_ahead: None,
        accelerations_stale: false,
        state_in_records: false,
        domain,
        energy_budget: 0.0,
        poses: Vec::new(),
        periodic: None,
        energy: Default::default(),
    };
    system.initialise();
    if let Scenario::StrainPath(path) = &scenario {
        super::cell::set_periodic(file, &path.cell, &mut system)?;
    }
    Ok(RveSpec {
        system,
        scenario,
        stress,
        output_every,
        vtk: config.output.vtk.unwrap_or(false),
        contact_history: config.output.contact_history.unwrap_or(false),
        rayleigh_step,
    })
}

/// The semi-axes per unit major semi-axis of generated ellipsoids,
/// `aspect / aspect[0]` (default the paper's 1 : 0.8 : 0.6), or `None` for
/// spheres.
fn generated_aspect(
    file: &str,
    key: &str,
    g: &crate::config::schema::GenerateSection,
) -> Result<Option<Vector3<f64>>> {
    match g.shape.as_deref() {
        None | Some("sphere") => {
            if g.aspect.is_some() {
                return Err(bad(
                    file,
                    format!("{key}.aspect: only for shape = \"ellipsoid\""),
                ));
            }
            Ok(None)
        }
        Some("ellipsoid") => {
            let a = g.aspect.unwrap_or([1.0, 0.8, 0.6]);
            let ordered =
                a.iter().all(|x| x.is_finite() && *x > 0.0) && a[0] >= a[1] && a[1] >= a[2];
            if !ordered {
                return Err(bad(
                    file,
                    format!("{key}.aspect: expected [1, b/a, c/a] with 1 ≥ b/a ≥ c/a > 0 (e.g. [1, 0.8, 0.6]), got {a:?}"),
                ));
            }
            Ok(Some(Vector3::new(1.0, a[1] / a[0], a[2] / a[0])))
        }
        Some(other) => Err(bad(
            file,
            format!("{key}.shape: unknown shape `{other}` (expected \"sphere\" or \"ellipsoid\")"),
        )),
    }
}

fn box_of(file: &str, key: &str, b: [f64; 6]) -> Result<(Vector3<f64>, Vector3<f64>)> {
    let lower = Vector3::new(b[0], b[1], b[2]);
    let upper = Vector3::new(b[3], b[4], b[5]);
    if !b.iter().all(|c| c.is_finite()) || (0..3).any(|k| upper[k] <= lower[k]) {
        return Err(bad(file, format!("`{key}` must be [x0, y0, z0, x1, y1, z1] with x1 > x0, y1 > y0, z1 > z0, got {b:?}")));
    }
    Ok((lower, upper))
}

/// The bounding box of particles and wall points, enlarged by ten times its
/// largest extent on every side.
fn default_domain(p: &Particles, walls: &[Wall]) -> (Vector3<f64>, Vector3<f64>) {
    let mut lower = Vector3::repeat(f64::INFINITY);
    let mut upper = Vector3::repeat(f64::NEG_INFINITY);
    for (x, r) in p.position.iter().zip(&p.radius) {
        // r: the bounding radius (a for an ellipsoid).
        lower = lower.inf(&(x - Vector3::repeat(*r)));
        upper = upper.sup(&(x + Vector3::repeat(*r)));
    }
    for w in walls {
        lower = lower.inf(&w.point);
        upper = upper.sup(&w.point);
    }
    let margin = 10.0 * (upper - lower).max().max(10.0 * p.max_radius());
    (
        lower - Vector3::repeat(margin),
        upper + Vector3::repeat(margin),
    )
}

fn motion_of(file: &str, key: &str, motion: &Option<MotionSection>) -> Result<WallMotion> {
    match motion {
        None => Ok(WallMotion::Fixed),
        Some(MotionSection::Named(name)) if name == "fixed" => Ok(WallMotion::Fixed),
        Some(MotionSection::Named(name)) => Err(bad(file, format!(
            "{key}.motion: unknown motion \"{name}\" (expected \"fixed\", {{ velocity = [vx, vy, vz] }} or {{ servo_stress = Pa, gain = .. }})"
        ))),
        Some(MotionSection::Table(t)) => match (t.velocity, t.servo_stress) {
            (Some(v), None) if t.gain.is_none() && t.max_velocity.is_none() => {
                Ok(WallMotion::Velocity(finite3(file, &format!("{key}.motion.velocity"), v)?))
            }
            (None, Some(stress)) => {
                if !(stress.is_finite() && stress >= 0.0) {
                    return Err(bad(file, format!("{key}.motion.servo_stress must be ≥ 0 (Pa, compressive), got {stress}")));
                }
                Ok(WallMotion::Servo {
                    stress,
                    gain: positive(file, &format!("{key}.motion.gain"), t.gain.unwrap_or(DEFAULT_SERVO_GAIN))?,
                    max_velocity: positive(file, &format!("{key}.motion.max_velocity"), t.max_velocity.unwrap_or(0.1))?,
                })
            }
            _ => Err(bad(file, format!(
                "{key}.motion: expected either {{ velocity = [vx, vy, vz] }} or {{ servo_stress = Pa, gain = .., max_velocity = .. }}"
            ))),
        },
    }
}
