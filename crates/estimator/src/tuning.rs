//! Hyperparameters: the prior precisions of the unknowns and the evidence search over the
//! prior std (see `solve.rs` for the evidence).

use crate::error::Result;
use crate::evidence_line::GroupLine;
use crate::problem::{Problem, Unknown};
use crate::settings::{Hyper, Settings};
use crate::solve::{Normal, golden_min};

mod mackay;

/// Relative weight of the smooth term's prior: in column-normalised coordinates its
/// precision is this fraction of one column's data information (scaled by the SE decay).
const SMOOTH_PRIOR_RELATIVE: f64 = 1e-6;

/// What the evidence search returns for one weight set.
pub(crate) struct Tuned {
    /// Relative prior precision scale of each group of varying coefficients.
    pub lambda: Vec<f64>,
    /// Noise precision scale `omega`.
    pub omega: f64,
    /// Log evidence at these values.
    pub log_evidence: f64,
}

impl Settings {
    /// Relative prior precisions `r_e` for the given per-coefficient `lambda` (auto) or
    /// fixed prior std and `omega`.
    pub(crate) fn relative_precision(
        &self,
        problem: &Problem,
        normal: &Normal,
        lambda: &[f64],
    ) -> Vec<f64> {
        let first_unit = problem
            .unknowns
            .iter()
            .zip(&problem.unit_variance)
            .find(|(u, _)| matches!(u, Unknown::Smooth(0)))
            .map_or(1.0, |(_, v)| *v);
        problem
            .unknowns
            .iter()
            .enumerate()
            .map(|(e, unknown)| match unknown {
                Unknown::Deviation(c, _) => lambda[self.group(*c)] / problem.unit_variance[e],
                Unknown::Smooth(_) => {
                    SMOOTH_PRIOR_RELATIVE * first_unit
                        / (problem.unit_variance[e] * normal.scale[e] * normal.scale[e])
                }
                _ => 0.0,
            })
            .collect()
    }

    /// Index of free coefficient `c` among the varying ones.
    pub(crate) fn group(&self, c: usize) -> usize {
        self.structure.free[..c].iter().filter(|(_, v)| *v).count()
    }

    fn groups(&self) -> usize {
        self.structure.free.iter().filter(|(_, v)| *v).count()
    }

    /// Hyperparameters for one weight set.
    /// `omega_fixed` is the absolute noise precision scale when the prior std is fixed.
    pub(crate) fn tune(
        &self,
        problem: &Problem,
        normal: &Normal,
        omega_fixed: Option<f64>,
        warm_start: Option<&[f64]>,
    ) -> Result<Tuned> {
        let groups = self.groups();
        match (self.prior_std, omega_fixed) {
            (Hyper::Fixed(s), Some(omega)) => {
                let lambda = vec![1.0 / (omega * s * s); groups];
                let r = self.relative_precision(problem, normal, &lambda);
                let sol = normal.solve(&r)?;
                Ok(Tuned {
                    log_evidence: normal.log_evidence(&sol, &r, omega),
                    lambda,
                    omega,
                })
            }
            (Hyper::Fixed(s), None) => {
                // First pass with a fixed prior: estimate omega from the residual of a
                // weak-prior solve, then use the user's prior.
                let weak = vec![1e-6 / (s * s); groups];
                let r = self.relative_precision(problem, normal, &weak);
                let sol = normal.solve(&r)?;
                let omega = normal.profiled_omega(&sol, &r);
                self.tune(problem, normal, Some(omega), None)
            }
            (Hyper::Auto, _) => {
                let log_lambda = self.search_prior(problem, normal, warm_start);
                let lambda: Vec<f64> = log_lambda.iter().map(|v| 10f64.powf(*v)).collect();
                let r = self.relative_precision(problem, normal, &lambda);
                let sol = normal.solve(&r)?;
                let omega = normal.profiled_omega(&sol, &r);
                Ok(Tuned {
                    log_evidence: normal.log_evidence(&sol, &r, omega),
                    lambda,
                    omega,
                })
            }
        }
    }

