//! # ltvid-analysis
//!
//! What an identified LTV model `sum a_n(t) y^(n) = sum b_m(t) u^(m) + f(t)` says:
//!
//! - [`poles`]: frozen transfer functions `B(t, s) / A(t, s)`; poles and zeros at each time
//!   of a grid (closed form up to degree 2, companion eigenvalues with faer above), tracked
//!   into continuous branches, with linearised posterior standard deviations.
//! - [`simulate`]: frequency-domain simulation of the estimated model for an input, with
//!   the transient fixed (from the estimate, or fitted with the coefficients frozen), and
//!   the fit `1 - RMS(y - y_hat) / RMS(y)` on the band (the paper's eq. 21).
//! - [`lpv`]: coefficient-vs-scheduling scatter and LPV fits `a_n = g_n(p)` (Fourier series
//!   in an angle, polynomial otherwise, order by BIC).
//! - [`misfit`]: the model's own misfit from its residual, beyond the sensor noise, as a
//!   relative error of the frozen response over time and frequency (bands of noise and
//!   misfit).
//! - [`nonparametric`]: the baseline an operando-impedance user computes: the response at
//!   each excited line per period of a periodic excitation, smoothed in time by a
//!   polynomial per line.
//! - [`figures`]: multi-panel SVG and PNG figures from plain data.
//!
//! # Example
//! ```
//! use ltvid_analysis::poles::polynomial_roots;
//! use ltvid_analysis::lpv::fit_fourier;
//!
//! // Frozen poles of the pendulum pointing up: 10 s^2 + s - 98.1 has one unstable pole.
//! let poles = polynomial_roots(&[-98.1, 1.0, 10.0])?;
//! assert!(poles[0].re > 3.0 && poles[1].re < -3.0);
//!
//! // a0 = m g cos(theta) against theta: the LPV fit finds the cos coefficient.
//! let theta: Vec<f64> = (0..400).map(|i| -2.4 + 6.3 * i as f64 / 400.0).collect();
//! let a0: Vec<f64> = theta.iter().map(|t| 98.1 * t.cos()).collect();
//! let fit = fit_fourier(&theta, &a0, 4)?;
//! assert!((fit.harmonic(1).0 - 98.1).abs() < 1e-6);
//! # Ok::<(), ltvid_analysis::AnalysisError>(())
//! ```
//!
//! # References
//! J. Lataire et al. (the paper summarised in the project's `docs/method.md`): frozen poles, eq. 21 fit, the
//! coefficient-vs-angle scatter as a first step to LPV models.

pub mod error;
pub mod figures;
pub mod full_output;
pub mod krylov;
pub mod lpv;
pub mod misfit;
pub mod nonparametric;
pub mod poles;
pub mod residual;
pub mod response;
pub mod simulate;

pub use error::{AnalysisError, Result};
#[cfg(feature = "figures")]
pub use figures::write_figure;
pub use figures::{Figure, Heatmap, Panel, Series, Style};
pub use lpv::{
    LpvFit, LpvKind, SecondBases, SecondBasis, fit_fourier, fit_polynomial, fit_with_second,
    scatter,
};
pub use misfit::{MisfitMap, misfit_map, misfit_noise_variance};
pub use nonparametric::{NonparametricResponse, nonparametric_response};
pub use poles::{
    CancellingPair, PoleTracks, frozen_poles, frozen_zeros, polynomial_roots, root_std, track_roots,
};
pub use residual::{ResidualTests, residual_tests, residual_tests_on};
pub use response::{FrozenValue, frozen_response};
pub use simulate::{
    Boundary, MAX_DENSE_BINS, Method, Simulation, Simulator, band_pass, fit_boundary,
    fit_boundary_weighted, fit_on_band, simulate_output,
};
