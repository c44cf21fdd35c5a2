//! Result files of a FEM run: `convergence.csv`, `load_displacement.csv`,
//! `mesh_NNNN.vtu` (VTK XML UnstructuredGrid, ASCII) and `mesh.pvd`.
//!
//! `load_displacement.csv`: per converged step, for every boundary group,
//! the mean displacement of its nodes (m) and the sum of the internal nodal
//! forces over its nodes (N) — i.e. the total external force (applied load
//! plus support reaction) acting on the body there.
//!
//! VTU cell data are Gauss-point averages over the element: `stress` and
//! `strain` as full 3×3 tensors (9 components, row-major; tensor strain,
//! not engineering shears), `p` = tr σ / 3, `q` = sqrt(3 J2), and every
//! scalar the material reports (e.g. `plastic_strain`).

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::assembly::{element_coords, point_gradients, strain};
use super::element::ElementKind;
use super::material::{deviatoric_q, mean_stress, Voigt};
use super::solver::{IterationRecord, Model};
use super::FemError;

/// VTK cell type of an element.
pub fn vtk_cell_type(kind: ElementKind) -> u8 {
    match kind {
        ElementKind::Hex8 => 12,
        ElementKind::Hex20 => 25,
        ElementKind::Tet4 => 10,
        ElementKind::Tet10 => 24,
    }
}

/// VTK node `i` of a cell is Gmsh node `vtk_order(kind)[i]`.
pub fn vtk_order(kind: ElementKind) -> &'static [usize] {
    match kind {
        ElementKind::Hex8 => &[0, 1, 2, 3, 4, 5, 6, 7],
        // VTK edges (0,1)(1,2)(2,3)(3,0)(4,5)(5,6)(6,7)(7,4)(0,4)(1,5)(2,6)(3,7)
        ElementKind::Hex20 => &[
            0, 1, 2, 3, 4, 5, 6, 7, 8, 11, 13, 9, 16, 18, 19, 17, 10, 12, 14, 15,
        ],
        ElementKind::Tet4 => &[0, 1, 2, 3],
        // VTK edges (0,1)(1,2)(2,0)(0,3)(1,3)(2,3); Gmsh has (2,3) before (1,3)
        ElementKind::Tet10 => &[0, 1, 2, 3, 4, 5, 6, 7, 9, 8],
    }
}

fn create(path: &Path) -> Result<BufWriter<File>, FemError> {
    File::create(path)
        .map(BufWriter::new)
        .map_err(|e| FemError::io(path, e))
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
        writeln!(
            out,
            "step,attempt,time,dt,iteration,residual,residual_ratio,increment,linear_solver,status"
        )
        .map_err(|e| FemError::io(path, e))?;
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
        let status = r.status.replace(',', ";");
        if let Err(e) = writeln!(
            self.out,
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
            status
        ) {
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
        let mut header = String::from("step,time");
        for g in &model.loads.tracked {
            for c in ["ux", "uy", "uz", "fx", "fy", "fz"] {
                let _ = write!(header, ",{}_{c}", g.name);
            }
        }
        writeln!(out, "{header}").map_err(|e| FemError::io(path, e))?;
        Ok(LoadDisplacementLog {
            path: path.to_path_buf(),
            out,
        })
    }

    pub fn record(&mut self, step: usize, model: &Model) -> Result<(), FemError> {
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
        writeln!(self.out, "{line}").map_err(|e| FemError::io(&self.path, e))?;
        self.out.flush().map_err(|e| FemError::io(&self.path, e))
    }
}

fn tensor9(v: &Voigt, engineering: bool) -> [f64; 9] {
    let h = if engineering { 0.5 } else { 1.0 };
    let (xy, yz, zx) = (h * v[3], h * v[4], h * v[5]);
    [v[0], xy, zx, xy, v[1], yz, zx, yz, v[2]]
}

/// Gauss-point averages of one element: (strain, stress, extra scalars).
fn cell_averages(
    model: &Model,
    e: usize,
    names: &mut Vec<&'static str>,
) -> (Voigt, Voigt, Vec<f64>) {
    let el = &model.mesh.elements[e];
    let nn = el.kind.node_count();
    let x = element_coords(&model.mesh, e);
    let mut ue = [0.0; 60];
    for (a, &n) in el.nodes().iter().enumerate() {
        ue[3 * a..3 * a + 3].copy_from_slice(&model.u[3 * n..3 * n + 3]);
    }
    let rule = model.assembler.rule(el.kind);
    let (mut eps, mut sig) = ([0.0; 6], [0.0; 6]);
    let mut extra: Vec<f64> = Vec::new();
    let mut buf = Vec::new();
    for (g, qp) in rule.iter().enumerate() {
        if let Some(pg) = point_gradients(el.kind, &x[..nn], qp.xi) {
            let de = strain(&pg, nn, &ue[..3 * nn]);
            for i in 0..6 {
                eps[i] += de[i];
            }
        }
        let mp = &model.states[e].materials[g];
        let s = mp.stress();
        for i in 0..6 {
            sig[i] += s[i];
        }
        buf.clear();
        mp.outputs(&mut buf);
        for (k, (name, v)) in buf.iter().enumerate() {
            if k >= names.len() {
                names.push(name);
            }
            if k >= extra.len() {
                extra.push(0.0);
            }
            extra[k] += v;
        }
    }
    let m = rule.len() as f64;
    (
        eps.map(|v| v / m),
        sig.map(|v| v / m),
        extra.into_iter().map(|v| v / m).collect(),
    )
}