    /// MacKay's statistics of each group of varying coefficients at estimate `x`, for group
    /// precisions `lambda` (`r_e = lambda_g / u_e` on the group's deviations, `u_e` the
    /// unit-std prior variance of basis function `e`) and the posterior `covariance` in the
    /// same units: the prior energy `E_g = sum_e x_e^2 / u_e` and the number of
    /// well-determined parameters `gamma_g = sum_e (1 - r_e Sigma_ee)`. The fixed point
    /// `lambda_g = gamma_g / E_g` (times the noise precision when it is profiled) is the
    /// evidence's stationary point (MacKay 1992); used by the warm starts here and by the
    /// errors-in-variables passes.
    pub(crate) fn group_statistics(
        &self,
        problem: &Problem,
        x: &[f64],
        lambda: &[f64],
        covariance: &faer::Mat<f64>,
    ) -> (Vec<f64>, Vec<f64>) {
        let groups = lambda.len();
        let (mut energy, mut gamma) = (vec![0.0; groups], vec![0.0; groups]);
        for (e, unknown) in problem.unknowns.iter().enumerate() {
            if let Unknown::Deviation(c, _) = *unknown {
                let g = self.group(c);
                let u = problem.unit_variance[e];
                let s2 = 1.0 / lambda[g];
                energy[g] += x[e] * x[e] / u;
                gamma[g] += 1.0 - covariance[(e, e)] / (s2 * u);
            }
        }
        (energy, gamma)
    }

    /// The evidence search over `log10 lambda` of each group of varying coefficients: a
    /// scan around the centre (cold: 24 decades in steps of one; warm: 2 decades in steps
    /// of a half), then 16 golden-section steps, swept over the groups (3 sweeps when
    /// there are several, the second and third scanning 3 decades around the first's
    /// optimum). With several groups a warm start goes to MacKay's fixed point
    /// instead, and to the search only if the fixed point does not settle. (From a cold
    /// start the fixed point overshoots into singular priors: seen on the battery.)
    fn search_prior(
        &self,
        problem: &Problem,
        normal: &Normal,
        warm_start: Option<&[f64]>,
    ) -> Vec<f64> {
        let groups = self.groups();
        // Centre of the search: prior information equal to one column's data
        // information for the first basis function of each group.
        let cold: Vec<f64> = (0..groups)
            .map(|g| {
                let e = problem
                    .unknowns
                    .iter()
                    .position(|u| matches!(u, Unknown::Deviation(c, 0) if self.group(*c) == g))
                    .expect("each group has a first function");
                (problem.unit_variance[e] / (normal.scale[e] * normal.scale[e])).log10()
            })
            .collect();
        // A cold start scans 24 decades in steps of one; a warm start (the previous
        // IWLS pass) 2 decades in steps of a half. Then 16 golden-section steps (to 2e-3 decades).
        if let Some(previous) = warm_start
            && groups > 1
            && let Some(lambda) = self.mackay_prior(problem, normal, previous)
        {
            return lambda.iter().map(|l| l.log10()).collect();
        }
        let (mut log_lambda, half_width, step) = match warm_start {
            Some(previous) => (
                previous.iter().map(|l| l.log10()).collect::<Vec<_>>(),
                2,
                0.5,
            ),
            None => (cold, 12, 1.0),
        };
        let sweeps = if groups > 1 { 3 } else { 1 };
        for sweep in 0..sweeps {
            // The later sweeps only follow the coupling between groups: 3 decades around
            // the first sweep's optimum.
            let half_width = if sweep == 0 {
                half_width
            } else {
                half_width.min(3)
            };
            for g in 0..groups {
                log_lambda[g] =
                    self.coordinate(problem, normal, (&log_lambda, g), (half_width, step));
            }
        }
        log_lambda
    }

