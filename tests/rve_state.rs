//! Commit/revert by clone, the binary checkpoint (round trip, restart,
//! refusal of damaged data) and the mixed strain/stress control of the RVE.
#![allow(clippy::needless_range_loop)] // tensor components read best by index
mod common_rve;

use common_rve::{periodic_rve_of, walled_lattice};
use fexdem::rve::{Boundary, Cell, Rve, StrainControl};
use nalgebra::{Matrix3, Vector3};

const R: f64 = 1.0e-3;
const OVERLAP: f64 = 2.0e-7;

/// A frictional lattice (μ = 0.5) after a shear increment, so the contacts
/// carry tangential history.
fn sheared() -> Rve {
    let mut rve = walled_lattice(3, R, 2.0 * R - OVERLAP, 0.5, 2e-7);
    let shear = Matrix3::new(0.0, 1e-5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let control = StrainControl {
        steps: 200,
        relax_max_steps: 300,
        ..StrainControl::default()
    };
    rve.apply_strain(&shear, &control).expect("shear");
    rve
}

fn trial_control() -> StrainControl {
    StrainControl {
        steps: 150,
        relax_max_steps: 200,
        relax_ratio: 1e-30,
        ..StrainControl::default()
    }
}

fn bits(s: &[f64; 6]) -> [u64; 6] {
    s.map(f64::to_bits)
}

#[test]
fn trial_revert_trial_is_bit_identical() {
    let committed = sheared();
    let increment = Matrix3::new(-2e-6, 0.0, 0.0, 0.0, 1e-6, 3e-7, 0.0, 3e-7, 0.0);
    let mut first = committed.clone();
    first.apply_strain(&increment, &trial_control()).unwrap();
    // Revert = go back to the committed clone, then the same trial again.
    let mut second = committed.clone();
    second.apply_strain(&increment, &trial_control()).unwrap();
    assert_eq!(bits(&first.stress_voigt()), bits(&second.stress_voigt()));
    assert_eq!(first.to_checkpoint(), second.to_checkpoint());
    // The trial really changed the stress (the test is not vacuous).
    assert_ne!(bits(&first.stress_voigt()), bits(&committed.stress_voigt()));
}

#[test]
fn checkpoint_round_trip_and_restart_are_bit_identical() {
    let rve = sheared();
    let bytes = rve.to_checkpoint();
    let restored = Rve::from_checkpoint(&bytes).expect("decode");
    assert_eq!(restored.to_checkpoint(), bytes);
    assert_eq!(bits(&restored.stress_voigt()), bits(&rve.stress_voigt()));
    // Uninterrupted run vs. a run stopped at the checkpoint and restarted.
    let increment = Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -3e-6);
    let mut straight = rve.clone();
    straight.apply_strain(&increment, &trial_control()).unwrap();
    let mut restarted = Rve::from_checkpoint(&bytes).unwrap();
    restarted
        .apply_strain(&increment, &trial_control())
        .unwrap();
    assert_eq!(restarted.to_checkpoint(), straight.to_checkpoint());
    assert_eq!(
        bits(&restarted.stress_voigt()),
        bits(&straight.stress_voigt())
    );
}

/// The lattice re-sorted along the Morton curve (stored x-major, it is not
/// in z-order) and set to re-sort at every build: the checkpoint keeps the
/// particles' ids and the sort, and a restart continues bit for bit.
#[test]
fn a_resorted_rve_keeps_its_ids_and_its_sort_through_a_checkpoint() {
    let side = 3.0 * (2.0 * R - OVERLAP);
    let mut system = walled_lattice(3, R, 2.0 * R - OVERLAP, 0.5, 2e-7)
        .system()
        .clone();
    system.neighbours.sort_every = 1;
    system.resort_now().expect("walls, not a periodic cell");
    let ids = system.particles.id.clone();
    assert!(
        ids.iter().enumerate().any(|(k, &id)| id as usize != k),
        "the re-sort moved no particle"
    );
    let cell = Cell::new(
        Boundary::Walls { first_wall: 0 },
        Vector3::zeros(),
        Vector3::repeat(side),
    );
    let mut rve = Rve::new(system, cell).expect("cell");
    let shear = Matrix3::new(0.0, 1e-5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    rve.apply_strain(&shear, &trial_control()).expect("shear");
    let bytes = rve.to_checkpoint();
    let restored = Rve::from_checkpoint(&bytes).expect("decode");
    assert_eq!(restored.system().particles.id, rve.system().particles.id);
    assert_eq!(restored.system().neighbours.sort_every, 1);
    let increment = Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -3e-6);
    let mut straight = rve.clone();
    straight.apply_strain(&increment, &trial_control()).unwrap();
    let mut restarted = restored;
    restarted
        .apply_strain(&increment, &trial_control())
        .unwrap();
    assert_eq!(restarted.to_checkpoint(), straight.to_checkpoint());
}

