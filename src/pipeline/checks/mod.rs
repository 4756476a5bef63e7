//! Warnings on doubtful results: a run that exits 0 gives numbers the user can trust, or
//! says why not. Each warning has a stable `code`; `docs/experiment.md` lists them with
//! their thresholds, which are the constants below.

use num_complex::Complex64;

use ltvid_analysis::PoleTracks;
use ltvid_estimator::{Coefficient, LtvEstimate};
use ltvid_signals::{RealDft, band_bins};

pub mod capacity;
pub mod fit;
pub mod intersample;
pub mod local;
pub mod physics;
pub mod saturation;

use crate::pipeline::config::{AutoOr, DetrendMode, ExperimentConfig};
use crate::pipeline::warning::{Warning, WarningCode};

/// `input_not_exciting` below this ratio of the input's RMS in the band to its RMS.
pub const EXCITATION_RATIO: f64 = 1e-6;
/// `input_equals_output` above this absolute correlation of the input and the output.
pub const EQUAL_CORRELATION: f64 = 1.0 - 1e-9;
/// `unstable_growth` when the spread of the output grows by more than this factor from the
/// first to the last tenth of the record, and in at least 8 of the 9 steps between tenths.
pub const GROWTH_FACTOR: f64 = 1e3;
/// `poor_fit` below this fit (estimation or validation record).
pub const POOR_FIT: f64 = 0.3;
/// `length_scale_short` below this product of the length scale and the band's lower edge:
/// the SE kernel's spectrum `exp(-2 pi^2 l^2 f^2)` is then above 0.7 % at `f_min`, so the
/// coefficients can follow the excitation.
pub const SHORT_LENGTH_SCALE: f64 = 0.5;
/// `few_equations` below this many real equations per unknown.
pub const EQUATIONS_PER_UNKNOWN: f64 = 4.0;
/// `ill_conditioned` above this condition number, two decades below the estimator's refusal at
/// 1e14 (exact first-order data with a varying input gain, estimated to 1e-6, reach 2e11).
pub const ILL_CONDITIONED: f64 = 1e12;
/// `unusual_order` above this output order.
pub const USUAL_ORDER: usize = 4;
pub use crate::pipeline::model::choose::{
    CANCELLATION_FRACTION, CANCELLATION_RELATIVE, CANCELLATION_STD,
};

/// Warnings on the structure and settings, before any data is read.
pub fn on_settings(config: &ExperimentConfig) -> Vec<Warning> {
    let mut out = Vec::new();
    let (na, nb) = (config.model.na, config.model.nb);
    if nb > na {
        out.push(Warning::new(
            WarningCode::ImproperStructure,
            format!("nb = {nb} exceeds na = {na}: the frozen transfer functions are improper (the output reacts to derivatives of the input); check [model]"),
        ));
    }
    if na > USUAL_ORDER {
        out.push(Warning::new(
            WarningCode::UnusualOrder,
            format!("na = {na} is above {USUAL_ORDER}: high orders are rarely identifiable from one experiment and their frozen poles are ill-conditioned; compare with a lower order"),
        ));
    }
    out
}

/// `length_scale_short` for the length scale `length_scale_s`, with some coefficient varying
/// or the smooth term on.
fn length_scale_short(config: &ExperimentConfig, length_scale_s: f64) -> Option<Warning> {
    let varies = !config.model.varying.is_empty() || config.estimator.smooth_term;
    short_length_scale(varies, length_scale_s, config.estimator.band_hz[0])
}

/// `length_scale_short` when something varies (`varies`) and the length scale times the
/// band's lower edge `f_min` is below [`SHORT_LENGTH_SCALE`].
pub(crate) fn short_length_scale(varies: bool, length_scale_s: f64, f_min: f64) -> Option<Warning> {
    let product = length_scale_s * f_min;
    (varies && product < SHORT_LENGTH_SCALE).then(|| Warning::new(
        WarningCode::LengthScaleShort,
        format!("the length scale {length_scale_s:.4} s times the band's lower edge {f_min} Hz is {product:.3}, below {SHORT_LENGTH_SCALE}: the coefficients can follow the excitation instead of the setpoint; lengthen length_scale_s or raise the band's lower edge"),
    ))
}

