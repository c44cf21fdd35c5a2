//! Strain-driven loading with mixed strain/stress control.
//!
//! An increment ΔH (a symmetric small-strain increment Δε, or a full
//! displacement-gradient increment whose skew part is a rotation) is
//! applied uniformly over `steps` time steps: the velocity gradient is
//! `L = ΔH / (steps Δt)`, a constant rate, so the cell's deformation
//! gradient grows by `exp(ΔH)` (= I + ΔH to second order in the
//! increment). Components listed in `stress_targets` are
//! servo-controlled instead: their strain rate (the symmetric part of L
//! for that component; engineering shear rate γ̇ for xy, yz, zx) follows
//!
//! `ε̇_I = α (σ*_I − σ_I) / (K_I Δt)`,  |ε̇_I| ≤ `max_strain_rate`,
//!
//! the fraction α (`gain`) of the stress error that the current contact
//! stiffness `K_I = (1/V) Σ k_n sym(n⊗l)_I²` (Pa, see [`super::measure`])
//! would remove in one step — the strain-space form of the wall servo of
//! `dem::boundary::wall` (same default α = 0.002, a time constant of 500
//! steps, slow against the contact oscillations). Without contacts the
//! cell deforms at `max_strain_rate` towards the target. After the ramp
//! the prescribed components are held (L = 0 there) while the servo keeps
//! running, until the unbalanced force ratio is below `relax_ratio` (and
//! the servo residual below `stress_tolerance`, when given) or
//! `relax_max_steps` steps have passed. The servo residual is
//! `|σ_c − σ*| / |σ*|` over the controlled components (Euclidean norms;
//! the denominator is at least 1 Pa).

use super::cell::Cell;
use super::measure::{measure, to_voigt, VOIGT_PAIRS};
use crate::dem::boundary::wall::DEFAULT_SERVO_GAIN;
use crate::dem::system::DemSystem;
use crate::error::{FexdemError, Result};
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

/// How an increment is applied and relaxed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StrainControl {
    /// Steps over which the increment is applied (≥ 1 for a non-zero one).
    pub steps: u64,
    /// Servo-controlled stress components (Pa, tension positive), Voigt
    /// order xx, yy, zz, xy, yz, zx; `None`: strain-controlled.
    pub stress_targets: [Option<f64>; 6],
    /// Servo gain α (fraction of the stress error removed per step).
    pub gain: f64,
    /// Largest servo strain rate (1/s).
    pub max_strain_rate: f64,
    /// Relaxation ends when the unbalanced force ratio is below this.
    pub relax_ratio: f64,
    /// Most relaxation steps after the ramp.
    pub relax_max_steps: u64,
    /// Relaxation also waits for the servo residual to drop below this.
    pub stress_tolerance: Option<f64>,
    /// Steps between the relaxation checks.
    pub check_every: u64,
}

impl Default for StrainControl {
    fn default() -> Self {
        StrainControl {
            steps: 100,
            stress_targets: [None; 6],
            gain: DEFAULT_SERVO_GAIN,
            max_strain_rate: 1.0,
            relax_ratio: 1e-4,
            relax_max_steps: 10_000,
            stress_tolerance: None,
            check_every: 10,
        }
    }
}

impl StrainControl {
    /// True when some component is servo-controlled.
    pub fn has_servo(&self) -> bool {
        self.stress_targets.iter().any(Option::is_some)
    }
}

/// What one increment (or one `[[stage]]`) did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageReport {
    pub name: String,
    /// Ramp steps taken.
    pub steps: u64,
    /// Relaxation steps taken after the ramp.
    pub relax_steps: u64,
    /// Unbalanced force ratio at the end (`None` without contacts).
    pub unbalanced_force_ratio: Option<f64>,
    /// `|σ_c − σ*| / |σ*|` over the controlled components (`None`: none).
    pub servo_residual: Option<f64>,
    /// The relaxation criteria were met (not stopped by the step cap).
    pub relaxed: bool,
    /// Bagi stress at the end (Pa), Voigt order.
    pub stress: [f64; 6],
    /// Cell volume at the end (m³).
    pub volume: f64,
    /// Accumulated strain sym(F − I), Voigt order, engineering shears.
    pub strain: [f64; 6],
    /// Engine step count at the end.
    pub end_step: u64,
}

/// Servo residual over the controlled components.
pub fn servo_residual(stress: &[f64; 6], targets: &[Option<f64>; 6]) -> Option<f64> {
    let (mut error, mut size, mut any) = (0.0, 0.0, false);
    for (s, t) in stress.iter().zip(targets) {
        if let Some(t) = t {
            error += (s - t) * (s - t);
            size += t * t;
            any = true;
        }
    }
    any.then(|| error.sqrt() / size.sqrt().max(1.0))
}

/// The velocity gradient of one step: the prescribed rate with the
/// symmetric part of the controlled components replaced by the servo rates
/// (engineering shear rates for the shear components).
fn velocity_gradient(prescribed: &Matrix3<f64>, servo: &[Option<f64>; 6]) -> Matrix3<f64> {
    let mut l = *prescribed;
    for (rate, &(i, j)) in servo.iter().zip(&VOIGT_PAIRS) {
        if let Some(rate) = rate {
            if i == j {
                l[(i, i)] = *rate;
            } else {
                let skew = 0.5 * (prescribed[(i, j)] - prescribed[(j, i)]);
                l[(i, j)] = skew + 0.5 * rate;
                l[(j, i)] = -skew + 0.5 * rate;
            }
        }
    }
    l
}

