//! The problem file of `fexdem couple` (TOML, DESIGN.md "Problem file"),
//! deserialised into typed structs (unknown keys are errors) and validated
//! with messages naming the file and the key.
//!
//! ```toml
//! mesh = "../meshes/column.msh"   # relative to the problem file
//! integration = "full"            # or "reduced"
//! [[material]]                    # one per physical volume group
//! group = "soil"
//! model = "elastic"               # young (Pa), poisson, density (kg/m3, default 0)
//! # model = "drucker_prager": young, poisson, friction_angle (deg),
//! #   dilatancy_angle (deg, default = friction_angle), cohesion (Pa),
//! #   hardening (Pa, default 0), density
//! # model = "rve": rve = "rve/gauss_point.toml", density, and the DEM
//! #   control of one Gauss-point increment: min_steps (50),
//! #   max_strain_per_step (2e-6), relax_ratio (1e-2), relax_max_steps
//! #   (2000), fd_perturbation (1e-5)
//! [[boundary]]                    # by physical surface group
//! group = "bottom"
//! displacement = { z = 0.0 }      # components x, y, z; number = v·t, or { table = [[t, v], ...] }
//! [[boundary]]
//! group = "top"
//! pressure = 1e4                  # Pa, pushing on the face; or traction = [tx, ty, tz] (Pa)
//! factor = { table = [[0, 0], [1, 1]] }  # multiplier of traction (default: linear 0 -> 1)
//! [gravity]
//! g = [0.0, 0.0, -9.81]           # m/s2; factor as above
//! [confining]
//! pressure = 1e5                  # all-round pressure on every exterior face
//! [steps]
//! count = 10                      # load steps over t in [0, 1]
//! tolerance = 1e-8                # residual, relative to max(|F_ext|, |F_int|)
//! displacement_tolerance = 1e-8   # |du| relative to the step's displacement increment
//! max_iterations = 15
//! cuts = 8                        # halvings allowed per step
//! linear_solver = "auto"          # "direct" | "cg"
//! checkpoint_every = 0            # write DIR/checkpoint/ every n steps (0: never)
//! tangent = "elastic"             # RVE tangent: "elastic" (contact tangent of the
//!                                 # consolidated RVE, kept), "contact" (of the
//!                                 # trial state), "finite_difference" (per step)
//! [output]
//! vtk_every = 1                   # write mesh_NNNN.vtu every n steps (0: never)
//! rve_snapshots = [0]             # Gauss points whose RVE particles are written
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::boundary::{
    body_load, group_faces, pressure_load, surface_load, Load, LoadCase, Ramp, TrackedGroup,
};
use super::linsolve::LinearSolverKind;
use super::material::{DruckerPrager, LinearElastic, MaterialPoint};
use super::mesh::Mesh;
use super::quadrature::{element_rule, Integration};
use super::solver::StepSettings;
use super::FemError;

/// A whole problem file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Problem {
    /// Mesh path (resolved relative to the problem file by [`Problem::load`]).
    pub mesh: PathBuf,
    #[serde(default)]
    pub integration: Integration,
    pub material: Vec<MaterialSpec>,
    #[serde(default)]
    pub boundary: Vec<BoundarySpec>,
    pub gravity: Option<GravitySpec>,
    pub confining: Option<ConfiningSpec>,
    #[serde(default)]
    pub steps: StepsSpec,
    #[serde(default)]
    pub output: OutputSpec,
    /// The problem file (set by [`Problem::load`]).
    #[serde(skip)]
    pub file: PathBuf,
}

