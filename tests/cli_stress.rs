//! `fexdem stress STATE.json|DIR [--region ...] [--json]` on real runs, and
//! the check of damaged run directories (truncated, deleted, flipped).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

fn fexdem(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_fexdem"))
        .args(args)
        .output()
        .expect("run");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The §5.1 matrix (case 1) run to rest, once per test binary.
fn matrix_state() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fexdem-cli-stress-{}", std::process::id()));
    let out = dir.join("out");
    if !out.join("state.json").exists() {
        let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("rve/matrix/case1_100.toml");
        let (code, _, err) = fexdem(&[
            "rve",
            config.to_str().expect("path"),
            "--out",
            out.to_str().expect("path"),
            "--quiet",
        ]);
        assert_eq!(code, 0, "{err}");
    }
    out.join("state.json")
}

/// `--json` prints the stress.json layout; for the matrix at rest Bagi is
/// −F/(4r²) = −500 Pa in x and y (see tests/stress_engine.rs), and the
/// printed report equals the run's own stress.json.
#[test]
fn json_report_of_a_saved_state_matches_the_run() {
    let state = matrix_state();
    let (code, stdout, err) = fexdem(&["stress", state.to_str().expect("path"), "--json"]);
    assert_eq!(code, 0, "{err}");
    let report: serde_json::Value = serde_json::from_str(&stdout).expect("json");
    let run: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(state.with_file_name("stress.json")).expect("stress.json"),
    )
    .expect("json");
    assert_eq!(report, run);
    let xx = report["stress"]["bagi"]["tensor"][0][0]
        .as_f64()
        .expect("number");
    assert!((xx + 500.0).abs() < 500.0 * 3e-5, "bagi xx {xx}");
    let (code, table, _) = fexdem(&["stress", state.to_str().expect("path")]);
    assert_eq!(code, 0);
    for key in [
        "weber",
        "bagi",
        "nicot_modified",
        "static_equivalence",
        "moments",
    ] {
        assert!(table.contains(key), "the table lists {key}");
    }
}

/// A region cut through the matrix (L = 100 mm): the 6×6 spheres whose
/// centres lie in [20, 80] mm carry the same uniform stress, so Bagi over
/// the region — the cut contacts as external contacts, V the region's
/// volume 60 × 60 × 10 mm³ — equals the whole specimen's −500 Pa, up to the
/// overlap shift of the contact points (3e-5).
#[test]
fn a_region_of_a_uniform_specimen_has_the_same_stress() {
    let state = matrix_state();
    let (code, stdout, err) = fexdem(&[
        "stress",
        state.to_str().expect("path"),
        "--json",
        "--region",
        "0.02,0.02,0.0,0.08,0.08,0.01",
    ]);
    assert_eq!(code, 0, "{err}");
    let report: serde_json::Value = serde_json::from_str(&stdout).expect("json");
    let volume = report["volume"].as_f64().expect("volume");
    assert!((volume - 0.06 * 0.06 * 0.01).abs() < 1e-12, "V = {volume}");
    for k in 0..2 {
        let s = report["stress"]["bagi"]["tensor"][k][k]
            .as_f64()
            .expect("number");
        assert!(
            (s + 500.0).abs() < 500.0 * 3e-5,
            "bagi[{k}{k}] over the region = {s}"
        );
    }
}

