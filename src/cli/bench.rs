//! `fexdem bench [--shape sphere|ellipsoid] [--n N] [--steps S] [--input packing.csv]
//! [--export packing.csv] [--sphere-input packing.csv] [--sphere-export packing.csv]
//! [--json] [--threads N] [--shuffle] [--sort-every K]`
//!
//! Times the engine on a settled dense bed of polydisperse quartz spheres
//! (the paper's Table 2 material, r = 1–2.5 mm, restitution 0.5, μ = 0.5
//! between particles and against the walls), in a box with a floor and four
//! side walls, under gravity, dt = 5e-7 s, starting from rest without
//! contact history — the set-up of `shared/PEERS.md`, so that LAMMPS and
//! LIGGGHTS can run the same packing.
//!
//! `--shape ellipsoid`: the same bed with tri-axial ellipsoids of aspect
//! 1 : 0.8 : 0.6, major semi-axis a = 1–2.5 mm, random orientations,
//! generated in their bounding spheres and settled the same way. The sphere
//! bed of the same n and seed is then settled too and both are timed one
//! right after the other, so that the reported cost ratio (ellipsoid /
//! sphere time per particle-step, the target ≤ 5) is measured under
//! the same machine load. `--sphere-input` / `--sphere-export` read / write
//! that reference bed (with `--input` / `--export` for the ellipsoid bed,
//! a re-timing skips both settlings).
//!
//! `--shuffle` lists the bed's particles in a random order (of `--seed`)
//! before timing, as a packing written by a code that does not sort
//! arrives; `--sort-every K` times the engine re-sorting the particles
//! along the Morton curve before every K-th neighbour-list build, the
//! first included (`[run] sort_every`). The generated beds are stored in
//! Morton order already.

use crate::dem::boundary::wall::{Wall, WallMotion};
use crate::dem::material::{Damping, Material};
use crate::dem::packing::{random_orientations, random_spheres, GenerateSpec};
use crate::dem::particles::{ParticleSeed, Particles};
use crate::dem::system::DemSystem;
use crate::error::{FexdemError, Result};
use crate::io::packing_csv::{packing_text, read_packing, PackingEntry};
use crate::io::run_output::write_file;
use clap::Args;
use nalgebra::{UnitQuaternion, Vector3};
use std::path::PathBuf;
use std::time::Instant;

/// Semi-axes per unit major semi-axis of the ellipsoid bench, the paper's.
pub const BENCH_ASPECT: [f64; 3] = [1.0, 0.8, 0.6];

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Particle shape.
    #[arg(long, default_value = "sphere")]
    pub shape: String,
    /// Number of particles of the generated bed.
    #[arg(long, default_value_t = 8000)]
    pub n: usize,
    /// Timed steps.
    #[arg(long, default_value_t = 2000)]
    pub steps: u64,
    /// Time this packing (x,y,z,r CSV) instead of generating one.
    #[arg(long)]
    pub input: Option<PathBuf>,
    /// Write the settled packing that is timed.
    #[arg(long)]
    pub export: Option<PathBuf>,
    /// `--shape ellipsoid`: time this sphere packing as the reference
    /// instead of generating and settling one.
    #[arg(long)]
    pub sphere_input: Option<PathBuf>,
    /// `--shape ellipsoid`: write the settled reference sphere packing.
    #[arg(long)]
    pub sphere_export: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Seed of the generated bed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// List the particles in a random order before timing.
    #[arg(long)]
    pub shuffle: bool,
    /// Re-sort the particles along the Morton curve before every K-th
    /// neighbour-list build, the first included (0: never).
    #[arg(long, default_value_t = 0)]
    pub sort_every: u64,
}

/// Time step of the benchmark (s), the paper's.
pub const BENCH_DT: f64 = 5.0e-7;

/// The paper's quartz (Table 2) with restitution 0.5.
pub fn quartz() -> Material {
    Material {
        name: "quartz".into(),
        young: 4.5e10,
        poisson: 0.25,
        density: 2650.0,
        friction: 0.5,
        wall_friction: 0.5,
        damping: Damping::Restitution(0.5),
    }
}

pub fn run(args: &BenchArgs) -> Result<()> {
    let aspect = match args.shape.as_str() {
        "sphere" => None,
        "ellipsoid" => Some(Vector3::from(BENCH_ASPECT)),
        other => {
            return Err(FexdemError::BadInput(format!(
                "--shape {other}: expected \"sphere\" or \"ellipsoid\""
            )))
        }
    };
    super::with_threads(args.threads, || bench(args, aspect))?
}

/// One timed run.
struct Timing {
    n: usize,
    wall_s: f64,
    rate: f64,
    coordination: f64,
    builds: u64,
    /// Candidate pairs of the neighbour list at the end.
    pairs: usize,
}

