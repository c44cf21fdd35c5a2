//! A Gauss point whose RVE fails (NaN/Inf, a stability guard, a runaway)
//! in a coupled run (docs/reliability.md "Numerical guards"):
//!
//! * the failure names the Gauss point, the element and the load step;
//! * the step is cut and retried; after the allowed cuts the run stops
//!   with a non-convergence error, exit code 3;
//! * nothing of the broken step is written (the step callback, which
//!   writes results and checkpoints, never sees it), the committed state
//!   stays that of the last good step, and the last checkpoint loads.
//!
//! At library level with a test double of the material point (the driver
//! is what is tested), and through the CLI with a real RVE driven into
//! its overlap guard.

use std::path::{Path, PathBuf};

use fexdem::coupling::checkpoint::{self, Checkpoint};
use fexdem::fem::boundary::{LoadCase, Ramp};
use fexdem::fem::element::ElementKind;
use fexdem::fem::generate::box_mesh;
use fexdem::fem::material::{LinearElastic, MaterialError, MaterialPoint, Tangent, Voigt};
use fexdem::fem::quadrature::Integration;
use fexdem::fem::solver::{IterationRecord, Model, StepSettings};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fexdem-failure-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch");
    dir
}

/// A linear-elastic point that, like an RVE whose DEM blows up, fails
/// every non-zero trial once it has committed `fail_after` load steps.
struct FailsAfter {
    inner: LinearElastic,
    commits: usize,
    fail_after: usize,
}

impl MaterialPoint for FailsAfter {
    fn trial(&mut self, de: &Voigt) -> Result<(Voigt, Tangent), MaterialError> {
        if self.commits >= self.fail_after && de.iter().any(|&v| v != 0.0) {
            return Err(MaterialError(
                "RVE strain increment: particle 7: NaN velocity at DEM step 12".to_owned(),
            ));
        }
        self.inner.trial(de)
    }
    fn commit(&mut self) {
        self.commits += 1;
        self.inner.commit();
    }
    fn revert(&mut self) {
        self.inner.revert();
    }
    fn checkpoint(&self) -> serde_json::Value {
        serde_json::json!({"commits": self.commits, "inner": self.inner.checkpoint()})
    }
    fn restore(&mut self, state: &serde_json::Value) -> Result<(), MaterialError> {
        self.commits = state["commits"]
            .as_u64()
            .ok_or_else(|| MaterialError("commits".to_owned()))? as usize;
        self.inner.restore(&state["inner"])
    }
    fn stress(&self) -> Voigt {
        self.inner.stress()
    }
}

const BAD_ELEMENT: usize = 1;
const BAD_GAUSS_POINT: usize = 5;
const FAILING_STEP: usize = 3;

/// Two hex8 side by side, compressed along z; Gauss point 5 of element 1
/// fails from load step 3 on.
fn model() -> Model {
    let mesh = box_mesh(ElementKind::Hex8, [0.0; 3], [2.0, 1.0, 1.0], [2, 1, 1]);
    let mut loads = LoadCase::default();
    for (group, comp) in [("xmin", 0), ("ymin", 1), ("zmin", 2)] {
        let nodes = mesh.surface_group_nodes(group).expect("group");
        loads.fix(&nodes, comp, Ramp::Linear(0.0));
    }
    let top = mesh.surface_group_nodes("zmax").expect("zmax");
    loads.fix(&top, 2, Ramp::Linear(-0.01));
    Model::new(mesh, loads, Integration::Full, |e, g| {
        let fail_after = if (e, g) == (BAD_ELEMENT, BAD_GAUSS_POINT) {
            FAILING_STEP - 1
        } else {
            usize::MAX
        };
        Ok(Box::new(FailsAfter {
            inner: LinearElastic::new(1.0e7, 0.25),
            commits: 0,
            fail_after,
        }) as Box<dyn MaterialPoint>)
    })
    .expect("model")
}

