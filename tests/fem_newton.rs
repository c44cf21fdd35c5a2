//! The global Newton–Raphson loop on a nonlinear material (Drucker–Prager
//! with hardening, non-associative): quadratic convergence with the
//! consistent tangent, step cutting, and the non-convergence error.
#![allow(clippy::needless_range_loop)] // index loops over xyz components

use fexdem::fem::boundary::{LoadCase, Ramp};
use fexdem::fem::element::ElementKind;
use fexdem::fem::generate::box_mesh;
use fexdem::fem::material::{
    DruckerPrager, LinearElastic, MaterialError, MaterialPoint, Tangent, Voigt,
};
use fexdem::fem::quadrature::Integration;
use fexdem::fem::solver::{IterationRecord, Model, StepSettings};
use fexdem::fem::FemError;

/// A 1 m cube of hex8 elements on a rough fixed base, compressed by a rough
/// top platen by `shortening` (m): heterogeneous plastic flow. Drucker–Prager
/// φ = 30°, dilatancy ψ (non-associative for ψ < φ: LU solves), c = 10 kPa,
/// H = 100 kPa.
fn compressed_block(shortening: f64, dilatancy_deg: f64) -> Model {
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
    Model::new(mesh, loads, Integration::Full, move |_, _| {
        Ok(Box::new(DruckerPrager::from_mohr_coulomb(
            1.0e7,
            0.3,
            30.0,
            dilatancy_deg,
            1.0e4,
            1.0e5,
        )) as Box<dyn MaterialPoint>)
    })
    .unwrap()
}

/// Convergence order from three successive residuals:
/// p = ln(r_{k+1}/r_k) / ln(r_k/r_{k-1}) (2 for Newton with an exact tangent).
#[test]
fn newton_converges_quadratically_with_the_consistent_tangent() {
    let mut model = compressed_block(0.02, 10.0);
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

/// A material point that refuses strain increments larger than `limit`
/// (as a DEM RVE does when a step would blow it up), elastic otherwise.
struct IncrementLimited {
    inner: LinearElastic,
    limit: f64,
}

impl MaterialPoint for IncrementLimited {
    fn trial(&mut self, de: &Voigt) -> Result<(Voigt, Tangent), MaterialError> {
        let size = de.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if size > self.limit {
            return Err(MaterialError(format!(
                "strain increment {size:.2e} exceeds {:.2e}",
                self.limit
            )));
        }
        self.inner.trial(de)
    }
    fn commit(&mut self) {
        self.inner.commit();
    }
    fn revert(&mut self) {
        self.inner.revert();
    }
    fn checkpoint(&self) -> serde_json::Value {
        self.inner.checkpoint()
    }
    fn restore(&mut self, state: &serde_json::Value) -> Result<(), MaterialError> {
        self.inner.restore(state)
    }
    fn stress(&self) -> Voigt {
        self.inner.stress()
    }
}

/// Uniaxial compression of a cube by 1 % (ν = 0, smooth supports) in one
/// load step, with material points that accept at most 0.3 % strain per
/// step: the step is rejected, halved twice (0.25 % sub-steps) and
/// completes; the end state is the exact uniform one, u_z = −0.01 z.
#[test]
fn too_large_step_is_cut_and_completes() {
    let mesh = box_mesh(ElementKind::Hex8, [0.0; 3], [1.0; 3], [2, 2, 2]);
    let mut loads = LoadCase::default();
    for (group, comp) in [("xmin", 0), ("ymin", 1), ("zmin", 2)] {
        loads.fix(
            &mesh.surface_group_nodes(group).unwrap(),
            comp,
            Ramp::Linear(0.0),
        );
    }
    loads.fix(
        &mesh.surface_group_nodes("zmax").unwrap(),
        2,
        Ramp::Linear(-0.01),
    );
    let mut model = Model::new(mesh, loads, Integration::Full, |_, _| {
        Ok(Box::new(IncrementLimited {
            inner: LinearElastic::new(1.0e7, 0.0),
            limit: 3.0e-3,
        }) as Box<dyn MaterialPoint>)
    })
    .unwrap();
    let settings = StepSettings {
        count: 1,
        cuts: 4,
        ..StepSettings::default()
    };
    let mut failed = Vec::new();
    let summary = model
        .run(&settings, &mut |_, _| Ok(()), &mut |r: &IterationRecord| {
            println!(
                "{} t={} it={} ratio={:.3e} inc={:.3e} {}",
                r.attempt, r.time, r.iteration, r.residual_ratio, r.increment, r.status
            );
            if r.status.starts_with("material point") {
                failed.push(r.time);
            }
        })
        .unwrap();
    println!(
        "cuts {}, failed attempts at t = {failed:?}, iterations {}",
        summary.total_cuts, summary.total_iterations
    );
    assert_eq!(summary.total_cuts, 2);
    assert_eq!(failed, vec![1.0, 0.5]);
    assert_eq!(summary.final_time, 1.0);
    for (n, x) in model.mesh.nodes.iter().enumerate() {
        assert!((model.u[3 * n + 2] + 0.01 * x[2]).abs() < 1e-12, "node {n}");
    }
}

#[test]
fn too_many_cuts_is_a_non_convergence_error_with_exit_code_3() {
    let mut model = compressed_block(0.02, 10.0);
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

/// Checkpoint after 2 of 4 load steps, restore into a freshly built model
/// and finish: the displacements are bit-identical to an uninterrupted run
/// (restoring the in-memory checkpoint; through JSON text also, when
/// serde_json parses floats exactly).
#[test]
fn restart_from_checkpoint_continues_bit_identically() {
    let settings = StepSettings {
        count: 4,
        ..StepSettings::default()
    };
    let mut straight = compressed_block(0.02, 10.0);
    straight
        .run(&settings, &mut |_, _| Ok(()), &mut |_| {})
        .unwrap();

    let mut first = compressed_block(0.02, 10.0);
    let half = StepSettings {
        stop_after_step: Some(2),
        ..settings.clone()
    };
    first.run(&half, &mut |_, _| Ok(()), &mut |_| {}).unwrap();
    assert_eq!(first.steps_done, 2);
    let state = first.checkpoint();
    let text = serde_json::to_string(&state).unwrap();

    for (how, restored) in [
        ("value", state),
        ("text", serde_json::from_str(&text).unwrap()),
    ] {
        let mut second = compressed_block(0.02, 10.0);
        second.restore(&restored).unwrap();
        let summary = second
            .run(&settings, &mut |_, _| Ok(()), &mut |_| {})
            .unwrap();
        assert_eq!(summary.steps.len(), 2);
        assert_eq!(second.time, 1.0);
        let diff = second
            .u
            .iter()
            .zip(&straight.u)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        println!("restart via {how}: max |u - u_straight| = {diff:e}");
        if how == "value" {
            assert!(second
                .u
                .iter()
                .zip(&straight.u)
                .all(|(a, b)| a.to_bits() == b.to_bits()));
        }
    }
}
