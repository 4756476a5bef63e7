//! Run-atomic output directories that never delete what ltvid did not write.
//!
//! The files of one run are written into a staging directory beside the target,
//! `<parent>/.<name>.staging-<pid>/`, and the whole directory is swapped into place by
//! two renames (the previous run to `<parent>/.<name>.previous-<pid>/`, the staging
//! directory to `<parent>/<name>/`), then the previous run's files are removed. So the
//! target holds either the whole previous run or the whole new one, never a mixture, and
//! a run that writes fewer files leaves none of the old ones behind.
//!
//! - **Manifest.** Every output directory carries [`MARKER`], a JSON [`Manifest`] of every
//!   file the run wrote (name, size, CRC-32) and of the command that wrote it. A run
//!   replaces a directory only when it is empty or holds exactly what its manifest lists,
//!   unchanged, and was written by the same command: a file not in the manifest, a
//!   changed file, any subdirectory or a missing manifest is refused before any work,
//!   naming the first such entry. The previous run is removed file by file from its
//!   manifest (never recursively), the manifest last.
//! - **Lock.** `<parent>/.<name>.lock` is locked (an advisory lock the system releases when
//!   the process ends, even when it is killed) from [`Staging::new`] until the staging
//!   value is dropped, and then removed; a second run into the same directory fails at
//!   once, naming it.
//! - **Recovery.** Under the lock, leftovers of killed runs are cleared first: staging
//!   directories are removed, and a previous run whose swap was cut between the two
//!   renames is moved back into place when the target is missing.
//! - **Inputs.** A target that contains an input file (the data or the experiment file) is
//!   refused: the swap would move it.

use std::fs::{File, OpenOptions, TryLockError};
use std::path::{Path, PathBuf};

use crate::pipeline::PipelineError;
pub use crate::pipeline::outputs::manifest::{MARKER, Manifest, ManifestEntry, OutputKind};
use crate::pipeline::outputs::manifest::{check_owned, entry_of, io, remove_run, sorted_entries};

/// The longest file name (bytes) most file systems accept.
const NAME_MAX: usize = 255;

/// The longest name ltvid derives from the target's (`.<name>.previous-<pid>`), less the
/// target's own name.
const DERIVED_EXTRA: usize = ".".len() + ".previous-".len() + 10;

/// The longest output directory name: what leaves room for the names derived from it.
pub const MAX_DIR_NAME_BYTES: usize = NAME_MAX - DERIVED_EXTRA;