/// The material of one physical volume group.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum MaterialSpec {
    Elastic {
        group: String,
        young: f64,
        poisson: f64,
        #[serde(default)]
        density: f64,
    },
    DruckerPrager {
        group: String,
        young: f64,
        poisson: f64,
        friction_angle: f64,
        dilatancy_angle: Option<f64>,
        cohesion: f64,
        #[serde(default)]
        hardening: f64,
        #[serde(default)]
        density: f64,
    },
    /// A DEM RVE at every Gauss point (built by the coupling module: the
    /// RVE config is built and consolidated once, then cloned to every
    /// Gauss point of the group).
    Rve {
        group: String,
        /// RVE spec, resolved relative to the problem file.
        rve: PathBuf,
        #[serde(default)]
        density: f64,
        /// DEM steps over which one Gauss-point strain increment is applied:
        /// at least `min_steps`, and enough that no DEM step strains any
        /// component by more than `max_strain_per_step` (−).
        #[serde(default = "default_rve_min_steps")]
        min_steps: usize,
        #[serde(default = "default_rve_max_strain_per_step")]
        max_strain_per_step: f64,
        /// After the increment, relax until the unbalanced force ratio is
        /// below `relax_ratio` or `relax_max_steps` DEM steps have run.
        #[serde(default = "default_rve_relax_ratio")]
        relax_ratio: f64,
        #[serde(default = "default_rve_relax_max_steps")]
        relax_max_steps: usize,
        /// Strain perturbation (−) of `tangent = "finite_difference"`.
        #[serde(default = "default_rve_fd_perturbation")]
        fd_perturbation: f64,
    },
}

impl MaterialSpec {
    pub fn group(&self) -> &str {
        match self {
            MaterialSpec::Elastic { group, .. }
            | MaterialSpec::DruckerPrager { group, .. }
            | MaterialSpec::Rve { group, .. } => group,
        }
    }
    pub fn density(&self) -> f64 {
        match self {
            MaterialSpec::Elastic { density, .. }
            | MaterialSpec::DruckerPrager { density, .. }
            | MaterialSpec::Rve { density, .. } => *density,
        }
    }
}

/// Prescribed displacement components.
#[derive(Clone, Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct DisplacementSpec {
    pub x: Option<Ramp>,
    pub y: Option<Ramp>,
    pub z: Option<Ramp>,
}

/// Conditions on one physical surface group.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundarySpec {
    pub group: String,
    pub displacement: Option<DisplacementSpec>,
    /// Pa, positive pushes on the surface.
    pub pressure: Option<Ramp>,
    /// Pa, a fixed vector times `factor`.
    pub traction: Option<[f64; 3]>,
    pub factor: Option<Ramp>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GravitySpec {
    /// m/s².
    pub g: [f64; 3],
    pub factor: Option<Ramp>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfiningSpec {
    /// Pa, positive compresses.
    pub pressure: Ramp,
}

/// Tangent of RVE material points (read by the coupling; the classical
/// materials always return their consistent tangent).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum TangentSpec {
    #[default]
    Elastic,
    Contact,
    FiniteDifference,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StepsSpec {
    pub count: usize,
    pub tolerance: f64,
    pub displacement_tolerance: f64,
    pub max_iterations: usize,
    pub cuts: usize,
    pub linear_solver: LinearSolverKind,
    pub checkpoint_every: usize,
    pub tangent: TangentSpec,
}

impl Default for StepsSpec {
    fn default() -> Self {
        let s = StepSettings::default();
        StepsSpec {
            count: s.count,
            tolerance: s.tolerance,
            displacement_tolerance: s.displacement_tolerance,
            max_iterations: s.max_iterations,
            cuts: s.cuts,
            linear_solver: s.linear_solver,
            checkpoint_every: 0,
            tangent: TangentSpec::Elastic,
        }
    }
}

impl StepsSpec {
    pub fn settings(&self) -> StepSettings {
        StepSettings {
            count: self.count,
            tolerance: self.tolerance,
            displacement_tolerance: self.displacement_tolerance,
            max_iterations: self.max_iterations,
            cuts: self.cuts,
            linear_solver: self.linear_solver,
            stop_after_step: None,
        }
    }
}

fn default_rve_min_steps() -> usize {
    50
}
fn default_rve_max_strain_per_step() -> f64 {
    2e-6
}
fn default_rve_relax_ratio() -> f64 {
    1e-2
}
fn default_rve_relax_max_steps() -> usize {
    2000
}
fn default_rve_fd_perturbation() -> f64 {
    1e-5
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    pub vtk_every: usize,
    /// Global Gauss-point indices (element by element, in quadrature
    /// order) whose RVE particles are written as `rve_GGGG_NNNN.vtp` at
    /// every VTK output step.
    pub rve_snapshots: Vec<usize>,
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            vtk_every: 1,
            rve_snapshots: Vec::new(),
        }
    }
}