fn data_array(out: &mut String, name: &str, comps: usize, values: impl Iterator<Item = f64>) {
    let _ = writeln!(
        out,
        r#"        <DataArray type="Float64" Name="{name}" NumberOfComponents="{comps}" format="ascii">"#
    );
    for (i, v) in values.enumerate() {
        let _ = write!(
            out,
            "{v:.9e}{}",
            if (i + 1) % (comps.max(3)) == 0 {
                "\n"
            } else {
                " "
            }
        );
    }
    let _ = writeln!(out, "\n        </DataArray>");
}

/// Write the current committed state as a VTU file.
pub fn write_vtu(path: &Path, model: &Model) -> Result<(), FemError> {
    let mesh = &model.mesh;
    let mut s = String::new();
    let _ = writeln!(s, r#"<?xml version="1.0"?>"#);
    let _ = writeln!(
        s,
        r#"<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64">"#
    );
    let _ = writeln!(s, "  <UnstructuredGrid>");
    let _ = writeln!(
        s,
        r#"    <Piece NumberOfPoints="{}" NumberOfCells="{}">"#,
        mesh.nodes.len(),
        mesh.elements.len()
    );
    let _ = writeln!(s, "      <Points>");
    data_array(&mut s, "Points", 3, mesh.nodes.iter().flatten().copied());
    let _ = writeln!(s, "      </Points>\n      <Cells>");
    let _ = writeln!(
        s,
        r#"        <DataArray type="Int64" Name="connectivity" format="ascii">"#
    );
    for el in &mesh.elements {
        let line: Vec<String> = vtk_order(el.kind)
            .iter()
            .map(|&i| el.nodes[i].to_string())
            .collect();
        let _ = writeln!(s, "{}", line.join(" "));
    }
    let _ = writeln!(s, "        </DataArray>");
    let _ = writeln!(
        s,
        r#"        <DataArray type="Int64" Name="offsets" format="ascii">"#
    );
    let mut off = 0;
    for el in &mesh.elements {
        off += el.kind.node_count();
        let _ = write!(s, "{off} ");
    }
    let _ = writeln!(s, "\n        </DataArray>");
    let _ = writeln!(
        s,
        r#"        <DataArray type="UInt8" Name="types" format="ascii">"#
    );
    for el in &mesh.elements {
        let _ = write!(s, "{} ", vtk_cell_type(el.kind));
    }
    let _ = writeln!(s, "\n        </DataArray>\n      </Cells>");
    let _ = writeln!(s, r#"      <PointData Vectors="displacement">"#);
    data_array(&mut s, "displacement", 3, model.u.iter().copied());
    let _ = writeln!(s, "      </PointData>");
    let mut names = Vec::new();
    let cells: Vec<(Voigt, Voigt, Vec<f64>)> = (0..mesh.elements.len())
        .map(|e| cell_averages(model, e, &mut names))
        .collect();
    let _ = writeln!(s, r#"      <CellData Tensors="stress">"#);
    data_array(
        &mut s,
        "stress",
        9,
        cells.iter().flat_map(|c| tensor9(&c.1, false)),
    );
    data_array(
        &mut s,
        "strain",
        9,
        cells.iter().flat_map(|c| tensor9(&c.0, true)),
    );
    data_array(&mut s, "p", 1, cells.iter().map(|c| mean_stress(&c.1)));
    data_array(&mut s, "q", 1, cells.iter().map(|c| deviatoric_q(&c.1)));
    for (k, name) in names.iter().enumerate() {
        data_array(
            &mut s,
            name,
            1,
            cells.iter().map(|c| c.2.get(k).copied().unwrap_or(0.0)),
        );
    }
    let _ = writeln!(
        s,
        "      </CellData>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>"
    );
    std::fs::write(path, s).map_err(|e| FemError::io(path, e))
}

/// Write a ParaView collection of `(time, file name)` entries.
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> Result<(), FemError> {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n  <Collection>\n",
    );
    for (t, f) in entries {
        let _ = writeln!(
            s,
            r#"    <DataSet timestep="{t:.12e}" group="" part="0" file="{f}"/>"#
        );
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    std::fs::write(path, s).map_err(|e| FemError::io(path, e))
}
