//! Each tidy rule fails on a planted violation (a rule that passes everything guards
//! nothing).

use std::collections::{BTreeMap, BTreeSet};

use super::source::{
    expand_use_tree, find_cycle, functions, longest_chain, module_graph, referenced_paths,
};
use super::{
    crowded_folders, imports_against_the_stages, misplaced_paths, too_long, upward_dependencies,
};

fn graph_of(files: &[(&str, &str)]) -> BTreeMap<String, BTreeSet<String>> {
    let sources: BTreeMap<String, String> = files
        .iter()
        .map(|(m, t)| (m.to_string(), t.to_string()))
        .collect();
    module_graph(&sources)
}

#[test]
fn a_long_function_is_measured_wherever_it_is_and_however_it_is_declared() {
    let body = "    let x = 1;\n".repeat(90);
    for declaration in [
        "pub fn planted() {",
        "pub(in crate::pipeline) fn planted() {",
        "pub(crate) async fn planted() {",
        "const unsafe fn planted() {",
        "    pub(super) extern \"C\" fn planted() {",
    ] {
        let indent = declaration.len() - declaration.trim_start().len();
        let text = format!("{declaration}\n{body}{}}}\n", " ".repeat(indent));
        assert_eq!(
            functions(&text),
            vec![("planted".to_string(), 92)],
            "{declaration}"
        );
    }
    // After a test module's attribute too.
    let text = format!(
        "fn short() {{}}\n#[cfg(test)]\nmod tests {{\n    fn planted() {{\n{body}    }}\n}}\n"
    );
    assert!(functions(&text).contains(&("planted".to_string(), 92)));
    assert_eq!(too_long("src/x.rs", &text).len(), 1);
    // A file over the limit.
    assert_eq!(too_long("src/x.rs", &"\n".repeat(451)).len(), 1);
}

#[test]
fn a_dependency_up_the_levels_is_seen_renamed_or_target_specific() {
    for manifest in [
        "[package]\nname = \"ltvid-signals\"\n[dependencies]\nltvid-sim = { path = \"../sim\" }\n",
        "[package]\nname = \"ltvid-signals\"\n[dependencies]\nsim = { package = \"ltvid-sim\", path = \"../sim\" }\n",
        "[package]\nname = \"ltvid-sim\"\n[target.'cfg(unix)'.dependencies]\nltvid-analysis = { path = \"../analysis\" }\n",
        "[package]\nname = \"ltvid-sim\"\n[build-dependencies]\nltvid-estimator = { path = \"../estimator\" }\n",
    ] {
        let value: toml::Value = toml::from_str(manifest).unwrap();
        assert_eq!(upward_dependencies(&value).len(), 1, "{manifest}");
    }
    // A dev-dependency may go sideways: the estimator's tests use the simulator.
    let value: toml::Value = toml::from_str(
        "[package]\nname = \"ltvid-estimator\"\n[dev-dependencies]\nltvid-sim = { path = \"../sim\" }\n",
    )
    .unwrap();
    assert!(upward_dependencies(&value).is_empty());
}

#[test]
fn use_trees_expand_and_comments_or_strings_are_no_imports() {
    assert_eq!(
        expand_use_tree("crate::a::{\n    b::{self, C},\n    d as e,\n}"),
        vec!["crate::a::b", "crate::a::b::C", "crate::a::d"]
    );
    let text =
        "/// see [`crate::pipeline::run`]\nlet s = \"super::later\";\nuse super::x::{y, z};\n";
    assert_eq!(
        referenced_paths(text),
        vec!["super::x::y", "super::x::z", "super::x"]
    );
}

