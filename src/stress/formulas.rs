//! The eight averaged stress tensors of Yan & Regueiro (DESIGN.md, "Stress
//! module: the exact discrete forms").
//!
//! Tensor convention: `sigma_ij = (1/V) Σ f_i l_j`, row `i` is the force
//! component, column `j` the lever (branch vector / position) component.
//! Tension is positive. Units: Pa (N/m^2) for every tensor.
//!
//! All formulas are assembled from six sums over the [`StressInput`], computed
//! once in [`FormulaTerms`]:
//!
//! | term | sum |
//! |---|---|
//! | `internal` | Σ_I f^c ⊗ l^c |
//! | `gap` | Σ_E f^e ⊗ (x^e − x_p) (boundary-radius gaps) |
//! | `boundary` | Σ_E f^e ⊗ (x^e − x0) |
//! | `inertial` | Σ_p N^p (eq. 5) |
//! | `acceleration_moment` | Σ_p m_p (x_p − x0) ⊗ a^p |
//! | `gravity_moment` | Σ_p m_p (x_p − x0) ⊗ g |
//!
//! # Inertial term (eq. 5)
//!
//! `N^p_ij = eps_ikl dOmega_k chi_jl + Omega_i Omega_k chi_jk − |Omega|^2 chi_ij`
//! is the integral `∫_p rho a^rel_i r_j dV` of the acceleration of the
//! material of a rigid particle relative to its centroid,
//! `a^rel = dOmega × r + Omega × (Omega × r)`, times the lever `r` from the
//! centroid; `chi = ∫ rho r ⊗ r dV` in the global frame. Because `chi` is
//! given in the global frame, the same code serves spheres and ellipsoids.
//!
//! # Instant of evaluation
//!
//! `a^p`, `Omega^p` and `dOmega^p` must be taken at the instant of the forces
//! f_n (step n of the central-difference scheme, eq. 29), never from finite
//! differences of stored velocities:
//! * `a^p_n = (F^p_n + m_p g − damping_n) / m_p`, the acceleration the
//!   integrator applies in that step (`net_force = m_p a^p_n`);
//! * the scheme stores `v_{n−1/2}` and `v_{n+1/2}`; the step-n velocities are
//!   their mean, `v_n = (v_{n−1/2} + v_{n+1/2}) / 2`, likewise `Omega_n`;
//! * `dOmega_n = J⁻¹ (T_n − Omega_n × J Omega_n)` in the global frame (for a
//!   sphere simply `T_n / J`), `T_n` the contact torque about the centroid.
//!
//! With these, a run without background damping satisfies
//! `de_saxce = nicot_modifiedᵀ` and the moments of eq. (23) balance to
//! round-off. The stress module takes the values as given in
//! [`ParticleView`].
//!
//! # Two printed inconsistencies of the paper
//!
//! * **Eq. (12)** as printed multiplies the boundary forces by the particle
//!   centroids x^{Gp}. In static equilibrium that sum equals *Weber*, not
//!   Bagi: one sphere of radius r squeezed between two walls by F has
//!   Σ f^ext ⊗ x^G = 0 = Weber while Bagi = −2Fr/V (per axis) is the true
//!   stress. Read with the load application points x^p = x^{Gp} + r^p of
//!   eq. (8) it equals Bagi; [`FormulaTerms::static_equivalence`] uses that
//!   reading: `(1/V)[Σ_E f^e ⊗ (x^e − x0) + Σ_p m_p g ⊗ (x_p − x0)]`.
//! * **Eq. (13)** (modified De Saxcé) reuses the static identity (12) inside a
//!   dynamic formula. Chree's exact average (eq. 7) is
//!   `Drescher − (1/V) Σ_p [m_p (a^p − g) ⊗ (x_p − x0) + N^p]`, which by
//!   eq. (6) equals `nicot_modified` when m_p a^p = F^p + m_p g (no
//!   background damping). Eq. (13) as printed,
//!   `bagi − (1/V) Σ_p (m_p (x_p − x0) ⊗ a^p + (N^p)ᵀ)`, differs from it by
//!   `(1/V) Σ_p m_p (x_p − x0) ⊗ a^p` (the linear inertia is counted twice:
//!   once hidden in Bagi, once explicitly) plus, when the particles' spin
//!   changes, `(1/V) Σ_p (N^pᵀ − N^p)` (its inertial integral is written in
//!   the transposed `x ⊗ a` orientation; that skew term vanishes only when
//!   no spin angular momentum changes, J dΩ + Ω × J Ω = 0). It is
//!   implemented as printed; at rest it equals Bagi.
//!
//! [`ParticleView`]: super::input::ParticleView

