//! The shipped deposition (`rve/deposition.toml`: 500 quartz spheres,
//! r = 1–2.5 mm, the paper's Table 2, contact damping only) comes to rest
//! with a plausible porosity.
//!
//! Porosity is measured in the interior — at least one largest diameter
//! (5 mm) from the side walls, the floor and the free surface — where the
//! wall and surface layers do not dilute it. Random packings of frictional
//! (μ = 0.5) polydisperse spheres poured under gravity have porosities of
//! about 0.37–0.44 (random close packing 0.36, random loose ~0.45), hence
//! the bounds 0.36–0.45.

use fexdem::config::load_rve_config;
use fexdem::dem::scenario::Scenario;
use nalgebra::Vector3;
use std::path::Path;

/// Solid fraction of the box [lo, hi] by sampling a regular grid of points.
/// With 120³ points the sampling error is far below 1 % of the fraction.
fn solid_fraction(centres: &[(Vector3<f64>, f64)], lo: Vector3<f64>, hi: Vector3<f64>) -> f64 {
    let n = 120;
    let mut inside = 0usize;
    let near: Vec<&(Vector3<f64>, f64)> = centres
        .iter()
        .filter(|(x, r)| (0..3).all(|k| x[k] + r > lo[k] && x[k] - r < hi[k]))
        .collect();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let p = lo
                    + (hi - lo).component_mul(&Vector3::new(
                        (i as f64 + 0.5) / n as f64,
                        (j as f64 + 0.5) / n as f64,
                        (k as f64 + 0.5) / n as f64,
                    ));
                if near.iter().any(|(x, r)| (p - x).norm_squared() < r * r) {
                    inside += 1;
                }
            }
        }
    }
    inside as f64 / (n * n * n) as f64
}

#[test]
fn shipped_deposition_comes_to_rest_with_plausible_porosity() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("rve/deposition.toml");
    let mut spec = load_rve_config(&path).expect("config");
    let Scenario::Deposition { settle_ratio, .. } = spec.scenario else {
        panic!("deposition.toml must be a deposition");
    };
    let scenario = spec.scenario.clone();
    let outcome = scenario
        .run(&mut spec.system, 10_000, &mut |_| Ok(()))
        .expect("deposition runs");
    let ratio = spec
        .system
        .unbalanced_force_ratio()
        .expect("contacts exist");
    assert!(outcome.reason.starts_with("settled"), "{}", outcome.reason);
    assert!(ratio < settle_ratio, "unbalanced force ratio {ratio}");
    let p = &spec.system.particles;
    let centres: Vec<_> = (0..p.len()).map(|i| (p.position[i], p.radius[i])).collect();
    let top = centres.iter().map(|(x, r)| x.z + r).fold(0.0, f64::max);
    let margin = 5.0e-3;
    let porosity = 1.0
        - solid_fraction(
            &centres,
            Vector3::new(margin, margin, margin),
            Vector3::new(0.03 - margin, 0.03 - margin, top - margin),
        );
    eprintln!(
        "settled after {} steps, ratio {ratio:.2e}, interior porosity {porosity:.4}",
        outcome.steps
    );
    assert!(
        (0.36..=0.45).contains(&porosity),
        "interior porosity {porosity}"
    );

    // At rest, Bagi's stress is symmetric (eq. 21 with balanced angular
    // momentum) while Weber's, which misses the boundary-radius gaps, is not;
    // eq. (12) gives static_equivalence = bagi, and the inertial terms vanish
    // so nicot_modified = de_saxce_modified = bagi. At the settle criterion
    // (mean net force 1e-4 of the mean contact force) the residual moments
    // are ~1e-4 of the contact moments, and the off-diagonal stresses of a
    // bed under gravity are a few times smaller than |σ|: Bagi's RAI is then
    // a few 1e-4 (the paper: "below 0.03 %"), bounded here by 1e-3, while
    // Weber's is 1–30 % (the paper), bounded below by ten times Bagi's. The
    // deep-rest test below shows Bagi's RAI → 0 as the imbalance vanishes.
    let report = fexdem::stress::evaluate(&spec.system.stress_input(&spec.stress));
    let bagi = report.stress.bagi.matrix();
    let weber_rai = report.stress.weber.rai.expect("weber rai");
    let bagi_rai = report.stress.bagi.rai.expect("bagi rai");
    eprintln!("RAI bagi {bagi_rai:.3e}, weber {weber_rai:.3e}");
    assert!(bagi_rai < 1e-3, "Bagi RAI {bagi_rai}");
    assert!(
        weber_rai > 10.0 * bagi_rai,
        "Weber RAI {weber_rai} should be far above Bagi's {bagi_rai}"
    );
    for (name, other) in [
        (
            "static_equivalence",
            report.stress.static_equivalence.matrix(),
        ),
        ("nicot_modified", report.stress.nicot_modified.matrix()),
        (
            "de_saxce_modified",
            report.stress.de_saxce_modified.matrix(),
        ),
    ] {
        let gap = (other - bagi).norm() / bagi.norm();
        assert!(
            gap < 1e-3,
            "{name} differs from bagi by {gap:e} relative at rest"
        );
    }
}

/// Deep rest: 68 monodisperse spheres (the paper's smallest deposition)
/// settled as shipped (contact damping, ratio < 1e-4), then relaxed with a
/// background damping of 200/s until the unbalanced force ratio is below
/// 1e-9. Background damping vanishes with the velocities, so the final state
/// is a static equilibrium of contact forces and gravity alone, in which
/// Bagi's stress must be symmetric (RAI < 1e-6, the bound; it scales
/// with the residual imbalance) while Weber's is not (> 1e-3).
#[test]
fn bagi_is_symmetric_at_deep_rest_where_weber_is_not() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("rve/series/deposition_68.toml");
    let mut spec = load_rve_config(&path).expect("config");
    let scenario = spec.scenario.clone();
    let settled = scenario
        .run(&mut spec.system, 1_000_000, &mut |_| Ok(()))
        .expect("runs");
    assert!(settled.reason.starts_with("settled"), "{}", settled.reason);
    spec.system.background_damping = 200.0;
    let relax = Scenario::Deposition {
        settle_ratio: 1e-9,
        max_steps: 400_000,
        check_every: 1000,
    };
    let outcome = relax
        .run(&mut spec.system, 1_000_000, &mut |_| Ok(()))
        .expect("runs");
    assert!(outcome.reason.starts_with("settled"), "{}", outcome.reason);
    let report = fexdem::stress::evaluate(&spec.system.stress_input(&spec.stress));
    let bagi_rai = report.stress.bagi.rai.expect("bagi rai");
    let weber_rai = report.stress.weber.rai.expect("weber rai");
    eprintln!(
        "deep rest after {} steps: RAI bagi {bagi_rai:.3e}, weber {weber_rai:.3e}",
        outcome.steps
    );
    assert!(bagi_rai < 1e-6, "Bagi RAI {bagi_rai}");
    assert!(weber_rai > 1e-3, "Weber RAI {weber_rai}");
}
