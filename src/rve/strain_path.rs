//! `[scenario] kind = "strain_path"`: a cell (`[cell]`) driven through a
//! list of `[[stage]]`s, each a strain increment applied over `steps` steps
//! with optional servo-controlled stress components, then relaxed (see
//! [`super::control`]). E.g. an isotropic consolidation
//! (`stress = { xx = -1e5, yy = -1e5, zz = -1e5 }`) followed by a drained
//! triaxial compression (`strain = [[0,0,0],[0,0,0],[0,0,-0.05]]`,
//! `stress = { xx = -1e5, yy = -1e5 }`).
//!
//! `friction = μ` on a stage sets the particle–particle Coulomb friction
//! coefficient of every material and pair law (`|F_t| ≤ μ F_n`) from that
//! stage on (walls keep theirs): e.g. a dense specimen is consolidated at
//! μ = 0 … 0.1 and then sheared at μ = 0.5. Existing contacts keep their
//! tangential spring, which is clipped to the new Coulomb limit at their
//! next evaluation.

use super::cell::Cell;
use super::control::{apply_increment, StageReport, StrainControl};
use crate::dem::system::DemSystem;
use crate::error::Result;
use nalgebra::Matrix3;

/// One `[[stage]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Stage {
    pub name: String,
    /// Increment ΔH applied over `control.steps` (symmetric: a strain).
    pub strain: Matrix3<f64>,
    /// Particle–particle friction μ set at the start of this stage
    /// (`None`: unchanged).
    pub friction: Option<f64>,
    pub control: StrainControl,
}

impl Stage {
    /// Apply this stage's friction change (if any) to `system`.
    pub fn set_up(&self, system: &mut DemSystem) {
        if let Some(mu) = self.friction {
            set_particle_friction(system, mu);
        }
    }
}

/// Set the particle–particle friction coefficient μ of all materials and
/// all pair laws of `system` (walls unchanged).
pub fn set_particle_friction(system: &mut DemSystem, friction: f64) {
    for material in &mut system.materials {
        material.friction = friction;
    }
    for law in &mut system.pair_laws {
        law.friction = friction;
    }
}

/// The typed `strain_path` scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct StrainPath {
    pub cell: Cell,
    pub stages: Vec<Stage>,
}

impl StrainPath {
    /// Most steps the path can take (progress bar).
    pub fn step_estimate(&self) -> u64 {
        self.stages
            .iter()
            .map(|s| s.control.steps + s.control.relax_max_steps)
            .sum()
    }

    /// Run all stages on `system`. `observe` is called at the first step,
    /// every `output_every` steps and at the last step, at the force instant.
    pub fn run(
        &self,
        system: &mut DemSystem,
        output_every: u64,
        observe: &mut dyn FnMut(&DemSystem) -> Result<()>,
    ) -> Result<Vec<StageReport>> {
        let mut cell = self.cell.clone();
        cell.update_wall_areas(system);
        let mut reports = Vec::with_capacity(self.stages.len());
        let mut last_observed = None;
        let mut every = |system: &DemSystem| -> Result<()> {
            if system.step.is_multiple_of(output_every.max(1)) && last_observed != Some(system.step)
            {
                observe(system)?;
                last_observed = Some(system.step);
            }
            Ok(())
        };
        for stage in &self.stages {
            stage.set_up(system);
            reports.push(apply_increment(
                system,
                &mut cell,
                &stage.strain,
                &stage.control,
                &stage.name,
                &mut every,
                &|step| step.is_multiple_of(output_every.max(1)),
            )?);
        }
        if last_observed != Some(system.step) {
            observe(system)?;
        }
        Ok(reports)
    }
}

/// One line per stage for the terminal.
pub fn summary(report: &StageReport) -> String {
    let s = &report.stress;
    format!(
        "stage {}: {} + {} relax steps ({}), unbalanced ratio {}, servo residual {}, σ = [{:.4e}, {:.4e}, {:.4e}, {:.4e}, {:.4e}, {:.4e}] Pa, V = {:.5e} m³",
        report.name,
        report.steps,
        report.relax_steps,
        if report.relaxed { "relaxed" } else { "step cap reached" },
        report
            .unbalanced_force_ratio
            .map_or("-".into(), |r| format!("{r:.2e}")),
        report.servo_residual.map_or("-".into(), |r| format!("{r:.2e}")),
        s[0], s[1], s[2], s[3], s[4], s[5],
        report.volume
    )
}
