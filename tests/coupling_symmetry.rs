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
//! 3. the mesh level: two columns of two hex8 each, mirror images about
//!    x = 0 (`box_mesh` on [−1, 1] × [0, 1] × [0, 1], 2 × 1 × 2 cells),
//!    all 32 Gauss points clones of the lattice RVE (`DemRvePoint`, contact
//!    tangent, full Newton), bottom fixed, the top pushed down by the even,
//!    non-uniform settlement w(x) = w₀ (1 + x²/2), w₀ = 6e-6 m, in two
//!    load steps, the confining pressure p₀ = −σ₀_zz = 16.0 kPa of the
//!    lattice's initial stress on all faces. The solution is mirror
//!    symmetric: u(−x) = M u(x) at every node pair and σ' = M σ M at every
//!    Gauss-point pair, both paired by mirrored coordinates (x = Σ N_a x_a
//!    for the Gauss points), not by index; and it is not trivial: both
//!    steps converge (residual ratio ≤ 1e-8, no cut) and every Gauss point
//!    follows the lattice's linear response Δσ = D₀ ε (D₀ its contact
//!    tangent, ε = B u) within twice the Hertz term s max|ε| / (4 δ)
//!    (the secant of F ∝ δ^{3/2} over the tangent, ≈ 2 %), with
//!    −Δσ_zz = 1.55 … 2.12 kPa.
//!
//! Why the first attempt of 3 returned zero stresses: the lattice is
//! pre-stressed, σ₀ = −16.0 kPa I (overlap δ = 2e-7 m), and a mesh with
//! free faces and no confining pressure is not in equilibrium at u = 0:
//! the free faces carry the unbalanced traction σ₀ n and expand until the
//! contacts normal to them open (strain δ/s = 1e-4). Measured on this
//! mesh without p₀: at tolerance 1e-8 the residual ratio stalls at
//! ≈ 4e-3 (15 iterations, 8 cuts, no convergence); at a loose 1e-2 the
//! run converges with max|ε_ij| = 1.1e-4, σ_yy exactly 0 in the upper
//! elements and, at their top Gauss points, σ_xx and all shears too: only
//! σ_zz, held by the platens, stays ≈ −17 kPa. With p₀ on the faces the initial state is
//! in equilibrium, and strains ≤ 1e-5 keep every contact closed and
//! elastic.
//!
//! Tolerance of 1: the mirrored runs do the same arithmetic on
//! negated coordinates but not in the same order (the cell grid bins x and
//! −x differently, so pairs and wall contacts are summed in another
//! order), each of the ≈ 10³ DEM steps adds round-off of ≈ 1e-16
//! relative, and the lattice is a stable equilibrium (no growth of
//! perturbations): ≤ 1e-10 of the stress scale asserted, the measured
//! value printed.
//!
//! Tolerance of 3: both halves get their strains from the same global
//! solve, so the only mirror-odd part of the residual is the lattice's
//! defect η |σ| (η ≤ 1e-10, the bound of 1; the FE round-off is ≈ 1e-16)
//! against the even load-driven part of size |Δσ| = |σ − σ₀|; every Newton
//! iterate is symmetric up to that odd part (symmetric start, loads and
//! tangent), so the Newton tolerance does not enter. The odd displacement
//! is then at most κ η max|σ| / max|Δσ| of max|u| (max|σ| / max|Δσ| =
//! 8.56), κ the mesh's amplification of an odd residual; κ = 10 is
//! allowed (the eigenvalues of D₀ span a factor 2.3 only), and κ was
//! measured by injecting a known defect — the left column's lattice with
//! δ (1 + 1e-6), σ₀ larger by 1.5e-6 — which gave an odd displacement of
//! 7.8e-6: κ = 7.8e-6 / (1.5e-6 · 8.56) = 0.61. The stress bound adds
//! the strain of the odd displacement (2×, as it may vary over one element)
//! and η itself: (2κ + 1) η max|σ| / max|Δσ|. Measured: 2.1e-12 of max|u|
//! (bound 8.6e-9), 3.6e-12 of max|Δσ| (bound 1.8e-8). Mutations make it
//! fail (checked, not kept): the top settlement with an odd term 1e-6 w₀ x
//! gives 1.3e-6, the injected defect above 7.8e-6, and the 80-sphere
//! random packing in the left column (its 100 kPa pre-stress against the
//! lattice's p₀) stops Newton altogether.

