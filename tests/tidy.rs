//! The codebase's rules, checked (as rust-analyzer's tidy test): every path that
//! `docs/ARCHITECTURE.md` names exists; no source file over 450 lines and no function over
//! 80; no crate depends on a higher one; no two sibling source files import each other;
//! the applications' own builds resolve the test build's features (`crates/feature-pins`).
//! Today's offenders are listed below with their current size: a new offender, or an
//! offender that grows, fails the test, naming it (the lists may only shrink).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::common;

const MAX_FILE_LINES: usize = 450;
const MAX_FUNCTION_LINES: usize = 80;

/// Files allowed over the limit, with their line counts: none (the list may only shrink;
/// an entry is a debt with its size).
const LONG_FILES: [(&str, usize); 0] = [];

/// Functions allowed over the limit, `(file, name, lines)`: none.
const LONG_FUNCTIONS: [(&str, &str, usize); 0] = [];

/// Sibling files allowed to import each other (`a` uses `b` and `b` uses `a`): none.
const IMPORT_CYCLES: [(&str, &str); 0] = [];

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

/// Every file and directory of the repository (relative, `/`-separated), without
/// `target/`, `out/` and dot-directories.
fn tree(root: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            if name.starts_with('.') || name == "target" || name == "out" || name == "__pycache__" {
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

/// A path-like token of the codemap: backticked, with an extension or a trailing `/`, or
/// under a top-level folder.
fn is_path(token: &str) -> bool {
    let tops = [
        "crates/",
        "src/",
        "python/",
        "xtask/",
        "docs/",
        "configs/",
        "tests/",
        "examples/",
    ];
    let extension = [".rs", ".md", ".toml", ".py", ".pyi", ".ttf", ".txt"];
    // What a run writes, not what the repository holds.
    let outputs = ["results.md", "report.md"];
    !token.contains(' ')
        && !outputs.contains(&token)
        && !token.starts_with("out/")
        && (tops.iter().any(|t| token.starts_with(t))
            || extension.iter().any(|e| token.ends_with(e))
            || (token.ends_with('/') && token.len() > 1))
        && token
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-./".contains(c))
}

#[test]
fn every_path_the_architecture_doc_names_exists() {
    let root = common::root();
    let text = std::fs::read_to_string(root.join("docs/ARCHITECTURE.md")).unwrap();
    let tree = tree(&root);
    let missing: Vec<&str> = text
        .split('`')
        .skip(1)
        .step_by(2)
        .filter(|t| is_path(t))
        .filter(|t| {
            let wanted = t.trim_end_matches('/');
            !tree.iter().any(|p| {
                let p = p.trim_end_matches('/');
                p == wanted || p.ends_with(&format!("/{wanted}"))
            })
        })
        .collect();
    assert!(
        missing.is_empty(),
        "docs/ARCHITECTURE.md names missing paths: {missing:?}"
    );
}

/// `(name, lines)` of the non-test functions of a source text (rustfmt's layout: a
/// function ends at the first line that closes at its indentation).
fn functions(text: &str) -> Vec<(String, usize)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        if line.trim_start().starts_with("#[cfg(test)]") {
            break;
        }
        let trimmed = line.trim_start();
        let indent = line.len() - trimmed.len();
        let after_modifiers = trimmed
            .trim_start_matches("pub(crate) ")
            .trim_start_matches("pub(super) ")
            .trim_start_matches("pub ")
            .trim_start_matches("const ")
            .trim_start_matches("unsafe ");
        let Some(rest) = after_modifiers.strip_prefix("fn ") else {
            continue;
        };
        let name: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        let closing = format!("{}}}", " ".repeat(indent));
        if let Some(end) = (i..lines.len()).find(|j| {
            lines[*j].starts_with(&closing) || lines[*j].trim_end().ends_with(';') && *j == i
        }) {
            out.push((name, end - i + 1));
        }
    }
    out
}

