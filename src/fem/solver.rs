//! Load stepping with a global Newton–Raphson iteration and step cutting.
//!
//! Pseudo-time t goes from 0 to 1 in `count` equal steps. In each step the
//! free dofs iterate
//!
//! `K(u_k) du = F_ext(t) − F_int(u_k)`,  `u_{k+1} = u_k + du`,
//!
//! starting from the committed state; the first iteration is the
//! consistent predictor `K_ff du = F_ext − F_int − K_fc Δu_c` that carries
//! the new prescribed displacements Δu_c into the interior (so no material
//! point sees the whole boundary increment concentrated in one layer of
//! elements, which matters for RVEs); after it the constrained dofs hold
//! their new values.
//!
//! with the material tangent K (consistent tangents give quadratic
//! convergence). Convergence needs both norms small:
//! `‖r_free‖ ≤ tol · max(‖F_ext‖, ‖F_int‖)` (F_int over all dofs, so the
//! support reactions set the scale of displacement-driven problems) and
//! `‖du‖ ≤ tol_u · ‖u − u_committed‖`. The residual alone is enough at
//! iteration 0 (nothing to solve) and when it is negligible,
//! `‖r_free‖ ≤ 1e-3 · tol · reference` (as Abaqus does for linear
//! problems: this saves the second factorisation of a linear step). A step that does not
//! converge within `max_iterations`, diverges, or where a material point
//! fails, is reverted and retried with half the increment; more than
//! `cuts` halvings within one step is a [`FemError::NonConvergence`]
//! (exit code 3). An unconverged step is never accepted.

use rayon::prelude::*;

use super::assembly::{
    element_coords, point_gradients, strain, Assembler, AssemblyError, ElementState, Lifting,
    Pattern,
};
use super::boundary::{LoadCase, Ramp};
use super::linsolve::{LinearSolver, LinearSolverKind};
use super::material::{MaterialPoint, Voigt};
use super::mesh::Mesh;
use super::quadrature::Integration;
use super::FemError;

/// Controls of the load stepping and of the Newton iteration.
#[derive(Clone, Debug)]
pub struct StepSettings {
    /// Number of equal load steps over t ∈ [0, 1].
    pub count: usize,
    /// Relative residual tolerance.
    pub tolerance: f64,
    /// Relative displacement-increment tolerance.
    pub displacement_tolerance: f64,
    /// Newton iterations allowed per attempt.
    pub max_iterations: usize,
    /// Halvings allowed within one load step.
    pub cuts: usize,
    pub linear_solver: LinearSolverKind,
    /// Stop (successfully) after this load step, e.g. to checkpoint; a
    /// restored model continues with the next one.
    pub stop_after_step: Option<usize>,
}

impl Default for StepSettings {
    fn default() -> Self {
        StepSettings {
            count: 1,
            tolerance: 1e-8,
            displacement_tolerance: 1e-8,
            max_iterations: 15,
            cuts: 8,
            linear_solver: LinearSolverKind::Auto,
            stop_after_step: None,
        }
    }
}

/// Options of a run that are not part of the physics.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Write `mesh.pvd` + `mesh_NNNN.vtu`.
    pub write_vtk: bool,
    /// Print one line per load step to stderr.
    pub verbose: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            write_vtk: true,
            verbose: false,
        }
    }
}

/// One Newton iteration (a row of `convergence.csv`).
#[derive(Clone, Debug)]
pub struct IterationRecord {
    pub step: usize,
    /// Attempt number within the step (0 = first try; +1 per cut).
    pub attempt: usize,
    pub time: f64,
    pub dt: f64,
    pub iteration: usize,
    /// ‖r_free‖ (N).
    pub residual: f64,
    /// ‖r_free‖ / reference force.
    pub residual_ratio: f64,
    /// ‖du‖ of the solve that led to this state (m); 0 at iteration 0.
    pub increment: f64,
    /// `iterating`, `converged`, or why the attempt was abandoned.
    pub status: String,
    pub linear_solver: &'static str,
}

/// A converged load step.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StepRecord {
    pub step: usize,
    pub time: f64,
    /// Newton iterations over all attempts and sub-steps.
    pub iterations: usize,
    /// Number of step cuts.
    pub cuts: usize,
    /// Residual ratios of the last (converged) attempt, iteration by iteration.
    pub residual_ratios: Vec<f64>,
}

