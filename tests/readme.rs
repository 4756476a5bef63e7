//! The README shows what the code does: its library example is `examples/from_vectors.rs`
//! (compiled and run by `cargo test`'s example build and by `cargo run --example`).

mod common;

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