fn bench(args: &BenchArgs, aspect: Option<Vector3<f64>>) -> Result<()> {
    let mut bed = match &args.input {
        Some(path) => read_packing(path, 0)?,
        None => {
            if !args.json {
                eprintln!(
                    "fexdem bench: settling a bed of {} {}s ...",
                    args.n, args.shape
                );
            }
            settled_bed(args.n, args.seed, aspect)?
        }
    };
    if args.shuffle {
        shuffle(&mut bed, args.seed);
    }
    let mut system = bed_system(&bed)?;
    system.neighbours.sort_every = args.sort_every;
    if let Some(path) = &args.export {
        write_file(path, &packing_text(&system.particles))?;
    }
    // The reference sphere bed of an ellipsoid bench, settled before timing.
    let mut reference = match (aspect, &args.sphere_input) {
        (Some(_), Some(path)) => Some(bed_system(&read_packing(path, 0)?)?),
        (Some(_), None) => {
            if !args.json {
                eprintln!(
                    "fexdem bench: settling the reference bed of {} spheres ...",
                    args.n
                );
            }
            Some(bed_system(&settled_bed(args.n, args.seed, None)?)?)
        }
        (None, _) => None,
    };
    if let (Some(spheres), Some(path)) = (&reference, &args.sphere_export) {
        write_file(path, &packing_text(&spheres.particles))?;
    }
    let timing = time_steps(&mut system, args.steps)?;
    let reference = match reference.as_mut() {
        Some(spheres) => Some(time_steps(spheres, args.steps)?),
        None => None,
    };
    let threads = rayon::current_num_threads();
    let ratio = reference.as_ref().map(|r| r.rate / timing.rate);
    if args.json {
        let mut out = serde_json::json!({
            "shape": args.shape, "n": timing.n, "steps": args.steps, "threads": threads,
            "wall_s": timing.wall_s, "particle_steps_per_second_per_core": timing.rate,
            "coordination": timing.coordination,
            "neighbour_builds": timing.builds,
            "candidate_pairs": timing.pairs,
            "shuffled": args.shuffle, "sort_every": args.sort_every,
        });
        if let Some(r) = &reference {
            out["sphere"] = serde_json::json!({
                "n": r.n, "wall_s": r.wall_s, "particle_steps_per_second_per_core": r.rate,
                "coordination": r.coordination, "neighbour_builds": r.builds,
            });
            out["cost_ratio_to_sphere"] = serde_json::json!(ratio);
        }
        println!("{out}");
    } else {
        let report = |shape: &str, t: &Timing| {
            println!(
                "{shape} {} particles x {} steps on {threads} thread(s): {:.3} s, {:.3e} particle-steps/s/core, coordination {:.2}, {} neighbour-list builds",
                t.n, args.steps, t.wall_s, t.rate, t.coordination, t.builds
            )
        };
        report(&args.shape, &timing);
        if let (Some(r), Some(ratio)) = (&reference, ratio) {
            report("sphere", r);
            println!("cost per particle-step, ellipsoid / sphere: {ratio:.2} (target <= 5)");
        }
    }
    Ok(())
}

/// Time `steps` steps from rest without contact history.
fn time_steps(system: &mut DemSystem, steps: u64) -> Result<Timing> {
    system.reset_motion();
    let threads = rayon::current_num_threads();
    let start = Instant::now();
    // (the bench reads no contact result, only the touching flags; on
    // several threads the others wait busily between the step's parallel
    // phases instead of falling asleep: `dem::workers`)
    crate::dem::workers::keep_awake(|| system.steps_without_pair_results(steps))?;
    let wall_s = start.elapsed().as_secs_f64();
    let n = system.particles.len();
    Ok(Timing {
        n,
        wall_s,
        rate: n as f64 * steps as f64 / wall_s / threads as f64,
        coordination: 2.0 * system.contacts.touching() as f64 / n as f64,
        builds: system.neighbours.builds,
        pairs: system.neighbours.len(),
    })
}

/// The box walls of a bed: floor z = 0 and four side walls around the
/// particles' horizontal extent (no top), all of quartz.
fn bed_walls(particles: &Particles) -> Vec<Wall> {
    let mut lower = Vector3::repeat(f64::INFINITY);
    let mut upper = Vector3::repeat(f64::NEG_INFINITY);
    for i in 0..particles.len() {
        let half = particles.half_extent(i);
        lower = lower.inf(&(particles.position[i] - half));
        upper = upper.sup(&(particles.position[i] + half));
    }
    let wall =
        |point: Vector3<f64>, normal: Vector3<f64>| Wall::new(point, normal, 0, WallMotion::Fixed);
    vec![
        wall(Vector3::new(0.0, 0.0, lower.z.min(0.0)), Vector3::z()),
        wall(Vector3::new(lower.x, 0.0, 0.0), Vector3::x()),
        wall(Vector3::new(upper.x, 0.0, 0.0), -Vector3::x()),
        wall(Vector3::new(0.0, lower.y, 0.0), Vector3::y()),
        wall(Vector3::new(0.0, upper.y, 0.0), -Vector3::y()),
    ]
}

