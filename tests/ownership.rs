//! A run never deletes what ltvid did not write: it replaces only the files listed in the
//! previous run's manifest, unchanged, and refuses, naming the first foreign entry and
//! before any work, a directory holding anything else.

use crate::common;

use std::path::{Path, PathBuf};

use crate::common::{csv_experiment, parse, root, run_text, snapshot, temp_dir};
use ltvid::pipeline::outputs::staging::{MARKER, Manifest, OutputKind, Staging, check_target};
use ltvid::pipeline::{RunOutput, write_outputs};

fn example() -> PathBuf {
    root().join("configs/data/example.csv")
}

/// A run of the shipped example (figures off) meant for `out`.
fn example_run(out: &Path) -> RunOutput {
    run_text(&csv_experiment(&example(), out, |t| t)).unwrap()
}

/// The refusal of writing `run` into `out`, after checking that nothing there changed.
fn refused(run: &RunOutput, out: &Path) -> String {
    let before = snapshot(out);
    let early = check_target(out, &[], OutputKind::Run)
        .unwrap_err()
        .to_string();
    let late = write_outputs(run, out, false).unwrap_err().to_string();
    assert_eq!(early, late, "the early check and the write refuse alike");
    assert_eq!(
        snapshot(out),
        before,
        "nothing in {} changed",
        out.display()
    );
    late
}

