//! Boundary conditions and loads, resolved to dofs and load vectors.
//!
//! * Prescribed displacement components on the nodes of a physical surface
//!   group (each value a [`Ramp`] of the pseudo-time t ∈ [0, 1]).
//! * Surface traction `t` (Pa, a vector) and pressure `p` (Pa, positive
//!   pushing on the surface: traction `−p n`, n the outward normal) on a
//!   physical surface group: `f_a = ∫ N_a t dA`.
//! * Body force (gravity): `f_a = ∫ N_a ρ g dV`.
//! * All-round confining pressure: the pressure applied on every exterior
//!   face of the mesh (found from the volume elements, independent of the
//!   physical groups).
//!
//! Each load is a fixed nodal vector times a ramp factor, so the external
//! force at time t is `F(t) = Σ_k factor_k(t) F_k`.

use serde::Deserialize;

use super::assembly::{element_coords, point_gradients};
use super::element::MAX_FACE_NODES;
use super::mesh::{Face, Mesh};
use super::quadrature::{face_rule, QuadPoint};
use super::FemError;

/// A value as a function of the pseudo-time t ∈ [0, 1].
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Ramp {
    /// A number `v`: linear ramp `v · t` (so the full value is reached at
    /// the end of the load steps; 0 stays 0).
    Linear(f64),
    /// `{ table = [[t0, v0], [t1, v1], ...] }`: piecewise linear in t,
    /// constant beyond the ends (t strictly increasing).
    Table { table: Vec<[f64; 2]> },
}

impl Ramp {
    /// Value at pseudo-time t.
    pub fn at(&self, t: f64) -> f64 {
        match self {
            Ramp::Linear(v) => v * t,
            Ramp::Table { table } => {
                let Some(first) = table.first() else {
                    return 0.0;
                };
                if t <= first[0] {
                    return first[1];
                }
                for w in table.windows(2) {
                    let ([t0, v0], [t1, v1]) = (w[0], w[1]);
                    if t <= t1 {
                        return v0 + (v1 - v0) * (t - t0) / (t1 - t0);
                    }
                }
                table.last().map_or(0.0, |l| l[1])
            }
        }
    }

    /// Check a table: at least one row, finite, strictly increasing times.
    pub fn validate(&self, key: &str) -> Result<(), String> {
        match self {
            Ramp::Linear(v) if !v.is_finite() => Err(format!("{key}: expected a finite number")),
            Ramp::Linear(_) => Ok(()),
            Ramp::Table { table } => {
                if table.is_empty() {
                    return Err(format!(
                        "{key}: expected a non-empty table [[t, value], ...]"
                    ));
                }
                if table.iter().flatten().any(|v| !v.is_finite()) {
                    return Err(format!("{key}: expected finite numbers in the table"));
                }
                if table.windows(2).any(|w| w[1][0] <= w[0][0]) {
                    return Err(format!(
                        "{key}: expected strictly increasing times in the table"
                    ));
                }
                Ok(())
            }
        }
    }
}

/// A prescribed displacement of one dof (m).
#[derive(Clone, Debug)]
pub struct Dirichlet {
    pub dof: usize,
    pub value: Ramp,
}

/// A nodal load pattern (N, all dofs) scaled by a ramp factor.
#[derive(Clone, Debug)]
pub struct Load {
    pub name: String,
    pub vector: Vec<f64>,
    pub factor: Ramp,
}

/// A group of nodes whose mean displacement and total reaction/applied
/// force are reported in `load_displacement.csv`.
#[derive(Clone, Debug)]
pub struct TrackedGroup {
    pub name: String,
    pub nodes: Vec<usize>,
}

/// Everything that loads and supports the mesh.
#[derive(Clone, Debug, Default)]
pub struct LoadCase {
    pub dirichlet: Vec<Dirichlet>,
    pub loads: Vec<Load>,
    pub tracked: Vec<TrackedGroup>,
}

impl LoadCase {
    /// Prescribe component `comp` (0 = x, 1 = y, 2 = z) of every node in `nodes`.
    pub fn fix(&mut self, nodes: &[usize], comp: usize, value: Ramp) {
        for &n in nodes {
            self.dirichlet.push(Dirichlet {
                dof: 3 * n + comp,
                value: value.clone(),
            });
        }
    }

    /// External force at pseudo-time t into `f` (all dofs).
    pub fn external_force(&self, t: f64, f: &mut [f64]) {
        f.iter_mut().for_each(|v| *v = 0.0);
        for load in &self.loads {
            let s = load.factor.at(t);
            if s != 0.0 {
                for (fi, li) in f.iter_mut().zip(&load.vector) {
                    *fi += s * li;
                }
            }
        }
    }
}

/// The exterior faces of the volume elements that carry the surface
/// elements of physical group `name`.
pub fn group_faces(mesh: &Mesh, name: &str) -> Result<Vec<Face>, FemError> {
    let exterior = mesh.exterior_faces();
    let index = Mesh::exterior_face_index(&exterior);
    let mut out = Vec::new();
    for s in mesh.surface_group(name)? {
        let key = Mesh::surface_key(&mesh.surfaces[s]);
        let f = index.get(&key).ok_or_else(|| {
            FemError::BadInput(format!(
                "{}: a surface element of group '{name}' is not on the exterior of the volume mesh (loads need boundary faces)",
                mesh.source
            ))
        })?;
        out.push(exterior[*f].clone());
    }
    if out.is_empty() {
        return Err(FemError::BadInput(format!(
            "{}: surface group '{name}' has no faces",
            mesh.source
        )));
    }
    Ok(out)
}

