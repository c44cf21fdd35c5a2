//! The PNG plots of an RVE run, made from its `history.csv` (columns of
//! DESIGN.md: `step,time,` then `KEY_xx,KEY_yy,KEY_zz,KEY_xy,KEY_yz,KEY_zx,
//! KEY_yx,KEY_zy,KEY_xz,KEY_rai,KEY_aa` per formula key, …):
//!
//! * `stress_path.png` — q against p for each formula,
//! * `mean_stress.png` — p over time,
//! * `rai.png` — the relative asymmetry index over time (log scale; null /
//!   zero values are skipped),
//! * `volumetric_strain.png` — ε_v = ΔV/V₀ over time, from the void ratio:
//!   the solid volume is constant, so V/V₀ = (1 + e)/(1 + e₀) and
//!   ε_v = (e − e₀)/(1 + e₀) (compression negative),
//!
//! with p = tr σ / 3 (Pa, tension positive) and q = √(3/2 s:s) of the
//! symmetric part, exactly as in `stress.json` ([`crate::stress::diagnostics`]).

use super::csv::{read_table, Table};
use super::error::{IoError, Result};
use super::plot::line_plot;
use crate::stress::diagnostics::{deviatoric_q, mean_stress};
use crate::stress::FORMULA_KEYS;
use nalgebra::Matrix3;
use std::path::{Path, PathBuf};

/// The curves of one stress formula over a run.
#[derive(Debug, Clone, PartialEq)]
pub struct FormulaHistory {
    /// Formula key (`"bagi"`, `"nicot_modified"`, …).
    pub key: String,
    /// (p, q) per output step (Pa).
    pub stress_path: Vec<(f64, f64)>,
    /// (time, p) per output step (s, Pa).
    pub mean_stress: Vec<(f64, f64)>,
    /// (time, RAI) per output step (s, –).
    pub rai: Vec<(f64, f64)>,
}

use crate::stress::report::COMPONENTS;

/// The curves of every formula whose nine components are in `table`.
/// `path` only names the file in errors (a missing `time` column).
pub fn formula_histories(path: &Path, table: &Table) -> Result<Vec<FormulaHistory>> {
    let time = table.column("time").ok_or_else(|| IoError::Parse {
        path: path.to_path_buf(),
        line: 1,
        message: "no `time` column; expected the history.csv header step,time,...".into(),
    })?;
    let mut histories = Vec::new();
    for key in FORMULA_KEYS {
        let columns: Option<Vec<Vec<f64>>> = COMPONENTS
            .iter()
            .map(|(suffix, _, _)| table.column(&format!("{key}_{suffix}")))
            .collect();
        let Some(columns) = columns else { continue };
        let rai = table.column(&format!("{key}_rai"));
        let mut h = FormulaHistory {
            key: key.to_owned(),
            stress_path: Vec::with_capacity(time.len()),
            mean_stress: Vec::with_capacity(time.len()),
            rai: Vec::with_capacity(time.len()),
        };
        for (row, &t) in time.iter().enumerate() {
            let mut sigma = Matrix3::zeros();
            for ((_, i, j), column) in COMPONENTS.iter().zip(&columns) {
                sigma[(*i, *j)] = column[row];
            }
            let p = mean_stress(&sigma);
            h.stress_path.push((p, deviatoric_q(&sigma)));
            h.mean_stress.push((t, p));
            if let Some(rai) = &rai {
                h.rai.push((t, rai[row]));
            }
        }
        histories.push(h);
    }
    Ok(histories)
}

/// Read `history_csv` and write `stress_path.png`, `mean_stress.png` and
/// `rai.png` into `plots_dir` (created if missing). Returns the files written.
pub fn plot_rve_history(history_csv: &Path, plots_dir: &Path) -> Result<Vec<PathBuf>> {
    let table = read_table(history_csv)?;
    let histories = formula_histories(history_csv, &table)?;
    std::fs::create_dir_all(plots_dir).map_err(|e| IoError::os("cannot create", plots_dir, e))?;
    let curves = |pick: fn(&FormulaHistory) -> &[(f64, f64)]| -> Vec<(&str, &[(f64, f64)])> {
        histories
            .iter()
            .map(|h| (h.key.as_str(), pick(h)))
            .collect()
    };
    let mut written = Vec::new();
    let mut plot = |file: &str, title: &str, x_label: &str, y_label: &str, series, log_y| {
        let path = plots_dir.join(file);
        line_plot(&path, title, x_label, y_label, series, log_y)?;
        written.push(path);
        Ok::<(), IoError>(())
    };
    let path_pq = curves(|h| &h.stress_path);
    plot(
        "stress_path.png",
        "Stress path",
        "p = tr σ / 3 (Pa)",
        "q (Pa)",
        &path_pq,
        false,
    )?;
    let mean = curves(|h| &h.mean_stress);
    plot(
        "mean_stress.png",
        "Mean stress",
        "time (s)",
        "p (Pa)",
        &mean,
        false,
    )?;
    let rai = curves(|h| &h.rai);
    let title = "Relative asymmetry index (eq. 24)";
    plot("rai.png", title, "time (s)", "RAI", &rai, true)?;
    if let Some(strain) = volumetric_strain(&table) {
        let curve = [("void ratio", strain.as_slice())];
        plot(
            "volumetric_strain.png",
            "Volumetric strain",
            "time (s)",
            "ε_v = (e − e₀)/(1 + e₀)",
            &curve,
            false,
        )?;
    }
    Ok(written)
}

/// (time, ε_v) from the `void_ratio` column: ε_v = (e − e₀)/(1 + e₀) with
/// e₀ the first finite void ratio (the solid volume is constant). `None`
/// without the columns or a finite first value.
pub fn volumetric_strain(table: &Table) -> Option<Vec<(f64, f64)>> {
    let time = table.column("time")?;
    let void_ratio = table.column("void_ratio")?;
    let e0 = *void_ratio.iter().find(|e| e.is_finite())?;
    Some(
        time.into_iter()
            .zip(void_ratio)
            .filter(|(_, e)| e.is_finite())
            .map(|(t, e)| (t, (e - e0) / (1.0 + e0)))
            .collect(),
    )
}
