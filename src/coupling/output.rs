//! Result tables of a coupled run and their plots.
//!
//! * `convergence.csv` — one row per Newton iteration: the columns of the
//!   FEM solver (`step,attempt,time,dt,iteration,residual,residual_ratio,
//!   increment,linear_solver,status`) then `cuts` (step cuts so far in this
//!   load step) and `rve_time_s` (CPU seconds spent inside the Gauss-point
//!   material points during that iteration's assembly, summed over Gauss
//!   points: with N threads the wall time is about this / N).
//! * `load_displacement.csv` — per converged step and boundary group: mean
//!   nodal displacement (m) and summed internal nodal force (N), as written
//!   by the plain FEM solver.
//! * `stress_strain.csv` — per converged step (and step 0): the volume
//!   averages over all Gauss points of the small strain ε (tensor
//!   components, engineering shears halved) and of the stress σ (Pa),
//!   `⟨·⟩ = Σ_g (·)_g detJ_g w_g / Σ_g detJ_g w_g`, with `p = tr⟨σ⟩/3`,
//!   `q = sqrt(3 J2(⟨σ⟩))` and the volumetric strain `eps_v = tr⟨ε⟩`.
//!
//! Every table keeps its rows in memory (they go into the checkpoint, so a
//! restarted run rewrites the rows of the steps before the restart) and
//! appends each new row to its file at once.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::fem::assembly::{element_coords, point_gradients, strain};
use crate::fem::material::{deviatoric_q, mean_stress, Voigt};
use crate::fem::solver::{IterationRecord, Model};
use crate::fem::FemError;

/// A CSV file whose rows are also kept in memory.
pub struct Table {
    path: PathBuf,
    out: BufWriter<File>,
    /// Data rows written so far (without the header), without newline.
    pub rows: Vec<String>,
}

impl Table {
    /// Create `path` with `header` and the `rows` of an earlier run.
    pub fn create(path: &Path, header: &str, rows: Vec<String>) -> Result<Table, FemError> {
        let io = |e| FemError::io(path, e);
        let mut out = BufWriter::new(File::create(path).map_err(io)?);
        writeln!(out, "{header}").map_err(io)?;
        for r in &rows {
            writeln!(out, "{r}").map_err(io)?;
        }
        out.flush().map_err(io)?;
        Ok(Table {
            path: path.to_path_buf(),
            out,
            rows,
        })
    }

    /// Append one row (written through at once).
    pub fn push(&mut self, row: String) -> Result<(), FemError> {
        let io = |e| FemError::io(&self.path, e);
        writeln!(self.out, "{row}").map_err(io)?;
        self.out.flush().map_err(io)?;
        self.rows.push(row);
        Ok(())
    }
}

/// Header of `convergence.csv`: the plain solver's columns
/// ([`crate::fem::output::CONVERGENCE_COLUMNS`]), then `cuts` and
/// `rve_time_s`.
pub fn convergence_header() -> String {
    format!(
        "{},cuts,rve_time_s",
        crate::fem::output::CONVERGENCE_COLUMNS
    )
}

/// One row of `convergence.csv`; `cuts` counts the abandoned attempts of
/// the step so far, `rve_seconds` the material-point CPU time.
pub fn convergence_row(r: &IterationRecord, cuts: usize, rve_seconds: f64) -> String {
    format!(
        "{},{cuts},{rve_seconds:.6}",
        crate::fem::output::convergence_row(r)
    )
}

/// Header of `stress_strain.csv`.
pub const STRESS_STRAIN_HEADER: &str = "step,time,eps_xx,eps_yy,eps_zz,eps_xy,eps_yz,eps_zx,sigma_xx,sigma_yy,sigma_zz,sigma_xy,sigma_yz,sigma_zx,p,q,eps_v";

/// Volume averages of the committed strain (tensor shear components) and
/// stress over all Gauss points of the model.
pub fn volume_averages(model: &Model) -> (Voigt, Voigt) {
    let (mut eps, mut sig, mut volume) = ([0.0; 6], [0.0; 6], 0.0);
    for (e, el) in model.mesh.elements.iter().enumerate() {
        let nn = el.kind.node_count();
        let x = element_coords(&model.mesh, e);
        let mut ue = [0.0; 3 * crate::fem::element::MAX_NODES];
        for (a, &n) in el.nodes().iter().enumerate() {
            ue[3 * a..3 * a + 3].copy_from_slice(&model.u[3 * n..3 * n + 3]);
        }
        let rule = model.assembler.rule(el.kind);
        for (qp, mp) in rule.iter().zip(&model.states[e].materials) {
            let Some(pg) = point_gradients(el.kind, &x[..nn], qp.xi) else {
                continue;
            };
            let w = pg.det_j * qp.weight;
            let de = strain(&pg, nn, &ue[..3 * nn]);
            let s = mp.stress();
            for i in 0..6 {
                let half = if i < 3 { 1.0 } else { 0.5 };
                eps[i] += w * half * de[i];
                sig[i] += w * s[i];
            }
            volume += w;
        }
    }
    let v = volume.max(f64::MIN_POSITIVE);
    (eps.map(|x| x / v), sig.map(|x| x / v))
}

