//! Materials and the contact parameters of a pair of materials.
//!
//! Hertz–Mindlin effective moduli (Johnson, *Contact Mechanics*, 1985):
//!
//! * `1/E* = (1 − ν₁²)/E₁ + (1 − ν₂²)/E₂`            (Pa)
//! * `1/G* = 2(2 − ν₁)(1 + ν₁)/E₁ + 2(2 − ν₂)(1 + ν₂)/E₂` (Pa)
//!
//! Normal viscous damping is `c_n = 2 ξ sqrt(m* k_n)` with the Hertz tangent
//! stiffness `k_n = 2 E* sqrt(R* δ)`, i.e. a damping force proportional to
//! `δ^{1/4} v_n` (the Tsuji form). For that form the coefficient of
//! restitution depends on ξ only, not on the impact velocity nor on the
//! material: see [`restitution_to_damping_ratio`] for the calibration.

/// How the normal (and tangential) viscous damping of a contact is given.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Damping {
    /// Critical damping ratio ξ of `c = 2 ξ sqrt(m* k)` (the paper: 0.85).
    Ratio(f64),
    /// Coefficient of restitution e of a head-on collision, 0 < e ≤ 1.
    Restitution(f64),
}

impl Damping {
    /// The damping ratio ξ this specification stands for.
    pub fn ratio(self) -> f64 {
        match self {
            Damping::Ratio(xi) => xi,
            Damping::Restitution(e) => restitution_to_damping_ratio(e),
        }
    }
}

/// A named material of particles or walls.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Material {
    pub name: String,
    /// Young's modulus E (Pa).
    pub young: f64,
    /// Poisson's ratio ν.
    pub poisson: f64,
    /// Density ρ (kg/m³).
    pub density: f64,
    /// Interparticle Coulomb friction coefficient μ.
    pub friction: f64,
    /// Particle–wall friction coefficient μ₂.
    pub wall_friction: f64,
    pub damping: Damping,
}

/// Everything the contact law needs for one pair of materials.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PairLaw {
    /// Effective Young's modulus E* (Pa).
    pub effective_young: f64,
    /// Effective shear modulus G* (Pa).
    pub effective_shear: f64,
    /// Coulomb friction coefficient μ.
    pub friction: f64,
    /// Normal damping ratio ξ_n.
    pub normal_damping_ratio: f64,
    /// Tangential damping ratio ξ_t of `c_t = 2 ξ_t sqrt(m* k_t)`.
    pub tangential_damping_ratio: f64,
}

/// `E*` of two bodies (Pa).
pub fn effective_young(a: &Material, b: &Material) -> f64 {
    1.0 / ((1.0 - a.poisson * a.poisson) / a.young + (1.0 - b.poisson * b.poisson) / b.young)
}

/// `G*` of two bodies (Pa).
pub fn effective_shear(a: &Material, b: &Material) -> f64 {
    let compliance = |m: &Material| 2.0 * (2.0 - m.poisson) * (1.0 + m.poisson) / m.young;
    1.0 / (compliance(a) + compliance(b))
}

impl PairLaw {
    /// The law between materials `a` and `b` with the given friction and
    /// damping; the tangential damping uses the same ratio as the normal one
    /// (with the tangential effective mass and the stability limit of
    /// `hertz_mindlin`). Without it the tangential spring modes of a sphere
    /// sitting in a pocket (rocking with stuck contacts) are not damped at
    /// all and small beds never come to rest.
    pub fn new(a: &Material, b: &Material, friction: f64, damping: Damping) -> PairLaw {
        let ratio = damping.ratio();
        PairLaw {
            effective_young: effective_young(a, b),
            effective_shear: effective_shear(a, b),
            friction,
            normal_damping_ratio: ratio,
            tangential_damping_ratio: ratio,
        }
    }
}