/// What a finished run reports.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Summary {
    pub dofs: usize,
    pub elements: usize,
    pub gauss_points: usize,
    pub steps: Vec<StepRecord>,
    pub total_iterations: usize,
    pub total_cuts: usize,
    pub final_time: f64,
}

/// The discrete problem and its committed state.
pub struct Model {
    pub mesh: Mesh,
    pub loads: LoadCase,
    pub assembler: Assembler,
    pub pattern: Pattern,
    /// One entry per element: its Gauss-point materials.
    pub states: Vec<ElementState>,
    /// Committed displacement (m), all dofs.
    pub u: Vec<f64>,
    /// Committed internal force (N) — with the external force, gives the
    /// support reactions.
    pub f_int: Vec<f64>,
    /// Committed pseudo-time.
    pub time: f64,
    /// Load steps completed.
    pub steps_done: usize,
    /// Evaluate the trial states of all Gauss points in one parallel pass
    /// (over Gauss points, not elements) before each assembly. For
    /// expensive material points (DEM RVEs) on coarse meshes, where one
    /// element holds several of them; the material point must return its
    /// cached answer when `trial` is called again with the same increment.
    pub gauss_point_prepass: bool,
    constrained: Vec<bool>,
    prescribed: Vec<(usize, Ramp)>,
    linear: LinearSolver,
    work: Workspace,
}

#[derive(Default)]
struct Workspace {
    values: Vec<f64>,
    u_trial: Vec<f64>,
    du_step: Vec<f64>,
    f_int: Vec<f64>,
    f_ext: Vec<f64>,
    r: Vec<f64>,
    du: Vec<f64>,
    du_c: Vec<f64>,
    f_lift: Vec<f64>,
}

enum Attempt {
    Converged { iterations: usize, ratios: Vec<f64> },
    Failed { iterations: usize, reason: String },
}

/// A residual this far below the tolerance needs no increment check.
const NEGLIGIBLE_RESIDUAL: f64 = 1e-3;

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

impl Model {
    /// Build the model: `material(e, g)` creates the material of Gauss
    /// point g of element e.
    pub fn new(
        mesh: Mesh,
        loads: LoadCase,
        integration: Integration,
        mut material: impl FnMut(usize, usize) -> Result<Box<dyn MaterialPoint>, FemError>,
    ) -> Result<Model, FemError> {
        let assembler = Assembler::new(integration);
        let mut states = Vec::with_capacity(mesh.elements.len());
        for (e, el) in mesh.elements.iter().enumerate() {
            let ng = assembler.rule(el.kind).len();
            let mut materials = Vec::with_capacity(ng);
            for g in 0..ng {
                materials.push(material(e, g)?);
            }
            states.push(ElementState { materials });
        }
        let pattern = Pattern::new(&mesh);
        let n = mesh.dof_count();
        let mut constrained = vec![false; n];
        let mut last: Vec<Option<usize>> = vec![None; n];
        for (i, d) in loads.dirichlet.iter().enumerate() {
            if d.dof >= n {
                return Err(FemError::BadInput(format!(
                    "prescribed dof {} outside the mesh ({} dofs)",
                    d.dof, n
                )));
            }
            constrained[d.dof] = true;
            last[d.dof] = Some(i); // a later prescription of the same dof wins
        }
        let prescribed = last
            .iter()
            .enumerate()
            .filter_map(|(dof, i)| i.map(|i| (dof, loads.dirichlet[i].value.clone())))
            .collect();
        let work = Workspace {
            values: vec![0.0; pattern.nnz()],
            u_trial: vec![0.0; n],
            du_step: vec![0.0; n],
            f_int: vec![0.0; n],
            f_ext: vec![0.0; n],
            r: vec![0.0; n],
            du: vec![0.0; n],
            du_c: vec![0.0; n],
            f_lift: vec![0.0; n],
        };
        Ok(Model {
            mesh,
            loads,
            assembler,
            pattern,
            states,
            u: vec![0.0; n],
            f_int: vec![0.0; n],
            time: 0.0,
            steps_done: 0,
            gauss_point_prepass: false,
            constrained,
            prescribed,
            linear: LinearSolver::new(LinearSolverKind::Auto),
            work,
        })
    }

