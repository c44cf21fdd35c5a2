//! Ellipsoid–ellipsoid narrow phase: penetration depth by minimising the
//! support function of the Minkowski difference over the unit sphere.
//!
//! For a unit direction `u` (from A towards B) the *overlap along u* is
//!
//! `δ(u) = h_A(u) + h_B(-u) = sqrt(uᵀ M_A u) + sqrt(uᵀ M_B u) - u·d`   (m),
//!
//! `M = R A² Rᵀ`, `d = x_B - x_A`. Its gradient is `∇δ = p_A - p_B` with
//! `p_A = s_A(u)`, `p_B = s_B(-u)` the support points, so the stationarity
//! condition on the sphere (tangential part of `∇δ` zero) is exactly the
//! common-normal condition: outward normals `u` at `p_A` and `-u` at `p_B`
//! and `p_A - p_B ∥ u`. The minimum `δ* = min_|u|=1 δ(u)` is the signed
//! penetration depth: positive overlap when the bodies intersect (minimum
//! translation distance), minus the gap when they are apart; any `u` with
//! `δ(u) < 0` is a separating axis.
//!
//! The Riemannian Hessian in the tangent basis `(t1, t2)` of `u` is
//! `H = W_A(u) + W_B(-u) - δ(u) I`, with `W` the tensors of principal radii
//! of curvature at the support points ([`super::curvature::radii_tensor`]);
//! it is positive definite whenever the overlap is smaller than the smallest
//! radius of curvature sum, which is always the case for DEM overlaps.

use super::curvature::{radii_tensor_from, tangent_basis, Sym2};
use super::shape::EllipsoidPose;
use nalgebra::{Matrix3, Vector2, Vector3};
use thiserror::Error;

/// Convergence: when the Newton step computed at an iterate with a positive
/// definite Hessian is shorter than this angle (rad), the step is taken and
/// the support points and overlap are evaluated at the new normal. Newton's
/// error obeys `e_{k+1} ≈ C e_k²` with `C ≈ |∂H/∂u| / (2|H|) ≲ (a/c)³/2`
/// (ratio of the largest to the smallest radius of curvature), so the
/// returned normal is within ≲ (a/c)³ 5e-13 rad of the exact one: below
/// 1e-10 rad for a/c = 4 (1 : 0.5 : 0.25), below 1e-9 rad up to a/c ≈ 12.
/// The overlap error is second order, `~ R e²` < 1e-20 m. The curvature
/// tensors (for R*) are evaluated at the returned normal too.
pub const STEP_TOLERANCE: f64 = 1e-6;
/// Newton iterations per start before giving up on that start.
pub const MAX_ITERATIONS: u32 = 40;
/// Largest rotation of the normal in one step (rad), a trust radius.
const MAX_STEP: f64 = 0.5;
/// Below this step length (rad) with a positive definite Hessian the
/// iteration is in its quadratic region and the line search is skipped
/// (the third-order term `C θ³` is negligible against the decrease `H θ²`
/// for `θ ≪ 1/C`).
const QUADRATIC_REGION: f64 = 1e-3;
/// Armijo sufficient-decrease constant and maximal backtracking halvings.
const ARMIJO: f64 = 1e-4;
const MAX_HALVINGS: u32 = 40;

/// A resolved ellipsoid–ellipsoid contact (global frame, SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EllipsoidContact {
    /// Common unit normal, from A towards B (outward normal of A at `point_a`).
    pub normal: Vector3<f64>,
    /// Overlap δ > 0 (m): penetration depth along `normal`, `(p_A - p_B)·n`.
    pub overlap: f64,
    /// Contact point: middle of the overlap, `(p_A + p_B)/2` (m).
    pub point: Vector3<f64>,
    /// Deepest point of A inside B: support point of A along `normal` (m).
    pub point_a: Vector3<f64>,
    /// Deepest point of B inside A: support point of B along `-normal` (m).
    pub point_b: Vector3<f64>,
    /// Relative curvature tensor `K = S_A + S_B = W_A⁻¹ + W_B⁻¹` (1/m) in
    /// the tangent basis of `normal` ([`relative_curvatures`] are its
    /// eigenvalues).
    ///
    /// [`relative_curvatures`]: Self::relative_curvatures
    pub relative_curvature: Sym2,
    /// Hertz effective radius `R* = sqrt(R' R'') = 1/sqrt(det K)` (m).
    pub radius_effective: f64,
    /// Newton iterations used (all starts together).
    pub iterations: u32,
}

