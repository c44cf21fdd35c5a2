//! CSV tables, packing input, atomic files and output directories, progress.

use fexdem::io::atomic::{prepare_output_dir, write_atomic};
use fexdem::io::csv::{format_f64, CsvWriter, Field};
use fexdem::io::json::{read_json, write_json, MAX_JSON_BYTES};
use fexdem::io::packing_csv::{parse_packing, read_packing};
use fexdem::io::progress::Progress;
use fexdem::io::IoError;
use proptest::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};

fn scratch_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("io_files-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .expect("read dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

proptest! {
    /// Full precision: the text of any f64 parses back to the same bits
    /// (NaN to a NaN).
    #[test]
    fn f64_text_round_trips_exactly(bits in any::<u64>()) {
        let x = f64::from_bits(bits);
        let back: f64 = format_f64(x).parse().expect("parsable");
        if x.is_nan() {
            prop_assert!(back.is_nan());
        } else {
            prop_assert_eq!(back.to_bits(), x.to_bits());
        }
    }
}

#[test]
fn f64_text_is_plain_for_moderate_and_scientific_for_extreme_values() {
    assert_eq!(format_f64(0.25), "0.25");
    assert_eq!(format_f64(-1e5), "-100000");
    assert_eq!(format_f64(5e-7), "5e-7");
    assert_eq!(format_f64(1e300), "1e300");
    assert_eq!(format_f64(0.0), "0");
}

#[test]
fn csv_writer_writes_header_and_rows_and_refuses_wrong_widths() {
    let dir = scratch_dir("csv");
    let path = dir.join("history.csv");
    let mut csv = CsvWriter::create(&path, &["step", "time", "partner", "fn"]).expect("create");
    csv.write_fields(&[
        Field::Int(10),
        Field::F64(5e-6),
        Field::Str("wall:3"),
        Field::F64(-0.1),
    ])
    .expect("mixed row");
    csv.write_row(&[11.0, 5.5e-6, 2.0, 1.0 / 3.0])
        .expect("number row");
    let err = csv.write_row(&[1.0, 2.0]).expect_err("too short");
    assert!(err.to_string().contains("4 columns"), "{err}");
    drop(csv);
    let text = std::fs::read_to_string(&path).expect("read");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "step,time,partner,fn");
    assert_eq!(lines[1], "10,5e-6,wall:3,-0.1");
    let third: f64 = lines[2]
        .split(',')
        .nth(3)
        .expect("4 fields")
        .parse()
        .expect("f64");
    assert_eq!(third, 1.0 / 3.0, "full precision");
    assert_eq!(lines.len(), 3, "the refused row was not written");
}

#[test]
fn packing_csv_spheres_and_ellipsoids() {
    let dir = scratch_dir("packing");
    let spheres = dir.join("spheres.csv");
    std::fs::write(
        &spheres,
        "# settled packing\n\nx,y,z,r\n0,0,0.001,0.001\n# comment\n0.002, 0, 0.001 ,1.5e-3\n",
    )
    .expect("write");
    let rows = read_packing(&spheres, 0).expect("spheres");
    assert_eq!(rows.len(), 2);
    assert!(rows.iter().all(|r| r.semi_axes.is_none()));
    assert_eq!(rows[1].seed.position.x, 0.002);
    assert_eq!(rows[1].seed.radius, 1.5e-3);

    // A non-unit quaternion (2, 0, 0, 2) is the 90° turn about x.
    let text = "x,y,z,r,a,b,c,qw,qx,qy,qz\n\
                0,0,0,0,1e-3,8e-4,6e-4,2,2,0,0\n\
                0,0,0,1e-3,1e-3,1e-3,1e-3,1,0,0,0\n";
    let rows = parse_packing(text, "e.csv", 0).expect("ellipsoids");
    assert!(rows[0].semi_axes.is_some() && rows[1].semi_axes.is_none());
    let q = rows[0].seed.orientation;
    assert!((q.norm() - 1.0).abs() < 1e-15);
    // Body y axis turned 90° about x lies along global z.
    let y_body = q * nalgebra::Vector3::y();
    assert!((y_body - nalgebra::Vector3::z()).norm() < 1e-15);
}

