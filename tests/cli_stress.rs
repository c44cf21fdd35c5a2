//! `fexdem stress STATE.json [--region ...] [--json]` on a real run.

use std::path::{Path, PathBuf};
use std::process::Command;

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