impl EllipsoidContact {
    /// Principal relative curvatures `1/R' ≥ 1/R''` (1/m): the eigenvalues
    /// of `K` (computed on request: the pair loop needs only `R*`).
    pub fn relative_curvatures(&self) -> [f64; 2] {
        let (k1, k2) = self.relative_curvature.eigenvalues();
        [k1, k2]
    }
}

/// Why the narrow phase could not resolve a pair. Never returned for a
/// pair it resolved: a wrong normal is never reported silently.
#[derive(Clone, Copy, Debug, PartialEq, Error)]
pub enum ContactFailure {
    /// A centre, an orientation or an iterate is NaN or infinite.
    #[error("ellipsoid contact: non-finite centre, orientation or iterate")]
    NonFinite,
    /// Newton did not meet the angle tolerance from any start.
    #[error(
        "ellipsoid contact: Newton did not converge in {iterations} iterations \
         (last step {last_step:.3e} rad, overlap estimate {overlap_estimate:.3e} m)"
    )]
    NotConverged {
        iterations: u32,
        last_step: f64,
        overlap_estimate: f64,
    },
    /// The line search found no decrease of δ(u) along a descent direction.
    #[error(
        "ellipsoid contact: line search stalled after {iterations} iterations \
         (overlap estimate {overlap_estimate:.3e} m)"
    )]
    LineSearchStalled {
        iterations: u32,
        overlap_estimate: f64,
    },
}

/// Outcome of [`ellipsoid_contact`].
#[must_use]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactResult {
    /// No overlap (a separating axis was found, or the minimum overlap is ≤ 0).
    Separated,
    /// Overlapping, with the resolved contact geometry.
    Touching(EllipsoidContact),
    /// The method failed; the engine must stop with this reason.
    Failed(ContactFailure),
}

/// Cheap conservative rejection before the narrow phase: `false` only when
/// A and B are certainly farther apart than `margin` (m). Tests the bounding
/// spheres, then the support functions along the centre line (a separating
/// axis test: `δ(u0) < -margin` with `u0 = d/|d|` proves a gap > margin).
#[inline]
pub fn may_touch(a: &EllipsoidPose, b: &EllipsoidPose, margin: f64) -> bool {
    let d = b.center - a.center;
    let dist2 = d.norm_squared();
    if bounding_spheres_apart(a, b, dist2, margin) {
        return false;
    }
    if dist2 == 0.0 {
        return true;
    }
    overlap_along(&a.m, &b.m, &d, &centre_line(a, &d, dist2)) >= -margin
}

/// The bounding spheres of A and B, centres `dist2` (m²) apart, are more
/// than `margin` (m) apart.
#[inline]
fn bounding_spheres_apart(a: &EllipsoidPose, b: &EllipsoidPose, dist2: f64, margin: f64) -> bool {
    let reach = a.shape.bounding_radius() + b.shape.bounding_radius() + margin;
    dist2 > reach * reach
}

/// Overlap along the unit direction `u`: `δ(u) = sqrt(uᵀM_A u) + sqrt(uᵀM_B u) - u·d` (m).
#[inline(always)]
fn overlap_along(ma: &Matrix3<f64>, mb: &Matrix3<f64>, d: &Vector3<f64>, u: &Vector3<f64>) -> f64 {
    u.dot(&(ma * u)).sqrt() + u.dot(&(mb * u)).sqrt() - u.dot(d)
}

/// Support points and overlap at one `u`: the final answer.
struct SupportPair {
    overlap: f64,
    /// `p_A - x_A` and `p_B - x_B` (m).
    offset_a: Vector3<f64>,
    offset_b: Vector3<f64>,
}

