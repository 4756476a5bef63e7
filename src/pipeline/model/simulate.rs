//! The frequency-domain simulation of a fitted model through the loop: what the structure
//! search scores each candidate by and the analysis measures the chosen one's fits with.

use num_complex::Complex64;

use ltvid_analysis::{AnalysisError, Boundary, Simulator};
use ltvid_estimator::{Controller, LtvEstimate};

/// The frequency-domain simulation of an estimate through the loop when its controller is
/// known (`docs/method.md`, "The fit"), else in open loop.
pub(crate) struct LoopSimulator<'a> {
    simulator: Simulator<'a>,
    closed: bool,
}

impl<'a> LoopSimulator<'a> {
    /// The simulator of `estimate`, closed through `controller` when given.
    pub(crate) fn new(
        estimate: &'a LtvEstimate,
        controller: Option<&Controller>,
    ) -> Result<Self, AnalysisError> {
        Ok(Self {
            simulator: match controller {
                Some(c) => Simulator::closed_loop(estimate, c)?,
                None => Simulator::new(estimate)?,
            },
            closed: controller.is_some(),
        })
    }

    /// The simulated output of the record `(u, y)` (`y` enters only through the loop).
    pub(crate) fn simulate(
        &self,
        u: &[f64],
        y: &[f64],
        boundary: Boundary<'_>,
    ) -> Result<ltvid_analysis::Simulation, AnalysisError> {
        if self.closed {
            self.simulator.simulate_loop(u, y, boundary)
        } else {
            self.simulator.simulate(u, boundary)
        }
    }
}

/// A structure search's chosen candidate as the search simulated it: the same estimate,
/// simulated the same way (through the loop when its controller is known), so the analysis
/// takes these instead of simulating again.
pub(crate) struct ScoredSimulation<'a> {
    /// The simulated output on the band bins of the estimation record.
    pub(crate) spectrum: &'a [Complex64],
    /// The fit on the estimation record.
    pub(crate) fit_estimation: f64,
    /// The fit on the validation record (simulated experiments).
    pub(crate) fit_validation: Option<f64>,
}
