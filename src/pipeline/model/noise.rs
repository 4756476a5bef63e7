//! The noise path given to the estimator: where the output's sensor noise goes (open loop,
//! or fed back through a controller that is simulated, given or fitted).

use ltvid_estimator::{Controller, Feedback, controller_residual, estimate_digital_pid};

use crate::pipeline::PipelineError;
use crate::pipeline::config::{ControllerConfig, DataConfig, ExperimentConfig};
use crate::pipeline::warning::{Warning, WarningCode};

/// How the output's sensor noise reaches the regressors, as used by the estimator.
#[derive(Debug, Clone, PartialEq)]
pub struct NoisePath {
    /// The feedback given to the estimator.
    pub feedback: Feedback,
    /// In words, for the report.
    pub description: String,
    /// With a reference column: `||U - C E|| / ||U||` of the controller, fitted or given,
    /// against the record (`ltvid_estimator::controller_residual`).
    pub controller_fit_residual: Option<f64>,
    /// With a reference column: the residual of a PID fitted to `u` from `r` alone, as if
    /// the output did not enter the loop; well below `controller_fit_residual` when the
    /// loop is open.
    pub open_loop_residual: Option<f64>,
    /// Simulated: the true standard deviation of the output's sensor noise.
    pub true_sensor_std: Option<f64>,
    /// The loop's controller `u = C (r - y)` when known (simulated, given, or fitted with
    /// a relative residual at most [`CONTROLLER_MISMATCH`]): the fit is then that
    /// of the closed-loop simulation (`docs/method.md`, "The fit").
    pub loop_controller: Option<Controller>,
}

impl NoisePath {
    fn open(description: &str) -> Self {
        Self {
            feedback: Feedback::Open,
            description: description.into(),
            controller_fit_residual: None,
            open_loop_residual: None,
            true_sensor_std: None,
            loop_controller: None,
        }
    }

    fn closed(controller: Controller, description: String) -> Self {
        Self {
            feedback: Feedback::Closed(controller.clone()),
            description,
            controller_fit_residual: None,
            open_loop_residual: None,
            true_sensor_std: None,
            loop_controller: Some(controller),
        }
    }
}

/// `controller_mismatch` above this relative residual of the controller against the record.
pub const CONTROLLER_MISMATCH: f64 = 0.1;
/// `loop_looks_open` when `r` alone explains `u` with a residual below this fraction of
/// the closed-loop controller's.
pub const OPEN_LOOP_RATIO: f64 = 0.5;

/// What the controller check says against a loop taken as closed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum LoopDoubt {
    /// `r` alone explains `u` (relative residual `open`) better than the controller
    /// (`residual`): the output does not enter the loop.
    LooksOpen { open: f64, residual: f64 },
    /// The controller leaves `residual` of the input's norm, above [`CONTROLLER_MISMATCH`].
    Mismatch { residual: f64 },
}

/// The doubt, if any, of a controller whose relative residual is `residual` when a PID
/// fitted from `r` alone leaves `open`.
pub(crate) fn loop_doubt(residual: f64, open: Option<f64>) -> Option<LoopDoubt> {
    match open {
        Some(open) if open < OPEN_LOOP_RATIO * residual => {
            Some(LoopDoubt::LooksOpen { open, residual })
        }
        _ if residual > CONTROLLER_MISMATCH => Some(LoopDoubt::Mismatch { residual }),
        _ => None,
    }
}

/// Warnings on the noise path of measured data with a reference column: a controller that
/// does not explain `u`, and a loop that looks open.
pub fn on_noise_path(path: &NoisePath) -> Vec<Warning> {
    let Some(residual) = path.controller_fit_residual else {
        return Vec::new();
    };
    match loop_doubt(residual, path.open_loop_residual) {
        Some(LoopDoubt::LooksOpen { open, residual }) => vec![Warning::new(
            WarningCode::LoopLooksOpen,
            format!(
                "the reference alone explains the input better (relative residual {open:.2e}) than a controller acting on r - y ({residual:.2e}): the output does not enter the loop; if the experiment is open loop, remove [data] reference (the noise model then takes it as open)"
            ),
        )],
        Some(LoopDoubt::Mismatch { residual }) => vec![Warning::new(
            WarningCode::ControllerMismatch,
            format!(
                "the controller explains the input poorly: u - C (r - y) keeps {:.0} % of the input's norm (above {:.0} %), so the noise model's feedback path is doubtful; give the controller in [data] controller (a continuous PID is not a digital one), or check the reference column",
                100.0 * residual,
                100.0 * CONTROLLER_MISMATCH
            ),
        )],
        None => Vec::new(),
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
        Experiment::Pendulum(e) => {
            let mut path = NoisePath::open(
                "open loop for the noise: the continuous PID acts on the exact angle and the output noise is added after the loop",
            );
            let c = e.controller;
            path.loop_controller = Some(Controller::ContinuousPid {
                p: c.p,
                i: c.i,
                d: c.d,
                derivative_filter_hz: None,
            });
            (path, e.noise.output_std)
        }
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
        (Some(ControllerConfig::Given(c)), reference) => {
            c.validate()
                .map_err(|e| PipelineError::Config(format!("[data] controller: {e}")))?;
            let mut path = NoisePath::closed(
                c.clone(),
                "closed loop: the controller given in [data]".into(),
            );
            if let Some(r) = reference {
                let residual =
                    controller_residual(c, r, u, y, ts).map_err(PipelineError::Controller)?;
                if residual > CONTROLLER_CONTRADICTS {
                    return Err(PipelineError::Config(format!(
                        "[data] controller contradicts the data: u - C (r - y) keeps {:.0} % of the input's norm (above {:.0} %); check the gains, their signs and units, the kind (digital or continuous), or remove [data] controller to let ltvid fit one",
                        100.0 * residual,
                        100.0 * CONTROLLER_CONTRADICTS
                    )));
                }
                path.controller_fit_residual = Some(residual);
                path.open_loop_residual = Some(open_loop_residual(r, u, y, ts)?);
            }
            Ok(path)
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
            let open = open_loop_residual(r, u, y, ts)?;
            path.controller_fit_residual = Some(fit.relative_residual);
            path.open_loop_residual = Some(open);
            // A fitted controller the check doubts does not drive the closed-loop fit.
            if loop_doubt(fit.relative_residual, Some(open)).is_some() {
                path.loop_controller = None;
            }
            Ok(path)
        }
        (None, None) => Ok(NoisePath::open(
            "the loop was taken as open (no [data] reference given): sensor noise is not fed back; if the record is closed-loop and the output noisy, name the reference column (the open-loop noise model biases the coefficients there: a2 off by -2.5 posterior std at 10 dB)",
        )),
    }
}

/// A given controller whose relative residual against the record is above this is refused.
pub const CONTROLLER_CONTRADICTS: f64 = 0.5;

/// The residual of a PID fitted to `u` from `r` alone (the output left out of the loop).
fn open_loop_residual(r: &[f64], u: &[f64], y: &[f64], ts: f64) -> Result<f64, PipelineError> {
    let without_output = vec![0.0; y.len()];
    estimate_digital_pid(r, u, &without_output, ts, 0.5 / ts)
        .map(|fit| fit.relative_residual)
        .map_err(PipelineError::Controller)
}
