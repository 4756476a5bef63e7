//! MacKay's fixed point of the evidence over the groups' prior precisions from a warm start,
//! its slow linear convergence extrapolated (`docs/method.md`, "The evidence search over
//! the prior stds").
//!
//! MacKay's update `T` converges linearly: near its fixed point `x*` (in `ln lambda`),
//! `x_{k+1} - x* ~ J (x_k - x*)`, and when one mode of `J` dominates, the steps shrink by a
//! rate `rho`: `d_{k+1} ~ rho d_k`. On the measured cell `rho` is about 0.9, so a step
//! below the tolerance is still `rho / (1 - rho)`, ten steps' worth, from the fixed point:
//! stopping there left each reweighting pass to move the precisions by one tolerance, and
//! the passes crept to their cap. Here the iteration stops only when the distance left,
//! `|d_k| rho / (1 - rho)` in each group with its own rate, is below the tolerance, and
//! where the steps are one mode's it jumps to `x_{k+1} + d_k rho / (1 - rho)` (Aitken's
//! delta-squared along that mode).

use crate::problem::Problem;
use crate::settings::Settings;
use crate::solve::Normal;

/// Largest number of MacKay fixed-point steps from a warm start.
const MACKAY_ITERATIONS: usize = 40;
/// The fixed point stops when no group's precision is estimated to lie further than this
/// from it (natural log; 1e-5 decades).
const MACKAY_TOLERANCE: f64 = 2.3e-5;
/// Rates of contraction beyond this (in magnitude) are neither extrapolated nor trusted to
/// stop: the distance left is more than 99 steps.
const LARGEST_RATE: f64 = 0.99;
/// Two steps whose directions' cosine is at least this (in magnitude) are one mode's.
const ALIGNED: f64 = 0.99;
/// The largest jump of an extrapolation in any group (natural log: a decade, the bound of
/// one step).
const LARGEST_JUMP: f64 = std::f64::consts::LN_10;

impl Settings {
    /// MacKay's fixed point of the evidence over the groups' prior precisions, from a warm
    /// start (the previous IWLS pass): with `r_e = lambda_g / u_e` on the deviations of
    /// group `g`, the stationarity of the log evidence (noise precision profiled) is
    /// `lambda_g = gamma_g / (omega E_g)`, `E_g = sum_e x_e^2 / u_e`,
    /// `gamma_g = sum_e (1 - r_e Sigma_ee)` with `Sigma = (G0 + diag r)^-1`. All groups move
    /// at once (one Cholesky and one inverse per step, instead of a coordinate search of
    /// about 60 solves per group), each by at most a decade, the slow convergence
    /// extrapolated (the module's docs); `None` when it does not settle (then the search
    /// runs).
    pub(super) fn mackay_prior(
        &self,
        problem: &Problem,
        normal: &Normal,
        start: &[f64],
    ) -> Option<Vec<f64>> {
        let mut log_lambda: Vec<f64> = start.iter().map(|l| l.ln()).collect();
        let mut steps = Contraction::default();
        for _ in 0..MACKAY_ITERATIONS {
            let next = self.mackay_step(problem, normal, &log_lambda)?;
            let step: Vec<f64> = next.iter().zip(&log_lambda).map(|(a, b)| a - b).collect();
            log_lambda = next;
            match steps.after(step) {
                Next::Settled => return Some(log_lambda.iter().map(|l| l.exp()).collect()),
                Next::Jump(jump) => log_lambda.iter_mut().zip(jump).for_each(|(x, d)| *x += d),
                Next::Step => {}
            }
        }
        None
    }

    /// One damped MacKay update of `ln lambda`: each group to `gamma_g / (omega E_g)`, by at
    /// most a decade (a far start otherwise overshoots into a prior so weak that the normal
    /// matrix is singular); `None` when the matrix does not factor or a precision is not
    /// finite and positive.
    fn mackay_step(
        &self,
        problem: &Problem,
        normal: &Normal,
        log_lambda: &[f64],
    ) -> Option<Vec<f64>> {
        let lambda: Vec<f64> = log_lambda.iter().map(|l| l.exp()).collect();
        let r = self.relative_precision(problem, normal, &lambda);
        let solution = normal.solve(&r).ok()?;
        let omega = normal.profiled_omega(&solution, &r);
        let sigma = normal.covariance(&solution, 1.0);
        let (energy, gamma) = self.group_statistics(problem, &solution.x, &lambda, &sigma);
        let next: Vec<f64> = (0..lambda.len())
            .map(|g| {
                let target = gamma[g] / (omega * energy[g]);
                target.clamp(0.1 * lambda[g], 10.0 * lambda[g]).ln()
            })
            .collect();
        next.iter().all(|l| l.is_finite()).then_some(next)
    }
}

/// What a linearly convergent fixed-point iteration does after a step.
#[derive(Debug, PartialEq)]
enum Next {
    /// The fixed point is within the tolerance.
    Settled,
    /// Add this to the iterate (the extrapolation to the fixed point), then go on.
    Jump(Vec<f64>),
    /// Take another step.
    Step,
}

/// The last step of a fixed-point iteration since its start or its last extrapolation.
#[derive(Default)]
struct Contraction {
    previous: Option<Vec<f64>>,
}