/// The settings that explain a failed estimation: a fixed `length_scale_s` short enough for
/// the coefficients to follow the excitation (the regressors are then collinear).
pub fn on_estimation_failure(config: &ExperimentConfig, duration_s: f64) -> Vec<Warning> {
    let AutoOr::Value(length_scale_s) = config.estimator.length_scale_s else {
        return Vec::new();
    };
    let varies = !config.model.varying.is_empty();
    let long = (varies && length_scale_s > duration_s).then(|| Warning::new(
        WarningCode::LengthScaleLong,
        format!("the length scale {length_scale_s} s is longer than the record ({duration_s:.1} s): a varying coefficient cannot vary over it, and its basis is nearly the constant's; shorten length_scale_s (a fraction of the time the setpoint takes to cross its range, or \"auto\") or declare the coefficient constant"),
    ));
    length_scale_short(config, length_scale_s)
        .into_iter()
        .chain(long)
        .collect()
}

/// Warnings on the signals given to the estimator: `u`, `y` as recorded and as used
/// (detrended in small-signal mode), sampled at `ts`.
pub fn on_signals(
    config: &ExperimentConfig,
    (u, y): (&[f64], &[f64]),
    (u_used, y_used): (&[f64], &[f64]),
    ts: f64,
) -> Vec<Warning> {
    let mut out = Vec::new();
    if let Some((in_band, rms)) = lacks_excitation(u, u_used, ts, config.estimator.band_hz) {
        out.push(Warning::new(
            WarningCode::InputNotExciting,
            format!(
                "the input has almost no power in the band {:?} Hz (RMS {in_band:.3e} in the band against {rms:.3e} in all): the coefficients are not identifiable; check the input column and the band",
                config.estimator.band_hz,
            ),
        ));
    }
    let correlation = correlation(u_used, y_used);
    if correlation.abs() > EQUAL_CORRELATION {
        out.push(Warning::new(
            WarningCode::InputEqualsOutput,
            format!("the output is a multiple of the input (correlation {correlation:.12}): check the [data] input and output columns"),
        ));
    }
    out.extend(saturation::on_saturation(u, y, ts));
    if let Some(growth) = exponential_growth(y) {
        out.push(Warning::new(
            WarningCode::UnstableGrowth,
            format!("the output's spread grows {growth:.3e}-fold over the record, steadily: the system looks unstable in open loop, where a local linear model along a setpoint does not apply; record it under feedback"),
        ));
    }
    out
}

/// `(RMS of u_used in the band, RMS of u)` when the band holds less than
/// [`EXCITATION_RATIO`] of the input's RMS (`input_not_exciting`; a zero input too).
pub(crate) fn lacks_excitation(
    u: &[f64],
    u_used: &[f64],
    ts: f64,
    band_hz: [f64; 2],
) -> Option<(f64, f64)> {
    let rms = (u.iter().map(|v| v * v).sum::<f64>() / u.len() as f64).sqrt();
    let in_band = band_rms(u_used, ts, band_hz);
    let ratio = in_band / rms;
    (ratio.is_nan() || ratio < EXCITATION_RATIO).then_some((in_band, rms))
}

/// RMS of the band's part of `x` (Parseval on the DFT bins of the band, Hann-windowed).
pub(crate) fn band_rms(x: &[f64], ts: f64, band_hz: [f64; 2]) -> f64 {
    let n = x.len();
    let Ok(bins) = band_bins(n, ts, band_hz) else {
        return f64::NAN;
    };
    // A Hann window: the record's ends (a detrended signal's jump across its periodic
    // extension) leak into every bin as 1/f without it, which reads as power in a band the
    // input never excited (0.033 of the example's [6, 9] Hz, against 1.2e-7 windowed).
    let window: Vec<f64> = (0..n)
        .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos())
        .collect();
    let gain = window.iter().map(|w| w * w).sum::<f64>() / n as f64;
    let windowed: Vec<f64> = x.iter().zip(&window).map(|(v, w)| v * w).collect();
    let spectrum = RealDft::new(n).forward(&windowed);
    let power: f64 = bins.map(|k| 2.0 * spectrum[k].norm_sqr()).sum();
    (power / (n as f64 * n as f64 * gain)).sqrt()
}

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    sab / (saa * sbb).sqrt()
}