    /// One coordinate step of [`Self::search_prior`] along group `g`'s `log10 lambda`
    /// through `log_lambda`: on the group's line (one factorisation of the rest, then
    /// `m x m` per point), or by the whole solve at each point when the rest does not factor.
    fn coordinate(
        &self,
        problem: &Problem,
        normal: &Normal,
        (log_lambda, g): (&[f64], usize),
        (half_width, step): (i32, f64),
    ) -> f64 {
        let centre = log_lambda[g];
        if let Some(line) = self.group_line(problem, normal, log_lambda, g) {
            let along = |x: f64| {
                line.log_evidence(10f64.powf(x))
                    .map_or(f64::INFINITY, |v| -v)
            };
            return coordinate_step(&along, centre, half_width, step);
        }
        let whole = |x: f64| {
            let mut lambda: Vec<f64> = log_lambda.iter().map(|v| 10f64.powf(*v)).collect();
            lambda[g] = 10f64.powf(x);
            let r = self.relative_precision(problem, normal, &lambda);
            match normal.solve(&r) {
                Ok(sol) => {
                    let omega = normal.profiled_omega(&sol, &r);
                    -normal.log_evidence(&sol, &r, omega)
                }
                Err(_) => f64::INFINITY,
            }
        };
        coordinate_step(&whole, centre, half_width, step)
    }

    /// The evidence along group `g`'s precision through `log_lambda` (the others held):
    /// the group's unknowns with their unit-std precisions `1 / u_e`; `None` when the rest
    /// of the matrix does not factor.
    fn group_line<'a>(
        &self,
        problem: &Problem,
        normal: &'a Normal,
        log_lambda: &[f64],
        g: usize,
    ) -> Option<GroupLine<'a>> {
        let lambda: Vec<f64> = log_lambda.iter().map(|v| 10f64.powf(*v)).collect();
        let r = self.relative_precision(problem, normal, &lambda);
        let (group, unit_precision): (Vec<usize>, Vec<f64>) = problem
            .unknowns
            .iter()
            .enumerate()
            .filter(|(_, u)| matches!(u, Unknown::Deviation(c, _) if self.group(*c) == g))
            .map(|(e, _)| (e, 1.0 / problem.unit_variance[e]))
            .unzip();
        GroupLine::new(normal, &r, &group, &unit_precision)
    }
}

