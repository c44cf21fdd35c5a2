//! RVE scenarios: what drives the specimen and when the run stops.
//!
//! * `free` — explicit particles or a packing, run for `[run] steps`.
//! * `deposition` — settle under gravity until the unbalanced force ratio
//!   is below `settle_ratio` (default 1e-4) or `max_steps`.
//! * `isotropic` — every wall servo-controlled to a pressure ramping from
//!   `pressure_start` to `pressure_end` over `ramp_steps`, then held for
//!   `hold_steps` (e.g. 1 kPa → 100 kPa).
//! * `oedometer` — one wall (default: the top wall, normal −z) moves into
//!   the specimen at `velocity` (m/s) or `strain_rate` (1/s, of the initial
//!   height) until `axial_strain`, then rests `rest_steps`; the other walls
//!   stay fixed (make them frictionless with `friction = 0`).
//! * `impact` — the oedometer at a high strain rate (default 250 /s to
//!   25 % axial strain, the paper's HSR impact).
//! * `strain_path` — a `[cell]` (affine walls) driven through `[[stage]]`s
//!   of strain increments with servo-controlled stress components, see
//!   `crate::rve::strain_path`.

use super::boundary::wall::{Wall, WallMotion, DEFAULT_SERVO_GAIN};
use super::system::{axis_of, DemSystem};
use crate::config::schema::ScenarioSection;
use crate::error::{FexdemError, Result};
use nalgebra::Vector3;

#[derive(Clone, Debug, PartialEq)]
pub enum Scenario {
    Free {
        steps: u64,
    },
    Deposition {
        settle_ratio: f64,
        max_steps: u64,
        check_every: u64,
    },
    Isotropic {
        pressure_start: f64,
        pressure_end: f64,
        ramp_steps: u64,
        hold_steps: u64,
    },
    /// Oedometer and impact: a wall driven into the specimen.
    Compression {
        wall: usize,
        /// Speed into the specimen (m/s), or the strain rate (1/s).
        drive: Drive,
        axial_strain: f64,
        rest_steps: u64,
        max_steps: u64,
    },
    /// A strain-driven RVE cell and its stages (built by `config::build`).
    StrainPath(crate::rve::strain_path::StrainPath),
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drive {
    Velocity(f64),
    StrainRate(f64),
}

/// Why a scenario ended.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioOutcome {
    pub steps: u64,
    pub reason: String,
}

fn bad(file: &str, message: String) -> FexdemError {
    FexdemError::BadInput(format!("{file}: [scenario] {message}"))
}

