//! Start-up checks of an output directory, shared by `fexdem couple` and
//! `fexdem rve`: before hours of simulation, make sure the results can be
//! written at all and that the file system has room for them.
//!
//! * [`probe_writable`] — the directory can be created, and a probe file
//!   written, flushed to the device (`fsync`) and removed. An output path
//!   under a regular file (ENOTDIR), a read-only mount or a full disk
//!   fail here, naming the directory.
//! * [`free_bytes`] — the bytes available to this user on the file system
//!   of a directory (`statvfs(3)`: `f_bavail × f_frsize`).
//! * [`start`] — [`prepare_output_dir`] with its errors as bad input.
//! * [`ensure_free_space`] — refuses (exit code 2, bad input: the chosen
//!   destination cannot hold the run) when the free bytes are below an
//!   estimate of what the run will write ([`RunSizeEstimate`]), naming the
//!   directory, the bytes needed and the bytes free.

use super::atomic::{prepare_output_dir, OutputDir};
use super::error::{IoError, Result};
use std::fs::{self, File};
use std::io::Write;
use std::path::Path;

/// Create `dir` (and its parents) and write, `fsync` and remove a probe
/// file in it.
pub fn probe_writable(dir: &Path) -> Result<()> {
    fs::create_dir_all(dir).map_err(|e| IoError::os("cannot create output directory", dir, e))?;
    let probe = dir.join(".fexdem-write-probe");
    let written = File::create(&probe).and_then(|mut f| {
        f.write_all(b"fexdem output-directory probe\n")?;
        f.sync_all()
    });
    if let Err(e) = written {
        let _ = fs::remove_file(&probe);
        return Err(IoError::os("output directory is not writable:", dir, e));
    }
    fs::remove_file(&probe).map_err(|e| IoError::os("cannot remove the probe file", &probe, e))
}

/// Bytes available to an unprivileged writer on the file system holding
/// `dir` (`f_bavail × f_frsize` of `statvfs(3)`).
pub fn free_bytes(dir: &Path) -> Result<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c_path = std::ffi::CString::new(dir.as_os_str().as_bytes())
        .map_err(|_| IoError::invalid(dir, "output directory name contains a NUL byte"))?;
    let mut stats = std::mem::MaybeUninit::<libc::statvfs>::uninit();
    // SAFETY: `c_path` is a valid NUL-terminated string and `stats` points
    // to writable memory of the right type; statvfs fills it on success.
    let rc = unsafe { libc::statvfs(c_path.as_ptr(), stats.as_mut_ptr()) };
    if rc != 0 {
        return Err(IoError::os(
            "cannot query the free space of",
            dir,
            std::io::Error::last_os_error(),
        ));
    }
    // SAFETY: statvfs returned 0, so the struct is initialised.
    let stats = unsafe { stats.assume_init() };
    // the field types differ between platforms (u32 or u64)
    #[allow(clippy::unnecessary_cast)]
    Ok((stats.f_bavail as u64).saturating_mul(stats.f_frsize as u64))
}

/// What a run will write, in bytes, from measured or counted sizes.
///
/// `needed = 2 × checkpoint + outputs × per_output + rows × per_row + final_files`:
/// an atomic checkpoint briefly exists twice (the previous one and its
/// temporary successor); every output step writes files of the size of
/// one already written (or estimated per particle); table rows are small
/// and counted with a generous row length.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RunSizeEstimate {
    /// Bytes of one checkpoint (0 when the run writes none).
    pub checkpoint: u64,
    /// Output steps still to be written.
    pub outputs: u64,
    /// Bytes written per output step.
    pub per_output: u64,
    /// Table rows still to be written (CSV rows of every table).
    pub rows: u64,
    /// Bytes per table row.
    pub per_row: u64,
    /// Files written once at the end (final state, plots).
    pub final_files: u64,
}