fn bad(file: &Path, msg: String) -> FemError {
    FemError::BadInput(format!("{}: {msg}", file.display()))
}

impl Problem {
    /// Read, parse and validate a problem file; paths inside are resolved
    /// relative to its directory.
    pub fn load(path: &Path) -> Result<Problem, FemError> {
        let text = crate::io::read_to_string_capped(path, crate::io::MAX_TEXT_INPUT_BYTES)
            .map_err(|e| FemError::BadInput(format!("problem file: {e}")))?;
        Self::from_toml(&text, path)
    }

    /// Parse TOML text; `path` names it in errors and anchors relative paths.
    pub fn from_toml(text: &str, path: &Path) -> Result<Problem, FemError> {
        let mut p: Problem = toml::from_str(text).map_err(|e| bad(path, e.to_string()))?;
        p.file = path.to_path_buf();
        let dir = path.parent().unwrap_or(Path::new("."));
        p.mesh = dir.join(&p.mesh);
        for m in &mut p.material {
            if let MaterialSpec::Rve { rve, .. } = m {
                *rve = dir.join(&*rve);
            }
        }
        p.validate()?;
        Ok(p)
    }

    fn validate(&self) -> Result<(), FemError> {
        let f = &self.file;
        if self.material.is_empty() {
            return Err(bad(f, "expected at least one [[material]]".to_owned()));
        }
        for (i, m) in self.material.iter().enumerate() {
            let key = format!("material[{i}] (group '{}')", m.group());
            if !(m.density() >= 0.0 && m.density().is_finite()) {
                return Err(bad(
                    f,
                    format!("{key}.density: expected >= 0 kg/m3, got {}", m.density()),
                ));
            }
            match m {
                MaterialSpec::Elastic { young, poisson, .. } => {
                    check_elastic(f, &key, *young, *poisson)?
                }
                MaterialSpec::DruckerPrager {
                    young,
                    poisson,
                    friction_angle,
                    dilatancy_angle,
                    cohesion,
                    hardening,
                    ..
                } => {
                    check_elastic(f, &key, *young, *poisson)?;
                    if !(0.0..90.0).contains(friction_angle) {
                        return Err(bad(f, format!("{key}.friction_angle: expected degrees in [0, 90), got {friction_angle}")));
                    }
                    let psi = dilatancy_angle.unwrap_or(*friction_angle);
                    if !(0.0..=*friction_angle).contains(&psi) {
                        return Err(bad(f, format!("{key}.dilatancy_angle: expected degrees in [0, friction_angle], got {psi}")));
                    }
                    if !(*cohesion >= 0.0 && cohesion.is_finite()) {
                        return Err(bad(
                            f,
                            format!("{key}.cohesion: expected >= 0 Pa, got {cohesion}"),
                        ));
                    }
                    if !hardening.is_finite() {
                        return Err(bad(
                            f,
                            format!("{key}.hardening: expected a finite modulus (Pa)"),
                        ));
                    }
                }
                MaterialSpec::Rve {
                    min_steps,
                    max_strain_per_step,
                    relax_ratio,
                    fd_perturbation,
                    ..
                } => {
                    if *min_steps == 0 {
                        return Err(bad(f, format!("{key}.min_steps: expected at least 1")));
                    }
                    let positive = |v: f64| v > 0.0 && v.is_finite();
                    for (name, v) in [
                        ("max_strain_per_step", *max_strain_per_step),
                        ("relax_ratio", *relax_ratio),
                        ("fd_perturbation", *fd_perturbation),
                    ] {
                        if !positive(v) {
                            return Err(bad(
                                f,
                                format!("{key}.{name}: expected a positive number, got {v}"),
                            ));
                        }
                    }
                }
            }
        }
        for (i, b) in self.boundary.iter().enumerate() {
            let key = format!("boundary[{i}] (group '{}')", b.group);
            if let Some(d) = &b.displacement {
                for (c, r) in [("x", &d.x), ("y", &d.y), ("z", &d.z)] {
                    if let Some(r) = r {
                        r.validate(&format!("{key}.displacement.{c}"))
                            .map_err(|m| bad(f, m))?;
                    }
                }
            }
            if let Some(p) = &b.pressure {
                p.validate(&format!("{key}.pressure"))
                    .map_err(|m| bad(f, m))?;
            }
            if let Some(t) = &b.factor {
                t.validate(&format!("{key}.factor"))
                    .map_err(|m| bad(f, m))?;
            }
            if b.traction.is_some_and(|t| t.iter().any(|v| !v.is_finite())) {
                return Err(bad(
                    f,
                    format!("{key}.traction: expected three finite numbers (Pa)"),
                ));
            }
            if b.displacement.is_none() && b.pressure.is_none() && b.traction.is_none() {
                return Err(bad(
                    f,
                    format!("{key}: expected displacement, pressure or traction"),
                ));
            }
        }
        if let Some(c) = &self.confining {
            c.pressure
                .validate("confining.pressure")
                .map_err(|m| bad(f, m))?;
        }
        let s = &self.steps;
        if s.count == 0 {
            return Err(bad(f, "steps.count: expected at least 1".to_owned()));
        }
        let in_unit = |v: f64| v > 0.0 && v < 1.0;
        if !in_unit(s.tolerance) || !in_unit(s.displacement_tolerance) {
            return Err(bad(
                f,
                "steps.tolerance / steps.displacement_tolerance: expected numbers in (0, 1)"
                    .to_owned(),
            ));
        }
        if s.max_iterations == 0 {
            return Err(bad(
                f,
                "steps.max_iterations: expected at least 1".to_owned(),
            ));
        }
        Ok(())
    }

