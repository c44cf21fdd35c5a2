//! The FE² drained triaxial column against the single-RVE triaxial test
//! (issue 7, "the embedded default's macroscopic response matches the
//! single-RVE triaxial test (homogeneous case) within a stated tolerance").
//! The measurements behind every number here are in docs/verification.md,
//! section "FE² embedded default vs single RVE".
//!
//! `meshes/rve_triaxial_small.toml` is the embedded default
//! (`meshes/rve_triaxial.toml`) with 2 load steps instead of 8: one hex8
//! quarter column, 8 Gauss points, smooth platens, symmetry planes, the
//! same consolidated 200-sphere RVE, 100 kPa lateral pressure and the same
//! axial increment (−0.25 %) per step. The strain is homogeneous up to the
//! shear and bending modes the lateral nodes allow, so the FE problem is
//! one RVE under mixed control solved by Newton.
//!
//! **Reference.** The consolidated RVE driven directly under the RVE's own
//! mixed control (`StrainControl::stress_targets`): the FE² axial
//! increment of each step prescribed over the *same* number of DEM steps as
//! a Gauss-point increment, σ_xx = σ_yy = −p servo-controlled, the shear
//! strain increments of the FE² mean prescribed too (the RVE carries
//! σ_xy ≈ 7–13 kPa at zero shear strain, a fabric effect of 200 spheres,
//! and the FE² element shears by up to ≈ 1e-3: zero shear strain would be
//! another load path), then the *same* relaxation (unbalanced force ratio
//! below the problem's `relax_ratio`, at most `relax_max_steps`). The servo's
//! strain-rate cap is raised to 100 /s (the consolidation stage's value):
//! the default cap of 1 /s is a tenth of the Gauss-point loading rate
//! (2e-6 per 2e-7 s step = 10 /s), and with it the lateral stress of the
//! reference ran away to −2.2 MPa at 2 % strain.
//!
//! **A fifth reference: the FE² protocol on one RVE.** Each increment is
//! the straight strain path of a Gauss point (Δε_xx, Δε_yy, Δε_zz and the
//! shear increments applied together, the Gauss-point ramp and relaxation),
//! the lateral increments found by a quasi-Newton iteration on
//! σ_xx = σ_yy = −p with the relaxed tangent, to the FE²'s own lateral
//! bound b (below). This is the FE² problem without the mesh.
//!
//! **Tolerance, from measured quantities only.**
//! 1. Protocol scatter: the four servo gains α ∈ {0.002, 0.004, 0.007,
//!    0.01} and the straight-path protocol are equally valid ways to load
//!    this RVE along the same macroscopic path. Their spread w = max − min
//!    (per step, per quantity) measures how much the answer depends on the
//!    path inside an increment (the RVE relaxes only to an unbalanced force
//!    ratio ≈ 3e-2 in 1,000 steps). The FE² answer must lie in
//!    [min − t, max + t], t = w + 2 × (Newton term).
//! 2. Newton term: the converged FE² residual r (N, from
//!    `convergence.csv`) bounds the mean lateral stress error: the
//!    residuals of the 4 u_x dofs of the face x = L_x sum to
//!    −A_x (⟨σ_xx⟩ + p) (Σ N_a = x/L_x over that face), so
//!    |⟨σ_xx⟩ + p| ≤ b = 2 r / A_x, A_x = 0.02 m² (asserted on its own, an
//!    identity of the weak form). It maps to σ_zz and ε_v through the
//!    relaxed tangent D of the consolidated RVE (finite differences,
//!    h = 1e-4): δε_lat = D_ll⁻¹ δσ_lat, δσ_zz = D_zl δε_lat. Twice: the
//!    FE² and the one-RVE solve each miss −p by up to b.
//!
//! Run: `cargo test --test coupling_triaxial -- --nocapture` (the small
//! problem; the 8-step default is `--ignored`).

use std::path::{Path, PathBuf};

use fexdem::coupling::{run_coupled, CoupleOptions};
use fexdem::fem::problem::{MaterialSpec, Problem};
use fexdem::rve::{Rve, StrainControl};
use nalgebra::{Matrix2, Matrix3, Vector2};

/// Confining pressure of the problem files (Pa, compression).
const PRESSURE: f64 = 1.0e5;
/// Area of a lateral face of the quarter column, 0.1 m × 0.2 m (m²).
const LATERAL_AREA: f64 = 0.02;
/// Servo gains of the reference protocols (fraction of the stress error
/// removed per step).
const GAINS: [f64; 4] = [0.002, 0.004, 0.007, 0.01];

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fexdem-triaxial-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// One state of the macroscopic response: ⟨σ_xx⟩, ⟨σ_yy⟩, ⟨σ_zz⟩ (Pa,
/// tension positive), ⟨ε_zz⟩, ε_v = tr⟨ε⟩ and the tensor shear strains
/// ε_xy, ε_yz, ε_zx; `lateral` = ⟨ε_xx⟩, ⟨ε_yy⟩.
#[derive(Clone, Copy, Debug)]
struct State {
    sigma: [f64; 3],
    lateral: [f64; 2],
    eps_zz: f64,
    eps_v: f64,
    shear: [f64; 3],
}

