//! Analytic lattice stresses and the Cauchy check.
//!
//! All forces here are exact equilibria built by hand, so the closed forms
//! hold to round-off: sums of at most a few thousand terms of equal
//! magnitude, relative float error ~1e-14; tolerance 1e-12.

mod stress_common;

use std::collections::HashMap;

use fexdem::stress::formulas::all_tensors;
use fexdem::stress::input::StressInput;
use fexdem::stress::{evaluate, FORMULA_KEYS};
use stress_common::*;

const TOL: f64 = 1e-12;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= TOL * a.abs().max(b.abs())
}

/// Simple cubic n×n×n array of equal spheres (radius r) in a wall box of
/// side L = 2 n r, every contact (internal and wall) carrying the normal
/// force F.
///
/// Bagi, σ_xx: the internal contacts along x are n²(n − 1), each with
/// f ⊗ l = (−F)(2r); the wall contacts on the two x walls are 2n², each with
/// f = ±F, l^e = ∓r, so f l^e = −F r. Hence
/// V σ_xx = −2rF n²(n − 1) − 2n² F r = −2 r F n³, and with V = L³ = 8n³r³,
/// σ_xx = −F / (4 r²) = −n² F / L². Off-diagonal: every f ∥ l, so 0.
/// Weber misses the 2n² wall gaps: σ_xx = −n² F / L² · (n − 1) / n.
#[test]
fn simple_cubic_bagi_and_weber_closed_forms() {
    for n in [1usize, 2, 3, 5] {
        let (r, f) = (1.5e-3, 0.05);
        let input = cubic_lattice([n; 3], r, [f; 3]);
        let t = all_tensors(&input);
        let l = 2.0 * n as f64 * r;
        let bagi = -((n * n) as f64) * f / (l * l);
        let weber = bagi * (n - 1) as f64 / n as f64;
        for i in 0..3 {
            assert!(
                close(t.bagi[(i, i)], bagi),
                "n={n}: bagi {}",
                t.bagi[(i, i)]
            );
            assert!(
                (t.weber[(i, i)] - weber).abs() <= TOL * bagi.abs(),
                "n={n}: weber"
            );
            for j in 0..3 {
                if i != j {
                    assert!(t.bagi[(i, j)].abs() <= TOL * bagi.abs());
                }
            }
        }
    }
}

/// Anisotropic squeeze of an n_x × n_y × n_z array: all contacts along axis
/// k carry F_k. By the count above σ_kk = −F_k / (4 r²) for Bagi, and, the
/// specimen being weightless and in equilibrium, Drescher = static
/// equivalence = Bagi (eq. 6 with F^p = 0; eq. 12 with g = 0), and the
/// dynamic formulas reduce to their static parts (all at rest).
#[test]
fn anisotropic_squeeze_all_static_formulas_agree() {
    let (r, forces) = (2e-3, [0.3, 0.1, 0.2]);
    let input = cubic_lattice([4, 3, 2], r, forces);
    let t = all_tensors(&input);
    for (k, f) in forces.iter().enumerate() {
        assert!(close(t.bagi[(k, k)], -f / (4.0 * r * r)));
    }
    let scale = t.bagi.norm();
    for (key, s) in t.entries() {
        if key == "weber" || key == "nicot" {
            continue; // miss the boundary-radius gaps
        }
        assert!(
            (s - t.bagi).norm() <= TOL * scale,
            "{key} differs from bagi"
        );
    }
}

/// Cauchy check: σ · n of Bagi equals the traction measured on each wall,
/// force on the wall / area. For the x = 0 wall (n = +x into the specimen)
/// the n_y n_z contacts push it with −F_x each: traction −F_x n_y n_z /
/// (L_y L_z) x̂ = −F_x/(4r²) x̂ = σ_xx x̂ = σ n. Weber's σ · n misses the
/// gaps and fails the check by the factor (n_x − 1)/n_x.
#[test]
fn cauchy_check_bagi_normal_traction_equals_wall_traction() {
    let (r, forces) = (1e-3, [0.3, 0.1, 0.2]);
    let input = cubic_lattice([4, 3, 5], r, forces);
    let report = evaluate(&input);
    assert_eq!(report.walls.len(), 6);
    for w in &report.walls {
        let traction = w.traction.expect("positive area");
        let bagi = w.sigma_n.bagi;
        let weber = w.sigma_n.weber;
        let scale = V3::from(traction).norm();
        assert!(scale > 0.0);
        assert!(
            (V3::from(bagi) - V3::from(traction)).norm() <= TOL * scale,
            "wall {}",
            w.id
        );
        assert!((V3::from(weber) - V3::from(traction)).norm() > 0.1 * scale);
        for key in FORMULA_KEYS {
            assert!(w.sigma_n.get(key).is_some());
        }
    }
}