use nalgebra::{Matrix3, Vector3};

use super::input::StressInput;
use super::per_formula::PerFormula;

/// Eq. (5): the inertial term of one rigid particle (kg m^2/s^2 = N m),
/// `N_ij = eps_ikl dOmega_k chi_jl + Omega_i Omega_k chi_jk − |Omega|^2 chi_ij`.
///
/// `chi` is the second moment of mass about the centroid (kg m^2) in the
/// global frame, `omega` the angular velocity (rad/s), `domega` the angular
/// acceleration (rad/s^2), both in the global frame.
pub fn inertial_term(
    chi: &Matrix3<f64>,
    omega: &Vector3<f64>,
    domega: &Vector3<f64>,
) -> Matrix3<f64> {
    let omega_sq = omega.norm_squared();
    let chi_omega = chi * omega; // (chi Omega)_j = chi_jk Omega_k
    Matrix3::from_fn(|i, j| {
        // eps_ikl dOmega_k chi_jl, written out for the two nonzero k,l.
        let (k, l) = ((i + 1) % 3, (i + 2) % 3);
        let rotation = domega[k] * chi[(j, l)] - domega[l] * chi[(j, k)];
        rotation + omega[i] * chi_omega[j] - omega_sq * chi[(i, j)]
    })
}

/// The six sums from which every formula is assembled (see module doc).
/// Units: N m for every sum; `volume` in m^3.
#[derive(Clone, Debug, PartialEq)]
pub struct FormulaTerms {
    /// Σ_I f^c ⊗ l^c over internal contacts.
    pub internal: Matrix3<f64>,
    /// Σ_E f^e ⊗ (x^e − x_p): the boundary-radius-gap term.
    pub gap: Matrix3<f64>,
    /// Σ_E f^e ⊗ (x^e − x0).
    pub boundary: Matrix3<f64>,
    /// Σ_p N^p (eq. 5).
    pub inertial: Matrix3<f64>,
    /// Σ_p m_p (x_p − x0) ⊗ a^p.
    pub acceleration_moment: Matrix3<f64>,
    /// Σ_p m_p (x_p − x0) ⊗ g.
    pub gravity_moment: Matrix3<f64>,
    /// RVE volume V (m^3).
    pub volume: f64,
}

impl FormulaTerms {
    /// Accumulate all sums in one pass over contacts and particles.
    ///
    /// Expects a validated input (see [`StressInput::validate`]): contact
    /// indices must refer to existing particles.
    pub fn from_input(input: &StressInput) -> Self {
        let mut internal = Matrix3::zeros();
        for c in &input.internal {
            internal += c.force * c.branch.transpose();
        }
        let mut gap = Matrix3::zeros();
        let mut boundary = Matrix3::zeros();
        for e in &input.external {
            let centroid = input.particles[e.particle].position;
            gap += e.force * (e.point - centroid).transpose();
            boundary += e.force * (e.point - input.origin).transpose();
        }
        let mut inertial = Matrix3::zeros();
        let mut acceleration_moment = Matrix3::zeros();
        let mut gravity_moment = Matrix3::zeros();
        for p in &input.particles {
            let lever = p.position - input.origin;
            inertial += inertial_term(&p.chi, &p.angular_velocity, &p.angular_acceleration);
            acceleration_moment += p.mass * lever * p.acceleration.transpose();
            gravity_moment += p.mass * lever * input.gravity.transpose();
        }
        Self {
            internal,
            gap,
            boundary,
            inertial,
            acceleration_moment,
            gravity_moment,
            volume: input.volume,
        }
    }

