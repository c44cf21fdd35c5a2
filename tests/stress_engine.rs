//! The stress identities on states produced by the engine itself.

use fexdem::config::load_rve_config;
use std::path::Path;

/// Along a dynamic run without background damping (the shipped impact:
/// the top wall hits the bed at 250 /s), `de_saxce` = `nicot_modified`ᵀ at
/// every step: both are Chree's exact average (eq. 7) once the engine's
/// accelerations are those of the force balance, a_p = F^p/m_p + g.
/// Round-off bound: 1e-9 of the largest stress component (sums of ~10³
/// contact terms of very different sizes).
#[test]
fn de_saxce_equals_nicot_modified_transposed_during_an_impact() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("rve/impact.toml");
    let mut spec = load_rve_config(&path).expect("config");
    assert_eq!(spec.system.background_damping, 0.0);
    let mut checked = 0;
    let mut largest_bagi_rai = 0.0f64;
    let scenario = spec.scenario.clone();
    let stress = spec.stress;
    scenario
        .run(&mut spec.system, 50, &mut |system| {
            let report = fexdem::stress::evaluate(&system.stress_input(&stress));
            let de_saxce = report.stress.de_saxce.matrix();
            let nicot = report.stress.nicot_modified.matrix();
            let scale = report.stress.bagi.matrix().abs().max().max(1e-30);
            let gap = (de_saxce - nicot.transpose()).abs().max();
            assert!(
                gap < 1e-9 * scale,
                "step {}: |de_saxce − nicot_modifiedᵀ| = {gap:e}, scale {scale:e}",
                system.step
            );
            largest_bagi_rai = largest_bagi_rai.max(report.stress.bagi.rai.unwrap_or(0.0));
            checked += 1;
            Ok(())
        })
        .expect("impact runs");
    assert!(checked > 20, "checked {checked} states");
    // The dynamic state is genuinely out of equilibrium: Bagi is asymmetric.
    assert!(
        largest_bagi_rai > 1e-2,
        "Bagi RAI stayed at {largest_bagi_rai}"
    );
}

/// The paper's section 5.1 run by the engine: the 10×10 matrix (case 1)
/// and the same matrix with its holes filled (case 2), loaded by 0.05 N on
/// each boundary sphere, reach equilibrium with the same Bagi stress
/// σ_xx = σ_yy = −F/(4r²) = −500 Pa (r = 5 mm, V = the slab one diameter
/// thick): the stress does not depend on the filling density. Weber misses
/// the boundary-radius gaps, −F(n−1)/(4 r² n) = −450 Pa. The loads act at
/// the real surface points, which the Hertz overlaps δ = (3F/(4E*√R*))^{2/3}
/// ≈ 1e-7 m move inwards: L shrinks by (n−1)δ, i.e. 9e-6 of L, hence the
/// relative tolerance 3e-5.
#[test]
fn planar_matrix_stress_is_independent_of_filling_in_the_engine() {
    for case in ["case1_100", "case2_181"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("rve/matrix/{case}.toml"));
        let mut spec = load_rve_config(&path).expect("config");
        let scenario = spec.scenario.clone();
        scenario
            .run(&mut spec.system, 100_000, &mut |_| Ok(()))
            .expect("runs");
        let report = fexdem::stress::evaluate(&spec.system.stress_input(&spec.stress));
        let bagi = report.stress.bagi.matrix();
        let weber = report.stress.weber.matrix();
        for k in 0..2 {
            assert!(
                (bagi[(k, k)] + 500.0).abs() < 500.0 * 3e-5,
                "{case}: bagi[{k}{k}] = {}",
                bagi[(k, k)]
            );
            assert!(
                (weber[(k, k)] + 450.0).abs() < 500.0 * 3e-5,
                "{case}: weber[{k}{k}] = {}",
                weber[(k, k)]
            );
        }
        assert!(
            bagi[(0, 1)].abs() < 1e-6 && bagi[(2, 2)].abs() < 1e-6,
            "{case}: {bagi}"
        );
    }
}
