//! The codebase's rules, checked (as rust-analyzer's tidy test): every path that
//! `docs/ARCHITECTURE.md` names exists, where it says; no source file over 450 lines and
//! no function over 80, tests included; no crate depends on a higher one (renamed and
//! target-specific dependencies too); no circle of imports between the modules of a
//! crate; the pipeline's stage folders import only earlier stages, hold at most 10 files
//! and chain at most 8 files deep; the applications' own builds resolve the test build's
//! features (`crates/feature-pins`). Each rule fails on a planted violation in a test of
//! its own (`planted.rs`). Offenders would be listed below with their current size: a new
//! offender, or an offender that grows, fails the test, naming it (the lists are empty).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use crate::common;

mod planted;
mod source;

const MAX_FILE_LINES: usize = 450;
const MAX_FUNCTION_LINES: usize = 80;

/// Files allowed over the limit, with their line counts: none (the list may only shrink;
/// an entry is a debt with its size).
const LONG_FILES: [(&str, usize); 0] = [];

/// Functions allowed over the limit, `(file, name, lines)`: none.
const LONG_FUNCTIONS: [(&str, &str, usize); 0] = [];

/// The workspace's crates from the bottom up: a crate may depend on lower levels only.
const LEVELS: [(&str, usize); 9] = [
    ("ltvid-feature-pins", 0),
    ("ltvid-signals", 0),
    ("ltvid-sim", 1),
    ("ltvid-estimator", 1),
    ("ltvid-analysis", 2),
    ("ltvid", 3),
    ("ltvid-cli", 4),
    ("ltvid-python", 4),
    ("xtask", 5),
];

/// The pipeline's stage folders in the order the data takes through them
/// (`docs/ARCHITECTURE.md`): a stage may import from earlier stages only. The pipeline's
/// own files (`mod.rs`, `warning.rs`) are the vocabulary every stage shares and import no
/// stage.
pub const STAGES: [&str; 12] = [
    "config",
    "data",
    "slow",
    "model",
    "analyse",
    "baselines",
    "checks",
    "run",
    "figures",
    "outputs",
    "predict",
    "pool",
];

/// The pipeline's own files beside `mod.rs`: the vocabulary every stage shares (the
/// warning type, the CSV table format).
const VOCABULARY: [&str; 2] = ["warning", "table"];

/// The most source files a folder of the pipeline may hold.
const MAX_FOLDER_FILES: usize = 10;

/// The longest chain of imports between the pipeline's files, in files.
const MAX_IMPORT_CHAIN: usize = 8;

/// Every file and directory of the repository (relative, `/`-separated), without
/// `target/`, `out/` and dot-directories (but `.ci/`, which the codemap names).
fn tree(root: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            if (name.starts_with('.') && name != ".ci")
                || name == "target"
                || name == "out"
                || name == "__pycache__"
            {
                continue;
            }
            let relative = path
                .strip_prefix(root)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            if path.is_dir() {
                out.push(format!("{relative}/"));
                stack.push(path);
            } else {
                out.push(relative);
            }
        }
    }
    out
}

/// The Rust source files of the crates (tests, benches and examples aside).
fn sources(root: &Path) -> Vec<String> {
    let mut files: Vec<String> = tree(root)
        .into_iter()
        .filter(|p| p.ends_with(".rs"))
        .filter(|p| {
            p.starts_with("src/")
                || p.starts_with("xtask/src/")
                || p.starts_with("python/src/")
                || (p.starts_with("crates/") && p.contains("/src/"))
        })
        .collect();
    files.sort();
    files
}

/// The repository's top-level folders: a path starting with one is from the top.
const TOP_FOLDERS: [&str; 10] = [
    "crates/",
    "src/",
    "python/",
    "xtask/",
    "docs/",
    "configs/",
    "tests/",
    "examples/",
    "benches/",
    ".ci/",
];

/// A path-like token of the codemap: backticked, with an extension or a trailing `/`, or
/// under a top-level folder.
fn is_path(token: &str) -> bool {
    let extension = [".rs", ".md", ".toml", ".py", ".pyi", ".ttf", ".txt"];
    // What a run writes, not what the repository holds.
    let outputs = ["results.md", "report.md"];
    !token.contains(' ')
        && !outputs.contains(&token)
        && !token.starts_with("out/")
        && (TOP_FOLDERS.iter().any(|t| token.starts_with(t))
            || extension.iter().any(|e| token.ends_with(e))
            || (token.ends_with('/') && token.len() > 1))
        && token
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-./".contains(c))
}

