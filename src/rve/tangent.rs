//! Tangent operators of the RVE (Pa, Voigt order xx, yy, zz, xy, yz, zx,
//! engineering shear strains, `D_IJ = ∂σ_I/∂ε_J`).
//!
//! (a) Contact-stiffness projection. Under an affine displacement-gradient
//! increment ΔH every contact's relative displacement is `ΔH l`, so with
//! the linearised law (normal `k_n = dF_N/dδ`, tangential `k_t`) the Bagi
//! stress changes by `Δσ_ij = C_ijkl ΔH_kl`,
//!
//! `C_ijkl = (1/V) Σ_c [k_n n_i l_j n_k l_l + k_t (δ_ik − n_i n_k) l_j l_l]`,
//!
//! walls included (`l^e = x^e − x_p`, the wall point moving with `ΔH x^e`).
//! `k_t = 8 G* a = k_n · 4 G*/E*` (Mindlin), zero for a sliding contact
//! (|F_t| at the Coulomb limit μ F_N, so also for μ = 0). This ignores
//! non-affine relaxation, particle rotations and the geometric terms, so it
//! is an upper bound of the relaxed stiffness of a disordered packing and
//! exact for an affine lattice. Voigt projection: columns average
//! `(kl, lk)` (the strain is symmetric); the *symmetric* form also
//! averages the rows `(ij, ji)` (`D` is then a symmetric matrix), the
//! *non-symmetric* form takes the row of `σ_ij` with (i, j) as in the
//! Voigt order (xy, yz, zx), i.e. the tangent of the (non-symmetric)
//! Weber/Bagi sum itself.
//!
//! (b) Finite differences: seven copies of the RVE (a reference with a
//! zero increment, and one per Voigt component with the strain `h e_J`)
//! run the same [`StrainControl`] in parallel (rayon), each on its own
//! one-thread pool, and `D_IJ = (σ_I(h e_J) − σ_I(0)) / h`. Differencing
//! against the relaxed reference, not the starting state, cancels the
//! drift of a not fully relaxed state. Its error is O(h) (the secant of
//! the Hertz law: relative `h s / (4 δ)` for spacing s and overlap δ) plus
//! the relaxation residual divided by h.

use super::control::{apply_increment, StrainControl};
use super::measure::{for_each_contact, to_voigt, ContactSlot, VOIGT_PAIRS};
use super::Rve;
use crate::dem::system::DemSystem;
use crate::error::{FexdemError, Result};
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

/// A 6×6 tangent.
pub type Tangent = [[f64; 6]; 6];

/// The tangential stiffness k_t (N/m) of a touching contact, 0 when sliding.
fn tangential_stiffness(system: &DemSystem, slot: ContactSlot) -> f64 {
    let nm = system.materials.len();
    let p = &system.particles;
    let (r, law) = match slot {
        ContactSlot::Pair(k) => {
            let (a, b) = (
                system.neighbours.pair_i[k] as usize,
                system.neighbours.pair_j[k] as usize,
            );
            (
                &system.contacts.results()[k],
                &system.pair_laws[p.material[a] * nm + p.material[b]],
            )
        }
        ContactSlot::Wall(s) => {
            let n_walls = system.walls.len();
            let (i, w) = (s / n_walls, s % n_walls);
            (
                &system.wall_results()[s],
                &system.wall_laws[w * nm + p.material[i]],
            )
        }
        ContactSlot::Load => return 0.0,
    };
    let limit = law.friction * r.normal_force;
    if limit <= 0.0 || r.tangential_force >= limit * (1.0 - 1e-9) {
        return 0.0;
    }
    r.normal_stiffness * 4.0 * law.effective_shear / law.effective_young
}