/// The growth factor of the spread (std within each tenth) of `y` from the first tenth to
/// the last, when above [`GROWTH_FACTOR`] and rising in at least 8 of the 9 steps.
fn exponential_growth(y: &[f64]) -> Option<f64> {
    let tenth = y.len() / 10;
    if tenth < 2 {
        return None;
    }
    let spread: Vec<f64> = (0..10)
        .map(|s| {
            let part = &y[s * tenth..(s + 1) * tenth];
            let mean = part.iter().sum::<f64>() / tenth as f64;
            (part.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / tenth as f64).sqrt()
        })
        .collect();
    let rising = spread.windows(2).filter(|w| w[1] > w[0]).count();
    let growth = spread[9] / spread[0];
    (growth > GROWTH_FACTOR && rising >= 8).then_some(growth)
}

/// What the result checks read besides the estimate.
pub struct ResultView<'a> {
    /// The experiment.
    pub config: &'a ExperimentConfig,
    /// The estimate.
    pub estimate: &'a LtvEstimate,
    /// Frozen poles on the output grid.
    pub poles: &'a PoleTracks,
    /// Frozen zeros on the same grid, branch-major `[branch][time]` (empty for `nb = 0`).
    pub zeros: &'a [Vec<Complex64>],
    /// Fits on the estimation and validation records.
    pub fits: [Option<f64>; 2],
    /// Detrending terms used.
    pub detrend_terms: Option<usize>,
    /// The residual tests of the estimation record.
    pub residual_tests: Option<&'a ltvid_analysis::ResidualTests>,
    /// True when the fits are of an open-loop simulation (no loop controller known).
    pub open_loop: bool,
}

/// The checks of the estimate against what it cannot be (`physics`: a sign `[model]
/// expect` rules out, an impedance that is not passive) and against the record's quarters
/// fitted alone (`local`, with the start of each quarter it left out); `grid` the output
/// grid's samples, `impedance` the frozen impedance's points (empty without `[analysis]
/// impedance`).
pub fn on_estimate(
    (config, estimate, feedback): (&ExperimentConfig, &LtvEstimate, &ltvid_estimator::Feedback),
    (u, y, ts): (&[f64], &[f64], f64),
    (grid, impedance): (&[usize], &[ltvid_analysis::FrozenValue]),
) -> (Vec<Warning>, Vec<f64>) {
    let times: Vec<f64> = grid.iter().map(|i| *i as f64 * ts).collect();
    let mut out = physics::sign_warnings(config, estimate, &times);
    out.extend(physics::passivity_warning(impedance));
    let (local, left_out) = local::local_warnings(config, estimate, (u, y, ts), feedback);
    out.extend(local);
    (out, left_out)
}

/// Warnings on the result.
pub fn on_result(view: &ResultView) -> Vec<Warning> {
    let mut out = fit_warnings(view);
    out.extend(residual_warnings(view));
    out.extend(non_finite_warnings(view));
    out.extend(problem_warnings(view));
    out.extend(convergence_warnings(view));
    out.extend(pole_zero_warnings(view.poles, view.zeros));
    out
}

/// The largest lag (samples) at which a residual's correlation with the input is advised
/// as a time skew between the logged signals: a logger's skew is a sample or two.
pub const SKEW_LAGS: usize = 5;

/// `residual_correlates_with_input`, `residual_outlier`: the model-validation tests of the
/// estimation record. The validation record's reading (`ltvid_analysis::residual_tests_on`)
/// is reported, not warned on: its refitted boundary terms read high on the battery's own
/// record (5.1 against 2.3), so the bound is not yet its calibrated level.
fn residual_warnings(view: &ResultView) -> Vec<Warning> {
    match view.residual_tests {
        Some(tests) => record_residual_warnings(view.estimate, tests, ""),
        None => Vec::new(),
    }
}

