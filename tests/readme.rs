//! The README shows what the code does: its library example is `examples/from_vectors.rs`
//! (compiled and run by `cargo test`'s example build and by `cargo run --example`).

use crate::common;

fn between<'a>(text: &'a str, start: &str, end: &str) -> &'a str {
    let a = text.find(start).unwrap_or_else(|| panic!("no `{start}`")) + start.len();
    let b = a + text[a..].find(end).unwrap_or_else(|| panic!("no `{end}`"));
    &text[a..b]
}

#[test]
fn the_readme_library_example_is_the_compiled_example() {
    let readme = std::fs::read_to_string(common::root().join("README.md")).unwrap();
    let example = std::fs::read_to_string(common::root().join("examples/from_vectors.rs")).unwrap();
    let shown = between(&readme, "```rust\n", "```\n<!-- end example -->");
    let body = &example[example.find("use ltvid::").unwrap()..];
    assert_eq!(
        shown, body,
        "README's example differs from examples/from_vectors.rs"
    );
}

/// The paragraphs of `text` outside fenced code and outside the generated results table,
/// with their first line's number.
fn prose_paragraphs(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let (mut current, mut start, mut fenced, mut generated) = (String::new(), 0, false, false);
    for (i, line) in text.lines().enumerate() {
        if line.starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if line.starts_with("<!-- results") {
            generated = true;
        }
        if line.starts_with("<!-- end results") {
            generated = false;
            continue;
        }
        if fenced || generated {
            continue;
        }
        if line.trim().is_empty() || line.starts_with("- ") || line.starts_with('#') {
            if !current.is_empty() {
                out.push((start, std::mem::take(&mut current)));
            }
            if line.trim().is_empty() || line.starts_with('#') {
                continue;
            }
        }
        if current.is_empty() {
            start = i + 1;
        }
        current.push_str(line);
        current.push('\n');
    }
    if !current.is_empty() {
        out.push((start, current));
    }
    out
}

/// A measured number in prose: digits followed by `%` or ` s` (seconds).
fn has_measured_number(paragraph: &str) -> bool {
    let bytes = paragraph.as_bytes();
    (1..bytes.len()).any(|i| {
        bytes[i - 1].is_ascii_digit()
            && (bytes[i] == b'%'
                || (bytes[i] == b' ' && bytes.get(i + 1) == Some(&b'%'))
                || (bytes[i] == b' '
                    && bytes.get(i + 1) == Some(&b's')
                    && !bytes.get(i + 2).is_some_and(|b| b.is_ascii_alphabetic())))
    })
}

/// Every measured number in the README's prose (outside the table that `reproduce` writes
/// and a test checks) is labelled with where it comes from: the paragraph names a command
/// (`cargo ...`, `ltvid ...`), a test or doc file, or the table itself.
#[test]
fn every_number_in_the_readme_prose_says_where_it_was_measured() {
    let readme = std::fs::read_to_string(common::root().join("README.md")).unwrap();
    let sources = [
        "`cargo ",
        "`ltvid ",
        "`time ",
        "tests/",
        "docs/",
        "the table",
        "python ",
    ];
    let unlabelled: Vec<String> = prose_paragraphs(&readme)
        .into_iter()
        .filter(|(_, p)| has_measured_number(p))
        .filter(|(_, p)| !sources.iter().any(|s| p.contains(s)))
        .map(|(line, p)| format!("line {line}: {}", p.lines().next().unwrap_or("")))
        .collect();
    assert!(
        unlabelled.is_empty(),
        "numbers without their source:\n{}",
        unlabelled.join("\n")
    );
}

#[test]
fn an_unlabelled_number_is_found() {
    let text = "Intro.\n\nThe fit is 0.98 and the error 1.2 % here.\n\n```\n5 %\n```\n";
    let found: Vec<_> = prose_paragraphs(text)
        .into_iter()
        .filter(|(_, p)| has_measured_number(p))
        .collect();
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!(found[0].0, 3);
    assert!(!has_measured_number("orders 1-4 and 2 states"));
    assert!(has_measured_number("took 13 s on 2 cores"));
}
