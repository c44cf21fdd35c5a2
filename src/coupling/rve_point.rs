//! The DEM RVE as the material point of a Gauss point (DESIGN.md
//! "MaterialPoint ... DemRve").
//!
//! Protocol ([`MaterialPoint`]): `trial(Δε)` clones the committed RVE and
//! deforms the clone by the step's *total* strain increment Δε (Voigt,
//! engineering shears, from the committed state) with
//! [`Rve::apply_strain`]: the increment is applied uniformly over
//! `n = max(min_steps, ⌈max_ij |Δε_ij| / max_strain_per_step⌉)` DEM steps
//! (tensor components), then the RVE relaxes until its unbalanced force
//! ratio is below `relax_ratio` (or `relax_max_steps`). The answer is the
//! Bagi stress of the clone (Pa, tension positive; paper eq. 3) and the
//! tangent of the chosen kind:
//!
//! * `elastic` — the relaxed (finite-difference, symmetrised) tangent of
//!   the consolidated RVE, computed once per material and kept
//!   (initial-stiffness Newton: linear convergence, one tangent for the
//!   whole run; see [`super::factory`]);
//! * `contact` — the contact-projection tangent
//!   `(1/V) Σ_c (k_n n⊗l⊗n⊗l + k_t …)` of the trial state;
//! * `finite_difference` — `∂σ/∂ε` by six perturbed strain paths from the
//!   committed state, computed once per committed state (quasi-Newton).
//!
//! `commit` keeps the deformed clone, `revert` drops it: the committed RVE
//! (including its contact history) changes only when the global step has
//! converged. A repeated `trial` with bitwise the same increment returns the
//! cached answer (the solver's parallel Gauss-point pass evaluates every RVE
//! once, the element assembly then asks again). A zero increment returns
//! the committed state without running the DEM.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use nalgebra::Matrix3;

use crate::fem::material::{MaterialError, MaterialPoint, Tangent, Voigt};
use crate::fem::problem::TangentSpec;
use crate::rve::{Rve, StrainControl};

use super::base64;

/// CPU nanoseconds spent in RVE trials (summed over Gauss points), shared
/// by all RVE points of a run; the driver reads and resets it per Newton
/// iteration for `convergence.csv`.
pub type RveClock = Arc<AtomicU64>;

/// The latest committed RVE of a Gauss point chosen for particle
/// snapshots (set at construction, commit and restore).
pub type SnapshotSlot = Arc<Mutex<Option<Rve>>>;

/// DEM control of one Gauss-point increment and the tangent kind.
#[derive(Clone, Debug)]
pub struct RvePointSettings {
    pub tangent: TangentSpec,
    pub min_steps: u64,
    pub max_strain_per_step: f64,
    pub relax_ratio: f64,
    pub relax_max_steps: u64,
    pub fd_perturbation: f64,
}

impl RvePointSettings {
    /// The control that applies a strain increment whose largest tensor
    /// component is `magnitude` (−).
    pub fn control(&self, magnitude: f64) -> StrainControl {
        let ramp = (magnitude / self.max_strain_per_step).ceil();
        let steps = if ramp.is_finite() && ramp > self.min_steps as f64 {
            ramp as u64
        } else {
            self.min_steps
        };
        StrainControl {
            steps,
            relax_ratio: self.relax_ratio,
            relax_max_steps: self.relax_max_steps,
            ..StrainControl::default()
        }
    }
}

/// Small-strain tensor of a Voigt strain with engineering shears.
pub fn strain_tensor(e: &Voigt) -> Matrix3<f64> {
    let (xy, yz, zx) = (0.5 * e[3], 0.5 * e[4], 0.5 * e[5]);
    Matrix3::new(e[0], xy, zx, xy, e[1], yz, zx, yz, e[2])
}

/// Largest tensor component |ε_ij| of a Voigt strain.
fn largest_component(e: &Voigt) -> f64 {
    let t = strain_tensor(e);
    t.iter().fold(0.0, |m: f64, v| m.max(v.abs()))
}

/// Names of [`DemRvePoint::outputs`] (VTU cell data, Gauss-point averages).
pub const OUTPUT_NAMES: [&str; 13] = [
    "rai",
    "void_ratio",
    "coordination",
    "unbalanced_force_ratio",
    "nicot_xx",
    "nicot_yy",
    "nicot_zz",
    "nicot_xy",
    "nicot_yz",
    "nicot_zx",
    "nicot_yx",
    "nicot_zy",
    "nicot_xz",
];

/// Diagnostics of the committed RVE: RAI of the Bagi stress (eq. 24),
/// void ratio, coordination number, unbalanced force ratio, and the
/// modified Nicot stress (eq. 11, all nine components); NaN where the
/// report has no value.
fn diagnostics(rve: &Rve) -> [f64; 13] {
    let r = rve.report();
    let n = r.stress.nicot_modified.tensor;
    [
        r.stress.bagi.rai.unwrap_or(f64::NAN),
        r.void_ratio.unwrap_or(f64::NAN),
        r.coordination.unwrap_or(f64::NAN),
        r.unbalanced_force_ratio.unwrap_or(f64::NAN),
        n[0][0],
        n[1][1],
        n[2][2],
        n[0][1],
        n[1][2],
        n[2][0],
        n[1][0],
        n[2][1],
        n[0][2],
    ]
}

type TrialAnswer = Result<(Voigt, Tangent), MaterialError>;