/// The residual warnings of one record (`record`: "" or " on the validation record").
pub(crate) fn record_residual_warnings(
    estimate: &LtvEstimate,
    tests: &ltvid_analysis::ResidualTests,
    record: &str,
) -> Vec<Warning> {
    let mut out = Vec::new();
    if tests.correlates_with_input() {
        let ts = estimate.sample_time_s();
        let (na, _) = estimate.orders();
        let fixed = estimate.fixed();
        let normalisation = if fixed != Coefficient::b(0) && fixed != Coefficient::a(na) {
            format!(
                ", or the normalisation (fixed = \"{fixed}\": when the model does not hold exactly, fixing a coefficient whose term is small lets the equation error shrink the others; fix b0 or a{na})"
            )
        } else {
            String::new()
        };
        // A peak at the search's last lag is no skew (a logger's skew is a sample or
        // two): the residual follows the input's slow history, which a time constant the
        // model lacks or a slow part left in the small signal gives.
        let lag = tests.input_correlation_lag;
        let causes = match (lag >= tests.lags, lag > SKEW_LAGS) {
            (true, _) => format!(
                "the peak sits at the last lag searched, so not a time skew: slow dynamics the model lacks (a time constant beyond the record's band: lower band_hz's f_min, raise na, nb) or a slow part left in the small signal ([detrend] method = \"smooth\"){normalisation}"
            ),
            (false, true) => format!(
                "the peak is {lag} samples back, beyond a logger's skew (a sample or two): dynamics the model lacks at about that time scale (a time constant: raise na, nb) or a slow part left in the small signal ([detrend] method = \"smooth\"){normalisation}"
            ),
            (false, false) => format!(
                "a time skew between the logged input and output ([data] delay_s = \"auto\" estimates it), a held input read as band-limited (set input_intersample = \"zoh\"), or dynamics the orders miss (a sensor filter or resonance: raise na, nb){normalisation}"
            ),
        };
        out.push(Warning::new(
            WarningCode::ResidualCorrelatesWithInput,
            format!("the residual{record} correlates with the input {} samples ({:.3} s) earlier: |rho| = {:.2}, above the 99 % bound {:.2} over {} lags; the model does not hold. Likely causes: {causes}; the coefficients and their bands are not to be trusted",
                tests.input_correlation_lag, tests.input_correlation_lag as f64 * ts, tests.input_correlation, tests.input_correlation_bound, tests.lags),
        ));
    }
    if tests.has_outlier() {
        out.push(Warning::new(
            WarningCode::ResidualOutlier,
            format!("the residual{record} peaks at {:.1} times its RMS near t = {:.2} s (above {}): an outlier in the data (a spike, a dropout); remove or repair those samples",
                tests.peak_factor, tests.peak_time_s, ltvid_analysis::residual::OUTLIER_PEAK_FACTOR),
        ));
    }
    out
}

/// `poor_fit` and a non-finite fit.
fn fit_warnings(view: &ResultView) -> Vec<Warning> {
    let mut out = Vec::new();
    let largest = view.poles.largest_real_part();
    let unstable = if view.open_loop && largest > 0.0 {
        format!(
            ". The model is unstable on part of the record (a frozen pole's real part reaches {largest:.3}) and was simulated in open loop, which drifts where a loop held the plant; for a closed loop, `[data] reference` (and `controller`) simulate it through the loop"
        )
    } else {
        String::new()
    };
    for (fit, record) in view.fits.iter().zip(["estimation", "validation"]) {
        match fit {
            Some(f) if !f.is_finite() => out.push(Warning::new(
                WarningCode::NonFiniteResult,
                format!("the fit on the {record} record is {f}"),
            )),
            Some(f) if *f < POOR_FIT => out.push(Warning::new(
                WarningCode::PoorFit,
                format!("the fit on the {record} record is {f:.3}{}, below {POOR_FIT}: the model explains little of the band-passed output; check the band, the orders and the noise{unstable}",
                    if *f < 0.0 { " (negative: worse than predicting zero)" } else { "" }),
            )),
            _ => {}
        }
    }
    out
}

