//! `ltvid init` and `ltvid keys`: what a user of the installed binary alone needs, without
//! the repository. `init` writes a commented experiment file from a shipped one (its
//! outputs beside it: no `[output]` table, so `out/<name>/` next to the file); `keys`
//! prints the experiment keys, outputs and warnings as docs/experiment.md documents them
//! (the file is built into the binary).

use std::io::Write as _;
use std::path::Path;

use anyhow::{Context, Result};

/// The documentation of the experiment files, as the repository has it.
const EXPERIMENT_DOC: &str = include_str!("../../../docs/experiment.md");

/// A template: `(kind, the shipped file, what to change first)`.
const TEMPLATES: [(&str, &str, &str); 4] = [
    (
        "csv",
        include_str!("../../../configs/example_csv.toml"),
        "point [data] csv at your file (relative to this file) and name its columns; choose [estimator] band_hz inside your excitation",
    ),
    (
        "cell",
        include_str!("../../../configs/cell_identify.toml"),
        "point [data] csv at your drive-cycle record (columns t, u = current discharge positive, y = voltage, soc)",
    ),
    (
        "pendulum",
        include_str!("../../../configs/pendulum.toml"),
        "a simulation: run it as it is, or change [simulate]",
    ),
    (
        "battery",
        include_str!("../../../configs/battery.toml"),
        "a simulated cell stand-in: run it as it is, or change [simulate.cell]",
    ),
];

/// The kinds `init` knows.
pub fn kinds() -> Vec<&'static str> {
    TEMPLATES.iter().map(|t| t.0).collect()
}

/// `text` without its `[output]` table (the outputs then go to `out/<name>/` beside the
/// file), with a first comment saying where it came from and what to change.
fn template(kind: &str, text: &str, change: &str) -> String {
    let mut out = format!(
        "# Written by `ltvid init --kind {kind}` (ltvid {}). First: {change}.\n# `ltvid keys` prints every key; outputs go to out/<name>/ beside this file.\n",
        env!("CARGO_PKG_VERSION")
    );
    let mut in_output = false;
    for line in text.lines() {
        let header = line.trim_start().starts_with('[');
        if header {
            in_output = line.trim_start().starts_with("[output]");
        }
        if !in_output {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// Write the template of `kind` to `file`; an existing file is an error (never replaced).
pub fn init(kind: &str, file: &Path) -> Result<()> {
    let Some((_, text, change)) = TEMPLATES.iter().find(|t| t.0 == kind) else {
        anyhow::bail!("no template {kind:?}: one of {}", kinds().join(", "));
    };
    let mut handle = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(file)
        .with_context(|| {
            format!(
                "{}: cannot create it (an existing file is never replaced)",
                file.display()
            )
        })?;
    handle
        .write_all(template(kind, text, change).as_bytes())
        .with_context(|| format!("writing {}", file.display()))?;
    println!("wrote {} ({change})", file.display());
    Ok(())
}

/// The sections of docs/experiment.md: `(title, text)`, split at its `## ` headings.
fn sections() -> Vec<(&'static str, String)> {
    let mut out: Vec<(&'static str, String)> = Vec::new();
    for line in EXPERIMENT_DOC.lines() {
        if let Some(title) = line.strip_prefix("## ") {
            out.push((title, String::new()));
        }
        if let Some((_, text)) = out.last_mut() {
            text.push_str(line);
            text.push('\n');
        }
    }
    out
}

/// `ltvid keys [SECTION]`: without a section, the sections' titles; with one, every section
/// whose title contains it (`model`, `data`, `warnings`, `outputs`, ...).
pub fn keys(section: Option<&str>) -> Result<()> {
    let all = sections();
    let Some(wanted) = section else {
        println!("The experiment file's sections (`ltvid keys NAME` prints one):\n");
        for (title, _) in &all {
            println!("  {title}");
        }
        return Ok(());
    };
    let wanted = wanted.trim_matches(|c| c == '[' || c == ']').to_lowercase();
    let found: Vec<&String> = all
        .iter()
        .filter(|(title, _)| title.to_lowercase().contains(&wanted))
        .map(|(_, text)| text)
        .collect();
    if found.is_empty() {
        anyhow::bail!(
            "no section of the experiment file's documentation names {wanted:?}: `ltvid keys` lists them"
        );
    }
    for text in found {
        println!("{text}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every template parses as an experiment (its paths aside) and has no `[output]`.
    #[test]
    fn every_template_is_an_experiment_without_an_output_table() {
        for (kind, text, change) in TEMPLATES {
            let written = template(kind, text, change);
            assert!(!written.contains("[output]"), "{kind}");
            assert!(written.contains("name = "), "{kind}");
            let parsed: toml::Value = toml::from_str(&written).unwrap();
            assert!(
                parsed.get("output").is_none() && parsed.get("model").is_some(),
                "{kind}"
            );
        }
    }

    #[test]
    fn the_sections_hold_the_key_tables() {
        let all = sections();
        let model = all.iter().find(|(t, _)| t.contains("[model]")).unwrap();
        assert!(model.1.contains("| `static_map` |") && model.1.contains("| `na`, `nb` |"));
        assert!(all.iter().any(|(t, _)| *t == "Warnings"));
    }
}
