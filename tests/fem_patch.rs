//! Patch tests: an isoparametric element reproduces any linear displacement
//! field exactly, whatever the distortion of the mesh (completeness). With
//! `u = A x + c` prescribed on the boundary nodes, the interior nodes must
//! follow the same field and every Gauss point must carry the constant
//! stress `σ = D sym(A)` — to round-off (1e-10 relative).
#![allow(clippy::needless_range_loop)] // index loops over xyz components

use fexdem::fem::boundary::{LoadCase, Ramp};
use fexdem::fem::element::{ElementKind, TET10_EDGES};
use fexdem::fem::generate::{box_mesh, BOX_FACES};
use fexdem::fem::material::{apply, Elasticity, LinearElastic, MaterialPoint};
use fexdem::fem::quadrature::Integration;
use fexdem::fem::solver::{Model, StepSettings};

const A: [[f64; 3]; 3] = [
    [1.0e-3, 2.0e-4, -3.0e-4],
    [-1.0e-4, -2.0e-3, 5.0e-4],
    [4.0e-4, 1.5e-4, 7.0e-4],
];
const C: [f64; 3] = [1.0e-4, -2.0e-4, 3.0e-4];

fn field(x: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| C[i] + (0..3).map(|j| A[i][j] * x[j]).sum::<f64>())
}

/// Deterministic pseudo-random number in [-1, 1].
fn jitter(i: usize, k: usize) -> f64 {
    let s = ((i * 3 + k) as f64 * 12.9898 + 78.233).sin() * 43758.5453;
    2.0 * (s - s.floor()) - 1.0
}

fn patch_test(kind: ElementKind, n: usize, integration: Integration) {
    let mut mesh = box_mesh(kind, [0.0; 3], [1.0, 1.2, 0.9], [n, n, n]);
    let h = 1.0 / n as f64;
    let on_boundary = |x: [f64; 3]| {
        let hi = [1.0, 1.2, 0.9];
        (0..3).any(|d| x[d].abs() < 1e-12 || (x[d] - hi[d]).abs() < 1e-12)
    };
    // distort interior nodes by up to 0.2 h in each direction (curved
    // edges for hex20)
    let orig = mesh.nodes.clone();
    for (i, x) in mesh.nodes.iter_mut().enumerate() {
        if !on_boundary(orig[i]) {
            for k in 0..3 {
                x[k] += 0.2 * h * jitter(i, k);
            }
        }
    }
    if kind == ElementKind::Tet10 {
        // straight-edged tet10 (mid-edge nodes back on the chords): with
        // curved edges cof(J)·∇N is cubic and the degree-2 four-point rule
        // no longer integrates it exactly, so the patch test would only
        // hold to the quadrature error.
        for el in mesh.elements.clone() {
            for (m, [a, b]) in TET10_EDGES.iter().enumerate() {
                let (p, q) = (mesh.nodes[el.nodes[*a]], mesh.nodes[el.nodes[*b]]);
                mesh.nodes[el.nodes[4 + m]] = [0, 1, 2].map(|d| 0.5 * (p[d] + q[d]));
            }
        }
    }
    let mut loads = LoadCase::default();
    let mut boundary_nodes = Vec::new();
    for face in BOX_FACES {
        boundary_nodes.extend(mesh.surface_group_nodes(face).unwrap());
    }
    boundary_nodes.sort_unstable();
    boundary_nodes.dedup();
    for &nd in &boundary_nodes {
        let u = field(mesh.nodes[nd]);
        for c in 0..3 {
            loads.fix(&[nd], c, Ramp::Linear(u[c]));
        }
    }
    let interior = mesh.nodes.len() - boundary_nodes.len();
    assert!(interior > 0);
    let (e, nu) = (100.0e6, 0.3);
    let mut model = Model::new(mesh, loads, integration, |_, _| {
        Ok(Box::new(LinearElastic::new(e, nu)) as Box<dyn MaterialPoint>)
    })
    .unwrap();
    let settings = StepSettings {
        count: 1,
        tolerance: 1e-13,
        displacement_tolerance: 1e-12,
        ..StepSettings::default()
    };
    model
        .run(&settings, &mut |_, _| Ok(()), &mut |_| {})
        .unwrap();

    let umax = model.u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut err: f64 = 0.0;
    for (nd, x) in model.mesh.nodes.iter().enumerate() {
        let u = field(*x);
        for c in 0..3 {
            err = err.max((model.u[3 * nd + c] - u[c]).abs());
        }
    }
    let eps = [
        A[0][0],
        A[1][1],
        A[2][2],
        A[0][1] + A[1][0],
        A[1][2] + A[2][1],
        A[2][0] + A[0][2],
    ];
    let sigma = apply(
        &Elasticity {
            young: e,
            poisson: nu,
        }
        .stiffness(),
        &eps,
    );
    let smax = sigma.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut serr: f64 = 0.0;
    for st in &model.states {
        for mp in &st.materials {
            let s = mp.stress();
            for i in 0..6 {
                serr = serr.max((s[i] - sigma[i]).abs());
            }
        }
    }
    println!("{kind:?} {integration:?}: {interior} interior nodes, displacement error {:.2e}, stress error {:.2e}", err / umax, serr / smax);
    assert!(
        err / umax < 1e-10,
        "{kind:?}: displacement error {}",
        err / umax
    );
    assert!(
        serr / smax < 1e-10,
        "{kind:?}: stress error {}",
        serr / smax
    );
}

#[test]
fn hex8_patch_test_on_distorted_mesh() {
    patch_test(ElementKind::Hex8, 3, Integration::Full);
}

#[test]
fn hex20_patch_test_on_distorted_mesh() {
    patch_test(ElementKind::Hex20, 2, Integration::Full);
    patch_test(ElementKind::Hex20, 2, Integration::Reduced);
}

#[test]
fn tet4_patch_test_on_distorted_mesh() {
    patch_test(ElementKind::Tet4, 3, Integration::Full);
}

#[test]
fn tet10_patch_test_on_distorted_mesh() {
    patch_test(ElementKind::Tet10, 2, Integration::Full);
}
