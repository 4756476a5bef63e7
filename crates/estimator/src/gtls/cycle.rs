//! The 2-cycle that stops the errors-in-variables passes, not converged (`docs/method.md`,
//! "Passes").

use crate::problem::largest_change;

/// The passes stop, not converged, at a 2-cycle: when a pass lands nearer the pass two
/// before it than this share of its step from the last one. (An oscillation
/// `x_k = x* + a (-rho)^k` has the share `(1 - rho) / rho`: below 0.1 for `rho > 0.91`,
/// which from a change of 0.1 needs more than the cap of passes to reach the tolerance.)
pub const CYCLE_SHARE: f64 = 0.1;

/// A 2-cycle ([`CYCLE_SHARE`]): the trajectories `next` lie nearer those two passes back,
/// `older`, than that share of `step`, their change from the last pass.
pub(super) fn is_cycling(older: &[Vec<f64>], next: &[Vec<f64>], step: f64) -> bool {
    largest_change(older, next) < CYCLE_SHARE * step
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three passes `k - 2, k - 1, k` of a trajectory `x* + a r^k` (one trajectory of three
    /// samples), as the refinement sees them: is the last a cycle's?
    fn cycling_at(rate: f64, k: i32) -> bool {
        let pass = |k: i32| -> Vec<Vec<f64>> {
            vec![
                (0..3)
                    .map(|i| 10.0 + i as f64 + 0.03 * rate.powi(k))
                    .collect(),
            ]
        };
        let (older, last, next) = (pass(k - 2), pass(k - 1), pass(k));
        is_cycling(&older, &next, largest_change(&last, &next))
    }

    /// The oscillation's share `(1 - rho) / rho` against the bound: a cycle above
    /// `rho = 1 / 1.1 = 0.909`, none below, and never a monotone convergence, however slow.
    #[test]
    fn an_oscillation_is_a_cycle_only_when_it_barely_shrinks() {
        for k in [2, 5, 9] {
            assert!(cycling_at(-0.95, k) && cycling_at(-0.92, k) && cycling_at(-1.0, k));
            assert!(!cycling_at(-0.9, k) && !cycling_at(-0.5, k));
            assert!(!cycling_at(0.99, k) && !cycling_at(0.5, k));
        }
    }
}