    /// Number of Gauss points.
    pub fn gauss_point_count(&self) -> usize {
        self.states.iter().map(|s| s.materials.len()).sum()
    }

    /// The committed state (time, displacements, internal forces, every
    /// material point) for checkpoint/restart.
    pub fn checkpoint(&self) -> serde_json::Value {
        let materials: Vec<serde_json::Value> = self
            .states
            .iter()
            .flat_map(|s| s.materials.iter().map(|m| m.checkpoint()))
            .collect();
        serde_json::json!({
            "time": self.time,
            "steps_done": self.steps_done,
            "u": self.u,
            "f_int": self.f_int,
            "materials": materials,
        })
    }

    /// Restore a [`checkpoint`](Self::checkpoint) of the same model.
    pub fn restore(&mut self, state: &serde_json::Value) -> Result<(), FemError> {
        let bad = |what: &str| FemError::BadInput(format!("checkpoint: expected {what}"));
        let n = self.u.len();
        let vector = |key: &str| -> Result<Vec<f64>, FemError> {
            let v: Vec<f64> = serde_json::from_value(state[key].clone())
                .map_err(|_| bad(&format!("'{key}' as an array of numbers")))?;
            if v.len() == n {
                Ok(v)
            } else {
                Err(bad(&format!("'{key}' with {n} entries, found {}", v.len())))
            }
        };
        let u = vector("u")?;
        let f_int = vector("f_int")?;
        let time = state["time"]
            .as_f64()
            .ok_or_else(|| bad("a number 'time'"))?;
        let steps_done = state["steps_done"]
            .as_u64()
            .ok_or_else(|| bad("an integer 'steps_done'"))? as usize;
        let materials = state["materials"]
            .as_array()
            .ok_or_else(|| bad("an array 'materials'"))?;
        if materials.len() != self.gauss_point_count() {
            return Err(bad(&format!(
                "{} material states, found {}",
                self.gauss_point_count(),
                materials.len()
            )));
        }
        let mut k = 0;
        for st in &mut self.states {
            for m in &mut st.materials {
                m.restore(&materials[k])
                    .map_err(|e| bad(&format!("a valid state of material point {k}: {e}")))?;
                k += 1;
            }
        }
        self.u = u;
        self.f_int = f_int;
        self.time = time;
        self.steps_done = steps_done;
        Ok(())
    }

    /// Whether a dof is prescribed.
    pub fn is_constrained(&self, dof: usize) -> bool {
        self.constrained[dof]
    }

    /// Run all load steps. `on_step` is called after every converged load
    /// step (output), `on_iteration` after every Newton iteration (log).
    pub fn run(
        &mut self,
        settings: &StepSettings,
        on_step: &mut dyn FnMut(&Model, &StepRecord) -> Result<(), FemError>,
        on_iteration: &mut dyn FnMut(&IterationRecord),
    ) -> Result<Summary, FemError> {
        if settings.count == 0 {
            return Err(FemError::BadInput(
                "steps.count: expected at least 1 load step".to_owned(),
            ));
        }
        self.linear.kind = settings.linear_solver;
        let mut steps = Vec::with_capacity(settings.count);
        // step s ends at t = (s+1)/count: the same numbers after a restart
        let base_dt = 1.0 / settings.count as f64;
        let last = settings
            .stop_after_step
            .unwrap_or(settings.count)
            .min(settings.count);
        for s in self.steps_done..last {
            let target = if s + 1 == settings.count {
                1.0
            } else {
                (s + 1) as f64 / settings.count as f64
            };
            let mut dt = base_dt;
            let (mut cuts, mut iterations, mut attempt) = (0usize, 0usize, 0usize);
            let mut ratios = Vec::new();
            while self.time < target {
                let t_new = if self.time + dt >= target * (1.0 - 1e-12) {
                    target
                } else {
                    self.time + dt
                };
                match self.attempt(s + 1, attempt, t_new, settings, on_iteration)? {
                    Attempt::Converged {
                        iterations: it,
                        ratios: r,
                    } => {
                        iterations += it;
                        ratios = r;
                        self.commit(t_new);
                    }
                    Attempt::Failed {
                        iterations: it,
                        reason,
                    } => {
                        iterations += it;
                        self.revert();
                        cuts += 1;
                        if cuts > settings.cuts {
                            return Err(FemError::NonConvergence(format!(
                                "load step {} (t = {:.6} -> {:.6}) did not converge after {} step cuts (last attempt: {reason}); see convergence.csv",
                                s + 1,
                                self.time,
                                t_new,
                                settings.cuts
                            )));
                        }
                        dt = 0.5 * (t_new - self.time);
                    }
                }
                attempt += 1;
            }
            let rec = StepRecord {
                step: s + 1,
                time: self.time,
                iterations,
                cuts,
                residual_ratios: ratios,
            };
            self.steps_done = s + 1;
            on_step(self, &rec)?;
            steps.push(rec);
        }
        Ok(Summary {
            dofs: self.mesh.dof_count(),
            elements: self.mesh.elements.len(),
            gauss_points: self.gauss_point_count(),
            total_iterations: steps.iter().map(|s| s.iterations).sum(),
            total_cuts: steps.iter().map(|s| s.cuts).sum(),
            final_time: self.time,
            steps,
        })
    }

