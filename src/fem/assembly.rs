//! B-matrices, element stiffness and internal force, and the global sparse
//! assembly.
//!
//! * Strain–displacement matrix of node a with `∂N_a/∂x = (b_x, b_y, b_z)`,
//!   Voigt rows (xx, yy, zz, xy, yz, zx), engineering shears:
//!   `B_a = [[b_x,0,0],[0,b_y,0],[0,0,b_z],[b_y,b_x,0],[0,b_z,b_y],[b_z,0,b_x]]`.
//! * Element stiffness `K_e = Σ_g B_gᵀ D_g B_g det J_g w_g` and internal force
//!   `f_e = Σ_g B_gᵀ σ_g det J_g w_g` (N).
//! * The CSC pattern is built once from the node adjacency (3×3 blocks per
//!   node pair) and reused for every Newton iteration; each element keeps
//!   the positions of its node-pair blocks, so scattering is a direct add.
//! * The element loop runs in parallel (rayon) over chunks of elements into
//!   per-element buffers, then scatters serially in element order: the sum
//!   order never depends on the thread schedule, so results are bit-identical
//!   for any thread count.

use rayon::prelude::*;

use super::element::{ElementKind, MAX_NODES};
use super::material::{MaterialError, MaterialPoint, Tangent, Voigt};
use super::mesh::Mesh;
use super::quadrature::{element_rule, Integration, QuadPoint};

/// Shape functions, their spatial gradients and the Jacobian determinant at
/// one point of an element.
#[derive(Clone, Copy)]
pub struct PointGradients {
    pub n: [f64; MAX_NODES],
    pub dndx: [[f64; 3]; MAX_NODES],
    pub det_j: f64,
}

/// Spatial gradients at natural point `xi` of an element with node
/// coordinates `x` (Gmsh order). `None` if det J ≤ 0 (inverted element).
pub fn point_gradients(kind: ElementKind, x: &[[f64; 3]], xi: [f64; 3]) -> Option<PointGradients> {
    let nn = kind.node_count();
    let mut n = [0.0; MAX_NODES];
    let mut dn = [[0.0; 3]; MAX_NODES];
    kind.shape(xi, &mut n, &mut dn);
    // J[k][l] = ∂x_l/∂ξ_k
    let mut j = [[0.0; 3]; 3];
    for a in 0..nn {
        for k in 0..3 {
            for l in 0..3 {
                j[k][l] += dn[a][k] * x[a][l];
            }
        }
    }
    let det = j[0][0] * (j[1][1] * j[2][2] - j[1][2] * j[2][1])
        - j[0][1] * (j[1][0] * j[2][2] - j[1][2] * j[2][0])
        + j[0][2] * (j[1][0] * j[2][1] - j[1][1] * j[2][0]);
    if det.is_nan() || det <= 0.0 {
        return None;
    }
    let inv = [
        [
            (j[1][1] * j[2][2] - j[1][2] * j[2][1]) / det,
            (j[0][2] * j[2][1] - j[0][1] * j[2][2]) / det,
            (j[0][1] * j[1][2] - j[0][2] * j[1][1]) / det,
        ],
        [
            (j[1][2] * j[2][0] - j[1][0] * j[2][2]) / det,
            (j[0][0] * j[2][2] - j[0][2] * j[2][0]) / det,
            (j[0][2] * j[1][0] - j[0][0] * j[1][2]) / det,
        ],
        [
            (j[1][0] * j[2][1] - j[1][1] * j[2][0]) / det,
            (j[0][1] * j[2][0] - j[0][0] * j[2][1]) / det,
            (j[0][0] * j[1][1] - j[0][1] * j[1][0]) / det,
        ],
    ];
    // grad_x N = J⁻¹ grad_ξ N
    let mut dndx = [[0.0; 3]; MAX_NODES];
    for a in 0..nn {
        for l in 0..3 {
            dndx[a][l] = (0..3).map(|k| inv[l][k] * dn[a][k]).sum();
        }
    }
    Some(PointGradients {
        n,
        dndx,
        det_j: det,
    })
}

/// Engineering strain `B u` at a point, from the element's nodal
/// displacements `u` (3 per node).
pub fn strain(g: &PointGradients, nn: usize, u: &[f64]) -> Voigt {
    let mut e = [0.0; 6];
    for a in 0..nn {
        let [bx, by, bz] = g.dndx[a];
        let (ux, uy, uz) = (u[3 * a], u[3 * a + 1], u[3 * a + 2]);
        e[0] += bx * ux;
        e[1] += by * uy;
        e[2] += bz * uz;
        e[3] += by * ux + bx * uy;
        e[4] += bz * uy + by * uz;
        e[5] += bz * ux + bx * uz;
    }
    e
}