/// Uniform periodic lattice: `sites` in units of half the cubic cell side
/// a, repeated m times per axis in a periodic cell of side m a; every pair
/// at one of the `offsets` (half-cell units, one of each ± pair) is a
/// contact carrying the compressive normal force F; branch vectors are
/// taken through the periodic images. No walls, no external contacts.
fn periodic_lattice(
    sites: &[[i64; 3]],
    offsets: &[[i64; 3]],
    a: f64,
    m: i64,
    f: f64,
) -> StressInput {
    let period = 2 * m; // in half-cell units
    let cell = m as f64 * a;
    let mut input = empty_input(cell.powi(3), V3::repeat(cell / 2.0), V3::zeros());
    let mut index = HashMap::new();
    for i in 0..m {
        for j in 0..m {
            for k in 0..m {
                for s in sites {
                    let h = [2 * i + s[0], 2 * j + s[1], 2 * k + s[2]];
                    index.insert(h, input.particles.len());
                    let x = V3::new(h[0] as f64, h[1] as f64, h[2] as f64) * (a / 2.0);
                    input.particles.push(sphere(x, 1.0, 1.0));
                }
            }
        }
    }
    let mut sorted: Vec<_> = index.iter().map(|(h, i)| (*h, *i)).collect();
    sorted.sort_by_key(|(_, i)| *i);
    for (h, a_idx) in sorted {
        for o in offsets {
            let nb = [0, 1, 2].map(|d| (h[d] + o[d]).rem_euclid(period));
            let b_idx = index[&nb];
            let branch = V3::new(o[0] as f64, o[1] as f64, o[2] as f64) * (a / 2.0);
            let normal = branch.normalize();
            let xa = input.particles[a_idx].position;
            input.internal.push(fexdem::stress::input::InternalContact {
                a: a_idx,
                b: b_idx,
                force: -normal * f,
                branch,
                point: xa + branch / 2.0,
                normal,
            });
        }
    }
    input
}

/// Closed forms for uniform lattices: per cubic cell of volume a³ there are
/// N_cell Z / 2 contacts, each with f ⊗ l = −2rF n ⊗ n; by cubic symmetry
/// Σ n ⊗ n over them is (N_cell Z / 6) I. So σ = −2rF N_cell Z / (6 a³) I.
/// * BCC: N_cell = 2, Z = 8, touching along ⟨111⟩: a = 4r/√3 →
///   σ = −(16/3) r F · 3√3/(64 r³) I = −√3 F / (4 r²) I.
/// * FCC: N_cell = 4, Z = 12, touching along ⟨110⟩: a = 2√2 r →
///   σ = −16 r F / (16√2 r³) I = −F / (√2 r²) I.
/// * SC (check of the builder): N_cell = 1, Z = 6, a = 2r → −F/(4r²) I.
///
/// With no external contacts Bagi = Weber.
#[test]
fn periodic_sc_bcc_fcc_closed_forms() {
    let (r, f) = (1e-3, 0.7);
    let sc_offsets = [[2, 0, 0], [0, 2, 0], [0, 0, 2]];
    let bcc_offsets = [[1, 1, 1], [1, 1, -1], [1, -1, 1], [1, -1, -1]];
    let fcc_offsets = [
        [1, 1, 0],
        [1, -1, 0],
        [1, 0, 1],
        [1, 0, -1],
        [0, 1, 1],
        [0, 1, -1],
    ];
    // (name, sites, contact offsets, cell side a, closed-form sigma_ii)
    type Case<'a> = (&'a str, Vec<[i64; 3]>, &'a [[i64; 3]], f64, f64);
    let cases: [Case; 3] = [
        (
            "sc",
            vec![[0, 0, 0]],
            &sc_offsets,
            2.0 * r,
            -f / (4.0 * r * r),
        ),
        (
            "bcc",
            vec![[0, 0, 0], [1, 1, 1]],
            &bcc_offsets,
            4.0 * r / 3f64.sqrt(),
            -3f64.sqrt() * f / (4.0 * r * r),
        ),
        (
            "fcc",
            vec![[0, 0, 0], [1, 1, 0], [1, 0, 1], [0, 1, 1]],
            &fcc_offsets,
            2.0 * 2f64.sqrt() * r,
            -f / (2f64.sqrt() * r * r),
        ),
    ];
    for (name, sites, offsets, a, sigma) in cases {
        for m in [2i64, 3] {
            let input = periodic_lattice(&sites, offsets, a, m, f);
            // the branch vectors have the touching length 2r
            assert!(input
                .internal
                .iter()
                .all(|c| (c.branch.norm() - 2.0 * r).abs() < 1e-15));
            let t = all_tensors(&input);
            let expected = M3::identity() * sigma;
            assert!(
                rel(&t.bagi, &expected, 0.0) <= TOL,
                "{name} m={m}: {}",
                t.bagi
            );
            assert!(rel(&t.weber, &expected, 0.0) <= TOL, "{name} m={m}");
        }
    }
}

