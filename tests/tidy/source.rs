//! What the tidy rules read from a Rust source text: its functions with their lengths, and
//! the modules it refers to (`use` trees expanded, inline `crate::`, `super::` and
//! `self::` paths), resolved against the crate's module tree. A small reader of rustfmt's
//! layout, not a parser: comments and literals are blanked first, so a doc link or a
//! string is never an import.

use std::collections::{BTreeMap, BTreeSet};

/// `text` with comments, string and char literals replaced by spaces (lines kept, so
/// positions and line counts stay).
pub fn blank_comments_and_literals(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    let blank = |c: char| if c == '\n' { '\n' } else { ' ' };
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < chars.len() {
                if chars[i] == '/' && chars.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if chars[i] == '*' && chars.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(chars[i]));
                    i += 1;
                }
            }
        } else if c == '"' || (c == 'r' && matches!(next, Some('"') | Some('#'))) {
            i = blank_string(&chars, i, &mut out);
        } else if c == '\'' && is_char_literal(&chars, i) {
            out.push(' ');
            i += 1;
            while i < chars.len() && chars[i] != '\'' {
                if chars[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                out.push(' ');
                i += 1;
            }
            out.push(' ');
            i += 1;
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

/// A char literal starts at `i` (not a lifetime): `'x'` or `'\..'`.
fn is_char_literal(chars: &[char], i: usize) -> bool {
    matches!(
        (chars.get(i + 1), chars.get(i + 2)),
        (Some('\\'), _) | (Some(_), Some('\''))
    )
}

/// Blank the string literal (plain or raw) starting at `i`; the index after it.
fn blank_string(chars: &[char], mut i: usize, out: &mut String) -> usize {
    let raw = chars[i] == 'r';
    let mut hashes = 0;
    if raw {
        out.push(' ');
        i += 1;
        while chars.get(i) == Some(&'#') {
            hashes += 1;
            out.push(' ');
            i += 1;
        }
        if chars.get(i) != Some(&'"') {
            return i; // an identifier starting with r
        }
    }
    out.push(' ');
    i += 1;
    while i < chars.len() {
        let c = chars[i];
        if !raw && c == '\\' {
            out.push_str("  ");
            i += 2;
            continue;
        }
        if c == '"' && (0..hashes).all(|k| chars.get(i + 1 + k) == Some(&'#')) {
            for _ in 0..=hashes {
                out.push(' ');
            }
            return i + 1 + hashes;
        }
        out.push(if c == '\n' { '\n' } else { ' ' });
        i += 1;
    }
    i
}

/// `(name, lines)` of every function of a source text, tests included (rustfmt's layout:
/// a function ends at the first line that closes at its indentation, or at its own line
/// when it has no body). Any visibility (`pub(in path)` too) and qualifiers
/// (`const`, `async`, `unsafe`, `extern "C"`, `default`) are seen through.
pub fn functions(text: &str) -> Vec<(String, usize)> {
    let blanked = blank_comments_and_literals(text);
    let lines: Vec<&str> = blanked.lines().collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let trimmed = line.trim_start();
        let indent = line.len() - trimmed.len();
        let Some(name) = function_name(trimmed) else {
            continue;
        };
        let closing = format!("{}}}", " ".repeat(indent));
        let opens = line.matches('{').count();
        let balanced = opens > 0 && opens == line.matches('}').count();
        let own_line = |j: usize| j == i && (lines[j].trim_end().ends_with(';') || balanced);
        if let Some(end) = (i..lines.len()).find(|&j| lines[j].starts_with(&closing) || own_line(j))
        {
            out.push((name, end - i + 1));
        }
    }
    out
}

/// The function a line declares, after its visibility and qualifiers.
fn function_name(line: &str) -> Option<String> {
    let mut rest = line;
    loop {
        let before = rest;
        if let Some(r) = rest.strip_prefix("pub(") {
            rest = r.split_once(')')?.1.trim_start();
        }
        for word in ["pub ", "const ", "async ", "unsafe ", "default ", "extern "] {
            if let Some(r) = rest.strip_prefix(word) {
                rest = r.trim_start();
            }
        }
        // `extern "C"`'s ABI is blanked to spaces, trimmed above.
        if rest == before {
            break;
        }
    }
    let rest = rest.strip_prefix("fn ")?;
    let name: String = rest
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect();
    (!name.is_empty()).then_some(name)
}

/// Split `text` at the commas outside braces.
fn split_top_level(text: &str) -> Vec<&str> {
    let (mut depth, mut start, mut parts) = (0i32, 0, Vec::new());
    for (k, c) in text.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&text[start..k]);
                start = k + 1;
            }
            _ => {}
        }
    }
    parts.push(&text[start..]);
    parts
}

