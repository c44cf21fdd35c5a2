//! Gauss-point evaluation over MPI (cargo feature `mpi`, src/coupling/mpi.rs)
//! gives the results of the threaded run, bit for bit.
//!
//! Each RVE evaluation depends only on its committed state and its strain
//! increment, and every rank assembles in element order, so splitting the
//! Gauss points over ranks must not change a single bit of the tables, the
//! VTU files or the RVE snapshots (only the CPU-time column of
//! convergence.csv may differ). The test builds the `mpi` binary
//! (`cargo build --release --features mpi` into target/mpi, so the outer
//! `cargo test` is not blocked), runs tests/data/mpi/column.toml (one hex8,
//! 8 Gauss points with 80-sphere RVEs, 2 load steps, the second one cut
//! and retried) threaded and under
//! `mpirun -n 2` and `-n 3` (blocks 4+4 and 2+3+3), and a checkpoint
//! written under `mpirun -n 2`, restarted with 2 and with 3 ranks; and a
//! problem whose RVEs all fail (tests/data/mpi/failing.toml) stops with exit
//! code 3 and the same convergence.csv threaded and under `mpirun -n 2`.
//!
//! Without `mpirun` it is skipped with a message, except when the
//! environment variable `CI` is set (the CI installs Open MPI): then it fails.

mod common_couple;

use common_couple::{assert_same_files, convergence_without_time, read};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A hung MPI job (a collective that one rank never reaches) must fail the
/// test, not block it: every run gets this long.
const RUN_TIMEOUT: Duration = Duration::from_secs(300);
/// The limit for the release build of the `mpi` binary: a whole release
/// build on two cores, which took over 300 s while other builds ran.
const BUILD_TIMEOUT: Duration = Duration::from_secs(1800);

fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn have_mpirun() -> bool {
    Command::new("mpirun")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

fn scratch() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fexdem-mpi-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch directory");
    dir
}

/// Run `command` to completion within its limit ([`BUILD_TIMEOUT`] for
/// the build, [`RUN_TIMEOUT`] otherwise); returns its stderr
/// and asserts success.
fn run(command: Command, what: &str) -> String {
    let (status, text) = run_status(command, what);
    assert!(status.success(), "{what}: {status}\n{text}");
    text
}

/// Run `command` to completion within its limit (see [`run`]): exit status and
/// output (stdout and stderr).
fn run_status(mut command: Command, what: &str) -> (std::process::ExitStatus, String) {
    let log = std::env::temp_dir().join(format!(
        "fexdem-mpi-test-{}-{}.log",
        std::process::id(),
        what.replace(|c: char| !c.is_ascii_alphanumeric(), "_")
    ));
    let file = std::fs::File::create(&log).expect("log file");
    let mut child = command
        .stdout(file.try_clone().expect("log file"))
        .stderr(file)
        .spawn()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait") {
            break status;
        }
        // (a build cannot hang, but it is slow on a busy machine)
        let limit = if what.starts_with("cargo build") {
            BUILD_TIMEOUT
        } else {
            RUN_TIMEOUT
        };
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "{what}: no result after {limit:?} (hung MPI job?); log: {}",
                std::fs::read_to_string(&log).unwrap_or_default()
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    let _ = std::fs::remove_file(&log);
    (status, text)
}

/// The `NAME.partial-<pid>` directory a failed run into `dir/NAME` left.
fn partial_dir(dir: &Path, name: &str) -> PathBuf {
    std::fs::read_dir(dir)
        .expect("scratch directory")
        .flatten()
        .map(|e| e.path())
        .find(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(&format!("{name}.partial-")))
        })
        .unwrap_or_else(|| panic!("no {name}.partial-* in {}", dir.display()))
}

/// `cargo build --release --features mpi` into target/mpi; the binary.
fn build_mpi_binary() -> PathBuf {
    let target = manifest_dir().join("target/mpi");
    let cargo = option_env!("CARGO").unwrap_or("cargo");
    let mut build = Command::new(cargo);
    build
        .args(["build", "--release", "--features", "mpi", "--bin", "fexdem"])
        .current_dir(manifest_dir())
        .env("CARGO_TARGET_DIR", &target)
        // no debug info: half the link time and disk of the release profile's
        .env("CARGO_PROFILE_RELEASE_DEBUG", "false");
    let start = Instant::now();
    run(build, "cargo build --release --features mpi");
    eprintln!(
        "coupling_mpi: built the mpi binary in {:.0} s",
        start.elapsed().as_secs_f64()
    );
    target.join("release/fexdem")
}

