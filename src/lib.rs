//! # ltvid
//!
//! Identify a nonlinear SISO system as a linear time-varying model along a slow setpoint,
//! `sum a_n(t) y~^(n) = sum b_m(t) u~^(m) + f~(t)`, from one experiment.
//!
//! This facade re-exports the layered crates and holds the experiment [`pipeline`]
//! (experiment file -> simulation or CSV data -> detrending -> estimation -> analysis ->
//! outputs) that `cargo xtask run` drives and the end-to-end tests in `tests/` check.
//! See `docs/ARCHITECTURE.md` for the map.
//!
//! - [`signals`]: multisine design, detrending, DFT helpers.
//! - [`sim`]: the paper's pendulum, the robot-joint stand-in, exact LTV ODEs.
//! - [`estimator`]: the kernel-based LTV estimator with IWLS.
//! - [`analysis`]: frozen poles, frequency-domain simulation and fit, LPV fits, figures.

pub mod pipeline;

pub use ltvid_analysis as analysis;
pub use ltvid_estimator as estimator;
pub use ltvid_signals as signals;
pub use ltvid_sim as sim;
