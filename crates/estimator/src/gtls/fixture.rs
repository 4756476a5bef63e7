//! A small closed-loop record and its GTLS problem (a child of `gtls`, tests only): the
//! shared setup of the Gram's and the sandwich's oracle tests.

use crate::LtvEstimator;
use crate::basis::HilbertSe;
use crate::controller::Controller;
use crate::model::Coefficient;
use crate::problem::Problem;
use crate::settings::{Feedback, Intersample, Settings};
use crate::spectra::Spectra;

use super::Gtls;

/// The record's settings, band signals, basis and least-squares problem.
pub(super) struct Fixture {
    pub(super) settings: Settings,
    pub(super) spectra: Spectra,
    pub(super) basis: HilbertSe,
    pub(super) problem: Problem,
}

impl Fixture {
    /// 4000 samples at 20 Hz of two sines, a model of orders 2 and 1 (so that `B(j w)` is
    /// complex) with varying `a0` and `a1` under a PID, band 0.02-3 Hz, l = 40 s.
    pub(super) fn closed_loop() -> Self {
        let (n, ts) = (4000, 0.05);
        let t = |i: usize| i as f64 * ts;
        let u: Vec<f64> = (0..n)
            .map(|i| (0.7 * t(i)).sin() + 0.3 * (2.9 * t(i)).cos())
            .collect();
        let y: Vec<f64> = (0..n)
            .map(|i| 0.5 * (0.7 * t(i) - 0.4).sin() + 0.1 * (2.9 * t(i)).sin())
            .collect();
        let settings = LtvEstimator::builder()
            .orders(2, 1)
            .varying([Coefficient::a(0), Coefficient::a(1)])
            .band_hz(0.02, 3.0)
            .feedback(Feedback::Closed(Controller::ContinuousPid {
                p: 30.0,
                i: 2.0,
                d: 1.0,
                derivative_filter_hz: Some(5.0),
            }))
            .build()
            .expect("valid settings")
            .settings()
            .clone();
        let spectra = Spectra::new(n, ts, [0.02, 3.0], Intersample::BandLimited)
            .expect("a band inside the record's");
        let basis = settings.basis_for(n as f64 * ts, 40.0);
        let problem = settings.problem(&spectra, &u, &y, &basis);
        Self {
            settings,
            spectra,
            basis,
            problem,
        }
    }

    /// The GTLS refinement of the problem.
    pub(super) fn gtls(&self) -> Gtls<'_> {
        Gtls::new(&self.settings, &self.spectra, &self.problem, &self.basis)
    }

    /// An augmented estimate `[x; 1]` with every coefficient's constant and deviations
    /// non-zero.
    pub(super) fn x_aug(&self) -> Vec<f64> {
        (0..=self.problem.columns.len())
            .map(|c| 1.0 + 0.1 * (c as f64 * 1.7).sin())
            .collect()
    }
}
