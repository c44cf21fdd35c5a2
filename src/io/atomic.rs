//! Atomic output: files and directories that appear complete or not at all.
//!
//! * A single file is written to `NAME.tmp-<pid>-<n>` in the same directory and
//!   renamed to `NAME` once fully written and flushed ([`write_atomic`]).
//!   `rename(2)` within one file system is atomic, so a reader (ParaView
//!   polling a `.pvd`, a user's script) sees either the old or the new file.
//! * A run directory is built as `DIR.partial-<pid>` and renamed to `DIR` by
//!   [`OutputDir::finish`] at the very end ([`prepare_output_dir`]). An
//!   interrupted run (crash, Ctrl-C, blow-up) leaves only the `.partial-…`
//!   directory, which cannot be mistaken for a finished result.
//!
//! Checkpoints are written with [`write_atomic_synced`] (`fsync` before the
//! rename, so that a full disk is reported at write time even by file
//! systems that defer allocation); other files are not fsynced: the
//! guarantee is against interrupted processes, not against power loss.

use super::error::{IoError, Result};
use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// The temporary sibling name used while `path` is being written:
/// `NAME.tmp-<pid>-<n>` (keeping `NAME`'s extension last when
/// `keep_extension`, e.g. `plot.tmp-42-0.png`, for writers that infer the
/// format from it). `n` counts the temporary files of this process, so
/// threads writing at the same time never share one.
pub fn temporary_path(path: &Path, keep_extension: bool) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let pid = format!(
        "{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    );
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = match (keep_extension, path.extension()) {
        (true, Some(ext)) => format!("{stem}.tmp-{pid}.{}", ext.to_string_lossy()),
        _ => format!(
            "{}.tmp-{pid}",
            path.file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        ),
    };
    path.with_file_name(name)
}

/// Rename the finished temporary file `tmp` onto `path`.
pub fn commit_temporary(tmp: &Path, path: &Path) -> Result<()> {
    fs::rename(tmp, path).map_err(|e| {
        let _ = fs::remove_file(tmp);
        IoError::os("cannot rename temporary file onto", path, e)
    })
}