    /// Eq. (1), Weber: `(1/V) Σ_I f^c ⊗ l^c`.
    pub fn weber(&self) -> Matrix3<f64> {
        self.internal / self.volume
    }

    /// Eq. (2), Drescher: `(1/V) Σ_E f^e ⊗ (x^e − x0)`.
    pub fn drescher(&self) -> Matrix3<f64> {
        self.boundary / self.volume
    }

    /// Eq. (3), Bagi: `(1/V) (Σ_I f^c ⊗ l^c + Σ_E f^e ⊗ l^e)`,
    /// `l^e = x^e − x_p` the boundary-radius gap.
    pub fn bagi(&self) -> Matrix3<f64> {
        (self.internal + self.gap) / self.volume
    }

    /// Eq. (4), De Saxcé:
    /// `(1/V) [Σ_E (x^e − x0) ⊗ f^e + Σ_p (m_p (x_p − x0) ⊗ (g − a^p) − (N^p)ᵀ)]`.
    ///
    /// The internal contacts of eq. (4) cancel pairwise (equal and opposite
    /// forces at one contact point), and the volume integral over a rigid
    /// particle is `m_p (x_p − x0) ⊗ (g − a^p) − (N^p)ᵀ`.
    pub fn de_saxce(&self) -> Matrix3<f64> {
        (self.boundary.transpose() + self.gravity_moment
            - self.acceleration_moment
            - self.inertial.transpose())
            / self.volume
    }

    /// Eq. (5), Nicot: `weber − (1/V) Σ_p N^p`.
    pub fn nicot(&self) -> Matrix3<f64> {
        (self.internal - self.inertial) / self.volume
    }

    /// Eq. (11), modified Nicot: `bagi − (1/V) Σ_p N^p`.
    pub fn nicot_modified(&self) -> Matrix3<f64> {
        (self.internal + self.gap - self.inertial) / self.volume
    }

    /// Eq. (13), modified De Saxcé, as printed:
    /// `bagi − (1/V) Σ_p (m_p (x_p − x0) ⊗ a^p + (N^p)ᵀ)`
    /// (see the module doc for how it differs from Chree's average in motion).
    pub fn de_saxce_modified(&self) -> Matrix3<f64> {
        (self.internal + self.gap - self.acceleration_moment - self.inertial.transpose())
            / self.volume
    }

    /// Eq. (12), equation of stress equivalence, read with the application
    /// points x^e: `(1/V) [Σ_E f^e ⊗ (x^e − x0) + Σ_p m_p g ⊗ (x_p − x0)]`.
    pub fn static_equivalence(&self) -> Matrix3<f64> {
        (self.boundary + self.gravity_moment.transpose()) / self.volume
    }
}

/// All eight tensors of `input` (Pa), keyed as in DESIGN.md.
pub fn all_tensors(input: &StressInput) -> PerFormula<Matrix3<f64>> {
    FormulaTerms::from_input(input).tensors()
}

impl FormulaTerms {
    /// All eight tensors from the precomputed sums (Pa).
    pub fn tensors(&self) -> PerFormula<Matrix3<f64>> {
        PerFormula {
            weber: self.weber(),
            drescher: self.drescher(),
            bagi: self.bagi(),
            de_saxce: self.de_saxce(),
            nicot: self.nicot(),
            nicot_modified: self.nicot_modified(),
            de_saxce_modified: self.de_saxce_modified(),
            static_equivalence: self.static_equivalence(),
        }
    }
}