/// `p_A - x_A = M_A u / h_A`, `p_B - x_B = -M_B u / h_B`, `δ = h_A + h_B - u·d`.
#[inline(always)]
fn support_pair(
    mau: &Vector3<f64>,
    mbu: &Vector3<f64>,
    ha: f64,
    hb: f64,
    d: &Vector3<f64>,
    u: &Vector3<f64>,
) -> SupportPair {
    SupportPair {
        overlap: ha + hb - u.dot(d),
        offset_a: mau * (1.0 / ha),
        offset_b: mbu * (-1.0 / hb),
    }
}

/// Everything a Newton step needs at one `u`.
struct Evaluation {
    support: SupportPair,
    t1: Vector3<f64>,
    t2: Vector3<f64>,
    /// Tangential gradient `Tᵀ (p_A - p_B)` (m).
    gradient: Vector2<f64>,
    radii_a: Sym2,
    radii_b: Sym2,
}

impl Evaluation {
    /// Riemannian Hessian `W_A + W_B - δ I` (m).
    #[inline(always)]
    fn hessian(&self) -> Sym2 {
        self.radii_a.add(&self.radii_b).shift(-self.support.overlap)
    }

    /// Move along the tangent step and project back onto the sphere.
    #[inline(always)]
    fn retract(&self, u: &Vector3<f64>, step: &Vector2<f64>) -> Vector3<f64> {
        let v = u + self.t1 * step.x + self.t2 * step.y;
        v * (1.0 / v.norm())
    }
}

#[inline(always)]
fn evaluate(
    ma: &Matrix3<f64>,
    mb: &Matrix3<f64>,
    d: &Vector3<f64>,
    u: &Vector3<f64>,
) -> Evaluation {
    let mau = ma * u;
    let mbu = mb * u;
    let ha = u.dot(&mau).sqrt();
    let hb = u.dot(&mbu).sqrt();
    let support = support_pair(&mau, &mbu, ha, hb, d, u);
    let gap_vector = support.offset_a - support.offset_b - d; // p_A - p_B
    let (t1, t2) = tangent_basis(u);
    Evaluation {
        support,
        gradient: Vector2::new(t1.dot(&gap_vector), t2.dot(&gap_vector)),
        radii_a: radii_tensor_from(ma, &mau, ha, &t1, &t2),
        radii_b: radii_tensor_from(mb, &mbu, hb, &t1, &t2),
        t1,
        t2,
    }
}

/// Result of one Newton run from one start.
enum Attempt {
    /// A separating axis was found: `δ(u) < 0` at this unit `u`.
    Separated(Vector3<f64>),
    /// Converged: support points and radii tensors at the final normal,
    /// iterations used.
    Converged(SupportPair, Vector3<f64>, Sym2, Sym2, u32),
    Failed(ContactFailure, u32),
}

/// Safeguarded Newton on the sphere: Levenberg–Marquardt shift when the
/// Hessian is not positive definite, trust radius `MAX_STEP`, Armijo
/// backtracking outside the quadratic region; converged after a full step
/// shorter than `STEP_TOLERANCE` with a positive definite Hessian.
fn newton(ma: &Matrix3<f64>, mb: &Matrix3<f64>, d: &Vector3<f64>, start: &Vector3<f64>) -> Attempt {
    // One division, not three (`normalize` divides every component).
    let mut u = start * (1.0 / start.norm());
    // (A start that separates is caught by the first evaluation, whose
    // overlap is `overlap_along(u)` bit for bit: the pair loop settles
    // near pairs that are apart before Newton, `cached_contact`.)
    let mut iterations = 0;
    let mut last_step = f64::INFINITY;
    loop {
        let e = evaluate(ma, mb, d, &u);
        let overlap = e.support.overlap;
        if !(overlap.is_finite() && e.gradient.x.is_finite() && e.gradient.y.is_finite()) {
            return Attempt::Failed(ContactFailure::NonFinite, iterations);
        }
        if overlap < 0.0 {
            return Attempt::Separated(u);
        }
        if iterations == MAX_ITERATIONS {
            let failure = ContactFailure::NotConverged {
                iterations,
                last_step,
                overlap_estimate: overlap,
            };
            return Attempt::Failed(failure, iterations);
        }
        iterations += 1;
        let hessian = e.hessian();
        let (step, positive_definite) = descent_step(&e, &hessian);
        let length = step.norm();
        last_step = length;
        if positive_definite && length <= STEP_TOLERANCE {
            let normal = e.retract(&u, &step);
            let last = evaluate(ma, mb, d, &normal);
            let support = last.support;
            if !support.overlap.is_finite() {
                return Attempt::Failed(ContactFailure::NonFinite, iterations);
            }
            if support.overlap < 0.0 {
                return Attempt::Separated(normal);
            }
            let (radii_a, radii_b) = (last.radii_a, last.radii_b);
            return Attempt::Converged(support, normal, radii_a, radii_b, iterations);
        }
        if positive_definite && length <= QUADRATIC_REGION {
            u = e.retract(&u, &step);
            continue;
        }
        let slope = e.gradient.dot(&step);
        let mut alpha = 1.0;
        let mut accepted = false;
        for _ in 0..MAX_HALVINGS {
            let trial = e.retract(&u, &(step * alpha));
            let trial_overlap = overlap_along(ma, mb, d, &trial);
            if trial_overlap < 0.0 {
                return Attempt::Separated(trial);
            }
            if trial_overlap <= overlap + ARMIJO * alpha * slope {
                u = trial;
                accepted = true;
                break;
            }
            alpha *= 0.5;
        }
        if !accepted {
            let failure = ContactFailure::LineSearchStalled {
                iterations,
                overlap_estimate: overlap,
            };
            return Attempt::Failed(failure, iterations);
        }
    }
}

