//! A prediction's own checks: a model carried to a record it does not describe (another
//! system, another operating range) simulates far worse than one identified there, and
//! its residual correlates with the input.

use crate::pipeline::predict::PredictedOutput;
use crate::pipeline::warning::{Warning, WarningCode};

/// `prediction_poor_fit` when the predicted model's fit is below the direct
/// identification's by more than this.
pub const PREDICTION_FIT_DROP: f64 = 0.2;

/// The warnings on a predicted output: `prediction_poor_fit` (its fit below the direct
/// identification's by more than [`PREDICTION_FIT_DROP`], or below
/// [`crate::pipeline::checks::POOR_FIT`]) and `prediction_residual_correlates` (the
/// predicted model's residual on this record correlates with the input beyond the bound).
pub fn on_prediction(output: &PredictedOutput) -> Vec<Warning> {
    let mut out = Vec::new();
    let poor = crate::pipeline::checks::POOR_FIT;
    if !output.fit.is_finite()
        || output.fit < output.direct_fit - PREDICTION_FIT_DROP
        || output.fit < poor
    {
        out.push(Warning::new(
            WarningCode::PredictionPoorFit,
            format!(
                "the predicted model fits this record {:.3} against {:.3} for a model identified directly on it: the LPV model does not describe this record (another system, another range, another setup)",
                output.fit, output.direct_fit
            ),
        ));
    }
    if let Some(tests) = output
        .residual_tests
        .as_ref()
        .filter(|t| t.correlates_with_input())
    {
        out.push(Warning::new(
            WarningCode::PredictionResidualCorrelates,
            format!(
                "the predicted model's residual on this record correlates with the input {} samples earlier: |rho| = {:.2}, above the 99 % bound {:.2}; the model does not hold on it",
                tests.input_correlation_lag, tests.input_correlation, tests.input_correlation_bound
            ),
        ));
    }
    out
}
