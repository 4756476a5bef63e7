//! The command line as a user meets it: exit codes, `--strict`, no output tree from a
//! failed run, and outputs that survive `kill -9` at any moment of a run.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn xtask() -> Command {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
}

fn repository() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ltvid-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// An experiment on the shipped example CSV writing to `out`, with `extra` estimator keys.
fn experiment(dir: &Path, name: &str, out: &Path, extra: &str, figures: bool) -> PathBuf {
    let text = format!(
        r#"name = "{name}"
[data]
csv = "{}"
[model]
na = 2
varying = ["a0"]
[estimator]
band_hz = [0.02, 4.0]
{extra}
[analysis]
figures = {figures}
[output]
dir = "{}"
"#,
        repository().join("configs/data/example.csv").display(),
        out.display()
    );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

fn run(file: &Path, strict: bool) -> std::process::Output {
    let mut command = xtask();
    command.arg("run").arg(file);
    if strict {
        command.arg("--strict");
    }
    command.output().unwrap()
}

#[test]
fn strict_turns_warnings_into_exit_code_3_after_writing() {
    let dir = scratch("strict");
    let clean = experiment(
        &dir,
        "clean",
        &dir.join("clean"),
        "length_scale_s = 40.0",
        false,
    );
    let doubtful = experiment(
        &dir,
        "doubtful",
        &dir.join("doubtful"),
        "length_scale_s = 40.0\niwls_iterations = 1",
        false,
    );
    assert_eq!(run(&clean, true).status.code(), Some(0));
    let plain = run(&doubtful, false);
    assert_eq!(plain.status.code(), Some(0));
    let stdout = String::from_utf8_lossy(&plain.stdout);
    assert!(stdout.contains("warning [iwls_not_converged]"), "{stdout}");
    let strict = run(&doubtful, true);
    assert_eq!(strict.status.code(), Some(3));
    assert!(
        String::from_utf8_lossy(&strict.stderr)
            .contains("--strict: 1 warning(s): iwls_not_converged")
    );
    let summary = std::fs::read_to_string(dir.join("doubtful/summary.json")).unwrap();
    assert!(
        summary.contains("\"code\": \"iwls_not_converged\""),
        "{summary}"
    );
    let report = std::fs::read_to_string(dir.join("doubtful/report.md")).unwrap();
    assert!(
        report.contains("## Warnings\n\n- **iwls_not_converged**"),
        "{report}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_run_failing_after_parsing_creates_no_output_tree() {
    let dir = scratch("no-tree");
    let out = dir.join("deep/er/out");
    // A 2-s length scale makes the problem singular: the estimation fails.
    let file = experiment(&dir, "failing", &out, "length_scale_s = 2.0", false);
    let output = run(&file, false);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("singular"), "{stderr}");
    assert!(!dir.join("deep").exists(), "nothing created");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The deterministic files of a run directory (summary.json carries timings).
/// The CSV outputs of the run in `dir`, `None` unless all are there with the manifest (the
/// manifest itself differs between runs: it holds the checksum of summary.json's timings).
fn fingerprint(dir: &Path) -> Option<Vec<Vec<u8>>> {
    if !dir.join(".ltvid-output").is_file() {
        return None;
    }
    ["data.csv", "coefficients.csv", "poles.csv"]
        .iter()
        .map(|name| std::fs::read(dir.join(name)).ok())
        .collect()
}

#[test]
fn kill_9_at_any_moment_leaves_the_old_run_or_the_new_one_whole() {
    let dir = scratch("kill");
    let references = [
        experiment(
            &dir,
            "ref_a",
            &dir.join("ref_a"),
            "length_scale_s = 40.0",
            true,
        ),
        experiment(
            &dir,
            "ref_b",
            &dir.join("ref_b"),
            "length_scale_s = 30.0",
            true,
        ),
    ];
    let mut expected = Vec::new();
    let mut duration = Duration::ZERO;
    for (file, name) in references.iter().zip(["ref_a", "ref_b"]) {
        let start = Instant::now();
        assert!(run(file, false).status.success());
        duration = duration.max(start.elapsed());
        expected.push(fingerprint(&dir.join(name)).unwrap());
    }
    assert_ne!(expected[0], expected[1]);
    let target = dir.join("shared");
    let files = [
        experiment(&dir, "a", &target, "length_scale_s = 40.0", true),
        experiment(&dir, "b", &target, "length_scale_s = 30.0", true),
    ];
    assert!(run(&files[0], false).status.success());
    let kills = 12;
    for k in 0..kills {
        let mut child = xtask()
            .arg("run")
            .arg(&files[(k + 1) % 2])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(duration.mul_f64(k as f64 / kills as f64 * 1.2));
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        // Either the target holds a whole run, or the swap was cut between its renames and
        // the previous run waits whole beside it (the next run restores it).
        let state = match fingerprint(&target) {
            Some(found) => found,
            None => {
                let previous = std::fs::read_dir(&dir)
                    .unwrap()
                    .flatten()
                    .find(|e| {
                        e.file_name()
                            .to_string_lossy()
                            .starts_with(".shared.previous-")
                    })
                    .unwrap_or_else(|| panic!("kill {k}: no run in place and none aside"));
                fingerprint(&previous.path()).expect("the previous run is whole")
            }
        };
        assert!(
            state == expected[0] || state == expected[1],
            "kill {k}: the outputs mix two runs"
        );
    }
    assert!(run(&files[0], false).status.success());
    assert_eq!(fingerprint(&target).unwrap(), expected[0]);
    let leftovers: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with(".shared.") && n != ".shared.lock")
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn two_runs_into_one_directory_at_once_never_mix() {
    let dir = scratch("concurrent");
    let target = dir.join("shared");
    let files = [
        experiment(&dir, "a", &target, "length_scale_s = 40.0", true),
        experiment(&dir, "b", &target, "length_scale_s = 30.0", true),
    ];
    let mut outcomes = Vec::new();
    for _ in 0..6 {
        let children: Vec<_> = files
            .iter()
            .map(|file| {
                xtask()
                    .arg("run")
                    .arg(file)
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for child in children {
            let output = child.wait_with_output().unwrap();
            let stderr = String::from_utf8_lossy(&output.stderr).to_string();
            // Either it wrote, or it found the other one writing and said so.
            assert!(
                output.status.success() || stderr.contains("another ltvid run is writing to"),
                "{stderr}"
            );
            outcomes.push(output.status.success());
        }
        let summary = std::fs::read_to_string(target.join("summary.json")).unwrap();
        let name = if summary.contains("\"name\": \"a\"") {
            "a"
        } else {
            "b"
        };
        // The whole directory is the run that wrote last: its coefficients match a
        // directory written by that configuration alone.
        let alone = dir.join(format!("alone_{name}"));
        if !alone.exists() {
            let file = experiment(
                &dir,
                &format!("alone_{name}"),
                &alone,
                if name == "a" {
                    "length_scale_s = 40.0"
                } else {
                    "length_scale_s = 30.0"
                },
                true,
            );
            assert!(run(&file, false).status.success());
        }
        assert_eq!(fingerprint(&target), fingerprint(&alone), "mixed outputs");
    }
    assert!(outcomes.iter().any(|ok| *ok));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `xtask simulate FILE --out <scratch>/out`, which must succeed: the scratch dir and `out`.
fn simulate_into(name: &str, file: &str) -> (PathBuf, PathBuf) {
    let dir = scratch(name);
    let out = dir.join("out");
    let status = xtask()
        .arg("simulate")
        .arg(repository().join(file))
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success(), "xtask simulate {file}");
    (dir, out)
}

#[test]
fn an_estimation_failure_says_each_sentence_once() {
    let dir = scratch("once");
    let file = experiment(&dir, "short", &dir.join("o"), "length_scale_s = 2.0", false);
    let output = run(&file, false);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    for sentence in ["length_scale_s", "singular or numerically rank deficient"] {
        assert_eq!(stderr.matches(sentence).count(), 1, "{sentence}: {stderr}");
    }
    assert!(!dir.join("o").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn simulate_without_out_never_replaces_a_runs_results() {
    // The experiment and its default output directory (no `[output]`: `out/<name>` beside
    // the file) in a scratch folder.
    let dir = scratch("simulate-default");
    let text = std::fs::read_to_string(repository().join("configs/data/example_source.toml"))
        .unwrap()
        .split("[output]")
        .next()
        .unwrap()
        .to_string();
    let file = dir.join("example.toml");
    std::fs::write(&file, &text).unwrap();
    let run_dir = dir.join("out/example_source");
    std::fs::create_dir_all(&run_dir).unwrap();
    std::fs::write(run_dir.join("results-i-keep.txt"), b"mine").unwrap();
    let output = xtask().arg("simulate").arg(&file).output().unwrap();
    assert!(output.status.success(), "{output:?}");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains("out/example_source-simulated/data.csv"),
        "{stdout}"
    );
    assert!(dir.join("out/example_source-simulated/truth.csv").is_file());
    assert_eq!(
        std::fs::read(run_dir.join("results-i-keep.txt")).unwrap(),
        b"mine"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_shipped_example_data_regenerates_to_the_byte() {
    let (dir, out) = simulate_into("regenerate", "configs/data/example_source.toml");
    for (made, shipped) in [
        ("data.csv", "example.csv"),
        ("truth.csv", "example_truth.csv"),
    ] {
        let bytes = std::fs::read(out.join(made)).unwrap();
        let expected = std::fs::read(repository().join("configs/data").join(shipped)).unwrap();
        assert!(
            bytes == expected,
            "{shipped} differs from what example_source.toml makes"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn simulate_writes_a_battery_record_and_its_impedance_truth() {
    let (dir, out) = simulate_into("battery", "configs/battery.toml");
    let data = std::fs::read_to_string(out.join("data.csv")).unwrap();
    assert!(data.starts_with("t,u,y,soc\n"));
    assert_eq!(data.lines().count(), 1 + 52_000);
    let truth = std::fs::read_to_string(out.join("truth_impedance.csv")).unwrap();
    assert!(truth.starts_with("t,f_hz,re,im\n"));
    assert_eq!(truth.lines().count(), 1 + 7 * 30);
    // The cell's impedance: a resistance of tens of milliohm with a capacitive part.
    let first: Vec<f64> = truth
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(
        first[2] > 0.01 && first[2] < 0.05 && first[3] < 0.0,
        "{first:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_readme_table_is_what_reproduce_writes() {
    let dir = scratch("reproduce");
    let status = xtask()
        .arg("reproduce")
        .arg("--out")
        .arg(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let written = std::fs::read_to_string(dir.join("results.md")).unwrap();
    let readme = std::fs::read_to_string(repository().join("README.md")).unwrap();
    let start = "cargo xtask reproduce` to out/results.md; a test checks they agree -->\n";
    let a = readme.find(start).expect("the README's results marker") + start.len();
    let b = a + readme[a..]
        .find("<!-- end results -->")
        .expect("the end marker");
    assert_eq!(
        &readme[a..b],
        written,
        "update the README's table from out/results.md"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `predict --strict` exits 3 when the prediction gives a warning: the example's own LPV
/// model predicts its record cleanly (0), the same model with `a0(p)` of the other sign
/// does not describe it (`prediction_poor_fit`, 3), the outputs written either way.
#[test]
fn predict_strict_turns_a_prediction_warning_into_exit_code_3() {
    let dir = scratch("predict-strict");
    let clean = experiment(
        &dir,
        "clean",
        &dir.join("clean"),
        "length_scale_s = 40.0",
        false,
    );
    assert_eq!(run(&clean, false).status.code(), Some(0));
    let model = dir.join("clean/lpv.json");
    let text = std::fs::read_to_string(&model).unwrap();
    let weights_at = text.find("\"weights\"").unwrap();
    let (head, tail) = text.split_at(weights_at);
    let end = tail.find(']').unwrap();
    let negated: String = tail[..end]
        .split(',')
        .map(|part| match part.trim().parse::<f64>() {
            Ok(v) => format!("{}", -v),
            Err(_) => {
                let (label, number) = part.rsplit_once('[').unwrap();
                format!("{label}[{}", -number.trim().parse::<f64>().unwrap())
            }
        })
        .collect::<Vec<_>>()
        .join(",");
    let wrong = dir.join("wrong.json");
    std::fs::write(&wrong, format!("{head}{negated}{}", &tail[end..])).unwrap();
    let predict = |model: &Path, out: &str| {
        xtask()
            .args(["predict"])
            .arg(model)
            .arg(&clean)
            .arg("--out")
            .arg(dir.join(out))
            .arg("--strict")
            .output()
            .unwrap()
    };
    let right = predict(&model, "right");
    assert_eq!(
        right.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&right.stderr)
    );
    let wrong = predict(&wrong, "wrong");
    assert_eq!(
        wrong.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&wrong.stderr)
    );
    assert!(String::from_utf8_lossy(&wrong.stderr).contains("prediction_poor_fit"));
    let summary = std::fs::read_to_string(dir.join("wrong/prediction.json")).unwrap();
    assert!(summary.contains("\"prediction_poor_fit\""), "{summary}");
    // Several records: each into `<out>/<name>`; one that fails is named, the others are
    // written, and the exit code is 1.
    let several = xtask()
        .args(["predict"])
        .arg(&model)
        .arg(&clean)
        .arg(dir.join("missing.toml"))
        .arg("--out")
        .arg(dir.join("several"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&several.stderr);
    assert_eq!(several.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("missing.toml"), "{stderr}");
    assert!(dir.join("several/clean/prediction.json").is_file());
}

/// A key of the wrong type is said once, on one line, with its line and column and in
/// words (not the parser's snippet and Rust type names again).
#[test]
fn a_toml_type_error_is_one_line_said_once() {
    let dir = scratch("toml-type");
    let file = experiment(
        &dir,
        "typed",
        &dir.join("out"),
        "length_scale_s = 40.0\niwls_iterations = -3",
        false,
    );
    let output = run(&file, false);
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains(
            "line 10, column 19: invalid value: integer `-3`, expected a whole number (0 or more)"
        ),
        "{stderr}"
    );
    assert!(
        !stderr.contains("usize") && !stderr.contains("TOML parse error"),
        "{stderr}"
    );
}

/// The binary alone: `init` writes a template whose run writes beside it, never replaces a
/// file, and `keys` prints a section from the binary.
#[test]
fn init_writes_a_template_that_runs_beside_itself_and_keys_prints_the_docs() {
    let dir = scratch("init");
    let run = |args: &[&str]| {
        xtask()
            .args(args)
            .current_dir(&dir)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .output()
            .unwrap()
    };
    let first = run(&["init", "--kind", "pendulum", "mine.toml"]);
    assert!(first.status.success(), "{first:?}");
    let written = std::fs::read_to_string(dir.join("mine.toml")).unwrap();
    assert!(!written.contains("[output]"));
    let again = run(&["init", "--kind", "csv", "mine.toml"]);
    assert_eq!(again.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&again.stderr).contains("never replaced"));
    assert_eq!(
        std::fs::read_to_string(dir.join("mine.toml")).unwrap(),
        written
    );
    let ran = run(&["run", "mine.toml"]);
    assert!(ran.status.success(), "{ran:?}");
    assert!(dir.join("out/pendulum/summary.json").is_file());
    let keys = run(&["keys", "model"]);
    let text = String::from_utf8_lossy(&keys.stdout);
    assert!(
        keys.status.success() && text.contains("| `static_map` |"),
        "{text}"
    );
    assert_eq!(run(&["keys", "no-such-section"]).status.code(), Some(1));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// An experiment of two records (the example CSV's halves): each record's run beside the
/// output directory, one model from both in it, and a list refused where one record is read.
#[test]
fn two_records_run_each_beside_and_pool_into_one_model() {
    let dir = scratch("pooled");
    let text = std::fs::read_to_string(repository().join("configs/data/example.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let rows: Vec<&str> = lines.collect();
    let (first, second) = rows.split_at(rows.len() / 2);
    for (name, part) in [("first", first), ("second", second)] {
        let body = std::iter::once(header).chain(part.iter().copied());
        std::fs::write(
            dir.join(format!("{name}.csv")),
            body.collect::<Vec<_>>().join("\n"),
        )
        .unwrap();
    }
    let out = dir.join("both");
    let file = dir.join("both.toml");
    std::fs::write(
        &file,
        format!(
            "name = \"both\"\n[data]\ncsv = [\"first.csv\", \"second.csv\"]\n[model]\nna = 2\nvarying = [\"a0\"]\n[estimator]\nband_hz = [0.02, 4.0]\nlength_scale_s = 40.0\n[analysis]\nfigures = false\nscheduling_kind = \"angle\"\n[output]\ndir = \"{}\"\n",
            out.display()
        ),
    )
    .unwrap();
    let output = run(&file, false);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(stdout.contains("one model from 2 records"), "{stdout}");
    for record in ["both_first", "both_second"] {
        assert!(dir.join(record).join("summary.json").is_file(), "{record}");
    }
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(
        summary.contains("\"both_first\"") && summary.contains("\"both_second\""),
        "{summary}"
    );
    let model = ltvid::pipeline::analyse::lpv_model::LpvModel::read(&out.join("lpv.json")).unwrap();
    assert_eq!(model.varying[0].name, "a0");
    // The pooled range holds both halves' (the record's whole swing).
    assert!(model.range[1] - model.range[0] > 1.0, "{:?}", model.range);
    // `predict` along the same list predicts each record beside the experiment's output.
    let predicted = xtask()
        .arg("predict")
        .arg(out.join("lpv.json"))
        .arg(&file)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&predicted.stdout);
    assert!(
        predicted.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&predicted.stderr)
    );
    for record in ["both-predicted_first", "both-predicted_second"] {
        assert!(
            dir.join(record).join("prediction.json").is_file(),
            "{record}: {stdout}"
        );
    }
    // A structure search cannot be pooled (each record could choose its own): named.
    let search = dir.join("search.toml");
    std::fs::write(
        &search,
        std::fs::read_to_string(&file)
            .unwrap()
            .replace("na = 2", "na = [1, 2]")
            .replace(
                &out.display().to_string(),
                &dir.join("s").display().to_string(),
            ),
    )
    .unwrap();
    let refused = run(&search, false);
    assert_eq!(refused.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(stderr.contains("one structure"), "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}
