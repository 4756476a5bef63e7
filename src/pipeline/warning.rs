//! The warning every stage may raise: a stable code and a sentence naming the problem and
//! what to do. `docs/experiment.md` "Warnings" lists every code with when it is raised
//! (`tests/warnings.rs` checks the table against [`WarningCode::ALL`]).

use serde::Serialize;

use crate::pipeline::PipelineError;

/// The stable identifier of a warning, written in `snake_case` (`poor_fit`) to
/// `summary.json`, `report.md` and the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum WarningCode {
    /// `improper_structure`.
    ImproperStructure,
    /// `unusual_order`.
    UnusualOrder,
    /// `input_not_exciting`.
    InputNotExciting,
    /// `input_equals_output`.
    InputEqualsOutput,
    /// `signal_saturated`.
    SignalSaturated,
    /// `signal_frozen`.
    SignalFrozen,
    /// `unstable_growth`.
    UnstableGrowth,
    /// `output_points_clamped`.
    OutputPointsClamped,
    /// `controller_mismatch`.
    ControllerMismatch,
    /// `loop_looks_open`.
    LoopLooksOpen,
    /// `excitation_period_mismatch`.
    ExcitationPeriodMismatch,
    /// `excitation_not_periodic`.
    ExcitationNotPeriodic,
    /// `period_not_checked`.
    PeriodNotChecked,
    /// `structure_undecided`.
    StructureUndecided,
    /// `residual_correlates_with_input`.
    ResidualCorrelatesWithInput,
    /// `residual_outlier`.
    ResidualOutlier,
    /// `fit_not_computed`.
    FitNotComputed,
    /// `poor_fit`.
    PoorFit,
    /// `non_finite_result`.
    NonFiniteResult,
    /// `length_scale_short`.
    LengthScaleShort,
    /// `length_scale_long`.
    LengthScaleLong,
    /// `few_equations`.
    FewEquations,
    /// `iwls_not_converged`.
    IwlsNotConverged,
    /// `gtls_not_converged`.
    GtlsNotConverged,
    /// `detrend_at_limit`.
    DetrendAtLimit,
    /// `slow_part_not_separated`.
    SlowPartNotSeparated,
    /// `ill_conditioned`.
    IllConditioned,
    /// `pole_zero_cancellation`.
    PoleZeroCancellation,
    /// `imaginary_axis`.
    ImaginaryAxis,
    /// `unexpected_sign`.
    UnexpectedSign,
    /// `impedance_not_passive`.
    ImpedanceNotPassive,
    /// `local_fit_disagrees`.
    LocalFitDisagrees,
    /// `intersample_contradicted`.
    IntersampleContradicted,
    /// `prediction_poor_fit`.
    PredictionPoorFit,
    /// `prediction_residual_correlates`.
    PredictionResidualCorrelates,
    /// `prediction_comparison_failed`.
    PredictionComparisonFailed,
    /// `whole_output_unstable`.
    WholeOutputUnstable,
    /// `circuit_not_fitted`.
    CircuitNotFitted,
    /// `capacity_mismatch`.
    CapacityMismatch,
    /// `static_map_mismatch`.
    StaticMapMismatch,
}

impl WarningCode {
    /// Every code, in the order of the docs' table.
    pub const ALL: [WarningCode; 40] = [
        Self::ImproperStructure,
        Self::UnusualOrder,
        Self::InputNotExciting,
        Self::InputEqualsOutput,
        Self::SignalSaturated,
        Self::SignalFrozen,
        Self::UnstableGrowth,
        Self::OutputPointsClamped,
        Self::ControllerMismatch,
        Self::LoopLooksOpen,
        Self::ExcitationPeriodMismatch,
        Self::ExcitationNotPeriodic,
        Self::PeriodNotChecked,
        Self::StructureUndecided,
        Self::ResidualCorrelatesWithInput,
        Self::ResidualOutlier,
        Self::FitNotComputed,
        Self::PoorFit,
        Self::NonFiniteResult,
        Self::LengthScaleShort,
        Self::LengthScaleLong,
        Self::FewEquations,
        Self::IwlsNotConverged,
        Self::GtlsNotConverged,
        Self::DetrendAtLimit,
        Self::SlowPartNotSeparated,
        Self::IllConditioned,
        Self::PoleZeroCancellation,
        Self::ImaginaryAxis,
        Self::UnexpectedSign,
        Self::ImpedanceNotPassive,
        Self::LocalFitDisagrees,
        Self::IntersampleContradicted,
        Self::PredictionPoorFit,
        Self::PredictionResidualCorrelates,
        Self::PredictionComparisonFailed,
        Self::WholeOutputUnstable,
        Self::CircuitNotFitted,
        Self::CapacityMismatch,
        Self::StaticMapMismatch,
    ];

