//! The constitutive interface of a Gauss point and the classical laws.
//!
//! Voigt order (xx, yy, zz, xy, yz, zx); stresses as tensor components,
//! strains with engineering shears (see the module docs of [`super`]).

use serde::Serialize;

/// A symmetric tensor in Voigt form (xx, yy, zz, xy, yz, zx).
pub type Voigt = [f64; 6];
/// A 6×6 material tangent `D_IJ = ∂σ_I/∂ε_J` (engineering shear strains).
pub type Tangent = [[f64; 6]; 6];

/// A material point failed (e.g. an RVE blew up, or a return mapping has
/// no solution). The solver treats it like a non-converged iteration: the
/// step is cut and retried.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{0}")]
pub struct MaterialError(pub String);

/// The constitutive law of one Gauss point (DESIGN.md "MaterialPoint").
///
/// Protocol, per load step: the solver calls [`trial`](Self::trial) once
/// per Newton iteration with the *total* strain increment of the step,
/// measured from the last committed state; when the step converges it calls
/// [`commit`](Self::commit), otherwise [`revert`](Self::revert) (and the
/// step is retried with a smaller increment). `trial` must not change the
/// committed state.
pub trait MaterialPoint: Send {
    /// Stress (Pa) after the strain increment `strain_increment` applied to
    /// the committed state, and the tangent `∂σ/∂ε` (Pa) at that point.
    fn trial(&mut self, strain_increment: &Voigt) -> Result<(Voigt, Tangent), MaterialError>;
    /// Accept the last trial state as the new committed state.
    fn commit(&mut self);
    /// Forget the trial state (the committed state is kept).
    fn revert(&mut self);
    /// The committed state, serialised (for checkpoint/restart).
    fn checkpoint(&self) -> serde_json::Value;
    /// Set the committed state from a [`checkpoint`](Self::checkpoint) of
    /// the same kind of material point (the trial state is reset to it).
    fn restore(&mut self, state: &serde_json::Value) -> Result<(), MaterialError>;
    /// The committed stress (Pa).
    fn stress(&self) -> Voigt;
    /// Whether the tangent is symmetric (selects Cholesky rather than LU).
    fn tangent_is_symmetric(&self) -> bool {
        true
    }
    /// Extra scalar state variables for output, as `(name, value)` pairs
    /// (e.g. `plastic_strain`, or `rai`, `void_ratio` for an RVE).
    fn outputs(&self, _out: &mut Vec<(&'static str, f64)>) {}
}

/// Isotropic elastic constants.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Elasticity {
    /// Young's modulus E (Pa).
    pub young: f64,
    /// Poisson's ratio ν (−).
    pub poisson: f64,
}

impl Elasticity {
    /// Shear modulus G = E / (2 (1 + ν)).
    pub fn shear(&self) -> f64 {
        self.young / (2.0 * (1.0 + self.poisson))
    }
    /// Bulk modulus K = E / (3 (1 − 2ν)).
    pub fn bulk(&self) -> f64 {
        self.young / (3.0 * (1.0 - 2.0 * self.poisson))
    }
    /// Isotropic stiffness: D = K 1⊗1 + 2G (I − ⅓ 1⊗1), in Voigt form.
    pub fn stiffness(&self) -> Tangent {
        let (g, k) = (self.shear(), self.bulk());
        let mut d = [[0.0; 6]; 6];
        for (i, row) in d.iter_mut().enumerate().take(3) {
            for (j, v) in row.iter_mut().enumerate().take(3) {
                *v = k - 2.0 * g / 3.0 + if i == j { 2.0 * g } else { 0.0 };
            }
        }
        for (i, row) in d.iter_mut().enumerate().skip(3) {
            row[i] = g;
        }
        d
    }
}

/// `y = D x` for a 6×6 tangent.
pub fn apply(d: &Tangent, x: &Voigt) -> Voigt {
    let mut y = [0.0; 6];
    for i in 0..6 {
        y[i] = (0..6).map(|j| d[i][j] * x[j]).sum();
    }
    y
}

/// Read a 6-component Voigt array `key` from a checkpoint object.
fn voigt_field(state: &serde_json::Value, key: &str) -> Result<Voigt, MaterialError> {
    serde_json::from_value(state[key].clone())
        .map_err(|e| MaterialError(format!("checkpoint: expected '{key}' as 6 numbers: {e}")))
}

/// Mean stress p = tr σ / 3 (tension positive).
pub fn mean_stress(s: &Voigt) -> f64 {
    (s[0] + s[1] + s[2]) / 3.0
}

/// Von Mises deviatoric invariant q = sqrt(3 J2) = sqrt(3/2 s:s).
pub fn deviatoric_q(s: &Voigt) -> f64 {
    (1.5 * dev_norm_sq(s)).sqrt()
}

/// s:s of the deviator of a stress-like Voigt vector.
fn dev_norm_sq(s: &Voigt) -> f64 {
    let p = mean_stress(s);
    (s[0] - p).powi(2)
        + (s[1] - p).powi(2)
        + (s[2] - p).powi(2)
        + 2.0 * (s[3] * s[3] + s[4] * s[4] + s[5] * s[5])
}

/// Linear isotropic elasticity: σ = σ_committed + D Δε.
#[derive(Clone, Debug, Serialize)]
pub struct LinearElastic {
    pub elasticity: Elasticity,
    stress: Voigt,
    trial: Voigt,
}

impl LinearElastic {
    pub fn new(young: f64, poisson: f64) -> Self {
        LinearElastic {
            elasticity: Elasticity { young, poisson },
            stress: [0.0; 6],
            trial: [0.0; 6],
        }
    }
}

impl MaterialPoint for LinearElastic {
    fn trial(&mut self, de: &Voigt) -> Result<(Voigt, Tangent), MaterialError> {
        let d = self.elasticity.stiffness();
        let ds = apply(&d, de);
        self.trial = [0, 1, 2, 3, 4, 5].map(|i| self.stress[i] + ds[i]);
        Ok((self.trial, d))
    }
    fn commit(&mut self) {
        self.stress = self.trial;
    }
    fn revert(&mut self) {
        self.trial = self.stress;
    }
    fn checkpoint(&self) -> serde_json::Value {
        serde_json::json!({ "stress": self.stress })
    }
    fn restore(&mut self, state: &serde_json::Value) -> Result<(), MaterialError> {
        self.stress = voigt_field(state, "stress")?;
        self.trial = self.stress;
        Ok(())
    }
    fn stress(&self) -> Voigt {
        self.stress
    }
}

/// Small-strain Drucker–Prager elastoplasticity with linear isotropic
/// hardening and associative (ψ = φ) or non-associative flow.
///
/// Yield function and plastic potential (tension positive, p = tr σ / 3,
/// J2 = ½ s:s):
///
/// `f = sqrt(J2) + α p − (k + H ε̄p)`,  `g = sqrt(J2) + β p`,
///
/// matched to Mohr–Coulomb in triaxial compression ("outer cone"):
/// `α = 2 sin φ / (√3 (3 − sin φ))`, `k = 6 c cos φ / (√3 (3 − sin φ))`,
/// `β = 2 sin ψ / (√3 (3 − sin ψ))`.
///
/// Return mapping (de Souza Neto, Perić & Owen, *Computational methods for
/// plasticity*, §8.3): to the smooth cone
/// `Δγ = f_trial / (G + K α β + H)`, `s = (1 − G Δγ / sqrt(J2_trial)) s_trial`,
/// `p = p_trial − K β Δγ`, `ε̄p += Δγ`; when that would overshoot the apex
/// (`sqrt(J2_trial) < G Δγ`), to the apex `s = 0`, `α p = k + H ε̄p` with a
/// volumetric plastic strain `Δε_v = (α p_trial − k_n) / (α K + H / β)`
/// and `Δε̄p = Δε_v / β`. The tangents are the consistent (algorithmic)
/// ones; non-symmetric when β ≠ α.
#[derive(Clone, Debug, Serialize)]
pub struct DruckerPrager {
    pub elasticity: Elasticity,
    /// Friction coefficient α of the yield function (−).
    pub alpha: f64,
    /// Dilatancy coefficient β of the plastic potential (−).
    pub beta: f64,
    /// Cohesion-like strength k (Pa).
    pub strength: f64,
    /// Linear hardening modulus H (Pa) on k.
    pub hardening: f64,
    stress: Voigt,
    plastic_strain: f64,
    trial_stress: Voigt,
    trial_plastic_strain: f64,
}

/// Drucker–Prager coefficient `2 sin φ / (√3 (3 − sin φ))` for an angle in degrees.
pub fn dp_coefficient(angle_deg: f64) -> f64 {
    let s = angle_deg.to_radians().sin();
    2.0 * s / (3f64.sqrt() * (3.0 - s))
}

impl DruckerPrager {
    /// From Mohr–Coulomb parameters: friction angle φ and dilatancy angle ψ
    /// (degrees), cohesion c (Pa), hardening modulus H (Pa).
    pub fn from_mohr_coulomb(
        young: f64,
        poisson: f64,
        friction_deg: f64,
        dilatancy_deg: f64,
        cohesion: f64,
        hardening: f64,
    ) -> Self {
        let s = friction_deg.to_radians().sin();
        let strength = 6.0 * cohesion * friction_deg.to_radians().cos() / (3f64.sqrt() * (3.0 - s));
        Self::new(
            Elasticity { young, poisson },
            dp_coefficient(friction_deg),
            dp_coefficient(dilatancy_deg),
            strength,
            hardening,
        )
    }

