//! Linear elastic solutions against closed forms.
#![allow(clippy::needless_range_loop)] // index loops over xyz components

use fexdem::fem::boundary::{
    body_load, group_faces, pressure_load, surface_load, Load, LoadCase, Ramp,
};
use fexdem::fem::element::ElementKind;
use fexdem::fem::generate::box_mesh;
use fexdem::fem::material::{LinearElastic, MaterialPoint};
use fexdem::fem::mesh::Mesh;
use fexdem::fem::quadrature::{element_rule, Integration};
use fexdem::fem::solver::{Model, StepSettings};

fn elastic(
    e: f64,
    nu: f64,
) -> impl FnMut(usize, usize) -> Result<Box<dyn MaterialPoint>, fexdem::fem::FemError> {
    move |_, _| Ok(Box::new(LinearElastic::new(e, nu)) as Box<dyn MaterialPoint>)
}

fn solve(mesh: Mesh, loads: LoadCase, e: f64, nu: f64) -> Model {
    let mut model = Model::new(mesh, loads, Integration::Full, elastic(e, nu)).unwrap();
    let settings = StepSettings {
        count: 1,
        tolerance: 1e-10,
        displacement_tolerance: 1e-8,
        ..StepSettings::default()
    };
    model
        .run(&settings, &mut |_, _| Ok(()), &mut |_| {})
        .unwrap();
    model
}

fn fix_group(mesh: &Mesh, loads: &mut LoadCase, group: &str, comps: &[usize]) {
    let nodes = mesh.surface_group_nodes(group).unwrap();
    for &c in comps {
        loads.fix(&nodes, c, Ramp::Linear(0.0));
    }
}

/// A column standing on a fixed base under its own weight, ν = 0 (no
/// lateral coupling): σ_zz = −ρ g (L − z), u_z(z) = −(ρ g / E)(L z − z²/2).
/// The quadratic field is in the hex20 space; for hex8 the 1D linear-element
/// argument (consistent loads) makes the nodal values exact too.
#[test]
fn bar_under_gravity_matches_closed_form() {
    let (e, rho, g, len) = (1.0e7, 2000.0, 9.81, 2.0);
    for (kind, layers) in [(ElementKind::Hex20, 3), (ElementKind::Hex8, 6)] {
        let mesh = box_mesh(kind, [0.0; 3], [0.3, 0.3, len], [1, 1, layers]);
        let mut loads = LoadCase::default();
        fix_group(&mesh, &mut loads, "zmin", &[0, 1, 2]);
        let density = vec![rho; mesh.elements.len()];
        let rule = element_rule(kind, Integration::Full);
        let f = body_load(&mesh, &density, [0.0, 0.0, -g], |_| rule.as_slice()).unwrap();
        loads.loads.push(Load {
            name: "gravity".into(),
            vector: f,
            factor: Ramp::Linear(1.0),
        });
        let model = solve(mesh, loads, e, 0.0);
        let exact = |z: f64| -(rho * g / e) * (len * z - 0.5 * z * z);
        let scale = exact(len).abs();
        let mut err: f64 = 0.0;
        for (n, x) in model.mesh.nodes.iter().enumerate() {
            err = err
                .max((model.u[3 * n + 2] - exact(x[2])).abs())
                .max(model.u[3 * n].abs())
                .max(model.u[3 * n + 1].abs());
        }
        println!("{kind:?}: max nodal error / max |u| = {:.2e}", err / scale);
        assert!(err / scale < 1e-10, "{kind:?}: {}", err / scale);
    }
}

/// Quarter of a thick-walled cylinder a ≤ r ≤ b under internal pressure p,
/// plane strain (u_z = 0 on both ends), symmetry planes x = 0 and y = 0.
/// Lamé: u_r = (1+ν)/E [(1−2ν) A r + B / r], A = p a²/(b²−a²), B = A b².
fn lame_error(kind: ElementKind, n_r: usize, n_theta: usize) -> f64 {
    let (a, b, p, e, nu) = (1.0, 2.0, 1.0e5, 1.0e8, 0.3);
    let mut mesh = box_mesh(
        kind,
        [a, 0.0, 0.0],
        [b, std::f64::consts::FRAC_PI_2, 0.1],
        [n_r, n_theta, 1],
    );
    mesh.map_nodes(|[r, t, z]| [r * t.cos(), r * t.sin(), z]);
    let mut loads = LoadCase::default();
    fix_group(&mesh, &mut loads, "ymin", &[1]); // θ = 0: the plane y = 0
    fix_group(&mesh, &mut loads, "ymax", &[0]); // θ = π/2: the plane x = 0
    fix_group(&mesh, &mut loads, "zmin", &[2]);
    fix_group(&mesh, &mut loads, "zmax", &[2]);
    let faces = group_faces(&mesh, "xmin").unwrap();
    loads.loads.push(Load {
        name: "p".into(),
        vector: pressure_load(&mesh, &faces, p),
        factor: Ramp::Linear(1.0),
    });
    let model = solve(mesh, loads, e, nu);
    let aa = p * a * a / (b * b - a * a);
    let bb = aa * b * b;
    let ur = |r: f64| (1.0 + nu) / e * ((1.0 - 2.0 * nu) * aa * r + bb / r);
    let mut err: f64 = 0.0;
    for (n, x) in model.mesh.nodes.iter().enumerate() {
        let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
        let (c, s) = (x[0] / r, x[1] / r);
        let exact = [ur(r) * c, ur(r) * s];
        err = err
            .max((model.u[3 * n] - exact[0]).abs())
            .max((model.u[3 * n + 1] - exact[1]).abs());
    }
    err / ur(a)
}