/// Newton step `-H⁻¹ g`, with a Levenberg–Marquardt shift when `H` is not
/// safely positive definite (then a step along the negative-curvature
/// direction if the gradient vanishes), clipped to `MAX_STEP`. Returns the
/// step and whether the unshifted Hessian was positive definite.
fn descent_step(e: &Evaluation, hessian: &Sym2) -> (Vector2<f64>, bool) {
    let (positive_definite, scale) = safely_positive_definite(e, hessian);
    let mut step = if positive_definite {
        -hessian.solve(&e.gradient)
    } else {
        let (_, smallest) = hessian.eigenvalues();
        -hessian.shift(-smallest + 1e-2 * scale).solve(&e.gradient)
    };
    if !positive_definite && step.norm() < QUADRATIC_REGION {
        // Stuck at a saddle or a maximum: leave along the negative curvature.
        let major = hessian.major_eigenvector();
        step = Vector2::new(-major.y, major.x) * 1e-2;
    }
    let length = step.norm();
    if length > MAX_STEP {
        step *= MAX_STEP / length;
    }
    (step, positive_definite)
}

/// Whether the Hessian `hessian` of the evaluation `e` is safely positive
/// definite, and the scale of that test (m): the smallest eigenvalue
/// `λ2 = det/λ1 ≥ det/trace` above `1e-9` of the radii of curvature (a
/// cheap sufficient test without a square root).
#[inline(always)]
fn safely_positive_definite(e: &Evaluation, hessian: &Sym2) -> (bool, f64) {
    let scale = e.radii_a.trace() + e.radii_b.trace();
    let test = (hessian.xx > 0.0) & (hessian.det() > 1e-9 * scale * hessian.trace());
    (test, scale)
}

/// A touching pair's contact by the common path of [`cached_contact`],
/// and whether that path applies (`taken`).
#[derive(Clone, Copy, Debug, Default)]
pub struct WarmContact {
    pub taken: bool,
    /// Overlap δ (m) and unit normal A → B.
    pub overlap: f64,
    pub normal: Vector3<f64>,
    /// Support points of A and B from their centres, `p − x` (m).
    pub offset_a: Vector3<f64>,
    pub offset_b: Vector3<f64>,
    /// Hertz R* (m).
    pub radius_effective: f64,
}