/// A finite cubic block of a lattice in a wall box. Sites are integer
/// triples (i, j, k) in [0, K]³ in units of the layer spacing h accepted by
/// `is_site`; centroids x = h (i, j, k) + r, walls on the six planes at
/// distance r from the outer layers (box side L = K h + 2r, origin at the
/// centre). Every internal contact (pairs at the `offsets`, one of each ±
/// pair) carries the compressive normal force F. The walls (frictionless)
/// then equilibrate the block: a particle not on a boundary layer of axis d
/// has its neighbours along d in mirror pairs, so its d-resultant vanishes;
/// a particle on such a layer gets the wall force that cancels it.
fn walled_block(
    is_site: fn([i64; 3]) -> bool,
    offsets: &[[i64; 3]],
    h: f64,
    r: f64,
    k_max: i64,
    f: f64,
) -> StressInput {
    let side = k_max as f64 * h + 2.0 * r;
    let mut input = empty_input(side.powi(3), V3::repeat(side / 2.0), V3::zeros());
    let mut index = HashMap::new();
    let mut coords = Vec::new();
    for i in 0..=k_max {
        for j in 0..=k_max {
            for k in 0..=k_max {
                if is_site([i, j, k]) {
                    index.insert([i, j, k], coords.len());
                    coords.push([i, j, k]);
                    let x = V3::new(i as f64, j as f64, k as f64) * h + V3::repeat(r);
                    input.particles.push(sphere(x, r, 2650.0));
                }
            }
        }
    }
    for (a, c) in coords.iter().enumerate() {
        for o in offsets {
            let nb = [c[0] + o[0], c[1] + o[1], c[2] + o[2]];
            if let Some(&b) = index.get(&nb) {
                let normal =
                    (input.particles[b].position - input.particles[a].position).normalize();
                let contact = contact(&input, a, b, r, r, -normal * f);
                input.internal.push(contact);
            }
        }
    }
    for axis in 0..3 {
        let e = V3::ith(axis, 1.0);
        for (plane, normal) in [(0.0, e), (side, -e)] {
            input.walls.push(fexdem::stress::input::WallView {
                point: e * plane,
                normal,
                area: side * side,
                force: V3::zeros(),
            });
        }
    }
    accumulate_resultants(&mut input);
    for (p, c) in coords.iter().enumerate() {
        for (axis, &layer) in c.iter().enumerate() {
            let e = V3::ith(axis, 1.0);
            let x = input.particles[p].position;
            let resultant = input.particles[p].contact_resultant[axis];
            if layer == 0 {
                wall_contact(&mut input, p, 2 * axis, x - e * r, -e * resultant);
            } else if layer == k_max {
                wall_contact(&mut input, p, 2 * axis + 1, x + e * r, -e * resultant);
            }
        }
    }
    accumulate_resultants(&mut input);
    input
}