#[path = "common_rve.rs"]
mod common_rve;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use fexdem::coupling::rve_point::{strain_tensor, DemRvePoint, RveClock, RvePointSettings};
use fexdem::fem::assembly::{element_coords, point_gradients, strain as b_strain};
use fexdem::fem::boundary::{pressure_load, Load, LoadCase, Ramp};
use fexdem::fem::element::ElementKind;
use fexdem::fem::generate::box_mesh;
use fexdem::fem::material::{MaterialPoint, Voigt};
use fexdem::fem::problem::TangentSpec;
use fexdem::fem::quadrature::Integration;
use fexdem::fem::solver::{Model, StepSettings};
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

/// The mirror image x → −x of a point.
fn mirrored(x: [f64; 3]) -> [f64; 3] {
    [-x[0], x[1], x[2]]
}

/// The index of the point of `points` at `target` (within `tol`); exactly
/// one must match.
fn the_point_at(points: &[[f64; 3]], target: [f64; 3], tol: f64) -> usize {
    let hits: Vec<usize> = (0..points.len())
        .filter(|&i| (0..3).all(|d| (points[i][d] - target[d]).abs() <= tol))
        .collect();
    assert_eq!(hits.len(), 1, "mirror partner of {target:?}: {hits:?}");
    hits[0]
}

/// M σ M for M = diag(−1, 1, 1) in Voigt order (xx, yy, zz, xy, yz, zx):
/// the shears with one x index change sign.
fn mirror_voigt(s: &Voigt) -> Voigt {
    [s[0], s[1], s[2], -s[3], s[4], -s[5]]
}

fn max_abs<'a>(v: impl IntoIterator<Item = &'a f64>) -> f64 {
    v.into_iter().fold(0.0_f64, |m, x| m.max(x.abs()))
}

/// Top-platen settlement w(x) = w₀ (1 + x²/2) (m): even in x, so the load
/// is mirror-symmetric, and non-uniform, so the solution is not a
/// homogeneous strain (the elements shear, ε_xz = ∂u_z/∂x / 2 ≠ 0).
const SETTLEMENT: f64 = 6.0e-6;

fn settlement(x: f64) -> f64 {
    SETTLEMENT * (1.0 + 0.5 * x * x)
}

/// What the mirrored-mesh run measured.
struct MirrorRun {
    /// max over node pairs (x, −x) of |u(−x) − M u(x)| / max |u|.
    displacement_defect: f64,
    /// max over Gauss-point pairs of |σ' − M σ M| / max |σ − σ₀|.
    stress_defect: f64,
    /// the same over max |σ|.
    stress_defect_total: f64,
    max_u: f64,
    /// u_x at the nodes of the plane x = 0 (must vanish by symmetry) over max |u|.
    centre_plane_ux: f64,
    /// max over Gauss points of |Δσ − D₀ ε| / max |D₀ ε| (Δσ = σ − σ₀).
    linear_defect: f64,
    /// the Hertz bound of that defect, s max|ε| / (4 δ).
    hertz_bound: f64,
    /// largest and smallest −Δσ_zz over the Gauss points (Pa).
    compression: (f64, f64),
    /// ½ D₀_zzzz w₀ / H (Pa): every column is shortened by at least w₀
    /// over its height H = 1 m, so ε_zz ≈ −w₀ or more at every Gauss
    /// point; ½ for the non-uniform strain between the nodes.
    compression_floor: f64,
    /// max|σ| / max|σ − σ₀|: the pre-stress over the load-induced stress.
    prestress_ratio: f64,
    /// smallest and largest eigenvalue of D₀ (Pa).
    d0_eigenvalues: (f64, f64),
    steps: Vec<fexdem::fem::solver::StepRecord>,
    total_cuts: usize,
    seconds: f64,
}

