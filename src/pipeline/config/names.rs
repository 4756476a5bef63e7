//! The experiment's name: it names the default output directory, so it must be usable as a
//! directory name on any system.

/// The longest experiment `name` (bytes): it names the default output directory, and the
/// staging names derived from that need room.
pub const MAX_NAME_BYTES: usize = 200;

/// An experiment name usable as a directory name on any system: not empty, no path
/// separator or control character, not `.` or `..`, at most [`MAX_NAME_BYTES`].
pub(crate) fn check_name(name: &str) -> Result<(), String> {
    if name.trim().is_empty() {
        return Err("is empty: give the experiment a name (it names the default output directory out/<name>)".into());
    }
    if let Some(c) = name.chars().find(|c| {
        matches!(c, '/' | '\\' | ':' | '*' | '?' | '"' | '<' | '>' | '|') || c.is_control()
    }) {
        return Err(format!(
            "`{}` holds {c:?}, which a directory name cannot hold portably (use letters, digits, `-`, `_`, `.`)",
            name.escape_debug()
        ));
    }
    if name == "." || name == ".." || name != name.trim() {
        return Err(format!("`{name}` is not usable as a directory name"));
    }
    if name.len() > MAX_NAME_BYTES {
        return Err(format!(
            "is {} bytes long, above the limit {MAX_NAME_BYTES}",
            name.len()
        ));
    }
    Ok(())
}