/// The full paths of a `use` tree (`a::{b, c::{d, e as f}}` gives `a::b`, `a::c::d`,
/// `a::c::e`); `self` in a group names the group's path.
pub fn expand_use_tree(tree: &str) -> Vec<String> {
    let tree: String = tree.split_whitespace().collect::<Vec<_>>().join(" ");
    let tree = tree.trim();
    let tree = tree.split(" as ").next().unwrap_or(tree).trim();
    if let Some(open) = tree.find('{') {
        let prefix = tree[..open].trim_end_matches("::").trim();
        let inner = tree[open + 1..].trim_end().trim_end_matches('}');
        let mut out = Vec::new();
        for part in split_top_level(inner) {
            for path in expand_use_tree(part) {
                let joined = match (prefix.is_empty(), path.as_str()) {
                    (true, _) => path.clone(),
                    (false, "self") => prefix.to_string(),
                    (false, _) => format!("{prefix}::{path}"),
                };
                out.push(joined);
            }
        }
        out.retain(|p| !p.is_empty());
        return out;
    }
    vec![tree.replace(' ', "")]
}

/// Every path a source text names through `use` (expanded) or inline from `crate::`,
/// `super::` or `self::` (comments and literals aside).
pub fn referenced_paths(text: &str) -> Vec<String> {
    let blanked = blank_comments_and_literals(text);
    let mut out = Vec::new();
    let bytes = blanked.as_bytes();
    let mut k = 0;
    while let Some(found) = blanked[k..].find("use ") {
        let at = k + found;
        k = at + 4;
        let word_start =
            at == 0 || !(bytes[at - 1].is_ascii_alphanumeric() || bytes[at - 1] == b'_');
        if !word_start {
            continue;
        }
        if let Some(end) = blanked[at..].find(';') {
            out.extend(expand_use_tree(&blanked[at + 4..at + end]));
        }
    }
    for root in ["crate::", "super::", "self::"] {
        let mut k = 0;
        while let Some(found) = blanked[k..].find(root) {
            let at = k + found;
            k = at + root.len();
            if at > 0
                && (bytes[at - 1].is_ascii_alphanumeric()
                    || bytes[at - 1] == b'_'
                    || bytes[at - 1] == b':')
            {
                continue;
            }
            let path: String = blanked[at..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
                .collect();
            out.push(path.trim_end_matches(':').to_string());
        }
    }
    out
}

/// The module a path names, seen from `module` (`crate::a::b` style): the longest prefix
/// of the resolved path that is one of `modules`.
pub fn resolve(module: &str, path: &str, modules: &BTreeSet<String>) -> Option<String> {
    let mut parts: Vec<&str> = module.split("::").collect();
    let mut segments = path.split("::").filter(|s| !s.is_empty()).peekable();
    match segments.peek().copied() {
        Some("crate") => {
            parts = vec!["crate"];
            segments.next();
        }
        Some("self") => {
            segments.next();
        }
        Some("super") => {
            while segments.peek() == Some(&"super") {
                segments.next();
                parts.pop();
            }
        }
        // A 2018 relative path: a child module of `module`, else an outside crate.
        Some(_) => {}
        None => return None,
    }
    let mut best = None;
    let mut current = parts.join("::");
    if modules.contains(&current) {
        best = Some(current.clone());
    }
    for segment in segments {
        current = format!("{current}::{segment}");
        if modules.contains(&current) {
            best = Some(current.clone());
        } else {
            break;
        }
    }
    let relative = !matches!(path.split("::").next(), Some("crate" | "self" | "super"));
    // A relative path that is not a child of this module names another crate.
    if relative && best.as_deref() == Some(module) {
        return None;
    }
    best
}

/// The module path (`crate::a::b`) of a source file of a crate whose sources are under
/// `src` (`src/a/b.rs` and `src/a/b/mod.rs` give `crate::a::b`; `lib.rs`, `main.rs`
/// give `crate`).
pub fn module_of(file_in_src: &str) -> String {
    let stem = file_in_src.trim_end_matches(".rs");
    let stem = stem
        .trim_end_matches("/mod")
        .trim_end_matches("lib")
        .trim_end_matches("main")
        .trim_end_matches('/');
    if stem.is_empty() {
        "crate".to_string()
    } else {
        format!("crate::{}", stem.replace('/', "::"))
    }
}

/// The modules each module of a crate refers to, other than itself and its own
/// descendants (a parent declaring or re-exporting its children is not a dependency on
/// them): `sources` maps a module path to its text.
pub fn module_graph(sources: &BTreeMap<String, String>) -> BTreeMap<String, BTreeSet<String>> {
    let modules: BTreeSet<String> = sources.keys().cloned().collect();
    sources
        .iter()
        .map(|(module, text)| {
            let (head, inline) = split_inline_module(text);
            let mut paths: Vec<(String, String)> = referenced_paths(head)
                .into_iter()
                .map(|p| (module.clone(), p))
                .collect();
            if let Some((name, body)) = inline {
                let inner = format!("{module}::{name}");
                paths.extend(
                    referenced_paths(body)
                        .into_iter()
                        .map(|p| (inner.clone(), p)),
                );
            }
            let targets = paths
                .iter()
                .filter_map(|(from, p)| resolve(from, p, &modules))
                .filter(|t| t != module && !t.starts_with(&format!("{module}::")))
                .collect();
            (module.clone(), targets)
        })
        .collect()
}

/// A file's text before its first inline module (`mod tests {`), and that module's name
/// and text: inside it `super::` names the file's own module.
fn split_inline_module(text: &str) -> (&str, Option<(String, &str)>) {
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let trimmed = line.trim_start();
        let declared = trimmed
            .strip_prefix("pub(crate) mod ")
            .or_else(|| trimmed.strip_prefix("pub mod "))
            .or_else(|| trimmed.strip_prefix("mod "));
        if let Some(rest) = declared
            && rest.trim_end().ends_with('{')
        {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            return (&text[..offset], Some((name, &text[offset..])));
        }
        offset += line.len();
    }
    (text, None)
}

