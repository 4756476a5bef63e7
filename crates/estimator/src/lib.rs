//! # ltvid-estimator
//!
//! Frequency-domain, kernel-regularised estimation of a linear time-varying ODE
//!
//! ```text
//! sum_{n=0}^{na} a_n(t) y^(n)(t) = sum_{m=0}^{nb} b_m(t) u^(m)(t) + f(t),   t in [0, T),
//! ```
//!
//! from one record of `u`, `y` sampled at `Ts` (`N` samples, `T = N Ts`), on the DFT bins
//! `k` of a band (`w_k = 2 pi k / T`, all bins of the band, excited or not).
//!
//! ## Regressors
//! Each coefficient is a constant plus, when time-varying, a smooth deviation in a basis:
//! `a_n(t) = alpha_n + sum_j theta_{n,j} phi_j(t)` ([`basis`]). Data are never
//! differentiated: by the adjoint Leibniz identity
//! `phi y^(n) = sum_i (-1)^i C(n,i) d^{n-i}/dt^{n-i} [phi^(i) y]` and the Fourier rule of a
//! derivative on a window,
//!
//! ```text
//! DFT{phi y^(n)}(k) = sum_i (-1)^i C(n,i) (j w_k)^{n-i} FFT[phi^(i) . y](k) + transient,
//! ```
//!
//! so every column is one FFT of a product of a basis function (or its analytic
//! derivative) with a measured signal. All boundary terms, and the rectangle-rule edge
//! error of the DFT, form one polynomial `sum_{r<R} tau_r (j w_k)^r` with real unknowns
//! (`R = max(na, nb) + 2` by default). A held input ([`Intersample::Zoh`]) has its DFT
//! multiplied by `(1 - exp(-j w Ts)) / (j w Ts)`. The smooth term `f` is expanded in the
//! same basis under a very weak prior. Narrowband output disturbances at given frequencies
//! (a tone the input does not explain) enter the same way, each as a tone times
//! [`TONE_MODULATORS`] Legendre polynomials of `t/T` with flat priors
//! ([`LtvEstimatorBuilder::tones_hz`]). One coefficient is fixed to 1 (default `b0`).
//!
//! ## Regularisation and solve
//! Squared-exponential Gaussian-process prior on each deviation, through the reduced-rank
//! Hilbert-space basis (Solin & Särkkä 2020): MAP estimate of
//! `J(x) = sum_k w_k |E_k(x)|^2 + sum theta' S^-1 theta`, with `w_k = 2 / sigma_k^2` on the
//! real and on the imaginary row of each bin. Normal equations in column-normalised
//! coordinates, Cholesky with faer; the condition number is reported and a singular
//! problem is an error, never NaN. Hyperparameters (prior std, length scale) are fixed or
//! maximise the restricted log marginal likelihood (see `solve.rs`).
//!
//! ## Noise weighting (IWLS)
//! First solve with one noise level; then `sigma_k^2` is a local mean (31 bins) of
//! `|E_k|^2` and the problem is solved again, `iwls` times or until the relative change is
//! below the tolerance. With calibrated weights `(A' W A + S^-1)^-1` is the posterior
//! covariance: [`LtvEstimate::coefficient_std`] gives credible bands. For responses over
//! decades ([`BinWeighting::OutputError`], the default when `nb >= 1`) the weights are
//! `c_k / mean_t |A(t, jw_k)|^2` instead (Sanathanan-Koerner, `c_k = 1/f_k`); they are a
//! cost, not inverse variances, so the covariance is then a sandwich whose bins' variances
//! come from the noise (GTLS's, or the residual's level under least squares) through the
//! frozen `A`.
//!
//! ## Sensor noise (errors in variables, the default [`Method::Gtls`])
//! Regularised generalised total least squares with the noise Gram of the regressors
//! ([`gtls`]), in open or closed loop ([`Feedback`]). [`NoiseCheck::OutOfBand`] reads the
//! output's white-noise floor above the band (`ltvid_signals::white_noise_floor`) and keeps
//! least squares when the GTLS noise level is over [`NOISE_FLOOR_RATIO`] times it: the
//! residual is then model error (a nonlinear plant's linearisation error), not noise. The
//! equations and failure modes are in the repository's `docs/method.md`, section 4.
//!
//! ## Example
//! ```
//! use ltvid_estimator::{Coefficient, LtvEstimator};
//!
//! // y'' + 0.8 y' + 4 y = u, simulated in closed form from a multisine (LTI special case).
//! let (ts, n) = (0.05, 2000);
//! let lines: Vec<(f64, f64)> = (1..40).map(|k| (k as f64 / (n as f64 * ts), 0.3 * k as f64)).collect();
//! let mut u = vec![0.0; n];
//! let mut y = vec![0.0; n];
//! for (f, phase) in &lines {
//!     let s = num_complex::Complex64::new(0.0, 2.0 * std::f64::consts::PI * f);
//!     let g = 1.0 / (s * s + 0.8 * s + 4.0);
//!     for i in 0..n {
//!         let arg = 2.0 * std::f64::consts::PI * f * i as f64 * ts + phase;
//!         u[i] += arg.cos();
//!         y[i] += g.norm() * (arg + g.arg()).cos();
//!     }
//! }
//! let fit = LtvEstimator::builder().orders(2, 0).band_hz(0.01, 3.9).iwls(0).build()?.fit(&u, &y, ts)?;
//! assert!((fit.coefficient(Coefficient::a(1), 0.0)? - 0.8).abs() < 1e-6);
//! assert!((fit.coefficient(Coefficient::a(0), 0.0)? - 4.0).abs() < 1e-6);
//! # Ok::<(), ltvid_estimator::EstimatorError>(())
//! ```
//!
//! # References
//! - J. Lataire, R. Pintelon, D. Piga, R. Tóth, "Continuous-time linear time-varying system
//!   identification with a frequency-domain kernel-based estimator", IET Control Theory &
//!   Applications, 2017.
//! - J. Lataire, R. Pintelon, "Frequency-domain weighted non-linear least-squares
//!   estimation of continuous-time, time-varying systems", IET CTA, 2009 (noise weighting).
//! - A. Solin, S. Särkkä, "Hilbert space methods for reduced-rank Gaussian process
//!   regression", Statistics and Computing 30, 2020.

pub mod basis;
pub mod controller;
mod controller_check;
mod dense;
pub mod error;
pub mod estimate;
pub mod estimator;
mod evidence_line;
pub mod gtls;
pub mod model;
pub mod problem;
mod settings;
mod solve;
mod spectra;
mod tuning;

pub use basis::HilbertSe;
pub use controller::{Controller, ControllerEstimate, estimate_digital_pid};
pub use controller_check::controller_residual;
pub use error::{EstimatorError, Result};
pub use estimate::{Diagnostics, LtvEstimate};
pub use estimator::{
    EvidenceAgainst, FLOOR_WINDOWS, LtvEstimator, LtvEstimatorBuilder, PrescribedModel,
    ProblemSize, out_of_band_window,
};
pub use model::{Coefficient, ModelStructure, Side, polynomial_at};
pub use settings::{BinWeighting, Feedback, Hyper, Intersample, Method, NoiseCheck};
pub use settings::{
    HYPER_RANGE, MAX_IWLS_ITERATIONS, MAX_NOISE_WINDOW_BINS, MAX_ORDER, MAX_TONES,
    MAX_TRANSIENT_TERMS, NOISE_FLOOR_RATIO, TONE_MODULATORS,
};
pub use spectra::adjoint_leibniz_weights;