impl Contraction {
    /// After `step` (`d_k = x_{k+1} - x_k`): for each component the rate
    /// `rho_i = |d_ki / d_(k-1)i|` of the last two steps and the distance left,
    /// `|d_ki| rho_i / (1 - rho_i)`, the iteration settled when the largest is below the
    /// tolerance (per component: a fast mode's shrinking steps do not hide a slow one's).
    /// The first step after a start or a jump has no rate, and a component whose rate is
    /// not below [`LARGEST_RATE`] none to trust: they settle only when their step is below
    /// the tolerance by the largest rate trusted. The jump is taken only where the two
    /// steps are aligned (`|cos| >= ALIGNED`, one real mode dominating), with the signed
    /// rate `d_k . d_{k-1} / |d_{k-1}|^2` along it: a rotating contraction is left to its
    /// own steps.
    fn after(&mut self, step: Vec<f64>) -> Next {
        let untrusted_settles =
            |d: f64| d.abs() * LARGEST_RATE / (1.0 - LARGEST_RATE) < MACKAY_TOLERANCE;
        let Some(previous) = self.previous.replace(step.clone()) else {
            return match step.iter().all(|d| untrusted_settles(*d)) {
                true => Next::Settled,
                false => Next::Step,
            };
        };
        let settled = step.iter().zip(&previous).all(|(d, p)| {
            let rate = (d / p).abs();
            match rate < LARGEST_RATE {
                true => {
                    d.abs() < MACKAY_TOLERANCE && d.abs() * rate / (1.0 - rate) < MACKAY_TOLERANCE
                }
                false => untrusted_settles(*d),
            }
        });
        if settled {
            return Next::Settled;
        }
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let (norm, previous_norm) = (dot(&step, &step).sqrt(), dot(&previous, &previous).sqrt());
        let rate = norm / previous_norm;
        if rate.is_nan() || rate >= LARGEST_RATE {
            return Next::Step;
        }
        let cosine = dot(&step, &previous) / (norm * previous_norm);
        if cosine.abs() < ALIGNED {
            return Next::Step;
        }
        let factor = rate * cosine.signum() / (1.0 - rate * cosine.signum());
        self.previous = None;
        Next::Jump(
            step.iter()
                .map(|d| (d * factor).clamp(-LARGEST_JUMP, LARGEST_JUMP))
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear contraction `x_{k+1} = x* + J (x_k - x*)`: the steps run until `Settled`,
    /// jumping where told; returns the last iterate and the steps taken.
    fn iterate(jacobian: [[f64; 2]; 2], fixed: [f64; 2], start: [f64; 2]) -> ([f64; 2], usize) {
        let mut x = start;
        let mut steps = Contraction::default();
        for k in 1..=200 {
            let off = [x[0] - fixed[0], x[1] - fixed[1]];
            let next = [
                fixed[0] + jacobian[0][0] * off[0] + jacobian[0][1] * off[1],
                fixed[1] + jacobian[1][0] * off[0] + jacobian[1][1] * off[1],
            ];
            let step = vec![next[0] - x[0], next[1] - x[1]];
            x = next;
            match steps.after(step) {
                Next::Settled => return (x, k),
                Next::Jump(jump) => (0..2).for_each(|i| x[i] += jump[i]),
                Next::Step => {}
            }
        }
        (x, 200)
    }

    /// One slow mode (rate 0.92, the measured cell's), one fast: the iteration settles
    /// within the tolerance of the fixed point in a quarter of the steps the plain
    /// iteration needs to come as close, where stopping at the first step below the
    /// tolerance (the former rule) leaves it ten times the tolerance away.
    #[test]
    fn a_slow_contraction_settles_at_its_fixed_point() {
        let jacobian = [[0.92, 0.0], [0.0, 0.3]];
        let (fixed, start) = ([1.0, -2.0], [1.5, -1.0]);
        let (x, steps) = iterate(jacobian, fixed, start);
        let error = (x[0] - fixed[0]).abs().max((x[1] - fixed[1]).abs());
        // The plain iteration of the slow mode: its first step below the tolerance (the
        // former rule) and its first iterate within the tolerance.
        let (mut plain, mut first_below, mut within) = (start[0], None, None);
        for k in 1..=1000 {
            let next = fixed[0] + 0.92 * (plain - fixed[0]);
            if (next - plain).abs() < MACKAY_TOLERANCE && first_below.is_none() {
                first_below = Some((k, (next - fixed[0]).abs()));
            }
            plain = next;
            if (plain - fixed[0]).abs() < MACKAY_TOLERANCE {
                within = Some(k);
                break;
            }
        }
        let ((below_steps, below_error), within) = (first_below.unwrap(), within.unwrap());
        println!(
            "accelerated: {steps} steps, {error:.1e} from the fixed point; plain: first step \
             below the tolerance after {below_steps} ({below_error:.1e} away), within it \
             after {within}"
        );
        assert!(error < MACKAY_TOLERANCE, "{error}");
        assert!(4 * steps <= within, "{steps} against {within}");
        assert!(below_error > 10.0 * MACKAY_TOLERANCE);
    }

    /// A mixed, rotating contraction (a pair of complex rates of modulus 0.8) and an
    /// oscillating one (rate -0.9): each still settles within the tolerance.
    #[test]
    fn mixed_and_oscillating_contractions_settle() {
        let (c, s) = (0.8 * 0.5f64.cos(), 0.8 * 0.5f64.sin());
        for jacobian in [[[c, -s], [s, c]], [[-0.9, 0.0], [0.0, 0.5]]] {
            let (x, steps) = iterate(jacobian, [0.0, 0.0], [1.0, 1.0]);
            let error = x[0].abs().max(x[1].abs());
            println!("{jacobian:?}: {steps} steps, {error:.1e}");
            assert!(error < MACKAY_TOLERANCE && steps < 200, "{error} {steps}");
        }
    }
}
