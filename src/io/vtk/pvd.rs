//! ParaView collection files (`.pvd`): a time series of VTK files.
//!
//! ```text
//! <VTKFile type="Collection" version="0.1" byte_order="LittleEndian">
//!   <Collection>
//!     <DataSet timestep="5e-7" group="" part="0" file="vtk/particles_00001.vtp"/>
//!   </Collection>
//! </VTKFile>
//! ```
//!
//! The `timestep` attribute is the simulation time (s), written in Rust's
//! shortest round-trip form, so ParaView's time slider shows physical time.
//! The collection is rewritten atomically after each added step, so a
//! `.pvd` on disk always lists only files that were completely written.

use super::xml::escape_xml;
use crate::io::atomic::write_atomic;
use crate::io::error::{IoError, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// A `.pvd` collection being built step by step.
#[derive(Debug, Clone)]
pub struct Pvd {
    path: PathBuf,
    steps: Vec<(f64, String)>,
}

impl Pvd {
    /// A new, empty collection to be written at `path` (nothing is written
    /// until the first [`add`](Self::add)).
    pub fn new(path: &Path) -> Self {
        Self {
            path: path.to_path_buf(),
            steps: Vec::new(),
        }
    }

    /// A collection at `path` listing the `(time (s), file)` pairs `steps`
    /// (files relative to the directory of the `.pvd`); nothing is written
    /// until [`write`](Self::write). Errors on a non-finite time.
    pub fn with_steps(path: &Path, steps: Vec<(f64, String)>) -> Result<Self> {
        if let Some((time, file)) = steps.iter().find(|(t, _)| !t.is_finite()) {
            return Err(IoError::invalid(
                path,
                format!("time of {file} is {time}; expected a finite number of seconds"),
            ));
        }
        Ok(Self {
            path: path.to_path_buf(),
            steps,
        })
    }

    /// Append a dataset at simulation time `time` (s); `file` is relative to
    /// the directory of the `.pvd` (write the dataset first). Rewrites the
    /// `.pvd` atomically.
    pub fn add(&mut self, time: f64, file: &str) -> Result<()> {
        if !time.is_finite() {
            return Err(IoError::invalid(
                &self.path,
                format!("time of {file} is {time}; expected a finite number of seconds"),
            ));
        }
        self.steps.push((time, file.to_owned()));
        self.write()
    }

    /// The (time, file) pairs listed so far.
    pub fn steps(&self) -> &[(f64, String)] {
        &self.steps
    }

    /// Write the whole collection (atomically).
    pub fn write(&self) -> Result<()> {
        let mut xml = String::from(
            "<?xml version=\"1.0\"?>\n\
             <VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n\
             <Collection>\n",
        );
        for (time, file) in &self.steps {
            xml.push_str(&format!(
                "<DataSet timestep=\"{time:e}\" group=\"\" part=\"0\" file=\"{}\"/>\n",
                escape_xml(file)
            ));
        }
        xml.push_str("</Collection>\n</VTKFile>\n");
        write_atomic(&self.path, |out| out.write_all(xml.as_bytes()))
    }
}
