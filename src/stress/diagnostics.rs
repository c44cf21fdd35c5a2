//! Diagnostics that accompany the stress tensors: asymmetry indices and
//! invariants of a tensor, the two sides of the angular-momentum balance
//! (eq. 23), wall tractions for the Cauchy check, and packing descriptors.

use nalgebra::{Matrix3, Vector3};

use super::input::{ExternalSource, StressInput};

// ---------------------------------------------------------------- tensors --

/// Eq. (24), relative asymmetry index (dimensionless):
/// `RAI = ‖(σ − σᵀ)/2‖_F / ‖(σ + σᵀ)/2 with zeroed diagonal‖_F`.
///
/// `None` when the denominator is zero (no symmetric shear part), where the
/// index is undefined.
pub fn rai(sigma: &Matrix3<f64>) -> Option<f64> {
    let skew = (sigma - sigma.transpose()) * 0.5;
    let mut sym_shear = (sigma + sigma.transpose()) * 0.5;
    sym_shear.fill_diagonal(0.0);
    let denominator = sym_shear.norm();
    (denominator > 0.0).then(|| skew.norm() / denominator)
}

/// Eq. (25), absolute asymmetry `AA = ‖σ − σᵀ‖_F` (Pa).
pub fn aa(sigma: &Matrix3<f64>) -> f64 {
    (sigma - sigma.transpose()).norm()
}

/// Mean stress `p = tr σ / 3` (Pa; negative in compression).
pub fn mean_stress(sigma: &Matrix3<f64>) -> f64 {
    sigma.trace() / 3.0
}

/// Von Mises deviatoric invariant `q = sqrt(3/2 s:s)` (Pa), with
/// `s = sym(σ) − p I` the deviator of the **symmetric part** of σ (the skew
/// part is reported separately by RAI and AA). For triaxial states
/// `σ = diag(σ1, σ3, σ3)`, `q = |σ1 − σ3|`.
pub fn deviatoric_q(sigma: &Matrix3<f64>) -> f64 {
    let mut s = (sigma + sigma.transpose()) * 0.5;
    let p = mean_stress(sigma);
    for i in 0..3 {
        s[(i, i)] -= p;
    }
    (1.5 * s.norm_squared()).sqrt()
}

/// The three independent skew components of `m`, ordered (yz, zx, xy):
/// `(m_yz − m_zy, m_zx − m_xz, m_xy − m_yx)`. For `m = x ⊗ f` this is the
/// cross product `x × f`, so it is the axial vector of `m − mᵀ`.
pub fn skew_components(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        m[(1, 2)] - m[(2, 1)],
        m[(2, 0)] - m[(0, 2)],
        m[(0, 1)] - m[(1, 0)],
    )
}

// ---------------------------------------------------------------- moments --

/// Left-hand side of eq. (23), the volume moment (N m), as the vector
/// (yz, zx, xy) of `∫_V (x_i f_j − x_j f_i) dV` with `f = ρ (g − ẍ)`:
///
/// `M_V = Σ_p [ (x_p − x0) × m_p (g − a_p) − (J_p dΩ_p + Ω_p × J_p Ω_p) ]`.
///
/// Derivation: in a rigid particle `x = x_p + r`,
/// `ẍ = a_p + dΩ × r + Ω × (Ω × r)` and `∫ ρ r dV = 0`, so
/// `∫ (x − x0) × ρ (g − ẍ) dV = (x_p − x0) × m_p (g − a_p) − ∫ ρ r × ẍ dV`
/// with `∫ ρ r × (dΩ × r) dV = J dΩ` and `∫ ρ r × (Ω × (Ω × r)) dV = Ω × J Ω`:
/// the rate of change of the particle's spin angular momentum.
pub fn volume_moment(input: &StressInput) -> Vector3<f64> {
    let mut moment = Vector3::zeros();
    for p in &input.particles {
        let lever = p.position - input.origin;
        let spin_rate = p.inertia * p.angular_acceleration
            + p.angular_velocity.cross(&(p.inertia * p.angular_velocity));
        moment += lever.cross(&(p.mass * (input.gravity - p.acceleration))) - spin_rate;
    }
    moment
}

/// Right-hand side of eq. (23), the boundary moment (N m):
/// `M_B = −Σ_E (x^e − x0) × f^e`, ordered (yz, zx, xy).
///
/// Eq. (22) reads `∫_V x × f dV = −∫_∂V x × t dS`. When every particle obeys
/// `m_p a_p = F^p + m_p g` and `J dΩ + Ω × J Ω = Σ_c (x^c − x_p) × f^c`, the
/// internal contacts cancel (equal and opposite forces at one point) and
/// `M_V = M_B`; their difference measures the angular-momentum imbalance
/// (background damping, inconsistent accelerations), and equals
/// `V` × [`skew_components`] of the De Saxcé tensor.
pub fn boundary_moment(input: &StressInput) -> Vector3<f64> {
    let mut moment = Vector3::zeros();
    for e in &input.external {
        moment -= (e.point - input.origin).cross(&e.force);
    }
    moment
}

// ------------------------------------------------------------------ walls --