    /// Read the mesh file named by the problem.
    pub fn read_mesh(&self) -> Result<Mesh, FemError> {
        Mesh::read_msh(&self.mesh)
    }

    /// The index into `self.material` of every element, checking that each
    /// volume element has exactly one material.
    pub fn element_materials(&self, mesh: &Mesh) -> Result<Vec<usize>, FemError> {
        let mut owner = vec![usize::MAX; mesh.elements.len()];
        for (i, m) in self.material.iter().enumerate() {
            let elems = mesh
                .volume_group(m.group())
                .map_err(|e| bad(&self.file, format!("material[{i}].group: {e}")))?;
            for e in elems {
                if owner[e] != usize::MAX {
                    return Err(bad(
                        &self.file,
                        format!(
                            "material[{i}].group '{}': element {e} already has material[{}]",
                            m.group(),
                            owner[e]
                        ),
                    ));
                }
                owner[e] = i;
            }
        }
        if let Some(e) = owner.iter().position(|&o| o == usize::MAX) {
            return Err(bad(
                &self.file,
                format!(
                    "volume element {e} of {} belongs to no [[material]] group",
                    mesh.source
                ),
            ));
        }
        Ok(owner)
    }

    /// Resolve boundaries, gravity and confinement on `mesh`.
    pub fn load_case(&self, mesh: &Mesh, element_material: &[usize]) -> Result<LoadCase, FemError> {
        let mut lc = LoadCase::default();
        let with_key = |i: usize, e: FemError| match e {
            FemError::BadInput(m) => bad(&self.file, format!("boundary[{i}].group: {m}")),
            other => other,
        };
        for (i, b) in self.boundary.iter().enumerate() {
            let nodes = mesh
                .surface_group_nodes(&b.group)
                .map_err(|e| with_key(i, e))?;
            if let Some(d) = &b.displacement {
                for (c, r) in [&d.x, &d.y, &d.z].into_iter().enumerate() {
                    if let Some(r) = r {
                        lc.fix(&nodes, c, r.clone());
                    }
                }
            }
            if let Some(p) = &b.pressure {
                let faces = group_faces(mesh, &b.group).map_err(|e| with_key(i, e))?;
                lc.loads.push(Load {
                    name: format!("pressure on {}", b.group),
                    vector: pressure_load(mesh, &faces, 1.0),
                    factor: p.clone(),
                });
            }
            if let Some(t) = b.traction {
                let faces = group_faces(mesh, &b.group).map_err(|e| with_key(i, e))?;
                lc.loads.push(Load {
                    name: format!("traction on {}", b.group),
                    vector: surface_load(mesh, &faces, |_| t),
                    factor: b.factor.clone().unwrap_or(Ramp::Linear(1.0)),
                });
            }
            if !lc.tracked.iter().any(|g| g.name == b.group) {
                lc.tracked.push(TrackedGroup {
                    name: b.group.clone(),
                    nodes,
                });
            }
        }
        if let Some(g) = &self.gravity {
            let density: Vec<f64> = element_material
                .iter()
                .map(|&m| self.material[m].density())
                .collect();
            let rules: Vec<_> = [
                super::element::ElementKind::Hex8,
                super::element::ElementKind::Hex20,
                super::element::ElementKind::Tet4,
                super::element::ElementKind::Tet10,
            ]
            .into_iter()
            .map(|k| (k, element_rule(k, Integration::Full)))
            .collect();
            let rule = |k| {
                rules
                    .iter()
                    .find(|(kk, _)| *kk == k)
                    .map(|(_, r)| r.as_slice())
                    .unwrap_or(&[])
            };
            lc.loads.push(Load {
                name: "gravity".to_owned(),
                vector: body_load(mesh, &density, g.g, rule)?,
                factor: g.factor.clone().unwrap_or(Ramp::Linear(1.0)),
            });
        }
        if let Some(c) = &self.confining {
            let faces = mesh.exterior_faces();
            lc.loads.push(Load {
                name: "confining pressure".to_owned(),
                vector: pressure_load(mesh, &faces, 1.0),
                factor: c.pressure.clone(),
            });
        }
        Ok(lc)
    }
}

