//! The cheap per-step measurement the servo needs: Bagi's stress, eq. (3),
//! `σ = (1/V) [Σ_I f^c ⊗ l^c + Σ_E f^e ⊗ l^e]` (Pa, tension positive) with
//! `l^c = x_B − x_A` (through the periodic image in a periodic cell,
//! `DemSystem::branch_vector`) and `l^e = x^e − x_p` (DESIGN.md pairing), and an
//! estimate of the diagonal of the contact stiffness in Voigt form,
//! `K_I = (1/V) Σ k_n (sym(n ⊗ l))_I²` (Pa), the gain scale of the stress
//! servo. No allocation; the full report is `stress::evaluate`.

use crate::dem::system::DemSystem;
use nalgebra::{Matrix3, Vector3};

/// Voigt index pairs (xx, yy, zz, xy, yz, zx).
pub const VOIGT_PAIRS: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (2, 0)];

/// Stress and servo stiffness of the current state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    /// Bagi stress σ (Pa).
    pub stress: Matrix3<f64>,
    /// Normal-contact stiffness estimate per Voigt component (Pa).
    pub stiffness: [f64; 6],
}

/// Every touching contact as (force on A f (N), unit normal n from A to
/// the other body, branch vector l (m), k_n (N/m), the law's slot), walls
/// and loads included (loads: no stiffness, n = 0). `visit` is called in a
/// fixed order.
pub fn for_each_contact(
    system: &DemSystem,
    mut visit: impl FnMut(&Vector3<f64>, &Vector3<f64>, &Vector3<f64>, ContactSlot),
) {
    for (k, r) in system.contacts.results().iter().enumerate() {
        if r.overlap > 0.0 {
            visit(
                &r.force,
                &r.normal,
                &system.branch_vector(k),
                ContactSlot::Pair(k),
            );
        }
    }
    let n_walls = system.walls.len();
    for (slot, r) in system.wall_results().iter().enumerate() {
        if r.overlap > 0.0 {
            let i = slot / n_walls;
            let arm = r.point - system.particles.position[i];
            visit(&r.force, &r.normal, &arm, ContactSlot::Wall(slot));
        }
    }
    for load in &system.loads {
        visit(
            &load.force,
            &Vector3::zeros(),
            &load.offset,
            ContactSlot::Load,
        );
    }
}

/// Which result a contact of [`for_each_contact`] comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContactSlot {
    /// Index into `contacts.result` / the neighbour list.
    Pair(usize),
    /// Index into `wall_results` (`particle * n_walls + wall`).
    Wall(usize),
    /// An applied load (no stiffness).
    Load,
}

impl ContactSlot {
    /// k_n (N/m) of the contact.
    pub fn normal_stiffness(&self, system: &DemSystem) -> f64 {
        match *self {
            ContactSlot::Pair(k) => system.contacts.results()[k].normal_stiffness,
            ContactSlot::Wall(s) => system.wall_results()[s].normal_stiffness,
            ContactSlot::Load => 0.0,
        }
    }
}

/// Bagi stress and servo stiffness for the volume `volume` (m³).
pub fn measure(system: &DemSystem, volume: f64) -> Measurement {
    let mut stress = Matrix3::zeros();
    let mut stiffness = [0.0; 6];
    for_each_contact(system, |f, n, l, slot| {
        stress += f * l.transpose();
        let k_n = slot.normal_stiffness(system);
        if k_n > 0.0 {
            for (s, &(i, j)) in stiffness.iter_mut().zip(&VOIGT_PAIRS) {
                let e = 0.5 * (n[i] * l[j] + n[j] * l[i]);
                *s += k_n * e * e;
            }
        }
    });
    let inverse = 1.0 / volume;
    Measurement {
        stress: stress * inverse,
        stiffness: stiffness.map(|s| s * inverse),
    }
}

/// Voigt form (xx, yy, zz, xy, yz, zx) of the symmetric part of a tensor.
pub fn to_voigt(s: &Matrix3<f64>) -> [f64; 6] {
    VOIGT_PAIRS.map(|(i, j)| 0.5 * (s[(i, j)] + s[(j, i)]))
}