/// A CSV file as a header and rows of text fields.
fn read_csv(file: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    (header, rows)
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

/// The rows of `stress_strain.csv` (strains there are tensor components).
fn read_stress_strain(file: &Path) -> Vec<State> {
    let (h, rows) = read_csv(file);
    let c: Vec<usize> = [
        "sigma_xx", "sigma_yy", "sigma_zz", "eps_zz", "eps_v", "eps_xy", "eps_yz", "eps_zx",
        "eps_xx", "eps_yy",
    ]
    .iter()
    .map(|n| column(&h, n))
    .collect();
    rows.iter()
        .map(|r| {
            let v = |k: usize| -> f64 { r[c[k]].parse().expect("number") };
            State {
                sigma: [v(0), v(1), v(2)],
                lateral: [v(8), v(9)],
                eps_zz: v(3),
                eps_v: v(4),
                shear: [v(5), v(6), v(7)],
            }
        })
        .collect()
}

/// The residual (N) with which every load step ended, in step order: its
/// last converged iteration (a step that was cut converges once per
/// sub-step, and the state it hands on is that of the last one).
fn converged_residuals(file: &Path) -> Vec<f64> {
    let (h, rows) = read_csv(file);
    let (step, status, residual) = (
        column(&h, "step"),
        column(&h, "status"),
        column(&h, "residual"),
    );
    let mut last: Vec<(String, f64)> = Vec::new();
    for r in rows.iter().filter(|r| r[status] == "converged") {
        let value = r[residual].parse().expect("residual");
        match last.last_mut() {
            Some((s, v)) if *s == r[step] => *v = value,
            _ => last.push((r[step].clone(), value)),
        }
    }
    last.into_iter().map(|(_, v)| v).collect()
}

/// The Gauss-point increment control of the problem's RVE material.
struct PointControl {
    min_steps: u64,
    max_strain_per_step: f64,
    relax_ratio: f64,
    relax_max_steps: u64,
    fd_perturbation: f64,
}

fn point_control(problem: &Path) -> PointControl {
    let p = Problem::load(problem).expect("problem file");
    match &p.material[0] {
        MaterialSpec::Rve {
            min_steps,
            max_strain_per_step,
            relax_ratio,
            relax_max_steps,
            fd_perturbation,
            ..
        } => PointControl {
            min_steps: *min_steps as u64,
            max_strain_per_step: *max_strain_per_step,
            relax_ratio: *relax_ratio,
            relax_max_steps: *relax_max_steps as u64,
            fd_perturbation: *fd_perturbation,
        },
        _ => panic!("the first material of {} must be an RVE", problem.display()),
    }
}

/// The reference of the module doc with servo gain `gain`, through the FE²
/// strains `path` (cumulative ε_zz and tensor shears per step).
fn direct_triaxial(base: &Rve, pc: &PointControl, gain: f64, path: &[State]) -> Vec<State> {
    let mut rve = base.clone();
    let volume = rve.volume();
    let mut states = Vec::with_capacity(path.len());
    let (mut previous_zz, mut previous_shear) = (0.0, [0.0; 3]);
    for target in path {
        let d: f64 = target.eps_zz - previous_zz;
        let s: Vec<f64> = (0..3)
            .map(|j| target.shear[j] - previous_shear[j])
            .collect();
        previous_zz = target.eps_zz;
        previous_shear = target.shear;
        let largest = s.iter().fold(d.abs(), |m, v| m.max(v.abs()));
        let ramp = (largest / pc.max_strain_per_step).ceil() as u64;
        let control = StrainControl {
            steps: ramp.max(pc.min_steps),
            stress_targets: [Some(-PRESSURE), Some(-PRESSURE), None, None, None, None],
            gain,
            max_strain_rate: 100.0,
            relax_ratio: pc.relax_ratio,
            relax_max_steps: pc.relax_max_steps,
            ..StrainControl::default()
        };
        // tensor components: xy, yz, zx
        let increment = Matrix3::new(0.0, s[0], s[2], s[0], 0.0, s[1], s[2], s[1], d);
        rve.apply_strain(&increment, &control)
            .expect("direct increment");
        let sigma = rve.stress_voigt();
        // the cell integrates L = Δε/(n Δt) at a constant rate, so F grows
        // by exp(Δε): ln(V/V₀) = Σ tr Δε exactly, as the FE² small strain is
        let e = rve.cell().strain_voigt();
        states.push(State {
            sigma: [sigma[0], sigma[1], sigma[2]],
            lateral: [e[0], e[1]],
            eps_zz: target.eps_zz,
            eps_v: (rve.volume() / volume).ln(),
            shear: target.shear,
        });
    }
    states
}

/// The FE² protocol on one RVE: each step is the straight strain path
/// (Δε_xx, Δε_yy, Δε_zz and the FE² shear increments) from the committed
/// state under the Gauss-point control, with the lateral increments found
/// by a quasi-Newton iteration on σ_xx = σ_yy = −p using the relaxed
/// tangent `d` (as the FE² does), started from the FE² increments and
/// stopped at the FE² bound `bounds[k]` (Pa). Returns the states and the
/// iterations per step.
fn straight_path_triaxial(
    base: &Rve,
    pc: &PointControl,
    d: &[[f64; 6]; 6],
    path: &[State],
    bounds: &[f64],
) -> (Vec<State>, Vec<usize>) {
    let inverse = Matrix2::new(d[0][0], d[0][1], d[1][0], d[1][1])
        .try_inverse()
        .expect("lateral tangent invertible");
    let mut committed = base.clone();
    let volume = committed.volume();
    let (mut states, mut iterations) = (Vec::new(), Vec::new());
    let mut previous = State {
        sigma: [0.0; 3],
        lateral: [0.0; 2],
        eps_zz: 0.0,
        eps_v: 0.0,
        shear: [0.0; 3],
    };
    let mut reached = [0.0; 2];
    for (k, target) in path.iter().enumerate() {
        let dz = target.eps_zz - previous.eps_zz;
        let s: Vec<f64> = (0..3)
            .map(|j| target.shear[j] - previous.shear[j])
            .collect();
        let mut a = Vector2::new(
            target.lateral[0] - reached[0],
            target.lateral[1] - reached[1],
        );
        let mut it = 0;
        let trial = loop {
            let increment = Matrix3::new(a[0], s[0], s[2], s[0], a[1], s[1], s[2], s[1], dz);
            let largest = increment.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            let control = StrainControl {
                steps: ((largest / pc.max_strain_per_step).ceil() as u64).max(pc.min_steps),
                relax_ratio: pc.relax_ratio,
                relax_max_steps: pc.relax_max_steps,
                ..StrainControl::default()
            };
            let mut rve = committed.clone();
            rve.apply_strain(&increment, &control)
                .expect("straight increment");
            let sigma = rve.stress_voigt();
            let r = Vector2::new(sigma[0] + PRESSURE, sigma[1] + PRESSURE);
            if r.amax() <= bounds[k] {
                break rve;
            }
            it += 1;
            assert!(
                it <= 20,
                "step {}: the one-RVE Newton did not converge",
                k + 1
            );
            a -= inverse * r;
        };
        committed = trial;
        reached = [reached[0] + a[0], reached[1] + a[1]];
        let sigma = committed.stress_voigt();
        states.push(State {
            sigma: [sigma[0], sigma[1], sigma[2]],
            lateral: reached,
            eps_zz: target.eps_zz,
            eps_v: (committed.volume() / volume).ln(),
            shear: target.shear,
        });
        iterations.push(it);
        previous = *target;
    }
    (states, iterations)
}

/// Newton-error propagators of the relaxed tangent `d` (Voigt, Pa):
/// (‖D_zl D_ll⁻¹‖₁, ‖1ᵀ D_ll⁻¹‖₁) — σ_zz and ε_v per Pa of lateral
/// stress error (each lateral component bounded by the same b).
fn propagators(d: &[[f64; 6]; 6]) -> (f64, f64) {
    let d_ll = Matrix2::new(d[0][0], d[0][1], d[1][0], d[1][1]);
    let inv = d_ll.try_inverse().expect("lateral tangent invertible");
    let zl = Vector2::new(d[2][0], d[2][1]).transpose() * inv;
    let vl = Vector2::new(1.0, 1.0).transpose() * inv;
    (zl.abs().sum(), vl.abs().sum())
}

/// Run `problem`, the five references, print the table and check the
/// tolerances of the module doc.
fn compare(problem: &str, name: &str) {
    let file = repo(problem);
    let pc = point_control(&file);
    let out = scratch(name);
    let options = CoupleOptions {
        quiet: true,
        ..CoupleOptions::default()
    };
    let t0 = std::time::Instant::now();
    run_coupled(&file, &out, &options).expect("coupled run");
    let fe2_seconds = t0.elapsed().as_secs_f64();
    let fe2: Vec<State> = read_stress_strain(&out.join("stress_strain.csv"))
        .into_iter()
        .filter(|s| s.eps_zz != 0.0)
        .collect();
    let residuals = converged_residuals(&out.join("convergence.csv"));
    assert!(!fe2.is_empty(), "no loaded step in stress_strain.csv");
    assert_eq!(residuals.len(), fe2.len(), "one converged row per step");

    let t1 = std::time::Instant::now();
    let (mut base, _) = Rve::from_config_file(&repo("rve/gauss_point.toml")).expect("RVE");
    base.disable_energy_audit();
    let h = pc.fd_perturbation;
    let fd_control = StrainControl {
        steps: ((h.abs() / pc.max_strain_per_step).ceil() as u64).max(pc.min_steps),
        relax_ratio: pc.relax_ratio,
        relax_max_steps: pc.relax_max_steps,
        ..StrainControl::default()
    };
    let d = base
        .finite_difference_tangent(&fd_control, h)
        .expect("relaxed tangent");
    let (to_szz, to_epsv) = propagators(&d);
    let references: Vec<Vec<State>> = GAINS
        .iter()
        .map(|&g| direct_triaxial(&base, &pc, g, &fe2))
        .collect();
    let bounds: Vec<f64> = residuals.iter().map(|r| 2.0 * r / LATERAL_AREA).collect();
    let (straight, straight_iterations) = straight_path_triaxial(&base, &pc, &d, &fe2, &bounds);
    let direct_seconds = t1.elapsed().as_secs_f64();
    println!(
        "{problem}: FE² {fe2_seconds:.1} s, tangent + {} references {direct_seconds:.1} s",
        GAINS.len() + 1
    );
    println!("one-RVE Newton iterations per step: {straight_iterations:?}");
    println!("propagators: dσ_zz/dσ_lat = {to_szz:.3}, dε_v/dσ_lat = {to_epsv:.3e} 1/Pa");
    println!(
        "step  eps_zz    b_lat | sxx_fe2  syy_fe2 | szz_fe2  szz_1rve szz_lo   szz_hi   tol    | epsv_fe2    epsv_1rve   epsv_lo     epsv_hi     tol   (kPa)"
    );
    for (k, a) in fe2.iter().enumerate() {
        let step = k + 1;
        let one = &straight[k];
        // the band of all five protocols: four servo gains and the FE²
        // protocol on one RVE
        let band = |f: &dyn Fn(&State) -> f64| {
            let v: Vec<f64> = references
                .iter()
                .map(|r| f(&r[k]))
                .chain(std::iter::once(f(one)))
                .collect();
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (lo, hi)
        };
        let b_lat = bounds[k];
        // 2. the Newton tolerance bounds the mean lateral stress error
        for i in 0..2 {
            assert!(
                (a.sigma[i] + PRESSURE).abs() <= b_lat * (1.0 + 1e-9),
                "step {step}: lateral stress {i} = {} Pa misses −p by more than 2 r / A = {b_lat} Pa",
                a.sigma[i]
            );
        }
        // scatter w plus the Newton errors of the FE² and of the one-RVE
        // solve (each misses p by up to b)
        let (zlo, zhi) = band(&|s: &State| s.sigma[2]);
        let ztol = (zhi - zlo) + 2.0 * to_szz * b_lat;
        let (vlo, vhi) = band(&|s: &State| s.eps_v);
        let vtol = (vhi - vlo) + 2.0 * to_epsv * b_lat;
        println!(
            "{step:04}  {:+.5}  {:5.2} | {:7.2}  {:7.2} | {:7.2}  {:7.2}  {:7.2}  {:7.2}  {:6.2} | {:+.3e}  {:+.3e}  {:+.3e}  {:+.3e}  {:.1e}",
            a.eps_zz,
            b_lat / 1e3,
            a.sigma[0] / 1e3,
            a.sigma[1] / 1e3,
            a.sigma[2] / 1e3,
            one.sigma[2] / 1e3,
            zlo / 1e3,
            zhi / 1e3,
            ztol / 1e3,
            a.eps_v,
            one.eps_v,
            vlo,
            vhi,
            vtol
        );
        assert!(
            a.sigma[2] >= zlo - ztol && a.sigma[2] <= zhi + ztol,
            "step {step}: σ_zz FE² {} Pa outside the reference band [{zlo}, {zhi}] ± {ztol} Pa",
            a.sigma[2]
        );
        assert!(
            a.eps_v >= vlo - vtol && a.eps_v <= vhi + vtol,
            "step {step}: ε_v FE² {} outside the reference band [{vlo}, {vhi}] ± {vtol}",
            a.eps_v
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_fe2_triaxial_column_follows_the_single_rve_triaxial_test() {
    compare("meshes/rve_triaxial_small.toml", "small");
}

/// The embedded default itself (8 steps).
#[test]
#[ignore]
fn the_embedded_default_follows_the_single_rve_triaxial_test() {
    compare("meshes/rve_triaxial.toml", "default");
}