#[test]
fn a_failing_gauss_point_is_named_cut_and_stops_the_run_with_exit_3_keeping_the_last_checkpoint() {
    let dir = scratch("double");
    let mut model = model();
    let settings = StepSettings {
        count: 5,
        cuts: 3,
        ..StepSettings::default()
    };
    let mut written = Vec::new();
    let mut u_at = Vec::new();
    let mut abandoned = Vec::new();
    let ck_dir = dir.join("checkpoint");
    let err = model
        .run(
            &settings,
            &mut |m, rec| {
                // what run_coupled does after a converged step
                written.push(rec.step);
                u_at.push(m.u.clone());
                checkpoint::write(
                    &ck_dir,
                    &Checkpoint {
                        step: rec.step,
                        problem: "test".to_owned(),
                        model: m.checkpoint(),
                        convergence: Vec::new(),
                        load_displacement: Vec::new(),
                        stress_strain: Vec::new(),
                        mesh_series: Vec::new(),
                        rve_series: Vec::new(),
                    },
                )
            },
            &mut |r: &IterationRecord| {
                if r.status != "iterating" && r.status != "converged" {
                    abandoned.push((r.step, r.attempt, r.status.clone()));
                }
            },
        )
        .expect_err("the run must fail");
    let message = err.to_string();
    assert_eq!(err.exit_code(), 3, "{message}");
    for part in [
        format!("load step {FAILING_STEP}"),
        format!("material point {BAD_GAUSS_POINT} of element {BAD_ELEMENT}"),
        "particle 7: NaN velocity".to_owned(),
    ] {
        assert!(message.contains(&part), "'{part}' missing from: {message}");
    }
    // the step was tried once and cut `cuts` times, every attempt named
    // the failing point
    assert_eq!(abandoned.len(), settings.cuts + 1, "{abandoned:?}");
    for (step, _, status) in &abandoned {
        assert_eq!(*step, FAILING_STEP);
        assert!(
            status.contains(&format!("of element {BAD_ELEMENT}")),
            "{status}"
        );
    }
    // nothing of the broken step reached the outputs; the committed state
    // is the last good step's
    assert_eq!(written, (1..FAILING_STEP).collect::<Vec<_>>());
    assert_eq!(model.steps_done, FAILING_STEP - 1);
    assert_eq!(model.u, u_at[FAILING_STEP - 2]);
    // the last checkpoint loads into a fresh model and restores that state
    let ck = checkpoint::read(&ck_dir, "test").expect("last checkpoint loads");
    assert_eq!(ck.step, FAILING_STEP - 1);
    let mut fresh = model_fresh();
    fresh.restore(&ck.model).expect("restore");
    assert_eq!(fresh.u, model.u);
    assert_eq!(fresh.steps_done, FAILING_STEP - 1);
    let _ = std::fs::remove_dir_all(&dir);
}

fn model_fresh() -> Model {
    model()
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// A real RVE pushed into its overlap guard in load step 2
/// (`tests/data/exploding_column.toml`): exit 3, the message names the
/// Gauss point, the element and the load step; the run's directory stays
/// `DIR.partial-<pid>` (no result that looks complete), holds no output
/// of step 2, and its checkpoint of step 1 loads.
#[test]
fn an_exploding_rve_stops_fexdem_couple_with_exit_3_and_a_loadable_checkpoint() {
    let dir = scratch("cli");
    let problem = data("exploding_column.toml");
    let problem_text = std::fs::read_to_string(&problem).expect("problem");
    let out = dir.join("out");
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_fexdem"))
        .args(["couple", problem.to_str().expect("path"), "--out"])
        .arg(&out)
        .args(["--quiet", "--threads", "1"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    let pid = child.id();
    let run = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(3), "{stderr}");
    for part in [
        "load step 2",
        "material point",
        "of element 0",
        "after 2 step cuts",
    ] {
        assert!(stderr.contains(part), "'{part}' missing from: {stderr}");
    }
    assert!(!out.exists(), "a failed run must not publish its directory");
    let partial = dir.join(format!("out.partial-{pid}"));
    assert!(partial.join("mesh_0001.vtu").exists(), "step 1 was written");
    assert!(
        !partial.join("mesh_0002.vtu").exists(),
        "output of the broken step"
    );
    let ld = std::fs::read_to_string(partial.join("load_displacement.csv")).expect("table");
    assert_eq!(ld.lines().count(), 1 + 1, "header and step 1 only: {ld}");
    let ck = checkpoint::read(&partial.join("checkpoint"), &problem_text).expect("checkpoint");
    assert_eq!(ck.step, 1);
    let _ = std::fs::remove_dir_all(&dir);
}
