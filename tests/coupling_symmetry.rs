//! "A symmetric problem stays symmetric until bifurcation" (issue 7) — what
//! is actually true for RVE material points.
//!
//! Let M = diag(−1, 1, 1) be the mirror x → −x. A mirror-symmetric FE
//! problem has a mirror-symmetric solution only if its material is
//! mirror-equivariant, σ(M ε M) = M σ(ε) M. A DEM RVE is equivariant when
//! its *packing* is: the mirrored strain on the mirrored packing is the
//! mirror image of the original run. A mirrored strain on the *same*
//! packing is a different experiment unless the packing is its own mirror
//! image. So:
//!
//! 1. the simple-cubic lattice (its own mirror image about its centre
//!    plane) is equivariant: σ(M ε M) = M σ(ε) M to round-off;
//! 2. a random packing (the 80-sphere tiny RVE of the other coupling tests)
//!    is not: the same pair of strains gives stresses that differ far
//!    above round-off — cloning one random RVE to mirrored Gauss points
//!    cannot give a symmetric FE² solution, and no test should expect it;
//!
//! (A mesh-level test — two hex8 mirrored about x = 0 with lattice RVEs —
//! is not here yet: a first attempt returned zero Gauss-point stresses and
//! was left out rather than left wrong.)
//!
//! Tolerance of 1: the mirrored runs do the same arithmetic on
//! negated coordinates but not in the same order (the cell grid bins x and
//! −x differently, so pairs and wall contacts are summed in another
//! order), each of the ≈ 10³ DEM steps adds round-off of ≈ 1e-16
//! relative, and the lattice is a stable equilibrium (no growth of
//! perturbations): ≤ 1e-10 of the stress scale asserted, the measured
//! value printed.

#[path = "common_rve.rs"]
mod common_rve;

use std::path::{Path, PathBuf};

use fexdem::rve::{Rve, StrainControl};
use nalgebra::Matrix3;

const R: f64 = 1.0e-3;
/// Lattice overlap δ = 2e-4 r (the spacing is 2 r − δ).
const OVERLAP: f64 = 2.0e-7;

fn lattice() -> Rve {
    common_rve::walled_lattice(3, R, 2.0 * R - OVERLAP, 0.5, 2e-7)
}

fn mirror() -> Matrix3<f64> {
    Matrix3::from_diagonal(&nalgebra::Vector3::new(-1.0, 1.0, 1.0))
}

/// A strain with every component non-zero (tensor), small against the
/// lattice's δ/s ≈ 1e-4 so that no contact opens.
fn strain() -> Matrix3<f64> {
    Matrix3::new(
        -1.0e-5, 0.4e-5, -0.3e-5, 0.4e-5, -2.0e-5, 0.2e-5, -0.3e-5, 0.2e-5, -3.0e-5,
    )
}

fn control() -> StrainControl {
    StrainControl {
        steps: 200,
        relax_ratio: 1e-6,
        relax_max_steps: 1000,
        ..StrainControl::default()
    }
}

/// max |σ(M ε M) − M σ(ε) M| / max |σ(ε)| for `rve`.
fn mirror_defect(rve: &Rve) -> f64 {
    let m = mirror();
    let (mut a, mut b) = (rve.clone(), rve.clone());
    a.apply_strain(&strain(), &control()).expect("strain");
    b.apply_strain(&(m * strain() * m), &control())
        .expect("mirrored strain");
    let (sa, sb) = (a.stress(), b.stress());
    let expected = m * sa * m;
    let scale = sa.iter().fold(0.0_f64, |s, v| s.max(v.abs()));
    (sb - expected).iter().fold(0.0_f64, |s, v| s.max(v.abs())) / scale
}

#[test]
fn the_cubic_lattice_is_mirror_equivariant() {
    let defect = mirror_defect(&lattice());
    println!("lattice: |σ(MεM) − Mσ(ε)M| / |σ| = {defect:.2e}");
    assert!(defect <= 1e-10, "lattice mirror defect {defect:.3e}");
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fexdem-symmetry-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch");
    dir
}

#[test]
fn a_random_packing_is_not_mirror_equivariant() {
    let dir = scratch("random");
    let file = dir.join("tiny_rve.toml");
    std::fs::write(&file, include_str!("coupling_data/tiny_rve.toml")).expect("write");
    let (rve, _) = Rve::from_config_file(Path::new(&file)).expect("tiny RVE");
    let defect = mirror_defect(&rve);
    println!("80-sphere random packing: |σ(MεM) − Mσ(ε)M| / |σ| = {defect:.2e}");
    // far above the 1e-10 of the lattice: the packing is not its own image
    assert!(defect > 1e-6, "random packing mirror defect {defect:.3e}");
    let _ = std::fs::remove_dir_all(&dir);
}
