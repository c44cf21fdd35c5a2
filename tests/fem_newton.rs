//! The global Newton–Raphson loop on a nonlinear material (Drucker–Prager
//! with hardening, non-associative): quadratic convergence with the
//! consistent tangent, step cutting, and the non-convergence error.
#![allow(clippy::needless_range_loop)] // index loops over xyz components

use fexdem::fem::boundary::{LoadCase, Ramp};
use fexdem::fem::element::ElementKind;
use fexdem::fem::generate::box_mesh;
use fexdem::fem::material::{DruckerPrager, MaterialPoint};
use fexdem::fem::quadrature::Integration;
use fexdem::fem::solver::{IterationRecord, Model, StepSettings};
use fexdem::fem::FemError;

/// A 1 m cube of hex8 elements on a rough fixed base, compressed by a rough
/// top platen by `shortening` (m): heterogeneous plastic flow.
fn compressed_block(shortening: f64) -> Model {
    let mesh = box_mesh(ElementKind::Hex8, [0.0; 3], [1.0; 3], [3, 3, 3]);
    let mut loads = LoadCase::default();
    let bottom = mesh.surface_group_nodes("zmin").unwrap();
    let top = mesh.surface_group_nodes("zmax").unwrap();
    for c in 0..3 {
        loads.fix(&bottom, c, Ramp::Linear(0.0));
    }
    loads.fix(&top, 0, Ramp::Linear(0.0));
    loads.fix(&top, 1, Ramp::Linear(0.0));
    loads.fix(&top, 2, Ramp::Linear(-shortening));
    Model::new(mesh, loads, Integration::Full, |_, _| {
        Ok(Box::new(DruckerPrager::from_mohr_coulomb(
            1.0e7, 0.3, 30.0, 10.0, 1.0e4, 1.0e5,
        )) as Box<dyn MaterialPoint>)
    })
    .unwrap()
}

fn top_force(model: &Model) -> f64 {
    let top = model.mesh.surface_group_nodes("zmax").unwrap();
    top.iter().map(|&n| model.f_int[3 * n + 2]).sum()
}

/// Convergence order from three successive residuals:
/// p = ln(r_{k+1}/r_k) / ln(r_k/r_{k-1}) (2 for Newton with an exact tangent).
#[test]
fn newton_converges_quadratically_with_the_consistent_tangent() {
    let mut model = compressed_block(0.02);
    let settings = StepSettings {
        count: 4,
        tolerance: 1e-12,
        displacement_tolerance: 1e-10,
        ..StepSettings::default()
    };
    let summary = model
        .run(&settings, &mut |_, _| Ok(()), &mut |_| {})
        .unwrap();
    let mut best_order: f64 = 0.0;
    for step in &summary.steps {
        let r = &step.residual_ratios;
        let ratios: Vec<String> = r
            .windows(2)
            .map(|w| format!("{:.2e}", w[1] / (w[0] * w[0])))
            .collect();
        println!(
            "step {}: residual ratios {:?}\n  r_(k+1)/r_k^2 = {:?}",
            step.step,
            r.iter().map(|v| format!("{v:.2e}")).collect::<Vec<_>>(),
            ratios
        );
        // the last three residuals above the round-off floor
        let above: Vec<f64> = r.iter().copied().filter(|&v| v > 1e-13).collect();
        if above.len() >= 3 {
            let n = above.len();
            let (r0, r1, r2) = (above[n - 3], above[n - 2], above[n - 1]);
            if r1 < 1e-2 {
                let p = (r2 / r1).ln() / (r1 / r0).ln();
                println!("  asymptotic order {p:.2}");
                best_order = best_order.max(p);
            }
        }
    }
    assert!(
        model
            .states
            .iter()
            .any(|s| s.materials[0].checkpoint()["plastic_strain"]
                .as_f64()
                .unwrap_or(0.0)
                > 0.0),
        "plastic flow expected"
    );
    assert!(
        best_order > 1.8,
        "asymptotic convergence order {best_order}"
    );
}

/// Newton needs more iterations for one big step than for eighth steps.
/// With the iteration cap set to what the eighth steps need, the single
/// big step must fail and be halved until it goes through; the run then
/// completes (sub-steps of 1/4 and 1/8). The end force must match the run in
/// 8 equal steps up to the step-size dependence of the return mapping on
/// this nearly proportional path (1e-4 relative; measured ~1e-6).
#[test]
fn too_large_step_is_cut_and_completes() {
    let iterations_needed = |count: usize| {
        let mut m = compressed_block(0.02);
        let s = StepSettings {
            count,
            max_iterations: 40,
            cuts: 0,
            ..StepSettings::default()
        };
        let summary = m.run(&s, &mut |_, _| Ok(()), &mut |_| {}).unwrap();
        (
            summary
                .steps
                .iter()
                .map(|x| x.iterations)
                .max()
                .unwrap_or(0),
            top_force(&m),
        )
    };
    let (n_big, _) = iterations_needed(1);
    let (n_small, f_ref) = iterations_needed(8);
    println!("iterations: one step {n_big}, eighth steps {n_small}");
    assert!(
        n_small < n_big,
        "the test needs a big step that is harder than small ones"
    );

    let mut model = compressed_block(0.02);
    let settings = StepSettings {
        count: 1,
        max_iterations: n_small,
        cuts: 8,
        ..StepSettings::default()
    };
    let mut failed_attempts = 0;
    let summary = model
        .run(&settings, &mut |_, _| Ok(()), &mut |r: &IterationRecord| {
            if r.status.starts_with("no convergence") {
                failed_attempts += 1;
            }
        })
        .unwrap();
    println!(
        "cuts {}, iterations {}, failed attempts {failed_attempts}",
        summary.total_cuts, summary.total_iterations
    );
    assert!(summary.total_cuts >= 1 && failed_attempts == summary.total_cuts);
    assert_eq!(summary.final_time, 1.0);
    let f = top_force(&model);
    println!("top force {f:.9e} N, 8-step run {f_ref:.9e} N");
    assert!(f < 0.0 && ((f - f_ref) / f_ref).abs() < 1e-4);
}

#[test]
fn too_many_cuts_is_a_non_convergence_error_with_exit_code_3() {
    let mut model = compressed_block(0.02);
    let settings = StepSettings {
        count: 1,
        max_iterations: 1,
        cuts: 2,
        ..StepSettings::default()
    };
    let err = model
        .run(&settings, &mut |_, _| Ok(()), &mut |_| {})
        .unwrap_err();
    println!("{err}");
    assert!(matches!(err, FemError::NonConvergence(_)));
    assert_eq!(err.exit_code(), 3);
    assert!(model.time < 1.0, "no unconverged step may be committed");
}
