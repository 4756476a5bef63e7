//! Which harmonics of a multisine's grid carry power: every one in the band, the odd ones,
//! random-odd (one of each three odd lines left out, for detecting odd distortion), or a
//! seeded random subset of a given size. See [`crate::multisine`].

use rand::Rng;
use rand::seq::index::sample;
use serde::{Deserialize, Serialize};

use crate::dft::check_band_edges;
use crate::error::{Result, SignalsError, check_positive};

/// Which grid lines of the band carry power.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LineSelection {
    /// Every harmonic of `1/T_ms` in the band.
    All,
    /// Odd harmonics only (even nonlinear distortion falls on the even lines).
    Odd,
    /// Odd harmonics with one of every consecutive group of three removed at random
    /// (detection lines for odd nonlinear distortion).
    RandomOdd,
    /// A given count of harmonics chosen at random in the band (the paper's pendulum:
    /// 150 of the 400 lines in [0.01, 4] Hz at `T_ms = 100` s).
    Random,
}

/// The harmonics of `1/period_s` in the band, selected as asked.
pub fn select_lines(
    period_s: f64,
    band_hz: [f64; 2],
    selection: LineSelection,
    count: Option<usize>,
    rng: &mut impl Rng,
) -> Result<Vec<usize>> {
    check_positive("multisine period", period_s)?;
    check_band_edges(band_hz)?;
    let [f_min, f_max] = band_hz;
    let lo = (f_min * period_s - 1e-9).ceil().max(1.0) as usize;
    let hi = (f_max * period_s + 1e-9).floor() as usize;
    let all: Vec<usize> = (lo..=hi).collect();
    let no_line = |grid| SignalsError::NoLineInBand {
        grid,
        f_min,
        f_max,
        spacing_hz: 1.0 / period_s,
    };
    if all.is_empty() {
        return Err(no_line("multisine grid"));
    }
    let odd: Vec<usize> = all.iter().copied().filter(|k| k % 2 == 1).collect();
    let lines = match selection {
        LineSelection::All => all,
        LineSelection::Odd => odd,
        LineSelection::RandomOdd => {
            let mut kept = Vec::with_capacity(odd.len());
            for group in odd.chunks(3) {
                if group.len() == 3 {
                    let drop = rng.random_range(0..3);
                    kept.extend(
                        group
                            .iter()
                            .enumerate()
                            .filter(|(i, _)| *i != drop)
                            .map(|(_, k)| *k),
                    );
                } else {
                    kept.extend_from_slice(group);
                }
            }
            kept
        }
        LineSelection::Random => {
            let requested = count.unwrap_or(all.len());
            if requested > all.len() {
                return Err(SignalsError::TooManyLines {
                    requested,
                    available: all.len(),
                });
            }
            if requested == 0 {
                return Err(SignalsError::NotPositive {
                    what: "number of multisine lines",
                    value: 0.0,
                });
            }
            let mut chosen: Vec<usize> = sample(rng, all.len(), requested)
                .into_iter()
                .map(|i| all[i])
                .collect();
            chosen.sort_unstable();
            chosen
        }
    };
    if lines.is_empty() {
        return Err(no_line("odd grid"));
    }
    Ok(lines)
}