/// The periodic lattice, its spheres listed out of order (row k holds
/// lattice sphere 13 k mod 27), re-sorted at every build, its skin 1e-8 m so
/// that a shear of 2e-5 rebuilds the list through the images: its stress
/// and its contacts by id — forces, branch vectors, and contact points
/// beside the lower id, also for the contacts across the cell's faces,
/// whose stored first body a re-sort may make the higher id — are those of
/// the lattice that is not re-sorted, to round-off (relative 1e-12: a few
/// hundred steps of a contact network at rest but for the shear).
#[test]
fn a_periodic_rve_that_resorts_reads_as_one_that_does_not() {
    let pitch = 2.0 * R - OVERLAP;
    let mut particles = walled_lattice(3, R, pitch, 0.5, 2e-7)
        .system()
        .particles
        .clone();
    particles.permute(&(0..27).map(|k| (13 * k) % 27).collect::<Vec<_>>());
    particles.id = (0..27).collect();
    let run = |sort_every: u64| {
        let lattice = periodic_rve_of(particles.clone(), 3.0 * pitch, 0.5, 2e-7);
        let mut system = lattice.system().clone();
        system.neighbours.sort_every = sort_every;
        system.neighbours.skin = 1e-8;
        let mut rve = Rve::new(system, lattice.cell().clone()).expect("cell");
        let shear = Matrix3::new(0.0, 2e-5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        rve.apply_strain(&shear, &trial_control()).expect("shear");
        rve
    };
    let (plain, sorted) = (run(0), run(1));
    let system = sorted.system();
    assert!(
        system.neighbours.builds >= 3,
        "{} builds",
        system.neighbours.builds
    );
    assert!(
        system
            .particles
            .id
            .iter()
            .enumerate()
            .any(|(k, &id)| id as usize != k),
        "the re-sort moved no particle"
    );
    let (a, b) = (plain.stress_voigt(), sorted.stress_voigt());
    let scale = a.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    for k in 0..6 {
        assert!(
            (a[k] - b[k]).abs() <= 1e-12 * scale,
            "stress {k}: {} against {}",
            a[k],
            b[k]
        );
    }
    let contacts = |rve: &Rve| {
        let mut input = rve.system().stress_input(&Default::default());
        input.internal.sort_by_key(|c| (c.a, c.b));
        input
    };
    let (p, q) = (contacts(&plain), contacts(&sorted));
    assert_eq!(p.internal.len(), q.internal.len());
    let force = p.internal.iter().fold(0.0f64, |m, c| m.max(c.force.norm()));
    for (c, d) in p.internal.iter().zip(&q.internal) {
        assert_eq!((c.a, c.b), (d.a, d.b));
        assert!(
            (c.force - d.force).norm() <= 1e-12 * force,
            "contact ({}, {})",
            c.a,
            c.b
        );
        assert!(
            (c.branch - d.branch).norm() <= 1e-12 * R,
            "branch ({}, {})",
            c.a,
            c.b
        );
        assert!(
            (c.point - d.point).norm() <= 1e-12 * R,
            "point ({}, {})",
            c.a,
            c.b
        );
        // the point lies beside particle a, not a cell away
        let beside = (d.point - q.particles[d.a].position).norm();
        assert!(
            beside < 1.5 * R,
            "contact ({}, {}) is {beside:.3e} m from a",
            d.a,
            d.b
        );
    }
}

#[test]
fn damaged_checkpoints_are_refused() {
    let bytes = sheared().to_checkpoint();
    let message = |b: &[u8]| Rve::from_checkpoint(b).expect_err("must fail").to_string();
    assert!(message(&bytes[..bytes.len() - 1]).contains("truncated"));
    assert!(message(&bytes[..10]).contains("truncated"));
    let mut flipped = bytes.clone();
    let middle = bytes.len() / 2;
    flipped[middle] ^= 0x10;
    assert!(message(&flipped).contains("checksum"));
    let mut foreign = bytes.clone();
    foreign[0] = b'X';
    assert!(message(&foreign).contains("magic"));
    let mut future = bytes;
    future[8] = 99;
    assert!(message(&future).contains("version"));
}

/// Mixed control on the frictionless lattice: ε_zz prescribed, σ_xx and
/// σ_yy servo-controlled to 0.95 σ₀. The lattice has no Poisson coupling, so
/// the lateral contacts must unload from δ to δ' with F(δ') = 0.95 F(δ)
/// (Hertz: δ' = 0.95^(2/3) δ, up to the (1+ε) area factors of 3e-6), i.e.
/// the lateral strain ε = (δ − δ') / s.
#[test]
fn mixed_control_holds_the_lateral_stress() {
    let s = 2.0 * R - OVERLAP;
    let mut rve = walled_lattice(3, R, s, 0.0, 2e-7);
    let sigma0 = rve.stress_voigt()[0];
    let target = 0.95 * sigma0;
    let control = StrainControl {
        steps: 2000,
        stress_targets: [Some(target), Some(target), None, None, None, None],
        relax_ratio: 1e-8,
        relax_max_steps: 100_000,
        stress_tolerance: Some(1e-5),
        ..StrainControl::default()
    };
    let axial = Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1e-6);
    let report = rve.apply_strain(&axial, &control).expect("triaxial");
    eprintln!("{report:?}");
    assert!(report.relaxed, "not relaxed: {report:?}");
    let residual = report.servo_residual.unwrap();
    assert!(residual < 1e-5, "servo residual {residual:.2e}");
    for k in 0..2 {
        let err = (rve.stress_voigt()[k] - target).abs() / target.abs();
        assert!(err <= 1e-5, "σ_{k}{k} off target by {err:.2e}");
    }
    let expected = OVERLAP * (1.0 - 0.95_f64.powf(2.0 / 3.0)) / s;
    for k in 0..2 {
        let eps = report.strain[k];
        let err = (eps - expected).abs() / expected;
        assert!(
            err < 2e-3,
            "lateral strain {eps:.6e}, expected {expected:.6e} (error {err:.2e})"
        );
    }
    assert!(
        (report.strain[2] + 1e-6).abs() < 1e-12,
        "axial strain {}",
        report.strain[2]
    );
}

