//! The per-stage particle friction of `[[stage]] friction = μ`
//! (`rve::strain_path`): a sliding pair's tangential force sits on the
//! Coulomb limit |F_t| = μ F_n of the friction in force, before and after
//! the change, and the config key is parsed and validated.

mod common_rve;

use common_rve::quartz;
use fexdem::dem::particles::{ParticleSeed, Particles};
use fexdem::dem::scenario::Scenario;
use fexdem::dem::system::DemSystem;
use fexdem::rve::strain_path::Stage;
use fexdem::rve::StrainControl;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

const R: f64 = 1.0e-3;

/// Two spheres overlapping by 1 µm along z, sliding past each other along
/// x at ±0.5 m/s: the tangential spring k_t Δt v ≈ 20 N per step exceeds
/// μ F_n ≈ 0.2 N at once, so the contact slides from the first step on.
fn sliding_pair(friction: f64) -> DemSystem {
    let material = quartz(friction);
    let mut particles = Particles::default();
    for (z, vx) in [(0.0, -0.5), (2.0 * R - 1.0e-6, 0.5)] {
        particles.push_sphere(
            &ParticleSeed {
                position: Vector3::new(0.0, 0.0, z),
                radius: R,
                orientation: UnitQuaternion::identity(),
                velocity: Vector3::new(vx, 0.0, 0.0),
                angular_velocity: Vector3::zeros(),
                material: 0,
                fixed: false,
            },
            material.density,
        );
    }
    DemSystem::new(particles, vec![material], Vec::new(), 1.0e-8)
}

/// (|F_t|, F_n) of the single touching pair.
fn pair_forces(system: &DemSystem) -> (f64, f64) {
    let touching: Vec<_> = system
        .contacts
        .result
        .iter()
        .filter(|r| r.overlap > 0.0)
        .collect();
    assert_eq!(touching.len(), 1, "one touching pair");
    (touching[0].tangential_force, touching[0].normal_force)
}

fn stage_with_friction(friction: Option<f64>) -> Stage {
    Stage {
        name: "shear".into(),
        strain: Matrix3::zeros(),
        friction,
        control: StrainControl::default(),
    }
}

#[test]
fn stage_friction_moves_the_coulomb_limit_of_a_sliding_pair() {
    let mut system = sliding_pair(0.5);
    for _ in 0..3 {
        system.step().expect("step");
    }
    // Sliding at μ = 0.5: |F_t| = μ F_n to rounding.
    let (ft, fn_) = pair_forces(&system);
    assert!(fn_ > 0.0);
    assert!(
        (ft - 0.5 * fn_).abs() <= 1e-9 * fn_,
        "μ = 0.5: F_t = {ft}, F_n = {fn_}"
    );

    // A stage without `friction` changes nothing.
    stage_with_friction(None).set_up(&mut system);
    assert!(system.pair_laws.iter().all(|l| l.friction == 0.5));

    // The stage switches to μ = 0.1: the next evaluation clips the spring
    // to the new limit (F_t dropped five-fold, not the old 0.5 F_n).
    stage_with_friction(Some(0.1)).set_up(&mut system);
    assert!(system.materials.iter().all(|m| m.friction == 0.1));
    system.step().expect("step");
    let (ft, fn_) = pair_forces(&system);
    assert!(
        (ft - 0.1 * fn_).abs() <= 1e-9 * fn_,
        "μ = 0.1: F_t = {ft}, F_n = {fn_}"
    );

    // Back to μ = 0 (the consolidation of a dense packing): no tangential force.
    stage_with_friction(Some(0.0)).set_up(&mut system);
    system.step().expect("step");
    let (ft, fn_) = pair_forces(&system);
    assert!(fn_ > 0.0);
    assert!(ft <= 1e-12 * fn_, "μ = 0: F_t = {ft}");
}

fn periodic_config(stage_friction: &str) -> String {
    format!(
        r#"
[run]
dt = 4.0e-7
seed = 1

[[material]]
name = "quartz"
young = 4.5e10
poisson = 0.25
density = 2650.0
friction = 0.0

[particles]
generate = {{ n = 10, radius_min = 1.0e-3, radius_max = 1.0e-3, box = [0.0, 0.0, 0.0, 0.02, 0.02, 0.02], material = "quartz" }}

[cell]
boundary = "periodic"
box = [0.0, 0.0, 0.0, 0.02, 0.02, 0.02]

[scenario]
kind = "strain_path"

[[stage]]
name = "consolidate"

[[stage]]
name = "shear"
{stage_friction}
"#
    )
}

fn load(name: &str, text: &str) -> fexdem::error::Result<Vec<Stage>> {
    let dir = std::env::temp_dir().join(format!("fexdem_rve_triaxial_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write config");
    let spec = fexdem::config::load_rve_config(&path)?;
    match spec.scenario {
        Scenario::StrainPath(path) => Ok(path.stages),
        other => panic!("expected a strain_path scenario, got {other:?}"),
    }
}

#[test]
fn stage_friction_key_is_parsed_and_validated() {
    let stages = load("ok.toml", &periodic_config("friction = 0.5")).expect("valid config");
    assert_eq!(stages[0].friction, None);
    assert_eq!(stages[1].friction, Some(0.5));

    let err = load("bad.toml", &periodic_config("friction = -0.1"))
        .expect_err("negative friction must be refused")
        .to_string();
    assert!(
        err.contains("bad.toml") && err.contains("[[stage]] 1.friction"),
        "error names file and key: {err}"
    );
}