impl Scenario {
    /// The typed scenario of a `[scenario]` section.
    pub fn from_section(
        file: &str,
        s: &ScenarioSection,
        run_steps: Option<u64>,
        walls: &[Wall],
    ) -> Result<Scenario> {
        let kind = s.kind.as_deref().unwrap_or("free");
        let positive = |key: &str, v: Option<f64>, default: f64| -> Result<f64> {
            let v = v.unwrap_or(default);
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(bad(file, format!("`{key}` must be positive, got {v}")))
            }
        };
        match kind {
            "free" => Ok(Scenario::Free {
                steps: run_steps.ok_or_else(|| bad(file, "kind = \"free\" needs [run] steps or duration".into()))?,
            }),
            "deposition" => Ok(Scenario::Deposition {
                settle_ratio: positive("settle_ratio", s.settle_ratio, 1e-4)?,
                max_steps: s.max_steps.or(run_steps).unwrap_or(2_000_000),
                check_every: s.check_every.unwrap_or(1000).max(1),
            }),
            "isotropic" => {
                if walls.is_empty() {
                    return Err(bad(file, "kind = \"isotropic\" needs [[wall]]s (six walls of a box)".into()));
                }
                Ok(Scenario::Isotropic {
                    pressure_start: positive("pressure_start", s.pressure_start, 1e3)?,
                    pressure_end: positive("pressure_end", s.pressure_end, 1e5)?,
                    ramp_steps: s.ramp_steps.or(run_steps).unwrap_or(100_000),
                    hold_steps: s.hold_steps.unwrap_or(0),
                })
            }
            "oedometer" | "impact" => {
                let wall = match s.wall {
                    Some(w) if w < walls.len() => w,
                    Some(w) => return Err(bad(file, format!("`wall` = {w}: there are only {} walls", walls.len()))),
                    None => walls
                        .iter()
                        .position(|w| axis_of(&w.normal) == Some((2, -1.0)))
                        .ok_or_else(|| bad(file, format!("kind = \"{kind}\" needs a top wall (normal [0, 0, -1]) or `wall` = index")))?,
                };
                let drive = match (s.velocity, s.strain_rate) {
                    (Some(_), Some(_)) => return Err(bad(file, "give `velocity` or `strain_rate`, not both".into())),
                    (Some(v), None) => Drive::Velocity(positive("velocity", Some(v), 0.0)?),
                    (None, rate) => Drive::StrainRate(positive(
                        "strain_rate",
                        rate,
                        if kind == "impact" { 250.0 } else { 1.0 },
                    )?),
                };
                let axial_strain = positive("axial_strain", s.axial_strain, 0.25)?;
                if axial_strain >= 1.0 {
                    return Err(bad(file, format!("`axial_strain` must be < 1, got {axial_strain}")));
                }
                Ok(Scenario::Compression {
                    wall,
                    drive,
                    axial_strain,
                    rest_steps: s.rest_steps.unwrap_or(0),
                    max_steps: s.max_steps.or(run_steps).unwrap_or(u64::MAX),
                })
            }
            "strain_path" => Err(bad(file, "kind = \"strain_path\" needs a [cell] section (boundary, box) and [[stage]] entries".into())),
            other => Err(bad(file, format!(
                "unknown kind \"{other}\" (expected \"free\", \"deposition\", \"isotropic\", \"oedometer\", \"impact\", \"strain_path\")"
            ))),
        }
    }

    /// A short name for reports.
    pub fn name(&self) -> &'static str {
        match self {
            Scenario::Free { .. } => "free",
            Scenario::Deposition { .. } => "deposition",
            Scenario::Isotropic { .. } => "isotropic",
            Scenario::Compression { .. } => "compression",
            Scenario::StrainPath(_) => "strain_path",
        }
    }

    /// An upper bound of the number of steps of a run on `system`, for the
    /// progress bar and the output-size estimate. A compression without
    /// `max_steps` is bounded by its drive: the wall stops once it has
    /// travelled `axial_strain · h₀`, after `⌊ε h₀ / (v Δt)⌋ + 1` steps at
    /// most, then rests `rest_steps`.
    pub fn step_estimate(&self, system: &DemSystem) -> u64 {
        match self {
            Scenario::Free { steps } => *steps,
            Scenario::Deposition { max_steps, .. } => *max_steps,
            Scenario::Isotropic {
                ramp_steps,
                hold_steps,
                ..
            } => ramp_steps + hold_steps,
            Scenario::Compression {
                wall,
                drive,
                axial_strain,
                rest_steps,
                max_steps,
            } => {
                let (speed, height0) = compression_drive(system, *wall, drive);
                let travel = axial_strain * height0 / (speed * system.dt);
                // A non-finite or huge quotient saturates in the cast.
                let driven = (travel.floor() as u64).saturating_add(1).min(*max_steps);
                driven.saturating_add(*rest_steps)
            }
            Scenario::StrainPath(path) => path.step_estimate(),
        }
    }

    /// Run the scenario. `observe(system)` is called at step 0 and every
    /// `output_every` steps (and at the last step), at the force instant.
    pub fn run(
        &self,
        system: &mut DemSystem,
        output_every: u64,
        observe: &mut dyn FnMut(&DemSystem) -> Result<()>,
    ) -> Result<ScenarioOutcome> {
        let mut last_observed = None;
        // `read`: the caller reads the contacts after this step (the last
        // step of a loop, a settling check); an observed step is read too.
        // The other steps need not write the pair results.
        let mut step_and_observe = |system: &mut DemSystem,
                                    observe: &mut dyn FnMut(&DemSystem) -> Result<()>,
                                    read: bool|
         -> Result<()> {
            let next = system.next_step();
            if read || next.is_multiple_of(output_every) {
                system.step()?;
            } else {
                system.step_without_pair_results()?;
            }
            if system.step.is_multiple_of(output_every) {
                observe(system)?;
                last_observed = Some(system.step);
            }
            Ok(())
        };
        let outcome = match self {
            Scenario::StrainPath(path) => {
                let reports = path.run(system, output_every, observe)?;
                let lines: Vec<String> = reports
                    .iter()
                    .map(crate::rve::strain_path::summary)
                    .collect();
                return Ok(ScenarioOutcome {
                    steps: system.step,
                    reason: lines.join("\n"),
                });
            }
            Scenario::Free { steps } => {
                if *steps == 0 {
                    system.evaluate_only()?;
                    observe(system)?;
                    return Ok(ScenarioOutcome {
                        steps: 0,
                        reason: "evaluated the given configuration (steps = 0)".into(),
                    });
                }
                let mut n = 0;
                while n < *steps {
                    let unread = unread_steps(system, &[output_every], *steps - n - 1);
                    system.steps_without_pair_results(unread)?;
                    n += unread;
                    step_and_observe(system, observe, n + 1 == *steps)?;
                    n += 1;
                }
                ScenarioOutcome {
                    steps: *steps,
                    reason: "completed [run] steps".into(),
                }
            }
            Scenario::Deposition {
                settle_ratio,
                max_steps,
                check_every,
            } => {
                let mut reason = format!("reached max_steps = {max_steps} before settling");
                let mut n = 0;
                while n < *max_steps {
                    let periods = [output_every, *check_every];
                    let unread = unread_steps(system, &periods, *max_steps - n - 1);
                    system.steps_without_pair_results(unread)?;
                    n += unread;
                    let next = system.next_step();
                    let read = n + 1 == *max_steps || next.is_multiple_of(*check_every);
                    step_and_observe(system, observe, read)?;
                    n += 1;
                    if system.step.is_multiple_of(*check_every) {
                        if let Some(ratio) = system.unbalanced_force_ratio() {
                            if ratio < *settle_ratio {
                                reason = format!("settled: unbalanced force ratio {ratio:.3e} < {settle_ratio:.1e}");
                                break;
                            }
                        }
                    }
                }
                ScenarioOutcome {
                    steps: system.step,
                    reason,
                }
            }
            Scenario::Isotropic {
                pressure_start,
                pressure_end,
                ramp_steps,
                hold_steps,
            } => {
                for w in &mut system.walls {
                    let (gain, max_velocity) = match w.motion {
                        WallMotion::Servo {
                            gain, max_velocity, ..
                        } => (gain, max_velocity),
                        _ => (DEFAULT_SERVO_GAIN, 0.05),
                    };
                    w.motion = WallMotion::Servo {
                        stress: *pressure_start,
                        gain,
                        max_velocity,
                    };
                }
                let total = ramp_steps + hold_steps;
                for n in 0..total {
                    let s = (n as f64 / (*ramp_steps).max(1) as f64).min(1.0);
                    let target = pressure_start + s * (pressure_end - pressure_start);
                    for w in &mut system.walls {
                        if let WallMotion::Servo { stress, .. } = &mut w.motion {
                            *stress = target;
                        }
                    }
                    step_and_observe(system, observe, n + 1 == total)?;
                }
                ScenarioOutcome {
                    steps: total,
                    reason: format!(
                        "pressure path {pressure_start:.3e} → {pressure_end:.3e} Pa done"
                    ),
                }
            }
            Scenario::Compression {
                wall,
                drive,
                axial_strain,
                rest_steps,
                max_steps,
            } => {
                let normal = system.walls[*wall].normal;
                let (speed, height0) = compression_drive(system, *wall, drive);
                let start = system.walls[*wall].point;
                system.walls[*wall].motion = WallMotion::Velocity(normal * speed);
                system.walls[*wall].velocity = normal * speed;
                let mut n = 0u64;
                let mut reason = format!("reached max_steps = {max_steps}");
                while n < *max_steps {
                    let travelled = (system.walls[*wall].point - start).dot(&normal);
                    if travelled + speed * system.dt > axial_strain * height0 {
                        reason = format!("axial strain {axial_strain} reached");
                        break;
                    }
                    // (the loop ends before a step: each one is read)
                    step_and_observe(system, observe, true)?;
                    n += 1;
                }
                system.walls[*wall].motion = WallMotion::Fixed;
                system.walls[*wall].velocity = Vector3::zeros();
                for n in 0..*rest_steps {
                    step_and_observe(system, observe, n + 1 == *rest_steps)?;
                }
                ScenarioOutcome {
                    steps: system.step,
                    reason,
                }
            }
        };
        if last_observed != Some(system.step) {
            observe(system)?;
        }
        Ok(outcome)
    }
}

