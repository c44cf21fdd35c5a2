//! The kick of a chunk of particles, free spheres [`LANES`] at a time as
//! flat runs of components.
//!
//! A free sphere's kick is a dozen products and sums and four divisions
//! (1/m and the torque over the three principal moments, eq. 29 of the
//! module doc); one particle at a time the divider is the bottleneck, and
//! the loop over a chunk — indexing eight arrays, branching on the shape
//! and on fixity — was 16 % of the instructions of the 30,000-sphere bench
//! (cachegrind). A batch of [`LANES`] particles that are all free spheres
//! is updated component by component over the flat runs (x₀, y₀, z₀, x₁,
//! …) of its velocities, forces, torques and moments, in place
//! ([`FlatBatch`]): one loop of fixed length that the compiler vectorises,
//! four components per instruction with AVX2. (Before, each batch was
//! copied into lanes of structure-of-arrays and back, three times the
//! instructions of the arithmetic: 83 per particle-step at 30,000 spheres.)
//! Any other batch (an ellipsoid or a fixed particle in it), and the
//! chunk's last particles, take [`kick_particle`] one at a time. A
//! component computes the scalar expression, so the bits are the same
//! (`tests::lanes_give_the_bits_of_the_scalar_kick`).

use super::super::particles::ParticleShape;
use super::RigidInertia;
use crate::dem::lanes::{components, components_mut, Column};
use nalgebra::{UnitQuaternion, Vector3};

/// Particles per batch.
pub const LANES: usize = 32;

/// What every particle's kick reads besides its own state: eq. (29)'s
/// factors `decay = (1 − αΔt/2)/(1 + αΔt/2)` and `gain = Δt/(1 + αΔt/2)`
/// (s), gravity (m/s²), the background damping α (1/s), Δt (s) and 1/Δt.
#[derive(Clone, Copy, Debug)]
pub struct KickFactors {
    pub decay: f64,
    pub gain: f64,
    pub gravity: Vector3<f64>,
    pub alpha: f64,
    pub dt: f64,
    pub inv_dt: f64,
}

impl KickFactors {
    /// The factors for gravity `g` (m/s²), damping α (1/s), time step Δt (s).
    pub fn new(gravity: Vector3<f64>, alpha: f64, dt: f64) -> Self {
        KickFactors {
            decay: (1.0 - 0.5 * alpha * dt) / (1.0 + 0.5 * alpha * dt),
            gain: dt / (1.0 + 0.5 * alpha * dt),
            gravity,
            alpha,
            dt,
            // A reciprocal once, so a particle's update has one division
            // (1/m) fewer: the divider is the slowest unit of the core.
            inv_dt: 1.0 / dt,
        }
    }
}

/// The particles of one chunk: their half-step velocities and the
/// accelerations written by the kick, and what it reads (slices of the
/// same length, particle k of the chunk at index k).
pub struct KickChunk<'a> {
    pub velocity: &'a mut [Vector3<f64>],
    pub angular_velocity: &'a mut [Vector3<f64>],
    pub acceleration: &'a mut [Vector3<f64>],
    pub angular_acceleration: &'a mut [Vector3<f64>],
    pub force: &'a [Vector3<f64>],
    pub torque: &'a [Vector3<f64>],
    pub mass: &'a [f64],
    pub inertia: &'a [Vector3<f64>],
    pub orientation: &'a [UnitQuaternion<f64>],
    pub shape: &'a [ParticleShape],
    pub fixed: &'a [bool],
}

/// Eq. (29) for the translation: `v_{n+1/2}` from the half-step velocity
/// `v` before, the force `f` (N) and the mass `m` (kg).
#[inline(always)]
pub fn translation_kick(
    k: &KickFactors,
    v: &Vector3<f64>,
    f: &Vector3<f64>,
    m: f64,
) -> Vector3<f64> {
    v * k.decay + (f * (1.0 / m) + k.gravity) * k.gain
}

/// Eq. (29) for a sphere's rotation (isotropic inertia, no gyroscopic
/// term): `ω_{n+1/2}` from `ω_{n−1/2}` = `w`, the torque `t` (N m) and the
/// principal moments (kg m²).
#[inline(always)]
pub fn spin_kick(
    k: &KickFactors,
    w: &Vector3<f64>,
    t: &Vector3<f64>,
    inertia: &Vector3<f64>,
) -> Vector3<f64> {
    w * k.decay + t.component_div(inertia) * k.gain
}

