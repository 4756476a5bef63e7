//! Results that no physical system gives: a coefficient of the sign the user knows it
//! cannot have (`[model] expect`: a negative inertia when the input's sign is flipped), and
//! an impedance with a negative real part (a passive one-port, such as a cell, has
//! `Re Z >= 0` at every frequency; a current of the wrong sign convention flips it at
//! every frequency, a filter on the voltage or a lag behind the current at the band's top).

use ltvid_analysis::FrozenValue;
use ltvid_estimator::{Coefficient, LtvEstimate};

use crate::pipeline::config::ExperimentConfig;
use crate::pipeline::warning::{Warning, WarningCode};

/// `unexpected_sign` when a coefficient lies beyond this many posterior std on the wrong
/// side of zero.
pub const SIGN_STD: f64 = 2.0;

/// `impedance_not_passive` when at least this share of the impedance grid has
/// `Re Z + 2 std < 0`.
pub const NOT_PASSIVE_SHARE: f64 = 0.1;

/// `impedance_not_passive` also when, at one frequency, at least half of the times have
/// `Re Z + 3 std < 0`: a consistent violation where the phase lag of a voltage sensor's
/// filter (a low-pass, a moving average) or of a delay passes -90 degrees, too few of the
/// grid's frequencies for [`NOT_PASSIVE_SHARE`].
pub const NOT_PASSIVE_FREQUENCY_STD: f64 = 3.0;

/// `unexpected_sign`: each coefficient of `[model] expect` that the estimate holds, at the
/// output grid's `times`, on the wrong side of zero by more than [`SIGN_STD`] std
/// somewhere (a constant: its value).
pub fn sign_warnings(
    config: &ExperimentConfig,
    estimate: &LtvEstimate,
    times: &[f64],
) -> Vec<Warning> {
    let mut out = Vec::new();
    let (na, nb) = estimate.orders();
    for (name, sign) in &config.model.candidates.expect {
        let Ok(coefficient) = Coefficient::try_from(name.as_str()) else {
            continue;
        };
        if coefficient.within(na, nb).is_err() {
            continue;
        }
        let wrong: Vec<(f64, f64)> = times
            .iter()
            .filter_map(|t| {
                let value = estimate.coefficient(coefficient, *t).ok()?;
                let std = estimate.coefficient_std(coefficient, *t).ok()?;
                (sign.factor() * value < -SIGN_STD * std).then_some((*t, value))
            })
            .collect();
        if let Some((t, value)) = wrong.first() {
            out.push(Warning::new(
                WarningCode::UnexpectedSign,
                format!(
                    "{name} is expected {} but is {value:.4e} at t = {t:.2} s ({} of {} times beyond {SIGN_STD} std): is the input's or the output's sign flipped (a current's sign convention, a sensor mounted the other way)?",
                    match sign.factor() > 0.0 {
                        true => "positive",
                        false => "negative",
                    },
                    wrong.len(),
                    times.len()
                ),
            ));
        }
    }
    out
}

/// `impedance_not_passive`: with `[analysis] impedance`, the share of the frozen
/// impedance's points where `Re Z < -2 std` is at least [`NOT_PASSIVE_SHARE`], or one
/// frequency's times are below zero beyond [`NOT_PASSIVE_FREQUENCY_STD`] at half of them.
pub fn passivity_warning(values: &[FrozenValue]) -> Option<Warning> {
    let below = |v: &&FrozenValue, std: f64| v.value.re + std * v.std_re < 0.0;
    let negative: Vec<&FrozenValue> = values.iter().filter(|v| below(v, 2.0)).collect();
    let least = |points: &[&FrozenValue]| {
        points
            .iter()
            .min_by(|a, b| a.value.re.total_cmp(&b.value.re))
            .map(|v| (v.value.re, v.t_s, v.f_hz))
    };
    let share = negative.len() as f64 / values.len().max(1) as f64;
    if share >= NOT_PASSIVE_SHARE {
        let (re, t, f) = least(&negative)?;
        return Some(Warning::new(
            WarningCode::ImpedanceNotPassive,
            format!(
                "the frozen impedance has a negative real part beyond 2 std at {:.0} % of its points (the least {re:.4e} at t = {t:.1} s, {f:.4} Hz): a passive cell's is positive at every frequency; is the current's sign convention the other one (discharge positive), or `impedance` the wrong sign?",
                100.0 * share,
            ),
        ));
    }
    let mut frequencies: Vec<f64> = values.iter().map(|v| v.f_hz).collect();
    frequencies.sort_by(f64::total_cmp);
    frequencies.dedup();
    let failing: Vec<(f64, Vec<&FrozenValue>)> = frequencies
        .iter()
        .filter_map(|f| {
            let at: Vec<&FrozenValue> = values.iter().filter(|v| v.f_hz == *f).collect();
            let under: Vec<&FrozenValue> = at
                .iter()
                .copied()
                .filter(|v| below(v, NOT_PASSIVE_FREQUENCY_STD))
                .collect();
            (2 * under.len() >= at.len()).then_some((*f, under))
        })
        .collect();
    let (lowest, _) = failing.first()?;
    let all: Vec<&FrozenValue> = failing
        .iter()
        .flat_map(|(_, v)| v.iter().copied())
        .collect();
    let (re, t, f) = least(&all)?;
    Some(Warning::new(
        WarningCode::ImpedanceNotPassive,
        format!(
            "the frozen impedance's real part is below zero beyond {NOT_PASSIVE_FREQUENCY_STD} std at half the times or more at {} of its frequencies, from {lowest:.4} Hz (the least {re:.4e} at t = {t:.1} s, {f:.4} Hz): a passive cell's is positive at every frequency; a phase lag at the band's top is a filter on the logged voltage (a low-pass or moving average inside the band) or a voltage logged after its current ([data] delay_s = \"auto\" estimates a delay)",
            failing.len(),
        ),
    ))
}