#[test]
fn bad_states_and_regions_give_exit_2() {
    let state = matrix_state();
    let broken = state.with_file_name("broken.json");
    let text = std::fs::read_to_string(&state).expect("state");
    std::fs::write(&broken, &text[..text.len() / 2]).expect("write");
    let (code, _, err) = fexdem(&["stress", broken.to_str().expect("path")]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("broken.json"), "{err}");
    let (code, _, err) = fexdem(&[
        "stress",
        state.to_str().expect("path"),
        "--region",
        "0.1,0.1,0.1,0.0,0.0,0.0",
    ]);
    assert_eq!(code, 2, "{err}");
    let (code, _, err) = fexdem(&["stress", state.to_str().expect("path"), "--region", "1,2,3"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("six numbers"), "{err}");
}

/// A short run of the §5.1 matrix with VTK output (3,000 steps, a frame
/// every 1,000: 4 history rows, 3 series of 4 files), once per test binary.
fn vtk_run() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir =
            std::env::temp_dir().join(format!("fexdem-cli-stress-vtk-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch");
        let matrix = Path::new(env!("CARGO_MANIFEST_DIR")).join("rve/matrix/case1_100.toml");
        let text = std::fs::read_to_string(matrix)
            .expect("matrix config")
            .replace("steps = 60000", "steps = 3000");
        let config = dir.join("matrix_vtk.toml");
        std::fs::write(&config, format!("{text}\n[output]\nvtk = true\n")).expect("write config");
        let out = dir.join("run");
        let (code, _, err) = fexdem(&[
            "rve",
            config.to_str().expect("path"),
            "--out",
            out.to_str().expect("path"),
            "--quiet",
        ]);
        assert_eq!(code, 0, "{err}");
        out
    })
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for entry in std::fs::read_dir(from).expect("read_dir").flatten() {
        let target = to.join(entry.file_name());
        if entry.path().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), &target).expect("copy");
        }
    }
}

/// A private copy of the run directory to damage, `.../NAME/run`.
fn damaged_copy(name: &str) -> PathBuf {
    let root = vtk_run().parent().expect("parent").join(name);
    let _ = std::fs::remove_dir_all(&root);
    let copy = root.join("run");
    copy_dir(vtk_run(), &copy);
    copy
}

fn stress_dir(dir: &Path) -> (i32, String, String) {
    fexdem(&["stress", dir.to_str().expect("path"), "--json"])
}

/// Exit 2 with a message that names `file` and contains `what`.
#[track_caller]
fn assert_rejected(dir: &Path, file: &str, what: &str) {
    let (code, stdout, err) = stress_dir(dir);
    assert_eq!(code, 2, "exit code; stderr: {err}");
    assert!(stdout.is_empty(), "no report on a damaged directory");
    assert!(err.contains(file), "names {file}: {err}");
    assert!(err.contains(what), "says {what:?}: {err}");
}

fn cut_file(path: &Path, keep: impl FnOnce(usize) -> usize) {
    let bytes = std::fs::read(path).expect("read");
    let n = keep(bytes.len());
    std::fs::write(path, &bytes[..n]).expect("write");
}

/// The first particles_*.vtp the collection lists.
fn first_particles_vtp(dir: &Path) -> PathBuf {
    dir.join("vtk/particles_00000.vtp")
}

/// A complete directory passes, and its report is the report of its
/// state.json; the check counted what the run wrote (4 rows: steps 0, 1000,
/// 2000, 3000; 3 collections × 4 frames).
#[test]
fn a_complete_run_directory_is_checked_and_reported_like_its_state() {
    let dir = vtk_run();
    let (code, from_dir, err) = stress_dir(dir);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("4 history rows, 12 VTK files in 3 collections"),
        "{err}"
    );
    let (code, from_state, _) = fexdem(&[
        "stress",
        dir.join("state.json").to_str().expect("path"),
        "--json",
    ]);
    assert_eq!(code, 0);
    assert_eq!(from_dir, from_state);
}

#[test]
fn a_truncated_history_is_detected() {
    let dir = damaged_copy("history_cut");
    cut_file(&dir.join("history.csv"), |n| n - 7);
    assert_rejected(&dir, "history.csv", "truncated");
}

#[test]
fn a_history_row_with_a_missing_field_is_detected() {
    let dir = damaged_copy("history_field");
    let path = dir.join("history.csv");
    let text = std::fs::read_to_string(&path).expect("read");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let cut = lines[2].rfind(',').expect("a comma");
    lines[2].truncate(cut);
    std::fs::write(&path, lines.join("\n") + "\n").expect("write");
    assert_rejected(&dir, "history.csv", "line 3 has");
}