/// Put the entries in a random order of `seed` (Fisher–Yates).
fn shuffle(bed: &mut [PackingEntry], seed: u64) {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    for k in (1..bed.len()).rev() {
        bed.swap(k, rng.random_range(0..=k));
    }
}

/// The bench system of a packing: walls, gravity, no background damping.
pub fn bed_system(bed: &[PackingEntry]) -> Result<DemSystem> {
    let material = quartz();
    let mut particles = Particles::default();
    for (k, entry) in bed.iter().enumerate() {
        let mut seed = entry.seed.clone();
        seed.material = 0;
        particles
            .push(&seed, entry.semi_axes, material.density)
            .map_err(|e| FexdemError::BadInput(format!("bench packing, particle {k}: {e}")))?;
    }
    let walls = bed_walls(&particles);
    let mut system = DemSystem::new(particles, vec![material], walls, BENCH_DT);
    system.gravity = Vector3::new(0.0, 0.0, -9.81);
    // the peers compute no energy audit either
    system.energy.disabled = true;
    Ok(system)
}

/// Generate and settle a dense bed of `n` spheres (r = 1–2.5 mm), or of
/// ellipsoids with semi-axes `a · aspect` (a = 1–2.5 mm) in random
/// orientations.
///
/// Random sequential addition of the (bounding) spheres at solid fraction
/// ≈ 0.3 in a box of height 0.6 L, then a fast settle under 50 g with
/// background damping α = 200/s, then a relaxation under 1 g until the
/// unbalanced force ratio is below 1e-3: a packing at rest under its own
/// weight.
pub fn settled_bed(n: usize, seed: u64, aspect: Option<Vector3<f64>>) -> Result<Vec<PackingEntry>> {
    // Mean sphere volume for radii uniform in [a, b]: 4/3 π E[r³],
    // E[r³] = (b⁴ − a⁴) / (4 (b − a)).
    let (a, b) = (1.0e-3_f64, 2.5e-3_f64);
    let mean_cube = (b.powi(4) - a.powi(4)) / (4.0 * (b - a));
    let solid = n as f64 * 4.0 / 3.0 * std::f64::consts::PI * mean_cube;
    let side = (solid / (0.3 * 0.6)).cbrt();
    let spheres = random_spheres(&GenerateSpec {
        count: n,
        radius_min: a,
        radius_max: b,
        lower: Vector3::zeros(),
        upper: Vector3::new(side, side, 0.6 * side),
        seed,
    })?;
    let orientations = match aspect {
        Some(_) => random_orientations(n, seed),
        None => vec![UnitQuaternion::identity(); n],
    };
    let bed: Vec<PackingEntry> = spheres
        .into_iter()
        .zip(orientations)
        .map(|((x, r), orientation)| PackingEntry {
            seed: ParticleSeed {
                position: x,
                radius: r,
                orientation,
                velocity: Vector3::zeros(),
                angular_velocity: Vector3::zeros(),
                material: 0,
                fixed: false,
            },
            semi_axes: aspect.map(|s| s * r),
        })
        .collect();
    let mut system = bed_system(&bed)?;
    system.background_damping = 200.0;
    system.gravity = Vector3::new(0.0, 0.0, -50.0 * 9.81);
    settle(&mut system, 1e-2, 200_000)?;
    system.gravity = Vector3::new(0.0, 0.0, -9.81);
    settle(&mut system, 1e-3, 100_000)?;
    let p = &system.particles;
    let storage = p.storage_of_id();
    Ok(bed
        .into_iter()
        .zip(storage)
        .map(|(mut entry, i)| {
            entry.seed.position = p.position[i];
            entry.seed.orientation = p.orientation[i];
            entry
        })
        .collect())
}

/// Step until the unbalanced force ratio is below `ratio` (checked every
/// 500 steps) or `max_steps`.
fn settle(system: &mut DemSystem, ratio: f64, max_steps: u64) -> Result<()> {
    for n in 1..=max_steps {
        system.step()?;
        if n % 500 == 0 && system.unbalanced_force_ratio().is_some_and(|r| r < ratio) {
            break;
        }
    }
    Ok(())
}
