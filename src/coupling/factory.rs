//! Gauss-point materials of a problem: one consolidated RVE per `rve`
//! material, built ONCE (the RVE config's stages run here, e.g. the
//! isotropic consolidation to 100 kPa) and cloned to every Gauss point of
//! its group; classical materials as in the plain FEM solver.
//!
//! The `elastic` (initial-stiffness) tangent of an RVE material is the
//! *relaxed* small-strain stiffness of the consolidated RVE: the
//! finite-difference tangent `D_IJ = (σ_I(h e_J) − σ_I(0)) / h` (Pa, Voigt,
//! engineering shears; [`crate::rve::tangent`]) with the material's
//! `fd_perturbation` h and its Gauss-point increment control, symmetrised
//! `(D + Dᵀ)/2` so that the global stiffness stays symmetric. The
//! contact-projection tangent is the affine upper bound of that stiffness;
//! for the 200-sphere RVE of the default both give a bulk modulus of
//! ≈ 100 MPa, but the contact tangent is ≈ 10× too stiff in shear
//! (D_xyxy 125 MPa against 12 MPa; D_xxxx 310 against 126 MPa), so the
//! shear and bending modes of the mesh converged by a factor of only
//! ≈ 0.9 per Newton iteration and stalled above 1 % (docs/verification.md,
//! FE² section). One tangent shared by
//! every Gauss point of the material keeps the assembled stiffness as
//! homogeneous as the material.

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
    /// Symmetrised finite-difference tangent of the consolidated RVE (Pa):
    /// the `elastic` tangent of its Gauss points (module doc).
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

/// The symmetrised finite-difference tangent of `rve` (module doc).
pub fn relaxed_tangent(
    rve: &Rve,
    settings: &RvePointSettings,
) -> Result<Tangent, crate::error::FexdemError> {
    let h = settings.fd_perturbation;
    let d = rve.finite_difference_tangent(&settings.control(h.abs()), h)?;
    let mut sym = d;
    for (i, row) in sym.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = 0.5 * (d[i][j] + d[j][i]);
        }
    }
    Ok(sym)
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
                    let settings = RvePointSettings {
                        tangent: problem.steps.tangent,
                        min_steps: *min_steps as u64,
                        max_strain_per_step: *max_strain_per_step,
                        relax_ratio: *relax_ratio,
                        relax_max_steps: *relax_max_steps as u64,
                        fd_perturbation: *fd_perturbation,
                    };
                    Some(BaseRve {
                        elastic_tangent: relaxed_tangent(&built, &settings)
                            .map_err(|e| rve_error(rve, e))?,
                        rve: built,
                        settings: Arc::new(settings),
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
