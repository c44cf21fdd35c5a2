//! Tri-axial ellipsoids: shape, mass properties, curvature, and the exact
//! contact geometry the Hertz–Mindlin law needs (overlap δ, unit normal,
//! contact point, effective radius R*), as pure functions of plain values.
//!
//! * [`shape`]: [`Ellipsoid`] (semi-axes `a ≥ b ≥ c`, validated), volume
//!   `4/3 π abc`, principal inertia `m/5 (b²+c², a²+c², a²+b²)`, and
//!   [`EllipsoidPose`] (centre + unit quaternion body → global) with the
//!   support function `s(u) = x_c + R A² Rᵀ u / |A Rᵀ u|`, the global
//!   inertia `J = R diag Rᵀ` and `chi = (tr J/2) I - J = (m/5) R A² Rᵀ`.
//! * [`curvature`]: principal curvatures and directions at a surface point,
//!   radii-of-curvature tensor from the support function, and the Hertz
//!   radius `R* = sqrt(R' R'')` (choice justified there).
//! * [`plane`]: exact ellipsoid–wall contact through the support point
//!   along `-n`.
//! * [`contact`]: ellipsoid–ellipsoid contact, the cheap rejection test
//!   [`may_touch`], and [`cached_contact`], the two together as the pair
//!   loop runs them, with the pair's warm start or last separating axis;
//!   [`contact::warm_contact`], the common path of a pair that touched at
//!   the last step, written without a branch.
//! * [`lanes`]: that common path for a batch of pairs in SIMD lanes, the
//!   scalar result bit for bit.
//!
//! # Ellipsoid–ellipsoid method
//!
//! The signed penetration depth is the minimum over unit directions `u` of
//! the support function of the Minkowski difference `A - B`,
//! `δ(u) = sqrt(uᵀ M_A u) + sqrt(uᵀ M_B u) - u·(x_B - x_A)`, `M = R A² Rᵀ`.
//! Its stationary points are exactly the common-normal configurations
//! (support points `p_A = s_A(u)`, `p_B = s_B(-u)` with `p_A - p_B ∥ u`), so
//! the minimiser gives the normal `u` (A → B), the overlap `δ = (p_A - p_B)·u`
//! and the contact point `(p_A + p_B)/2` (middle of the overlap, DESIGN.md).
//! Any `u` with `δ(u) < 0` is a separating axis, which makes the rejection
//! exact and the same function serves separated and touching pairs.
//!
//! The minimisation is Newton's method on the sphere in a local tangent
//! basis, with the analytic 2×2 Hessian `W_A + W_B - δ I` (W the tensors of
//! principal radii of curvature at the support points — the same tensors
//! give the relative curvature `K = W_A⁻¹ + W_B⁻¹` for Hertz at no extra
//! cost). Safeguards: a Levenberg–Marquardt shift when the Hessian is not
//! positive definite (far from the solution with elongated shapes), a trust
//! radius of 0.5 rad per step, and Armijo backtracking; `δ(u)` therefore
//! decreases monotonically from the start, which is either the warm start
//! (the previous step's normal, kept per contact by the engine) or, cold,
//! the better of the centre-to-centre direction `u0` and one fixed-point
//! step `u1 ∝ (M_A/h_A(u0) + M_B/h_B(u0))⁻¹ d` (the Minkowski support point
//! must be ≈ d; exact for spheres and identical aligned ellipsoids).
//!
//! **Convergence**: a Newton step shorter than [`contact::STEP_TOLERANCE`]
//! = 1e-6 rad computed with a positive definite Hessian (a true minimum);
//! the step is taken and the support points and curvatures are evaluated
//! at the new normal. By quadratic convergence the normal is then within
//! ≲ (a/c)³ 5e-13 rad of the exact one (< 1e-10 rad at aspect
//! 1 : 0.5 : 0.25) and the overlap within ~1e-20 m. A warm start from the
//! previous DEM step (normal change ≲ 1e-6 rad) thus costs one Newton step.
//!
//! **Failure handling**: if a start does not converge in
//! [`contact::MAX_ITERATIONS`] iterations, its line search stalls, or an
//! iterate is not finite, the iteration restarts from the cold start
//! (when it began from a warm start). A warm start is also
//! discarded when it points from B to A, or when its minimum lies above
//! `δ(centre line)` (then it is not the global minimum: flat grains have a
//! spurious far-side minimum of `δ(u)`). From the cold start the descent
//! is monotone, so the result never exceeds `δ(centre line)`. If the cold
//! start fails too, [`ContactResult::Failed`] names the reason ([`ContactFailure`]); the
//! engine must stop with it. A wrong normal is never returned silently.
//!
//! **Validity**: for overlaps smaller than the smallest sum of radii of
//! curvature `c_A²/a_A + c_B²/a_B` (Blaschke's rolling theorem applied to
//! `A - B`) the minimum is unique near the contact and equals the minimum
//! translation distance; DEM overlaps (1e-8 to 1e-5 m on mm grains) are
//! far inside this range.
//!
//! # Finding: the oedometer collapse at 2.5 MPa was the time step, not the narrow phase
//!
//! Driven beyond 12 % axial strain at dt = 5e-7 s, the 200-ellipsoid
//! oedometer (`rve/ellipsoid_oedometer.toml`, ξ = 0.85) jammed, reached
//! σ_zz = −2.35 MPa (Z = 4.1) and then lost most contacts within ~3,000
//! steps (Z → 1.3, kinetic energy ×30). A step-by-step dump of every contact
//! (normal turn and overlap change per step, by pair) showed the narrow
//! phase sound up to the collapse: normals turned ≲ 1.4e-3 rad per step,
//! overlaps ≤ 2.4e-5 m (≤ 3 % of the validity limit `c_A²/a_A + c_B²/a_B`
//! above), no failure, no contact lost at a finite overlap (> 2e-6 m) from
//! one step to the next. What it showed instead were
//! pairs whose overlap alternated between 1.2e-5 and 1.4e-5 m from one step
//! to the next — the period-2 mode of an unstable explicit integrator —
//! at small grains with five stiff contacts. Each contact passed the
//! per-contact limit (ω Δt ≈ 0.55 < 0.6), but the explicit normal damping
//! `c_n = 2 ξ sqrt(m* k_n)` and the stiffnesses of all contacts of a grain
//! add: `B = Δt Σ c_n/m ≈ 2.8`, `A + 2B ≈ 6`, beyond the limit
//! `A + 2B ≤ 4` of the scheme (`crate::dem::stability`, which now stops such
//! a run and names the Δt that is safe). With dt = 2e-7 s the same bed
//! stiffens smoothly to −10 MPa at 14.6 % without losing a contact. No
//! sign of a warm start on a wrong root (the normals stayed continuous),
//! of a `Failed` pair (it stops the run) or of the wall contacts.

pub mod contact;
pub mod curvature;
pub mod lanes;
pub mod plane;
pub mod shape;

pub use contact::{
    cached_contact, ellipsoid_contact, may_touch, ContactFailure, ContactResult, EllipsoidContact,
};
pub use curvature::{hertz_radius, PrincipalCurvatures};
pub use plane::{ellipsoid_plane_contact, plane_overlap, PlaneContact};
pub use shape::{Ellipsoid, EllipsoidPose, ShapeError};