/// Columns of B for node a (6 × 3).
fn b_block(d: [f64; 3]) -> [[f64; 3]; 6] {
    let [bx, by, bz] = d;
    [
        [bx, 0.0, 0.0],
        [0.0, by, 0.0],
        [0.0, 0.0, bz],
        [by, bx, 0.0],
        [0.0, bz, by],
        [bz, 0.0, bx],
    ]
}

/// The Gauss-point state of one element: its material points, one per
/// quadrature point, in rule order.
pub struct ElementState {
    pub materials: Vec<Box<dyn MaterialPoint>>,
}

/// Failure while evaluating elements.
#[derive(Debug)]
pub enum AssemblyError {
    /// det J ≤ 0 at a Gauss point: the element is inverted or degenerate.
    Inverted { element: usize },
    /// A material point failed to return a state.
    Material {
        element: usize,
        gauss_point: usize,
        error: MaterialError,
    },
}

/// The sparse pattern of the global stiffness (CSC, all dofs, square,
/// structurally symmetric).
pub struct Pattern {
    pub n_dof: usize,
    pub col_ptr: Vec<usize>,
    pub row_idx: Vec<usize>,
    /// For element e, node pair (a, b): index of node a in the adjacency of
    /// node b, at `elem_pos[elem_ptr[e] + a * nn + b]`.
    elem_ptr: Vec<usize>,
    elem_pos: Vec<u32>,
}

impl Pattern {
    /// Build the pattern from the element connectivity.
    pub fn new(mesh: &Mesh) -> Self {
        let n_nodes = mesh.nodes.len();
        let mut node_elems: Vec<Vec<u32>> = vec![Vec::new(); n_nodes];
        for (e, el) in mesh.elements.iter().enumerate() {
            for &a in el.nodes() {
                node_elems[a].push(e as u32);
            }
        }
        let mut adj_ptr = Vec::with_capacity(n_nodes + 1);
        let mut adj: Vec<usize> = Vec::new();
        adj_ptr.push(0);
        let mut scratch = Vec::new();
        for elems in &node_elems {
            scratch.clear();
            for &e in elems {
                scratch.extend_from_slice(mesh.elements[e as usize].nodes());
            }
            scratch.sort_unstable();
            scratch.dedup();
            adj.extend_from_slice(&scratch);
            adj_ptr.push(adj.len());
        }
        let n_dof = 3 * n_nodes;
        let mut col_ptr = Vec::with_capacity(n_dof + 1);
        let mut row_idx = Vec::with_capacity(9 * adj.len());
        col_ptr.push(0);
        for j in 0..n_nodes {
            for _ in 0..3 {
                for &i in &adj[adj_ptr[j]..adj_ptr[j + 1]] {
                    row_idx.extend_from_slice(&[3 * i, 3 * i + 1, 3 * i + 2]);
                }
                col_ptr.push(row_idx.len());
            }
        }
        let mut elem_ptr = Vec::with_capacity(mesh.elements.len() + 1);
        let mut elem_pos = Vec::new();
        elem_ptr.push(0);
        for el in &mesh.elements {
            let nodes = el.nodes();
            for &a in nodes {
                for &b in nodes {
                    let list = &adj[adj_ptr[b]..adj_ptr[b + 1]];
                    let pos = list.binary_search(&a).unwrap_or(0);
                    elem_pos.push(pos as u32);
                }
            }
            elem_ptr.push(elem_pos.len());
        }
        Pattern {
            n_dof,
            col_ptr,
            row_idx,
            elem_ptr,
            elem_pos,
        }
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// Position in the value array of entry (3a + i, 3b + j), where `pos` is
    /// the index of node a among the neighbours of node b.
    #[inline]
    fn slot(&self, b: usize, j: usize, pos: usize, i: usize) -> usize {
        self.col_ptr[3 * b + j] + 3 * pos + i
    }

    /// Position of the diagonal entry of dof `d`.
    pub fn diagonal_slot(&self, d: usize) -> usize {
        let rows = &self.row_idx[self.col_ptr[d]..self.col_ptr[d + 1]];
        self.col_ptr[d] + rows.binary_search(&d).unwrap_or(0)
    }
}

/// Prescribed increments of the constrained dofs `du_c` (zero elsewhere)
/// and the output `force = K_fc du_c` on the free dofs.
pub struct Lifting<'a> {
    pub du_c: &'a [f64],
    pub force: &'a mut [f64],
}

