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
            assert!(gap < 1e-9 * scale, "step {}: |de_saxce − nicot_modifiedᵀ| = {gap:e}, scale {scale:e}", system.step);
            largest_bagi_rai = largest_bagi_rai.max(report.stress.bagi.rai.unwrap_or(0.0));
            checked += 1;
            Ok(())
        })
        .expect("impact runs");
    assert!(checked > 20, "checked {checked} states");
    // The dynamic state is genuinely out of equilibrium: Bagi is asymmetric.
    assert!(largest_bagi_rai > 1e-2, "Bagi RAI stayed at {largest_bagi_rai}");
}