/// The common path of [`cached_contact`] for a pair that touched at the
/// last step (`cache` = `warm`, its last normal), with `d = x_B − x_A` and
/// `reach` the sum of the bounding radii (m): no rejection test separates
/// the pair, the warm start is valid, Newton's first step from it is
/// converged (positive definite Hessian, step ≤ [`STEP_TOLERANCE`]) and
/// the contact it gives touches, not above δ along the centre line.
///
/// Written without a branch, so that a batch of pairs runs in SIMD lanes
/// ([`super::lanes`]): every quantity is computed, and `taken` says
/// whether the path applies. When it does, the result is that of
/// [`cached_contact`] bit for bit (the same operations on the same
/// numbers); when it does not, the caller runs [`cached_contact`].
#[inline(always)]
pub fn warm_contact(
    ma: &Matrix3<f64>,
    mb: &Matrix3<f64>,
    d: &Vector3<f64>,
    reach: f64,
    warm: &Vector3<f64>,
) -> WarmContact {
    let dist2 = d.norm_squared();
    // (`bounding_spheres_apart` with margin 0, `centre_line` for d ≠ 0)
    let near = (dist2 > 0.0) & (dist2 <= reach * reach);
    let centre_line = d * (1.0 / dist2.sqrt());
    let centre_overlap = overlap_along(ma, mb, d, &centre_line);
    let finite = |v: &Vector3<f64>| v.x.is_finite() & v.y.is_finite() & v.z.is_finite();
    // (the warm start's filter in `resolve`)
    let warm_valid = finite(warm) & (warm.norm() > 0.5) & (warm.dot(&centre_line) > 0.0);
    // Newton's first iteration (`newton`, `descent_step`)
    let u = warm * (1.0 / warm.norm());
    let e = evaluate(ma, mb, d, &u);
    let overlap = e.support.overlap;
    let first_valid = overlap.is_finite()
        & e.gradient.x.is_finite()
        & e.gradient.y.is_finite()
        & (overlap >= 0.0);
    let hessian = e.hessian();
    let (positive_definite, _) = safely_positive_definite(&e, &hessian);
    let step = -hessian.solve(&e.gradient);
    let converged = positive_definite & (step.norm() <= STEP_TOLERANCE);
    // the converged normal, its support points (`newton`) and `finish`
    let normal = e.retract(&u, &step);
    let last = evaluate(ma, mb, d, &normal);
    let support = last.support;
    // (finite, not separated, accepted against the centre line, touching)
    let touches =
        support.overlap.is_finite() & (support.overlap > 0.0) & (support.overlap <= centre_overlap);
    let (_, radius_effective) = relative_curvature(&last.radii_a, &last.radii_b);
    WarmContact {
        taken: near & (centre_overlap >= 0.0) & warm_valid & first_valid & converged & touches,
        overlap: support.overlap,
        normal,
        offset_a: support.offset_a,
        offset_b: support.offset_b,
        radius_effective,
    }
}

/// The relative curvature `K = W_A⁻¹ + W_B⁻¹` (1/m) and Hertz'
/// `R* = 1/sqrt(det K)` (m) from the radii tensors at the support points.
#[inline(always)]
fn relative_curvature(radii_a: &Sym2, radii_b: &Sym2) -> (Sym2, f64) {
    let relative = radii_a.inverse().add(&radii_b.inverse());
    (relative, 1.0 / relative.det().sqrt())
}

/// Contact of ellipsoids A and B: overlap, common normal (A → B), contact
/// point and Hertz curvature, by safeguarded Newton from `warm_start` (the
/// previous step's normal of this pair, if any), falling back to the cold
/// start (centre line improved by one fixed-point step). See the module doc of
/// [`crate::dem::ellipsoid`] for the method and the failure handling.
pub fn ellipsoid_contact(
    a: &EllipsoidPose,
    b: &EllipsoidPose,
    warm_start: Option<Vector3<f64>>,
) -> ContactResult {
    let d = b.center - a.center;
    if !all_finite(a, b, &d) {
        return ContactResult::Failed(ContactFailure::NonFinite);
    }
    let centre_line = centre_line(a, &d, d.norm_squared());
    let centre_overlap = overlap_along(&a.m, &b.m, &d, &centre_line);
    resolve(a, b, &d, &centre_line, centre_overlap, warm_start).0
}