/// The target as an absolute path, with its parent and its name.
fn locate(target: &Path) -> Result<(PathBuf, PathBuf, String), PipelineError> {
    if target.as_os_str().is_empty() {
        return Err(PipelineError::Io(
            "the output directory is empty: give [output] dir (or --out) a directory name".into(),
        ));
    }
    let absolute = std::path::absolute(target).map_err(|e| io("resolve", target, e))?;
    // A run replaces its directory by renaming it aside: a link would be moved, not what
    // it points to, and left behind under a staging name.
    if absolute
        .symlink_metadata()
        .is_ok_and(|m| m.file_type().is_symlink())
    {
        let points_to = std::fs::read_link(&absolute)
            .map(|p| p.display().to_string())
            .unwrap_or_else(|_| "?".into());
        return Err(PipelineError::Io(format!(
            "the output directory {} is a symbolic link (to {points_to}): ltvid replaces its output directory by renaming, which would move the link; give the directory it points to",
            target.display()
        )));
    }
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
    if name.len() > MAX_DIR_NAME_BYTES {
        return Err(PipelineError::Io(format!(
            "the output directory's name `{}...` is {} bytes long, above the limit {MAX_DIR_NAME_BYTES} (room for the staging names derived from it)",
            name.chars().take(24).collect::<String>(),
            name.len()
        )));
    }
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

/// Check, without creating anything, that `target` may receive the output of `kind`: its
/// name leaves room for the staging names, it is not an input file nor contains one, and
/// it is missing, empty or an output of `kind` holding just what its manifest lists.
pub fn check_target(
    target: &Path,
    inputs: &[PathBuf],
    kind: OutputKind,
) -> Result<(), PipelineError> {
    let (absolute, _, _) = locate(target)?;
    let target_canonical = canonical(&absolute);
    for input in inputs {
        if canonical(input).starts_with(&target_canonical) {
            return Err(PipelineError::Io(format!(
                "the output directory {} contains the input {}: the run would replace it; choose another [output] dir (or --out)",
                target.display(),
                input.display()
            )));
        }
    }
    let mut ancestor = absolute.as_path();
    while !ancestor.exists() {
        match ancestor.parent() {
            Some(parent) => ancestor = parent,
            None => break,
        }
    }
    if ancestor != absolute && !ancestor.is_dir() {
        return Err(PipelineError::Io(format!(
            "the output directory {} cannot be created: {} is not a directory",
            target.display(),
            ancestor.display()
        )));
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
    check_owned(&absolute, target, kind)
}

/// Lock `path` (created when missing), making sure the file locked is the one at `path`
/// (a run that ends removes its lock file; a second run may have opened it just before).
fn lock_file(path: &Path, target: &Path) -> Result<File, PipelineError> {
    for _ in 0..16 {
        let lock = OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(path)
            .map_err(|e| io("open the lock file", path, e))?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                return Err(PipelineError::Io(format!(
                    "another ltvid run is writing to {} (it holds {}): wait for it to finish or choose another output directory",
                    target.display(),
                    path.display()
                )));
            }
            Err(TryLockError::Error(e)) => return Err(io("lock", path, e)),
        }
        if same_file(&lock, path) {
            return Ok(lock);
        }
    }
    Err(PipelineError::Io(format!(
        "cannot lock {}: its lock file keeps being replaced",
        path.display()
    )))
}

#[cfg(unix)]
fn same_file(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_file: &File, path: &Path) -> bool {
    path.exists()
}

/// The files of one run, staged beside the target and swapped in by [`Staging::commit`];
/// dropped without a commit, the staging directory is removed and the target untouched.
pub struct Staging {
    dir: PathBuf,
    target: PathBuf,
    parent: PathBuf,
    name: String,
    kind: OutputKind,
    inputs: Vec<PathBuf>,
    committed: bool,
    lock_path: PathBuf,
    /// Held for the lock; released when dropped.
    _lock: File,
}

impl Staging {
    /// Lock `target` (its parent directories are created), clear the leftovers of killed
    /// runs, check it with [`check_target`] against the run's `inputs`, and open an empty
    /// staging directory.
    pub fn new(target: &Path, inputs: &[PathBuf], kind: OutputKind) -> Result<Self, PipelineError> {
        check_target(target, inputs, kind)?;
        let (absolute, parent, name) = locate(target)?;
        std::fs::create_dir_all(&parent).map_err(|e| io("create", &parent, e))?;
        let lock_path = parent.join(format!(".{name}.lock"));
        let lock = lock_file(&lock_path, target)?;
        let staging = Self {
            dir: parent.join(format!(".{name}.staging-{}", std::process::id())),
            target: absolute,
            parent,
            name,
            kind,
            inputs: inputs.to_vec(),
            committed: false,
            lock_path,
            _lock: lock,
        };
        staging.recover()?;
        // Checked again under the lock: a recovered previous run is now the target.
        check_target(&staging.target, inputs, kind)?;
        std::fs::create_dir_all(&staging.dir).map_err(|e| io("create", &staging.dir, e))?;
        Ok(staging)
    }