/// Face- and body-centred cubic blocks between walls, against closed forms.
///
/// FCC: sites with i + j + k even, layer spacing h = a/2 = √2 r, K even
/// (K = 2 is one cubic cell). An x-inclined contact has f_x l_x =
/// −F h²/(2r) = −F r. Between two consecutive x-layers (one with j + k even,
/// one odd) each grid edge of the (K+1)² layer grid is one contact:
/// 2K(K+1) contacts, each pushing a boundary particle with F/√2 along x,
/// which the wall returns. So
/// V σ_xx = −F r · 2K²(K+1) − 2 · r · (F/√2) · 2K(K+1) = −2 F r K (K+1)(K+√2),
/// and with L = r (√2 K + 2) = √2 r (K + √2),
/// σ_xx = −F K (K+1) / (√2 r² (K+√2)²) → −F/(√2 r²) (periodic FCC) as K → ∞.
/// Weber keeps only the first term: −F K² (K+1) / (√2 r² (K+√2)³).
///
/// BCC: sites with i, j, k all even or all odd, h = a/2 = 2r/√3, K even.
/// f_x l_x = −F h²/(2r) = −(2/3) F r; each odd-layer site has 4 neighbours
/// in each adjacent even layer: (K/2)² · 4 = K² contacts per layer pair,
/// each giving F/√3 along x at the walls. So
/// V σ_xx = −(2/3) F r K³ − 2 r (F/√3) K² = −(2/3) F r K² (K + √3), and
/// with L = (2r/√3)(K + √3), σ_xx = −√3 F K² / (4 r² (K+√3)²)
/// → −√3 F/(4r²) as K → ∞. Weber: −√3 F K³ / (4 r² (K+√3)³).
///
/// Both stresses are isotropic by the cubic symmetry of the block. The
/// block is weightless and in equilibrium, so Drescher = Bagi, and the
/// Cauchy check holds on every wall.
#[test]
fn walled_fcc_and_bcc_blocks_closed_forms() {
    let (r, f) = (1e-3, 0.4);
    let s2 = 2f64.sqrt();
    let s3 = 3f64.sqrt();
    let fcc_offsets = [
        [1, 1, 0],
        [1, -1, 0],
        [1, 0, 1],
        [1, 0, -1],
        [0, 1, 1],
        [0, 1, -1],
    ];
    let bcc_offsets = [[1, 1, 1], [1, 1, -1], [1, -1, 1], [1, -1, -1]];
    let fcc_site: fn([i64; 3]) -> bool = |c| (c[0] + c[1] + c[2]) % 2 == 0;
    let bcc_site: fn([i64; 3]) -> bool =
        |c| c.iter().all(|x| x % 2 == 0) || c.iter().all(|x| x % 2 == 1);
    for k in [2i64, 4, 6] {
        let kf = k as f64;
        let fcc_bagi = -f * kf * (kf + 1.0) / (s2 * r * r * (kf + s2).powi(2));
        let fcc_weber = -f * kf * kf * (kf + 1.0) / (s2 * r * r * (kf + s2).powi(3));
        let bcc_bagi = -s3 * f * kf * kf / (4.0 * r * r * (kf + s3).powi(2));
        let bcc_weber = -s3 * f * kf.powi(3) / (4.0 * r * r * (kf + s3).powi(3));
        let cases = [
            (
                "fcc",
                walled_block(fcc_site, &fcc_offsets, s2 * r, r, k, f),
                fcc_bagi,
                fcc_weber,
            ),
            (
                "bcc",
                walled_block(bcc_site, &bcc_offsets, 2.0 * r / s3, r, k, f),
                bcc_bagi,
                bcc_weber,
            ),
        ];
        for (name, input, bagi, weber) in cases {
            // preconditions: touching contacts, every particle in equilibrium
            assert!(input
                .internal
                .iter()
                .all(|c| (c.branch.norm() - 2.0 * r).abs() < 1e-15));
            for p in &input.particles {
                assert!(
                    p.contact_resultant.norm() <= 1e-14 * f,
                    "{name} K={k}: not in equilibrium"
                );
            }
            let t = all_tensors(&input);
            assert!(
                rel(&t.bagi, &(M3::identity() * bagi), 0.0) <= TOL,
                "{name} K={k}: {} vs {bagi}",
                t.bagi
            );
            assert!(
                rel(&t.weber, &(M3::identity() * weber), 0.0) <= TOL,
                "{name} K={k}: weber"
            );
            assert!(
                rel(&t.drescher, &t.bagi, 0.0) <= TOL,
                "{name} K={k}: drescher"
            );
            let report = evaluate(&input);
            for w in &report.walls {
                let traction = V3::from(w.traction.unwrap());
                assert!((V3::from(w.sigma_n.bagi) - traction).norm() <= TOL * traction.norm());
            }
        }
    }
}

