//! The noise path given to the estimator: where the output's sensor noise goes (open loop,
//! or fed back through a controller that is simulated, given or fitted).

use ltvid_estimator::{Controller, Feedback, estimate_digital_pid};

use super::PipelineError;
use super::config::{ControllerConfig, DataConfig, ExperimentConfig};

/// How the output's sensor noise reaches the regressors, as used by the estimator.
#[derive(Debug, Clone, PartialEq)]
pub struct NoisePath {
    /// The feedback given to the estimator.
    pub feedback: Feedback,
    /// In words, for the report.
    pub description: String,
    /// With `controller = "estimate"`: `||U - C E|| / ||U||` of the fitted controller.
    pub controller_fit_residual: Option<f64>,
    /// Simulated: the true standard deviation of the output's sensor noise.
    pub true_sensor_std: Option<f64>,
}

impl NoisePath {
    fn open(description: &str) -> Self {
        Self {
            feedback: Feedback::Open,
            description: description.into(),
            controller_fit_residual: None,
            true_sensor_std: None,
        }
    }

    fn closed(controller: Controller, description: String) -> Self {
        Self {
            feedback: Feedback::Closed(controller),
            description,
            controller_fit_residual: None,
            true_sensor_std: None,
        }
    }
}

/// Where the sensor noise goes: simulated experiments know their loop; measured data name
/// a reference column and give or estimate the controller; otherwise open loop.
pub(crate) fn noise_path(
    config: &ExperimentConfig,
    reference: Option<&[f64]>,
    u: &[f64],
    y: &[f64],
    ts: f64,
) -> Result<NoisePath, PipelineError> {
    match (&config.simulate, &config.data) {
        (Some(experiment), _) => Ok(simulated_noise_path(experiment)),
        (None, Some(data)) => measured_noise_path(data, reference, u, y, ts),
        (None, None) => unreachable!("one of [simulate] and [data] is checked when parsed"),
    }
}

/// The simulated loop's own controller, and its true sensor noise.
fn simulated_noise_path(experiment: &ltvid_sim::Experiment) -> NoisePath {
    use ltvid_sim::{Experiment, PidKind};
    let (mut path, sensor_std) = match experiment {
        Experiment::Pendulum(e) if e.controller.kind == PidKind::Digital => {
            let c = e.controller;
            let controller = Controller::DigitalPid {
                p: c.p,
                i: c.i,
                d: c.d,
                derivative_filter_hz: c.derivative_filter_hz,
                delay_samples: c.delay_samples,
            };
            let description = "closed loop: the simulated digital PID (sensor noise fed back)";
            (
                NoisePath::closed(controller, description.into()),
                e.noise.output_std,
            )
        }
        Experiment::Pendulum(e) => (
            NoisePath::open(
                "open loop for the noise: the continuous PID acts on the exact angle and the output noise is added after the loop",
            ),
            e.noise.output_std,
        ),
        Experiment::RrrJoint(e) => {
            let c = e.controller;
            let controller = Controller::DigitalPid {
                p: c.kp,
                i: c.ki,
                d: c.kd,
                derivative_filter_hz: c.derivative_filter_hz,
                delay_samples: 1,
            };
            let description = "closed loop: the simulated joint's digital PID (encoder noise fed back; saturation and anti-windup ignored)";
            (
                NoisePath::closed(controller, description.into()),
                e.noise.output_std,
            )
        }
        Experiment::Battery(e) => (
            NoisePath::open(
                "open loop: the current is imposed (a current source), the voltage noise is not fed back",
            ),
            e.voltage_noise_std,
        ),
    };
    path.true_sensor_std = Some(sensor_std);
    path
}

/// `[data] controller` and `reference`: a given controller, a fitted digital PID, or open.
fn measured_noise_path(
    data: &DataConfig,
    reference: Option<&[f64]>,
    u: &[f64],
    y: &[f64],
    ts: f64,
) -> Result<NoisePath, PipelineError> {
    match (&data.controller, reference) {
        (Some(ControllerConfig::Given(c)), _) => {
            c.validate()
                .map_err(|e| PipelineError::Config(format!("[data] controller: {e}")))?;
            Ok(NoisePath::closed(
                c.clone(),
                "closed loop: the controller given in [data]".into(),
            ))
        }
        (Some(ControllerConfig::Word(w)), _) if w != "estimate" => Err(PipelineError::Config(
            format!("[data] controller: expected \"estimate\" or a table, got \"{w}\""),
        )),
        (Some(ControllerConfig::Word(_)), None) => Err(PipelineError::Config(
            "[data] controller = \"estimate\" needs the reference column: set [data] reference"
                .into(),
        )),
        (_, Some(r)) => {
            let fit =
                estimate_digital_pid(r, u, y, ts, 0.5 / ts).map_err(PipelineError::Controller)?;
            let mut path = NoisePath::closed(
                fit.controller.clone(),
                format!(
                    "closed loop: a digital PID fitted to the reference, input and output ({:?}, relative residual {:.2e})",
                    fit.controller, fit.relative_residual
                ),
            );
            path.controller_fit_residual = Some(fit.relative_residual);
            Ok(path)
        }
        (None, None) => Ok(NoisePath::open(
            "open loop (no [data] reference given): sensor noise is not fed back",
        )),
    }
}
