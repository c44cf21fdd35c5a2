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
    // so nicot_modified = de_saxce_modified = bagi. The residual imbalance at
    // an unbalanced force ratio of 1e-4 bounds the differences: 1e-3 of |σ|.
    let report = fexdem::stress::evaluate(&spec.system.stress_input(&spec.stress));
    let bagi = report.stress.bagi.matrix();
    let weber_rai = report.stress.weber.rai.expect("weber rai");
    let bagi_rai = report.stress.bagi.rai.expect("bagi rai");
    eprintln!("RAI bagi {bagi_rai:.3e}, weber {weber_rai:.3e}");
    assert!(bagi_rai < 1e-6, "Bagi RAI {bagi_rai}");
    assert!(
        weber_rai > 1e-3,
        "Weber RAI {weber_rai} should be measurably asymmetric"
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
