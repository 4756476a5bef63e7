//! Errors of `run_record` said in the user's terms: the key path of their dict.

/// `message` with its place in the TOML text made from the user's dict (`the experiment:
/// line L, column C`) said as the dict's key path (`experiment["model"]["na"]`): the user
/// never saw that text.
pub(crate) fn with_key_path(message: &str, text: &str) -> String {
    let place = "the experiment: line ";
    let Some(start) = message.find(place) else {
        return message.to_string();
    };
    let rest = &message[start + place.len()..];
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    let Ok(line) = digits.parse::<usize>() else {
        return message.to_string();
    };
    let after_column = rest.find(": ").map_or(rest.len(), |i| i + 2);
    let mut table = Vec::new();
    for row in text.lines().take(line.saturating_sub(1)) {
        let row = row.trim();
        if let Some(header) = row.strip_prefix('[').and_then(|r| r.strip_suffix(']')) {
            table = header
                .split('.')
                .map(|s| s.trim().trim_matches('"').to_string())
                .collect();
        }
    }
    let row = text
        .lines()
        .nth(line.saturating_sub(1))
        .unwrap_or("")
        .trim();
    let mut path = table;
    if let Some((key, _)) = row.split_once('=') {
        path.push(key.trim().trim_matches('"').to_string());
    } else if let Some(header) = row.strip_prefix('[').and_then(|r| r.strip_suffix(']')) {
        path = header
            .split('.')
            .map(|s| s.trim().trim_matches('"').to_string())
            .collect();
    }
    let keys: String = path.iter().map(|k| format!("[{k:?}]")).collect();
    format!(
        "{}experiment{keys}: {}",
        &message[..start],
        &rest[after_column..]
    )
}