    fn commit(&mut self, t: f64) {
        self.states
            .par_iter_mut()
            .for_each(|s| s.materials.iter_mut().for_each(|m| m.commit()));
        self.u.copy_from_slice(&self.work.u_trial);
        self.f_int.copy_from_slice(&self.work.f_int);
        self.time = t;
    }

    fn revert(&mut self) {
        self.states
            .par_iter_mut()
            .for_each(|s| s.materials.iter_mut().for_each(|m| m.revert()));
    }

    /// One Newton attempt from the committed state to time `t_new`.
    fn attempt(
        &mut self,
        step: usize,
        attempt: usize,
        t_new: f64,
        settings: &StepSettings,
        log: &mut dyn FnMut(&IterationRecord),
    ) -> Result<Attempt, FemError> {
        let w = &mut self.work;
        // iteration 0 starts from the committed state and feels the new
        // prescribed values through K_fc du_c (a consistent predictor: no
        // element takes the whole boundary increment alone)
        w.u_trial.copy_from_slice(&self.u);
        w.du_c.iter_mut().for_each(|v| *v = 0.0);
        for (dof, ramp) in &self.prescribed {
            w.du_c[*dof] = ramp.at(t_new) - self.u[*dof];
        }
        let lifted = w.du_c.iter().any(|&v| v != 0.0);
        self.loads.external_force(t_new, &mut w.f_ext);
        let f_ext_norm = norm(&w.f_ext);
        let mut ratios = Vec::new();
        let mut increment = 0.0;
        let mut first_residual = f64::NAN;
        let mut method = "";
        for it in 0..=settings.max_iterations {
            for i in 0..w.du_step.len() {
                w.du_step[i] = w.u_trial[i] - self.u[i];
            }
            let mut record = |status: &str, residual: f64, ratio: f64| {
                log(&IterationRecord {
                    step,
                    attempt,
                    time: t_new,
                    dt: t_new - self.time,
                    iteration: it,
                    residual,
                    residual_ratio: ratio,
                    increment,
                    status: status.to_owned(),
                    linear_solver: method,
                });
            };
            if self.gauss_point_prepass {
                prefetch_trials(&self.mesh, &self.assembler, &w.du_step, &mut self.states);
            }
            let assembled = self.assembler.assemble(
                &self.mesh,
                &self.pattern,
                &w.du_step,
                &mut self.states,
                &self.constrained,
                (it == 0 && lifted).then_some(Lifting {
                    du_c: &w.du_c,
                    force: &mut w.f_lift,
                }),
                &mut w.values,
                &mut w.f_int,
            );
            let symmetric = match assembled {
                Ok(a) => a.symmetric,
                Err(AssemblyError::Inverted { element }) => {
                    let reason = format!("element {element} inverted (det J <= 0)");
                    record(&reason, f64::NAN, f64::NAN);
                    return Ok(Attempt::Failed {
                        iterations: it,
                        reason,
                    });
                }
                Err(AssemblyError::Material {
                    element,
                    gauss_point,
                    error,
                }) => {
                    let reason =
                        format!("material point {gauss_point} of element {element}: {error}");
                    record(&reason, f64::NAN, f64::NAN);
                    return Ok(Attempt::Failed {
                        iterations: it,
                        reason,
                    });
                }
            };
            for i in 0..w.r.len() {
                w.r[i] = if self.constrained[i] {
                    0.0
                } else {
                    w.f_ext[i] - w.f_int[i]
                };
                if it == 0 && lifted {
                    w.r[i] -= w.f_lift[i];
                }
            }
            let residual = norm(&w.r);
            let lift_norm = if it == 0 && lifted {
                norm(&w.f_lift)
            } else {
                0.0
            };
            let reference = f_ext_norm
                .max(norm(&w.f_int))
                .max(lift_norm)
                .max(f64::MIN_POSITIVE);
            let ratio = residual / reference;
            ratios.push(ratio);
            if it == 0 {
                first_residual = residual;
            }
            let step_norm = norm(&w.du_step);
            let converged = ratio <= settings.tolerance
                && ((it == 0 && !lifted)
                    || (it > 0
                        && (ratio <= NEGLIGIBLE_RESIDUAL * settings.tolerance
                            || increment <= settings.displacement_tolerance * step_norm)));
            if converged {
                record("converged", residual, ratio);
                return Ok(Attempt::Converged {
                    iterations: it,
                    ratios,
                });
            }
            if !residual.is_finite()
                || (it > 2 && residual > 1e8 * first_residual.max(f64::MIN_POSITIVE))
            {
                let reason = "diverged".to_owned();
                record(&reason, residual, ratio);
                return Ok(Attempt::Failed {
                    iterations: it,
                    reason,
                });
            }
            if it == settings.max_iterations {
                let reason = format!("no convergence in {} iterations", settings.max_iterations);
                record(&reason, residual, ratio);
                return Ok(Attempt::Failed {
                    iterations: it,
                    reason,
                });
            }
            record("iterating", residual, ratio);
            // conditioning: constrained rows get the mean free diagonal
            let (mut sum, mut count) = (0.0, 0usize);
            for d in 0..self.constrained.len() {
                if !self.constrained[d] {
                    sum += w.values[self.pattern.diagonal_slot(d)].abs();
                    count += 1;
                }
            }
            let scale = if count > 0 && sum > 0.0 {
                sum / count as f64
            } else {
                1.0
            };
            for d in 0..self.constrained.len() {
                if self.constrained[d] {
                    w.values[self.pattern.diagonal_slot(d)] = scale;
                }
            }
            match self
                .linear
                .solve(&self.pattern, &w.values, symmetric, &w.r, &mut w.du)
            {
                Ok(m) => method = m.name(),
                Err(reason) => {
                    return Ok(Attempt::Failed {
                        iterations: it,
                        reason,
                    });
                }
            }
            for i in 0..w.du.len() {
                w.u_trial[i] += w.du[i];
                if it == 0 {
                    w.u_trial[i] += w.du_c[i];
                }
            }
            increment = norm(&w.du);
        }
        Ok(Attempt::Failed {
            iterations: settings.max_iterations,
            reason: "no convergence".to_owned(),
        })
    }
}