/// One row of `stress_strain.csv` for the committed state.
pub fn stress_strain_row(step: usize, model: &Model) -> String {
    let (eps, sig) = volume_averages(model);
    let mut line = format!("{step},{:.12e}", model.time);
    for v in eps.iter().chain(&sig) {
        let _ = write!(line, ",{v:.12e}");
    }
    let _ = write!(
        line,
        ",{:.12e},{:.12e},{:.12e}",
        mean_stress(&sig),
        deviatoric_q(&sig),
        eps[0] + eps[1] + eps[2]
    );
    line
}

/// `plots/load_displacement.png` (force F_z of every boundary group against
/// its mean u_z), `plots/convergence.png` (see [`plot_convergence`]) and `plots/stress_strain.png` (q and −p of the volume
/// averaged stress against the axial strain −⟨ε_zz⟩), from the CSV files.
pub fn write_plots(dir: &Path) -> crate::error::Result<()> {
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots)
        .map_err(|e| crate::error::FexdemError::io(&plots, "cannot create", e))?;
    let table = crate::io::csv::read_table(&dir.join("load_displacement.csv"))?;
    let mut curves: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for c in &table.columns {
        let Some(g) = c.strip_suffix("_uz") else {
            continue;
        };
        if let (Some(u), Some(f)) = (
            table.column(&format!("{g}_uz")),
            table.column(&format!("{g}_fz")),
        ) {
            curves.push((g.to_owned(), u.into_iter().zip(f).collect()));
        }
    }
    let series: Vec<(&str, &[(f64, f64)])> = curves
        .iter()
        .map(|(n, p)| (n.as_str(), p.as_slice()))
        .collect();
    crate::io::plot::line_plot(
        &plots.join("load_displacement.png"),
        "Load-displacement of the boundary groups",
        "mean displacement u_z (m)",
        "force F_z (N)",
        &series,
        false,
    )?;
    plot_convergence(dir, &plots)?;
    let ss = crate::io::csv::read_table(&dir.join("stress_strain.csv"))?;
    if let (Some(ezz), Some(p), Some(q)) = (ss.column("eps_zz"), ss.column("p"), ss.column("q")) {
        let axial: Vec<f64> = ezz.iter().map(|e| -e).collect();
        let q_curve: Vec<(f64, f64)> = axial.iter().copied().zip(q).collect();
        let p_curve: Vec<(f64, f64)> = axial.iter().copied().zip(p.iter().map(|p| -p)).collect();
        crate::io::plot::line_plot(
            &plots.join("stress_strain.png"),
            "Macroscopic stress-strain (volume average over the Gauss points)",
            "axial strain -eps_zz (-)",
            "stress (Pa)",
            &[("q", &q_curve), ("-p", &p_curve)],
            false,
        )?;
    }
    Ok(())
}

/// `plots/convergence.png`: the relative residual of every Newton iteration
/// of the run (log scale) against the running iteration count, one curve
/// per load step, from `convergence.csv` (columns `step`, `iteration`,
/// `residual_ratio`; rows whose ratio is not a positive number — a failed
/// material point — are left out).
fn plot_convergence(dir: &Path, plots: &Path) -> crate::error::Result<()> {
    let path = dir.join("convergence.csv");
    let text = crate::io::read_to_string_capped(&path, crate::io::csv::MAX_TABLE_BYTES)?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let column = |name: &str| header.iter().position(|c| *c == name);
    let (Some(step_col), Some(ratio_col)) = (column("step"), column("residual_ratio")) else {
        return Ok(());
    };
    let mut curves: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for (count, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        let (Some(step), Some(ratio)) = (fields.get(step_col), fields.get(ratio_col)) else {
            continue;
        };
        let Ok(ratio) = ratio.parse::<f64>() else {
            continue;
        };
        if !(ratio > 0.0 && ratio.is_finite()) {
            continue;
        }
        let name = format!("step {step}");
        if curves.last().is_none_or(|(n, _)| *n != name) {
            curves.push((name, Vec::new()));
        }
        if let Some((_, points)) = curves.last_mut() {
            points.push(((count + 1) as f64, ratio));
        }
    }
    if curves.is_empty() {
        return Ok(());
    }
    let series: Vec<(&str, &[(f64, f64)])> = curves
        .iter()
        .map(|(n, p)| (n.as_str(), p.as_slice()))
        .collect();
    crate::io::plot::line_plot(
        &plots.join("convergence.png"),
        "Newton convergence (every iteration of the run)",
        "iteration (running count)",
        "relative residual",
        &series,
        true,
    )?;
    Ok(())
}