/// The narrow phase of a pair of the neighbour list, with what it kept of
/// the pair from the last step in `cache` (a unit vector, or zero):
///
/// * while the pair touches (`touching`), the last contact normal, the
///   warm start of Newton;
/// * while it is apart, the last separating axis found: any unit `u` with
///   `δ(u) < 0` proves the pair apart (the minimum of δ is at most δ(u)).
///   A near pair of a Verlet list stays apart for many steps, and this one
///   test then replaces the rejection along the centre line and a cold
///   Newton start. When the old axis no longer separates, the pair takes
///   the path it would have taken without the cache.
///
/// So the outcome is that of [`may_touch`] (margin 0) followed by
/// [`ellipsoid_contact`] warm started from the normal while touching, bit
/// for bit; only the work differs. `cache` is updated: the new normal, a
/// separating axis, or zero.
#[inline]
pub fn cached_contact(
    a: &EllipsoidPose,
    b: &EllipsoidPose,
    cache: &mut Vector3<f64>,
    touching: bool,
) -> ContactResult {
    let d = b.center - a.center;
    let dist2 = d.norm_squared();
    if bounding_spheres_apart(a, b, dist2, 0.0) {
        *cache = Vector3::zeros();
        return ContactResult::Separated;
    }
    if !touching && overlap_along(&a.m, &b.m, &d, cache) < 0.0 {
        // Still apart along the last separating axis (a zero cache gives
        // δ = 0 and never passes).
        return ContactResult::Separated;
    }
    // No finiteness test here: a NaN or an infinity passes every `<` test
    // above and below as false, and Newton reports it (`NonFinite`) from
    // both starts, as `ellipsoid_contact` does.
    let centre_line = centre_line(a, &d, dist2);
    let centre_overlap = overlap_along(&a.m, &b.m, &d, &centre_line);
    if dist2 > 0.0 && centre_overlap < 0.0 {
        *cache = centre_line;
        return ContactResult::Separated;
    }
    let warm = touching.then_some(*cache);
    let (result, axis) = resolve(a, b, &d, &centre_line, centre_overlap, warm);
    match &result {
        ContactResult::Touching(c) => *cache = c.normal,
        ContactResult::Separated => *cache = axis.unwrap_or_else(Vector3::zeros),
        ContactResult::Failed(_) => {}
    }
    result
}

/// Every centre and shape matrix entry is finite (a NaN or an infinity in
/// any of them makes the sum non-finite; the entries, m and m², are far
/// from overflowing).
#[inline]
fn all_finite(a: &EllipsoidPose, b: &EllipsoidPose, d: &Vector3<f64>) -> bool {
    (d.sum() + a.m.sum() + b.m.sum()).is_finite()
}

/// The unit centre line `d/|d|` (`dist2` = |d|²), or A's body z axis when
/// the centres coincide.
#[inline]
fn centre_line(a: &EllipsoidPose, d: &Vector3<f64>, dist2: f64) -> Vector3<f64> {
    if dist2 > 0.0 {
        d * (1.0 / dist2.sqrt())
    } else {
        a.rotation.column(2).into_owned()
    }
}

/// Newton from the warm start, then from the cold start, given the centre
/// line and the overlap along it. Returns the result and, when apart, the
/// separating axis that proved it (if Newton found one). Inlined into
/// [`cached_contact`], so that the result is built in place rather than
/// copied out (its memmove was 3 % of an ellipsoid step).
#[inline]
fn resolve(
    a: &EllipsoidPose,
    b: &EllipsoidPose,
    d: &Vector3<f64>,
    centre_line: &Vector3<f64>,
    centre_overlap: f64,
    warm_start: Option<Vector3<f64>>,
) -> (ContactResult, Option<Vector3<f64>>) {
    let mut spent = 0;
    // A warm start must point from A towards B (a stale normal of the pair
    // taken in the other order is ignored), and its minimum is accepted only
    // if it is not above δ along the centre line, an upper bound of the
    // global minimum: this rejects the spurious far-side minima of δ(u)
    // that flat grains have (radii of curvature larger than the width).
    let warm = warm_start
        .filter(|w| w.iter().all(|x| x.is_finite()) && w.norm() > 0.5 && w.dot(centre_line) > 0.0);
    if let Some(w) = warm {
        match newton(&a.m, &b.m, d, &w) {
            Attempt::Separated(axis) => return (ContactResult::Separated, Some(axis)),
            Attempt::Converged(s, u, ra, rb, n) if s.overlap <= centre_overlap => {
                return (finish(a, b, &s, &u, &ra, &rb, n), None)
            }
            Attempt::Converged(.., n) | Attempt::Failed(_, n) => spent = n,
        }
    }
    let (start, start_overlap) = cold_start(&a.m, &b.m, d, centre_line, centre_overlap);
    if start_overlap < 0.0 {
        return (ContactResult::Separated, Some(start));
    }
    match newton(&a.m, &b.m, d, &start) {
        Attempt::Separated(axis) => (ContactResult::Separated, Some(axis)),
        Attempt::Converged(s, u, ra, rb, n) => (finish(a, b, &s, &u, &ra, &rb, spent + n), None),
        Attempt::Failed(failure, _) => (ContactResult::Failed(failure), None),
    }
}