/// Objectivity: a rigid rotation of the walled RVE (skew L: 0.05 rad about
/// z, after an anisotropic compression) leaves the principal stresses
/// unchanged and rotates the tensor, σ' = Q σ Qᵀ, both to < 1e-3 relative.
/// (The affine step map exp(Δt L) is orthogonal for a skew L; the map
/// I + Δt L would stretch the cell by θ²/(2n), ~1e-3 of this stress.)
#[test]
fn rigid_rotation_keeps_the_principal_stresses() {
    let mut rve = walled_lattice(3, R, 2.0 * R - OVERLAP, 0.0, 2e-7);
    let relax = StrainControl {
        steps: 2000,
        relax_ratio: 1e-9,
        relax_max_steps: 100_000,
        ..StrainControl::default()
    };
    let squeeze = Matrix3::new(-1e-5, 0.0, 0.0, 0.0, -4e-6, 0.0, 0.0, 0.0, 0.0);
    rve.apply_strain(&squeeze, &relax).unwrap();
    let before = rve.stress();
    let theta = 0.05;
    let spin = Matrix3::new(0.0, -theta, 0.0, theta, 0.0, 0.0, 0.0, 0.0, 0.0);
    let rotate = StrainControl {
        steps: 20_000,
        ..relax.clone()
    };
    let report = rve.apply_strain(&spin, &rotate).unwrap();
    assert!(report.relaxed, "{report:?}");
    let after = rve.stress();
    let principal = |s: &Matrix3<f64>| {
        let mut e: Vec<f64> = s.symmetric_eigenvalues().iter().copied().collect();
        e.sort_by(f64::total_cmp);
        e
    };
    let (p0, p1) = (principal(&before), principal(&after));
    let scale = p0.iter().map(|x| x.abs()).fold(0.0, f64::max);
    for (a, b) in p0.iter().zip(&p1) {
        assert!(
            (a - b).abs() < 1e-3 * scale,
            "principal stresses {p0:?} → {p1:?}"
        );
    }
    let q = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), theta);
    let expected = q.matrix() * before * q.matrix().transpose();
    let err = (after - expected).norm() / before.norm();
    assert!(err < 1e-3, "σ' − Q σ Qᵀ: relative {err:.2e}");
    eprintln!("principal {p0:?} → {p1:?}, rotated-tensor error {err:.2e}");
}