fn mpirun(ranks: usize, binary: &Path, args: &[&str]) -> Command {
    let mut c = Command::new("mpirun");
    // Open MPI's shared-memory single-copy (CMA) needs ptrace rights that
    // containers often lack; the copy-in/copy-out path works everywhere
    c.env("OMPI_MCA_btl_vader_single_copy_mechanism", "none");
    c.args(["--allow-run-as-root", "--oversubscribe", "-n"])
        .arg(ranks.to_string())
        .arg(binary)
        .args(args);
    c
}

fn fexdem(binary: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(binary);
    c.args(args);
    c
}

/// The payload of `checkpoint.json` (format 2: header, `payload_bytes`,
/// `crc32`, `payload`) without its convergence rows, whose last column is
/// the measured RVE time; the length and checksum of the file depend on
/// those rows too, so the header is left out with them.
fn checkpoint_without_time(dir: &Path) -> serde_json::Value {
    let text = read(&dir.join("checkpoint/checkpoint.json"));
    let mut ck: serde_json::Value = serde_json::from_slice(&text).expect("checkpoint JSON");
    let mut payload = ck
        .as_object_mut()
        .expect("checkpoint object")
        .remove("payload")
        .expect("a format-2 checkpoint has a payload");
    payload
        .as_object_mut()
        .expect("payload object")
        .remove("convergence")
        .expect("the payload keeps the convergence rows");
    payload
}

fn assert_same_results(reference: &Path, other: &Path, what: &str) {
    assert!(
        convergence_without_time(reference).len() > 2,
        "convergence.csv has no iterations"
    );
    assert_same_files(
        reference,
        other,
        &[
            "load_displacement.csv",
            "stress_strain.csv",
            "mesh.pvd",
            "mesh_0001.vtu",
            "mesh_0002.vtu",
            "rve_0000_0002.vtp",
            "rve_0007_0000.vtp",
            "rve_0007_0002.vtp",
        ],
        what,
    );
}