fn check_elastic(f: &Path, key: &str, young: f64, poisson: f64) -> Result<(), FemError> {
    if !(young > 0.0 && young.is_finite()) {
        return Err(bad(
            f,
            format!("{key}.young: expected a positive modulus (Pa), got {young}"),
        ));
    }
    if !(poisson > -1.0 && poisson < 0.5) {
        return Err(bad(
            f,
            format!("{key}.poisson: expected a ratio in (-1, 0.5), got {poisson}"),
        ));
    }
    Ok(())
}

/// Build a classical material point (`elastic`, `drucker_prager`); an
/// `rve` material is an error here (the coupling module provides it).
pub fn classical_material(spec: &MaterialSpec) -> Result<Box<dyn MaterialPoint>, FemError> {
    Ok(match spec {
        MaterialSpec::Elastic { young, poisson, .. } => Box::new(LinearElastic::new(*young, *poisson)),
        MaterialSpec::DruckerPrager { young, poisson, friction_angle, dilatancy_angle, cohesion, hardening, .. } => {
            Box::new(DruckerPrager::from_mohr_coulomb(
                *young,
                *poisson,
                *friction_angle,
                dilatancy_angle.unwrap_or(*friction_angle),
                *cohesion,
                *hardening,
            ))
        }
        MaterialSpec::Rve { group, .. } => {
            return Err(FemError::BadInput(format!(
                "material of group '{group}': model = \"rve\" needs the coupling module (fexdem couple), not the plain FEM solver"
            )))
        }
    })
}
