//! Time integration: the central-difference scheme with background
//! damping α of the paper, eq. (29), for translation and rotation:
//!
//! `v_{n+1/2} = (1 − αΔt/2)/(1 + αΔt/2) · v_{n−1/2} + Δt/(1 + αΔt/2) · M⁻¹ F_n`,
//! `x_{n+1} = x_n + Δt v_{n+1/2}`.
//!
//! `F_n` contains the contact, wall and load forces and gravity `m g`
//! (torques for the rotation; a sphere's inertia is isotropic, so its
//! angular velocity obeys the same scalar form with `I = 2/5 m r²`).
//!
//! The accelerations of step n are stored for the stress module. By eq. (29)
//! the difference quotient `(v_{n+1/2} − v_{n−1/2})/Δt` equals exactly
//! `M⁻¹F_n − α v_n` with `v_n = (v_{n−1/2} + v_{n+1/2})/2`: the force balance
//! of step n (for α = 0, `a_n = F_n/m` to round-off).

use super::particles::Particles;
use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

/// Particles per parallel task.
const CHUNK: usize = 1024;

/// The kick: half-step velocities from the forces of step n (eq. 29), and
/// the accelerations of step n.
pub fn kick(particles: &mut Particles, gravity: Vector3<f64>, alpha: f64, dt: f64) {
    let decay = (1.0 - 0.5 * alpha * dt) / (1.0 + 0.5 * alpha * dt);
    let gain = dt / (1.0 + 0.5 * alpha * dt);
    let Particles {
        velocity,
        angular_velocity,
        force,
        torque,
        acceleration,
        angular_acceleration,
        mass,
        inertia,
        fixed,
        ..
    } = particles;
    velocity
        .par_chunks_mut(CHUNK)
        .zip(angular_velocity.par_chunks_mut(CHUNK))
        .zip(acceleration.par_chunks_mut(CHUNK))
        .zip(angular_acceleration.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, (((v, w), a), alpha_dot))| {
            let base = c * CHUNK;
            for k in 0..v.len() {
                let i = base + k;
                if fixed[i] {
                    a[k] = Vector3::zeros();
                    alpha_dot[k] = Vector3::zeros();
                    continue;
                }
                let v_new = v[k] * decay + (force[i] / mass[i] + gravity) * gain;
                a[k] = (v_new - v[k]) / dt;
                v[k] = v_new;
                let w_new = w[k] * decay + torque[i].component_div(&inertia[i]) * gain;
                alpha_dot[k] = (w_new - w[k]) / dt;
                w[k] = w_new;
            }
        });
}

/// The drift: positions and orientations to step n+1.
pub fn drift(particles: &mut Particles, dt: f64) {
    let Particles {
        position,
        orientation,
        velocity,
        angular_velocity,
        ..
    } = particles;
    position
        .par_iter_mut()
        .zip(velocity.par_iter())
        .for_each(|(x, v)| *x += v * dt);
    orientation
        .par_iter_mut()
        .zip(angular_velocity.par_iter())
        .for_each(|(q, w)| {
            let turn = w * dt;
            if turn.norm_squared() > 0.0 {
                *q = UnitQuaternion::from_scaled_axis(turn) * *q;
            }
        });
}
