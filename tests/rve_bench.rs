//! Timing of one relaxed strain increment (Δε_zz = −1e-4 over 200 steps,
//! relaxed to an unbalanced force ratio of 1e-3, lateral stresses held)
//! of a consolidated periodic RVE. Not a check: run on one core with
//! `RAYON_NUM_THREADS=1 cargo test --release --test rve_bench -- --ignored --nocapture`.

use fexdem::rve::{Rve, StrainControl};
use nalgebra::Matrix3;
use std::time::Instant;

fn consolidated(n: usize, side: f64) -> Rve {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/rve/periodic_triaxial.toml"
    ))
    .expect("example");
    let consolidation_only = text
        .split("[[stage]]\nname = \"triaxial\"")
        .next()
        .unwrap()
        .to_string()
        + "\n[output]\nvtk = false\n";
    let config = consolidation_only
        .replace("n = 300,", &format!("n = {n},"))
        .replace("0.02, 0.02, 0.02]", &format!("{side}, {side}, {side}]"));
    let path = std::env::temp_dir().join(format!("fexdem-rve-bench-{n}.toml"));
    std::fs::write(&path, config).unwrap();
    let (rve, reports) = Rve::from_config_file(&path).expect("consolidation");
    eprintln!(
        "{n} spheres: {}",
        fexdem::rve::strain_path::summary(&reports[0])
    );
    rve
}

#[test]
#[ignore]
fn one_relaxed_increment() {
    for (n, side) in [(500, 0.0237), (2000, 0.0376)] {
        let mut rve = consolidated(n, side);
        let control = StrainControl {
            steps: 200,
            stress_targets: [Some(-1e5), Some(-1e5), None, None, None, None],
            gain: 0.01,
            max_strain_rate: 10.0,
            relax_ratio: 1e-3,
            relax_max_steps: 50_000,
            ..StrainControl::default()
        };
        let increment = Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1e-4);
        let start = Instant::now();
        let report = rve.apply_strain(&increment, &control).expect("increment");
        let wall = start.elapsed().as_secs_f64();
        eprintln!(
            "{n} spheres: one increment Δε_zz = -1e-4: {wall:.3} s wall, {} + {} relax steps, ratio {:?}",
            report.steps, report.relax_steps, report.unbalanced_force_ratio
        );
    }
}
