//! The manifest of an output directory: every file one run wrote (name, size, CRC-32) and
//! the command that wrote it, the check that a directory holds just that, and its removal
//! file by file (see `staging.rs`).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::pipeline::PipelineError;

/// The manifest every ltvid output directory carries.
pub const MARKER: &str = ".ltvid-output";

/// Which command wrote an output directory: a run's results are never replaced by a
/// simulation's data (or the other way round).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutputKind {
    /// `run` and `reproduce`: a run's results.
    Run,
    /// `simulate`: a simulated record and its truth.
    Simulate,
    /// `multisine`: a designed multisine.
    Multisine,
    /// `predict`: an LPV model's coefficients along another record.
    Predict,
}

impl OutputKind {
    pub(super) fn command(self) -> &'static str {
        match self {
            Self::Run => "run",
            Self::Simulate => "simulate",
            Self::Multisine => "multisine",
            Self::Predict => "predict",
        }
    }
}

/// One file of a manifest.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ManifestEntry {
    /// File name within the output directory.
    pub name: String,
    /// Size in bytes.
    pub bytes: u64,
    /// CRC-32 (IEEE) of the content.
    pub crc32: u32,
}

/// The content of [`MARKER`]: what one run wrote.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// `ltvid <version>`.
    pub written_by: String,
    /// The command that wrote the directory.
    pub kind: OutputKind,
    /// Every file written, sorted by name, the manifest itself left out.
    pub files: Vec<ManifestEntry>,
}

pub(super) fn io(action: &'static str, path: &Path, source: std::io::Error) -> PipelineError {
    PipelineError::File {
        action,
        path: path.to_path_buf(),
        source,
    }
}

pub(super) fn refuse(target: &Path, why: String) -> PipelineError {
    PipelineError::Io(format!(
        "refusing to write into {}: {why}; choose a new or empty directory (--out or [output] dir)",
        target.display()
    ))
}

/// Size and CRC-32 of the file at `path`.
pub(super) fn entry_of(path: &Path, name: String) -> Result<ManifestEntry, PipelineError> {
    let bytes = std::fs::read(path).map_err(|e| io("read", path, e))?;
    Ok(ManifestEntry {
        name,
        bytes: bytes.len() as u64,
        crc32: crc32fast::hash(&bytes),
    })
}

/// The manifest of `dir`: `Ok(None)` when it has no [`MARKER`].
pub(super) fn read_manifest(dir: &Path) -> Result<Option<Manifest>, PipelineError> {
    let path = dir.join(MARKER);
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io("read", &path, e)),
    };
    serde_json::from_str(&text).map(Some).map_err(|_| {
        refuse(
            dir,
            format!("its {MARKER} is not an ltvid manifest (an older ltvid wrote it, or it was edited), so what it holds cannot be told from a user's files; if it is an old ltvid output, remove it yourself")
        )
    })
}

/// The entries of `dir`, sorted by name.
pub(super) fn sorted_entries(dir: &Path) -> Result<Vec<std::fs::DirEntry>, PipelineError> {
    let mut entries = std::fs::read_dir(dir)
        .map_err(|e| io("read", dir, e))?
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| io("read", dir, e))?;
    entries.sort_by_key(|e| e.file_name());
    Ok(entries)
}

/// Check that the existing directory `dir` is empty or holds exactly what its manifest
/// lists, unchanged, written by `kind`.
pub(super) fn check_owned(dir: &Path, shown: &Path, kind: OutputKind) -> Result<(), PipelineError> {
    let entries = sorted_entries(dir)?;
    if entries.is_empty() {
        return Ok(());
    }
    let Some(manifest) = read_manifest(dir)? else {
        let first = entries[0].file_name().to_string_lossy().to_string();
        return Err(refuse(
            shown,
            format!("it holds `{first}` and has no {MARKER} manifest, so ltvid did not write it"),
        ));
    };
    if manifest.kind != kind {
        return Err(refuse(
            shown,
            format!(
                "it holds the output of `{}`, which `{}` would replace",
                manifest.kind.command(),
                kind.command()
            ),
        ));
    }
    for entry in entries {
        let name = entry.file_name().to_string_lossy().to_string();
        if name == MARKER {
            continue;
        }
        let file_type = entry
            .file_type()
            .map_err(|e| io("read", &entry.path(), e))?;
        if !file_type.is_file() {
            return Err(refuse(
                shown,
                format!(
                    "it holds `{name}`, which is not a file ltvid wrote (a directory or a link)"
                ),
            ));
        }
        let Some(listed) = manifest.files.iter().find(|f| f.name == name) else {
            return Err(refuse(
                shown,
                format!("it holds `{name}`, which ltvid did not write (it is not in {MARKER})"),
            ));
        };
        if entry_of(&entry.path(), name.clone())? != *listed {
            return Err(refuse(
                shown,
                format!("`{name}` was changed after ltvid wrote it"),
            ));
        }
    }
    Ok(())
}

/// Remove an output directory of ltvid's file by file from its manifest, the manifest
/// last, then the directory itself; what is not in the manifest stays, and is named.
pub(super) fn remove_run(dir: &Path) -> Result<(), PipelineError> {
    let remove = |path: std::path::PathBuf| match std::fs::remove_file(&path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(io("remove", &path, e)),
        _ => Ok(()),
    };
    let files = read_manifest(dir)?.map(|m| m.files).unwrap_or_default();
    for file in &files {
        remove(dir.join(&file.name))?;
    }
    remove(dir.join(MARKER))?;
    std::fs::remove_dir(dir).map_err(|_| {
        PipelineError::Io(format!(
            "{} holds files that appeared while ltvid wrote the new run; they were kept there",
            dir.display()
        ))
    })
}
