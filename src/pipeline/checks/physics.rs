//! Results that no physical system gives: a coefficient of the sign the user knows it
//! cannot have (`[model] expect`: a negative inertia when the input's sign is flipped), and
//! an impedance with a negative real part (a passive one-port, such as a cell, has
//! `Re Z >= 0` at every frequency; a current of the wrong sign convention flips it).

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
/// impedance's points where `Re Z < -2 std` is at least [`NOT_PASSIVE_SHARE`].
pub fn passivity_warning(values: &[FrozenValue]) -> Option<Warning> {
    if values.is_empty() {
        return None;
    }
    let negative: Vec<&FrozenValue> = values
        .iter()
        .filter(|v| v.value.re + 2.0 * v.std_re < 0.0)
        .collect();
    let share = negative.len() as f64 / values.len() as f64;
    (share >= NOT_PASSIVE_SHARE).then(|| {
        let worst = negative
            .iter()
            .min_by(|a, b| a.value.re.total_cmp(&b.value.re))
            .expect("at least one point");
        Warning::new(
            WarningCode::ImpedanceNotPassive,
            format!(
                "the frozen impedance has a negative real part beyond 2 std at {:.0} % of its points (the least {:.4e} at t = {:.1} s, {:.4} Hz): a passive cell's is positive at every frequency; is the current's sign convention the other one (discharge positive), or `impedance` the wrong sign?",
                100.0 * share,
                worst.value.re,
                worst.t_s,
                worst.f_hz
            ),
        )
    })
}
