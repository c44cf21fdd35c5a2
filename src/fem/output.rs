//! Result files of a FEM run: `convergence.csv`, `load_displacement.csv`,
//! `mesh_NNNN.vtu` + `mesh.pvd` (the mesh, VTK XML UnstructuredGrid) and
//! `gauss_points_NNNN.vtp` + `gauss_points.pvd` (one point per Gauss point,
//! VTK XML PolyData), all written by [`crate::io::vtk`] (raw appended
//! binary, read by VTK 9, ParaView and meshio).
//!
//! `load_displacement.csv`: per converged step, for every boundary group,
//! the mean displacement of its nodes (m) and the sum of the internal nodal
//! forces over its nodes (N) — i.e. the total external force (applied load
//! plus support reaction) acting on the body there.
//!
//! Fields (names are the ParaView array names):
//! * `.vtu` point data `displacement` (m, 3 components);
//! * `.vtu` cell data: the volume averages over the element of the
//!   Gauss-point fields, `ā = Σ_g V_g a_g / Σ_g V_g` with `V_g = w_g det J_g`
//!   ([`gauss_average`]): `stress` (Pa) and `strain` (–) as full 3×3 tensors
//!   (9 components, row-major; tensor strain ε_ij, not engineering shears),
//!   `p = tr σ̄ / 3` (Pa, tension positive) and `q = sqrt(3 J2(σ̄))` (Pa) of
//!   the averaged stress, and every scalar the material reports through
//!   [`MaterialPoint::outputs`](super::material::MaterialPoint::outputs)
//!   (e.g. `plastic_strain`; `rai`, `void_ratio`, `coordination` for RVEs);
//! * `.vtp` point data, one tuple per Gauss point at its position
//!   `x_g = Σ_a N_a(ξ_g) x_a` in the undeformed mesh (m): the same `stress`,
//!   `strain`, `p`, `q` and material scalars at that point, plus `volume`
//!   (V_g, m³, so that Σ_g V_g a_g integrates a field), `element` (Int64,
//!   0-based element index) and `gauss_point` (Int64, index within the
//!   element's quadrature rule).
//!
//! A scalar that a Gauss point does not report (materials of different
//! kinds in one mesh) is NaN there. A material scalar whose name is one of
//! the arrays above is written as `material_NAME` ([`scalar_array_name`]).

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};

use super::assembly::{element_coords, point_gradients, strain};
use super::element::{ElementKind, MAX_NODES};
use super::material::{deviatoric_q, mean_stress, Voigt};
use super::solver::{IterationRecord, Model};
use super::FemError;
use crate::io::vtk::{
    gauss_average, write_mesh_vtu, write_point_cloud_vtp, CellType, DataArray, MeshCell, Pvd,
    HEX20_GMSH_TO_VTK, TET10_GMSH_TO_VTK,
};
use crate::io::IoError;

/// The VTK element of a FEM element kind.
pub fn cell_type(kind: ElementKind) -> CellType {
    match kind {
        ElementKind::Hex8 => CellType::Hex8,
        ElementKind::Hex20 => CellType::Hex20,
        ElementKind::Tet4 => CellType::Tet4,
        ElementKind::Tet10 => CellType::Tet10,
    }
}

/// VTK cell type id of an element (12 hex8, 25 hex20, 10 tet4, 24 tet10).
pub fn vtk_cell_type(kind: ElementKind) -> u8 {
    cell_type(kind).vtk_id()
}

/// VTK node `i` of a cell is Gmsh node `vtk_order(kind)[i]` (the table is
/// in [`crate::io::vtk`]'s mesh module doc).
pub fn vtk_order(kind: ElementKind) -> &'static [usize] {
    match kind {
        ElementKind::Hex8 => &[0, 1, 2, 3, 4, 5, 6, 7],
        ElementKind::Hex20 => &HEX20_GMSH_TO_VTK,
        ElementKind::Tet4 => &[0, 1, 2, 3],
        ElementKind::Tet10 => &TET10_GMSH_TO_VTK,
    }
}