/// Traction exerted by the particles on a wall (Pa): `force / area`, the
/// quantity the Cauchy check compares with `σ · n`.
///
/// Sign: with `n` the wall normal pointing **into** the specimen, the
/// specimen's outward normal there is `ν = −n`. Cauchy's theorem gives the
/// traction on the specimen `t = σ ν`, and by action and reaction the
/// traction on the wall is `−t = σ n`. So for a consistent stress,
/// `σ n = wall.force / wall.area` (squeezed specimen: `σ = −P I`, the wall is
/// pushed outward, `force = −P A n`).
pub fn wall_traction(force: &Vector3<f64>, area: f64) -> Vector3<f64> {
    force / area
}

/// `σ · n` (Pa), the traction a stress `σ` predicts on a wall with normal `n`
/// into the specimen (see [`wall_traction`] for the sign).
pub fn sigma_dot_n(sigma: &Matrix3<f64>, normal: &Vector3<f64>) -> Vector3<f64> {
    sigma * normal
}

// ---------------------------------------------------------------- packing --

/// Void ratio `e = (V − V_s) / V_s` (dimensionless), `V_s = Σ_p` solid
/// volume; `None` when there is no solid.
pub fn void_ratio(input: &StressInput) -> Option<f64> {
    let solid = solid_volume(input);
    (solid > 0.0).then(|| (input.volume - solid) / solid)
}

/// Porosity `n = 1 − V_s / V` (dimensionless); `None` for `V ≤ 0`.
pub fn porosity(input: &StressInput) -> Option<f64> {
    (input.volume > 0.0).then(|| 1.0 - solid_volume(input) / input.volume)
}

fn solid_volume(input: &StressInput) -> f64 {
    input.particles.iter().map(|p| p.volume).sum()
}

/// Coordination number `Z = 2 N_I / N_p` (internal contacts only);
/// `None` without particles.
pub fn coordination(input: &StressInput) -> Option<f64> {
    let n = input.particles.len();
    (n > 0).then(|| 2.0 * input.internal.len() as f64 / n as f64)
}

/// A particle with fewer than this many contacts is a rattler.
pub const RATTLER_MIN_CONTACTS: usize = 2;

/// Contacts per particle, counting internal contacts, wall contacts and
/// contacts cut by a region boundary (all physical contacts), but not
/// applied loads.
pub fn contact_counts(input: &StressInput) -> Vec<usize> {
    let mut counts = vec![0usize; input.particles.len()];
    for c in &input.internal {
        counts[c.a] += 1;
        counts[c.b] += 1;
    }
    for e in &input.external {
        if !matches!(e.source, ExternalSource::Load) {
            counts[e.particle] += 1;
        }
    }
    counts
}

/// Rattlers: particles with fewer than [`RATTLER_MIN_CONTACTS`] contacts as
/// counted by [`contact_counts`] (one pass, not iterated).
pub fn rattlers(input: &StressInput) -> Vec<bool> {
    contact_counts(input)
        .into_iter()
        .map(|n| n < RATTLER_MIN_CONTACTS)
        .collect()
}

/// Mechanical coordination number without rattlers,
/// `Z_m = 2 N_I' / N_p'`: `N_p'` the non-rattlers, `N_I'` the internal
/// contacts whose both particles are non-rattlers. `None` when every
/// particle is a rattler.
pub fn coordination_without_rattlers(input: &StressInput, rattler: &[bool]) -> Option<f64> {
    let n = rattler.iter().filter(|r| !**r).count();
    let contacts = input
        .internal
        .iter()
        .filter(|c| !rattler[c.a] && !rattler[c.b])
        .count();
    (n > 0).then(|| 2.0 * contacts as f64 / n as f64)
}

/// Fabric tensor `(1/N_I) Σ_I n ⊗ n` over internal contact normals
/// (dimensionless, trace 1 for unit normals); `None` without contacts.
pub fn fabric(input: &StressInput) -> Option<Matrix3<f64>> {
    let n = input.internal.len();
    let sum: Matrix3<f64> = input
        .internal
        .iter()
        .map(|c| c.normal * c.normal.transpose())
        .sum();
    (n > 0).then(|| sum / n as f64)
}

/// Kinetic energy (J): translational `Σ ½ m v·v` and rotational
/// `Σ ½ Ω·J Ω` (J in the global frame).
pub fn kinetic_energy(input: &StressInput) -> (f64, f64) {
    input.particles.iter().fold((0.0, 0.0), |(t, r), p| {
        (
            t + 0.5 * p.mass * p.velocity.norm_squared(),
            r + 0.5 * p.angular_velocity.dot(&(p.inertia * p.angular_velocity)),
        )
    })
}

/// Unbalanced force ratio (dimensionless): mean over particles of
/// `|net_force|` (m a, gravity and damping included) divided by the mean
/// over all internal and external contacts of `|f|`. `None` without
/// particles, contacts, or with zero mean contact force. Settled packings
/// reach 1e-4 and less.
pub fn unbalanced_force_ratio(input: &StressInput) -> Option<f64> {
    let n_p = input.particles.len();
    let n_c = input.internal.len() + input.external.len();
    if n_p == 0 || n_c == 0 {
        return None;
    }
    let mean_net = input
        .particles
        .iter()
        .map(|p| p.net_force.norm())
        .sum::<f64>()
        / n_p as f64;
    let contact_sum = input.internal.iter().map(|c| c.force.norm()).sum::<f64>()
        + input.external.iter().map(|e| e.force.norm()).sum::<f64>();
    let mean_contact = contact_sum / n_c as f64;
    (mean_contact > 0.0).then(|| mean_net / mean_contact)
}
