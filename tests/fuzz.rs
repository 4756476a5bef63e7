//! Fuzzing the two readers of user files: any text into the experiment parser and any
//! bytes into the CSV reader give `Ok` or one clean one-line error, never a panic.

use crate::common::root;
use ltvid::pipeline::ExperimentConfig;
use ltvid::pipeline::config::DataConfig;
use ltvid::pipeline::data::read_csv;
use proptest::prelude::*;

fn shipped(name: &str) -> String {
    std::fs::read_to_string(root().join("configs").join(name)).unwrap()
}

/// `text` with the byte range `at..at + len` (clamped to char boundaries) replaced.
fn mutate(text: &str, at: usize, len: usize, with: &str) -> String {
    let mut start = at.min(text.len());
    while !text.is_char_boundary(start) {
        start -= 1;
    }
    let mut end = (start + len).min(text.len());
    while !text.is_char_boundary(end) {
        end += 1;
    }
    format!("{}{}{}", &text[..start], with, &text[end..])
}

fn parse(text: &str) -> Result<(), String> {
    ExperimentConfig::from_toml(text, "fuzz.toml", &root().join("configs"))
        .map(|_| ())
        .map_err(|e| e.to_string())
}

proptest! {
    // A fixed seed (the same cases on every run) and no failure files in the tree.
    #![proptest_config(ProptestConfig {
        cases: 400,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20261215),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn any_text_parses_or_gives_one_line(text in "\\PC{0,400}") {
        if let Err(e) = parse(&text) {
            prop_assert!(!e.contains('\n'), "{}", e);
        }
    }

    #[test]
    fn mutated_shipped_experiments_parse_or_give_one_line(
        file in prop::sample::select(vec!["pendulum.toml", "rrr_arm.toml", "example_csv.toml", "pendulum_noisy.toml"]),
        at in 0usize..4000,
        len in 0usize..12,
        with in prop::sample::select(vec!["", "=", "[", "]", "\"", "nan", "-1e309", "1e300", "0", "x = 1", "\n[simulate]\n", "[[a]]", "system = \"rrr_joint\"", "{", "'"]),
    ) {
        let text = mutate(&shipped(file), at, len, with);
        if let Err(e) = parse(&text) {
            prop_assert!(!e.contains('\n'), "{}", e);
        }
    }

    #[test]
    fn any_csv_bytes_read_or_give_one_line(
        bytes in prop::collection::vec(any::<u8>(), 0..600),
        head in prop::sample::select(vec!["", "t,u,y\n", "t,u,y,r\n"]),
    ) {
        let dir = std::env::temp_dir().join(format!("ltvid-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("fuzz.csv");
        let mut content = head.as_bytes().to_vec();
        content.extend(&bytes);
        std::fs::write(&path, content).unwrap();
        let config: DataConfig = toml::from_str("csv = \"fuzz.csv\"").unwrap();
        if let Err(e) = read_csv(&config, &dir) {
            prop_assert!(!e.to_string().contains('\n'), "{}", e);
        }
    }

    #[test]
    fn mutated_example_csv_reads_or_gives_one_line(
        at in 0usize..20_000,
        len in 0usize..40,
        with in prop::sample::select(vec!["", ",", "\n", "\"", "nan", "inf", "-", "1e400", ",,,", "\r\n", "t", "\u{feff}"]),
    ) {
        let text: String = std::fs::read_to_string(root().join("configs/data/example.csv"))
            .unwrap()
            .lines()
            .take(200)
            .collect::<Vec<_>>()
            .join("\n");
        let dir = std::env::temp_dir().join(format!("ltvid-fuzz-ex-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("fuzz.csv"), mutate(&text, at, len, with)).unwrap();
        let config: DataConfig = toml::from_str("csv = \"fuzz.csv\"").unwrap();
        if let Err(e) = read_csv(&config, &dir) {
            prop_assert!(!e.to_string().contains('\n'), "{}", e);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 32,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20261216),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// Values of the shipped CSV experiment replaced by odd numbers: the whole run (data,
    /// detrending, estimation, analysis) returns `Ok` or one clean error.
    #[test]
    fn odd_values_run_or_give_one_line(
        key in prop::sample::select(vec!["na", "nb", "terms", "length_scale_s", "iwls_iterations", "band_hz"]),
        value in prop::sample::select(vec!["0", "1", "3", "7", "1e-3", "0.5", "1e6", "-1", "[0.02, 9.99]", "[0.001, 0.002]", "[3.9, 4.0]", "\"auto\""]),
    ) {
        let text = shipped("example_csv.toml");
        let text: String = text
            .lines()
            .map(|line| match line.split_once('=') {
                Some((k, _)) if k.trim() == key => format!("{key} = {value}"),
                _ => line.to_string(),
            })
            .collect::<Vec<_>>()
            .join("\n");
        if let Ok(config) = ExperimentConfig::from_toml(&text, "fuzz.toml", &root().join("configs"))
            && let Err(e) = ltvid::pipeline::run_experiment(&config, &mut |_| {})
        {
            prop_assert!(!e.to_string().contains('\n'), "{}", e);
        }
    }
}