#[test]
fn a_truncated_or_foreign_stress_json_is_detected() {
    let dir = damaged_copy("stress_cut");
    cut_file(&dir.join("stress.json"), |n| n / 2);
    assert_rejected(&dir, "stress.json", "not valid JSON");

    let dir = damaged_copy("stress_step");
    let path = dir.join("stress.json");
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("read")).expect("json");
    json["step"] = serde_json::json!(1000);
    std::fs::write(&path, json.to_string()).expect("write");
    assert_rejected(&dir, "stress.json", "`step` is 1000");
}

#[test]
fn a_missing_or_flipped_state_json_is_detected() {
    let dir = damaged_copy("state_missing");
    std::fs::remove_file(dir.join("state.json")).expect("rm");
    assert_rejected(&dir, "state.json", "missing");

    let dir = damaged_copy("state_flip");
    let path = dir.join("state.json");
    let mut bytes = std::fs::read(&path).expect("read");
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0xFF; // any ASCII byte becomes a non-UTF-8 byte
    std::fs::write(&path, bytes).expect("write");
    assert_rejected(&dir, "state.json", "not UTF-8");
}

#[test]
fn a_deleted_vtk_file_is_detected() {
    let dir = damaged_copy("vtk_deleted");
    std::fs::remove_file(dir.join("vtk/contacts_00002.vtp")).expect("rm");
    assert_rejected(&dir, "contacts.pvd", "contacts_00002.vtp");
}

#[test]
fn a_truncated_vtk_file_is_detected() {
    let dir = damaged_copy("vtk_cut");
    let path = first_particles_vtp(&dir);
    cut_file(&path, |n| n - 100);
    assert_rejected(&dir, "particles_00000.vtp", "truncated");

    let dir = damaged_copy("pvd_cut");
    cut_file(&dir.join("vtk/walls.pvd"), |n| n - 20);
    assert_rejected(&dir, "walls.pvd", "not a complete VTK Collection");
}

/// Flipping the bytes of the first appended block's UInt64 length (just
/// after the `_`) makes it disagree with NumberOfPoints × components × 8.
#[test]
fn a_flipped_appended_length_is_detected() {
    let dir = damaged_copy("vtk_flip");
    let path = first_particles_vtp(&dir);
    let mut bytes = std::fs::read(&path).expect("read");
    let marker = b"<AppendedData encoding=\"raw\">";
    let at = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .expect("appended section");
    let underscore = at + bytes[at..].iter().position(|&b| b == b'_').expect("_");
    bytes[underscore + 1] ^= 0x10; // the low byte of the first block's length
    std::fs::write(&path, bytes).expect("write");
    assert_rejected(&dir, "particles_00000.vtp", "its header implies");
}

/// A run killed before its rename leaves `DIR.partial-<pid>`: asking for
/// DIR or for the partial directory says it is an interrupted run; a good
/// DIR next to a partial one is evaluated with a warning.
#[test]
fn interrupted_runs_are_reported() {
    let dir = damaged_copy("interrupted");
    let partial = dir.with_file_name("run.partial-12345");
    std::fs::rename(&dir, &partial).expect("rename");
    assert_rejected(&dir, "run.partial-12345", "interrupted run");
    assert_rejected(&partial, "run.partial-12345", "interrupted run");
    copy_dir(vtk_run(), &dir);
    let (code, _, err) = stress_dir(&dir);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning") && err.contains("run.partial-12345"),
        "{err}"
    );
}

/// A `fexdem couple` directory is not an RVE run: the message says so.
#[test]
fn a_couple_directory_is_named_as_such() {
    let dir = vtk_run().parent().expect("parent").join("couple");
    let _ = std::fs::remove_dir_all(&dir);
    let (code, _, err) = fexdem(&["couple", "--out", dir.to_str().expect("path"), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert_rejected(&dir, "couple", "a `fexdem couple` directory");
}