fn create(path: &Path) -> Result<BufWriter<File>, FemError> {
    File::create(path)
        .map(BufWriter::new)
        .map_err(|e| FemError::io(path, e))
}

/// The columns of `convergence.csv` (the coupled driver appends its own).
pub const CONVERGENCE_COLUMNS: &str =
    "step,attempt,time,dt,iteration,residual,residual_ratio,increment,linear_solver,status";

/// One row of `convergence.csv` in the order of [`CONVERGENCE_COLUMNS`]
/// (commas in the status become semicolons).
pub fn convergence_row(r: &IterationRecord) -> String {
    format!(
        "{},{},{:.12e},{:.6e},{},{:.6e},{:.6e},{:.6e},{},{}",
        r.step,
        r.attempt,
        r.time,
        r.dt,
        r.iteration,
        r.residual,
        r.residual_ratio,
        r.increment,
        r.linear_solver,
        r.status.replace(',', ";"),
    )
}

/// Header of `load_displacement.csv`: `step,time`, then per tracked
/// boundary group its mean displacement and reaction force components.
pub fn load_displacement_header(model: &Model) -> String {
    let mut header = String::from("step,time");
    for g in &model.loads.tracked {
        for c in ["ux", "uy", "uz", "fx", "fy", "fz"] {
            let _ = write!(header, ",{}_{c}", g.name);
        }
    }
    header
}

/// One row of `load_displacement.csv` for the committed state.
pub fn load_displacement_row(step: usize, model: &Model) -> String {
    let mut line = format!("{step},{:.12e}", model.time);
    for g in &model.loads.tracked {
        let (mut u, mut f) = ([0.0; 3], [0.0; 3]);
        for &n in &g.nodes {
            for d in 0..3 {
                u[d] += model.u[3 * n + d];
                f[d] += model.f_int[3 * n + d];
            }
        }
        let m = g.nodes.len().max(1) as f64;
        for v in u {
            let _ = write!(line, ",{:.12e}", v / m);
        }
        for v in f {
            let _ = write!(line, ",{v:.12e}");
        }
    }
    line
}

/// Writer of `convergence.csv` (one row per Newton iteration).
pub struct ConvergenceLog {
    path: PathBuf,
    out: BufWriter<File>,
    error: Option<std::io::Error>,
}

impl ConvergenceLog {
    pub fn create(path: &Path) -> Result<Self, FemError> {
        let mut out = create(path)?;
        writeln!(out, "{CONVERGENCE_COLUMNS}").map_err(|e| FemError::io(path, e))?;
        Ok(ConvergenceLog {
            path: path.to_path_buf(),
            out,
            error: None,
        })
    }

    pub fn record(&mut self, r: &IterationRecord) {
        if self.error.is_some() {
            return;
        }
        if let Err(e) = writeln!(self.out, "{}", convergence_row(r)) {
            self.error = Some(e);
        }
    }

    /// Flush, reporting any write error met on the way.
    pub fn finish(&mut self) -> Result<(), FemError> {
        if let Some(e) = self.error.take() {
            return Err(FemError::io(&self.path, e));
        }
        self.out.flush().map_err(|e| FemError::io(&self.path, e))
    }
}

/// Writer of `load_displacement.csv`.
pub struct LoadDisplacementLog {
    path: PathBuf,
    out: BufWriter<File>,
}

impl LoadDisplacementLog {
    pub fn create(path: &Path, model: &Model) -> Result<Self, FemError> {
        let mut out = create(path)?;
        writeln!(out, "{}", load_displacement_header(model)).map_err(|e| FemError::io(path, e))?;
        Ok(LoadDisplacementLog {
            path: path.to_path_buf(),
            out,
        })
    }

