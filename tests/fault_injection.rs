//! Fault injection on the real binary: SIGKILL during checkpoint and
//! output writing, damaged checkpoints at `--restart`, unusable and full
//! output directories (docs/reliability.md).
//!
//! The truths asserted:
//! * a killed `fexdem couple` leaves its last checkpoint intact (it
//!   decodes: length and CRC-32 match) and a restart from it writes
//!   results byte-identical to an uninterrupted run (the run is
//!   deterministic, and the checkpoint holds the exact state);
//! * a killed `fexdem rve` never leaves a result directory `DIR` that
//!   looks complete: `DIR` exists only after the final rename;
//! * a truncated or modified checkpoint, a destination under a regular
//!   file and a file system too small for the run are refused with exit 2
//!   and a message naming the file or directory.
//!
//! The coupled problem is `tests/data/fault_column.toml` (8 Gauss points
//! of a 10-sphere RVE, 3 load steps, ~1 s per run).

mod common_couple;

use common_couple::{assert_same_files, read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use fexdem::coupling::checkpoint;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fexdem-fault-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch");
    dir
}

fn fexdem(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_fexdem"));
    c.args(args).stdout(Stdio::null()).stderr(Stdio::piped());
    c
}

fn run(args: &[&str]) -> Output {
    fexdem(args).output().expect("run fexdem")
}

fn run_ok(args: &[&str]) {
    let out = run(args);
    assert!(
        out.status.success(),
        "fexdem {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// The result files of a finished coupled run, except `convergence.csv`
/// (compared without its CPU-time column), the plots (PNG) and the
/// checkpoint (compared by its model state): all must be byte-identical
/// after an interruption and a restart.
fn result_files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_file())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != "convergence.csv")
        .collect();
    names.sort();
    names
}

/// The final state: the model (displacements, forces, every RVE) of the
/// last checkpoint.
fn final_state(dir: &Path, problem_text: &str) -> serde_json::Value {
    checkpoint::read(&dir.join("checkpoint"), problem_text)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .model
}

fn assert_same_results(reference: &Path, other: &Path, problem_text: &str, what: &str) {
    let files = result_files(reference);
    assert!(files.len() >= 16, "{files:?}");
    assert_eq!(files, result_files(other), "{what}: not the same files");
    let names: Vec<&str> = files.iter().map(String::as_str).collect();
    assert_same_files(reference, other, &names, what);
    assert!(
        final_state(reference, problem_text) == final_state(other, problem_text),
        "{what}: the final state differs"
    );
}

/// `DIR.partial-<pid>` of a run started with `--out DIR`.
fn partial_of(out: &Path, child: &Child) -> PathBuf {
    out.with_file_name(format!(
        "{}.partial-{}",
        out.file_name().expect("name").to_string_lossy(),
        child.id()
    ))
}

fn has_temporary(dir: &Path) -> bool {
    std::fs::read_dir(dir).is_ok_and(|d| {
        d.filter_map(|e| e.ok())
            .any(|e| e.file_name().to_string_lossy().contains(".tmp-"))
    })
}

/// When to kill a coupled run.
#[derive(Clone, Copy, Debug)]
enum Moment {
    /// While a checkpoint after the first one is being written (its
    /// temporary file exists next to the previous checkpoint.json).
    CheckpointWrite,
    /// While a result file (VTK, .pvd, plots) is being written after the
    /// first checkpoint.
    OutputWrite,
    /// As soon as the mesh file of this load step exists (its outputs are
    /// being written; its checkpoint is not yet).
    AfterOutput(usize),
}

/// Start the run, kill it (SIGKILL) at `moment`; returns the partial
/// directory and whether the moment was caught (a fast write may be
/// missed by the polling, the run then finishes or is killed later).
fn kill_at(problem: &Path, out: &Path, moment: Moment, duration: Duration) -> (PathBuf, bool) {
    let mut child = fexdem(&[
        "couple",
        s(problem),
        "--out",
        s(out),
        "--quiet",
        "--threads",
        "1",
    ])
    .spawn()
    .expect("spawn fexdem");
    let partial = partial_of(out, &child);
    let checkpoint_dir = partial.join("checkpoint");
    let start = Instant::now();
    let caught = loop {
        if let Ok(Some(_)) = child.try_wait() {
            break false;
        }
        let previous = checkpoint_dir.join(checkpoint::FILE_NAME).exists();
        let now = match moment {
            Moment::CheckpointWrite => previous && has_temporary(&checkpoint_dir),
            Moment::OutputWrite => {
                previous && (has_temporary(&partial) || has_temporary(&partial.join("plots")))
            }
            Moment::AfterOutput(step) => partial.join(format!("mesh_{step:04}.vtu")).exists(),
        };
        if now {
            break true;
        }
        if start.elapsed() > 4 * duration + Duration::from_secs(10) {
            break false;
        }
    };
    let _ = child.kill(); // SIGKILL on Unix
    let _ = child.wait();
    (partial, caught)
}

