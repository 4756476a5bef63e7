//! Phase laws and the crest factor, shared by the multisine design and the crest-factor
//! optimiser (Schroeder 1970 for the phase law; see `multisine.rs`).

use std::f64::consts::PI;

use rand::Rng;

/// Uniform random phases in `[0, 2 pi)`.
pub fn random_phases(count: usize, rng: &mut impl Rng) -> Vec<f64> {
    (0..count).map(|_| rng.random::<f64>() * 2.0 * PI).collect()
}

/// Schroeder's phases for the given amplitudes: `phi_l = -2 pi sum_{i<l} (l - i) p_i`.
pub fn schroeder_phases(amplitudes: &[f64]) -> Vec<f64> {
    let total: f64 = amplitudes.iter().map(|a| a * a).sum();
    let powers: Vec<f64> = amplitudes.iter().map(|a| a * a / total).collect();
    (0..amplitudes.len())
        .map(|l| {
            let s: f64 = (0..l).map(|i| (l - i) as f64 * powers[i]).sum();
            (-2.0 * PI * s).rem_euclid(2.0 * PI)
        })
        .collect()
}

/// Crest factor `max |x| / RMS(x)` of a sampled signal (0 for an all-zero signal).
pub fn crest_factor(x: &[f64]) -> f64 {
    let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
    if rms == 0.0 { 0.0 } else { peak / rms }
}