/// The kick of particle `p` of the chunk; its accelerations when
/// `accelerations` (zero for a fixed particle, which does not move).
#[inline(always)]
pub fn kick_particle(k: &KickFactors, c: &mut KickChunk<'_>, p: usize, accelerations: bool) {
    if c.fixed[p] {
        if accelerations {
            c.acceleration[p] = Vector3::zeros();
            c.angular_acceleration[p] = Vector3::zeros();
        }
        return;
    }
    let (v, w) = (c.velocity[p], c.angular_velocity[p]);
    let (f, t) = (&c.force[p], &c.torque[p]);
    let v_new = translation_kick(k, &v, f, c.mass[p]);
    let w_new = match c.shape[p] {
        ParticleShape::Sphere => {
            let w_new = spin_kick(k, &w, t, &c.inertia[p]);
            if accelerations {
                c.angular_acceleration[p] = (w_new - w) * k.inv_dt;
            }
            w_new
        }
        ParticleShape::Ellipsoid => {
            let j = RigidInertia::new(&c.orientation[p], &c.inertia[p]);
            let w_new = j.kick(&w, t, k.decay, k.gain, k.dt);
            if accelerations {
                c.angular_acceleration[p] = j.euler_acceleration(&w_new, t, k.alpha, k.dt);
            }
            w_new
        }
    };
    if accelerations {
        c.acceleration[p] = (v_new - v) * k.inv_dt;
    }
    c.velocity[p] = v_new;
    c.angular_velocity[p] = w_new;
}

/// The kick of every particle of the chunk (module doc). With AVX2 the
/// lanes run four to an instruction (the same IEEE operations, so the
/// same bits).
pub fn kick_chunk(k: &KickFactors, mut c: KickChunk<'_>, accelerations: bool) {
    #[cfg(target_arch = "x86_64")]
    if crate::dem::lanes::has_avx2() {
        // SAFETY: the CPU has AVX2, checked on the line above.
        unsafe { kick_chunk_avx2(k, &mut c, accelerations) };
        return;
    }
    kick_chunk_portable(k, &mut c, accelerations);
}

/// [`kick_chunk`] compiled for the target's baseline (SSE2 on x86-64).
pub fn kick_chunk_portable(k: &KickFactors, c: &mut KickChunk<'_>, accelerations: bool) {
    kick_chunk_inline(k, c, accelerations);
}

/// [`kick_chunk`] compiled with AVX2 (no FMA, which would change the bits).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub unsafe fn kick_chunk_avx2(k: &KickFactors, c: &mut KickChunk<'_>, accelerations: bool) {
    kick_chunk_inline(k, c, accelerations);
}

#[inline(always)]
fn kick_chunk_inline(k: &KickFactors, c: &mut KickChunk<'_>, accelerations: bool) {
    let n = c.velocity.len();
    let mut batch = FlatBatch::new(k);
    let mut start = 0;
    while start + LANES <= n {
        let range = start..start + LANES;
        let free_spheres = c.shape[range.clone()]
            .iter()
            .all(|s| *s == ParticleShape::Sphere)
            & !c.fixed[range.clone()].iter().any(|f| *f);
        if free_spheres {
            batch.kick(k, c, start, accelerations);
        } else {
            for p in range {
                kick_particle(k, c, p, accelerations);
            }
        }
        start += LANES;
    }
    for p in start..n {
        kick_particle(k, c, p, accelerations);
    }
}

/// The components of the batch of particles from `start` on, as one run
/// (sliced to its length: no bounds check per component).
#[inline(always)]
fn run(vectors: &[Vector3<f64>], start: usize) -> &[f64] {
    &components(&vectors[start..start + LANES])[..COMPONENTS]
}

/// [`run`] to update.
#[inline(always)]
fn run_mut(vectors: &mut [Vector3<f64>], start: usize) -> &mut [f64] {
    &mut components_mut(&mut vectors[start..start + LANES])[..COMPONENTS]
}

/// Components per batch: three per particle.
const COMPONENTS: usize = 3 * LANES;

