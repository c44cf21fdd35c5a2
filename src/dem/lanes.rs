//! What the SIMD lanes of the pair loops share (`pair_lanes`,
//! `contact::law_lanes`, `ellipsoid::lanes`): a vector per lane stored
//! component by component, and a contact law per lane stored parameter by
//! parameter (structure of arrays, so that a loop over the lanes
//! vectorises).

use super::contact::hertz_mindlin::{hertz_mindlin, ContactForce, ContactKinematics};
use super::material::PairLaw;
use nalgebra::Vector3;

/// Whether this CPU runs the AVX2 versions of the lane loops (the one
/// check every loop with an AVX2 path asks; the standard library caches
/// the answer).
#[cfg(target_arch = "x86_64")]
#[inline]
pub fn has_avx2() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

/// A slice of vectors as the flat run of their components (x₀, y₀, z₀,
/// x₁, …): what a loop that treats every component alike runs over.
#[inline(always)]
pub fn components(vectors: &[Vector3<f64>]) -> &[f64] {
    bytemuck::cast_slice(vectors)
}

/// [`components`] to update.
#[inline(always)]
pub fn components_mut(vectors: &mut [Vector3<f64>]) -> &mut [f64] {
    bytemuck::cast_slice_mut(vectors)
}

/// One number per lane.
pub type Column<const N: usize> = [f64; N];
/// One vector per lane, component by component: `v[c][lane]`.
pub type Columns3<const N: usize> = [Column<N>; 3];

/// The vector of lane `lane`.
#[inline(always)]
pub fn get<const N: usize>(v: &Columns3<N>, lane: usize) -> Vector3<f64> {
    Vector3::new(v[0][lane], v[1][lane], v[2][lane])
}

/// Store `x` as the vector of lane `lane`.
#[inline(always)]
pub fn put<const N: usize>(v: &mut Columns3<N>, lane: usize, x: Vector3<f64>) {
    v[0][lane] = x.x;
    v[1][lane] = x.y;
    v[2][lane] = x.z;
}

/// The contact law ([`PairLaw`]) of every lane, parameter by parameter.
#[derive(Clone)]
pub struct LawColumns<const N: usize> {
    young: Column<N>,
    shear: Column<N>,
    friction: Column<N>,
    damping_normal: Column<N>,
    damping_tangential: Column<N>,
}

impl<const N: usize> Default for LawColumns<N> {
    fn default() -> Self {
        let zero = [0.0; N];
        LawColumns {
            young: zero,
            shear: zero,
            friction: zero,
            damping_normal: zero,
            damping_tangential: zero,
        }
    }
}

impl<const N: usize> LawColumns<N> {
    /// Store `law` as the law of lane `lane`.
    #[inline(always)]
    pub fn put(&mut self, lane: usize, law: &PairLaw) {
        self.young[lane] = law.effective_young;
        self.shear[lane] = law.effective_shear;
        self.friction[lane] = law.friction;
        self.damping_normal[lane] = law.normal_damping_ratio;
        self.damping_tangential[lane] = law.tangential_damping_ratio;
    }

    /// The law of lane `lane`.
    #[inline(always)]
    pub fn get(&self, lane: usize) -> PairLaw {
        PairLaw {
            effective_young: self.young[lane],
            effective_shear: self.shear[lane],
            friction: self.friction[lane],
            normal_damping_ratio: self.damping_normal[lane],
            tangential_damping_ratio: self.damping_tangential[lane],
        }
    }
}

/// What the contact law returns for every lane ([`ContactForce`]'s force
/// on A (N), normal and tangential magnitudes (N), Hertz tangent
/// stiffness (N/m)).
#[derive(Clone)]
pub struct ForceColumns<const N: usize> {
    pub force: Columns3<N>,
    pub normal_force: Column<N>,
    pub tangential_force: Column<N>,
    pub normal_stiffness: Column<N>,
}

impl<const N: usize> Default for ForceColumns<N> {
    fn default() -> Self {
        let zero = [0.0; N];
        ForceColumns {
            force: [zero; 3],
            normal_force: zero,
            tangential_force: zero,
            normal_stiffness: zero,
        }
    }
}

impl<const N: usize> ForceColumns<N> {
    /// Store the law's answer `f` as that of lane `lane`; the tangential
    /// force magnitude only when `TANGENTIAL` (its square root is then
    /// not computed, `pair_lanes::Answer::Forces`).
    #[inline(always)]
    pub fn put<const TANGENTIAL: bool>(&mut self, lane: usize, f: &ContactForce) {
        put(&mut self.force, lane, f.force);
        self.normal_force[lane] = f.normal_force;
        if TANGENTIAL {
            self.tangential_force[lane] = f.tangential_force;
        }
        self.normal_stiffness[lane] = f.normal_stiffness;
    }
}

/// Hertz–Mindlin (`contact::hertz_mindlin`) on lane `lane` of a batch: the
/// contact's kinematics `kinematics`, its law from `law`, its tangential
/// spring in `spring` advanced in place, time step `dt` (s); the answer
/// stored in `out` (the tangential force magnitude only when `TANGENTIAL`)
/// and returned. The law step of every lane batch.
#[inline(always)]
pub fn hertz_mindlin_on_lane<const N: usize, const TANGENTIAL: bool>(
    lane: usize,
    kinematics: &ContactKinematics,
    (law, spring): (&LawColumns<N>, &mut Columns3<N>),
    out: &mut ForceColumns<N>,
    dt: f64,
) -> ContactForce {
    let law = law.get(lane);
    let mut lane_spring = get(spring, lane);
    let f = hertz_mindlin(kinematics, &law, &mut lane_spring, dt);
    put(spring, lane, lane_spring);
    out.put::<TANGENTIAL>(lane, &f);
    f
}

/// Four rows of four words into four columns: column c holds word c of
/// rows 0–3, in row order.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub unsafe fn transpose(
    [r0, r1, r2, r3]: [std::arch::x86_64::__m256d; 4],
) -> [std::arch::x86_64::__m256d; 4] {
    use std::arch::x86_64::*;
    // (words 0 and 2, then 1 and 3, of two rows interleaved)
    let (even_01, odd_01) = (_mm256_unpacklo_pd(r0, r1), _mm256_unpackhi_pd(r0, r1));
    let (even_23, odd_23) = (_mm256_unpacklo_pd(r2, r3), _mm256_unpackhi_pd(r2, r3));
    [
        _mm256_permute2f128_pd::<0x20>(even_01, even_23),
        _mm256_permute2f128_pd::<0x20>(odd_01, odd_23),
        _mm256_permute2f128_pd::<0x31>(even_01, even_23),
        _mm256_permute2f128_pd::<0x31>(odd_01, odd_23),
    ]
}