/// The error must name the file and line and say what was expected.
fn assert_packing_error(text: &str, line: usize, expected: &str) {
    let err = parse_packing(text, "pack.csv", 0).expect_err("invalid packing");
    let message = err.to_string();
    assert_eq!(err.exit_code(), 2, "{message}");
    assert!(
        message.contains(&format!("pack.csv: line {line}:")),
        "{message:?} should name pack.csv, line {line}"
    );
    assert!(
        message.contains(expected),
        "{message:?} should mention {expected:?}"
    );
}

#[test]
fn packing_csv_errors_name_file_line_and_expectation() {
    assert_packing_error("x,y,r\n", 1, "must name the columns x, y, z and r");
    assert_packing_error(
        "x,y,z,r\n1,2,3\n",
        2,
        "expected 4 columns as in the header, got 3",
    );
    assert_packing_error(
        "x,y,z,r\n1,2,3,4,5\n",
        2,
        "expected 4 columns as in the header, got 5",
    );
    assert_packing_error(
        "# c\nx,y,z,r\n1,2,3,0.1\n1,two,3,0.1\n",
        4,
        "column 2: expected a finite number, got `two`",
    );
    assert_packing_error("x,y,z,r\n1,2,3,-0.1\n", 2, "radius must be positive");
    assert_packing_error("x,y,z,r\n1,2,3,nan\n", 2, "finite");
    assert_packing_error("x,y,z,r\n1,2,3,0\n", 2, "no a,b,c,qw,qx,qy,qz columns");
    assert_packing_error(
        "x,y,z,r,a,b,c,qw,qx,qy,qz\n0,0,0,0,1,1,-1,1,0,0,0\n",
        2,
        "semi-axes",
    );
    assert_packing_error(
        "x,y,z,r,a,b,c,qw,qx,qy,qz\n0,0,0,0,1,1,1,0,0,0,0\n",
        2,
        "quaternion",
    );
    let empty = parse_packing("# nothing\n", "pack.csv", 0).expect_err("empty");
    assert!(
        empty.to_string().contains("pack.csv: no particles"),
        "{empty}"
    );
}

#[test]
fn packing_csv_missing_file_is_bad_input() {
    let dir = scratch_dir("cap");
    let missing = dir.join("missing.csv");
    let err = read_packing(&missing, 0).expect_err("missing");
    assert!(err.to_string().contains("missing.csv"), "{err}");
    assert_eq!(err.exit_code(), 2);
}

#[test]
fn atomic_file_replaces_whole_or_not_at_all() {
    let dir = scratch_dir("atomic");
    let path = dir.join("state.json");
    write_atomic(&path, |w| w.write_all(b"old")).expect("first write");
    let failed = write_atomic(&path, |w| {
        w.write_all(b"half-")?;
        Err(std::io::Error::other("simulated crash"))
    });
    assert!(failed.is_err());
    assert_eq!(
        std::fs::read(&path).expect("read"),
        b"old",
        "old content kept"
    );
    write_atomic(&path, |w| w.write_all(b"new")).expect("second write");
    assert_eq!(std::fs::read(&path).expect("read"), b"new");
    assert_eq!(entries(&dir), vec!["state.json"], "no temporary file left");
}

