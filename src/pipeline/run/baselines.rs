//! The run's baselines stage: `[baseline]`'s frozen LTI windows and nonparametric response
//! on the record used, against the truth when simulated.

use ltvid_estimator::LtvEstimate;
use num_complex::Complex64;

use crate::pipeline::PipelineError;
use crate::pipeline::config::ExperimentConfig;
use crate::pipeline::data::load::Loaded;
use crate::pipeline::model::noise::NoisePath;

/// The true frozen impedance's points `(t, f, Z)` (empty without a simulated cell).
type FrozenTruth = [(f64, f64, Complex64)];

/// The baselines of `[baseline]` (frozen LTI windows, the nonparametric response) on the
/// record used, against the truth when simulated.
pub(super) fn baseline_stage(
    config: &ExperimentConfig,
    (loaded, u_used, y_used): (&Loaded, &[f64], &[f64]),
    (noise_path, estimate, frozen_truth): (&NoisePath, &LtvEstimate, &FrozenTruth),
    (stage, lap): (&mut dyn FnMut(&'static str), &mut dyn FnMut(&'static str)),
) -> Result<Baselines, PipelineError> {
    let any = config.baseline.windows || config.baseline.nonparametric;
    if any {
        stage("baseline");
    }
    let made = crate::pipeline::baselines::baselines(
        config,
        (u_used, y_used, loaded.ts),
        (&noise_path.feedback, estimate),
        (
            loaded.truth.as_ref().map(|t| &t.truth),
            loaded.battery.as_ref(),
            frozen_truth,
        ),
    )?;
    if any {
        lap("baseline");
    }
    Ok(made)
}

/// The baselines' results: frozen LTI windows, the nonparametric response.
pub(super) type Baselines = (
    Option<crate::pipeline::baselines::WindowBaseline>,
    Option<crate::pipeline::baselines::nonparametric::NonparametricBaseline>,
);
