//! `fexdem bench [--shape sphere] [--n N] [--steps S] [--input packing.csv]
//! [--export packing.csv] [--json] [--threads N]`
//!
//! Times the engine on a settled dense bed of polydisperse quartz spheres
//! (the paper's Table 2 material, r = 1–2.5 mm, restitution 0.5, μ = 0.5
//! between particles and against the walls), in a box with a floor and four
//! side walls, under gravity, dt = 5e-7 s, starting from rest without
//! contact history — the set-up of `shared/PEERS.md`, so that LAMMPS and
//! LIGGGHTS can run the same packing.

use crate::dem::boundary::wall::{Wall, WallMotion};
use crate::dem::material::{Damping, Material};
use crate::dem::packing::{random_spheres, GenerateSpec};
use crate::dem::particles::{ParticleSeed, Particles};
use crate::dem::system::DemSystem;
use crate::error::{FexdemError, Result};
use crate::io::packing_csv::{packing_text, read_packing};
use crate::io::run_output::write_file;
use clap::Args;
use nalgebra::{UnitQuaternion, Vector3};
use std::path::PathBuf;
use std::time::Instant;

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
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Seed of the generated bed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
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
    if args.shape != "sphere" {
        return Err(FexdemError::BadInput(format!(
            "--shape {}: only \"sphere\" is available yet",
            args.shape
        )));
    }
    super::with_threads(args.threads, || bench(args))?
}

fn bench(args: &BenchArgs) -> Result<()> {
    let spheres: Vec<(Vector3<f64>, f64)> = match &args.input {
        Some(path) => read_packing(path, 0)?
            .into_iter()
            .map(|s| (s.position, s.radius))
            .collect(),
        None => {
            if !args.json {
                eprintln!("fexdem bench: settling a bed of {} spheres ...", args.n);
            }
            settled_bed(args.n, args.seed)?
        }
    };
    let mut system = bed_system(&spheres);
    if let Some(path) = &args.export {
        write_file(path, &packing_text(&system.particles))?;
    }
    system.reset_motion();
    let threads = rayon::current_num_threads();
    let start = Instant::now();
    for _ in 0..args.steps {
        system.step()?;
    }
    let wall_s = start.elapsed().as_secs_f64();
    let n = system.particles.len();
    let rate = n as f64 * args.steps as f64 / wall_s / threads as f64;
    let coordination = 2.0 * system.contacts.touching() as f64 / n as f64;
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "shape": args.shape, "n": n, "steps": args.steps, "threads": threads,
                "wall_s": wall_s, "particle_steps_per_second_per_core": rate,
                "coordination": coordination,
                "neighbour_builds": system.neighbours.builds,
            })
        );
    } else {
        println!(
            "{} {} spheres x {} steps on {} thread(s): {:.3} s, {:.3e} particle-steps/s/core, coordination {:.2}, {} neighbour-list builds",
            args.shape, n, args.steps, threads, wall_s, rate, coordination, system.neighbours.builds
        );
    }
    Ok(())
}

/// The box walls of a bed: floor z = 0 and four side walls around the
/// particles' horizontal extent (no top), all of quartz.
fn bed_walls(spheres: &[(Vector3<f64>, f64)]) -> Vec<Wall> {
    let mut lower = Vector3::repeat(f64::INFINITY);
    let mut upper = Vector3::repeat(f64::NEG_INFINITY);
    for (x, r) in spheres {
        lower = lower.inf(&(x - Vector3::repeat(*r)));
        upper = upper.sup(&(x + Vector3::repeat(*r)));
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

/// The bench system of a packing: walls, gravity, no background damping.
pub fn bed_system(spheres: &[(Vector3<f64>, f64)]) -> DemSystem {
    let material = quartz();
    let mut particles = Particles::default();
    for (x, r) in spheres {
        particles.push_sphere(
            &ParticleSeed {
                position: *x,
                radius: *r,
                orientation: UnitQuaternion::identity(),
                velocity: Vector3::zeros(),
                angular_velocity: Vector3::zeros(),
                material: 0,
                fixed: false,
            },
            material.density,
        );
    }
    let walls = bed_walls(spheres);
    let mut system = DemSystem::new(particles, vec![material], walls, BENCH_DT);
    system.gravity = Vector3::new(0.0, 0.0, -9.81);
    system
}

/// Generate and settle a dense bed of `n` spheres (r = 1–2.5 mm).
///
/// Random sequential addition at solid fraction ≈ 0.3 in a box of height
/// 0.6 L, then a fast settle under 50 g with background damping α = 200/s,
/// then a relaxation under 1 g until the unbalanced force ratio is below
/// 1e-3: a packing at rest under its own weight.
pub fn settled_bed(n: usize, seed: u64) -> Result<Vec<(Vector3<f64>, f64)>> {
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
    let mut system = bed_system(&spheres);
    system.background_damping = 200.0;
    system.gravity = Vector3::new(0.0, 0.0, -50.0 * 9.81);
    settle(&mut system, 1e-2, 200_000)?;
    system.gravity = Vector3::new(0.0, 0.0, -9.81);
    settle(&mut system, 1e-3, 100_000)?;
    let p = &system.particles;
    Ok((0..p.len()).map(|i| (p.position[i], p.radius[i])).collect())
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
