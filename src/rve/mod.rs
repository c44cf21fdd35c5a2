//! The RVE as a material point: a DEM specimen in a deformable cell driven
//! by macroscopic strain increments (mixed strain/stress control), with its
//! Bagi stress, contact-projection and finite-difference tangents, exact
//! cloning (commit/revert by clone) and binary checkpoints.
//!
//! * [`cell`]: reference box, deformation gradient F, velocity gradient L,
//!   the six affine walls;
//! * [`control`]: [`StrainControl`], the ramp + relax loop with the stress
//!   servo, [`StageReport`];
//! * [`measure`]: the allocation-free Bagi stress of the servo;
//! * [`tangent`]: contact projection and finite differences;
//! * [`strain_path`]: the `[[stage]]`s of `[scenario] kind = "strain_path"`.
//!
//! Conventions: Voigt order xx, yy, zz, xy, yz, zx, engineering shear
//! strains, stress tension positive (Pa), as `fem::material`. The stress is
//! Bagi's eq. (3) with the walls as external contacts and
//! `V = det F · V₀` (the parallelepiped), `x0` = the cell centre.

pub mod cell;
pub mod checkpoint;
pub mod control;
pub mod measure;
pub mod strain_path;
pub mod tangent;

pub use cell::{Boundary, Cell};
pub use control::{StageReport, StrainControl};

use crate::dem::snapshot::StressOverrides;
use crate::dem::system::DemSystem;
use crate::error::{FexdemError, Result};
use crate::stress::input::StressInput;
use crate::stress::StressReport;
use nalgebra::Matrix3;
use std::path::Path;

/// A strain-driven RVE. `clone()` is an exact copy (particles, contacts
/// and their tangential history, walls, cell, step count), so a committed
/// state is kept by cloning and a rejected trial is reverted by restoring
/// the clone.
#[derive(Clone, Debug)]
pub struct Rve {
    system: DemSystem,
    cell: Cell,
}

impl Rve {
    /// An RVE of `system` in `cell` (for walls: the six affine walls must
    /// be `system.walls[first_wall..first_wall + 6]`, see
    /// [`Cell::face_walls`]; periodic: `system.periodic` must be set, on the
    /// cell's reference box). A fresh system (step 0, never evaluated) has
    /// its forces evaluated in place.
    pub fn new(system: DemSystem, cell: Cell) -> Result<Rve> {
        match cell.boundary {
            Boundary::Walls { first_wall } => {
                let affine = system
                    .walls
                    .get(first_wall..first_wall + 6)
                    .is_some_and(|w| {
                        w.iter().all(|w| {
                            matches!(
                                w.motion,
                                crate::dem::boundary::wall::WallMotion::Affine { .. }
                            )
                        })
                    });
                if !affine {
                    return Err(FexdemError::BadInput(format!(
                        "RVE cell: walls {first_wall}..{} must be the six affine face walls (Cell::face_walls)",
                        first_wall + 6
                    )));
                }
            }
            Boundary::Periodic => {
                if system.periodic.is_none() {
                    return Err(FexdemError::BadInput(
                        "RVE cell: boundary = periodic needs the engine's periodic cell (DemSystem::set_periodic_cell)".into(),
                    ));
                }
            }
        }
        let mut rve = Rve { system, cell };
        let (system, cell) = rve.parts_mut();
        cell.update_wall_areas(system);
        // A fresh state: evaluate its contacts so that stress and tangents
        // are defined before the first increment (forces only, no motion).
        if system.step == 0 && !system.drift_pending && system.contacts.result.is_empty() {
            system.evaluate_only()?;
        }
        Ok(rve)
    }

    /// Build an RVE from a config file with `[cell]` and
    /// `[scenario] kind = "strain_path"` and run its `[[stage]]`s (e.g. a
    /// consolidation to 100 kPa). Errors name the file and key.
    pub fn from_config_file(path: &Path) -> Result<(Rve, Vec<StageReport>)> {
        let spec = crate::config::load_rve_config(path)?;
        let crate::dem::scenario::Scenario::StrainPath(path_spec) = spec.scenario else {
            return Err(FexdemError::BadInput(format!(
                "{}: [scenario] kind = \"strain_path\" with a [cell] is required for an RVE material point",
                path.display()
            )));
        };
        let mut rve = Rve::new(spec.system, path_spec.cell.clone())?;
        let mut reports = Vec::with_capacity(path_spec.stages.len());
        for stage in &path_spec.stages {
            stage.set_up(&mut rve.system);
            reports.push(rve.apply_strain_named(&stage.strain, &stage.control, &stage.name)?);
        }
        Ok((rve, reports))
    }

