//! Data safety of the outputs: a run never touches its inputs, replaces the previous run
//! as a whole or not at all, leaves none of the old files behind, recovers from a killed
//! run, and refuses a second run into the same directory while the first writes.

use std::path::PathBuf;

use crate::common::{csv_experiment, names_in, root, run_text, snapshot, temp_dir};
use ltvid::pipeline::outputs::staging::{MARKER, OutputKind, Staging, replace_owned_file};
use ltvid::pipeline::{ExperimentConfig, run_experiment, write_outputs};

fn example() -> PathBuf {
    root().join("configs/data/example.csv")
}

#[test]
fn an_output_directory_holding_the_input_is_refused_and_the_input_is_untouched() {
    // The case that once moved a user's data: `[data] csv = "data.csv"` with
    // `[output] dir = "."`.
    let dir = temp_dir("input-in-output");
    std::fs::copy(example(), dir.join("data.csv")).unwrap();
    let text = csv_experiment(&PathBuf::from("data.csv"), &PathBuf::from("."), |t| t);
    std::fs::write(dir.join("case.toml"), &text).unwrap();
    let before = snapshot(&dir);
    let config = ExperimentConfig::read(&dir.join("case.toml")).unwrap();
    let run = run_experiment(&config, &mut |_| {}).unwrap();
    let err = write_outputs(&run, &config.output_dir(), false)
        .unwrap_err()
        .to_string();
    assert!(err.contains("contains the input"), "{err}");
    assert_eq!(snapshot(&dir), before, "the input directory is unchanged");
    // The same with the data beside the file and the output one level up.
    let nested = dir.join("sub");
    std::fs::create_dir_all(&nested).unwrap();
    std::fs::copy(example(), nested.join("data.csv")).unwrap();
    let text = csv_experiment(&PathBuf::from("sub/data.csv"), &dir, |t| t);
    let config = ExperimentConfig::from_toml(&text, "case.toml", &dir).unwrap();
    let run = run_experiment(&config, &mut |_| {}).unwrap();
    let err = write_outputs(&run, &dir, false).unwrap_err().to_string();
    assert!(err.contains("contains the input"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_failure_while_staging_leaves_the_previous_run_intact_and_no_staging_folder() {
    let parent = temp_dir("failed-write");
    let out = parent.join("run");
    let text = csv_experiment(&example(), &out, |t| t);
    let run = run_text(&text).unwrap();
    write_outputs(&run, &out, false).unwrap();
    let before = snapshot(&out);
    assert!(before.iter().any(|(n, _)| n == MARKER));
    {
        // A run that fails after staging four files (a failure on the fifth).
        let mut staging = Staging::new(&out, &[], OutputKind::Run).unwrap();
        for name in ["data.csv", "coefficients.csv", "poles.csv", "summary.json"] {
            staging.write(name, b"new and partial").unwrap();
        }
        assert!(staging.dir().exists());
    }
    assert_eq!(snapshot(&out), before, "every old file intact");
    assert_eq!(names_in(&parent), vec!["run"], "no staging left");
    std::fs::remove_dir_all(&parent).unwrap();
}

#[test]
fn a_run_writing_fewer_files_leaves_none_of_the_old_ones() {
    let parent = temp_dir("fewer-files");
    let out = parent.join("run");
    // First a simulated run with figures and truth.csv, then a CSV run without figures.
    let mut config = ExperimentConfig::read(&root().join("configs/pendulum.toml")).unwrap();
    config.analysis.validation = false;
    if let Some(ltvid::sim::Experiment::Pendulum(p)) = config.simulate.as_mut() {
        p.duration_s = 200.0;
    }
    let first = run_experiment(&config, &mut |_| {}).unwrap();
    write_outputs(&first, &out, true).unwrap();
    let old = names_in(&out);
    assert!(old.iter().any(|n| n.ends_with(".png")) && old.contains(&"truth.csv".into()));
    let second = run_text(&csv_experiment(&example(), &out, |t| t)).unwrap();
    let (written, _) = write_outputs(&second, &out, false).unwrap();
    let mut expected: Vec<String> = written
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().to_string())
        .collect();
    expected.push(MARKER.into());
    expected.sort();
    assert_eq!(names_in(&out), expected);
    assert!(
        !expected
            .iter()
            .any(|n| n.ends_with(".png") || n == "truth.csv")
    );
    std::fs::remove_dir_all(&parent).unwrap();
}

#[test]
fn a_swap_cut_between_its_two_renames_is_recovered_by_the_next_run() {
    let parent = temp_dir("killed-swap");
    let out = parent.join("run");
    let run = run_text(&csv_experiment(&example(), &out, |t| t)).unwrap();
    write_outputs(&run, &out, false).unwrap();
    let before = snapshot(&out);
    // What a SIGKILL between the renames leaves: the old run moved aside, no target, and
    // a staging folder of a dead process.
    std::fs::rename(&out, parent.join(".run.previous-4242")).unwrap();
    std::fs::create_dir_all(parent.join(".run.staging-4343")).unwrap();
    std::fs::write(parent.join(".run.staging-4343/data.csv"), b"half").unwrap();
    {
        let _staging = Staging::new(&out, &[], OutputKind::Run).unwrap();
        assert_eq!(snapshot(&out), before, "the previous run is back in place");
    }
    assert_eq!(names_in(&parent), vec!["run"]);
    write_outputs(&run, &out, false).unwrap();
    assert_eq!(names_in(&parent), vec!["run"]);
    std::fs::remove_dir_all(&parent).unwrap();
}

#[test]
fn a_second_run_into_a_directory_being_written_fails_naming_it() {
    let parent = temp_dir("locked");
    let out = parent.join("run");
    let first = Staging::new(&out, &[], OutputKind::Run).unwrap();
    let err = Staging::new(&out, &[], OutputKind::Run)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("another ltvid run is writing to"), "{err}");
    assert!(err.contains("run"), "{err}");
    drop(first);
    assert!(
        Staging::new(&out, &[], OutputKind::Run).is_ok(),
        "free again once the first is done"
    );
    std::fs::remove_dir_all(&parent).unwrap();
}

#[test]
fn a_directory_ltvid_did_not_write_is_not_replaced() {
    let dir = temp_dir("foreign");
    std::fs::write(dir.join("notes.txt"), b"mine").unwrap();
    let run = run_text(&csv_experiment(&example(), &dir, |t| t)).unwrap();
    let err = write_outputs(&run, &dir, false).unwrap_err().to_string();
    assert!(err.contains("holds `notes.txt`"), "{err}");
    assert_eq!(std::fs::read(dir.join("notes.txt")).unwrap(), b"mine");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_single_owned_file_replaces_only_what_ltvid_wrote_and_never_leaves_a_temporary() {
    let dir = temp_dir("owned-file");
    let path = dir.join("results.md");
    let header = "| quantity | this project | paper |\n";
    // A user's file of the same name is refused, untouched, and named.
    std::fs::write(&path, b"my own notes\n").unwrap();
    let err = replace_owned_file(&path, format!("{header}| a | 1 | 2 |\n").as_bytes(), header)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("was not written by ltvid") && err.contains("results.md"),
        "{err}"
    );
    assert_eq!(std::fs::read(&path).unwrap(), b"my own notes\n");
    // A file ltvid wrote (or none) is replaced whole.
    std::fs::remove_file(&path).unwrap();
    replace_owned_file(&path, format!("{header}first\n").as_bytes(), header).unwrap();
    replace_owned_file(&path, format!("{header}second\n").as_bytes(), header).unwrap();
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        format!("{header}second\n")
    );
    assert_eq!(names_in(&dir), vec!["results.md"], "no temporary left");
    // A directory of that name is refused.
    std::fs::remove_file(&path).unwrap();
    std::fs::create_dir(&path).unwrap();
    assert!(replace_owned_file(&path, header.as_bytes(), header).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}
