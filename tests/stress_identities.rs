//! Algebraic identities between the formulas that hold for *any* state, and
//! the dynamic identities that hold when the motion is consistent with the
//! forces. All are round-off tests: the random states have O(1) N forces on
//! millimetre levers, ~40 terms per sum, so the float error of a sum is
//! ~1e-15 of its magnitude; 1e-12 leaves a factor ~1000 of margin.

mod stress_common;

use fexdem::stress::diagnostics::{boundary_moment, skew_components, volume_moment};
use fexdem::stress::formulas::{all_tensors, FormulaTerms};
use fexdem::stress::input::StressInput;
use stress_common::*;

const ROUND_OFF: f64 = 1e-12;

/// Eq. (6): Drescher − Bagi = (1/V) Σ_p F^p ⊗ (x_p − x0), F^p the resultant
/// of all contact and boundary forces on p.
///
/// Derivation: with f on A, −f on B and l = x_B − x_A,
/// −Σ_I f ⊗ l = Σ_I [f ⊗ (x_A − x0) + (−f) ⊗ (x_B − x0)], and
/// Σ_E f^e ⊗ (x^e − x0) − Σ_E f^e ⊗ (x^e − x_p) = Σ_E f^e ⊗ (x_p − x0);
/// grouping by particle gives Σ_p F^p ⊗ (x_p − x0). Pure algebra: it needs
/// no equilibrium, so it is tested on random non-equilibrium states.
#[test]
fn drescher_minus_bagi_is_resultant_moment_eq6() {
    for seed in 0..20 {
        let input = random_state(seed, 12, 30, 10);
        let t = all_tensors(&input);
        let mut expected = M3::zeros();
        for p in &input.particles {
            expected += p.contact_resultant * (p.position - input.origin).transpose();
        }
        expected /= input.volume;
        let difference = t.drescher - t.bagi;
        // The difference is O(1) of Drescher; compare relative to Drescher.
        let scale = t.drescher.norm();
        assert!(
            (difference - expected).norm() <= ROUND_OFF * scale,
            "seed {seed}: |(D − B) − Σ F⊗x / V| = {:e}, |D| = {scale:e}",
            (difference - expected).norm()
        );
    }
}

/// With m_p a_p = F^p + m_p g (no background damping), Chree's exact average
/// (eq. 7), Drescher − (1/V) Σ_p [m_p (a_p − g) ⊗ (x_p − x0) + N^p], equals
/// `nicot_modified` by eq. (6), and `de_saxce` is its transpose term by
/// term. So de_saxce = nicot_modifiedᵀ for any consistent state; the
/// angular accelerations need not even be consistent for this one.
#[test]
fn de_saxce_is_transpose_of_modified_nicot_in_motion() {
    for seed in 0..20 {
        let mut input = random_state(100 + seed, 10, 25, 8);
        make_consistent(&mut input);
        let t = all_tensors(&input);
        let r = rel(&t.de_saxce, &t.nicot_modified.transpose(), 0.0);
        assert!(r <= ROUND_OFF, "seed {seed}: relative difference {r:e}");
        // ...and the state is really dynamic: Bagi differs from both.
        assert!(rel(&t.bagi, &t.nicot_modified, 0.0) > 1e-6);
    }
}

/// For an inconsistent (random) state the identity must fail: the test
/// above is not vacuous.
#[test]
fn de_saxce_differs_from_modified_nicot_when_accelerations_are_inconsistent() {
    let input = random_state(7, 10, 25, 8);
    let t = all_tensors(&input);
    assert!(rel(&t.de_saxce, &t.nicot_modified.transpose(), 0.0) > 1e-3);
}

/// Eq. (13) as printed, bagi − (1/V) Σ_p (m_p (x_p − x0) ⊗ a^p + (N^p)ᵀ),
/// against Chree's exact average (eq. 7) = nicot_modified = bagi − (1/V) Σ N^p
/// in a consistent dynamic state: for pure translation (Ω = dΩ = 0) the two
/// differ by exactly (1/V) Σ_p m_p (x_p − x0) ⊗ a^p (the paper's
/// inconsistency, DESIGN.md); with rotation the orientation of the spin term
/// adds the skew term (1/V) Σ_p (N^pᵀ − N^p), nonzero when J dΩ + Ω × J Ω ≠ 0.
#[test]
fn modified_de_saxce_differs_from_chree_by_linear_inertia_moment() {
    let mut input = random_state(42, 10, 25, 8);
    for p in &mut input.particles {
        p.angular_velocity = V3::zeros();
        p.angular_acceleration = V3::zeros();
    }
    make_consistent(&mut input);
    for p in &mut input.particles {
        p.angular_acceleration = V3::zeros(); // pure translation
    }
    let terms = FormulaTerms::from_input(&input);
    let chree = terms.nicot_modified();
    assert!(rel(&chree, &terms.de_saxce().transpose(), 0.0) <= ROUND_OFF);
    let gap = terms.acceleration_moment / input.volume;
    assert!(
        gap.norm() > 1e-3 * chree.norm(),
        "the difference is not negligible"
    );
    let r = rel(&(terms.de_saxce_modified() + gap), &chree, 0.0);
    assert!(r <= ROUND_OFF, "relative difference {r:e}");

    // With rotation the spin term's orientation adds (Nᵀ − N)/V.
    let mut input = random_state(43, 10, 25, 8);
    make_consistent(&mut input);
    let terms = FormulaTerms::from_input(&input);
    let spin = (terms.inertial.transpose() - terms.inertial) / input.volume;
    let gap = terms.acceleration_moment / input.volume;
    let r = rel(
        &(terms.de_saxce_modified() + gap + spin),
        &terms.nicot_modified(),
        0.0,
    );
    assert!(r <= ROUND_OFF, "relative difference {r:e}");
}

