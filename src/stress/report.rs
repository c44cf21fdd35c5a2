//! The full stress report of one state: every formula with its asymmetry
//! indices and invariants, plus the diagnostics. Serialises to DESIGN.md's
//! `stress.json` layout; also gives the formula columns of `history.csv` and
//! a terminal table.

use std::fmt::Write as _;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use super::diagnostics as diag;
use super::formulas::FormulaTerms;
use super::input::StressInput;
pub use super::per_formula::{PerFormula, FORMULA_KEYS};
use super::validate::InputError;

/// One formula's tensor and its scalar measures.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TensorReport {
    /// σ (Pa), `tensor[i][j] = σ_ij`, row i = force component.
    pub tensor: [[f64; 3]; 3],
    /// Eq. (24); `null` when the symmetric shear part is zero.
    pub rai: Option<f64>,
    /// Eq. (25), ‖σ − σᵀ‖_F (Pa).
    pub aa: f64,
    /// Mean stress tr σ / 3 (Pa).
    pub p: f64,
    /// Deviatoric invariant sqrt(3/2 s:s) of the symmetric part (Pa).
    pub q: f64,
}

impl TensorReport {
    /// Measures of `sigma`.
    pub fn new(sigma: &Matrix3<f64>) -> Self {
        Self {
            tensor: rows(sigma),
            rai: diag::rai(sigma),
            aa: diag::aa(sigma),
            p: diag::mean_stress(sigma),
            q: diag::deviatoric_q(sigma),
        }
    }

    /// The tensor as a matrix (Pa).
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|i, j| self.tensor[i][j])
    }
}

/// Both sides of eq. (23) as (yz, zx, xy) vectors (N m).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Moments {
    /// [`diag::volume_moment`].
    pub volume: [f64; 3],
    /// [`diag::boundary_moment`].
    pub boundary: [f64; 3],
    /// `volume − boundary`: zero when angular momentum balances.
    pub difference: [f64; 3],
}

/// One wall of the Cauchy check.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WallReport {
    /// Index of the wall in `StressInput::walls`.
    pub id: usize,
    /// Force exerted by the particles on the wall (N).
    pub force: [f64; 3],
    /// Wall area (m^2).
    pub area: f64,
    /// `force / area` (Pa); `null` for a zero area.
    pub traction: Option<[f64; 3]>,
    /// `σ · n` of each formula (Pa), n the wall normal into the specimen;
    /// equals `traction` for a boundary-consistent stress.
    pub sigma_n: PerFormula<[f64; 3]>,
}

/// Kinetic energy (J).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct KineticEnergy {
    pub translational: f64,
    pub rotational: f64,
    pub total: f64,
}

/// Everything `stress.json` holds. Undefined ratios are `null`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StressReport {
    pub time: f64,
    pub step: u64,
    /// V (m^3).
    pub volume: f64,
    pub stress: PerFormula<TensorReport>,
    pub moments: Moments,
    pub walls: Vec<WallReport>,
    pub void_ratio: Option<f64>,
    pub porosity: Option<f64>,
    /// 2 N_I / N_p.
    pub coordination: Option<f64>,
    /// Mechanical coordination of the non-rattlers.
    pub coordination_no_rattlers: Option<f64>,
    /// Number of rattlers (fewer than 2 contacts, walls counted).
    pub rattlers: usize,
    /// (1/N_I) Σ n ⊗ n, row-major.
    pub fabric: Option<[[f64; 3]; 3]>,
    pub kinetic_energy: KineticEnergy,
    pub unbalanced_force_ratio: Option<f64>,
}

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]])
}

