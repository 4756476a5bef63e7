//! The truth a simulated experiment carries beside its record.

use ltvid_sim::{Diagnostics as SimDiagnostics, Truth};

/// The truth of a simulated experiment, on the record.
#[derive(Debug, Clone)]
pub struct SimulatedTruth {
    /// `"pendulum"` or `"rrr_joint"`.
    pub system: &'static str,
    /// The simulator's truth.
    pub truth: Truth,
    /// The reference.
    pub r: Vec<f64>,
    /// Simulator diagnostics.
    pub diagnostics: SimDiagnostics,
}