/// The skew part of De Saxcé is the angular-momentum imbalance:
/// V × skew(de_saxce) = M_V − M_B for any state (with χ = (tr J/2) I − J,
/// which the ellipsoid builder satisfies). Derivation: the skew components
/// of Σ_E (x^e − x0) ⊗ f^e are Σ_E (x^e − x0) × f^e = −M_B; those of
/// m (x_p − x0) ⊗ (g − a) are (x_p − x0) × m (g − a); those of −(N^p)ᵀ are
/// −∫ρ r × a^rel dV = −(J dΩ + Ω × J Ω).
#[test]
fn moment_difference_is_skew_part_of_de_saxce() {
    for seed in 0..10 {
        let input = random_state(200 + seed, 10, 25, 8);
        let t = all_tensors(&input);
        let skew = skew_components(&t.de_saxce) * input.volume;
        let diff = volume_moment(&input) - boundary_moment(&input);
        let scale = boundary_moment(&input).norm() + volume_moment(&input).norm();
        assert!((skew - diff).norm() <= ROUND_OFF * scale, "seed {seed}");
    }
}

/// Eq. (23): when linear and angular momentum balance particle by particle
/// (Euler's equations hold), M_V = M_B and Chree's average is symmetric
/// (De Saxcé, and hence the modified Nicot tensor), while Bagi in motion is
/// not.
#[test]
fn angular_momentum_balance_gives_equal_moments_and_symmetric_chree_average() {
    for seed in 0..10 {
        let mut input = random_state(300 + seed, 10, 25, 8);
        make_consistent(&mut input);
        let mv = volume_moment(&input);
        let mb = boundary_moment(&input);
        assert!((mv - mb).norm() <= ROUND_OFF * mb.norm(), "seed {seed}");
        let t = all_tensors(&input);
        let sym_error = (t.nicot_modified - t.nicot_modified.transpose()).norm();
        assert!(
            sym_error <= ROUND_OFF * t.nicot_modified.norm(),
            "seed {seed}"
        );
        assert!((t.bagi - t.bagi.transpose()).norm() > 1e-6 * t.bagi.norm());
    }
}

fn shifted(input: &StressInput, d: V3, shift_origin: bool) -> StressInput {
    let mut s = input.clone();
    for p in &mut s.particles {
        p.position += d;
    }
    for c in &mut s.internal {
        c.point += d;
        // Recompute the branch vector from the shifted positions, as the
        // engine would.
        c.branch = s.particles[c.b].position - s.particles[c.a].position;
    }
    for e in &mut s.external {
        e.point += d;
    }
    for w in &mut s.walls {
        w.point += d;
    }
    if shift_origin {
        s.origin += d;
    }
    s
}

/// Translation invariance. Bagi, Weber, Nicot and modified Nicot use only
/// relative positions (branch vectors, gaps), so a rigid shift of the whole
/// specimen by 1 m leaves them unchanged even with the origin fixed; every
/// formula is unchanged when the origin moves with the specimen. Tolerance:
/// positions ~1 m carry absolute rounding 1e-16 m on millimetre levers, a
/// relative 1e-13; 1e-11 leaves margin for the sums.
#[test]
fn translation_invariance() {
    let d = V3::new(1.0, -1.0, 1.0) / 3f64.sqrt(); // |d| = 1 m
    let mut input = random_state(5, 12, 30, 10);
    make_consistent(&mut input);
    let base = all_tensors(&input);
    let fixed_origin = all_tensors(&shifted(&input, d, false));
    for (key, a, b) in [
        ("bagi", &base.bagi, &fixed_origin.bagi),
        ("weber", &base.weber, &fixed_origin.weber),
        ("nicot", &base.nicot, &fixed_origin.nicot),
        (
            "nicot_modified",
            &base.nicot_modified,
            &fixed_origin.nicot_modified,
        ),
    ] {
        let r = rel(a, b, 0.0);
        assert!(r <= 1e-11, "{key}: relative change {r:e}");
    }
    // Drescher depends on the origin when Σ_E f^e ≠ 0 (a dynamic state).
    assert!(rel(&base.drescher, &fixed_origin.drescher, 0.0) > 1e-3);
    let moved = all_tensors(&shifted(&input, d, true));
    for ((key, a), (_, b)) in base.entries().into_iter().zip(moved.entries()) {
        let r = rel(a, b, 0.0);
        assert!(
            r <= 1e-11,
            "{key} with moving origin: relative change {r:e}"
        );
    }
}
