//! `signal_saturated`: a logged signal that sits at its extreme value for a share of the
//! record, as a saturated logger, sensor or actuator makes it (`tests/validation_matrix/`:
//! the joint's logged force clipped at 0.8 of its reach put `a2` 3.6 posterior std off with
//! no other warning). A clip returns to one value again and again: the extreme is held
//! far more often than any other value, where a held or quantised signal holds every value
//! alike. A signal of few levels (a PRBS) is left alone.
//!
//! `signal_frozen`: a logged signal that repeats one value over a run of samples far longer
//! than any other run, as a stuck sensor or a logger that stopped updating makes it (the
//! noisy pendulum's sensor frozen for 2 s put `a2` 3.2 std off with no other warning). A
//! quantised signal repeats values in runs of every length alike (the measured cell's
//! voltage: runs of 71, 67, 66 samples), and is left alone.

use crate::pipeline::warning::{Warning, WarningCode};

/// `signal_saturated` when a signal holds its maximum (or minimum) in at least this many
/// samples ...
pub const SATURATED_SAMPLES: usize = 5;
/// ... and in this many times as many samples as it holds any other value: a clip returns
/// to one value again and again, a held or quantised signal holds every value alike.
pub const SATURATED_RATIO: usize = 3;
/// A signal with fewer distinct values than this is a signal of levels, not checked.
pub const LEVELS: usize = 50;

/// `(share at the maximum, share at the minimum)` of `x` when it is clipped there: `x`
/// has at least [`LEVELS`] distinct values and holds an extreme in at least
/// [`SATURATED_SAMPLES`] samples and [`SATURATED_RATIO`] times as many as any value
/// between.
pub(crate) fn saturated(x: &[f64]) -> Option<(f64, f64)> {
    let n = x.len();
    if n == 0 || x.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut sorted = x.to_vec();
    sorted.sort_by(f64::total_cmp);
    let counts: Vec<usize> = sorted.chunk_by(|a, b| a == b).map(<[f64]>::len).collect();
    if counts.len() < LEVELS {
        return None;
    }
    let (bottom, top) = (counts[0], counts[counts.len() - 1]);
    let between = counts[1..counts.len() - 1]
        .iter()
        .copied()
        .max()
        .unwrap_or(1);
    let clipped = |count: usize| count >= SATURATED_SAMPLES && count >= SATURATED_RATIO * between;
    (clipped(top) || clipped(bottom)).then_some((top as f64 / n as f64, bottom as f64 / n as f64))
}

/// `signal_frozen` when the longest run of one value is at least this many samples ...
pub const FROZEN_SAMPLES: usize = 10;
/// ... and this many times the next longest run.
pub const FROZEN_RATIO: usize = 5;

/// `(first sample, length)` of the run where `x` is frozen: its longest run of one repeated
/// value reaches [`FROZEN_SAMPLES`] and [`FROZEN_RATIO`] times the next longest run.
pub(crate) fn frozen(x: &[f64]) -> Option<(usize, usize)> {
    if x.is_empty() {
        return None;
    }
    // The longest run `(length, first sample)` and the next longest's length, in one pass.
    let ((mut longest, mut first), mut next, mut start) = ((0, 0), 0, 0);
    for k in 1..=x.len() {
        if k == x.len() || x[k] != x[start] {
            let length = k - start;
            if length > longest {
                (next, longest, first) = (longest, length, start);
            } else {
                next = next.max(length);
            }
            start = k;
        }
    }
    let next = next.max(1);
    (longest >= FROZEN_SAMPLES && longest >= FROZEN_RATIO * next).then_some((first, longest))
}

/// The warnings of the logged input `u` and output `y`.
pub(crate) fn on_saturation(u: &[f64], y: &[f64], ts: f64) -> Vec<Warning> {
    let frozen = [("input", u), ("output", y)].into_iter().filter_map(|(name, x)| {
        let (first, length) = frozen(x)?;
        Some(Warning::new(
            WarningCode::SignalFrozen,
            format!(
                "the {name} repeats one value for {length} samples from t = {:.3} s, {FROZEN_RATIO} times longer than any other run: a stuck sensor or a logger that stopped updating; the coefficients are biased there; check the {name} at that time",
                first as f64 * ts
            ),
        ))
    });
    let saturated = [("input", u), ("output", y)]
        .into_iter()
        .filter_map(|(name, x)| {
            let (top, bottom) = saturated(x)?;
            Some(Warning::new(
                WarningCode::SignalSaturated,
                format!(
                    "the {name} sits at exactly its maximum in {:.2} % of the samples and at its minimum in {:.2} %, more often than at any other value: a saturated logger, sensor or actuator records the clip, not the signal, and the coefficients are biased; check the {name}'s range",
                    100.0 * top,
                    100.0 * bottom,
                ),
            ))
        });
    saturated.chain(frozen).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stuck_sensor_is_frozen_and_a_held_or_quantised_signal_is_not() {
        let sine: Vec<f64> = (0..10_000).map(|k| (k as f64 * 0.01).sin()).collect();
        let mut stuck = sine.clone();
        (3000..3040).for_each(|k| stuck[k] = sine[3000]);
        assert_eq!(frozen(&stuck), Some((3000, 40)));
        assert!(frozen(&sine).is_none());
        let held: Vec<f64> = (0..10_000).map(|k| sine[k - k % 8]).collect();
        assert!(frozen(&held).is_none());
        let quantised: Vec<f64> = sine.iter().map(|v| (v * 20.0).round() / 20.0).collect();
        assert!(frozen(&quantised).is_none());
        let warnings = on_saturation(&sine, &stuck, 0.01);
        assert_eq!(warnings.len(), 1);
        assert!(
            warnings[0].message.contains("t = 30.000 s"),
            "{}",
            warnings[0].message
        );
    }

    #[test]
    fn a_clipped_sine_is_saturated_and_a_sine_or_a_binary_signal_is_not() {
        let sine: Vec<f64> = (0..10_000).map(|k| (k as f64 * 0.01).sin()).collect();
        assert!(saturated(&sine).is_none());
        let clipped: Vec<f64> = sine.iter().map(|v| v.clamp(-2.0, 0.95)).collect();
        let (top, bottom) = saturated(&clipped).unwrap();
        // sin > 0.95 over 2 acos(0.95) / (2 pi) of the time.
        let expected = 2.0 * 0.95f64.acos() / std::f64::consts::TAU;
        assert!((top - expected).abs() < 0.005, "{top} against {expected}");
        assert!(bottom < 0.001);
        let binary: Vec<f64> = sine.iter().map(|v| v.signum()).collect();
        assert!(saturated(&binary).is_none());
        // Held over 8 samples, or quantised to 200 levels: every value is held alike.
        let held: Vec<f64> = (0..10_000).map(|k| sine[k - k % 8]).collect();
        assert!(saturated(&held).is_none());
        let quantised: Vec<f64> = sine.iter().map(|v| (v * 100.0).round() / 100.0).collect();
        assert!(saturated(&quantised).is_none());
        // A clip that only grazes the peaks (sin above 0.9999 near each of 16 peaks) is one.
        let grazed: Vec<f64> = sine.iter().map(|v| v.min(0.9999)).collect();
        let (top, _) = saturated(&grazed).unwrap();
        assert!(top < 0.01, "{top}");
        assert_eq!(on_saturation(&sine, &clipped, 0.01).len(), 1);
    }
}