fn lift(mesh: &Mesh, e: usize, ke: &[f64], constrained: &[bool], l: &mut Lifting<'_>) {
    let nodes = mesh.elements[e].nodes();
    let nd = 3 * nodes.len();
    for (b, &nb) in nodes.iter().enumerate() {
        for j in 0..3 {
            let col = 3 * nb + j;
            let dc = l.du_c[col];
            if !constrained[col] || dc == 0.0 {
                continue;
            }
            for (a, &na) in nodes.iter().enumerate() {
                for i in 0..3 {
                    let row = 3 * na + i;
                    if !constrained[row] {
                        l.force[row] += ke[(3 * a + i) * nd + 3 * b + j] * dc;
                    }
                }
            }
        }
    }
}

/// Results of one assembly pass.
pub struct Assembled {
    /// True if every material tangent was symmetric.
    pub symmetric: bool,
}

/// Element loop driver: quadrature rules and reusable buffers.
pub struct Assembler {
    pub integration: Integration,
    rules: [Vec<QuadPoint>; 4],
    ke_buf: Vec<f64>,
    fe_buf: Vec<f64>,
    /// Elements per parallel chunk.
    chunk: usize,
}

fn kind_index(kind: ElementKind) -> usize {
    match kind {
        ElementKind::Hex8 => 0,
        ElementKind::Hex20 => 1,
        ElementKind::Tet4 => 2,
        ElementKind::Tet10 => 3,
    }
}

const MAX_DOF: usize = 3 * MAX_NODES;

impl Assembler {
    pub fn new(integration: Integration) -> Self {
        let rules = [
            ElementKind::Hex8,
            ElementKind::Hex20,
            ElementKind::Tet4,
            ElementKind::Tet10,
        ]
        .map(|k| element_rule(k, integration));
        let chunk = 2048;
        Assembler {
            integration,
            rules,
            ke_buf: vec![0.0; chunk * MAX_DOF * MAX_DOF],
            fe_buf: vec![0.0; chunk * MAX_DOF],
            chunk,
        }
    }

    /// The quadrature rule used for an element type.
    pub fn rule(&self, kind: ElementKind) -> &[QuadPoint] {
        &self.rules[kind_index(kind)]
    }

    /// Evaluate every element at the displacement increment `du` (from the
    /// committed state, all dofs): materials get their trial strain
    /// increments; the tangent is scattered into `values` (pattern order),
    /// skipping rows and columns of `constrained` dofs (their diagonal gets
    /// 1), and the internal force into `f_int` (all dofs). With `lifting`,
    /// also `K_fc Δu_c` (the coupling of the free rows to a prescribed
    /// increment of the constrained dofs).
    #[allow(clippy::too_many_arguments)]
    pub fn assemble(
        &mut self,
        mesh: &Mesh,
        pattern: &Pattern,
        du: &[f64],
        states: &mut [ElementState],
        constrained: &[bool],
        mut lifting: Option<Lifting<'_>>,
        values: &mut [f64],
        f_int: &mut [f64],
    ) -> Result<Assembled, AssemblyError> {
        values.iter_mut().for_each(|v| *v = 0.0);
        f_int.iter_mut().for_each(|v| *v = 0.0);
        if let Some(l) = lifting.as_mut() {
            l.force.iter_mut().for_each(|v| *v = 0.0);
        }
        let mut symmetric = true;
        let n_el = mesh.elements.len();
        let mut start = 0;
        while start < n_el {
            let end = (start + self.chunk).min(n_el);
            let rules = &self.rules;
            let ke_chunks =
                self.ke_buf[..(end - start) * MAX_DOF * MAX_DOF].par_chunks_mut(MAX_DOF * MAX_DOF);
            let fe_chunks = self.fe_buf[..(end - start) * MAX_DOF].par_chunks_mut(MAX_DOF);
            let results: Vec<Result<bool, AssemblyError>> = states[start..end]
                .par_iter_mut()
                .zip(ke_chunks)
                .zip(fe_chunks)
                .enumerate()
                .map(|(i, ((state, ke), fe))| {
                    let e = start + i;
                    let el = &mesh.elements[e];
                    element_response(mesh, e, du, &rules[kind_index(el.kind)], state, ke, fe)
                })
                .collect();
            for r in results {
                symmetric &= r?;
            }
            for e in start..end {
                let ke = &self.ke_buf[(e - start) * MAX_DOF * MAX_DOF..];
                let fe = &self.fe_buf[(e - start) * MAX_DOF..];
                scatter(mesh, pattern, e, ke, fe, constrained, values, f_int);
                if let Some(l) = lifting.as_mut() {
                    lift(mesh, e, ke, constrained, l);
                }
            }
            start = end;
        }
        for (d, &c) in constrained.iter().enumerate() {
            if c {
                values[pattern.diagonal_slot(d)] = 1.0;
            }
        }
        Ok(Assembled { symmetric })
    }
}