/// `non_finite_result`: NaN or infinity anywhere in the results.
fn non_finite_warnings(view: &ResultView) -> Vec<Warning> {
    let mut out = Vec::new();
    let mut non_finite = fit::non_finite_diagnostics(&view.estimate.diagnostics);
    for c in view.estimate.coefficients() {
        let series = view.estimate.sampled_coefficient(c, 0);
        if series.is_err() || series.is_ok_and(|s| s.iter().any(|v| !v.is_finite())) {
            non_finite.push(format!("coefficient {c}"));
        }
    }
    if view
        .poles
        .branches
        .iter()
        .flatten()
        .any(|p| !(p.re.is_finite() && p.im.is_finite()))
    {
        non_finite.push("frozen poles".into());
    }
    if !non_finite.is_empty() {
        out.push(Warning::new(
            WarningCode::NonFiniteResult,
            format!("non-finite results: {}", non_finite.join(", ")),
        ));
    }
    out
}

/// `length_scale_short`, `few_equations`, `ill_conditioned`: the problem's shape.
fn problem_warnings(view: &ResultView) -> Vec<Warning> {
    let mut out = Vec::new();
    let d = &view.estimate.diagnostics;
    let config = view.config;
    out.extend(length_scale_short(config, d.length_scale_s));
    out.extend(fit::problem_size_warnings(d));
    out
}

/// `iwls_not_converged`, `gtls_not_converged`, `detrend_at_limit`.
fn convergence_warnings(view: &ResultView) -> Vec<Warning> {
    let mut out = Vec::new();
    let config = view.config;
    let failing = view
        .residual_tests
        .is_some_and(|t| t.correlates_with_input() || t.has_outlier());
    out.extend(fit::pass_warnings(
        view.estimate,
        config.estimator.iwls_iterations > 0,
        failing,
    ));
    if let (AutoOr::Auto, DetrendMode::SmallSignal, Some(k)) = (
        config.detrend.terms,
        config.detrend.mode,
        view.detrend_terms,
    ) && k >= config.detrend.max_terms
    {
        out.push(Warning::new(
            WarningCode::DetrendAtLimit,
            format!("the detrending criterion chose the largest number of terms allowed ({k}): the trend may be under-fitted; raise [detrend] max_terms"),
        ));
    }
    out
}

/// `pole_zero_cancellation` and `imaginary_axis`, each reported once at its first time.
fn pole_zero_warnings(poles: &PoleTracks, zeros: &[Vec<Complex64>]) -> Vec<Warning> {
    let mut out = Vec::new();
    let (cancelling, fraction) = poles.cancelling(zeros, (CANCELLATION_STD, CANCELLATION_RELATIVE));
    if let Some((t, z, distance, p)) = cancelling.first()
        && fraction >= CANCELLATION_FRACTION
    {
        out.push(Warning::new(
            WarningCode::PoleZeroCancellation,
            format!("at {:.0} % of the times (first at t = {t:.2} s) a frozen zero lies within its band of a frozen pole ({z:.4} is {distance:.2e} from {p:.4}): the pair cancels and the order is too high; lower na and nb", 100.0 * fraction),
        ));
    }
    'axis: for (i, t) in poles.times.iter().enumerate() {
        for b in 0..poles.branches.len() {
            let p = poles.branches[b][i];
            let (sr, si) = (poles.std_re[b][i], poles.std_im[b][i]);
            if p.im.abs() > 2.0 * si && p.re.abs() < 2.0 * sr {
                out.push(Warning::new(
                    WarningCode::ImaginaryAxis,
                    format!("at t = {t:.2} s the frozen pole {p:.4} lies on the imaginary axis within its band (an undamped mode)"),
                ));
                break 'axis;
            }
        }
    }
    out
}
