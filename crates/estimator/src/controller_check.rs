//! A given controller held against the record it is said to have run (see
//! `docs/experiment.md`, "The controller is checked").

use std::f64::consts::PI;

use faer::Mat;
use num_complex::Complex64;

use crate::controller::{Controller, LoopSpectra};
use crate::dense::column_scaled_least_squares;
use crate::error::{EstimatorError, Result};

/// How well a given `controller` explains the record: `||U - C E - boundary|| / ||U||` over
/// the bins `(0, f_Nyquist]`, with `e = r - y` and the boundary (the wrap-around of the
/// controller's states at the record's ends) fitted as `sum_{r=0}^{2+delay} c_r z^-r / D(z)`,
/// `D = (1 - z^-1)(1 - alpha z^-1)` (`alpha = exp(-2 pi f_d Ts)`, 0 without a filter).
/// Near 0 when `u` is this controller's output; near 1 or above when the controller is
/// wrong (a gain off by a factor, a sign) or the loop is open.
pub fn controller_residual(
    controller: &Controller,
    r: &[f64],
    u: &[f64],
    y: &[f64],
    ts: f64,
) -> Result<f64> {
    controller.validate()?;
    let spectra = LoopSpectra::new(r, u, y, ts, 0.5 / ts)?;
    let (corner, delay) = match *controller {
        Controller::DigitalPid {
            derivative_filter_hz,
            delay_samples,
            ..
        } => (Some(derivative_filter_hz), delay_samples),
        Controller::ContinuousPid {
            derivative_filter_hz,
            ..
        } => (derivative_filter_hz, 0),
    };
    let alpha = corner.map_or(0.0, |f| (-2.0 * PI * f * ts).exp());
    let one = Complex64::new(1.0, 0.0);
    let rows: Vec<(Complex64, Vec<Complex64>)> = spectra
        .bins
        .iter()
        .map(|k| {
            let w = 2.0 * PI * *k as f64 / (spectra.n as f64 * ts);
            let z_inv = Complex64::from_polar(1.0, -w * ts);
            let den = (one - z_inv) * (one - alpha * z_inv);
            let lhs = spectra.input[*k] - controller.response(w, ts) * spectra.error[*k];
            let cols = (0..3 + delay).map(|r| z_inv.powu(r as u32) / den).collect();
            (lhs, cols)
        })
        .collect();
    let real = |v: Complex64, r: usize| if r.is_multiple_of(2) { v.re } else { v.im };
    let a = Mat::from_fn(2 * rows.len(), 3 + delay, |r, c| real(rows[r / 2].1[c], r));
    let b = Mat::from_fn(2 * rows.len(), 1, |r, _| real(rows[r / 2].0, r));
    let x = column_scaled_least_squares(&a, &b).ok_or(EstimatorError::Singular {
        condition: f64::INFINITY,
        hint: "the controller's boundary terms are singular",
    })?;
    let squared: f64 = rows
        .iter()
        .map(|(lhs, cols)| {
            let boundary: Complex64 = cols.iter().zip(&x).map(|(c, v)| c * v).sum();
            (lhs - boundary).norm_sqr()
        })
        .sum();
    Ok(squared.sqrt() / spectra.input_norm)
}