#[test]
fn thick_cylinder_under_internal_pressure_matches_lame() {
    let coarse = lame_error(ElementKind::Hex20, 2, 4);
    let fine = lame_error(ElementKind::Hex20, 4, 8);
    let rate = (coarse / fine).log2();
    println!("hex20 Lame: max nodal error {coarse:.3e} -> {fine:.3e}, observed order {rate:.2}");
    assert!(fine < 1e-3, "hex20 fine mesh error {fine}");
    // quadratic elements: O(h^3) nodal displacement error; allow a margin
    assert!(rate > 2.5, "hex20 order {rate}");
    let c8 = lame_error(ElementKind::Hex8, 4, 8);
    let f8 = lame_error(ElementKind::Hex8, 8, 16);
    let r8 = (c8 / f8).log2();
    println!("hex8 Lame: max nodal error {c8:.3e} -> {f8:.3e}, observed order {r8:.2}");
    assert!(r8 > 1.7 && f8 < 2e-2, "hex8 order {r8}, error {f8}");
    let t10 = lame_error(ElementKind::Tet10, 4, 8);
    println!("tet10 Lame: max nodal error {t10:.3e}");
    assert!(t10 < 5e-3);
}

/// Tip deflection of a cantilever (L = 10, square section h = 1, ν = 0,
/// fully clamped root, shear traction on the tip face) against Timoshenko
/// beam theory δ = P L³/(3 E I) + P L/(κ G A), κ = 5/6. With ν = 0 the
/// bending is uniform across the width, so one element through y suffices.
fn cantilever_tip(kind: ElementKind, k: usize) -> f64 {
    let (len, e, traction) = (10.0, 1.0e7, -1.0e3);
    let mesh = box_mesh(kind, [0.0; 3], [len, 1.0, 1.0], [10 * k, 1, 2 * k]);
    let mut loads = LoadCase::default();
    fix_group(&mesh, &mut loads, "xmin", &[0, 1, 2]);
    let faces = group_faces(&mesh, "xmax").unwrap();
    loads.loads.push(Load {
        name: "tip".into(),
        vector: surface_load(&mesh, &faces, |_| [0.0, 0.0, traction]),
        factor: Ramp::Linear(1.0),
    });
    let tip = mesh.surface_group_nodes("xmax").unwrap();
    let model = solve(mesh, loads, e, 0.0);
    let uz: f64 = tip.iter().map(|&n| model.u[3 * n + 2]).sum::<f64>() / tip.len() as f64;
    let p = traction.abs();
    let (i, a, g) = (1.0 / 12.0, 1.0, e / 2.0);
    let beam = p * len.powi(3) / (3.0 * e * i) + p * len / (5.0 / 6.0 * g * a);
    -uz / beam
}

#[test]
fn cantilever_converges_to_beam_theory_at_the_expected_order() {
    let d: Vec<f64> = (1..4)
        .map(|j| cantilever_tip(ElementKind::Hex8, 1 << j))
        .collect();
    let order = ((d[1] - d[0]) / (d[2] - d[1])).log2();
    let extrapolated = d[2] + (d[2] - d[1]) / (2f64.powf(order) - 1.0);
    println!("hex8 tip deflection / beam theory: {d:?}, observed order {order:.2}, extrapolated {extrapolated:.4}");
    // full-integration hex8 is stiff in bending (shear locking): the error
    // falls as h^2
    assert!(
        d[0] < d[1] && d[1] < d[2],
        "monotone convergence from below"
    );
    assert!(order > 1.7 && order < 2.3, "hex8 order {order}");
    assert!(
        (extrapolated - 1.0).abs() < 0.01,
        "extrapolated tip {extrapolated}"
    );
    let q: Vec<f64> = (0..2)
        .map(|j| cantilever_tip(ElementKind::Hex20, 1 << j))
        .collect();
    println!("hex20 tip deflection / beam theory: {q:?}");
    assert!((q[1] - 1.0).abs() < 0.01 && (q[1] - extrapolated).abs() < 0.005);
}