    pub fn record(&mut self, step: usize, model: &Model) -> Result<(), FemError> {
        let line = load_displacement_row(step, model);
        writeln!(self.out, "{line}").map_err(|e| FemError::io(&self.path, e))?;
        self.out.flush().map_err(|e| FemError::io(&self.path, e))
    }
}

/// The 3×3 tensor of a Voigt vector (xx, yy, zz, xy, yz, zx); `engineering`
/// halves the shears (strain: γ_ij = 2 ε_ij).
fn tensor(v: &Voigt, engineering: bool) -> Matrix3<f64> {
    let h = if engineering { 0.5 } else { 1.0 };
    let (xy, yz, zx) = (h * v[3], h * v[4], h * v[5]);
    Matrix3::new(v[0], xy, zx, xy, v[1], yz, zx, yz, v[2])
}

/// The Voigt vector (xx, yy, zz, xy, yz, zx) of a symmetric stress tensor.
fn voigt(m: &Matrix3<f64>) -> Voigt {
    [
        m[(0, 0)],
        m[(1, 1)],
        m[(2, 2)],
        m[(0, 1)],
        m[(1, 2)],
        m[(2, 0)],
    ]
}

/// The fields at every Gauss point of a model, structure of arrays: entry
/// `g` of each vector is Gauss point `g`, element after element, each
/// element's points in the order of its quadrature rule.
#[derive(Debug, Clone, Default)]
pub struct GaussFields {
    /// Position `x_g = Σ_a N_a(ξ_g) x_a` in the undeformed mesh (m).
    pub position: Vec<Vector3<f64>>,
    /// Volume represented by the point, `V_g = w_g det J_g` (m³); 0 where
    /// the element is inverted there.
    pub volume: Vec<f64>,
    /// Element index (0-based).
    pub element: Vec<i64>,
    /// Index of the point in its element's quadrature rule.
    pub gauss_point: Vec<i64>,
    /// Small strain ε = sym ∇u (tensor components, –).
    pub strain: Vec<Matrix3<f64>>,
    /// Committed stress σ (Pa, tension positive).
    pub stress: Vec<Matrix3<f64>>,
    /// Names of the material scalars, in order of first appearance.
    pub names: Vec<&'static str>,
    /// `scalars[k][g]`: scalar `names[k]` at Gauss point g (NaN if not reported).
    pub scalars: Vec<Vec<f64>>,
    /// Element e owns Gauss points `first[e]..first[e + 1]`.
    pub first: Vec<usize>,
}

impl GaussFields {
    /// Sample every Gauss point of `model` (committed state).
    pub fn of(model: &Model) -> Self {
        let mut f = GaussFields::default();
        let mut reported = Vec::new();
        for e in 0..model.mesh.elements.len() {
            f.first.push(f.position.len());
            f.push_element(model, e, &mut reported);
        }
        f.first.push(f.position.len());
        f
    }

