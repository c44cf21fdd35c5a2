//! Homogenised stress of a DEM RVE: every formula of Yan & Regueiro and
//! their diagnostics. Reads a [`input::StressInput`], never mutates a state.
//!
//! * [`formulas`]: the eight tensors (DESIGN.md's table), eq. (1)–(13);
//! * [`diagnostics`]: RAI, AA, p, q, the moments of eq. (23), wall
//!   tractions, void ratio, coordination, fabric, energies;
//! * [`report`]: [`evaluate`] → [`StressReport`] (`stress.json`), the
//!   `history.csv` formula columns and a terminal table;
//! * [`region`]: a sub-box of a state as an RVE of its own;
//! * [`validate`]: index/finiteness checks for inputs from outside the
//!   engine ([`evaluate_checked`] = validate + evaluate).
//!
//! The module knows nothing of the DEM engine: `chi` and inertia arrive in
//! the global frame (spheres and ellipsoids alike) and periodic branch
//! vectors arrive already through their images.
pub mod diagnostics;
pub mod formulas;
pub mod input;
pub mod per_formula;
pub mod region;
pub mod report;
pub mod validate;

pub use per_formula::{PerFormula, FORMULA_KEYS};
pub use region::{restrict_to_region, RegionError};
pub use report::{
    evaluate, evaluate_checked, format_table, history_columns, history_values, StressReport,
    TensorReport,
};
pub use validate::InputError;