#[test]
fn a_users_figures_and_summary_without_a_manifest_are_refused_by_name() {
    // Names ltvid itself writes, but no manifest: the old rule took these for an output.
    let dir = temp_dir("user-files");
    for name in ["thesis.png", "diagram.svg", "summary.json"] {
        std::fs::write(dir.join(name), name.as_bytes()).unwrap();
    }
    let err = refused(&example_run(&dir), &dir);
    assert!(
        err.contains("`diagram.svg`") && err.contains("no .ltvid-output manifest"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_file_or_folder_added_to_an_earlier_output_is_refused_by_name() {
    let parent = temp_dir("added");
    let out = parent.join("run");
    let run = example_run(&out);
    write_outputs(&run, &out, false).unwrap();
    std::fs::write(out.join("notes.txt"), b"mine").unwrap();
    let err = refused(&run, &out);
    assert!(
        err.contains("`notes.txt`, which ltvid did not write"),
        "{err}"
    );
    std::fs::remove_file(out.join("notes.txt")).unwrap();
    std::fs::create_dir_all(out.join("analysis")).unwrap();
    std::fs::write(out.join("analysis/plot.py"), b"import ltvid").unwrap();
    let err = refused(&run, &out);
    assert!(err.contains("`analysis`, which is not a file"), "{err}");
    std::fs::remove_dir_all(&parent).unwrap();
}

#[test]
fn a_file_changed_after_ltvid_wrote_it_is_refused() {
    let parent = temp_dir("changed");
    let out = parent.join("run");
    let run = example_run(&out);
    write_outputs(&run, &out, false).unwrap();
    let mut report = std::fs::read_to_string(out.join("report.md")).unwrap();
    report.push_str("\nMy conclusions.\n");
    std::fs::write(out.join("report.md"), report).unwrap();
    let err = refused(&run, &out);
    assert!(err.contains("`report.md` was changed"), "{err}");
    std::fs::remove_dir_all(&parent).unwrap();
}

#[test]
fn a_nested_run_is_never_deleted_by_a_run_into_its_parent() {
    // `--out res`, then `--out res/sweep`, then `--out res` again.
    let parent = temp_dir("nested");
    let res = parent.join("res");
    let sweep = res.join("sweep");
    let run = example_run(&res);
    write_outputs(&run, &res, false).unwrap();
    write_outputs(&example_run(&sweep), &sweep, false).unwrap();
    let err = refused(&run, &res);
    assert!(err.contains("`sweep`"), "{err}");
    assert!(sweep.join("coefficients.csv").exists());
    std::fs::remove_dir_all(&parent).unwrap();
}

#[test]
fn an_old_marker_or_another_commands_output_is_refused() {
    let parent = temp_dir("kinds");
    let out = parent.join("run");
    let run = example_run(&out);
    write_outputs(&run, &out, false).unwrap();
    let err = Staging::new(&out, &[], OutputKind::Simulate)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("the output of `run`, which `simulate` would replace"),
        "{err}"
    );
    // The plain-text marker of older versions lists nothing: refused.
    let legacy = parent.join("legacy");
    std::fs::create_dir_all(&legacy).unwrap();
    std::fs::write(legacy.join(MARKER), b"written by ltvid\n").unwrap();
    std::fs::write(legacy.join("data.csv"), b"t,u,y\n").unwrap();
    let err = refused(&run, &legacy);
    assert!(err.contains("is not an ltvid manifest"), "{err}");
    std::fs::remove_dir_all(&parent).unwrap();
}

#[test]
fn the_manifest_lists_every_file_with_its_size_and_checksum() {
    let parent = temp_dir("manifest");
    let out = parent.join("run");
    let (written, _) = write_outputs(&example_run(&out), &out, false).unwrap();
    let manifest: Manifest =
        serde_json::from_str(&std::fs::read_to_string(out.join(MARKER)).unwrap()).unwrap();
    assert_eq!(manifest.kind, OutputKind::Run);
    let listed: Vec<PathBuf> = manifest.files.iter().map(|f| out.join(&f.name)).collect();
    assert_eq!(listed, written);
    for file in &manifest.files {
        let bytes = std::fs::read(out.join(&file.name)).unwrap();
        assert_eq!(file.bytes, bytes.len() as u64, "{}", file.name);
        assert_eq!(file.crc32, crc32fast::hash(&bytes), "{}", file.name);
    }
    // Replaced as a whole by the next run, leaving no lock file or staging beside it.
    write_outputs(&example_run(&out), &out, false).unwrap();
    assert_eq!(common::names_in(&parent), vec!["run"]);
    std::fs::remove_dir_all(&parent).unwrap();
}

#[test]
fn an_empty_or_unusable_name_is_an_error_naming_the_key() {
    let long = "n".repeat(250);
    for (name, expected) in [
        ("", "name: is empty"),
        ("  ", "name: is empty"),
        ("a/b", "holds '/'"),
        ("..", "`..` is not usable"),
        (long.as_str(), "250 bytes long, above the limit 200"),
    ] {
        let text = csv_experiment(&example(), Path::new("o"), |t| {
            t.replace("name = \"case\"", &format!("name = \"{name}\""))
        });
        let err = parse(&text).unwrap_err();
        assert!(err.contains(expected), "{name:?}: {err}");
        assert!(err.starts_with("case.toml: line 1: name:"), "{err}");
    }
}

#[test]
fn a_too_long_output_name_is_refused_before_any_work() {
    // 250 bytes: the staging names derived from it would exceed the system's 255.
    let dir = temp_dir("long").join("r".repeat(250));
    let err = check_target(&dir, &[], OutputKind::Run)
        .unwrap_err()
        .to_string();
    assert!(err.contains("250 bytes long, above the limit 234"), "{err}");
}

#[test]
fn without_an_output_table_the_run_writes_beside_the_experiment_file() {
    let text = csv_experiment(&example(), Path::new("unused"), |t| {
        t.split("[output]").next().unwrap().to_string()
    });
    let config = parse(&text).unwrap();
    assert_eq!(config.output_dir(), root().join("configs/out/case"));
    assert_eq!(
        config.simulation_dir(),
        root().join("configs/out/case-simulated")
    );
}

/// An output path that is a symbolic link is refused before any work, naming it and where
/// it points: replacing the directory by renaming would move the link aside, leave it
/// under a staging name and fail every later run. The link and its target stay as they
/// were; writing into the target itself works.
#[cfg(unix)]
#[test]
fn an_output_path_that_is_a_symbolic_link_is_refused() {
    let dir = temp_dir("symlink-out");
    let real = dir.join("real");
    let link = dir.join("link");
    let run = example_run(&link);
    write_outputs(&run, &real, false).unwrap();
    std::os::unix::fs::symlink(&real, &link).unwrap();
    let before = snapshot(&dir);
    let message = refused(&run, &link);
    assert!(
        message.contains("is a symbolic link") && message.contains(&real.display().to_string()),
        "{message}"
    );
    assert_eq!(snapshot(&dir), before);
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    write_outputs(&run, &real, false).unwrap();
    // An empty output path is named as such.
    let message = check_target(Path::new(""), &[], OutputKind::Run)
        .unwrap_err()
        .to_string();
    assert!(message.contains("output directory is empty"), "{message}");
}