/// Cold start. At the solution the support point of the Minkowski
/// difference is `N(u) u = d + δ u ≈ d`, with `N(u) = M_A/h_A(u) + M_B/h_B(u)`
/// and `h = sqrt(uᵀ M u)`; one fixed-point step from the centre line `u0`
/// gives `u1 ∝ N(u0)⁻¹ d` (exact for spheres and for identical aligned
/// ellipsoids). `N⁻¹ d` is computed as `adj(N) d` (only the direction is
/// needed). The lower of `δ(u0)` (given, `overlap0`), `δ(u1)` is kept, so
/// the descent that follows never ends above `δ(u0)`; returned with its δ.
fn cold_start(
    ma: &Matrix3<f64>,
    mb: &Matrix3<f64>,
    d: &Vector3<f64>,
    u0: &Vector3<f64>,
    overlap0: f64,
) -> (Vector3<f64>, f64) {
    let n = ma * (1.0 / u0.dot(&(ma * u0)).sqrt()) + mb * (1.0 / u0.dot(&(mb * u0)).sqrt());
    let adjugate = Matrix3::new(
        n[(1, 1)] * n[(2, 2)] - n[(1, 2)] * n[(2, 1)],
        n[(0, 2)] * n[(2, 1)] - n[(0, 1)] * n[(2, 2)],
        n[(0, 1)] * n[(1, 2)] - n[(0, 2)] * n[(1, 1)],
        n[(1, 2)] * n[(2, 0)] - n[(1, 0)] * n[(2, 2)],
        n[(0, 0)] * n[(2, 2)] - n[(0, 2)] * n[(2, 0)],
        n[(0, 2)] * n[(1, 0)] - n[(0, 0)] * n[(1, 2)],
        n[(1, 0)] * n[(2, 1)] - n[(1, 1)] * n[(2, 0)],
        n[(0, 1)] * n[(2, 0)] - n[(0, 0)] * n[(2, 1)],
        n[(0, 0)] * n[(1, 1)] - n[(0, 1)] * n[(1, 0)],
    );
    let x = adjugate * d;
    let norm = x.norm();
    if !(norm > 0.0 && norm.is_finite()) {
        return (*u0, overlap0);
    }
    let u1 = x * (1.0 / norm);
    let overlap1 = overlap_along(ma, mb, d, &u1);
    if overlap1 < overlap0 {
        (u1, overlap1)
    } else {
        (*u0, overlap0)
    }
}

/// Assemble the contact from the converged support points and radii.
#[inline]
fn finish(
    a: &EllipsoidPose,
    b: &EllipsoidPose,
    support: &SupportPair,
    normal: &Vector3<f64>,
    radii_a: &Sym2,
    radii_b: &Sym2,
    iterations: u32,
) -> ContactResult {
    if support.overlap <= 0.0 {
        return ContactResult::Separated;
    }
    let point_a = a.center + support.offset_a;
    let point_b = b.center + support.offset_b;
    let (relative, radius_effective) = relative_curvature(radii_a, radii_b);
    ContactResult::Touching(EllipsoidContact {
        normal: *normal,
        overlap: support.overlap,
        point: 0.5 * (point_a + point_b),
        point_a,
        point_b,
        relative_curvature: relative,
        radius_effective,
        iterations,
    })
}
