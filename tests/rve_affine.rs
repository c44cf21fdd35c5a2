//! The affine check of the RVE tangents: a frictionless simple-cubic
//! lattice (spacing s, Hertz contacts of stiffness k_n = dF/dδ at the
//! current overlap) in a walled cell deforms affinely, so its stiffness is
//! the closed form C₁₁₁₁ = C₂₂₂₂ = C₃₃₃₃ = k_n / s (one contact of branch s
//! per particle volume s³ along each axis), C₁₁₂₂ = 0 and zero shear
//! stiffness (no friction); its stress is σ_ii = −F/s².
//!
//! The relaxed finite-difference tangent also sees the geometric terms the
//! contact projection leaves out: under ε_xx = h the y and z contacts keep
//! their force and branch while V grows by (1 + h), so
//! ∂σ_yy/∂ε_xx = F/s² exactly (= (2/3) δ/s relative to k_n/s, 7e-5 here),
//! while ∂σ_xx/∂ε_xx = k_n/s exactly (branch and volume both scale with
//! 1 + h). The overlap δ = 2e-4 r keeps that term below the 1e-4 agreement
//! asked between the two tangents.
#![allow(clippy::needless_range_loop)] // tensor components read best by index
mod common_rve;

use common_rve::walled_lattice;
use fexdem::rve::StrainControl;

const E: f64 = 4.5e10;
const NU: f64 = 0.25;
const R: f64 = 1.0e-3;
/// Overlap of the lattice contacts δ = 2e-4 r.
const OVERLAP: f64 = 2.0e-7;

fn spacing() -> f64 {
    2.0 * R - OVERLAP
}

/// Hertz pair E* = E / (2 (1 − ν²)), R* = r/2: k_n = 2 E* sqrt(R* δ), F = 2/3 k_n δ.
fn hertz() -> (f64, f64) {
    let e_star = E / (2.0 * (1.0 - NU * NU));
    let k = 2.0 * e_star * (0.5 * R * OVERLAP).sqrt();
    (k, 2.0 / 3.0 * k * OVERLAP)
}

fn assert_close(got: f64, expected: f64, tol: f64, what: &str) {
    let err = (got - expected).abs() / expected.abs();
    assert!(
        err < tol,
        "{what}: got {got:.9e}, expected {expected:.9e}, relative error {err:.3e} > {tol:.1e}"
    );
}

#[test]
fn lattice_stress_is_the_closed_form() {
    let rve = walled_lattice(3, R, spacing(), 0.0, 2e-7);
    let (_, force) = hertz();
    let s = spacing();
    let sigma = rve.stress_voigt();
    for axis in 0..3 {
        // Round-off level: the overlaps are differences of O(r) positions.
        assert_close(sigma[axis], -force / (s * s), 1e-8, "σ_ii = −F/s²");
    }
    for shear in &sigma[3..] {
        assert!(shear.abs() < 1e-9 * force / (s * s), "shear stress {shear}");
    }
    // Bagi of the RVE's servo measure equals the stress module's.
    let report = rve.report();
    let bagi = report.stress.bagi.tensor;
    for i in 0..3 {
        assert_close(bagi[i][i], sigma[i], 1e-12, "stress::evaluate Bagi");
    }
}

#[test]
fn contact_projection_equals_the_analytic_stiffness() {
    let rve = walled_lattice(3, R, spacing(), 0.0, 2e-7);
    let (k_n, _) = hertz();
    let c11 = k_n / spacing();
    for symmetric in [true, false] {
        let d = rve.contact_tangent(symmetric);
        for i in 0..6 {
            for j in 0..6 {
                let expected = if i == j && i < 3 { c11 } else { 0.0 };
                let err = (d[i][j] - expected).abs() / c11;
                assert!(
                    err < 1e-8,
                    "D[{i}][{j}] = {:.6e}, expected {expected:.6e} (symmetric = {symmetric})",
                    d[i][j]
                );
            }
        }
    }
}

#[test]
fn finite_difference_tangent_agrees_with_the_analytic_stiffness() {
    let rve = walled_lattice(3, R, spacing(), 0.0, 2e-7);
    let (k_n, force) = hertz();
    let s = spacing();
    let c11 = k_n / s;
    // h = 1e-8: the Hertz secant errs by h s / (4 δ) = 2.5e-5 relative.
    let control = StrainControl {
        steps: 100,
        relax_ratio: 1e-12,
        relax_max_steps: 200_000,
        ..StrainControl::default()
    };
    let d = rve
        .finite_difference_tangent(&control, 1e-8)
        .expect("tangent");
    let projection = rve.contact_tangent(true);
    for (i, row) in d.iter().enumerate() {
        eprintln!("FD row {i} / (k_n/s): {:?}", row.map(|x| x / c11));
    }
    for i in 0..3 {
        for j in 0..3 {
            let expected = if i == j { c11 } else { force / (s * s) };
            let err = (d[i][j] - expected).abs() / c11;
            assert!(
                err < 5e-5,
                "FD D[{i}][{j}] = {:.6e}, closed form {expected:.6e}, error {err:.2e} of k_n/s",
                d[i][j]
            );
        }
    }
    for i in 0..6 {
        for j in 0..6 {
            let err = (d[i][j] - projection[i][j]).abs() / c11;
            assert!(
                err < 1e-4,
                "FD D[{i}][{j}] = {:.6e}, contact projection {:.6e}, difference {err:.2e} of k_n/s",
                d[i][j],
                projection[i][j]
            );
        }
    }
}

/// The periodic cell imposes the affine field kinematically, so the lattice
/// follows it exactly: both tangents equal the closed form (FD up to the
/// Hertz secant and the geometric F/s² terms, as for the walls).
#[test]
fn periodic_lattice_tangents_equal_the_analytic_stiffness() {
    let rve = common_rve::periodic_lattice(3, R, spacing(), 0.0, 2e-7);
    assert!(rve.system().walls.is_empty());
    let (k_n, force) = hertz();
    let s = spacing();
    let c11 = k_n / s;
    let sigma = rve.stress_voigt();
    for axis in 0..3 {
        assert_close(sigma[axis], -force / (s * s), 1e-8, "periodic σ_ii = −F/s²");
    }
    let projection = rve.contact_tangent(false);
    let control = StrainControl {
        steps: 100,
        relax_ratio: 1e-12,
        relax_max_steps: 20_000,
        ..StrainControl::default()
    };
    let d = rve
        .finite_difference_tangent(&control, 1e-8)
        .expect("tangent");
    for i in 0..6 {
        for j in 0..6 {
            let expected = if i == j && i < 3 { c11 } else { 0.0 };
            let err = (projection[i][j] - expected).abs() / c11;
            assert!(
                err < 1e-8,
                "periodic projection D[{i}][{j}] = {:.6e}",
                projection[i][j]
            );
            let err = (d[i][j] - projection[i][j]).abs() / c11;
            assert!(
                err < 1e-4,
                "periodic FD D[{i}][{j}] = {:.6e}, projection {:.6e}, difference {err:.2e}",
                d[i][j],
                projection[i][j]
            );
        }
    }
}