    /// The code as written (`poor_fit`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::ImproperStructure => "improper_structure",
            Self::UnusualOrder => "unusual_order",
            Self::InputNotExciting => "input_not_exciting",
            Self::InputEqualsOutput => "input_equals_output",
            Self::SignalSaturated => "signal_saturated",
            Self::SignalFrozen => "signal_frozen",
            Self::UnstableGrowth => "unstable_growth",
            Self::OutputPointsClamped => "output_points_clamped",
            Self::ControllerMismatch => "controller_mismatch",
            Self::LoopLooksOpen => "loop_looks_open",
            Self::ExcitationPeriodMismatch => "excitation_period_mismatch",
            Self::ExcitationNotPeriodic => "excitation_not_periodic",
            Self::PeriodNotChecked => "period_not_checked",
            Self::StructureUndecided => "structure_undecided",
            Self::ResidualCorrelatesWithInput => "residual_correlates_with_input",
            Self::ResidualOutlier => "residual_outlier",
            Self::FitNotComputed => "fit_not_computed",
            Self::PoorFit => "poor_fit",
            Self::NonFiniteResult => "non_finite_result",
            Self::LengthScaleShort => "length_scale_short",
            Self::LengthScaleLong => "length_scale_long",
            Self::FewEquations => "few_equations",
            Self::IwlsNotConverged => "iwls_not_converged",
            Self::GtlsNotConverged => "gtls_not_converged",
            Self::DetrendAtLimit => "detrend_at_limit",
            Self::SlowPartNotSeparated => "slow_part_not_separated",
            Self::IllConditioned => "ill_conditioned",
            Self::PoleZeroCancellation => "pole_zero_cancellation",
            Self::ImaginaryAxis => "imaginary_axis",
            Self::UnexpectedSign => "unexpected_sign",
            Self::ImpedanceNotPassive => "impedance_not_passive",
            Self::LocalFitDisagrees => "local_fit_disagrees",
            Self::IntersampleContradicted => "intersample_contradicted",
            Self::PredictionPoorFit => "prediction_poor_fit",
            Self::PredictionResidualCorrelates => "prediction_residual_correlates",
            Self::PredictionComparisonFailed => "prediction_comparison_failed",
            Self::WholeOutputUnstable => "whole_output_unstable",
            Self::CircuitNotFitted => "circuit_not_fitted",
            Self::CapacityMismatch => "capacity_mismatch",
            Self::StaticMapMismatch => "static_map_mismatch",
        }
    }

    /// Data that cannot identify the model fails somewhere downstream with a message about
    /// that place: these codes say why, and lead that failure's message.
    pub fn explains_a_failure(self) -> bool {
        matches!(
            self,
            Self::InputNotExciting
                | Self::InputEqualsOutput
                | Self::UnstableGrowth
                | Self::LengthScaleShort
                | Self::LengthScaleLong
        )
    }
}

impl std::fmt::Display for WarningCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl PartialEq<&str> for WarningCode {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

impl PartialEq<WarningCode> for &str {
    fn eq(&self, other: &WarningCode) -> bool {
        *self == other.as_str()
    }
}

/// One warning: a stable code and a sentence naming the problem and what to do.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Warning {
    /// Stable identifier, e.g. `poor_fit`.
    pub code: WarningCode,
    /// One line for the user.
    pub message: String,
}

impl Warning {
    pub(crate) fn new(code: WarningCode, message: String) -> Self {
        Self { code, message }
    }
}

/// A failure of the estimation or analysis, led by the warnings that explain it
/// ([`WarningCode::explains_a_failure`]); any other error as it is.
pub(crate) fn with_cause(error: PipelineError, warnings: &[Warning]) -> PipelineError {
    let cause: Vec<&str> = warnings
        .iter()
        .filter(|w| w.code.explains_a_failure())
        .map(|w| w.message.as_str())
        .collect();
    if cause.is_empty() {
        return error;
    }
    let cause = cause.join("; ");
    match error {
        PipelineError::Estimation { source, .. } => PipelineError::Estimation {
            cause: Some(cause),
            source,
        },
        PipelineError::Analysis { source, .. } => PipelineError::Analysis {
            cause: Some(cause),
            source,
        },
        other => other,
    }
}