impl RunSizeEstimate {
    /// The terms of [`needed`](Self::needed), for messages.
    pub fn describe(&self) -> String {
        format!(
            "2 x checkpoint of {} B + {} output steps x {} B + {} table rows x {} B + final files {} B",
            self.checkpoint, self.outputs, self.per_output, self.rows, self.per_row, self.final_files
        )
    }

    /// The bytes the run needs (saturating: a huge estimate stays huge).
    pub fn needed(&self) -> u64 {
        self.checkpoint
            .saturating_mul(2)
            .saturating_add(self.outputs.saturating_mul(self.per_output))
            .saturating_add(self.rows.saturating_mul(self.per_row))
            .saturating_add(self.final_files)
    }
}

/// Why [`ensure_free_space`] refused.
#[derive(Debug, thiserror::Error)]
pub enum SpaceError {
    /// `statvfs` failed on the directory.
    #[error(transparent)]
    Query(#[from] IoError),
    /// Not enough room for the estimated output.
    #[error("{}: not enough free space for this run: it will write about {needed} bytes ({estimate}), the file system has {free} bytes free; free some space or choose another --out", .path.display())]
    NoSpace {
        path: std::path::PathBuf,
        needed: u64,
        free: u64,
        estimate: String,
    },
}

impl From<SpaceError> for crate::error::FexdemError {
    fn from(e: SpaceError) -> Self {
        Self::BadInput(e.to_string())
    }
}

/// Refuse a run whose estimated output does not fit in the free space of
/// `dir`, naming the directory, the bytes needed (and how they were
/// estimated) and the bytes free.
pub fn ensure_free_space(
    dir: &Path,
    estimate: &RunSizeEstimate,
) -> std::result::Result<(), SpaceError> {
    let free = free_bytes(dir)?;
    let needed = estimate.needed();
    if needed > free {
        return Err(SpaceError::NoSpace {
            path: dir.to_path_buf(),
            needed,
            free,
            estimate: estimate.describe(),
        });
    }
    Ok(())
}

/// Start the output directory of a run ([`prepare_output_dir`]: the
/// `DIR.partial-<pid>` sibling, created, probed with a written and
/// fsynced file). Any failure is the destination the user chose: a bad
/// input (exit code 2) naming it, before any simulation.
pub fn start(dir: &Path) -> std::result::Result<OutputDir, crate::error::FexdemError> {
    if let Some(file) = dir.ancestors().skip(1).find(|a| a.is_file()) {
        return Err(crate::error::FexdemError::BadInput(format!(
            "--out {}: cannot be used as output directory: {} is a regular file, not a directory",
            dir.display(),
            file.display()
        )));
    }
    prepare_output_dir(dir).map_err(|e| {
        crate::error::FexdemError::BadInput(format!(
            "--out {}: cannot be used as output directory: {e}",
            dir.display()
        ))
    })
}

/// Total size of the regular files directly in `dir` whose name starts
/// with one of `prefixes` (the files of one output step, measured).
pub fn bytes_of_files(dir: &Path, prefixes: &[&str]) -> u64 {
    let Ok(entries) = fs::read_dir(dir) else {
        return 0;
    };
    entries
        .filter_map(|e| e.ok())
        .filter(|e| {
            let name = e.file_name();
            let name = name.to_string_lossy();
            prefixes.iter().any(|p| name.starts_with(p))
        })
        .filter_map(|e| e.metadata().ok())
        .filter(|m| m.is_file())
        .map(|m| m.len())
        .sum()
}

/// Sizes per particle used by [`rve_run_estimate`] (bytes), measured on
/// the shipped runs and rounded up: a particle in `particles_NNNNN.vtp`
/// (binary appended, ~250 B) plus its share of `contacts_NNNNN.vtp`
/// (~3 contacts of ~80 B); rows of `contact_history.csv` (~3 contacts of
/// ~150 B); the final `state.json` + `particles.csv` (~1.5 kB).
pub const VTK_BYTES_PER_PARTICLE: u64 = 500;
/// See [`VTK_BYTES_PER_PARTICLE`].
pub const CONTACT_ROW_BYTES_PER_PARTICLE: u64 = 450;
/// See [`VTK_BYTES_PER_PARTICLE`].
pub const FINAL_BYTES_PER_PARTICLE: u64 = 1500;
/// Plots and the small final files (stress.json, .pvd), bytes.
pub const FINAL_FIXED_BYTES: u64 = 1 << 20;
/// A CSV number with its separator, bytes (`-1.2345678901234567e-100,`).
pub const BYTES_PER_NUMBER: u64 = 25;

/// What `fexdem rve` will write: `frames` output steps, each a
/// `history.csv` row of `history_columns` numbers and, when on, VTK
/// frames and contact-history rows for `particles` particles; then the
/// final files.
pub fn rve_run_estimate(
    particles: u64,
    frames: u64,
    history_columns: u64,
    vtk: bool,
    contact_history: bool,
) -> RunSizeEstimate {
    let per_frame = u64::from(vtk) * VTK_BYTES_PER_PARTICLE
        + u64::from(contact_history) * CONTACT_ROW_BYTES_PER_PARTICLE;
    RunSizeEstimate {
        checkpoint: 0,
        outputs: frames,
        per_output: particles.saturating_mul(per_frame),
        rows: frames,
        per_row: history_columns.saturating_mul(BYTES_PER_NUMBER),
        final_files: particles
            .saturating_mul(FINAL_BYTES_PER_PARTICLE)
            .saturating_add(FINAL_FIXED_BYTES),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_adds_two_checkpoints_the_outputs_the_rows_and_the_final_files() {
        let e = RunSizeEstimate {
            checkpoint: 1000,
            outputs: 10,
            per_output: 300,
            rows: 50,
            per_row: 20,
            final_files: 7,
        };
        assert_eq!(e.needed(), 2 * 1000 + 10 * 300 + 50 * 20 + 7);
        let huge = RunSizeEstimate {
            outputs: u64::MAX,
            per_output: 2,
            ..e
        };
        assert_eq!(huge.needed(), u64::MAX);
    }

    #[test]
    fn the_rve_estimate_counts_frames_particles_and_columns() {
        let e = rve_run_estimate(1000, 11, 40, true, false);
        assert_eq!(e.outputs, 11);
        assert_eq!(e.per_output, 1000 * VTK_BYTES_PER_PARTICLE);
        assert_eq!(e.rows * e.per_row, 11 * 40 * BYTES_PER_NUMBER);
        let quiet = rve_run_estimate(1000, 11, 40, false, false);
        assert_eq!(quiet.per_output, 0);
        assert!(quiet.needed() < e.needed());
    }

    #[test]
    fn free_space_of_the_temporary_directory_is_positive_and_bounded_by_statvfs_totals() {
        let free = free_bytes(&std::env::temp_dir()).expect("statvfs");
        assert!(free > 0);
        // an estimate above any disk is refused, naming the directory
        let e = RunSizeEstimate {
            final_files: u64::MAX,
            ..Default::default()
        };
        let err = ensure_free_space(&std::env::temp_dir(), &e).expect_err("refused");
        let m = err.to_string();
        assert!(
            m.contains(&std::env::temp_dir().display().to_string()),
            "{m}"
        );
        assert!(m.contains(&format!("{}", u64::MAX)), "{m}");
        assert!(matches!(err, SpaceError::NoSpace { .. }));
    }

    #[test]
    fn an_output_directory_under_a_regular_file_is_refused() {
        let file = std::env::temp_dir().join(format!("fexdem-probe-file-{}", std::process::id()));
        fs::write(&file, b"x").expect("write");
        let err = probe_writable(&file.join("out")).expect_err("ENOTDIR");
        let m = err.to_string();
        assert!(m.contains(&file.display().to_string()), "{m}");
        let _ = fs::remove_file(&file);
    }
}