/// A batch of free spheres kicked as flat runs of components (x₀, y₀, z₀,
/// x₁, …): every component of v, ω, F, T and the principal moments is
/// updated by the same expression, so a loop over the run vectorises
/// without copying the particles into lanes. Only what is per particle
/// needs spreading over its three components: 1/m (one division per
/// particle), and gravity repeats with period three.
struct FlatBatch {
    /// 1/m of the batch's particles, then spread, `[3p + c] = 1/m_p`.
    inverse_mass: Column<LANES>,
    inverse_mass_spread: Column<COMPONENTS>,
    /// `[3p + c] = g_c`.
    gravity: Column<COMPONENTS>,
}

impl FlatBatch {
    fn new(k: &KickFactors) -> Self {
        FlatBatch {
            inverse_mass: [0.0; LANES],
            inverse_mass_spread: [0.0; COMPONENTS],
            gravity: std::array::from_fn(|i| k.gravity[i % 3]),
        }
    }

    /// [`translation_kick`] and [`spin_kick`] of particles `start..start +
    /// LANES` of the chunk, component by component (the same IEEE
    /// operations, so their bits), with the accelerations, the difference
    /// quotients, when asked.
    #[inline(always)]
    fn kick(&mut self, k: &KickFactors, c: &mut KickChunk<'_>, start: usize, accelerations: bool) {
        let mass = &c.mass[start..start + LANES];
        for (inverse, m) in self.inverse_mass.iter_mut().zip(mass) {
            *inverse = 1.0 / m;
        }
        for (spread, inverse) in self
            .inverse_mass_spread
            .chunks_exact_mut(3)
            .zip(&self.inverse_mass)
        {
            spread.fill(*inverse);
        }
        let (force, torque) = (run(c.force, start), run(c.torque, start));
        let inertia = run(c.inertia, start);
        let velocity = run_mut(c.velocity, start);
        let spin = run_mut(c.angular_velocity, start);
        let acceleration = run_mut(c.acceleration, start);
        let angular_acceleration = run_mut(c.angular_acceleration, start);
        for i in 0..COMPONENTS {
            let v = velocity[i];
            // `translation_kick`: v decay + (f (1/m) + g) gain
            let v_new =
                v * k.decay + (force[i] * self.inverse_mass_spread[i] + self.gravity[i]) * k.gain;
            if accelerations {
                acceleration[i] = (v_new - v) * k.inv_dt;
            }
            velocity[i] = v_new;
            let w = spin[i];
            // `spin_kick`: ω decay + (T / I) gain
            let w_new = w * k.decay + (torque[i] / inertia[i]) * k.gain;
            if accelerations {
                angular_acceleration[i] = (w_new - w) * k.inv_dt;
            }
            spin[i] = w_new;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Weyl sequence in [0, 1).
    fn uniform(k: usize) -> f64 {
        (k as f64 * 0.618_033_988_749_895).fract()
    }

    /// A chunk's inputs: three whole batches — free spheres, one with a
    /// fixed sphere, one with an ellipsoid — and five particles more.
    struct Inputs {
        velocity: Vec<Vector3<f64>>,
        angular_velocity: Vec<Vector3<f64>>,
        force: Vec<Vector3<f64>>,
        torque: Vec<Vector3<f64>>,
        mass: Vec<f64>,
        inertia: Vec<Vector3<f64>>,
        orientation: Vec<UnitQuaternion<f64>>,
        shape: Vec<ParticleShape>,
        fixed: Vec<bool>,
    }

    fn inputs() -> Inputs {
        let n = 3 * LANES + 5;
        let u = |k: usize, m: usize| uniform(17 * k + m) - 0.5;
        let vector = |k: usize, m: usize, scale: f64| {
            Vector3::new(u(k, m), u(k, m + 1), u(k, m + 2)) * scale
        };
        let mass: Vec<f64> = (0..n).map(|k| 1e-5 * (1.0 + u(k, 1))).collect();
        let ellipsoid = |k: usize| k == 2 * LANES + 9;
        Inputs {
            velocity: (0..n).map(|k| vector(k, 2, 0.1)).collect(),
            angular_velocity: (0..n).map(|k| vector(k, 5, 300.0)).collect(),
            force: (0..n).map(|k| vector(k, 8, 1e-3)).collect(),
            torque: (0..n).map(|k| vector(k, 11, 1e-7)).collect(),
            inertia: (0..n)
                .map(|k| match ellipsoid(k) {
                    true => Vector3::new(3.0, 2.0, 1.0) * 1e-12,
                    false => Vector3::repeat(0.4 * mass[k] * 1e-6),
                })
                .collect(),
            mass,
            orientation: (0..n)
                .map(|k| UnitQuaternion::from_scaled_axis(vector(k, 14, 2.0)))
                .collect(),
            shape: (0..n)
                .map(|k| match ellipsoid(k) {
                    true => ParticleShape::Ellipsoid,
                    false => ParticleShape::Sphere,
                })
                .collect(),
            fixed: (0..n).map(|k| k == LANES + 3).collect(),
        }
    }

    type Kicked = [Vec<Vector3<f64>>; 4];

    /// Kick the inputs with `kick`; the new velocities and accelerations.
    fn kicked(input: &Inputs, kick: impl Fn(&mut KickChunk<'_>)) -> Kicked {
        let n = input.mass.len();
        let [mut v, mut w] = [input.velocity.clone(), input.angular_velocity.clone()];
        let [mut a, mut alpha] = [vec![Vector3::repeat(7.0); n], vec![Vector3::repeat(7.0); n]];
        kick(&mut KickChunk {
            velocity: &mut v,
            angular_velocity: &mut w,
            acceleration: &mut a,
            angular_acceleration: &mut alpha,
            force: &input.force,
            torque: &input.torque,
            mass: &input.mass,
            inertia: &input.inertia,
            orientation: &input.orientation,
            shape: &input.shape,
            fixed: &input.fixed,
        });
        [v, w, a, alpha]
    }

    fn bits(k: &[Vec<Vector3<f64>>]) -> Vec<u64> {
        k.iter()
            .flatten()
            .flat_map(|v| v.iter().map(|c| c.to_bits()).collect::<Vec<_>>())
            .collect()
    }

    /// The lanes (baseline and AVX2 builds) give every particle the bits
    /// of eq. (29) written out one particle at a time — for the free
    /// spheres the expression itself, for the fixed particle (at rest, no
    /// acceleration) and the ellipsoid (Euler's equations) `kick_particle`.
    #[test]
    fn lanes_give_the_bits_of_the_scalar_kick() {
        let input = inputs();
        let k = KickFactors::new(Vector3::new(0.0, 0.0, -9.81), 35.0, 5e-7);
        let reference = kicked(&input, |c| {
            for p in 0..c.velocity.len() {
                if c.fixed[p] || c.shape[p] == ParticleShape::Ellipsoid {
                    kick_particle(&k, c, p, true);
                    continue;
                }
                let (v, w) = (c.velocity[p], c.angular_velocity[p]);
                let v_new = v * k.decay + (c.force[p] * (1.0 / c.mass[p]) + k.gravity) * k.gain;
                let w_new = w * k.decay + c.torque[p].component_div(&c.inertia[p]) * k.gain;
                c.acceleration[p] = (v_new - v) * k.inv_dt;
                c.angular_acceleration[p] = (w_new - w) * k.inv_dt;
                c.velocity[p] = v_new;
                c.angular_velocity[p] = w_new;
            }
        });
        let fixed = LANES + 3;
        assert_eq!(
            reference[0][fixed], input.velocity[fixed],
            "a fixed particle keeps its velocity"
        );
        assert_eq!(reference[2][fixed], Vector3::zeros());
        let portable = kicked(&input, |c| kick_chunk_portable(&k, c, true));
        assert!(bits(&portable) == bits(&reference));
        // Without accelerations they are left as they were.
        let [v, w, a, _] = kicked(&input, |c| kick_chunk_portable(&k, c, false));
        assert!(
            bits(&[v.clone(), w.clone()]) == bits(&[reference[0].clone(), reference[1].clone()])
        );
        assert!(a.iter().all(|a| *a == Vector3::repeat(7.0)));
        #[cfg(target_arch = "x86_64")]
        if crate::dem::lanes::has_avx2() {
            // SAFETY: AVX2 is present, checked above.
            let avx2 = kicked(&input, |c| unsafe { kick_chunk_avx2(&k, c, true) });
            assert!(bits(&avx2) == bits(&reference));
        }
    }
}
