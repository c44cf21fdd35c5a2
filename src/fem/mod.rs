//! The finite-element side of fexdem: a small-strain 3D solid solver whose
//! constitutive law is the [`MaterialPoint`] trait, so that a DEM RVE can be
//! plugged in at every Gauss point (see DESIGN.md, "FEM side and coupling").
//!
//! # Conventions (read these first)
//!
//! * SI units: m, N, Pa, kg/m³. **Tension positive**; a pressure `p > 0`
//!   pushes on a surface (acts along the inward normal).
//! * Voigt order of symmetric tensors: **(xx, yy, zz, xy, yz, zx)** — the
//!   same order as the columns of `history.csv`. Stress vectors hold the
//!   tensor components `σ_ij`; strain vectors hold *engineering* shears
//!   `γ_xy = 2 ε_xy` (so `σ·ε` in Voigt is the work density). A 6×6 tangent
//!   `D` maps an engineering strain increment to a stress increment:
//!   `dσ_I = Σ_J D_IJ dε_J`.
//! * Node ordering inside an element is Gmsh's (the ordering of MSH 4.1
//!   files); [`output`] reorders to VTK where they differ (hex20, tet10).
//! * Degrees of freedom: node `n` has dofs `3n, 3n+1, 3n+2` (u_x, u_y, u_z).
//! * Pseudo-time `t` runs from 0 to 1 over the load steps; every load is a
//!   [`boundary::Ramp`] of `t`.
//!
//! # Layout
//!
//! `mesh` (MSH 4.1 reader) → `element` (shape functions) + `quadrature` →
//! `assembly` (B-matrices, sparse pattern, element loop) → `boundary`
//! (loads and constraints) → `solver` (load stepping, Newton–Raphson, step
//! cutting) ; `material` holds the trait and the classical laws; `problem`
//! reads the TOML problem file; `output` writes CSV and VTK.
//!
//! Entry points:
//! * CLI: [`run_problem`] (classical materials) or
//!   [`driver::run_problem_with`] with a [`driver::MaterialFactory`] that
//!   builds DEM RVEs for `model = "rve"`; map errors with
//!   [`FemError::exit_code`].
//! * Library: [`Problem::load`] → [`driver::build_model`] →
//!   [`solver::Model::run`]; or build a [`solver::Model`] from a [`Mesh`]
//!   (read or [`generate`]d), a [`boundary::LoadCase`] and a material
//!   closure. [`solver::Model::checkpoint`] / `restore` give restarts.

// Index loops over small fixed-size arrays (Voigt components, element
// nodes, space dimensions) read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

pub mod assembly;
pub mod boundary;
pub mod driver;
pub mod element;
pub mod generate;
pub mod linsolve;
pub mod material;
pub mod mesh;
pub mod output;
pub mod problem;
pub mod quadrature;
pub mod solver;

use std::path::{Path, PathBuf};

pub use material::{DruckerPrager, LinearElastic, MaterialError, MaterialPoint, Tangent, Voigt};
pub use mesh::Mesh;
pub use problem::{MaterialSpec, Problem};
pub use solver::{RunOptions, StepRecord, Summary};

/// Errors of the FEM side. [`FemError::exit_code`] maps them to the CLI
/// contract: 2 bad input, 3 simulation failure, 1 other.
#[derive(Debug, thiserror::Error)]
pub enum FemError {
    /// Malformed or inconsistent input (problem file, mesh file). The message
    /// names the file, the key or line, and what was expected.
    #[error("bad input: {0}")]
    BadInput(String),
    /// The Newton iteration did not converge even after the allowed number of
    /// step cuts, or a material point failed irrecoverably.
    #[error("non-convergence: {0}")]
    NonConvergence(String),
    /// File-system errors while writing results.
    #[error("i/o error on {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// Anything else (e.g. a singular global stiffness: missing supports).
    #[error("{0}")]
    Other(String),
}

impl FemError {
    /// Process exit code of the DESIGN.md contract (2 bad input, 3 failure).
    pub fn exit_code(&self) -> i32 {
        match self {
            FemError::BadInput(_) => 2,
            FemError::NonConvergence(_) => 3,
            FemError::Io { .. } | FemError::Other(_) => 1,
        }
    }

    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        FemError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Run a problem file with the classical materials (`elastic`,
/// `drucker_prager`) and write `convergence.csv`, `load_displacement.csv`,
/// `mesh.pvd` and `mesh_NNNN.vtu` into `out_dir`.
///
/// A material with `model = "rve"` needs the coupling module: use
/// [`driver::run_problem_with`] and pass a factory that builds DEM RVEs.
pub fn run_problem(
    problem_file: &Path,
    out_dir: &Path,
    options: &RunOptions,
) -> Result<Summary, FemError> {
    driver::run_problem_with(problem_file, out_dir, options, &driver::classical_factory)
}
