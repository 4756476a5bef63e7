//! `capacity_mismatch` (`[data] capacity_ah`): a cell's state of charge is its current's
//! integral, `soc(t) = soc(0) - int_0^t i dt / (3600 Q)` (discharge positive, `Q` in Ah).
//! The capacity read from the record, the slope of `soc(t) - soc(0)` against the charge
//! `int_0^t u dt / 3600` (least squares through the origin), is what a gain on the current
//! sensor scales and what a current column that is not the current (the voltage in its
//! place) makes absurd. Neither shows in an open-loop record otherwise: the impedance of a
//! current read 1.2 times too large is 1/1.2 of the truth, and an admittance is as passive
//! as an impedance (`tests/validation_matrix/`, the battery's misses). With the capacity
//! declared the check compares; without it, nothing is read.

use crate::pipeline::warning::{Warning, WarningCode};

/// `capacity_mismatch` when the capacity read from the record differs from the declared one
/// by more than this share (a cell's capacity fades a few per cent over its life; a
/// state-of-charge column counted with another capacity shows here too).
pub const CAPACITY_TOLERANCE: f64 = 0.1;

/// `(capacity read, share of soc's variance the line explains)`: `soc(t) - soc(0) = -q(t)
/// / Q` with `q` the input's integral in Ah (rectangles of `ts`); `None` without charge
/// moved or a state of charge that does not move.
pub(crate) fn capacity_read(u: &[f64], soc: &[f64], ts: f64) -> Option<(f64, f64)> {
    let start = *soc.first()?;
    let mut charge = 0.0;
    let (mut xy, mut xx, mut yy) = (0.0, 0.0, 0.0);
    let mut points = Vec::with_capacity(u.len());
    for (current, p) in u.iter().zip(soc) {
        let (x, y) = (charge, p - start);
        xy += x * y;
        xx += x * x;
        yy += y * y;
        points.push((x, y));
        charge += current * ts / 3600.0;
    }
    if !(xx > 0.0 && yy > 0.0) {
        return None;
    }
    let slope = xy / xx;
    let residual: f64 = points.iter().map(|(x, y)| (y - slope * x).powi(2)).sum();
    let mean = points.iter().map(|(_, y)| y).sum::<f64>() / points.len() as f64;
    let spread: f64 = points.iter().map(|(_, y)| (y - mean).powi(2)).sum();
    let explained = if spread > 0.0 {
        1.0 - residual / spread
    } else {
        0.0
    };
    Some((-1.0 / slope, explained))
}

/// `capacity_mismatch` for the input `u` (the current, discharge positive) and the first
/// scheduling column `soc` against the declared `capacity_ah`.
pub(crate) fn on_capacity(u: &[f64], soc: &[f64], ts: f64, capacity_ah: f64) -> Option<Warning> {
    let (read, explained) = capacity_read(u, soc, ts)?;
    let off = (read - capacity_ah).abs() > CAPACITY_TOLERANCE * capacity_ah;
    (off || explained < 0.99).then(|| {
        Warning::new(
            WarningCode::CapacityMismatch,
            format!(
                "the state of charge moves as the input's charge over {read:.4} Ah (the line explains {:.1} % of it), against the declared capacity_ah = {capacity_ah}: the input is not the cell's current in amperes, discharge positive (a current sensor's gain, another column, or the current's other sign), or the state of charge was counted with another capacity; the impedance scales with the current's error",
                100.0 * explained
            ),
        )
    })
}

/// [`on_capacity`] of the record `loaded` when `config` declares `[data] capacity_ah` and a
/// scheduling column.
pub(crate) fn on_record(
    config: &crate::pipeline::ExperimentConfig,
    loaded: &crate::pipeline::data::load::Loaded,
) -> Option<Warning> {
    let capacity = config.data.as_ref()?.capacity_ah?;
    config.scheduling_column()?;
    on_capacity(&loaded.u, &loaded.scheduling, loaded.ts, capacity)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A constant 2.9 A discharge with a ripple on a 2.9 Ah cell reads 2.9 Ah; the current
    /// read 1.2 times too large reads 3.48 Ah and warns; the voltage in its place warns.
    #[test]
    fn the_capacity_read_from_the_record_is_the_declared_one_and_a_gain_is_seen() {
        let ts = 0.1;
        let current: Vec<f64> = (0..36_000)
            .map(|k| 2.9 + 0.3 * (0.05 * k as f64).sin())
            .collect();
        let mut soc = Vec::with_capacity(current.len());
        let mut charge = 0.9;
        for i in &current {
            soc.push(charge);
            charge -= i * ts / 3600.0 / 2.9;
        }
        let (read, explained) = capacity_read(&current, &soc, ts).unwrap();
        assert!(
            (read - 2.9).abs() < 1e-9 && explained > 0.999_999,
            "{read} {explained}"
        );
        assert!(on_capacity(&current, &soc, ts, 2.9).is_none());
        let gained: Vec<f64> = current.iter().map(|i| 1.2 * i).collect();
        let (read, _) = capacity_read(&gained, &soc, ts).unwrap();
        assert!((read - 3.48).abs() < 1e-9, "{read}");
        assert!(on_capacity(&gained, &soc, ts, 2.9).is_some());
        let voltage: Vec<f64> = soc
            .iter()
            .zip(&current)
            .map(|(p, i)| 3.3 + 0.8 * p - 0.02 * i)
            .collect();
        assert!(on_capacity(&voltage, &soc, ts, 2.9).is_some());
    }
}