/// Coefficient of restitution of a head-on Hertzian collision with the
/// normal damping `c = 2 ξ sqrt(m* k_n(δ))`, `k_n = 2E* sqrt(R* δ)`, and the
/// total normal force clamped at zero (no attraction).
///
/// Scaling `δ = δ₀ x`, `t = t₀ τ` with `t₀² = m*/(K δ₀^{1/2})`, `K = 4/3 E* sqrt(R*)`
/// turns `m* δ̈ = −K δ^{3/2} − c δ̇` into the parameter-free
/// `x'' = −x^{3/2} − 2 ξ sqrt(3/2) x^{1/4} x'`, and `δ₀` can be chosen so
/// that the impact velocity is `x'(0) = 1`. The restitution is the rebound
/// speed `−x'` when `x` returns to 0: a function of ξ alone. It is integrated
/// here with classical RK4 (10⁴ steps per contact; the result converges to
/// ~1e-7, far below the 0.5 % requirement).
pub fn restitution_of_damping_ratio(xi: f64) -> f64 {
    let c = 2.0 * xi * 1.5_f64.sqrt();
    // Acceleration x'' with the force clamped at zero (no attraction).
    let accel = |x: f64, v: f64| -> f64 {
        if x <= 0.0 {
            return 0.0;
        }
        let elastic = x * x.sqrt();
        let damping = c * x.sqrt().sqrt() * v;
        -(elastic + damping).max(0.0)
    };
    // The undamped contact lasts tau_c ≈ 3.2 in these units (x_max = (5/4)^{2/5}).
    let h = 4.0e-4;
    let (mut x, mut v) = (0.0_f64, 1.0_f64);
    for _ in 0..200_000 {
        let (k1x, k1v) = (v, accel(x, v));
        let (k2x, k2v) = (
            v + 0.5 * h * k1v,
            accel(x + 0.5 * h * k1x, v + 0.5 * h * k1v),
        );
        let (k3x, k3v) = (
            v + 0.5 * h * k2v,
            accel(x + 0.5 * h * k2x, v + 0.5 * h * k2v),
        );
        let (k4x, k4v) = (v + h * k3v, accel(x + h * k3x, v + h * k3v));
        let x_new = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        let v_new = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if x_new <= 0.0 && v_new < 0.0 {
            return -v_new;
        }
        // Once the force is clamped to zero the bodies separate at constant speed.
        if v_new < 0.0 && accel(x_new, v_new) == 0.0 {
            return -v_new;
        }
        x = x_new;
        v = v_new;
    }
    0.0
}

/// The damping ratio ξ that gives restitution `e` (0 < e ≤ 1) in a head-on
/// Hertzian collision, found by bisection on [`restitution_of_damping_ratio`]
/// (monotonically decreasing in ξ). Exact for every impact velocity and
/// material, because e depends on ξ alone.
///
/// The bisection integrates the collision some 40 times (about 15 ms);
/// every law of every system built with that e — each wall and pair of
/// materials, each Gauss point's RVE — takes the ξ found the first time
/// (the same number: a pure function of e).
pub fn restitution_to_damping_ratio(e: f64) -> f64 {
    static FOUND: std::sync::Mutex<Vec<(u64, f64)>> = std::sync::Mutex::new(Vec::new());
    // (a panic elsewhere while the lock was held leaves the list intact)
    let mut found = FOUND
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some(&(_, xi)) = found.iter().find(|(bits, _)| *bits == e.to_bits()) {
        return xi;
    }
    let xi = bisect_damping_ratio(e);
    found.push((e.to_bits(), xi));
    xi
}

/// [`restitution_to_damping_ratio`]'s bisection.
fn bisect_damping_ratio(e: f64) -> f64 {
    if e >= 1.0 {
        return 0.0;
    }
    let (mut low, mut high) = (0.0_f64, 1.0_f64);
    while restitution_of_damping_ratio(high) > e && high < 1e3 {
        high *= 2.0;
    }
    for _ in 0..60 {
        let mid = 0.5 * (low + high);
        if restitution_of_damping_ratio(mid) > e {
            low = mid;
        } else {
            high = mid;
        }
        if high - low < 1e-10 {
            break;
        }
    }
    0.5 * (low + high)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ξ kept for an e is the bisection's, bit for bit, however often
    /// it is asked for, and it gives back e (to the bisection's 1e-10 in ξ
    /// and the integration's ~1e-7).
    #[test]
    fn a_calibrated_restitution_is_kept_as_found() {
        for e in [0.1, 0.5, 0.5, 0.87, 1.0] {
            let found = restitution_to_damping_ratio(e);
            assert_eq!(
                found.to_bits(),
                bisect_damping_ratio(e).to_bits(),
                "e = {e}"
            );
            assert_eq!(found.to_bits(), restitution_to_damping_ratio(e).to_bits());
            let back = if e < 1.0 {
                restitution_of_damping_ratio(found)
            } else {
                1.0
            };
            assert!((back - e).abs() < 1e-6, "e = {e}: back {back}");
        }
    }
}
