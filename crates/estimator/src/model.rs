//! Model structure: which coefficients exist, which vary, which is fixed to 1.

use std::fmt;

use num_complex::Complex64;

use crate::error::{EstimatorError, Result};

/// `sum_n c[n] s^n` (`c` in ascending powers) by Horner's rule: a frozen polynomial
/// `A(t, s)` or `B(t, s)` at `s = j w` (the one home of the formula; 0 for no `c`).
pub fn polynomial_at(ascending: &[f64], s: Complex64) -> Complex64 {
    ascending
        .iter()
        .rev()
        .fold(Complex64::new(0.0, 0.0), |acc, c| acc * s + c)
}

/// Which side of the ODE a coefficient multiplies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Side {
    /// `a_n`, multiplying `y^(n)`.
    Output,
    /// `b_m`, multiplying `u^(m)`.
    Input,
}

/// A coefficient `a_n` or `b_m`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Coefficient {
    /// Output (`a`) or input (`b`) side.
    pub side: Side,
    /// Derivative order.
    pub order: usize,
}

impl Coefficient {
    /// `a_n`.
    pub fn a(order: usize) -> Self {
        Self {
            side: Side::Output,
            order,
        }
    }

    /// `b_m`.
    pub fn b(order: usize) -> Self {
        Self {
            side: Side::Input,
            order,
        }
    }

    /// The coefficient fixed to 1 when none is given: `b0` for `nb = 0` (the paper's
    /// structures), the leading output coefficient `a<na>` for `nb >= 1` (a monic `A`).
    pub fn default_fixed(na: usize, nb: usize) -> Self {
        match nb {
            0 => Self::b(0),
            _ => Self::a(na),
        }
    }

    /// Every coefficient of orders `(na, nb)` in the order `a0..a_na, b0..b_nb`.
    pub fn all(na: usize, nb: usize) -> impl Iterator<Item = Self> {
        (0..=na).map(Self::a).chain((0..=nb).map(Self::b))
    }

    /// This coefficient when the model of orders `(na, nb)` has it, else
    /// [`EstimatorError::UnknownCoefficient`] listing the model's coefficients.
    pub fn within(self, na: usize, nb: usize) -> Result<Self> {
        let max = if self.side == Side::Output { na } else { nb };
        if self.order > max {
            return Err(EstimatorError::UnknownCoefficient {
                name: self.to_string(),
                na,
                nb,
                valid: all_names(na, nb),
            });
        }
        Ok(self)
    }

    /// `+1` for `a` (left-hand side), `-1` for `b` (moved to the left).
    pub(crate) fn sign(&self) -> f64 {
        match self.side {
            Side::Output => 1.0,
            Side::Input => -1.0,
        }
    }
}

impl fmt::Display for Coefficient {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let letter = if self.side == Side::Output { 'a' } else { 'b' };
        write!(f, "{letter}{}", self.order)
    }
}

/// `a0, a1, ..., b0, ...`: the coefficients of orders `(na, nb)`, for messages.
fn all_names(na: usize, nb: usize) -> String {
    Coefficient::all(na, nb)
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

impl std::str::FromStr for Coefficient {
    type Err = EstimatorError;

    /// `"a<n>"` or `"b<m>"` (the names of the experiment file's `[model]` keys); the order
    /// is checked against a model's by [`Coefficient::within`] (the builder does).
    fn from_str(name: &str) -> Result<Self> {
        let bad = || EstimatorError::BadCoefficientName(name.to_string());
        let (side, rest) = match name.split_at_checked(1) {
            Some(("a", rest)) => (Side::Output, rest),
            Some(("b", rest)) => (Side::Input, rest),
            _ => return Err(bad()),
        };
        if rest.is_empty() || !rest.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad());
        }
        let order = rest.parse().map_err(|_| bad())?;
        Ok(Self { side, order })
    }
}

impl TryFrom<&str> for Coefficient {
    type Error = EstimatorError;

    fn try_from(name: &str) -> Result<Self> {
        name.parse()
    }
}

impl TryFrom<&String> for Coefficient {
    type Error = EstimatorError;

    fn try_from(name: &String) -> Result<Self> {
        name.parse()
    }
}

/// The validated model structure.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelStructure {
    /// Output order `na`.
    pub na: usize,
    /// Input order `nb`.
    pub nb: usize,
    /// The coefficient fixed to 1.
    pub fixed: Coefficient,
    /// The free coefficients, in the order `a0..a_na, b0..b_nb` (without the fixed one),
    /// each with whether it varies in time.
    pub free: Vec<(Coefficient, bool)>,
}

impl ModelStructure {
    /// Validate the coefficients against the orders and build the structure.
    pub fn new(na: usize, nb: usize, varying: &[Coefficient], fixed: Coefficient) -> Result<Self> {
        let fixed = fixed.within(na, nb)?;
        let mut varying_ids = Vec::new();
        for c in varying {
            let c = c.within(na, nb)?;
            if c == fixed {
                return Err(EstimatorError::FixedAndVarying(c.to_string()));
            }
            if varying_ids.contains(&c) {
                return Err(EstimatorError::DuplicateVarying(c.to_string()));
            }
            varying_ids.push(c);
        }
        let free = Coefficient::all(na, nb)
            .filter(|c| *c != fixed)
            .map(|c| (c, varying_ids.contains(&c)))
            .collect();
        Ok(Self {
            na,
            nb,
            fixed,
            free,
        })
    }

    /// True when some coefficient varies.
    pub fn has_varying(&self) -> bool {
        self.free.iter().any(|(_, v)| *v)
    }
}

#[cfg(test)]
mod polynomial_tests {
    use super::*;

    #[test]
    fn horner_is_the_sum_of_powers() {
        let s = Complex64::new(0.3, 2.0);
        let c = [98.1, 1.0, 10.0, -0.5];
        let direct: Complex64 = c
            .iter()
            .enumerate()
            .map(|(n, v)| s.powu(n as u32) * v)
            .sum();
        assert!((polynomial_at(&c, s) - direct).norm() < 1e-12 * direct.norm());
        assert_eq!(polynomial_at(&[], s), Complex64::new(0.0, 0.0));
    }
}
