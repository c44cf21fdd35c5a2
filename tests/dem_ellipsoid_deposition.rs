//! Deposition of 200 tri-axial ellipsoids (the shipped
//! `rve/ellipsoid_deposition.toml`, made quicker) comes to rest, with the
//! rest-state stress identities and a symmetric Bagi stress.

use fexdem::config::load_rve_config;
use fexdem::dem::scenario::Scenario;
use std::path::Path;

/// The shipped config with a softer quartz (E = 4.5e8 Pa instead of
/// 4.5e10: the critical step grows as E^{-1/3}, so dt = 2e-6 s is as safe
/// as the paper's 5e-7 s with the real modulus), a background damping of
/// 20 /s, and a lower generation box, so that the run fits the test budget.
/// Written into a temporary directory and loaded as a user's config.
fn quick_config() -> fexdem::config::RveSpec {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("rve/ellipsoid_deposition.toml");
    let text = std::fs::read_to_string(&shipped).expect("shipped config");
    let text = text
        .replace("dt = 5.0e-7", "dt = 2.0e-6")
        .replace("young = 4.5e10", "young = 4.5e8")
        .replace(
            "box = [0.0, 0.0, 0.0, 0.02, 0.02, 0.05]",
            "box = [0.0, 0.0, 0.0, 0.02, 0.02, 0.045]",
        )
        .replace("[gravity]", "[damping]\nalpha = 20.0\n\n[gravity]");
    assert!(
        text.contains("alpha = 20.0")
            && text.contains("young = 4.5e8")
            && text.contains("dt = 2.0e-6")
    );
    let dir = std::env::temp_dir().join(format!(
        "fexdem_ellipsoid_deposition_{}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("ellipsoid_deposition.toml");
    std::fs::write(&path, text).expect("write config");
    let spec = load_rve_config(&path).expect("config");
    let _ = std::fs::remove_dir_all(&dir);
    spec
}

#[test]
fn ellipsoid_deposition_comes_to_rest_with_symmetric_bagi_stress() {
    let mut spec = quick_config();
    let p = &spec.system.particles;
    assert_eq!(p.len(), 200);
    assert!((0..p.len()).all(|i| !p.is_sphere(i)));
    let Scenario::Deposition { settle_ratio, .. } = spec.scenario else {
        panic!("a deposition");
    };
    let scenario = spec.scenario.clone();
    let start = std::time::Instant::now();
    let outcome = scenario
        .run(&mut spec.system, 10_000, &mut |_| Ok(()))
        .expect("deposition runs");
    let ratio = spec.system.unbalanced_force_ratio().expect("contacts");
    let report = fexdem::stress::evaluate(&spec.system.stress_input(&spec.stress));
    let bagi = report.stress.bagi.matrix();
    let bagi_rai = report.stress.bagi.rai.expect("bagi rai");
    let weber_rai = report.stress.weber.rai.expect("weber rai");
    let p = &spec.system.particles;
    let top = (0..p.len()).map(|i| p.position[i].z).fold(0.0, f64::max);
    eprintln!(
        "{} after {} steps ({:.1} s), ratio {ratio:.2e}, coordination {:.2}, RAI bagi {bagi_rai:.2e} weber {weber_rai:.2e}, highest centre {top:.4e} m, porosity {:?}",
        outcome.reason,
        outcome.steps,
        start.elapsed().as_secs_f64(),
        2.0 * spec.system.contacts.touching() as f64 / p.len() as f64,
        report.porosity,
    );
    assert!(outcome.reason.starts_with("settled"), "{}", outcome.reason);
    assert!(ratio < settle_ratio, "unbalanced force ratio {ratio}");
    // At rest (mean net force 1e-4 of the mean contact force) the residual
    // moments are ~1e-4 of the contact moments: Bagi's RAI is a few 1e-4,
    // below the 0.1 %, and far below Weber's (which misses the
    // boundary-radius gaps; for ellipsoids these are not along the normal).
    assert!(bagi_rai < 1e-3, "Bagi RAI {bagi_rai}");
    assert!(
        weber_rai > 10.0 * bagi_rai,
        "Weber RAI {weber_rai} vs Bagi {bagi_rai}"
    );
    // At rest the inertial terms vanish: static_equivalence, nicot_modified
    // and de_saxce_modified equal Bagi to the same order as the imbalance.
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
        assert!(gap < 1e-3, "{name} differs from bagi by {gap:e}");
    }
    // The bed is under its own weight: compressive vertical stress.
    assert!(bagi[(2, 2)] < 0.0);
}