impl MirrorRun {
    /// The odd part of the residual is the lattice's defect η |σ| at every
    /// Gauss point (the round-off of the FE arithmetic, ≈ 1e-16, is far
    /// below); the even part, the load, is of size |Δσ|. The odd
    /// displacement over the even one is therefore at most
    /// `MESH_AMPLIFICATION · η · max|σ| / max|Δσ|`. The Newton tolerance does
    /// not enter: every iterate is mirror-symmetric but for that odd part
    /// (symmetric start, loads, tangent), so the unconverged error is even.
    fn displacement_bound(&self) -> f64 {
        MESH_AMPLIFICATION * LATTICE_DEFECT * self.prestress_ratio
    }

    /// The mirrored Gauss point sees M ε M plus the strain of the odd
    /// displacement (≤ 2× its relative size: the odd field may vary over
    /// one element where the even one varies over the column) and answers
    /// with the lattice's own defect η |σ| on top.
    fn stress_bound(&self) -> f64 {
        2.0 * self.displacement_bound() + LATTICE_DEFECT * self.prestress_ratio
    }
}

/// Two columns of two hex8 each, mirror images about x = 0
/// (`box_mesh` on [−1, 1] × [0, 1] × [0, 1], 2 × 1 × 2 cells), every one of
/// the 32 Gauss points a clone of the lattice RVE: bottom fixed, the top
/// pushed down by w(x) (free in x and y), the confining pressure
/// p₀ = −σ₀_zz of the lattice's initial stress on the free faces (so that
/// the initial state is in equilibrium: without it the free faces of a
/// pre-stressed material carry the unbalanced traction σ₀ n), two load
/// steps of a full Newton iteration with the contact tangent.
fn mirrored_columns() -> MirrorRun {
    let start = std::time::Instant::now();
    let mut base = lattice();
    base.disable_energy_audit();
    let sigma0 = base.stress_voigt();
    let p0 = -sigma0[2];
    // isotropic (the lattice's cubic symmetry), so p₀ balances every face
    assert!(
        (0..3).all(|i| (sigma0[i] + p0).abs() <= 1e-9 * p0) && max_abs(&sigma0[3..]) <= 1e-9 * p0,
        "initial lattice stress {sigma0:?}"
    );
    let d0 = base.contact_tangent(true);
    let mesh = box_mesh(
        ElementKind::Hex8,
        [-1.0, 0.0, 0.0],
        [1.0, 1.0, 1.0],
        [2, 1, 2],
    );
    let mut loads = LoadCase::default();
    let faces = mesh.exterior_faces();
    loads.loads.push(Load {
        name: "confining pressure".to_owned(),
        vector: pressure_load(&mesh, &faces, 1.0),
        factor: Ramp::Table {
            table: vec![[0.0, p0], [1.0, p0]],
        },
    });
    for (n, x) in mesh.nodes.iter().enumerate() {
        if x[2] == 0.0 {
            for c in 0..3 {
                loads.fix(&[n], c, Ramp::Linear(0.0));
            }
        } else if x[2] == 1.0 {
            loads.fix(&[n], 2, Ramp::Linear(-settlement(x[0])));
        }
    }
    let settings = Arc::new(RvePointSettings {
        tangent: TangentSpec::Contact,
        // min_steps above ⌈max|Δε| / max_strain_per_step⌉ (≤ 10 here):
        // mirrored points run the same number of DEM steps whatever the
        // round-off in their strains
        min_steps: 200,
        max_strain_per_step: 1e-6,
        relax_ratio: 1e-6,
        relax_max_steps: 1000,
        fd_perturbation: 1e-6,
    });
    let clock = RveClock::default();
    let mut model = Model::new(mesh, loads, Integration::Full, |_, _| {
        Ok(Box::new(DemRvePoint::new(
            base.clone(),
            d0,
            settings.clone(),
            clock.clone(),
            None,
        )) as Box<dyn MaterialPoint>)
    })
    .expect("model");
    model.gauss_point_prepass = true;
    let step_settings = StepSettings {
        count: 2,
        tolerance: 1e-8,
        displacement_tolerance: 1e-8,
        ..StepSettings::default()
    };
    let summary = model
        .run(&step_settings, &mut |_, _| Ok(()), &mut |_| {})
        .expect("Newton converges");

    // (a) nodes paired with their mirror images by coordinates
    let nodes = &model.mesh.nodes;
    let u = |n: usize| [model.u[3 * n], model.u[3 * n + 1], model.u[3 * n + 2]];
    let max_u = max_abs(&model.u);
    let (mut du, mut centre) = (0.0_f64, 0.0_f64);
    for (n, x) in nodes.iter().enumerate() {
        let m = the_point_at(nodes, mirrored(*x), 1e-12);
        let (a, b) = (u(n), u(m));
        du = du
            .max((b[0] + a[0]).abs())
            .max((b[1] - a[1]).abs())
            .max((b[2] - a[2]).abs());
        if x[0] == 0.0 {
            centre = centre.max(a[0].abs());
        }
    }

    // Gauss points: coordinates x = Σ N_a x_a, stresses, strains B u
    let mut points = Vec::new();
    let mut stresses = Vec::new();
    let mut strains = Vec::new();
    for (e, el) in model.mesh.elements.iter().enumerate() {
        let nn = el.kind.node_count();
        let x = element_coords(&model.mesh, e);
        let mut ue = vec![0.0; 3 * nn];
        for (a, &n) in el.nodes().iter().enumerate() {
            ue[3 * a..3 * a + 3].copy_from_slice(&model.u[3 * n..3 * n + 3]);
        }
        let rule = model.assembler.rule(el.kind);
        for (qp, mp) in rule.iter().zip(&model.states[e].materials) {
            let g = point_gradients(el.kind, &x[..nn], qp.xi).expect("det J > 0");
            let mut p = [0.0; 3];
            for (a, xa) in x[..nn].iter().enumerate() {
                for d in 0..3 {
                    p[d] += g.n[a] * xa[d];
                }
            }
            points.push(p);
            stresses.push(mp.stress());
            strains.push(b_strain(&g, nn, &ue));
        }
    }
    let increments: Vec<Voigt> = stresses
        .iter()
        .map(|s| std::array::from_fn(|i| s[i] - sigma0[i]))
        .collect();
    let max_ds = max_abs(increments.iter().flatten());
    let max_s = max_abs(stresses.iter().flatten());
    // (b) Gauss points paired by mirrored coordinates
    let mut ds = 0.0_f64;
    for (i, p) in points.iter().enumerate() {
        let j = the_point_at(&points, mirrored(*p), 1e-12);
        assert_ne!(i, j, "no Gauss point lies on x = 0");
        let image = mirror_voigt(&stresses[i]);
        ds = ds.max(max_abs(&std::array::from_fn::<f64, 6, _>(|k| {
            stresses[j][k] - image[k]
        })));
    }
    // (c) against the lattice's linear response Δσ = D₀ ε
    let linear: Vec<Voigt> = strains
        .iter()
        .map(|e| std::array::from_fn(|i| (0..6).map(|j| d0[i][j] * e[j]).sum()))
        .collect();
    let scale = max_abs(linear.iter().flatten());
    let linear_defect = increments
        .iter()
        .zip(&linear)
        .map(|(a, b)| max_abs(&std::array::from_fn::<f64, 6, _>(|k| a[k] - b[k])))
        .fold(0.0, f64::max)
        / scale;
    let max_strain = strains
        .iter()
        .map(|e| max_abs(&strain_tensor(e).iter().copied().collect::<Vec<_>>()))
        .fold(0.0, f64::max);
    let spacing = 2.0 * R - OVERLAP;
    let compression = increments
        .iter()
        .fold((0.0_f64, f64::INFINITY), |(hi, lo), s| {
            (hi.max(-s[2]), lo.min(-s[2]))
        });
    MirrorRun {
        displacement_defect: du / max_u,
        stress_defect: ds / max_ds,
        stress_defect_total: ds / max_s,
        max_u,
        centre_plane_ux: centre / max_u,
        linear_defect,
        hertz_bound: spacing * max_strain / (4.0 * OVERLAP),
        compression,
        compression_floor: 0.5 * d0[2][2] * SETTLEMENT,
        prestress_ratio: max_s / max_ds,
        d0_eigenvalues: {
            let e = nalgebra::Matrix6::from_fn(|i, j| d0[i][j])
                .symmetric_eigen()
                .eigenvalues;
            (e.min(), e.max())
        },
        total_cuts: summary.total_cuts,
        steps: summary.steps,
        seconds: start.elapsed().as_secs_f64(),
    }
}