/// Call `trial` on every Gauss point with its strain increment (from the
/// displacement increment `du`, all dofs), in parallel over all Gauss
/// points of the mesh. Errors are left for the assembly, which calls
/// `trial` again with the same increment.
fn prefetch_trials(mesh: &Mesh, assembler: &Assembler, du: &[f64], states: &mut [ElementState]) {
    let mut jobs: Vec<(&mut Box<dyn MaterialPoint>, Voigt)> = Vec::new();
    for (e, state) in states.iter_mut().enumerate() {
        let el = &mesh.elements[e];
        let nn = el.kind.node_count();
        let x = element_coords(mesh, e);
        let mut ue = [0.0; 3 * super::element::MAX_NODES];
        for (a, &n) in el.nodes().iter().enumerate() {
            ue[3 * a..3 * a + 3].copy_from_slice(&du[3 * n..3 * n + 3]);
        }
        for (qp, mp) in assembler
            .rule(el.kind)
            .iter()
            .zip(state.materials.iter_mut())
        {
            if let Some(pg) = point_gradients(el.kind, &x[..nn], qp.xi) {
                jobs.push((mp, strain(&pg, nn, &ue[..3 * nn])));
            }
        }
    }
    jobs.par_iter_mut().for_each(|(mp, de)| {
        let _ = mp.trial(de);
    });
}