/// SIGKILL during a checkpoint write, during an output write and at
/// three moments of the run: the previous checkpoint decodes (length and
/// CRC-32 check), `--restart` from it finishes, and its results equal
/// the uninterrupted run's byte for byte.
#[test]
fn a_killed_coupled_run_restarts_from_its_last_checkpoint_bit_identically() {
    let dir = scratch("sigkill");
    let problem = data("fault_column.toml");
    let problem_text = std::fs::read_to_string(&problem).expect("problem");
    let reference = dir.join("reference");
    let start = Instant::now();
    run_ok(&[
        "couple",
        s(&problem),
        "--out",
        s(&reference),
        "--quiet",
        "--threads",
        "1",
    ]);
    let duration = start.elapsed();

    let moments = [
        Moment::CheckpointWrite,
        Moment::OutputWrite,
        Moment::AfterOutput(1),
        Moment::AfterOutput(2),
        Moment::AfterOutput(3),
    ];
    let mut restarted = 0;
    let mut caught_writes = Vec::new();
    for (k, moment) in moments.into_iter().enumerate() {
        let out = dir.join(format!("killed{k}"));
        let (partial, caught) = kill_at(&problem, &out, moment, duration);
        eprintln!(
            "{moment:?}: caught {caught}, finished {}, checkpoint left {}",
            out.exists(),
            partial
                .join("checkpoint")
                .join(checkpoint::FILE_NAME)
                .exists()
        );
        if caught && !matches!(moment, Moment::AfterOutput(_)) {
            caught_writes.push(format!("{moment:?}"));
        }
        if out.exists() {
            // the run finished before the kill: its result is complete
            assert_same_results(&reference, &out, &problem_text, &format!("{moment:?}"));
            continue;
        }
        let ck = partial.join("checkpoint");
        if !ck.join(checkpoint::FILE_NAME).exists() {
            // killed before the first checkpoint: nothing to restart from
            continue;
        }
        let saved = checkpoint::read(&ck, &problem_text)
            .unwrap_or_else(|e| panic!("{moment:?}: the last checkpoint is damaged: {e}"));
        assert!(saved.step >= 1, "{moment:?}");
        let resumed = dir.join(format!("resumed{k}"));
        run_ok(&[
            "couple",
            s(&problem),
            "--out",
            s(&resumed),
            "--restart",
            s(&ck),
            "--quiet",
            "--threads",
            "1",
        ]);
        assert_same_results(
            &reference,
            &resumed,
            &problem_text,
            &format!("{moment:?} (restart from step {})", saved.step),
        );
        restarted += 1;
    }
    assert!(restarted >= 2, "only {restarted} kills left a checkpoint");
    eprintln!("kills caught during a write: {caught_writes:?}; restarts: {restarted}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `fexdem rve` killed at several moments: the result directory either
/// does not exist (the run was interrupted: only `DIR.partial-<pid>`) or
/// is complete (every final file present and parseable); never a
/// half-written final file under `DIR`.
#[test]
fn a_killed_rve_run_leaves_no_half_written_result() {
    let dir = scratch("rve-kill");
    let config = data("small_rve.toml");
    let reference = dir.join("reference");
    let start = Instant::now();
    run_ok(&["rve", s(&config), "--out", s(&reference), "--quiet"]);
    let duration = start.elapsed();
    let finals = ["stress.json", "state.json", "particles.csv", "history.csv"];
    for f in finals {
        assert!(reference.join(f).exists(), "{f} missing");
    }
    for (k, fraction) in [0.2, 0.5, 0.8, 0.95, 0.99].into_iter().enumerate() {
        let out = dir.join(format!("killed{k}"));
        let mut child = fexdem(&["rve", s(&config), "--out", s(&out), "--quiet"])
            .spawn()
            .expect("spawn");
        std::thread::sleep(duration.mul_f64(fraction));
        let _ = child.kill();
        let _ = child.wait();
        if out.exists() {
            // the rename happened before the kill: it must be complete
            for f in finals {
                assert!(
                    read(&out.join(f)) == read(&reference.join(f)),
                    "kill at {fraction}: {f} differs from the uninterrupted run"
                );
            }
            assert!(
                !has_temporary(&out),
                "kill at {fraction}: temporary file in DIR"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Run a finished problem, damage its checkpoint, try to restart.
fn refused_restart(damage: impl Fn(&mut Vec<u8>), expect: &str, dir: &Path, name: &str) {
    let problem = data("fault_column.toml");
    let source = dir.join("source");
    let ck = source.join("checkpoint").join(checkpoint::FILE_NAME);
    if !ck.exists() {
        run_ok(&[
            "couple",
            s(&problem),
            "--out",
            s(&source),
            "--quiet",
            "--stop-after",
            "1",
        ]);
    }
    let damaged_dir = dir.join(name).join("checkpoint");
    std::fs::create_dir_all(&damaged_dir).expect("dir");
    let mut bytes = read(&ck);
    damage(&mut bytes);
    std::fs::write(damaged_dir.join(checkpoint::FILE_NAME), &bytes).expect("write");
    let out = run(&[
        "couple",
        s(&problem),
        "--out",
        s(&dir.join(format!("{name}-out"))),
        "--restart",
        s(&damaged_dir),
        "--quiet",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{name}: {stderr}");
    assert!(!stderr.contains("panicked"), "{name}: {stderr}");
    assert!(
        stderr.contains(
            &damaged_dir
                .join(checkpoint::FILE_NAME)
                .display()
                .to_string()
        ),
        "{name}: the message does not name the file: {stderr}"
    );
    assert!(
        stderr.contains(expect),
        "{name}: expected '{expect}': {stderr}"
    );
}

fn position(bytes: &[u8], marker: &str) -> usize {
    bytes
        .windows(marker.len())
        .position(|w| w == marker.as_bytes())
        .expect("marker")
        + marker.len()
}

#[test]
fn a_truncated_or_tampered_checkpoint_is_refused_at_restart() {
    let dir = scratch("tampered");
    for (k, keep) in [0.1, 0.5, 0.999].into_iter().enumerate() {
        refused_restart(
            |b| {
                let n = (b.len() as f64 * keep) as usize;
                b.truncate(n.max(200));
            },
            "truncated",
            &dir,
            &format!("truncated{k}"),
        );
    }
    refused_restart(
        |b| b.truncate(40),
        "not a fexdem couple checkpoint",
        &dir,
        "cut-header",
    );
    // one byte inside the base64 state of the first RVE
    refused_restart(
        |b| {
            let at = position(b, "\"rve\":\"") + 1000;
            b[at] = if b[at] == b'A' { b'B' } else { b'A' };
        },
        "checksum mismatch",
        &dir,
        "rve-byte",
    );
    // one digit of the mesh state (the displacement vector)
    refused_restart(
        |b| {
            let from = position(b, "\"u\":[");
            let at = (from..b.len())
                .find(|&k| b[k].is_ascii_digit() && b[k] != b'0')
                .expect("a digit");
            b[at] = if b[at] == b'9' { b'1' } else { b[at] + 1 };
        },
        "checksum mismatch",
        &dir,
        "mesh-number",
    );
    // a checkpoint of another problem
    let other = dir.join("other.toml");
    let text = std::fs::read_to_string(data("fault_column.toml"))
        .expect("problem")
        .replace(
            "../../meshes",
            &format!("{}/meshes", env!("CARGO_MANIFEST_DIR")),
        )
        .replace("small_rve.toml", s(&data("small_rve.toml")))
        .replace("count = 3", "count = 4");
    std::fs::write(&other, text).expect("write");
    let out = run(&[
        "couple",
        s(&other),
        "--out",
        s(&dir.join("other-out")),
        "--restart",
        s(&dir.join("source/checkpoint")),
        "--quiet",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("wrong problem"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_output_directory_under_a_regular_file_is_refused_before_any_simulation() {
    let dir = scratch("enotdir");
    let file = dir.join("a-file");
    std::fs::write(&file, b"not a directory").expect("write");
    let out_dir = file.join("results");
    for args in [
        vec![
            "rve",
            s(&data("small_rve.toml")),
            "--out",
            s(&out_dir),
            "--quiet",
        ],
        vec![
            "couple",
            s(&data("fault_column.toml")),
            "--out",
            s(&out_dir),
            "--quiet",
        ],
    ] {
        let start = Instant::now();
        let out = run(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(s(&file)), "{args:?}: {stderr}");
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "{args:?}: not at start-up"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A 1 MiB tmpfs (needs root and mount(2): skipped with a note
/// otherwise) is too small for the coupled column (two checkpoints of
/// ~250 kB plus 3 output steps of ~200 kB) and for an RVE run (its plots
/// alone are estimated at 1 MiB): both are refused with exit 2 before the
/// first load step / DEM step, naming the directory and the bytes.
#[test]
fn a_file_system_too_small_for_the_run_is_refused_at_start_up() {
    let dir = scratch("tmpfs");
    let mount = dir.join("small");
    std::fs::create_dir_all(&mount).expect("dir");
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=1m", "tmpfs", s(&mount)])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|st| st.success());
    if !mounted {
        eprintln!("skipped: cannot mount a tmpfs here (needs root)");
        return;
    }
    let (problem, config) = (data("fault_column.toml"), data("small_rve.toml"));
    let cases = [vec!["couple", s(&problem)], vec!["rve", s(&config)]];
    let mut failures = Vec::new();
    for (k, case) in cases.iter().enumerate() {
        let out_dir = mount.join(format!("out{k}"));
        let mut args = case.clone();
        args.extend(["--out", s(&out_dir), "--quiet"]);
        let out = run(&args);
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        let ok = out.status.code() == Some(2)
            && stderr.contains("not enough free space")
            && stderr.contains(s(&mount))
            && stderr.contains("bytes free");
        if !ok {
            failures.push(format!("{case:?}: {:?} {stderr}", out.status.code()));
        }
        // nothing of the simulation was written
        let partial_ck = std::fs::read_dir(&mount)
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .any(|e| e.path().join("checkpoint").exists())
            })
            .unwrap_or(false);
        if partial_ck {
            failures.push(format!("{case:?}: a checkpoint was written"));
        }
    }
    let _ = Command::new("umount").arg(&mount).status();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
