//! Consistency checks of a [`StressInput`] that arrives from outside (a
//! `state.json`, a region cut): every index must name an existing particle
//! or wall, the volume must be positive and every number finite.

use nalgebra::{Matrix3, Vector3};
use thiserror::Error;

use super::input::{ExternalSource, StressInput};

/// What is wrong with a [`StressInput`]; each variant names the item.
#[derive(Debug, Error, PartialEq)]
pub enum InputError {
    #[error("stress input: volume must be positive and finite, got {0} m^3")]
    Volume(f64),
    #[error(
        "stress input: {what} refers to particle {index}, but there are only {count} particles"
    )]
    ParticleIndex {
        what: String,
        index: usize,
        count: usize,
    },
    #[error("stress input: external contact {contact} refers to wall {index}, but there are only {count} walls")]
    WallIndex {
        contact: usize,
        index: usize,
        count: usize,
    },
    #[error("stress input: internal contact {0} joins a particle to itself")]
    SelfContact(usize),
    #[error("stress input: {0} is not finite (NaN or infinite)")]
    NotFinite(String),
}

fn finite_vec(v: &Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn finite_mat(m: &Matrix3<f64>) -> bool {
    m.iter().all(|x| x.is_finite())
}

fn check(ok: bool, what: impl FnOnce() -> String) -> Result<(), InputError> {
    if ok {
        Ok(())
    } else {
        Err(InputError::NotFinite(what()))
    }
}

impl StressInput {
    /// Check the indices, the volume and that all numbers are finite.
    /// [`crate::stress::evaluate`] assumes a validated input.
    pub fn validate(&self) -> Result<(), InputError> {
        if !(self.volume > 0.0 && self.volume.is_finite()) {
            return Err(InputError::Volume(self.volume));
        }
        check(finite_vec(&self.origin), || "origin".to_owned())?;
        check(finite_vec(&self.gravity), || "gravity".to_owned())?;
        let count = self.particles.len();
        for (i, p) in self.particles.iter().enumerate() {
            let vectors = [
                &p.position,
                &p.velocity,
                &p.acceleration,
                &p.angular_velocity,
                &p.angular_acceleration,
                &p.contact_resultant,
                &p.net_force,
            ];
            let ok = vectors.iter().all(|v| finite_vec(v))
                && finite_mat(&p.chi)
                && finite_mat(&p.inertia)
                && p.mass.is_finite()
                && p.volume.is_finite();
            check(ok, || format!("particle {i}"))?;
        }
        for (k, c) in self.internal.iter().enumerate() {
            for index in [c.a, c.b] {
                if index >= count {
                    let what = format!("internal contact {k}");
                    return Err(InputError::ParticleIndex { what, index, count });
                }
            }
            if c.a == c.b {
                return Err(InputError::SelfContact(k));
            }
            let ok = [&c.force, &c.branch, &c.point, &c.normal]
                .iter()
                .all(|v| finite_vec(v));
            check(ok, || format!("internal contact {k}"))?;
        }
        for (k, e) in self.external.iter().enumerate() {
            if e.particle >= count {
                let what = format!("external contact {k}");
                let index = e.particle;
                return Err(InputError::ParticleIndex { what, index, count });
            }
            if let ExternalSource::Wall(index) = e.source {
                if index >= self.walls.len() {
                    let count = self.walls.len();
                    return Err(InputError::WallIndex {
                        contact: k,
                        index,
                        count,
                    });
                }
            }
            let ok = finite_vec(&e.force) && finite_vec(&e.point);
            check(ok, || format!("external contact {k}"))?;
        }
        for (k, w) in self.walls.iter().enumerate() {
            let ok = finite_vec(&w.point)
                && finite_vec(&w.normal)
                && finite_vec(&w.force)
                && w.area.is_finite();
            check(ok, || format!("wall {k}"))?;
        }
        Ok(())
    }
}
