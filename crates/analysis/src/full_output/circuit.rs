//! The equivalent circuit a frozen impedance is: `Z(s) = sign B(s) / A(s)` in partial
//! fractions as `R0 + sum R_k / (1 + s tau_k)`, where its poles allow (the export of an
//! LTV model as lookup tables of `R0`, `R_k`, `C_k`).

/// The circuit `R0 + sum R_k / (1 + s tau_k)` a frozen impedance `Z(s) = sign B(s) / A(s)`
/// is (`a`, `b` ascending, `nb <= na`): `R0 = Z(inf)` (`sign b_na / a_na`, 0 when `nb <
/// na`), and for each pole `lambda_k` of `A`, `tau_k = -1 / lambda_k` and `R_k = -r_k /
/// lambda_k` with `r_k = sign B(lambda_k) / A'(lambda_k)` the residue. `(R0, [(R_k, C_k =
/// tau_k / R_k)])` with the stages by increasing `tau`; `None` where `Z` is no such circuit:
/// a pole that is not real and negative (within 1e-9 of its magnitude), two poles that
/// coincide, `nb > na`, or a resistance that is not positive.
pub fn frozen_circuit(a: &[f64], b: &[f64], sign: f64) -> Option<(f64, Vec<(f64, f64)>)> {
    let na = a.len().checked_sub(1)?;
    if b.len() > a.len() || na == 0 || a[na] == 0.0 {
        return None;
    }
    let poles = crate::poles::polynomial_roots(a).ok()?;
    let mut real = Vec::with_capacity(na);
    for pole in &poles {
        if pole.im.abs() > 1e-9 * pole.norm() || pole.re >= 0.0 {
            return None;
        }
        real.push(pole.re);
    }
    real.sort_by(|x, y| x.total_cmp(y));
    if real
        .windows(2)
        .any(|w| (w[0] - w[1]).abs() <= 1e-9 * w[0].abs())
    {
        return None;
    }
    let eval = |c: &[f64], s: f64| c.iter().rev().fold(0.0, |acc, v| acc * s + v);
    let derivative: Vec<f64> = (1..a.len()).map(|n| n as f64 * a[n]).collect();
    let r0 = if b.len() == a.len() {
        sign * b[na] / a[na]
    } else {
        0.0
    };
    let mut stages = Vec::with_capacity(na);
    for lambda in real {
        let residue = sign * eval(b, lambda) / eval(&derivative, lambda);
        let (tau, resistance) = (-1.0 / lambda, -residue / lambda);
        if !(resistance > 0.0 && resistance.is_finite()) {
            return None;
        }
        stages.push((resistance, tau / resistance));
    }
    (r0 > 0.0).then_some((r0, stages))
}

#[cfg(test)]
mod tests {
    /// `Z = R0 + R1 / (1 + s tau1) + R2 / (1 + s tau2)` written as `-B/A` (a monic `A`)
    /// comes back stage by stage.
    #[test]
    fn a_frozen_impedance_of_two_stages_is_its_circuit() {
        let (r0, r1, t1, r2, t2) = (0.02, 0.01, 3.0, 0.015, 80.0);
        // Z = [r0 (1 + s t1)(1 + s t2) + r1 (1 + s t2) + r2 (1 + s t1)] / ((1 + s t1)(1 + s t2))
        let den = [1.0, t1 + t2, t1 * t2];
        let num = [
            r0 + r1 + r2,
            r0 * (t1 + t2) + r1 * t2 + r2 * t1,
            r0 * t1 * t2,
        ];
        let a: Vec<f64> = den.iter().map(|v| v / den[2]).collect();
        let b: Vec<f64> = num.iter().map(|v| -v / den[2]).collect();
        let (r0_back, stages) = super::frozen_circuit(&a, &b, -1.0).unwrap();
        assert!((r0_back - r0).abs() < 1e-12);
        let expected = [(r1, t1 / r1), (r2, t2 / r2)];
        for ((r, c), (re, ce)) in stages.iter().zip(expected) {
            assert!(
                (r - re).abs() < 1e-12 && (c - ce).abs() < 1e-9 * ce,
                "{r} {c}"
            );
        }
        // Complex poles are no circuit.
        assert!(super::frozen_circuit(&[5.0, 2.0, 1.0], &[-1.0, 0.0, 0.0], -1.0).is_none());
    }
}