fn scratch_dirs_of_other_ranks() -> Vec<PathBuf> {
    std::fs::read_dir(std::env::temp_dir())
        .map(|d| {
            d.flatten()
                .map(|e| e.path())
                .filter(|p| {
                    p.file_name()
                        .is_some_and(|n| n.to_string_lossy().starts_with("fexdem-couple-rank"))
                })
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn mpi_ranks_give_the_threaded_results_bit_for_bit() {
    if !have_mpirun() {
        if std::env::var_os("CI").is_some() {
            panic!(
                "mpirun not found, and CI is set: .ci/run installs openmpi-bin and libopenmpi-dev"
            );
        }
        eprintln!(
            "coupling_mpi: SKIPPED: mpirun not found (install openmpi-bin, libopenmpi-dev and libclang-dev to run this test)"
        );
        return;
    }
    let start = Instant::now();
    let binary = build_mpi_binary();
    let dir = scratch();
    let problem = manifest_dir().join("tests/data/mpi/column.toml");
    let p = problem.to_str().expect("path");
    let out = |name: &str| dir.join(name).to_str().expect("path").to_owned();
    let scratch_before = scratch_dirs_of_other_ranks();

    // the reference: the default (threaded) build, two threads
    let threaded = out("threaded");
    run(
        fexdem(
            Path::new(env!("CARGO_BIN_EXE_fexdem")),
            &["couple", p, "--out", &threaded, "--threads", "2", "--quiet"],
        ),
        "threaded run",
    );

    // step 2 is cut once (max_iterations = 2): the comparison covers the
    // revert of every RVE and the retry
    let rows = convergence_without_time(Path::new(&threaded));
    assert!(
        rows.iter().any(|r| r.contains("no convergence")),
        "the test problem no longer cuts a step: {rows:?}"
    );

    // two ranks (Gauss points 0-3 | 4-7), one thread each; the log header
    // names the rank count
    let two = out("two");
    let log = run(
        mpirun(2, &binary, &["couple", p, "--out", &two, "--threads", "1"]),
        "mpirun -n 2",
    );
    assert!(
        log.contains("(MPI: 2 ranks)"),
        "the log header does not name the rank count:\n{log}"
    );
    assert_same_results(Path::new(&threaded), Path::new(&two), "mpirun -n 2");
    assert_eq!(
        checkpoint_without_time(Path::new(&threaded)),
        checkpoint_without_time(Path::new(&two)),
        "mpirun -n 2: the checkpoint (every RVE state) differs from the threaded run"
    );

    // three ranks: uneven blocks 0-1 | 2-4 | 5-7
    let three = out("three");
    run(
        mpirun(3, &binary, &["couple", p, "--out", &three, "--quiet"]),
        "mpirun -n 3",
    );
    assert_same_results(Path::new(&threaded), Path::new(&three), "mpirun -n 3");

    // checkpoint after step 1 under MPI, restart under MPI
    let first = out("first");
    run(
        mpirun(
            2,
            &binary,
            &["couple", p, "--out", &first, "--stop-after", "1", "--quiet"],
        ),
        "mpirun -n 2 --stop-after 1",
    );
    let checkpoint = dir.join("first/checkpoint");
    assert!(checkpoint.join("checkpoint.json").exists());
    let resumed = out("resumed");
    run(
        mpirun(
            2,
            &binary,
            &[
                "couple",
                p,
                "--out",
                &resumed,
                "--restart",
                checkpoint.to_str().expect("path"),
                "--quiet",
            ],
        ),
        "mpirun -n 2 --restart",
    );
    assert_same_results(
        Path::new(&threaded),
        Path::new(&resumed),
        "mpirun -n 2, stopped after step 1 and restarted",
    );

    // the checkpoint is complete (rank 0 gathered every RVE): it does not
    // depend on the rank count that wrote it
    let resumed_three = out("resumed_three");
    run(
        mpirun(
            3,
            &binary,
            &[
                "couple",
                p,
                "--out",
                &resumed_three,
                "--restart",
                checkpoint.to_str().expect("path"),
                "--quiet",
            ],
        ),
        "mpirun -n 3 --restart (checkpoint of -n 2)",
    );
    assert_same_results(
        Path::new(&threaded),
        Path::new(&resumed_three),
        "checkpoint of mpirun -n 2 restarted with -n 3",
    );

    // RVE failures: every attempt fails on every Gauss point, the step is
    // cut twice, exit code 3, as in the threaded run; the failures of rank
    // 0's points reach rank 1 with their messages (same convergence.csv)
    let failing = manifest_dir().join("tests/data/mpi/failing.toml");
    let f = failing.to_str().expect("path");
    let (status, threaded_log) = run_status(
        fexdem(
            Path::new(env!("CARGO_BIN_EXE_fexdem")),
            &["couple", f, "--out", &out("fail_threaded"), "--quiet"],
        ),
        "threaded run of the failing problem",
    );
    assert_eq!(
        status.code(),
        Some(3),
        "threaded failing run: {threaded_log}"
    );
    let (status, mpi_log) = run_status(
        mpirun(
            2,
            &binary,
            &["couple", f, "--out", &out("fail_mpi"), "--quiet"],
        ),
        "mpirun -n 2 of the failing problem",
    );
    assert_eq!(status.code(), Some(3), "mpirun -n 2 failing run: {mpi_log}");
    assert!(
        mpi_log.contains("overlap") && threaded_log.contains("overlap"),
        "the failure does not name its cause:\n{threaded_log}\n{mpi_log}"
    );
    let rows = convergence_without_time(&partial_dir(&dir, "fail_threaded"));
    assert!(rows.iter().filter(|r| r.contains("overlap")).count() >= 3);
    assert_eq!(
        rows,
        convergence_without_time(&partial_dir(&dir, "fail_mpi")),
        "failing problem: convergence.csv of mpirun -n 2 differs"
    );

    // the other ranks wrote only into their scratch directories, removed
    let left: Vec<_> = scratch_dirs_of_other_ranks()
        .into_iter()
        .filter(|d| !scratch_before.contains(d))
        .collect();
    assert!(left.is_empty(), "scratch directories left behind: {left:?}");
    eprintln!(
        "coupling_mpi: {:.0} s in all (build included)",
        start.elapsed().as_secs_f64()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