fn element_dofs(nodes: &[usize], v: &[f64], out: &mut [f64; MAX_DOF]) {
    for (a, &n) in nodes.iter().enumerate() {
        out[3 * a..3 * a + 3].copy_from_slice(&v[3 * n..3 * n + 3]);
    }
}

/// Gather the node coordinates of an element.
pub fn element_coords(mesh: &Mesh, e: usize) -> [[f64; 3]; MAX_NODES] {
    let mut x = [[0.0; 3]; MAX_NODES];
    for (a, &n) in mesh.elements[e].nodes().iter().enumerate() {
        x[a] = mesh.nodes[n];
    }
    x
}

/// Stiffness `ke` (row-major nd × nd, nd = 3 nn) and internal force `fe`
/// of element `e`; returns whether all tangents were symmetric.
fn element_response(
    mesh: &Mesh,
    e: usize,
    du: &[f64],
    rule: &[QuadPoint],
    state: &mut ElementState,
    ke: &mut [f64],
    fe: &mut [f64],
) -> Result<bool, AssemblyError> {
    let el = &mesh.elements[e];
    let nn = el.kind.node_count();
    let nd = 3 * nn;
    let x = element_coords(mesh, e);
    let mut ue = [0.0; MAX_DOF];
    element_dofs(el.nodes(), du, &mut ue);
    ke[..nd * nd].iter_mut().for_each(|v| *v = 0.0);
    fe[..nd].iter_mut().for_each(|v| *v = 0.0);
    let mut symmetric = true;
    let mut db = [[0.0; MAX_DOF]; 6];
    for (g, qp) in rule.iter().enumerate() {
        let pg = point_gradients(el.kind, &x[..nn], qp.xi)
            .ok_or(AssemblyError::Inverted { element: e })?;
        let de = strain(&pg, nn, &ue[..nd]);
        let mp = &mut state.materials[g];
        let (sigma, d): (Voigt, Tangent) =
            mp.trial(&de).map_err(|error| AssemblyError::Material {
                element: e,
                gauss_point: g,
                error,
            })?;
        symmetric &= mp.tangent_is_symmetric();
        let w = pg.det_j * qp.weight;
        // DB = D · B (6 × nd)
        for a in 0..nn {
            let b = b_block(pg.dndx[a]);
            for i in 0..6 {
                for c in 0..3 {
                    db[i][3 * a + c] = (0..6).map(|k| d[i][k] * b[k][c]).sum::<f64>() * w;
                }
            }
        }
        for a in 0..nn {
            let b = b_block(pg.dndx[a]);
            for r in 0..3 {
                let row = 3 * a + r;
                fe[row] += (0..6).map(|k| b[k][r] * sigma[k]).sum::<f64>() * w;
                let krow = &mut ke[row * nd..row * nd + nd];
                for k in 0..6 {
                    let bk = b[k][r];
                    if bk != 0.0 {
                        for (kv, dv) in krow.iter_mut().zip(&db[k][..nd]) {
                            *kv += bk * dv;
                        }
                    }
                }
            }
        }
    }
    Ok(symmetric)
}

#[allow(clippy::too_many_arguments)]
fn scatter(
    mesh: &Mesh,
    pattern: &Pattern,
    e: usize,
    ke: &[f64],
    fe: &[f64],
    constrained: &[bool],
    values: &mut [f64],
    f_int: &mut [f64],
) {
    let nodes = mesh.elements[e].nodes();
    let nn = nodes.len();
    let nd = 3 * nn;
    let pos = &pattern.elem_pos[pattern.elem_ptr[e]..pattern.elem_ptr[e + 1]];
    for (a, &na) in nodes.iter().enumerate() {
        for i in 0..3 {
            f_int[3 * na + i] += fe[3 * a + i];
        }
    }
    for (b, &nb) in nodes.iter().enumerate() {
        for j in 0..3 {
            let col = 3 * nb + j;
            if constrained[col] {
                continue;
            }
            for (a, &na) in nodes.iter().enumerate() {
                let p = pos[a * nn + b] as usize;
                for i in 0..3 {
                    if !constrained[3 * na + i] {
                        values[pattern.slot(nb, j, p, i)] += ke[(3 * a + i) * nd + 3 * b + j];
                    }
                }
            }
        }
    }
}