    pub fn new(
        elasticity: Elasticity,
        alpha: f64,
        beta: f64,
        strength: f64,
        hardening: f64,
    ) -> Self {
        DruckerPrager {
            elasticity,
            alpha,
            beta,
            strength,
            hardening,
            stress: [0.0; 6],
            plastic_strain: 0.0,
            trial_stress: [0.0; 6],
            trial_plastic_strain: 0.0,
        }
    }

    /// Yield function value f(σ, ε̄p) (Pa).
    pub fn yield_function(&self, s: &Voigt, plastic_strain: f64) -> f64 {
        (0.5 * dev_norm_sq(s)).sqrt() + self.alpha * mean_stress(s)
            - (self.strength + self.hardening * plastic_strain)
    }

    /// Accumulated plastic strain ε̄p of the committed state.
    pub fn plastic_strain(&self) -> f64 {
        self.plastic_strain
    }

    fn return_map(&self, de: &Voigt) -> Result<(Voigt, f64, Tangent), MaterialError> {
        let d_el = self.elasticity.stiffness();
        let ds = apply(&d_el, de);
        let trial: Voigt = [0, 1, 2, 3, 4, 5].map(|i| self.stress[i] + ds[i]);
        let f = self.yield_function(&trial, self.plastic_strain);
        let k_n = self.strength + self.hardening * self.plastic_strain;
        if f <= 1e-12 * k_n.abs().max(self.elasticity.shear() * 1e-9) {
            return Ok((trial, self.plastic_strain, d_el));
        }
        let (g, k, a, b, h) = (
            self.elasticity.shear(),
            self.elasticity.bulk(),
            self.alpha,
            self.beta,
            self.hardening,
        );
        let p_tr = mean_stress(&trial);
        let s_tr: Voigt = [
            trial[0] - p_tr,
            trial[1] - p_tr,
            trial[2] - p_tr,
            trial[3],
            trial[4],
            trial[5],
        ];
        let j_tr = (0.5 * dev_norm_sq(&trial)).sqrt();
        let denom = g + k * a * b + h;
        let dgamma = f / denom;
        if j_tr - g * dgamma >= 0.0 && j_tr > 0.0 {
            let theta = g * dgamma / j_tr;
            let p = p_tr - k * b * dgamma;
            let mut sigma = [0.0; 6];
            for i in 0..6 {
                sigma[i] = (1.0 - theta) * s_tr[i] + if i < 3 { p } else { 0.0 };
            }
            // unit deviatoric direction n = s_tr / ||s_tr||, ||s_tr|| = √2 J
            let norm = 2f64.sqrt() * j_tr;
            let n: Voigt = s_tr.map(|x| x / norm);
            let one: Voigt = [1.0, 1.0, 1.0, 0.0, 0.0, 0.0];
            let sq2g = 2f64.sqrt() * g;
            let mut d = [[0.0; 6]; 6];
            for i in 0..6 {
                for j in 0..6 {
                    let isym = if i == j {
                        if i < 3 {
                            1.0
                        } else {
                            0.5
                        }
                    } else {
                        0.0
                    };
                    let idev = isym - one[i] * one[j] / 3.0;
                    d[i][j] = 2.0 * g * (1.0 - theta) * (idev - n[i] * n[j])
                        + 2.0 * g * n[i] * n[j]
                        + k * one[i] * one[j]
                        - (sq2g * n[i] + k * b * one[i]) * (sq2g * n[j] + a * k * one[j]) / denom;
                }
            }
            return Ok((sigma, self.plastic_strain + dgamma, d));
        }
        // apex return
        if b <= 0.0 || a <= 0.0 {
            return Err(MaterialError(format!(
                "Drucker-Prager: trial stress beyond the cone apex (p = {p_tr:.4e} Pa) cannot be returned with alpha = {a}, beta = {b}"
            )));
        }
        let c = a * k + h / b;
        let dev = (a * p_tr - k_n) / c;
        let p = p_tr - k * dev;
        let sigma = [p, p, p, 0.0, 0.0, 0.0];
        let kt = k * (1.0 - a * k / c);
        let mut d = [[0.0; 6]; 6];
        for row in d.iter_mut().take(3) {
            for v in row.iter_mut().take(3) {
                *v = kt;
            }
        }
        Ok((sigma, self.plastic_strain + dev / b, d))
    }
}

impl MaterialPoint for DruckerPrager {
    fn trial(&mut self, de: &Voigt) -> Result<(Voigt, Tangent), MaterialError> {
        let (s, ep, d) = self.return_map(de)?;
        self.trial_stress = s;
        self.trial_plastic_strain = ep;
        Ok((s, d))
    }
    fn commit(&mut self) {
        self.stress = self.trial_stress;
        self.plastic_strain = self.trial_plastic_strain;
    }
    fn revert(&mut self) {
        self.trial_stress = self.stress;
        self.trial_plastic_strain = self.plastic_strain;
    }
    fn checkpoint(&self) -> serde_json::Value {
        serde_json::json!({ "stress": self.stress, "plastic_strain": self.plastic_strain })
    }
    fn restore(&mut self, state: &serde_json::Value) -> Result<(), MaterialError> {
        self.stress = voigt_field(state, "stress")?;
        self.plastic_strain = state["plastic_strain"].as_f64().ok_or_else(|| {
            MaterialError("checkpoint: expected a number 'plastic_strain'".to_owned())
        })?;
        self.revert();
        Ok(())
    }
    fn stress(&self) -> Voigt {
        self.stress
    }
    fn tangent_is_symmetric(&self) -> bool {
        self.alpha == self.beta
    }
    fn outputs(&self, out: &mut Vec<(&'static str, f64)>) {
        out.push(("plastic_strain", self.plastic_strain));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The consistent tangent equals the derivative of the return mapping
    /// (central differences, relative error ~1e-6 from the O(h²) truncation).
    fn check_tangent(m: &mut DruckerPrager, de: Voigt) {
        let (_, d) = m.trial(&de).unwrap();
        let h = 1e-9;
        for j in 0..6 {
            let mut dp = de;
            dp[j] += h;
            let mut dm = de;
            dm[j] -= h;
            let (sp, _) = m.trial(&dp).unwrap();
            let (sm, _) = m.trial(&dm).unwrap();
            for i in 0..6 {
                let fd = (sp[i] - sm[i]) / (2.0 * h);
                let scale = m.elasticity.young;
                assert!(
                    (fd - d[i][j]).abs() < 1e-5 * scale,
                    "D[{i}][{j}] = {} vs fd {fd}",
                    d[i][j]
                );
            }
        }
    }

    #[test]
    fn drucker_prager_tangent_is_consistent_on_cone_and_apex() {
        let mut m = DruckerPrager::from_mohr_coulomb(1e7, 0.3, 30.0, 10.0, 1e4, 1e5);
        check_tangent(&mut m, [-1e-3, 2e-3, 1e-4, 3e-3, -1e-3, 5e-4]);
        let mut assoc = DruckerPrager::from_mohr_coulomb(1e7, 0.3, 30.0, 30.0, 1e4, 0.0);
        check_tangent(&mut assoc, [-2e-3, 1e-3, 0.0, 1e-3, 0.0, 0.0]);
        // pure volumetric extension: apex
        let mut apex = DruckerPrager::from_mohr_coulomb(1e7, 0.3, 30.0, 20.0, 1e4, 1e5);
        check_tangent(&mut apex, [1e-2, 1e-2, 1e-2, 0.0, 0.0, 0.0]);
        let (s, _) = apex.trial(&[1e-2, 1e-2, 1e-2, 0.0, 0.0, 0.0]).unwrap();
        assert!(s[0] == s[1] && s[1] == s[2] && s[3] == 0.0);
    }

    /// A restored checkpoint answers the next strain increment bit for bit
    /// like the original. (Through JSON *text*, exactness also needs
    /// serde_json's `float_roundtrip` feature; its default parser may be
    /// off by one ulp.)
    #[test]
    fn checkpoint_restore_round_trips_exactly() {
        let mut a = DruckerPrager::from_mohr_coulomb(1e7, 0.3, 30.0, 10.0, 1e4, 1e5);
        a.trial(&[-1e-3, 2e-3, 1e-4, 3e-3, -1e-3, 5e-4]).unwrap();
        a.commit();
        let mut b = DruckerPrager::from_mohr_coulomb(1e7, 0.3, 30.0, 10.0, 1e4, 1e5);
        b.restore(&a.checkpoint()).unwrap();
        let de = [1e-4, -2e-4, 3e-4, 0.0, 1e-4, 0.0];
        assert_eq!(a.trial(&de).unwrap(), b.trial(&de).unwrap());
        assert!(b.restore(&serde_json::json!({ "stress": [1.0] })).is_err());
    }

    /// After a plastic step the returned stress lies on the updated yield
    /// surface: f(σ, ε̄p) = 0 to round-off.
    #[test]
    fn return_mapping_lands_on_the_yield_surface() {
        for de in [
            [-1e-3, 2e-3, 1e-4, 3e-3, -1e-3, 5e-4],
            [1e-2, 1e-2, 1e-2, 0.0, 0.0, 0.0],
        ] {
            let mut m = DruckerPrager::from_mohr_coulomb(1e7, 0.3, 30.0, 10.0, 1e4, 1e5);
            m.trial(&de).unwrap();
            m.commit();
            let f = m.yield_function(&m.stress(), m.plastic_strain());
            assert!(f.abs() < 1e-9 * 1e4, "f = {f}");
            assert!(m.plastic_strain() > 0.0);
        }
    }
}
