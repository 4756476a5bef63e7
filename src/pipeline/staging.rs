//! Run-atomic output directories.
//!
//! The files of one run are written into a staging directory beside the target,
//! `<parent>/.<name>.staging-<pid>/`, and the whole directory is swapped into place by
//! two renames (the previous run to `<parent>/.<name>.previous-<pid>/`, the staging
//! directory to `<parent>/<name>/`), then the previous run is removed. So the target holds
//! either the whole previous run or the whole new one, never a mixture, and a run that
//! writes fewer files leaves none of the old ones behind.
//!
//! - **Lock.** `<parent>/.<name>.lock` is locked (an advisory lock the system releases when
//!   the process ends, even when it is killed) from [`Staging::new`] until the staging
//!   value is dropped; a second run into the same directory fails at once, naming it.
//! - **Recovery.** Under the lock, leftovers of killed runs are cleared first: staging
//!   directories are removed, and a previous run whose swap was cut between the two
//!   renames is moved back into place when the target is missing.
//! - **Safety.** A target that contains an input file (the data or the experiment file),
//!   or that holds files ltvid did not write, is refused: the swap would delete them. An
//!   ltvid output directory carries the marker file [`MARKER`].

use std::fs::{File, OpenOptions, TryLockError};
use std::path::{Path, PathBuf};

use super::PipelineError;

/// The marker file every ltvid output directory carries.
pub const MARKER: &str = ".ltvid-output";

/// File names ltvid writes, besides figures (`*.svg`, `*.png`): a directory holding only
/// these is taken as an ltvid output directory of an older version without [`MARKER`].
const KNOWN_OUTPUTS: [&str; 12] = [
    "impedance.csv",
    "truth_impedance.csv",
    "data.csv",
    "truth.csv",
    "coefficients.csv",
    "poles.csv",
    "zeros.csv",
    "summary.json",
    "report.md",
    "multisine.csv",
    "lines.csv",
    MARKER,
];

fn io(what: &str, path: &Path, e: std::io::Error) -> PipelineError {
    PipelineError::Io(format!("cannot {what} {}: {e}", path.display()))
}

/// The target as an absolute path, with its parent and its name.
fn locate(target: &Path) -> Result<(PathBuf, PathBuf, String), PipelineError> {
    let absolute = std::path::absolute(target).map_err(|e| io("resolve", target, e))?;
    let name = absolute
        .file_name()
        .and_then(|n| n.to_str())
        .map(str::to_string)
        .ok_or_else(|| {
            PipelineError::Io(format!(
                "the output directory {} has no usable name (give a directory below the root, in UTF-8)",
                target.display()
            ))
        })?;
    let parent = absolute
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("/"));
    Ok((absolute, parent, name))
}

/// The canonical form of `path`, or of its nearest existing ancestor joined with the rest.
fn canonical(path: &Path) -> PathBuf {
    let mut existing = path.to_path_buf();
    let mut rest = Vec::new();
    while !existing.exists() {
        match (existing.file_name(), existing.parent()) {
            (Some(name), Some(parent)) => {
                rest.push(name.to_os_string());
                existing = parent.to_path_buf();
            }
            _ => break,
        }
    }
    let mut out = std::fs::canonicalize(&existing).unwrap_or(existing);
    for name in rest.into_iter().rev() {
        out.push(name);
    }
    out
}

/// Check, without creating anything, that `target` may receive a run: it is not an input
/// file nor contains one, and it is missing, empty or an ltvid output directory.
pub fn check_target(target: &Path, inputs: &[PathBuf]) -> Result<(), PipelineError> {
    let (absolute, _, _) = locate(target)?;
    let target_canonical = canonical(&absolute);
    for input in inputs {
        let input_canonical = canonical(input);
        if input_canonical.starts_with(&target_canonical) {
            return Err(PipelineError::Io(format!(
                "the output directory {} contains the input {}: the run would replace it; choose another [output] dir (or --out)",
                target.display(),
                input.display()
            )));
        }
    }
    if !absolute.exists() {
        return Ok(());
    }
    if !absolute.is_dir() {
        return Err(PipelineError::Io(format!(
            "the output path {} exists and is not a directory",
            target.display()
        )));
    }
    let entries = std::fs::read_dir(&absolute).map_err(|e| io("read", &absolute, e))?;
    let mut foreign = None;
    for entry in entries {
        let entry = entry.map_err(|e| io("read", &absolute, e))?;
        let name = entry.file_name().to_string_lossy().to_string();
        if name == MARKER {
            return Ok(());
        }
        let is_dir = entry.path().is_dir();
        // `.staging-<pid>/`: what older versions staged inside the target.
        let known = if is_dir {
            name.starts_with(".staging-")
        } else {
            KNOWN_OUTPUTS.contains(&name.as_str())
                || name.ends_with(".svg")
                || name.ends_with(".png")
        };
        if !known {
            foreign.get_or_insert(name);
        }
    }
    match foreign {
        None => Ok(()),
        Some(name) => Err(PipelineError::Io(format!(
            "the output directory {} holds `{name}`, which ltvid did not write (no {MARKER} marker): refusing to replace it; choose a new or empty directory",
            target.display()
        ))),
    }
}