/// The fourth-order `C_ijkl` of the module doc (Pa), as `c[i][j][k][l]`.
pub fn contact_stiffness(system: &DemSystem, volume: f64) -> [[[[f64; 3]; 3]; 3]; 3] {
    let mut c = [[[[0.0; 3]; 3]; 3]; 3];
    for_each_contact(system, |_f, n, l, slot| {
        let k_n = slot.normal_stiffness(system);
        if k_n <= 0.0 {
            return;
        }
        let k_t = tangential_stiffness(system, slot);
        add_contact(&mut c, n, l, k_n, k_t);
    });
    let inverse = 1.0 / volume;
    for a in c.iter_mut().flatten().flatten().flatten() {
        *a *= inverse;
    }
    c
}

fn add_contact(
    c: &mut [[[[f64; 3]; 3]; 3]; 3],
    n: &Vector3<f64>,
    l: &Vector3<f64>,
    k_n: f64,
    k_t: f64,
) {
    for i in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                let delta = if i == k { 1.0 } else { 0.0 };
                let normal = k_n * n[i] * l[j] * n[k];
                let tangential = k_t * (delta - n[i] * n[k]) * l[j];
                for m in 0..3 {
                    c[i][j][k][m] += (normal + tangential) * l[m];
                }
            }
        }
    }
}

/// Voigt projection of `C_ijkl` (module doc).
pub fn to_voigt_tangent(c: &[[[[f64; 3]; 3]; 3]; 3], symmetric: bool) -> Tangent {
    let mut d = [[0.0; 6]; 6];
    for (row, &(i, j)) in VOIGT_PAIRS.iter().enumerate() {
        for (col, &(k, l)) in VOIGT_PAIRS.iter().enumerate() {
            let column = |i: usize, j: usize| {
                if k == l {
                    c[i][j][k][k]
                } else {
                    0.5 * (c[i][j][k][l] + c[i][j][l][k])
                }
            };
            d[row][col] = if symmetric {
                0.5 * (column(i, j) + column(j, i))
            } else {
                column(i, j)
            };
        }
    }
    d
}

/// The strain tensor of Voigt component `component` with value `h`
/// (engineering shear: ε_ij = ε_ji = h/2).
pub fn unit_strain(component: usize, h: f64) -> Matrix3<f64> {
    let (i, j) = VOIGT_PAIRS[component];
    let mut e = Matrix3::zeros();
    if i == j {
        e[(i, i)] = h;
    } else {
        e[(i, j)] = 0.5 * h;
        e[(j, i)] = 0.5 * h;
    }
    e
}

/// The finite-difference tangent of `rve` (module doc), `rve` untouched.
pub fn finite_difference(rve: &Rve, control: &StrainControl, perturbation: f64) -> Result<Tangent> {
    if !(perturbation.is_finite() && perturbation != 0.0) {
        return Err(FexdemError::BadInput(format!(
            "finite-difference tangent: the perturbation must be a non-zero number, got {perturbation}"
        )));
    }
    let paths: Vec<Option<usize>> = std::iter::once(None).chain((0..6).map(Some)).collect();
    let stresses: Vec<Result<[f64; 6]>> = paths
        .par_iter()
        .map(|component| {
            let increment = match component {
                None => Matrix3::zeros(),
                Some(c) => unit_strain(*c, perturbation),
            };
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .map_err(|e| FexdemError::Other(format!("cannot start a thread pool: {e}")))?;
            pool.install(|| {
                let mut copy = rve.clone();
                let (system, cell) = copy.parts_mut();
                apply_increment(
                    system,
                    cell,
                    &increment,
                    control,
                    "perturbation",
                    &mut |_| Ok(()),
                    &|_| false,
                )?;
                Ok(to_voigt(&copy.stress()))
            })
        })
        .collect();
    let mut columns = Vec::with_capacity(7);
    for s in stresses {
        columns.push(s?);
    }
    let mut d = [[0.0; 6]; 6];
    for col in 0..6 {
        for (row, line) in d.iter_mut().enumerate() {
            line[col] = (columns[col + 1][row] - columns[0][row]) / perturbation;
        }
    }
    Ok(d)
}