/// A codemap path that the tree does not hold where the doc says: a path from the top of
/// the repository must exist as written; a shorter one names a file or folder inside the
/// top-level bullet it sits in (`- \`crates/signals\``, `- \`src/pipeline/config/\``) and
/// must name exactly one there.
pub fn misplaced_paths(doc: &str, tree: &[String]) -> Vec<String> {
    let mut context: Option<String> = None;
    let mut out = Vec::new();
    for line in doc.lines() {
        let tokens: Vec<&str> = line
            .split('`')
            .skip(1)
            .step_by(2)
            .filter(|t| is_path(t))
            .collect();
        if line.starts_with('#') {
            context = None; // a new section starts from the top
        }
        let top_level_bullet = line.starts_with("- `");
        for (k, token) in tokens.iter().enumerate() {
            let wanted = token.trim_end_matches('/');
            // A top-level bullet's first path is from the top of the repository.
            let leads = top_level_bullet && k == 0 && line.starts_with(&format!("- `{token}`"));
            let absolute = leads || TOP_FOLDERS.iter().any(|t| token.starts_with(t));
            if absolute {
                if !tree.iter().any(|p| p.trim_end_matches('/') == wanted) {
                    out.push(token.to_string());
                }
                if top_level_bullet && k == 0 {
                    context = Some(wanted.to_string());
                }
                continue;
            }
            let within = |p: &&String| {
                let p = p.trim_end_matches('/');
                context
                    .as_ref()
                    .is_none_or(|c| p.starts_with(&format!("{c}/")))
                    && (p == wanted || p.ends_with(&format!("/{wanted}")))
            };
            let mut found: Vec<&String> = tree.iter().filter(within).collect();
            if found.len() > 1 {
                // A crate's sources before its tests and benches of the same name.
                found.retain(|p| p.contains("src/"));
            }
            if found.len() != 1 {
                out.push(format!(
                    "{token} (in {})",
                    context.as_deref().unwrap_or("the top")
                ));
            }
        }
    }
    out
}

#[test]
fn every_path_the_architecture_doc_names_exists_where_it_says() {
    let root = common::root();
    let text = std::fs::read_to_string(root.join("docs/ARCHITECTURE.md")).unwrap();
    let missing = misplaced_paths(&text, &tree(&root));
    assert!(
        missing.is_empty(),
        "docs/ARCHITECTURE.md names paths that are missing or ambiguous where it names them: {missing:?}"
    );
}

/// The files over the line limit and the functions over theirs, as messages.
pub fn too_long(file: &str, text: &str) -> Vec<String> {
    let mut failures = Vec::new();
    let lines = text.lines().count();
    let allowed = LONG_FILES
        .iter()
        .find(|(f, _)| *f == file)
        .map_or(MAX_FILE_LINES, |(_, n)| *n);
    if lines > allowed {
        failures.push(format!("{file}: {lines} lines (limit {allowed})"));
    }
    for (name, length) in source::functions(text) {
        let allowed = LONG_FUNCTIONS
            .iter()
            .find(|(f, n, _)| *f == file && *n == name)
            .map_or(MAX_FUNCTION_LINES, |(_, _, n)| *n);
        if length > allowed {
            failures.push(format!(
                "{file}: fn {name} is {length} lines (limit {allowed})"
            ));
        }
    }
    failures
}