/// Equivariance defect η of one lattice RVE: the bound asserted in
/// `the_cubic_lattice_is_mirror_equivariant` (measured there ≈ 1e-13).
const LATTICE_DEFECT: f64 = 1e-10;

/// How much the mesh may amplify an odd (mirror-antisymmetric) residual
/// into an odd displacement, relative to how the load drives the even
/// one: the stiffness of the loaded mode over the softest odd mode. O(1)
/// for this lattice on four elements (the eigenvalues of D₀ span a factor
/// 2.3, printed); measured 0.61 with an injected defect (module doc).
const MESH_AMPLIFICATION: f64 = 10.0;

#[test]
fn mirrored_hex8_columns_of_lattice_rves_stay_mirror_symmetric() {
    let run = mirrored_columns();
    println!(
        "mirrored columns ({:.1} s): max|u| = {:.3e} m; |u(−x) − M u(x)| / max|u| = {:.2e} \
         (bound {:.2e}); |u_x(x = 0)| / max|u| = {:.2e}; |σ' − MσM| / max|σ − σ₀| = {:.2e} \
         (bound {:.2e}; / max|σ| = {:.2e}); max|σ| / max|σ − σ₀| = {:.2}; eigenvalues of D₀ \
         {:.3e} … {:.3e} Pa; |Δσ − D₀ε| / |D₀ε| = {:.2e} (Hertz term {:.2e}); −Δσ_zz in \
         [{:.1}, {:.1}] Pa (lower bound {:.1}); Newton iterations per step {:?}, last residual \
         ratios {:?}",
        run.seconds,
        run.max_u,
        run.displacement_defect,
        run.displacement_bound(),
        run.centre_plane_ux,
        run.stress_defect,
        run.stress_bound(),
        run.stress_defect_total,
        run.prestress_ratio,
        run.d0_eigenvalues.0,
        run.d0_eigenvalues.1,
        run.linear_defect,
        run.hertz_bound,
        run.compression.1,
        run.compression.0,
        run.compression_floor,
        run.steps.iter().map(|s| s.iterations).collect::<Vec<_>>(),
        run.steps
            .iter()
            .map(|s| s.residual_ratios.last().copied().unwrap_or(f64::NAN))
            .collect::<Vec<_>>(),
    );
    // (c) first: a trivial or unconverged solution would make (a), (b) empty
    assert_eq!(run.steps.len(), 2, "both load steps converged");
    assert_eq!(run.total_cuts, 0, "no step cut");
    for s in &run.steps {
        let last = s.residual_ratios.last().copied().unwrap_or(f64::NAN);
        assert!(last <= 1e-8, "step {}: residual ratio {last:.3e}", s.step);
    }
    assert!(
        run.hertz_bound < 0.1,
        "strains inside the lattice's elastic range"
    );
    assert!(
        run.linear_defect <= 2.0 * run.hertz_bound,
        "Gauss-point stresses off the lattice's linear response: {:.3e} > 2 × {:.3e}",
        run.linear_defect,
        run.hertz_bound
    );
    assert!(
        run.compression.1 >= run.compression_floor,
        "−Δσ_zz = {:.1} Pa below {:.1} Pa",
        run.compression.1,
        run.compression_floor
    );
    // (a) and (b)
    assert!(
        run.displacement_defect <= run.displacement_bound(),
        "displacement mirror defect {:.3e} > {:.3e}",
        run.displacement_defect,
        run.displacement_bound()
    );
    assert!(
        run.centre_plane_ux <= run.displacement_bound(),
        "u_x on x = 0: {:.3e} > {:.3e}",
        run.centre_plane_ux,
        run.displacement_bound()
    );
    assert!(
        run.stress_defect <= run.stress_bound(),
        "Gauss-point stress mirror defect {:.3e} > {:.3e}",
        run.stress_defect,
        run.stress_bound()
    );
}
