//! File output: every file is written to a temporary file in its destination folder
//! ([`tempfile::NamedTempFile`]), flushed to disk, renamed onto its name when complete, and the
//! folder flushed too, so a crash or a bad input never leaves a half-written file and never
//! destroys the previous one. [`AtomicFile`] is that sequence; [`write_atomic`] and
//! [`write_atomic_with`] are its two common uses.

pub mod trace;

/// The CSV text of a frequency response (`torsim frf --csv`): header, then one row per
/// frequency; absent ring columns are empty.
pub fn frf_csv(t: &crate::model::Train, resp: &[crate::analysis::FrfPoint]) -> String {
    let mut s = String::from("frequency_hz,coupling_twist_deg_per_pu,motor_ring_deg_per_pu,compressor_ring_deg_per_pu,motor_deg_per_pu,compressor_deg_per_pu");
    for e in &t.elements {
        s.push_str(&format!(",elem_{}_twist_deg_per_pu", e.name));
    }
    for r in &t.rings {
        s.push_str(&format!(",ring_{}_deg_per_pu", r.name));
    }
    s.push('\n');
    let o = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.9e}"));
    let far = t.elements[t.main_coupling].to;
    for p in resp {
        s.push_str(&format!(
            "{:.6},{:.9e},{},{},{:.9e},{:.9e}",
            p.frequency_hz,
            p.coupling_twist_deg_per_pu,
            o(p.motor_ring_deg_per_pu),
            o(p.compressor_ring_deg_per_pu),
            p.dof_deg_per_pu[0],
            p.dof_deg_per_pu[far]
        ));
        for x in p.element_twist_deg_per_pu.iter().chain(&p.ring_deg_per_pu) {
            s.push_str(&format!(",{x:.9e}"));
        }
        s.push('\n');
    }
    s
}

use crate::error::{Error, Result};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

fn io_err(path: &Path, source: std::io::Error) -> Error {
    Error::Io {
        path: path.display().to_string(),
        cause: source,
    }
}

/// Creates the parent folder of `path` if needed.
pub fn ensure_parent(path: &Path) -> Result<()> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => {
            std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))
        }
        _ => Ok(()),
    }
}

/// The folder `path` is in (`.` for a bare file name).
fn folder(path: &Path) -> &Path {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    }
}

/// A file being written under a temporary name beside its destination; [`AtomicFile::commit`]
/// moves it into place, dropping it without a commit removes it.
pub struct AtomicFile {
    tmp: tempfile::NamedTempFile,
    path: PathBuf,
}

impl AtomicFile {
    /// Starts `path` (creating its folder): `dir/.NAME.tmp-XXXXXX.EXT`, which keeps the
    /// extension (plotters picks the image format from it).
    pub fn new(path: &Path) -> Result<Self> {
        ensure_parent(path)?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let ext = path
            .extension()
            .map(|e| format!(".{}", e.to_string_lossy()))
            .unwrap_or_default();
        let prefix = format!(".{stem}.tmp-");
        let mut b = tempfile::Builder::new();
        b.prefix(&prefix).suffix(&ext);
        // A temporary file is private (0600) by default; the output gets the permissions of
        // a plain `File::create` (0666 less the umask), as a reader of the results expects.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            b.permissions(std::fs::Permissions::from_mode(0o666));
        }
        let tmp = b.tempfile_in(folder(path)).map_err(|e| io_err(path, e))?;
        Ok(Self {
            tmp,
            path: path.to_path_buf(),
        })
    }

    /// The temporary file's path (for writers that open the file themselves).
    pub fn temp_path(&self) -> &Path {
        self.tmp.path()
    }

    /// The open temporary file.
    pub fn file(&self) -> &File {
        self.tmp.as_file()
    }

    /// The destination.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flushes the file to disk (through its path, so that a writer which reopened it is
    /// covered), renames it onto the destination and flushes the folder (Unix).
    pub fn commit(self) -> Result<()> {
        let path = self.path;
        File::open(self.tmp.path())
            .and_then(|f| f.sync_all())
            .map_err(|e| io_err(&path, e))?;
        self.tmp
            .persist(&path)
            .map_err(|e| io_err(&path, e.error))?;
        #[cfg(unix)]
        File::open(folder(&path))
            .and_then(|d| d.sync_all())
            .map_err(|e| io_err(folder(&path), e))?;
        Ok(())
    }
}

/// Writes `bytes` to `path` atomically (temporary file, fsync, rename, fsync of the folder).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let f = AtomicFile::new(path)?;
    f.file().write_all(bytes).map_err(|e| io_err(path, e))?;
    f.commit()
}

/// Renders a file through `render(tmp_path)` and renames it onto `path` when `render`
/// succeeds; on failure the temporary file is removed and `path` is untouched.
pub fn write_atomic_with<E: std::fmt::Display>(
    path: &Path,
    render: impl FnOnce(&Path) -> std::result::Result<(), E>,
) -> Result<()> {
    let f = AtomicFile::new(path)?;
    if let Err(e) = render(f.temp_path()) {
        return Err(io_err(path, std::io::Error::other(e.to_string())));
    }
    f.commit()
}