/// The files of one run, staged beside the target and swapped in by [`Staging::commit`];
/// dropped without a commit, the staging directory is removed and the target untouched.
pub struct Staging {
    dir: PathBuf,
    target: PathBuf,
    parent: PathBuf,
    name: String,
    committed: bool,
    /// Held for the lock; released when dropped.
    _lock: File,
}

impl Staging {
    /// Lock `target` (its parent directories are created), clear the leftovers of killed
    /// runs, check it with [`check_target`] against the run's `inputs`, and open an empty
    /// staging directory holding the [`MARKER`].
    pub fn new(target: &Path, inputs: &[PathBuf]) -> Result<Self, PipelineError> {
        check_target(target, inputs)?;
        let (absolute, parent, name) = locate(target)?;
        std::fs::create_dir_all(&parent).map_err(|e| io("create", &parent, e))?;
        let lock_path = parent.join(format!(".{name}.lock"));
        let lock = OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&lock_path)
            .map_err(|e| io("open the lock file", &lock_path, e))?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                return Err(PipelineError::Io(format!(
                    "another ltvid run is writing to {} (it holds {}): wait for it to finish or choose another output directory",
                    target.display(),
                    lock_path.display()
                )));
            }
            Err(TryLockError::Error(e)) => return Err(io("lock", &lock_path, e)),
        }
        let staging = Self {
            dir: parent.join(format!(".{name}.staging-{}", std::process::id())),
            target: absolute,
            parent,
            name,
            committed: false,
            _lock: lock,
        };
        staging.recover()?;
        // Checked again under the lock: a recovered previous run is now the target.
        check_target(&staging.target, inputs)?;
        std::fs::create_dir_all(&staging.dir).map_err(|e| io("create", &staging.dir, e))?;
        let marker = staging.dir.join(MARKER);
        std::fs::write(
            &marker,
            b"written by ltvid; the whole directory is replaced by the next run\n",
        )
        .map_err(|e| io("write", &marker, e))?;
        Ok(staging)
    }

    /// Remove staging directories of killed runs; move back a previous run whose swap was
    /// interrupted (the target missing), else remove it.
    fn recover(&self) -> Result<(), PipelineError> {
        let staging_prefix = format!(".{}.staging-", self.name);
        let previous_prefix = format!(".{}.previous-", self.name);
        let entries = std::fs::read_dir(&self.parent).map_err(|e| io("read", &self.parent, e))?;
        let mut previous = Vec::new();
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().to_string();
            if name.starts_with(&staging_prefix) {
                std::fs::remove_dir_all(entry.path())
                    .map_err(|e| io("remove the leftover", &entry.path(), e))?;
            } else if name.starts_with(&previous_prefix) {
                previous.push(entry.path());
            }
        }
        previous.sort();
        for path in previous {
            if !self.target.exists() {
                std::fs::rename(&path, &self.target)
                    .map_err(|e| io("restore the previous run from", &path, e))?;
            } else {
                std::fs::remove_dir_all(&path).map_err(|e| io("remove the leftover", &path, e))?;
            }
        }
        Ok(())
    }

    /// The staging directory (for writers that take a path, such as the figures).
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Stage `bytes` as the file `name` of the run.
    pub fn write(&mut self, name: &str, bytes: &[u8]) -> Result<(), PipelineError> {
        let path = self.dir.join(name);
        std::fs::write(&path, bytes).map_err(|e| io("write", &path, e))
    }

    /// Swap the staged run into the target; returns the paths of its files (sorted, the
    /// marker left out).
    pub fn commit(mut self) -> Result<Vec<PathBuf>, PipelineError> {
        let previous = self
            .parent
            .join(format!(".{}.previous-{}", self.name, std::process::id()));
        let had_previous = self.target.exists();
        if had_previous {
            std::fs::rename(&self.target, &previous)
                .map_err(|e| io("move aside the previous run in", &self.target, e))?;
        }
        if let Err(e) = std::fs::rename(&self.dir, &self.target) {
            if had_previous {
                let _ = std::fs::rename(&previous, &self.target);
            }
            return Err(io("move the new run into", &self.target, e));
        }
        self.committed = true;
        if had_previous {
            std::fs::remove_dir_all(&previous)
                .map_err(|e| io("remove the previous run in", &previous, e))?;
        }
        let mut written: Vec<PathBuf> = std::fs::read_dir(&self.target)
            .map_err(|e| io("read", &self.target, e))?
            .flatten()
            .filter(|entry| entry.file_name() != MARKER)
            .map(|entry| entry.path())
            .collect();
        written.sort();
        Ok(written)
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}