/// A cycle of the graph, as the modules along it, when there is one.
pub fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(node.to_string(), 1);
        stack.push(node.to_string());
        for next in graph.get(node).into_iter().flatten() {
            match state.get(next.as_str()).copied().unwrap_or(0) {
                1 => {
                    let from = stack.iter().position(|s| s == next).unwrap();
                    let mut cycle = stack[from..].to_vec();
                    cycle.push(next.clone());
                    return Some(cycle);
                }
                0 => {
                    if let Some(cycle) = visit(next, graph, state, stack) {
                        return Some(cycle);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(node.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for node in graph.keys() {
        if state.get(node.as_str()).copied().unwrap_or(0) == 0 {
            let mut stack = Vec::new();
            if let Some(cycle) = visit(node, graph, &mut state, &mut stack) {
                return Some(cycle);
            }
        }
    }
    None
}

/// The longest chain of imports in an acyclic graph, as its modules.
pub fn longest_chain(graph: &BTreeMap<String, BTreeSet<String>>) -> Vec<String> {
    fn chain(
        node: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        (memo, open): (&mut BTreeMap<String, Vec<String>>, &mut BTreeSet<String>),
    ) -> Vec<String> {
        if let Some(known) = memo.get(node) {
            return known.clone();
        }
        // A node already on the path closes a circle (the circle test names it): the
        // chain stops there instead of recursing without end.
        if !open.insert(node.to_string()) {
            return Vec::new();
        }
        let mut best = Vec::new();
        for next in graph.get(node).into_iter().flatten() {
            let candidate = chain(next, graph, (&mut *memo, &mut *open));
            if candidate.len() > best.len() {
                best = candidate;
            }
        }
        open.remove(node);
        best.insert(0, node.to_string());
        memo.insert(node.to_string(), best.clone());
        best
    }
    let (mut memo, mut open) = (BTreeMap::new(), BTreeSet::new());
    graph
        .keys()
        .map(|node| chain(node, graph, (&mut memo, &mut open)))
        .max_by_key(|c| c.len())
        .unwrap_or_default()
}