/// Write `path` atomically: `fill` writes the content into a buffered
/// temporary file which is then renamed onto `path`. On any error the
/// temporary file is removed, `path` is left untouched, and the error
/// names `path` and the OS error (e.g. "No space left on device").
pub fn write_atomic<F>(path: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
{
    write_atomic_with(path, false, fill)
}

/// [`write_atomic`], and the temporary file is flushed to the device
/// (`fsync`) before the rename: for checkpoints, where a write error that
/// a file system reports only at `fsync` (delayed allocation, network
/// file systems) must not go unnoticed.
pub fn write_atomic_synced<F>(path: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
{
    write_atomic_with(path, true, fill)
}

fn write_atomic_with<F>(path: &Path, sync: bool, fill: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
{
    let tmp = temporary_path(path, false);
    let file = File::create(&tmp).map_err(|e| IoError::os("cannot create", &tmp, e))?;
    if let Err(e) = fill_file(file, path, sync, fill) {
        let _ = fs::remove_file(&tmp);
        return Err(e);
    }
    commit_temporary(&tmp, path)
}

/// Write into the open `file` through a buffer with `fill`, flush it, and
/// `fsync` it when `sync`; an error names `path` (the file the user
/// knows, not a temporary name).
pub fn fill_file<F>(file: File, path: &Path, sync: bool, fill: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
{
    let mut out = BufWriter::new(file);
    let written = fill(&mut out).and_then(|()| out.flush());
    let synced = written.and_then(|()| match out.into_inner() {
        Ok(f) if sync => f.sync_all(),
        Ok(_) => Ok(()),
        Err(e) => Err(e.into_error()),
    });
    synced.map_err(|e| IoError::os("cannot write", path, e))
}

/// A run directory under construction; see [`prepare_output_dir`].
#[derive(Debug)]
pub struct OutputDir {
    target: PathBuf,
    partial: PathBuf,
}

/// Start an output directory `dir`: create the empty sibling
/// `DIR.partial-<pid>` (and the missing parents of `dir`) and check that a
/// file can be written and fsynced in it
/// ([`super::output_dir::probe_writable`]), so that an unwritable destination fails at
/// start-up, not after hours of simulation. Write everything into
/// [`OutputDir::path`], then call [`OutputDir::finish`].
pub fn prepare_output_dir(dir: &Path) -> Result<OutputDir> {
    let name = dir
        .file_name()
        .ok_or_else(|| IoError::invalid(dir, "output directory must end in a name"))?;
    if dir.is_file() {
        return Err(IoError::invalid(
            dir,
            "output directory exists and is a file; expected a directory name",
        ));
    }
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    fs::create_dir_all(&parent).map_err(|e| IoError::os("cannot create", &parent, e))?;
    let partial = parent.join(format!(
        "{}.partial-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    if partial.exists() {
        fs::remove_dir_all(&partial)
            .map_err(|e| IoError::os("cannot remove stale", &partial, e))?;
    }
    fs::create_dir(&partial)
        .map_err(|e| IoError::os("cannot create output directory", &partial, e))?;
    super::output_dir::probe_writable(&partial)?;
    Ok(OutputDir {
        target: dir.to_path_buf(),
        partial,
    })
}

impl OutputDir {
    /// Where to write the files of the run (the `.partial-…` directory).
    pub fn path(&self) -> &Path {
        &self.partial
    }

    /// The final name the directory gets on [`finish`](Self::finish).
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Publish the run: rename `DIR.partial-<pid>` to `DIR`. An existing
    /// `DIR` (an older run) is first moved aside to `DIR.old-<pid>` and
    /// deleted after the rename, so at every instant `DIR` is either the old
    /// complete result or the new complete result.
    pub fn finish(self) -> Result<PathBuf> {
        let old = self.target.with_file_name(format!(
            "{}.old-{}",
            self.target
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
            std::process::id()
        ));
        let had_old = self.target.exists();
        if had_old {
            fs::rename(&self.target, &old).map_err(|e| {
                IoError::os("cannot move the previous result aside:", &self.target, e)
            })?;
        }
        if let Err(e) = fs::rename(&self.partial, &self.target) {
            if had_old {
                let _ = fs::rename(&old, &self.target);
            }
            return Err(IoError::os(
                "cannot rename the finished output to",
                &self.target,
                e,
            ));
        }
        if had_old {
            fs::remove_dir_all(&old).map_err(|e| IoError::os("cannot remove", &old, e))?;
        }
        Ok(self.target)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `/dev/full` fails every write with ENOSPC: the write-time error of
    /// a full disk, named with the file being written.
    #[test]
    fn a_full_device_gives_a_write_error_naming_the_file() {
        let full = Path::new("/dev/full");
        let Ok(file) = fs::OpenOptions::new().write(true).open(full) else {
            eprintln!("skipped: no /dev/full");
            return;
        };
        for sync in [false, true] {
            let err = fill_file(file.try_clone().expect("clone"), full, sync, |out| {
                out.write_all(&[b'x'; 1 << 16])
            })
            .expect_err("ENOSPC");
            let m = err.to_string();
            assert!(m.contains("/dev/full"), "{m}");
            assert!(m.contains("No space left on device"), "{m}");
        }
    }

    #[test]
    fn a_failed_atomic_write_names_the_target_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("fexdem-atomic-{}", std::process::id()));
        fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("checkpoint.json");
        let err = write_atomic_synced(&path, |_| Err(std::io::Error::other("disk quota")))
            .expect_err("fails");
        let m = err.to_string();
        assert!(m.contains(&path.display().to_string()), "{m}");
        let left: Vec<_> = fs::read_dir(&dir).expect("dir").collect();
        assert!(left.is_empty(), "temporary file left behind");
        let _ = fs::remove_dir_all(&dir);
    }
}
