//! The installed `ltvid` binary: version, help, and the same exit codes and messages as
//! `cargo xtask` (both call `ltvid_cli::run_with_args`).

use std::process::Command;

fn ltvid() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ltvid"))
}

#[test]
fn version_and_help_name_the_binary() {
    let version = ltvid().arg("--version").output().unwrap();
    assert!(version.status.success());
    let text = String::from_utf8(version.stdout).unwrap();
    assert_eq!(text.trim(), format!("ltvid {}", env!("CARGO_PKG_VERSION")));
    let help = ltvid().args(["help", "run"]).output().unwrap();
    assert!(help.status.success());
    let text = String::from_utf8(help.stdout).unwrap();
    assert!(text.contains("Usage: ltvid run"), "{text}");
    assert!(text.contains("--strict"), "{text}");
}

#[test]
fn errors_exit_1_with_the_message_and_usage_errors_exit_2() {
    let missing = ltvid()
        .args(["run", "no-such-experiment.toml"])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(1));
    let stderr = String::from_utf8(missing.stderr).unwrap();
    assert!(stderr.starts_with("error: "), "{stderr}");
    assert!(stderr.contains("no-such-experiment.toml"), "{stderr}");
    let usage = ltvid().arg("frobnicate").output().unwrap();
    assert_eq!(usage.status.code(), Some(2));
    assert!(
        String::from_utf8(usage.stderr)
            .unwrap()
            .contains("Usage: ltvid")
    );
}

#[test]
fn the_library_entry_takes_the_program_name_for_cargo_xtask() {
    // `cargo xtask` is the same parser under another name.
    assert_eq!(
        ltvid_cli::run_with_args("cargo xtask", ["cargo xtask", "--version"]),
        0
    );
    assert_eq!(
        ltvid_cli::run_with_args("cargo xtask", ["cargo xtask", "run"]),
        2
    );
}

#[test]
fn predict_names_a_missing_model_file() {
    let out = ltvid()
        .args(["predict", "no-such-lpv.json", "no-such-experiment.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(stderr.contains("no-such-lpv.json"), "{stderr}");
}

/// A user with only the binary and an empty folder: `ltvid init` writes an experiment,
/// `ltvid run` runs it, and the outputs are beside it in `out/<name>/` (issue 38's goal).
#[test]
fn init_then_run_in_an_empty_folder_writes_the_outputs_beside_the_file() {
    let dir = std::env::temp_dir().join(format!("ltvid-binary-init-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let init = ltvid()
        .current_dir(&dir)
        .args(["init", "--kind", "pendulum", "mine.toml"])
        .output()
        .unwrap();
    assert!(
        init.status.success(),
        "{}",
        String::from_utf8_lossy(&init.stderr)
    );
    let again = ltvid()
        .current_dir(&dir)
        .args(["init", "--kind", "pendulum", "mine.toml"])
        .output()
        .unwrap();
    assert_eq!(
        again.status.code(),
        Some(1),
        "init never writes over a file"
    );
    let run = ltvid()
        .current_dir(&dir)
        .args(["run", "mine.toml"])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let outputs: Vec<_> = std::fs::read_dir(dir.join("out"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(outputs.len(), 1, "{outputs:?}");
    for file in ["summary.json", "report.md", "coefficients.csv", "lpv.json"] {
        assert!(
            outputs[0].join(file).is_file(),
            "{file} in {:?}",
            outputs[0]
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