    fn push_element(&mut self, model: &Model, e: usize, reported: &mut Vec<(&'static str, f64)>) {
        let el = &model.mesh.elements[e];
        let nn = el.kind.node_count();
        let x = element_coords(&model.mesh, e);
        let mut ue = [0.0; 3 * MAX_NODES];
        for (a, &n) in el.nodes().iter().enumerate() {
            ue[3 * a..3 * a + 3].copy_from_slice(&model.u[3 * n..3 * n + 3]);
        }
        let (mut n, mut dn) = ([0.0; MAX_NODES], [[0.0; 3]; MAX_NODES]);
        for (g, qp) in model.assembler.rule(el.kind).iter().enumerate() {
            el.kind.shape(qp.xi, &mut n, &mut dn);
            let position =
                (0..nn).fold(Vector3::zeros(), |acc, a| acc + n[a] * Vector3::from(x[a]));
            let (volume, eps) = match point_gradients(el.kind, &x[..nn], qp.xi) {
                Some(pg) => (
                    qp.weight * pg.det_j,
                    tensor(&strain(&pg, nn, &ue[..3 * nn]), true),
                ),
                None => (0.0, Matrix3::from_element(f64::NAN)),
            };
            let mp = &model.states[e].materials[g];
            self.position.push(position);
            self.volume.push(volume);
            self.element.push(e as i64);
            self.gauss_point.push(g as i64);
            self.strain.push(eps);
            self.stress.push(tensor(&mp.stress(), false));
            reported.clear();
            mp.outputs(reported);
            self.push_scalars(reported);
        }
    }

    /// Append one Gauss point's material scalars, opening a NaN-filled
    /// column for a name not seen before.
    fn push_scalars(&mut self, reported: &[(&'static str, f64)]) {
        let count = self.position.len();
        for &(name, _) in reported {
            if !self.names.contains(&name) {
                self.names.push(name);
                self.scalars.push(vec![f64::NAN; count - 1]);
            }
        }
        for (name, column) in self.names.iter().zip(&mut self.scalars) {
            let value = reported
                .iter()
                .find(|(n, _)| n == name)
                .map_or(f64::NAN, |&(_, v)| v);
            column.push(value);
        }
    }

    /// Number of Gauss points.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// True when the model has no Gauss point.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// The volume average over element `e` of a per-Gauss-point field
    /// ([`gauss_average`]); NaN values if the element has no volume.
    fn cell_average<T>(&self, e: usize, field: &[T], nan: T) -> T
    where
        T: Copy + std::ops::Mul<f64, Output = T> + std::ops::Add<Output = T>,
    {
        let r = self.first[e]..self.first[e + 1];
        gauss_average(&field[r.clone()], &self.volume[r]).unwrap_or(nan)
    }
}

/// `p` and `q` (Pa) of each stress tensor.
fn invariants(stress: &[Matrix3<f64>]) -> (Vec<f64>, Vec<f64>) {
    stress
        .iter()
        .map(|s| {
            let v = voigt(s);
            (mean_stress(&v), deviatoric_q(&v))
        })
        .unzip()
}

/// The arrays `stress`, `strain`, `p`, `q` and the material scalars.
fn field_arrays(
    stress: &[Matrix3<f64>],
    strain: &[Matrix3<f64>],
    names: &[&str],
    scalars: &[Vec<f64>],
) -> Vec<DataArray> {
    let (p, q) = invariants(stress);
    let mut arrays = vec![
        DataArray::tensors("stress", stress),
        DataArray::tensors("strain", strain),
        DataArray::scalars("p", &p),
        DataArray::scalars("q", &q),
    ];
    for (name, column) in names.iter().zip(scalars) {
        arrays.push(DataArray::scalars(&scalar_array_name(name), column));
    }
    arrays
}

/// Array names fexdem itself writes in the mesh and Gauss-point files.
const RESERVED_NAMES: [&str; 8] = [
    "displacement",
    "stress",
    "strain",
    "p",
    "q",
    "volume",
    "element",
    "gauss_point",
];

/// The array name of a material scalar: its own name, or `material_NAME`
/// when that would clash with an array of [`RESERVED_NAMES`] (e.g. an RVE
/// reporting its `volume`).
pub fn scalar_array_name(name: &str) -> String {
    if RESERVED_NAMES.contains(&name) {
        format!("material_{name}")
    } else {
        name.to_owned()
    }
}

/// A writer error as a FEM error (OS errors keep their path).
fn fem_io_error(error: IoError) -> FemError {
    match error {
        IoError::Os { path, source, .. } => FemError::Io { path, source },
        other => FemError::Other(other.to_string()),
    }
}

/// The Gauss-point file that goes with a mesh file: `mesh_0012.vtu` →
/// `gauss_points_0012.vtp`; any other `NAME.vtu` → `NAME_gauss_points.vtp`.
pub fn gauss_points_file(mesh_file: &str) -> String {
    let stem = mesh_file.strip_suffix(".vtu").unwrap_or(mesh_file);
    match stem.strip_prefix("mesh_") {
        Some(index) => format!("gauss_points_{index}.vtp"),
        None => format!("{stem}_gauss_points.vtp"),
    }
}

/// Write one output step of the committed state: the mesh at `path`
/// (`mesh_NNNN.vtu`) and, next to it, its Gauss-point cloud
/// ([`gauss_points_file`], e.g. `gauss_points_NNNN.vtp`). Fields as in the
/// module doc.
pub fn write_vtu(path: &Path, model: &Model) -> Result<(), FemError> {
    let gauss = GaussFields::of(model);
    write_mesh(path, model, &gauss).map_err(fem_io_error)?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("mesh");
    write_gauss_points(&path.with_file_name(gauss_points_file(name)), &gauss).map_err(fem_io_error)
}

fn write_mesh(path: &Path, model: &Model, gauss: &GaussFields) -> crate::io::Result<()> {
    let mesh = &model.mesh;
    let nodes: Vec<Vector3<f64>> = mesh.nodes.iter().map(|&x| Vector3::from(x)).collect();
    let cells: Vec<MeshCell> = mesh
        .elements
        .iter()
        .map(|el| MeshCell {
            kind: cell_type(el.kind),
            nodes: vtk_order(el.kind).iter().map(|&i| el.nodes[i]).collect(),
        })
        .collect();
    let displacement: Vec<Vector3<f64>> = model
        .u
        .chunks_exact(3)
        .map(|u| Vector3::new(u[0], u[1], u[2]))
        .collect();
    let n_cells = mesh.elements.len();
    let nan = Matrix3::from_element(f64::NAN);
    let stress: Vec<_> = (0..n_cells)
        .map(|e| gauss.cell_average(e, &gauss.stress, nan))
        .collect();
    let strain: Vec<_> = (0..n_cells)
        .map(|e| gauss.cell_average(e, &gauss.strain, nan))
        .collect();
    let scalars: Vec<Vec<f64>> = gauss
        .scalars
        .iter()
        .map(|column| {
            (0..n_cells)
                .map(|e| gauss.cell_average(e, column, f64::NAN))
                .collect()
        })
        .collect();
    write_mesh_vtu(
        path,
        &nodes,
        &cells,
        &[DataArray::vectors("displacement", &displacement)],
        &field_arrays(&stress, &strain, &gauss.names, &scalars),
    )
}

fn write_gauss_points(path: &Path, gauss: &GaussFields) -> crate::io::Result<()> {
    let mut arrays = field_arrays(&gauss.stress, &gauss.strain, &gauss.names, &gauss.scalars);
    arrays.push(DataArray::scalars("volume", &gauss.volume));
    arrays.push(DataArray::scalars_i64("element", &gauss.element));
    arrays.push(DataArray::scalars_i64("gauss_point", &gauss.gauss_point));
    write_point_cloud_vtp(path, &gauss.position, &arrays)
}

/// Write the ParaView collections of a run: `path` (`mesh.pvd`) listing the
/// `(time, mesh file)` entries, and next to it `gauss_points.pvd` (for any
/// other `NAME.pvd`: `NAME_gauss_points.pvd`) listing their Gauss-point
/// files ([`gauss_points_file`]) at the same times.
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> Result<(), FemError> {
    Pvd::with_steps(path, entries.to_vec())
        .and_then(|pvd| pvd.write())
        .map_err(fem_io_error)?;
    let stem = path.file_stem().and_then(|n| n.to_str()).unwrap_or("mesh");
    let gauss_pvd = match stem {
        "mesh" => "gauss_points.pvd".to_owned(),
        other => format!("{other}_gauss_points.pvd"),
    };
    let gauss_entries = entries
        .iter()
        .map(|(t, f)| (*t, gauss_points_file(f)))
        .collect();
    Pvd::with_steps(&path.with_file_name(gauss_pvd), gauss_entries)
        .and_then(|pvd| pvd.write())
        .map_err(fem_io_error)
}