fn check(control: &StrainControl, increment: &Matrix3<f64>) -> Result<()> {
    let bad = |m: String| Err(FexdemError::BadInput(format!("strain control: {m}")));
    if !increment.iter().all(|c| c.is_finite()) {
        return bad(format!(
            "the strain increment must be finite, got {increment}"
        ));
    }
    if control.steps == 0 && increment.iter().any(|c| *c != 0.0) {
        return bad("`steps` must be ≥ 1 to apply a non-zero increment".into());
    }
    if !(control.gain.is_finite() && control.gain > 0.0 && control.gain < 1.0) {
        return bad(format!("`gain` must be in (0, 1), got {}", control.gain));
    }
    if !(control.max_strain_rate.is_finite() && control.max_strain_rate > 0.0) {
        return bad(format!(
            "`max_strain_rate` must be positive (1/s), got {}",
            control.max_strain_rate
        ));
    }
    if control
        .stress_targets
        .iter()
        .flatten()
        .any(|t| !t.is_finite())
    {
        return bad("stress targets must be finite (Pa)".into());
    }
    Ok(())
}

/// Apply `increment` to the system and cell under `control` (module doc).
/// `observe(system)` is called after every step; `observes(step)` tells
/// whether it reads the system's contacts after the step that ends at that
/// step number (the other steps need not write the pair results,
/// `DemSystem::step_without_pair_results`).
pub fn apply_increment(
    system: &mut DemSystem,
    cell: &mut Cell,
    increment: &Matrix3<f64>,
    control: &StrainControl,
    name: &str,
    observe: &mut dyn FnMut(&DemSystem) -> Result<()>,
    observes: &dyn Fn(u64) -> bool,
) -> Result<StageReport> {
    check(control, increment)?;
    let dt = system.dt;
    let prescribed = if control.steps > 0 {
        increment / (control.steps as f64 * dt)
    } else {
        Matrix3::zeros()
    };
    let targets = control.stress_targets;
    let mut servo: [Option<f64>; 6] = targets.map(|t| t.map(|_| 0.0));
    let mut last_stress = [0.0; 6];
    let (mut ramp, mut relax, mut relaxed) = (0u64, 0u64, false);
    if control.steps + control.relax_max_steps == 0 && !system.drift_pending && system.step == 0 {
        system.evaluate_only()?;
        observe(system)?;
    }
    // The ramp counts the steps in which the boundary moved (the first
    // step of a fresh system only evaluates forces), so exactly the given
    // increment is applied.
    loop {
        let ramping = ramp < control.steps;
        if !ramping && relax >= control.relax_max_steps {
            break;
        }
        let rate = if ramping {
            prescribed
        } else {
            Matrix3::zeros()
        };
        cell.set_velocity_gradient(system, velocity_gradient(&rate, &servo));
        let moves = system.drift_pending;
        let next = system.step + moves as u64;
        let read = control.has_servo()
            || observes(next)
            || ends_or_checks(control, (ramping, moves), ramp, relax);
        if read {
            system.step()?;
        } else {
            system.step_without_pair_results()?;
        }
        if moves {
            cell.advance(system, dt);
        }
        cell.update_wall_areas(system);
        if !ramping {
            relax += 1;
        } else if moves {
            ramp += 1;
        }
        if control.has_servo() {
            let m = measure(system, cell.volume());
            last_stress = to_voigt(&m.stress);
            for (k, rate) in servo.iter_mut().enumerate() {
                if let (Some(rate), Some(target)) = (rate.as_mut(), targets[k]) {
                    let error = target - last_stress[k];
                    let cap = control.max_strain_rate;
                    *rate = if m.stiffness[k] > 0.0 {
                        (control.gain * error / (m.stiffness[k] * dt)).clamp(-cap, cap)
                    } else {
                        cap * error.signum()
                    };
                }
            }
        }
        observe(system)?;
        if !ramping && relax.is_multiple_of(control.check_every.max(1)) {
            let calm = system
                .unbalanced_force_ratio()
                .is_some_and(|r| r < control.relax_ratio);
            let on_target = match control.stress_tolerance {
                Some(tol) => servo_residual(&last_stress, &targets).is_none_or(|r| r < tol),
                None => true,
            };
            if calm && on_target {
                relaxed = true;
                break;
            }
        }
    }
    cell.set_velocity_gradient(system, Matrix3::zeros());
    let stress = to_voigt(&measure(system, cell.volume()).stress);
    Ok(StageReport {
        name: name.to_string(),
        steps: ramp,
        relax_steps: relax,
        unbalanced_force_ratio: system.unbalanced_force_ratio(),
        servo_residual: servo_residual(&stress, &targets),
        relaxed: relaxed || control.relax_max_steps == 0,
        stress,
        volume: cell.volume(),
        strain: cell.strain_voigt(),
        end_step: system.step,
    })
}

/// Whether the step about to be taken (`ramping`: in the ramp; `moves`: it
/// moves the particles; `ramp`, `relax`: the steps counted so far) may be
/// the last of the loop, or is a relaxation check: its pair results are
/// read (the stress of the report, the unbalanced force ratio).
fn ends_or_checks(
    control: &StrainControl,
    (ramping, moves): (bool, bool),
    ramp: u64,
    relax: u64,
) -> bool {
    if ramping {
        moves && ramp + 1 >= control.steps && control.relax_max_steps == 0
    } else {
        let next = relax + 1;
        next >= control.relax_max_steps || next.is_multiple_of(control.check_every.max(1))
    }
}
