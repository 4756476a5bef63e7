//! Where in an experiment file a problem is: the line and column of a TOML error, the
//! offending key inside `[simulate]` (read through its `system` tag, which loses
//! positions), and the line of a key that failed a check after parsing.

use serde::Deserialize;

/// `origin: line L, column C: message` for a TOML error in `text`.
pub(crate) fn describe(e: &toml::de::Error, text: &str, origin: &str) -> String {
    let location = e.span().map(|span| {
        let before = &text[..span.start.min(text.len())];
        let line = before.matches('\n').count() + 1;
        let column = span.start - before.rfind('\n').map_or(0, |i| i + 1) + 1;
        format!("line {line}, column {column}: ")
    });
    format!(
        "{origin}: {}{}",
        location.unwrap_or_default(),
        plain_types(e.message().replace('\n', " ").trim())
    )
}

/// The parser's Rust type names in words a user knows.
fn plain_types(message: &str) -> String {
    message
        .replace("expected usize", "expected a whole number (0 or more)")
        .replace("expected u64", "expected a whole number (0 or more)")
        .replace("expected f64", "expected a number")
}

/// The error of the `[simulate]` table read as the variant its `system` names, with the
/// `system` line blanked (same line numbers), so that the error keeps the key's position;
/// `None` when the table reads cleanly or is not written as a `[simulate]` table.
pub(crate) fn simulate_error(text: &str) -> Option<toml::de::Error> {
    #[derive(Deserialize)]
    struct Only<T> {
        #[allow(dead_code)] // read for its errors only
        simulate: T,
    }
    let mut in_simulate = false;
    let mut blanked = String::with_capacity(text.len());
    let mut system = None;
    for line in text.split_inclusive('\n') {
        let trimmed = line.trim();
        if trimmed.starts_with('[') {
            let header = trimmed
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("");
            in_simulate = header.trim() == "simulate";
        }
        let value = trimmed
            .strip_prefix("system")
            .and_then(|rest| rest.trim_start().strip_prefix('='))
            .map(|v| {
                v.split('#')
                    .next()
                    .unwrap_or("")
                    .trim()
                    .trim_matches('"')
                    .to_string()
            });
        match value {
            Some(v) if in_simulate && system.is_none() => {
                system = Some(v);
                blanked.extend(line.chars().map(|c| if c == '\n' { c } else { ' ' }));
            }
            _ => blanked.push_str(line),
        }
    }
    match system?.as_str() {
        "pendulum" => toml::from_str::<Only<ltvid_sim::PendulumExperiment>>(&blanked).err(),
        "rrr_joint" => toml::from_str::<Only<ltvid_sim::JointExperiment>>(&blanked).err(),
        _ => None,
    }
}

/// The 1-based line of `key = ...` in `[table]` of the TOML `text`, when written there.
pub(crate) fn key_line(text: &str, table: &str, key: &str) -> Option<usize> {
    let mut current = String::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if let Some(header) = line.strip_prefix('[') {
            current = header
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim()
                .to_string();
            continue;
        }
        if current == table
            && let Some(rest) = line.strip_prefix(key)
            && rest.trim_start().starts_with('=')
        {
            return Some(i + 1);
        }
    }
    None
}
