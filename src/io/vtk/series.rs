//! A numbered time series of VTK files with its `.pvd`, e.g.
//! `DIR/vtk/particles_00012.vtp` listed in `DIR/vtk/particles.pvd`.

use super::pvd::Pvd;
use crate::io::error::Result;
use std::path::{Path, PathBuf};

/// Files `NAME_<index>.EXT` in one directory and the collection
/// `NAME.pvd` next to them.
#[derive(Debug, Clone)]
pub struct Series {
    dir: PathBuf,
    name: String,
    extension: String,
    digits: usize,
    pvd: Pvd,
}

impl Series {
    /// A series `name` of `.extension` files (`"vtp"` or `"vtu"`) in `dir`,
    /// indices zero-padded to `digits` (5 for DEM outputs, 4 for meshes).
    pub fn new(dir: &Path, name: &str, extension: &str, digits: usize) -> Self {
        Self {
            dir: dir.to_path_buf(),
            name: name.to_owned(),
            extension: extension.to_owned(),
            digits,
            pvd: Pvd::new(&dir.join(format!("{name}.pvd"))),
        }
    }

    /// File name of entry `index`, e.g. `particles_00012.vtp`.
    pub fn file_name(&self, index: usize) -> String {
        format!(
            "{}_{index:0width$}.{}",
            self.name,
            self.extension,
            width = self.digits
        )
    }

    /// Write entry `index` at simulation time `time` (s): `write` receives
    /// the file path and writes the dataset; then the `.pvd` is rewritten
    /// to list it. Returns the path written.
    pub fn add<F>(&mut self, index: usize, time: f64, write: F) -> Result<PathBuf>
    where
        F: FnOnce(&Path) -> Result<()>,
    {
        let file = self.file_name(index);
        let path = self.dir.join(&file);
        write(&path)?;
        self.pvd.add(time, &file)?;
        Ok(path)
    }

    /// The (time, file) entries so far.
    pub fn steps(&self) -> &[(f64, String)] {
        self.pvd.steps()
    }
}