/// Outward area vector `n dA / (dξ dη)` of a face at a natural point, and
/// the face shape functions there.
fn face_point(
    mesh: &Mesh,
    face: &Face,
    xi: [f64; 2],
    outward_sign: f64,
) -> ([f64; MAX_FACE_NODES], [f64; 3]) {
    let mut n = [0.0; MAX_FACE_NODES];
    let mut dn = [[0.0; 2]; MAX_FACE_NODES];
    face.kind.shape(xi, &mut n, &mut dn);
    let mut t = [[0.0; 3]; 2];
    for (a, &node) in face.nodes().iter().enumerate() {
        for k in 0..2 {
            for d in 0..3 {
                t[k][d] += dn[a][k] * mesh.nodes[node][d];
            }
        }
    }
    let c = [
        t[0][1] * t[1][2] - t[0][2] * t[1][1],
        t[0][2] * t[1][0] - t[0][0] * t[1][2],
        t[0][0] * t[1][1] - t[0][1] * t[1][0],
    ];
    (n, c.map(|v| v * outward_sign))
}

/// +1 if the face's parametric normal points out of its element, else −1.
fn outward_sign(mesh: &Mesh, face: &Face) -> f64 {
    let centre = match face.kind.corner_count() {
        3 => [1.0 / 3.0, 1.0 / 3.0],
        _ => [0.0, 0.0],
    };
    let (_, a) = face_point(mesh, face, centre, 1.0);
    let nf = face.kind.corner_count();
    let el = &mesh.elements[face.element];
    let ne = el.kind.corner_count();
    let mut v = [0.0; 3];
    for d in 0..3 {
        let fc: f64 = face.nodes[..nf]
            .iter()
            .map(|&i| mesh.nodes[i][d])
            .sum::<f64>()
            / nf as f64;
        let ec: f64 = el.nodes[..ne]
            .iter()
            .map(|&i| mesh.nodes[i][d])
            .sum::<f64>()
            / ne as f64;
        v[d] = fc - ec;
    }
    if a[0] * v[0] + a[1] * v[1] + a[2] * v[2] >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// Nodal forces of a surface traction over `faces`; `traction(n̂)` gives
/// the traction (Pa) for the unit outward normal n̂.
pub fn surface_load(
    mesh: &Mesh,
    faces: &[Face],
    traction: impl Fn([f64; 3]) -> [f64; 3],
) -> Vec<f64> {
    let mut f = vec![0.0; mesh.dof_count()];
    for face in faces {
        let sign = outward_sign(mesh, face);
        let rule: Vec<QuadPoint> = face_rule(face.kind);
        for qp in &rule {
            let (n, a) = face_point(mesh, face, [qp.xi[0], qp.xi[1]], sign);
            let da = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            if da == 0.0 {
                continue;
            }
            let t = traction(a.map(|v| v / da));
            for (k, &node) in face.nodes().iter().enumerate() {
                for d in 0..3 {
                    f[3 * node + d] += n[k] * t[d] * da * qp.weight;
                }
            }
        }
    }
    f
}

/// Nodal forces of a uniform pressure `p` (Pa) on `faces`: traction `−p n̂`.
pub fn pressure_load(mesh: &Mesh, faces: &[Face], p: f64) -> Vec<f64> {
    surface_load(mesh, faces, |n| n.map(|v| -p * v))
}

/// Nodal forces of the body force `ρ g` (N), `density[e]` per element
/// (kg/m³), integrated with the rules `rule(kind)`.
pub fn body_load<'r>(
    mesh: &Mesh,
    density: &[f64],
    g: [f64; 3],
    rule: impl Fn(super::element::ElementKind) -> &'r [QuadPoint],
) -> Result<Vec<f64>, FemError> {
    let mut f = vec![0.0; mesh.dof_count()];
    for (e, el) in mesh.elements.iter().enumerate() {
        if density[e] == 0.0 {
            continue;
        }
        let x = element_coords(mesh, e);
        let nn = el.kind.node_count();
        for qp in rule(el.kind) {
            let pg = point_gradients(el.kind, &x[..nn], qp.xi).ok_or_else(|| {
                FemError::BadInput(format!(
                    "{}: element {e} is inverted (det J <= 0)",
                    mesh.source
                ))
            })?;
            let w = density[e] * pg.det_j * qp.weight;
            for (a, &node) in el.nodes().iter().enumerate() {
                for d in 0..3 {
                    f[3 * node + d] += pg.n[a] * g[d] * w;
                }
            }
        }
    }
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A number ramps linearly from 0; a table interpolates linearly between
    /// its rows and is constant beyond them.
    #[test]
    fn ramps_interpolate_their_tables() {
        assert_eq!(Ramp::Linear(-0.02).at(0.5), -0.01);
        let r = Ramp::Table {
            table: vec![[0.0, 0.0], [0.2, 1.0e5], [1.0, 1.0e5]],
        };
        assert_eq!(r.at(0.1), 0.5e5);
        assert_eq!(r.at(0.6), 1.0e5);
        assert_eq!(r.at(2.0), 1.0e5);
        assert!(Ramp::Table {
            table: vec![[0.5, 0.0], [0.5, 1.0]]
        }
        .validate("k")
        .is_err());
        assert!(Ramp::Table { table: vec![] }.validate("k").is_err());
    }
}