/// A Gauss point whose constitutive law is a DEM RVE.
pub struct DemRvePoint {
    committed: Rve,
    committed_stress: Voigt,
    committed_outputs: [f64; 13],
    /// The deformed clone of the last trial (`None`: zero increment).
    trial: Option<Rve>,
    cached: Option<(Voigt, TrialAnswer)>,
    settings: Arc<RvePointSettings>,
    elastic_tangent: Tangent,
    committed_fd_tangent: Option<Tangent>,
    clock: RveClock,
    snapshot: Option<SnapshotSlot>,
}

impl DemRvePoint {
    /// A Gauss point holding `rve` (typically a clone of the consolidated
    /// RVE of its material), with the `elastic` tangent `elastic_tangent`.
    pub fn new(
        rve: Rve,
        elastic_tangent: Tangent,
        settings: Arc<RvePointSettings>,
        clock: RveClock,
        snapshot: Option<SnapshotSlot>,
    ) -> DemRvePoint {
        let point = DemRvePoint {
            committed_stress: rve.stress_voigt(),
            committed_outputs: diagnostics(&rve),
            committed: rve,
            trial: None,
            cached: None,
            settings,
            elastic_tangent,
            committed_fd_tangent: None,
            clock,
            snapshot,
        };
        point.publish();
        point
    }

    /// The committed RVE.
    pub fn rve(&self) -> &Rve {
        &self.committed
    }

    fn publish(&self) {
        if let Some(slot) = &self.snapshot {
            if let Ok(mut s) = slot.lock() {
                *s = Some(self.committed.clone());
            }
        }
    }

    fn tangent_of(&mut self, state: Option<&Rve>) -> Result<Tangent, MaterialError> {
        match self.settings.tangent {
            TangentSpec::Elastic => Ok(self.elastic_tangent),
            TangentSpec::Contact => Ok(state.unwrap_or(&self.committed).contact_tangent(true)),
            TangentSpec::FiniteDifference => {
                if let Some(d) = self.committed_fd_tangent {
                    return Ok(d);
                }
                let h = self.settings.fd_perturbation;
                let control = self.settings.control(h);
                let d = self
                    .committed
                    .finite_difference_tangent(&control, h)
                    .map_err(|e| MaterialError(format!("finite-difference tangent: {e}")))?;
                self.committed_fd_tangent = Some(d);
                Ok(d)
            }
        }
    }

    fn evaluate(&mut self, de: &Voigt) -> TrialAnswer {
        if de.iter().all(|&v| v == 0.0) {
            self.trial = None;
            let d = self.tangent_of(None)?;
            return Ok((self.committed_stress, d));
        }
        let mut rve = self.committed.clone();
        let control = self.settings.control(largest_component(de));
        rve.apply_strain(&strain_tensor(de), &control)
            .map_err(|e| MaterialError(format!("RVE strain increment: {e}")))?;
        let stress = rve.stress_voigt();
        let d = self.tangent_of(Some(&rve))?;
        self.trial = Some(rve);
        Ok((stress, d))
    }
}

impl MaterialPoint for DemRvePoint {
    fn trial(&mut self, de: &Voigt) -> TrialAnswer {
        if let Some((last, answer)) = &self.cached {
            if last.iter().zip(de).all(|(a, b)| a.to_bits() == b.to_bits()) {
                return answer.clone();
            }
        }
        let start = Instant::now();
        let answer = self.evaluate(de);
        let nanos = start.elapsed().as_nanos().min(u64::MAX as u128) as u64;
        self.clock.fetch_add(nanos, Ordering::Relaxed);
        self.cached = Some((*de, answer.clone()));
        answer
    }

    fn commit(&mut self) {
        if let Some(rve) = self.trial.take() {
            self.committed_stress = rve.stress_voigt();
            self.committed_outputs = diagnostics(&rve);
            self.committed = rve;
            self.committed_fd_tangent = None;
            self.publish();
        }
        self.cached = None;
    }

    fn revert(&mut self) {
        self.trial = None;
        self.cached = None;
    }

    fn checkpoint(&self) -> serde_json::Value {
        serde_json::json!({
            "kind": "dem_rve",
            "elastic_tangent": self.elastic_tangent,
            "rve": base64::encode(&self.committed.to_checkpoint()),
        })
    }

    fn restore(&mut self, state: &serde_json::Value) -> Result<(), MaterialError> {
        if state["kind"] != "dem_rve" {
            return Err(MaterialError(
                "checkpoint: expected a DEM RVE state (kind = \"dem_rve\")".to_owned(),
            ));
        }
        let tangent: Tangent = serde_json::from_value(state["elastic_tangent"].clone())
            .map_err(|e| MaterialError(format!("checkpoint: 'elastic_tangent' (6x6): {e}")))?;
        let bytes = state["rve"]
            .as_str()
            .and_then(base64::decode)
            .ok_or_else(|| MaterialError("checkpoint: expected 'rve' as base64 text".to_owned()))?;
        let rve = Rve::from_checkpoint(&bytes)
            .map_err(|e| MaterialError(format!("checkpoint: RVE state: {e}")))?;
        self.elastic_tangent = tangent;
        self.committed_stress = rve.stress_voigt();
        self.committed_outputs = diagnostics(&rve);
        self.committed = rve;
        self.committed_fd_tangent = None;
        self.trial = None;
        self.cached = None;
        self.publish();
        Ok(())
    }

    fn stress(&self) -> Voigt {
        self.committed_stress
    }

    fn tangent_is_symmetric(&self) -> bool {
        self.settings.tangent != TangentSpec::FiniteDifference
    }

    fn outputs(&self, out: &mut Vec<(&'static str, f64)>) {
        out.extend(OUTPUT_NAMES.iter().copied().zip(self.committed_outputs));
    }
}