    /// Remove staging directories of killed runs; move back a previous run whose swap was
    /// interrupted (the target missing), else remove it from its manifest.
    fn recover(&self) -> Result<(), PipelineError> {
        let staging_prefix = format!(".{}.staging-", self.name);
        let previous_prefix = format!(".{}.previous-", self.name);
        let mut previous = Vec::new();
        for entry in sorted_entries(&self.parent)? {
            let name = entry.file_name().to_string_lossy().to_string();
            if name.starts_with(&staging_prefix) {
                std::fs::remove_dir_all(entry.path())
                    .map_err(|e| io("remove the leftover", &entry.path(), e))?;
            } else if name.starts_with(&previous_prefix) {
                previous.push(entry.path());
            }
        }
        for path in previous {
            if !self.target.exists() {
                std::fs::rename(&path, &self.target)
                    .map_err(|e| io("restore the previous run from", &path, e))?;
            } else {
                remove_run(&path)?;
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

    /// Write the manifest of every staged file; returns their names.
    fn write_manifest(&self) -> Result<Vec<String>, PipelineError> {
        let mut files = Vec::new();
        for entry in sorted_entries(&self.dir)? {
            let name = entry.file_name().to_string_lossy().to_string();
            files.push(entry_of(&entry.path(), name)?);
        }
        let names = files.iter().map(|f| f.name.clone()).collect();
        let manifest = Manifest {
            written_by: format!("ltvid {}", env!("CARGO_PKG_VERSION")),
            kind: self.kind,
            files,
        };
        let text = serde_json::to_string_pretty(&manifest).expect("a manifest serialises");
        let path = self.dir.join(MARKER);
        std::fs::write(&path, text + "\n").map_err(|e| io("write", &path, e))?;
        Ok(names)
    }

    /// Swap the staged run into the target; returns the paths of its files (sorted, the
    /// manifest left out).
    pub fn commit(mut self) -> Result<Vec<PathBuf>, PipelineError> {
        let names = self.write_manifest()?;
        // Checked once more just before the swap: a user may have added a file meanwhile.
        check_target(&self.target, &self.inputs, self.kind)?;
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
            remove_run(&previous)?;
        }
        Ok(names.iter().map(|n| self.target.join(n)).collect())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
        // Removed while still held: a run that opened it meanwhile sees that the path no
        // longer names the file it locked, and opens it anew.
        let _ = std::fs::remove_file(&self.lock_path);
    }
}

/// Write one file that ltvid owns, never half written and never over a file ltvid did not
/// write: `bytes` go to `<dir>/.<name>.staging-<pid>` and are renamed onto `path`. An
/// existing `path` is replaced only when it begins with `header` (the line every version
/// of this file begins with, and with which `bytes` must begin); otherwise it is refused,
/// untouched, naming it. For the single files that sit beside run directories (the
/// reproduce table); a run's own files go through [`Staging`].
pub fn replace_owned_file(path: &Path, bytes: &[u8], header: &str) -> Result<(), PipelineError> {
    assert!(
        bytes.starts_with(header.as_bytes()),
        "replace_owned_file: the new text must begin with its header"
    );
    let (absolute, parent, name) = locate(path)?;
    if absolute.is_dir() {
        return Err(PipelineError::Io(format!(
            "{} is a directory, not a file ltvid wrote; not replaced",
            absolute.display()
        )));
    }
    if absolute.exists() {
        let existing = std::fs::read(&absolute).map_err(|e| io("read", &absolute, e))?;
        if !existing.starts_with(header.as_bytes()) {
            return Err(PipelineError::Io(format!(
                "{} was not written by ltvid (it does not begin with `{}`); not replaced: move it or choose another output directory",
                absolute.display(),
                header.trim_end()
            )));
        }
    }
    std::fs::create_dir_all(&parent).map_err(|e| io("create", &parent, e))?;
    let temporary = parent.join(format!(".{name}.staging-{}", std::process::id()));
    std::fs::write(&temporary, bytes).map_err(|e| {
        let _ = std::fs::remove_file(&temporary);
        io("write", &temporary, e)
    })?;
    std::fs::rename(&temporary, &absolute).map_err(|e| {
        let _ = std::fs::remove_file(&temporary);
        io("move into place", &absolute, e)
    })
}
