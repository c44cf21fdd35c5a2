//! Gauss-point materials of a problem: one consolidated RVE per `rve`
//! material, built ONCE (the RVE config's stages run here, e.g. the
//! isotropic consolidation to 100 kPa) and cloned to every Gauss point of
//! its group; classical materials as in the plain FEM solver.

use std::path::Path;
use std::sync::{Arc, Mutex};

use crate::fem::material::{MaterialPoint, Tangent};
use crate::fem::problem::{classical_material, MaterialSpec, Problem, TangentSpec};
use crate::fem::FemError;
use crate::rve::Rve;

use super::rve_point::{DemRvePoint, RveClock, RvePointSettings, SnapshotSlot};

/// The consolidated RVE of one `rve` material.
pub struct BaseRve {
    pub rve: Rve,
    /// Contact-projection tangent of the consolidated RVE (Pa): the
    /// `elastic` tangent of its Gauss points.
    pub elastic_tangent: Tangent,
    pub settings: Arc<RvePointSettings>,
}

/// The material factory of a coupled problem.
pub struct MaterialLibrary {
    /// One entry per `[[material]]` (None for classical ones).
    bases: Vec<Option<BaseRve>>,
    pub clock: RveClock,
    /// Gauss points whose committed RVE is published for snapshots.
    pub snapshots: Vec<(usize, SnapshotSlot)>,
}

fn rve_error(file: &Path, e: crate::error::FexdemError) -> FemError {
    let message = format!("RVE {}: {e}", file.display());
    match e.exit_code() {
        2 => FemError::BadInput(message),
        3 => FemError::NonConvergence(message),
        _ => FemError::Other(message),
    }
}

impl MaterialLibrary {
    /// Build (and consolidate) the RVE of every `rve` material of
    /// `problem`; `snapshots` lists the global Gauss points to publish.
    pub fn build(problem: &Problem, snapshots: &[usize]) -> Result<MaterialLibrary, FemError> {
        let mut bases = Vec::with_capacity(problem.material.len());
        for spec in &problem.material {
            bases.push(match spec {
                MaterialSpec::Rve {
                    rve,
                    min_steps,
                    max_strain_per_step,
                    relax_ratio,
                    relax_max_steps,
                    fd_perturbation,
                    ..
                } => {
                    let (mut built, _stages) =
                        Rve::from_config_file(rve).map_err(|e| rve_error(rve, e))?;
                    built.disable_energy_audit();
                    Some(BaseRve {
                        elastic_tangent: built.contact_tangent(true),
                        rve: built,
                        settings: Arc::new(RvePointSettings {
                            tangent: problem.steps.tangent,
                            min_steps: *min_steps as u64,
                            max_strain_per_step: *max_strain_per_step,
                            relax_ratio: *relax_ratio,
                            relax_max_steps: *relax_max_steps as u64,
                            fd_perturbation: *fd_perturbation,
                        }),
                    })
                }
                _ => None,
            });
        }
        Ok(MaterialLibrary {
            bases,
            clock: RveClock::default(),
            snapshots: snapshots
                .iter()
                .map(|&g| (g, Arc::new(Mutex::new(None))))
                .collect(),
        })
    }

    /// The consolidated RVE of material `m` (index into `problem.material`).
    pub fn base(&self, m: usize) -> Option<&BaseRve> {
        self.bases.get(m).and_then(Option::as_ref)
    }

    /// The tangent kind (of the first RVE material; classical: consistent).
    pub fn tangent(&self) -> Option<TangentSpec> {
        self.bases
            .iter()
            .flatten()
            .map(|b| b.settings.tangent)
            .next()
    }

    /// The material point of global Gauss point `gp`, of material `m`.
    pub fn material_point(
        &self,
        spec: &MaterialSpec,
        m: usize,
        gp: usize,
    ) -> Result<Box<dyn MaterialPoint>, FemError> {
        match self.base(m) {
            Some(base) => {
                let slot = self
                    .snapshots
                    .iter()
                    .find(|(g, _)| *g == gp)
                    .map(|(_, s)| s.clone());
                Ok(Box::new(DemRvePoint::new(
                    base.rve.clone(),
                    base.elastic_tangent,
                    base.settings.clone(),
                    self.clock.clone(),
                    slot,
                )))
            }
            None => classical_material(spec),
        }
    }
}