#[test]
fn a_circle_of_three_files_through_absolute_paths_is_seen() {
    let graph = graph_of(&[
        ("crate::pipeline", "pub mod a;\npub mod b;\npub mod c;\n"),
        ("crate::pipeline::a", "use crate::pipeline::b::Thing;\n"),
        ("crate::pipeline::b", "fn f() { crate::pipeline::c::g() }\n"),
        ("crate::pipeline::c", "use super::{a::Other, b};\n"),
    ]);
    let cycle = find_cycle(&graph).expect("the planted circle");
    assert_eq!(cycle.len(), 4, "{cycle:?}");
    // A test module's `super::*` is the file itself, and a parent re-exporting its
    // children is no circle.
    let graph = graph_of(&[
        ("crate::pipeline", "pub use a::Thing;\n"),
        (
            "crate::pipeline::a",
            "use super::PipelineError;\n#[cfg(test)]\nmod tests {\n    use super::*;\n}\n",
        ),
    ]);
    assert_eq!(find_cycle(&graph), None);
}

#[test]
fn an_import_from_a_later_stage_is_seen() {
    let graph = graph_of(&[
        ("crate::pipeline", ""),
        (
            "crate::pipeline::warning",
            "use crate::pipeline::config::X;\n",
        ),
        ("crate::pipeline::config", ""),
        (
            "crate::pipeline::data",
            "use crate::pipeline::config::ExperimentConfig;\n",
        ),
        (
            "crate::pipeline::model",
            "use crate::pipeline::outputs::staging::check_name;\n",
        ),
        ("crate::pipeline::outputs", ""),
        ("crate::pipeline::outputs::staging", ""),
    ]);
    let against = imports_against_the_stages(&graph);
    assert_eq!(against.len(), 2, "{against:?}");
    assert!(against[0].contains("model imports the later crate::pipeline::outputs::staging"));
    assert!(against[1].contains("warning imports the later crate::pipeline::config"));
}

#[test]
fn a_chain_of_nine_files_is_measured() {
    let files: Vec<(String, String)> = (0..9)
        .map(|k| {
            (
                format!("crate::pipeline::m{k}"),
                match k {
                    8 => String::new(),
                    _ => format!("use super::m{}::X;\n", k + 1),
                },
            )
        })
        .collect();
    let borrowed: Vec<(&str, &str)> = files
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    assert_eq!(longest_chain(&graph_of(&borrowed)).len(), 9);
}

/// A circle of imports ends the chain where it closes (the circle test names it), where the
/// measure recursed without end and overflowed the test binary's stack.
#[test]
fn a_chain_through_a_circle_ends_where_the_circle_closes() {
    let files = [
        ("crate::pipeline::m0", "use super::m1::X;\n"),
        ("crate::pipeline::m1", "use super::m2::X;\n"),
        ("crate::pipeline::m2", "use super::m0::X;\n"),
    ];
    assert_eq!(longest_chain(&graph_of(&files)).len(), 3);
}

#[test]
fn a_crowded_folder_and_a_concept_split_in_two_files_are_seen() {
    let mut files: Vec<String> = (0..11)
        .map(|k| format!("src/pipeline/model/f{k}.rs"))
        .collect();
    assert_eq!(crowded_folders(&files).len(), 1);
    files.truncate(3);
    files.push("src/pipeline/model/f0_figure.rs".to_string());
    assert_eq!(crowded_folders(&files).len(), 1);
}

#[test]
fn a_codemap_path_is_checked_where_the_doc_puts_it() {
    let tree: Vec<String> = [
        "crates/",
        "crates/signals/",
        "crates/signals/src/dft.rs",
        "crates/sim/",
        "crates/sim/src/dft.rs",
        "crates/sim/src/a/mod.rs",
        "crates/sim/src/b/mod.rs",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let doc = "- `crates/signals`: `dft.rs` ok\n- `crates/sim`: `dft.rs` ok, `mod.rs` ambiguous, `gone.rs`\n- `crates/nowhere/x.rs`\n- `crates/signals`: `src/sim.rs` absolute and missing\n";
    assert_eq!(
        misplaced_paths(doc, &tree),
        vec![
            "mod.rs (in crates/sim)",
            "gone.rs (in crates/sim)",
            "crates/nowhere/x.rs",
            "src/sim.rs"
        ]
    );
}