#[test]
fn no_file_or_function_is_longer_than_the_limits_or_its_listed_size() {
    let root = common::root();
    let failures: Vec<String> = sources(&root)
        .iter()
        .flat_map(|file| too_long(file, &std::fs::read_to_string(root.join(file)).unwrap()))
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The workspace crates a manifest depends on (normal, build, and target-specific, by
/// their package name when renamed); dev-dependencies aside (a test may use any crate).
pub fn dependencies_of(manifest: &toml::Value) -> Vec<String> {
    let mut tables = Vec::new();
    for kind in ["dependencies", "build-dependencies"] {
        tables.extend(manifest.get(kind).and_then(|d| d.as_table()));
        for target in manifest
            .get("target")
            .and_then(|t| t.as_table())
            .into_iter()
            .flat_map(|t| t.values())
        {
            tables.extend(target.get(kind).and_then(|d| d.as_table()));
        }
    }
    tables
        .into_iter()
        .flat_map(|table| table.iter())
        .map(|(key, spec)| {
            spec.get("package")
                .and_then(|p| p.as_str())
                .unwrap_or(key)
                .to_string()
        })
        .collect()
}

/// The dependencies of one manifest that go to its own level or above, as messages.
pub fn upward_dependencies(manifest: &toml::Value) -> Vec<String> {
    let level: BTreeMap<&str, usize> = LEVELS.into_iter().collect();
    let Some(name) = manifest
        .get("package")
        .and_then(|p| p.get("name"))
        .and_then(|n| n.as_str())
    else {
        return Vec::new();
    };
    let Some(own) = level.get(name) else {
        return vec![format!("{name}: not in the levels of this test")];
    };
    dependencies_of(manifest)
        .into_iter()
        .filter_map(|dependency| {
            let theirs = level.get(dependency.as_str())?;
            (theirs >= own && dependency != name)
                .then(|| format!("{name} (level {own}) depends on {dependency} (level {theirs})"))
        })
        .collect()
}

#[test]
fn no_crate_depends_on_a_higher_one() {
    let root = common::root();
    let failures: Vec<String> = tree(&root)
        .into_iter()
        .filter(|p| p.ends_with("Cargo.toml"))
        .flat_map(|p| {
            let text = std::fs::read_to_string(root.join(p)).unwrap();
            upward_dependencies(&toml::from_str(&text).unwrap())
        })
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The third-party crates of a `cargo tree` selection, each as `name version features`.
fn resolved_features(selection: &[&str]) -> BTreeSet<String> {
    let output = std::process::Command::new(env!("CARGO"))
        .args(["tree", "--prefix", "none", "-f", "{p} {f}"])
        .args(selection)
        .current_dir(common::root())
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "cargo tree {selection:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8(output.stdout)
        .unwrap()
        .lines()
        .filter(|line| !line.contains(" (/") && !line.trim().is_empty())
        .map(|line| line.trim_end_matches(" (*)").to_string())
        .collect()
}

/// `cargo xtask` (`-p xtask`), maturin (`-p ltvid-python`) and the figure-free check of
/// `.ci/run` resolve every third-party crate with the features of the workspace's test
/// build, so they reuse its artifacts (`crates/feature-pins/Cargo.toml` says why); a
/// dependency that brings a new feature into one of them fails here, naming it.
#[test]
fn the_applications_builds_resolve_the_test_builds_features() {
    let workspace = resolved_features(&["--workspace", "-e", "normal,build,dev"]);
    let selections: [&[&str]; 3] = [
        &["-p", "xtask", "-e", "normal,build"],
        &["-p", "ltvid-python", "-e", "normal,build"],
        &[
            "-p",
            "ltvid-analysis",
            "-p",
            "ltvid-feature-pins",
            "--no-default-features",
            "-e",
            "normal,build",
        ],
    ];
    for selection in selections {
        let differing: Vec<String> = resolved_features(selection)
            .difference(&workspace)
            .cloned()
            .collect();
        assert!(
            differing.is_empty(),
            "cargo tree {selection:?} resolves features the test build does not (pin them in crates/feature-pins): {differing:?}"
        );
    }
}

/// Each crate's sources as module path -> text (`src/` of the root package, of every
/// crate, of `xtask` and `python`), keyed by the crate's folder.
fn crate_sources(root: &Path) -> BTreeMap<String, BTreeMap<String, String>> {
    let mut crates: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    for file in sources(root) {
        let (crate_dir, in_src) = file.split_once("src/").unwrap();
        let text = std::fs::read_to_string(root.join(&file)).unwrap();
        crates
            .entry(crate_dir.to_string())
            .or_default()
            .insert(source::module_of(in_src), text);
    }
    crates
}

#[test]
fn no_crate_has_a_circle_of_imports_between_its_modules() {
    let root = common::root();
    for (crate_dir, modules) in crate_sources(&root) {
        let graph = source::module_graph(&modules);
        assert_eq!(
            source::find_cycle(&graph),
            None,
            "a circle of imports in {crate_dir}src/"
        );
    }
}

/// The stage of a pipeline module (`crate::pipeline::<stage>::...`): its index in
/// [`STAGES`], `None` for the pipeline's own files.
fn stage_of(module: &str) -> Option<usize> {
    let rest = module.strip_prefix("crate::pipeline::")?;
    let first = rest.split("::").next()?;
    STAGES.iter().position(|s| *s == first)
}

/// The imports of the pipeline that run against the stages' order, as messages.
pub fn imports_against_the_stages(graph: &BTreeMap<String, BTreeSet<String>>) -> Vec<String> {
    let mut out = Vec::new();
    for (from, targets) in graph
        .iter()
        .filter(|(m, _)| m.starts_with("crate::pipeline"))
    {
        for to in targets.iter().filter(|m| m.starts_with("crate::pipeline")) {
            let against = match (stage_of(from), stage_of(to)) {
                (None, Some(_)) => true,
                (Some(a), Some(b)) => b > a,
                _ => false,
            };
            if against {
                out.push(format!("{from} imports the later {to}"));
            }
        }
    }
    out
}

/// The pipeline's modules (its own files and its stages') and their imports among
/// themselves.
fn pipeline_graph(root: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let modules = crate_sources(root).remove("").unwrap();
    source::module_graph(&modules)
        .into_iter()
        .filter(|(m, _)| m.starts_with("crate::pipeline"))
        .map(|(m, targets)| {
            let inside = targets
                .into_iter()
                .filter(|t| t.starts_with("crate::pipeline"))
                .collect();
            (m, inside)
        })
        .collect()
}

#[test]
fn the_pipelines_stages_import_only_earlier_stages() {
    let graph = pipeline_graph(&common::root());
    let against = imports_against_the_stages(&graph);
    assert!(against.is_empty(), "{}", against.join("\n"));
    let folders: BTreeSet<&str> = graph
        .keys()
        .filter_map(|m| m.strip_prefix("crate::pipeline::"))
        .map(|m| m.split("::").next().unwrap())
        .collect();
    let unlisted: Vec<&&str> = folders
        .iter()
        .filter(|f| !STAGES.contains(f) && !VOCABULARY.contains(f))
        .collect();
    assert!(
        unlisted.is_empty(),
        "pipeline folders not in STAGES: {unlisted:?}"
    );
}

/// The chain counts files, the pipeline's own (`mod.rs`, `warning.rs`, `table.rs`) too.
#[test]
fn the_pipelines_longest_chain_of_imports_is_short() {
    let chain = source::longest_chain(&pipeline_graph(&common::root()));
    assert!(
        chain.len() <= MAX_IMPORT_CHAIN,
        "{} files deep (limit {MAX_IMPORT_CHAIN}): {}",
        chain.len(),
        chain.join(" -> ")
    );
}

/// The pipeline folders over [`MAX_FOLDER_FILES`] files, and the pairs of files of one
/// folder named as one concept (`report.rs` beside `report_checks.rs`), as messages.
pub fn crowded_folders(files: &[String]) -> Vec<String> {
    let mut by_dir: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
    for file in files.iter().filter(|f| f.starts_with("src/pipeline/")) {
        let (dir, name) = file.rsplit_once('/').unwrap();
        by_dir
            .entry(dir)
            .or_default()
            .push(name.trim_end_matches(".rs"));
    }
    let mut out = Vec::new();
    for (dir, names) in &by_dir {
        if names.len() > MAX_FOLDER_FILES {
            out.push(format!(
                "{dir}/ holds {} files (limit {MAX_FOLDER_FILES})",
                names.len()
            ));
        }
        for a in names {
            for b in names.iter().filter(|b| b.starts_with(&format!("{a}_"))) {
                out.push(format!(
                    "{dir}/{a}.rs and {dir}/{b}.rs: one concept in two files (make a folder)"
                ));
            }
        }
    }
    out
}

#[test]
fn no_pipeline_folder_is_crowded() {
    let crowded = crowded_folders(&sources(&common::root()));
    assert!(crowded.is_empty(), "{}", crowded.join("\n"));
}