    /// Apply a strain increment (symmetric Δε, or a displacement-gradient
    /// increment ΔH) uniformly over `control.steps` steps, with the
    /// components of `control.stress_targets` servo-controlled instead, then
    /// relax (see [`control`]).
    pub fn apply_strain(
        &mut self,
        strain_increment: &Matrix3<f64>,
        control: &StrainControl,
    ) -> Result<StageReport> {
        self.apply_strain_named(strain_increment, control, "increment")
    }

    /// [`apply_strain`](Self::apply_strain) with a name for the report.
    pub fn apply_strain_named(
        &mut self,
        strain_increment: &Matrix3<f64>,
        control: &StrainControl,
        name: &str,
    ) -> Result<StageReport> {
        let (system, cell) = self.parts_mut();
        let observe = &mut |_: &DemSystem| Ok(());
        control::apply_increment(
            system,
            cell,
            strain_increment,
            control,
            name,
            observe,
            &|_| false,
        )
    }

    /// Bagi stress (Pa) of the current state, eq. (3).
    pub fn stress(&self) -> Matrix3<f64> {
        measure::measure(&self.system, self.cell.volume()).stress
    }

    /// The symmetric part of [`stress`](Self::stress) in Voigt order.
    pub fn stress_voigt(&self) -> [f64; 6] {
        measure::to_voigt(&self.stress())
    }

    /// The stress module's view of the current state (V and x0 of the cell).
    pub fn stress_input(&self) -> StressInput {
        self.system.stress_input(&self.stress_overrides())
    }

    /// V = det F V₀ and x0 = the cell centre, for `DemSystem::stress_input`.
    pub fn stress_overrides(&self) -> StressOverrides {
        StressOverrides {
            volume: Some(self.cell.volume()),
            origin: Some(self.cell.centre()),
        }
    }

    /// The full stress report (every formula, RAI, void ratio,
    /// coordination, unbalanced force ratio, ...).
    pub fn report(&self) -> StressReport {
        crate::stress::evaluate(&self.stress_input())
    }

    /// Contact-stiffness projection tangent (Pa), symmetric or not (see
    /// [`tangent`]).
    pub fn contact_tangent(&self, symmetric: bool) -> [[f64; 6]; 6] {
        let c = tangent::contact_stiffness(&self.system, self.cell.volume());
        tangent::to_voigt_tangent(&c, symmetric)
    }

    /// Finite-difference tangent from seven relaxed paths run in parallel
    /// (see [`tangent`]); `self` is not changed.
    pub fn finite_difference_tangent(
        &self,
        control: &StrainControl,
        perturbation: f64,
    ) -> Result<[[f64; 6]; 6]> {
        tangent::finite_difference(self, control, perturbation)
    }

    /// Versioned, checksummed binary checkpoint (see [`checkpoint`]).
    pub fn to_checkpoint(&self) -> Vec<u8> {
        checkpoint::encode(self)
    }

    /// Restore from [`to_checkpoint`](Self::to_checkpoint) bytes; refuses
    /// truncated, tampered or foreign data with a clear message.
    pub fn from_checkpoint(bytes: &[u8]) -> Result<Rve> {
        checkpoint::decode(bytes)
    }

    pub fn particle_count(&self) -> usize {
        self.system.particles.len()
    }

    /// Cell volume V = det F V₀ (m³).
    pub fn volume(&self) -> f64 {
        self.cell.volume()
    }

    pub fn system(&self) -> &DemSystem {
        &self.system
    }

    /// Switch the DEM energy audit off (`dem::energy`): an RVE at a Gauss
    /// point, whose energy balance nobody reads, steps about a third faster.
    pub fn disable_energy_audit(&mut self) {
        self.system.energy.disabled = true;
    }

    pub fn cell(&self) -> &Cell {
        &self.cell
    }

    /// Engine and cell together, for the control loop.
    pub(crate) fn parts_mut(&mut self) -> (&mut DemSystem, &mut Cell) {
        (&mut self.system, &mut self.cell)
    }

    /// Unbalanced force ratio of the current state (`None` without contacts).
    pub fn unbalanced_force_ratio(&self) -> Option<f64> {
        self.system.unbalanced_force_ratio()
    }
}
