//! The TOML schema of an RVE config (`fexdem rve CONFIG.toml`), exactly the
//! keys of DESIGN.md. Unknown keys are errors. No physics here: see
//! `config::build` for the validation into typed engine specs.

use serde::Deserialize;

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RveConfig {
    #[serde(default)]
    pub run: RunSection,
    #[serde(default)]
    pub material: Vec<MaterialSection>,
    pub particles: Option<ParticlesSection>,
    #[serde(default)]
    pub particle: Vec<ParticleSection>,
    #[serde(default)]
    pub interaction: Vec<InteractionSection>,
    #[serde(default)]
    pub wall: Vec<WallSection>,
    #[serde(default)]
    pub load: Vec<LoadSection>,
    pub gravity: Option<GravitySection>,
    pub damping: Option<DampingSection>,
    #[serde(default)]
    pub scenario: ScenarioSection,
    #[serde(default)]
    pub stress: StressSection,
    #[serde(default)]
    pub output: OutputSection,
    /// The deformable cell of a strain-driven RVE.
    pub cell: Option<CellSection>,
    /// The stages of `[scenario] kind = "strain_path"`.
    #[serde(default)]
    pub stage: Vec<StageSection>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// Time step (s).
    pub dt: Option<f64>,
    pub steps: Option<u64>,
    /// Simulated duration (s), instead of `steps`.
    pub duration: Option<f64>,
    pub output_every: Option<u64>,
    pub seed: Option<u64>,
    pub force_dt: Option<bool>,
    /// Verlet skin (m).
    pub skin: Option<f64>,
    /// Re-sort the particles along the Morton curve before every K-th
    /// neighbour-list build, the first included (0, the default: never).
    pub sort_every: Option<u64>,
    /// Domain box [x0,y0,z0,x1,y1,z1] (m) outside which a particle is lost.
    pub domain: Option<[f64; 6]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSection {
    pub name: String,
    pub young: f64,
    pub poisson: f64,
    pub density: f64,
    #[serde(default)]
    pub friction: f64,
    pub damping_ratio: Option<f64>,
    pub restitution: Option<f64>,
    pub wall_friction: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesSection {
    pub generate: Option<GenerateSection>,
    pub file: Option<String>,
    /// Material of the particles read from `file`.
    pub material: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenerateSection {
    pub n: usize,
    pub radius_min: f64,
    pub radius_max: f64,
    pub shape: Option<String>,
    pub aspect: Option<[f64; 3]>,
    #[serde(rename = "box")]
    pub region: [f64; 6],
    pub material: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleSection {
    pub position: [f64; 3],
    pub radius: Option<f64>,
    pub semi_axes: Option<[f64; 3]>,
    /// Unit quaternion [w, x, y, z].
    pub orientation: Option<[f64; 4]>,
    pub velocity: Option<[f64; 3]>,
    pub angular_velocity: Option<[f64; 3]>,
    pub material: String,
    #[serde(default)]
    pub fixed: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InteractionSection {
    pub between: [String; 2],
    pub friction: Option<f64>,
    pub restitution: Option<f64>,
    pub damping_ratio: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSection {
    pub point: [f64; 3],
    pub normal: [f64; 3],
    pub material: String,
    #[serde(default)]
    pub motion: Option<MotionSection>,
    /// Particle–wall friction for this wall (overrides `wall_friction`).
    pub friction: Option<f64>,
    /// Face area (m²), required for walls not normal to a coordinate axis.
    pub area: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum MotionSection {
    Named(String),
    Table(MotionTable),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionTable {
    pub velocity: Option<[f64; 3]>,
    pub servo_stress: Option<f64>,
    pub gain: Option<f64>,
    pub max_velocity: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadSection {
    pub ids: Vec<usize>,
    pub force: [f64; 3],
    pub point: Option<[f64; 3]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GravitySection {
    pub g: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DampingSection {
    pub alpha: f64,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSection {
    pub kind: Option<String>,
    // deposition
    pub settle_ratio: Option<f64>,
    pub max_steps: Option<u64>,
    pub check_every: Option<u64>,
    // isotropic
    pub pressure_start: Option<f64>,
    pub pressure_end: Option<f64>,
    pub ramp_steps: Option<u64>,
    pub hold_steps: Option<u64>,
    pub gain: Option<f64>,
    pub max_velocity: Option<f64>,
    // oedometer / impact
    pub wall: Option<usize>,
    pub velocity: Option<f64>,
    pub strain_rate: Option<f64>,
    pub axial_strain: Option<f64>,
    pub rest_steps: Option<u64>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct StressSection {
    pub volume: Option<f64>,
    pub origin: Option<[f64; 3]>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    pub vtk: Option<bool>,
    pub contact_history: Option<bool>,
    pub every: Option<u64>,
}

/// `[cell]`: the boundary of a strain-driven RVE.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellSection {
    /// "walls" (six affine walls on the box faces) or "periodic".
    pub boundary: String,
    /// Reference box [x0, y0, z0, x1, y1, z1] (m).
    #[serde(rename = "box")]
    pub region: [f64; 6],
    /// Material of the walls (walls only).
    pub material: Option<String>,
    /// Particle–wall friction of the cell walls (default: the particle
    /// material's `wall_friction`).
    pub friction: Option<f64>,
}

/// One `[[stage]]` of a strain path.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageSection {
    pub name: Option<String>,
    /// Increment [[3x3]] applied over `steps` (default zero).
    pub strain: Option<[[f64; 3]; 3]>,
    pub steps: Option<u64>,
    /// Servo-controlled stress components (Pa, tension positive).
    pub stress: Option<StageStress>,
    pub gain: Option<f64>,
    /// Largest servo strain rate (1/s).
    pub max_strain_rate: Option<f64>,
    /// Most relaxation steps after the ramp.
    pub relax_steps: Option<u64>,
    /// Relaxation ends below this unbalanced force ratio.
    pub relax_ratio: Option<f64>,
    /// Relaxation also waits for the servo residual to drop below this.
    pub stress_tolerance: Option<f64>,
    pub check_every: Option<u64>,
    /// Particle–particle friction μ of all pair laws from this stage on.
    pub friction: Option<f64>,
}

/// `stress = { xx = .., yy = .., ... }` of a stage.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageStress {
    pub xx: Option<f64>,
    pub yy: Option<f64>,
    pub zz: Option<f64>,
    pub xy: Option<f64>,
    pub yz: Option<f64>,
    pub zx: Option<f64>,
}