#[test]
fn output_dir_appears_only_when_finished_and_replaces_the_old_run() {
    let root = scratch_dir("outdir");
    let target = root.join("runs").join("triaxial");
    let first = prepare_output_dir(&target).expect("prepare");
    assert!(!target.exists(), "DIR must not exist before finish");
    assert!(first.path().is_dir());
    std::fs::write(first.path().join("stress.json"), "{}").expect("write");
    first.finish().expect("finish");
    assert_eq!(entries(&target), vec!["stress.json"]);

    // A second run that is interrupted leaves the first result intact and a
    // clearly partial directory.
    let interrupted = prepare_output_dir(&target).expect("prepare again");
    std::fs::write(interrupted.path().join("history.csv"), "step\n").expect("write");
    let partial = interrupted.path().to_path_buf();
    drop(interrupted);
    assert_eq!(entries(&target), vec!["stress.json"]);
    assert!(partial.to_string_lossy().contains(".partial-"));

    // A finished run replaces the old one completely.
    let third = prepare_output_dir(&target).expect("prepare third");
    std::fs::write(third.path().join("history.csv"), "step\n").expect("write");
    third.finish().expect("finish third");
    assert_eq!(entries(&target), vec!["history.csv"]);
    let names = entries(&root.join("runs"));
    assert!(
        names.iter().all(|n| !n.contains(".old-")),
        "old run removed: {names:?}"
    );
}

#[test]
fn output_dir_under_a_file_is_refused_at_start_up() {
    let root = scratch_dir("unwritable");
    let file = root.join("not_a_dir");
    std::fs::write(&file, "x").expect("write");
    let err = prepare_output_dir(&file.join("out")).expect_err("parent is a file");
    assert!(err.to_string().contains("not_a_dir"), "{err}");
    let err = prepare_output_dir(&file).expect_err("target is a file");
    assert!(err.to_string().contains("is a file"), "{err}");
}

#[test]
fn quiet_progress_is_hidden_and_counts() {
    let bar = Progress::new(100, "deposit", true);
    assert!(bar.is_hidden());
    bar.inc(30);
    bar.inc(12);
    assert_eq!(bar.position(), 42);
    bar.warn("dt is 0.9 of the stability limit");
    bar.finish();
}

#[test]
fn json_round_trips_and_truncation_is_reported_with_its_line() {
    let dir = scratch_dir("json");
    let path = dir.join("stress.json");
    let value = serde_json::json!({
        "time": 5e-7,
        "stress": {"bagi": {"tensor": [[-1e5, 0.0, 0.0], [0.0, -1e5, 0.0], [0.0, 0.0, -2e5]], "rai": null}},
        "walls": [{"id": 0, "force": [0.0, 0.0, 12.5]}]
    });
    write_json(&path, &value).expect("write json");
    let back: serde_json::Value = read_json(&path, MAX_JSON_BYTES).expect("read json");
    assert_eq!(back, value);
    assert_eq!(entries(&dir), vec!["stress.json"], "no temporary file left");

    // Cut the file in the middle of line 4: the error names file and line,
    // and says what went wrong.
    let text = std::fs::read_to_string(&path).expect("read");
    let cut: String = text.lines().take(4).collect::<Vec<_>>().join("\n");
    std::fs::write(&path, &cut).expect("truncate");
    let err = read_json::<serde_json::Value>(&path, MAX_JSON_BYTES).expect_err("truncated");
    let message = err.to_string();
    assert!(matches!(err, IoError::Parse { line: 4, .. }), "{message}");
    assert!(
        message.contains("stress.json:4:") && message.contains("EOF"),
        "{message}"
    );
    let err = read_json::<serde_json::Value>(&path, 10).expect_err("cap");
    assert!(matches!(err, IoError::TooLarge { .. }), "{err}");
}

#[test]
fn input_errors_map_to_exit_code_2_and_output_errors_to_1() {
    use fexdem::error::FexdemError;
    let parse = parse_packing("x,y,z,r\n1,2\n", "p.csv", 0).expect_err("bad row");
    assert_eq!(parse.exit_code(), 2);
    let missing = read_packing(Path::new("/nonexistent/p.csv"), 0).expect_err("missing");
    assert_eq!(missing.exit_code(), 2);
    let unwritable = write_atomic(Path::new("/nonexistent/dir/out.json"), |_| Ok(()))
        .expect_err("no such directory");
    assert_eq!(FexdemError::from(unwritable).exit_code(), 1);
}
