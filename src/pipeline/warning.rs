//! The warning every stage may raise: a stable code and a sentence naming the problem and
//! what to do (`docs/experiment.md` lists the codes).

use serde::Serialize;

/// One warning: a stable code and a sentence naming the problem and what to do.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Warning {
    /// Stable identifier, e.g. `poor_fit`.
    pub code: &'static str,
    /// One line for the user.
    pub message: String,
}

impl Warning {
    pub(crate) fn new(code: &'static str, message: String) -> Self {
        Self { code, message }
    }
}