#[test]
fn no_file_or_function_is_longer_than_the_limits_or_its_listed_size() {
    let root = common::root();
    let mut failures = Vec::new();
    for file in sources(&root) {
        let text = std::fs::read_to_string(root.join(&file)).unwrap();
        let lines = text.lines().count();
        let allowed = LONG_FILES
            .iter()
            .find(|(f, _)| *f == file)
            .map_or(MAX_FILE_LINES, |(_, n)| *n);
        if lines > allowed {
            failures.push(format!("{file}: {lines} lines (limit {allowed})"));
        }
        for (name, length) in functions(&text) {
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
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn no_crate_depends_on_a_higher_one() {
    let root = common::root();
    let level: BTreeMap<&str, usize> = LEVELS.into_iter().collect();
    let manifests: Vec<PathBuf> = tree(&root)
        .into_iter()
        .filter(|p| p.ends_with("Cargo.toml"))
        .map(|p| root.join(p))
        .collect();
    let mut failures = Vec::new();
    for manifest in manifests {
        let value: toml::Value =
            toml::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
        let Some(name) = value
            .get("package")
            .and_then(|p| p.get("name"))
            .and_then(|n| n.as_str())
        else {
            continue;
        };
        let Some(own) = level.get(name) else {
            failures.push(format!("{name}: not in the levels of this test"));
            continue;
        };
        for dependency in value
            .get("dependencies")
            .and_then(|d| d.as_table())
            .into_iter()
            .flat_map(|t| t.keys())
        {
            if let Some(theirs) = level.get(dependency.as_str())
                && theirs >= own
                && dependency != name
            {
                failures.push(format!(
                    "{name} (level {own}) depends on {dependency} (level {theirs})"
                ));
            }
        }
    }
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

/// The sibling modules `file` imports: `use super::x`, `super::x::`, and in a crate's
/// top-level files `crate::x`.
fn imported_siblings(file: &str, text: &str, siblings: &BTreeSet<String>) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let top_level = file.ends_with("src/lib.rs")
        || Path::new(file).parent().is_some_and(|p| p.ends_with("src"));
    for line in text.lines() {
        if line.trim_start().starts_with("#[cfg(test)]") {
            break;
        }
        if line.trim_start().starts_with("//") {
            continue; // a doc link is not an import
        }
        for prefix in ["super::", "crate::"] {
            if prefix == "crate::" && !top_level {
                continue;
            }
            for part in line.split(prefix).skip(1) {
                let name: String = part
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if siblings.contains(&name) {
                    out.insert(name);
                }
                if let Some(group) = part.strip_prefix('{') {
                    let inner = group.split('}').next().unwrap_or("");
                    for item in inner.split(',') {
                        let name: String = item
                            .trim()
                            .chars()
                            .take_while(|c| c.is_alphanumeric() || *c == '_')
                            .collect();
                        if siblings.contains(&name) {
                            out.insert(name);
                        }
                    }
                }
            }
        }
    }
    out
}

#[test]
fn no_two_sibling_files_import_each_other() {
    let root = common::root();
    let files = sources(&root);
    let mut by_dir: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for file in &files {
        let dir = Path::new(file)
            .parent()
            .unwrap()
            .to_string_lossy()
            .to_string();
        by_dir.entry(dir).or_default().push(file.clone());
    }
    let mut cycles = Vec::new();
    for (_, group) in by_dir {
        let module = |f: &str| {
            Path::new(f)
                .file_stem()
                .unwrap()
                .to_string_lossy()
                .to_string()
        };
        let siblings: BTreeSet<String> = group
            .iter()
            .map(|f| module(f))
            .filter(|m| m != "mod" && m != "lib" && m != "main")
            .collect();
        let imports: BTreeMap<String, BTreeSet<String>> = group
            .iter()
            .filter(|f| !matches!(module(f).as_str(), "mod" | "lib" | "main"))
            .map(|f| {
                let text = std::fs::read_to_string(root.join(f)).unwrap();
                (module(f), imported_siblings(f, &text, &siblings))
            })
            .collect();
        for (a, uses) in &imports {
            for b in uses {
                if a < b && imports.get(b).is_some_and(|u| u.contains(a)) {
                    let dir = Path::new(&group[0])
                        .parent()
                        .unwrap()
                        .to_string_lossy()
                        .to_string();
                    cycles.push((format!("{dir}/{a}.rs"), format!("{dir}/{b}.rs")));
                }
            }
        }
    }
    let unlisted: Vec<_> = cycles
        .iter()
        .filter(|(a, b)| {
            !IMPORT_CYCLES
                .iter()
                .any(|(x, y)| (x, y) == (&a.as_str(), &b.as_str()))
        })
        .collect();
    assert!(
        unlisted.is_empty(),
        "sibling files importing each other: {unlisted:?}"
    );
}

#[test]
fn the_rules_fail_on_planted_violations() {
    // A long function is measured as such.
    let body = "    let x = 1;\n".repeat(90);
    let planted = format!("pub fn planted() {{\n{body}}}\n");
    assert_eq!(functions(&planted), vec![("planted".to_string(), 92)]);
    // A cycle between two siblings is seen.
    let siblings: BTreeSet<String> = ["alpha", "beta"].iter().map(|s| s.to_string()).collect();
    assert!(
        imported_siblings(
            "src/pipeline/alpha.rs",
            "use super::beta::Thing;\n",
            &siblings
        )
        .contains("beta")
    );
    assert!(
        imported_siblings(
            "src/pipeline/beta.rs",
            "use super::{alpha, gamma};\n",
            &siblings
        )
        .contains("alpha")
    );
    // A stale path of the codemap is one.
    assert!(is_path("src/pipeline/gone.rs") && !is_path("1/N") && !is_path("B/A"));
}
