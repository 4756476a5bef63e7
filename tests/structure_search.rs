//! The structure search (`[model]` lists, `input_intersample = "auto"`; `docs/method.md`,
//! "Choosing the structure") picks the truth's structure on the shipped simulations.

mod common;

use common::{codes, run_text};

/// The shipped experiment `file` with `edit` applied to its text, run (no files written).
fn run_edited(file: &str, edit: impl Fn(String) -> String) -> ltvid::pipeline::RunOutput {
    let text = std::fs::read_to_string(common::root().join("configs").join(file)).unwrap();
    let edited = edit(text.clone());
    assert_ne!(edited, text, "{file}: the edit changed nothing");
    run_text(&edited).unwrap()
}

#[test]
fn the_pendulum_gets_its_orders_and_varying_set_among_18_candidates() {
    let run = run_edited("pendulum.toml", |t| {
        t.replace(
            "na = 2\nnb = 0\nvarying = [\"a0\"]",
            "na = [1, 2, 3]\nnb = [0, 1]\nvarying = [[], [\"a0\"], [\"a0\", \"a1\"]]",
        )
    });
    let search = run.structure_search.as_ref().unwrap();
    assert_eq!(search.candidates.len(), 18);
    let chosen = &search.chosen().structure;
    assert_eq!(
        chosen.label(),
        "na=2 nb=0 fixed=b0 varying={a0} band_limited"
    );
    // The run goes on with the chosen structure.
    assert_eq!(run.estimate.names(), ["a0", "a1", "a2", "b0"]);
    // na = 3 explains the output as well (a3 cannot be told from 0): parsimony, no warning.
    assert!(codes(&run).is_empty(), "{:?}", codes(&run));
    let runner = search.candidates[search.runner_up.unwrap()]
        .as_ref()
        .unwrap();
    assert_eq!(runner.structure.na, 3);
    assert!(search.margin().unwrap().abs() < ltvid::pipeline::search::UNDECIDED_MARGIN);
}

#[test]
fn auto_intersample_follows_the_controller() {
    // The continuous PID's force is band-limited; the digital PID's is held.
    for (file, expected) in [
        ("pendulum.toml", "band_limited"),
        ("pendulum_noisy.toml", "zoh"),
    ] {
        let run = run_edited(file, |t| {
            let start = t.find("input_intersample = ").unwrap();
            let end = start + t[start..].find('\n').unwrap();
            format!("{}input_intersample = \"auto\"{}", &t[..start], &t[end..])
        });
        let search = run.structure_search.as_ref().unwrap();
        let label = search.chosen().structure.label();
        assert!(label.ends_with(expected), "{file}: {label}");
        assert!(codes(&run).is_empty(), "{file}: {:?}", codes(&run));
    }
}

#[test]
fn equivalent_normalisations_are_not_called_undecided() {
    // With nb = 0 and both constant, a2 = 1 and b0 = 1 give the same transfer functions:
    // the search picks one and says nothing.
    let run = run_edited("pendulum.toml", |t| {
        t.replace("fixed = \"b0\"", "fixed = [\"b0\", \"a<na>\"]")
    });
    let search = run.structure_search.as_ref().unwrap();
    assert_eq!(search.candidates.len(), 2);
    assert!(search.runner_up_difference().unwrap() < 0.01);
    assert!(codes(&run).is_empty(), "{:?}", codes(&run));
}

#[test]
fn a_search_in_large_signal_mode_is_refused_by_name() {
    let text = std::fs::read_to_string(common::root().join("configs/pendulum.toml")).unwrap();
    let text = text
        .replace("na = 2\n", "na = [2, 3]\n")
        .replace("mode = \"small_signal\"", "mode = \"large_signal\"");
    let err = run_text(&text).err().unwrap();
    assert!(
        err.contains("set [detrend] mode = \"small_signal\""),
        "{err}"
    );
}
