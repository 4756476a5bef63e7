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
    crest_factor_of(peak(x), x.iter().map(|v| v * v).sum::<f64>(), x.len())
}

/// The crest factor from the peak `max |x|` and the sum of squares of `len` samples: the
/// one home of [`crest_factor`]'s formula, for callers that sum the squares in a pass of
/// their own (the same sum in the same order gives the same bits).
pub(crate) fn crest_factor_of(peak: f64, square_sum: f64, len: usize) -> f64 {
    let rms = (square_sum / len as f64).sqrt();
    if rms == 0.0 { 0.0 } else { peak / rms }
}

/// `max |x|` (0 for an empty or all-NaN `x`), on four lanes: a maximum does not depend on
/// the order it is taken in, so this is the one-by-one fold's number to the bit, in a loop
/// that is not bound by one comparison's latency.
pub(crate) fn peak(x: &[f64]) -> f64 {
    let mut lanes = [0.0f64; 4];
    let chunks = x.chunks_exact(4);
    let rest = chunks.remainder();
    for chunk in chunks {
        for (lane, v) in lanes.iter_mut().zip(chunk) {
            *lane = lane.max(v.abs());
        }
    }
    let partial = rest.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    lanes.iter().fold(partial, |m, v| m.max(*v))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The four-lane peak is the one-by-one fold's to the bit: lengths around the lanes,
    /// negative peaks, a NaN (ignored by both), and the empty signal.
    #[test]
    fn the_lane_peak_is_the_fold_to_the_bit() {
        let fold = |x: &[f64]| x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for len in [0usize, 1, 3, 4, 5, 8, 1001] {
            let mut x: Vec<f64> = (0..len)
                .map(|i| ((i as f64 * 0.61).sin() * 3.7).powi(3) - 0.2)
                .collect();
            if len > 2 {
                x[len / 2] = f64::NAN;
            }
            assert_eq!(peak(&x).to_bits(), fold(&x).to_bits(), "length {len}");
        }
    }
}