fn array(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Evaluate every formula and diagnostic of `input`.
///
/// `input` must be valid ([`StressInput::validate`]); an input built by the
/// engine or by [`super::region::restrict_to_region`] is.
pub fn evaluate(input: &StressInput) -> StressReport {
    let tensors = FormulaTerms::from_input(input).tensors();
    let volume_moment = diag::volume_moment(input);
    let boundary_moment = diag::boundary_moment(input);
    let walls = input
        .walls
        .iter()
        .enumerate()
        .map(|(id, w)| WallReport {
            id,
            force: array(&w.force),
            area: w.area,
            traction: (w.area > 0.0).then(|| array(&diag::wall_traction(&w.force, w.area))),
            sigma_n: tensors.map(|s| array(&diag::sigma_dot_n(s, &w.normal))),
        })
        .collect();
    let rattler = diag::rattlers(input);
    let (translational, rotational) = diag::kinetic_energy(input);
    StressReport {
        time: input.time,
        step: input.step,
        volume: input.volume,
        stress: tensors.map(TensorReport::new),
        moments: Moments {
            volume: array(&volume_moment),
            boundary: array(&boundary_moment),
            difference: array(&(volume_moment - boundary_moment)),
        },
        walls,
        void_ratio: diag::void_ratio(input),
        porosity: diag::porosity(input),
        coordination: diag::coordination(input),
        coordination_no_rattlers: diag::coordination_without_rattlers(input, &rattler),
        rattlers: rattler.iter().filter(|r| **r).count(),
        fabric: diag::fabric(input).map(|f| rows(&f)),
        kinetic_energy: KineticEnergy {
            translational,
            rotational,
            total: translational + rotational,
        },
        unbalanced_force_ratio: diag::unbalanced_force_ratio(input),
    }
}

/// [`evaluate`] after [`StressInput::validate`]: the entry point for inputs
/// from outside the engine (a `state.json`, a user-built view).
pub fn evaluate_checked(input: &StressInput) -> Result<StressReport, InputError> {
    input.validate()?;
    Ok(evaluate(input))
}

/// Component suffixes of the `history.csv` tensor columns, with their
/// (row, column) in σ.
const COMPONENTS: [(&str, usize, usize); 9] = [
    ("xx", 0, 0),
    ("yy", 1, 1),
    ("zz", 2, 2),
    ("xy", 0, 1),
    ("yz", 1, 2),
    ("zx", 2, 0),
    ("yx", 1, 0),
    ("zy", 2, 1),
    ("xz", 0, 2),
];

/// The formula columns of `history.csv`, for each key of [`FORMULA_KEYS`]:
/// `KEY_xx,KEY_yy,KEY_zz,KEY_xy,KEY_yz,KEY_zx,KEY_yx,KEY_zy,KEY_xz,KEY_rai,KEY_aa`
/// (88 columns; `step,time` and the diagnostics columns are the writer's).
pub fn history_columns() -> Vec<String> {
    let mut columns = Vec::with_capacity(FORMULA_KEYS.len() * 11);
    for key in FORMULA_KEYS {
        for (suffix, _, _) in COMPONENTS {
            columns.push(format!("{key}_{suffix}"));
        }
        columns.push(format!("{key}_rai"));
        columns.push(format!("{key}_aa"));
    }
    columns
}

/// The values of [`history_columns`], in the same order. An undefined RAI
/// is `f64::NAN` (write it as `NaN` in the CSV).
pub fn history_values(report: &StressReport) -> Vec<f64> {
    let mut values = Vec::with_capacity(FORMULA_KEYS.len() * 11);
    for (_, t) in report.stress.entries() {
        for (_, i, j) in COMPONENTS {
            values.push(t.tensor[i][j]);
        }
        values.push(t.rai.unwrap_or(f64::NAN));
        values.push(t.aa);
    }
    values
}

fn opt(x: Option<f64>) -> String {
    x.map_or_else(|| "undefined".to_owned(), |v| format!("{v:.6e}"))
}

fn vec3(v: &[f64; 3]) -> String {
    format!("{:>13.4e} {:>13.4e} {:>13.4e}", v[0], v[1], v[2])
}

/// A fixed-width table for a terminal: the eight tensors with RAI, AA, p,
/// q, then the diagnostics.
pub fn format_table(report: &StressReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "time {:.6e} s   step {}   volume {:.6e} m^3",
        report.time, report.step, report.volume
    );
    let _ = writeln!(
        s,
        "{:<19} {:^41}   {:>11} {:>11} {:>11} {:>11}",
        "formula", "sigma_ij (Pa), row i = force", "RAI", "AA (Pa)", "p (Pa)", "q (Pa)"
    );
    for (key, t) in report.stress.entries() {
        for (i, row) in t.tensor.iter().enumerate() {
            let name = if i == 0 { key } else { "" };
            let _ = write!(s, "{name:<19} {}", vec3(row));
            if i == 0 {
                let rai = t
                    .rai
                    .map_or_else(|| "undefined".to_owned(), |r| format!("{r:.3e}"));
                let _ = write!(
                    s,
                    "   {rai:>11} {:>11.3e} {:>11.3e} {:>11.3e}",
                    t.aa, t.p, t.q
                );
            }
            s.push('\n');
        }
    }
    let m = &report.moments;
    let _ = writeln!(s, "\nmoments (N m), components (yz, zx, xy)");
    let _ = writeln!(s, "  volume     {}", vec3(&m.volume));
    let _ = writeln!(s, "  boundary   {}", vec3(&m.boundary));
    let _ = writeln!(s, "  difference {}", vec3(&m.difference));
    for w in &report.walls {
        let _ = writeln!(s, "\nwall {} (area {:.6e} m^2)", w.id, w.area);
        let _ = writeln!(s, "  force on wall (N)               {}", vec3(&w.force));
        match &w.traction {
            Some(t) => {
                let _ = writeln!(s, "  traction = force/area (Pa)      {}", vec3(t));
            }
            None => {
                let _ = writeln!(s, "  traction = force/area (Pa)      undefined (zero area)");
            }
        }
        for (key, v) in w.sigma_n.entries() {
            let _ = writeln!(s, "  {:<31} {}", format!("{key} sigma.n (Pa)"), vec3(v));
        }
    }
    let ke = &report.kinetic_energy;
    let _ = writeln!(s);
    let _ = writeln!(s, "void ratio               {}", opt(report.void_ratio));
    let _ = writeln!(s, "porosity                 {}", opt(report.porosity));
    let _ = writeln!(s, "coordination             {}", opt(report.coordination));
    let _ = writeln!(
        s,
        "coordination (no rattl.) {}   rattlers {}",
        opt(report.coordination_no_rattlers),
        report.rattlers
    );
    match &report.fabric {
        Some(f) => {
            for (i, row) in f.iter().enumerate() {
                let label = if i == 0 { "fabric" } else { "" };
                let _ = writeln!(s, "{label:<24} {}", vec3(row));
            }
        }
        None => {
            let _ = writeln!(s, "fabric                   undefined (no contacts)");
        }
    }
    let _ = writeln!(
        s,
        "kinetic energy (J)       translational {:.6e}  rotational {:.6e}  total {:.6e}",
        ke.translational, ke.rotational, ke.total
    );
    let _ = writeln!(
        s,
        "unbalanced force ratio   {}",
        opt(report.unbalanced_force_ratio)
    );
    s
}