/// The paper's section 5.1 (cases 1 and 2): an n×n planar square matrix of
/// spheres (radius r, centres in the plane z = r) loaded by a constant
/// inward force F on each boundary sphere (corner spheres: one along each
/// face normal, at the surface point facing out), and the same matrix with
/// (n − 1)² small spheres of radius (√2 − 1) r filling the holes, each
/// squeezed by its four neighbours with a force G. The stress must not
/// depend on the filling ("the stress is objective and independent of
/// density"): in equilibrium Bagi = Drescher (eq. 6), which sees only the
/// unchanged boundary loads.
///
/// Equilibrium by hand: a small sphere has four equal diagonal forces
/// (balanced); an interior large sphere has four small neighbours (balanced)
/// and equal links on both sides; a boundary sphere on the x = 0 face has
/// two small neighbours pushing it out with √2 G along x, so the x-links of
/// an interior row carry F − √2 G; the rows (and columns) on the boundary
/// see one small neighbour per corner sphere, so they carry F − G/√2.
///
/// Closed form: each of the n rows carries ±F at x^e − x0 = ∓L/2, so
/// V σ_xx = −n F L; with L = 2 n r and V = L² · 2r (the slab one diameter
/// thick), σ_xx = σ_yy = −n F L / V = −F / (4 r²); σ_zz and shear 0.
#[test]
fn planar_matrix_stress_is_independent_of_filling() {
    let (n, r, f) = (10usize, 5e-3, 0.05);
    let (length, s2) = (2.0 * n as f64 * r, 2f64.sqrt());
    let volume = length * length * 2.0 * r;
    let expected = -(n as f64) * f * length / volume;
    assert!((expected + f / (4.0 * r * r)).abs() <= 1e-12 * expected.abs());
    for g in [0.0, 0.01, 0.03] {
        let origin = V3::new(length / 2.0, length / 2.0, r);
        let mut input = empty_input(volume, origin, V3::zeros());
        let large = |i: usize, j: usize| i * n + j;
        for i in 0..n {
            for j in 0..n {
                let x = V3::new((2 * i + 1) as f64 * r, (2 * j + 1) as f64 * r, r);
                input.particles.push(sphere(x, r, 2650.0));
            }
        }
        let link = |k: usize| {
            if k == 0 || k + 1 == n {
                f - g / s2
            } else {
                f - s2 * g
            }
        };
        for i in 0..n {
            for j in 0..n {
                if i + 1 < n {
                    let c = contact(
                        &input,
                        large(i, j),
                        large(i + 1, j),
                        r,
                        r,
                        -V3::x() * link(j),
                    );
                    input.internal.push(c);
                }
                if j + 1 < n {
                    let c = contact(
                        &input,
                        large(i, j),
                        large(i, j + 1),
                        r,
                        r,
                        -V3::y() * link(i),
                    );
                    input.internal.push(c);
                }
            }
        }
        let rs = (s2 - 1.0) * r;
        if g > 0.0 {
            for i in 0..n - 1 {
                for j in 0..n - 1 {
                    let x = V3::new((2 * i + 2) as f64 * r, (2 * j + 2) as f64 * r, r);
                    input.particles.push(sphere(x, rs, 2650.0));
                    let s = input.particles.len() - 1;
                    for (a, b) in [(i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1)] {
                        let l = large(a, b);
                        let normal = (x - input.particles[l].position).normalize();
                        let c = contact(&input, l, s, r, rs, -normal * g);
                        input.internal.push(c);
                    }
                }
            }
        }
        for i in 0..n {
            for j in 0..n {
                let p = large(i, j);
                let x = input.particles[p].position;
                for (axis, k) in [(0usize, i), (1, j)] {
                    let e = V3::ith(axis, 1.0);
                    for (edge, inward) in [(0, 1.0), (n - 1, -1.0)] {
                        if k == edge {
                            input.external.push(fexdem::stress::input::ExternalContact {
                                particle: p,
                                force: e * (inward * f),
                                point: x - e * (inward * r),
                                source: fexdem::stress::input::ExternalSource::Load,
                            });
                        }
                    }
                }
            }
        }
        accumulate_resultants(&mut input);
        for (p, particle) in input.particles.iter().enumerate() {
            assert!(
                particle.contact_resultant.norm() <= 1e-15,
                "G={g}: particle {p} not in equilibrium"
            );
        }
        let count = if g > 0.0 {
            n * n + (n - 1) * (n - 1)
        } else {
            n * n
        };
        assert_eq!(input.particles.len(), count); // 100 and 181 as in the paper
        let t = all_tensors(&input);
        let sigma = M3::from_diagonal(&V3::new(expected, expected, 0.0));
        assert!(
            (t.bagi - sigma).norm() <= TOL * expected.abs(),
            "G={g}: {}",
            t.bagi
        );
        // the internal force network does change with the filling: an
        // interior x-link carries F − √2 G
        let interior = input
            .internal
            .iter()
            .find(|c| c.a == large(1, 1) && c.b == large(2, 1));
        assert_eq!(interior.unwrap().force, -V3::x() * (f - s2 * g));
    }
}