/// One coordinate of the evidence search: one group's `log10 lambda` scanned over
/// `centre + step k`, `|k| <= half_width`, then 16 golden-section steps around the best
/// point; the argument of the smallest `objective` (the negative log evidence along it).
fn coordinate_step(objective: &dyn Fn(f64) -> f64, centre: f64, half_width: i32, step: f64) -> f64 {
    let mut best = (centre, f64::INFINITY);
    for offset in -half_width..=half_width {
        let x = centre + step * offset as f64;
        let v = objective(x);
        if v < best.1 {
            best = (x, v);
        }
    }
    let (arg, _) = golden_min(objective, best.0 - step, best.0 + step, 16);
    arg
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal as Gaussian};

    use super::*;
    use crate::LtvEstimator;
    use crate::model::Coefficient;
    use crate::settings::Intersample;
    use crate::spectra::Spectra;

    /// `y'' + a1(t) y' + a0(t) y = u` in open loop, 200 s at 20 Hz, with 5 % output noise;
    /// a1 and a0 varying: two groups of prior precisions.
    fn two_group_problem() -> (Settings, Problem, Normal) {
        let (n, ts) = (4000, 0.05);
        let mut spec = ltvid_signals::MultisineSpec::new(50.0, [0.02, 3.0], 1.0);
        spec.sample_rate_hz = 20.0;
        let multisine = spec.design().unwrap();
        let a1 = |t: f64| 1.0 + 0.3 * (2.0 * std::f64::consts::PI * t / 200.0).sin();
        let a0 = |t: f64| 4.0 + (2.0 * std::f64::consts::PI * t / 150.0).cos();
        let ode = ltvid_sim::LtvOde {
            a2: 1.0,
            a1: &a1,
            a0: &a0,
            pid: None,
        };
        let (u, mut y) = ltvid_sim::simulate_ltv(&ode, &multisine, n, ts, 4).unwrap();
        let spread = y.iter().map(|v| v * v).sum::<f64>().sqrt() / (n as f64).sqrt() * 0.05;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let noise = Gaussian::new(0.0, spread).unwrap();
        y.iter_mut().for_each(|v| *v += noise.sample(&mut rng));
        let estimator = LtvEstimator::builder()
            .orders(2, 0)
            .varying([Coefficient::a(0), Coefficient::a(1)])
            .band_hz(0.02, 3.0)
            .build()
            .unwrap()
            .settings()
            .clone();
        let spectra = Spectra::new(n, ts, [0.02, 3.0], Intersample::BandLimited).unwrap();
        let basis = estimator.basis_for(n as f64 * ts, 40.0);
        let problem = estimator.problem(&spectra, &u, &y, &basis);
        let normal = Normal::new(
            &problem.columns,
            &problem.rhs,
            &vec![1.0; spectra.bins.len()],
        )
        .unwrap();
        (estimator, problem, normal)
    }

    fn evidence(e: &Settings, problem: &Problem, normal: &Normal, lambda: &[f64]) -> f64 {
        let r = e.relative_precision(problem, normal, lambda);
        let solution = normal.solve(&r).unwrap();
        let omega = normal.profiled_omega(&solution, &r);
        normal.log_evidence(&solution, &r, omega)
    }

    /// The oracle of `evidence_line.rs`: along each group's precision, over 24 decades
    /// around the search's optimum, the line's evidence is the direct solve's: to 1e-12
    /// within 6 decades, and to 1e-8 at the far, weak-prior end (a decade of prior less is
    /// a decade more of condition number, 1e12 there, for both computations).
    #[test]
    fn the_line_equals_the_direct_evidence() {
        let (estimator, problem, normal) = two_group_problem();
        let searched = estimator.tune(&problem, &normal, None, None).unwrap();
        let log_lambda: Vec<f64> = searched.lambda.iter().map(|l| l.log10()).collect();
        let (mut near, mut far) = (0.0f64, 0.0f64);
        for g in 0..log_lambda.len() {
            let line = estimator
                .group_line(&problem, &normal, &log_lambda, g)
                .expect("the rest factors");
            for k in -48i32..=48 {
                let x = log_lambda[g] + 0.25 * k as f64;
                let mut lambda = searched.lambda.clone();
                lambda[g] = 10f64.powf(x);
                let direct = evidence(&estimator, &problem, &normal, &lambda);
                let along = line.log_evidence(lambda[g]).unwrap();
                let relative = (along - direct).abs() / direct.abs();
                match k.abs() <= 24 {
                    true => near = near.max(relative),
                    false => far = far.max(relative),
                }
            }
        }
        println!(
            "log evidence, line against direct: {near:.1e} within 6 decades, {far:.1e} beyond"
        );
        assert!(near < 1e-12 && far < 1e-8, "{near} {far}");
    }

    #[test]
    fn the_fixed_point_is_the_evidence_maximum_of_the_search() {
        let (estimator, problem, normal) = two_group_problem();
        let searched = estimator.tune(&problem, &normal, None, None).unwrap();
        // From a start a decade off in each group, the fixed point comes back.
        let start: Vec<f64> = searched
            .lambda
            .iter()
            .zip([10.0, 0.1])
            .map(|(l, f)| l * f)
            .collect();
        let fixed = estimator
            .mackay_prior(&problem, &normal, &start)
            .expect("the fixed point settles");
        let at_fixed = evidence(&estimator, &problem, &normal, &fixed);
        let at_search = evidence(&estimator, &problem, &normal, &searched.lambda);
        println!("log evidence: fixed point {at_fixed:.6}, search {at_search:.6}");
        assert!(at_fixed >= at_search - 1e-3, "{at_fixed} vs {at_search}");
        for (a, b) in fixed.iter().zip(&searched.lambda) {
            assert!(
                (a / b).log10().abs() < 0.02,
                "{fixed:?} vs {:?}",
                searched.lambda
            );
        }
        // A maximum: a step of 0.1 decade in either direction of either group loses evidence.
        for g in 0..fixed.len() {
            for factor in [10f64.powf(0.1), 10f64.powf(-0.1)] {
                let mut moved = fixed.clone();
                moved[g] *= factor;
                assert!(evidence(&estimator, &problem, &normal, &moved) < at_fixed);
            }
        }
    }
}