/// How many steps from the next one on nobody reads (at most `limit`):
/// those ending at a step number that is a multiple of none of `periods`
/// (the output and check intervals). They can run as one batch
/// ([`DemSystem::steps_without_pair_results`]), each kick drifting on.
fn unread_steps(system: &DemSystem, periods: &[u64], limit: u64) -> u64 {
    let next = system.next_step();
    let to_next_read = |period: u64| {
        let period = period.max(1);
        (period - next % period) % period
    };
    periods
        .iter()
        .map(|&p| to_next_read(p))
        .fold(limit, u64::min)
}

/// The driven wall's speed (m/s) and the initial specimen height h₀ (m),
/// the distance from `wall` to the opposite end.
fn compression_drive(system: &DemSystem, wall: usize, drive: &Drive) -> (f64, f64) {
    let opposite = opposite_wall_position(system, wall);
    let height0 = system.walls[wall].signed_distance(&opposite).abs();
    let speed = match drive {
        Drive::Velocity(v) => *v,
        Drive::StrainRate(rate) => rate * height0,
    };
    (speed, height0)
}

/// A point of the wall opposite `wall` (the specimen's other end), or the
/// farthest particle surface when there is none.
fn opposite_wall_position(system: &DemSystem, wall: usize) -> Vector3<f64> {
    let n = system.walls[wall].normal;
    if let Some(w) = system.walls.iter().find(|w| (w.normal + n).norm() < 1e-9) {
        return w.point;
    }
    let p = &system.particles;
    (0..p.len())
        .map(|i| p.position[i] + n * p.radius[i])
        .max_by(|a, b| {
            system.walls[wall]
                .signed_distance(a)
                .total_cmp(&system.walls[wall].signed_distance(b))
        })
        .unwrap_or(system.walls[wall].point)
}

impl DemSystem {
    /// Mean |net force| over free particles divided by the mean |contact
    /// force| over all particle and wall contacts; `None` without contacts.
    pub fn unbalanced_force_ratio(&self) -> Option<f64> {
        self.assert_accelerations_current();
        let p = &self.particles;
        let (mut net, mut free) = (0.0, 0usize);
        for i in 0..p.len() {
            if !p.fixed[i] {
                net += (p.acceleration[i] * p.mass[i]).norm();
                free += 1;
            }
        }
        let (mut contact, mut count) = (0.0, 0usize);
        for r in self.contacts.results().iter().chain(self.wall_results()) {
            if r.overlap > 0.0 {
                contact += r.force.norm();
                count += 1;
            }
        }
        (count > 0 && free > 0 && contact > 0.0)
            .then(|| (net / free as f64) / (contact / count as f64))
    }
}
