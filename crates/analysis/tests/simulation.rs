//! The frequency-domain simulation against exact LTV data, and frozen poles of the
//! pendulum estimate against the true ones.

use std::f64::consts::PI;

use ltvid_analysis::{Boundary, Method, Simulator, fit_on_band, frozen_poles, simulate_output};
use ltvid_estimator::{Coefficient, LtvEstimator};
use ltvid_signals::{LineSelection, MultisineSpec, PhaseMethod};
use ltvid_sim::{LtvOde, simulate_ltv};

fn multisine(
    period: f64,
    band: [f64; 2],
    rms: f64,
    selection: LineSelection,
    lines: Option<usize>,
    seed: u64,
) -> ltvid_signals::Multisine {
    let mut spec = MultisineSpec::new(period, band, rms);
    spec.selection = selection;
    spec.lines = lines;
    spec.phases = PhaseMethod::Random;
    spec.seed = seed;
    spec.sample_rate_hz = 40.0;
    spec.design().unwrap()
}

/// The iterative simulation agrees with the dense LU oracle to 1e-8 relative.
fn assert_same_spectrum(
    iterative: &ltvid_analysis::Simulation,
    dense: &ltvid_analysis::Simulation,
) {
    let gap = iterative
        .spectrum
        .iter()
        .zip(&dense.spectrum)
        .map(|(a, b)| (a - b).norm_sqr())
        .sum::<f64>()
        .sqrt();
    let size = dense
        .spectrum
        .iter()
        .map(|a| a.norm_sqr())
        .sum::<f64>()
        .sqrt();
    assert!(gap <= 1e-8 * size, "iterative vs dense: {gap} of {size}");
}

/// The open-loop simulation of `u` by the matrix-free GMRES (the default), asserted equal
/// to the dense LU oracle's.
fn simulated_as_the_dense_oracle(
    estimate: &ltvid_estimator::LtvEstimate,
    u: &[f64],
) -> ltvid_analysis::Simulation {
    let sim = simulate_output(estimate, u, Boundary::FromEstimate).unwrap();
    let dense = Simulator::with_method(estimate, Method::Dense)
        .unwrap()
        .simulate(u, Boundary::FromEstimate)
        .unwrap();
    assert_same_spectrum(&sim, &dense);
    sim
}

#[allow(clippy::too_many_arguments)] // a test helper: one call per scenario, all visible
fn check_fit(
    ode: &LtvOde<'_>,
    band: [f64; 2],
    period: f64,
    lines: Option<usize>,
    rms: f64,
    n: usize,
    ts: f64,
    length: f64,
) -> (f64, f64) {
    let selection = if lines.is_some() {
        LineSelection::Random
    } else {
        LineSelection::All
    };
    let excited = [band[0].max(1.0 / period), band[1]];
    let (u, y) = simulate_ltv(
        ode,
        &multisine(period, excited, rms, selection, lines, 1),
        n,
        ts,
        4,
    )
    .unwrap();
    let (u_val, y_val) = simulate_ltv(
        ode,
        &multisine(period, excited, rms, selection, lines, 2),
        n,
        ts,
        4,
    )
    .unwrap();
    let estimate = LtvEstimator::builder()
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(band[0], band[1])
        .length_scale_s(length)
        .iwls(3)
        .build()
        .unwrap()
        .fit(&u, &y, ts)
        .unwrap();
    let sim = simulated_as_the_dense_oracle(&estimate, &u);
    let iterations = sim
        .iterations
        .expect("GMRES converged without the dense fallback");
    println!("GMRES: {iterations} operator applications");
    let fit = fit_on_band(&estimate, &y, &sim).unwrap();
    let sim_val = simulate_output(&estimate, &u_val, Boundary::FitOn(&y_val)).unwrap();
    let fit_val = fit_on_band(&estimate, &y_val, &sim_val).unwrap();
    (fit, fit_val)
}

#[test]
fn simulating_an_exact_ltv_model_fits_its_data() {
    // Well-damped open loop: y'' + 3 y' + (40 + 20 cos(2 pi t / 60)) y = u, 120 s at 20 Hz.
    let a1 = |_t: f64| 3.0;
    let a0 = |t: f64| 40.0 + 20.0 * (2.0 * PI * t / 60.0).cos();
    let ode = LtvOde {
        a2: 1.0,
        a1: &a1,
        a0: &a0,
        pid: None,
    };
    let (fit, fit_val) = check_fit(&ode, [0.05, 4.0], 40.0, None, 1.0, 2400, 0.05, 20.0);
    println!("open loop: fit {fit:.4} (estimation), {fit_val:.4} (validation)");
    assert!(
        fit >= 0.99 && fit_val >= 0.99,
        "fit {fit}, validation {fit_val}"
    );

    // Pendulum-like closed loop, lightly damped frozen modes, unstable when up: 200 s at
    // 100 Hz. The band starts below the lowest line (0.02 Hz) so that the energy the time
    // variation spreads next to it is simulated too: with the band from 0.02 Hz the fit is
    // 0.990 (measured), from 0.005 Hz 0.993.
    let a1 = |_t: f64| 1.0;
    let a0 = |t: f64| 98.1 * (2.0 * PI * t / 200.0 - 0.75 * PI).cos();
    let ode = LtvOde {
        a2: 10.0,
        a1: &a1,
        a0: &a0,
        pid: Some([300.0, 20.0, 10.0]),
    };
    let (fit, fit_val) = check_fit(
        &ode,
        [0.005, 4.0],
        50.0,
        Some(100),
        PI / 50.0,
        20_000,
        0.01,
        40.0,
    );
    println!("closed loop: fit {fit:.4} (estimation), {fit_val:.4} (validation)");
    assert!(
        fit >= 0.99 && fit_val >= 0.99,
        "fit {fit}, validation {fit_val}"
    );
}

#[test]
fn frozen_poles_of_the_pendulum_estimate_follow_the_truth() {
    let mut experiment = ltvid_sim::PendulumExperiment::default();
    experiment.multisine.phases = PhaseMethod::Schroeder;
    let rec = experiment.simulate().unwrap();
    let du = ltvid_signals::detrend(
        &rec.u,
        rec.ts,
        ltvid_signals::TrendTerms::Fixed(4),
        Some(0.01),
    )
    .unwrap();
    let dy = ltvid_signals::detrend(
        &rec.y,
        rec.ts,
        ltvid_signals::TrendTerms::Fixed(4),
        Some(0.01),
    )
    .unwrap();
    let estimate = LtvEstimator::builder()
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.01, 4.0)
        .length_scale_s(80.0)
        .iwls(3)
        .build()
        .unwrap()
        .fit(&du.detrended, &dy.detrended, rec.ts)
        .unwrap();
    let n = rec.y.len();
    let idx: Vec<usize> = (n / 10..n - n / 10).step_by(100).collect();
    let times: Vec<f64> = idx.iter().map(|i| rec.t[*i]).collect();
    let tracks = frozen_poles(&estimate, &times).unwrap();
    // Distance to the nearest true pole, on the absolute scale sqrt(g / l).
    let scale = (9.81f64).sqrt();
    let mut distances: Vec<f64> = Vec::new();
    for (i, k) in idx.iter().enumerate() {
        for branch in &tracks.branches {
            let p = branch[i];
            let d = rec.truth.poles[*k]
                .iter()
                .map(|q| (p - q).norm())
                .fold(f64::INFINITY, f64::min);
            distances.push(d / scale);
        }
    }
    distances.sort_by(f64::total_cmp);
    let median = distances[distances.len() / 2];
    println!(
        "pendulum frozen poles: median distance {:.4} % of sqrt(g/l)",
        100.0 * median
    );
    assert!(median <= 0.01, "median pole distance {median}");
    // The branches are continuous: no jump larger than the truth's own motion allows.
    for branch in &tracks.branches {
        for w in branch.windows(2) {
            assert!((w[1] - w[0]).norm() < 0.5, "jump {} -> {}", w[0], w[1]);
        }
    }
}

#[test]
fn a_band_system_above_the_dense_bound_is_refused_not_allocated() {
    // 1200 s at 20 Hz over [0.05, 4] Hz: 4741 bins, 2.7 GiB dense, above MAX_DENSE_BINS.
    let a1 = |_t: f64| 3.0;
    let a0 = |t: f64| 40.0 + 20.0 * (2.0 * PI * t / 600.0).cos();
    let ode = LtvOde {
        a2: 1.0,
        a1: &a1,
        a0: &a0,
        pid: None,
    };
    let (n, ts) = (24_000, 0.05);
    let signal = multisine(40.0, [0.05, 4.0], 1.0, LineSelection::All, None, 1);
    let (u, y) = simulate_ltv(&ode, &signal, n, ts, 4).unwrap();
    let estimate = LtvEstimator::builder()
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.05, 4.0)
        .length_scale_s(100.0)
        .iwls(1)
        .build()
        .unwrap()
        .fit(&u, &y, ts)
        .unwrap();
    let bins = estimate.diagnostics.bins.len();
    assert!(bins > ltvid_analysis::MAX_DENSE_BINS, "{bins}");
    let dense = Simulator::with_method(&estimate, Method::Dense)
        .err()
        .unwrap();
    assert!(
        matches!(dense, ltvid_analysis::AnalysisError::SimulationTooLarge { bins: b, .. } if b == bins),
        "{dense}"
    );
    // One operator product with a diagonal preconditioner (bandwidth 0) stops far from
    // converging; the retry with the wider preconditioner (WIDE_BANDWIDTH bins) gets within
    // the accepted residual, and no dense system is built.
    let one_product = Method::Iterative {
        bandwidth: 0,
        tolerance: 1e-15,
        max_iterations: 1,
    };
    let widened = Simulator::with_method(&estimate, one_product)
        .unwrap()
        .simulate(&u, Boundary::FromEstimate)
        .unwrap();
    assert!(
        widened.iterations.is_some(),
        "a GMRES solution, not a dense one"
    );
    // GMRES allowed no product at all, with either preconditioner: an error naming the
    // bound, not a dense fallback.
    let starved = Method::Iterative {
        bandwidth: 0,
        tolerance: 1e-15,
        max_iterations: 0,
    };
    let err = Simulator::with_method(&estimate, starved)
        .unwrap()
        .simulate(&u, Boundary::FromEstimate)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains(&format!(
            "dense fallback of {bins} bins is above the limit 2048 bins"
        )),
        "{err}"
    );
    // The default GMRES converges on this well-damped model and fits it.
    let sim = simulate_output(&estimate, &u, Boundary::FromEstimate).unwrap();
    assert!(sim.iterations.is_some());
    let fit = fit_on_band(&estimate, &y, &sim).unwrap();
    assert!(fit > 0.99);
    // A tolerance out of reach, but a residual below ACCEPTED_RESIDUAL: taken (no dense
    // fallback is allowed here), and the fit is the converged one's to 1e-6.
    let strict = Method::Iterative {
        bandwidth: 8,
        tolerance: 1e-30,
        max_iterations: 120,
    };
    let close = Simulator::with_method(&estimate, strict)
        .unwrap()
        .simulate(&u, Boundary::FromEstimate)
        .unwrap();
    let close_fit = fit_on_band(&estimate, &y, &close).unwrap();
    assert!((close_fit - fit).abs() < 1e-6, "{close_fit} vs {fit}");
}

#[test]
fn the_closed_loop_simulation_reproduces_exact_closed_loop_data() {
    // The pendulum-like closed loop of the test above (frozen plant unstable half the
    // time, a frozen integrator where a0 crosses zero), exact LTV data: the estimate
    // simulated through its PID reproduces the record, by GMRES as by the dense oracle.
    let a1 = |_t: f64| 1.0;
    let a0 = |t: f64| 98.1 * (2.0 * PI * t / 200.0 - 0.75 * PI).cos();
    let pid = [300.0, 20.0, 10.0];
    let ode = LtvOde {
        a2: 10.0,
        a1: &a1,
        a0: &a0,
        pid: Some(pid),
    };
    let (n, ts) = (20_000, 0.01);
    let signal = multisine(
        50.0,
        [0.02, 4.0],
        PI / 50.0,
        LineSelection::Random,
        Some(100),
        1,
    );
    let (u, y) = simulate_ltv(&ode, &signal, n, ts, 4).unwrap();
    let estimate = LtvEstimator::builder()
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.005, 4.0)
        .length_scale_s(40.0)
        .iwls(3)
        .build()
        .unwrap()
        .fit(&u, &y, ts)
        .unwrap();
    let controller = ltvid_estimator::Controller::ContinuousPid {
        p: pid[0],
        i: pid[1],
        d: pid[2],
        derivative_filter_hz: None,
    };
    let closed = Simulator::closed_loop(&estimate, &controller).unwrap();
    let sim = closed
        .simulate_loop(&u, &y, Boundary::FromEstimate)
        .unwrap();
    assert!(sim.iterations.is_some(), "GMRES converged");
    let fit = fit_on_band(&estimate, &y, &sim).unwrap();
    assert!(fit > 0.999, "closed-loop fit {fit}");
    // The dense LU of A + B C: the same spectrum.
    let dense = Simulator::closed_loop_with_method(&estimate, &controller, Method::Dense)
        .unwrap()
        .simulate_loop(&u, &y, Boundary::FromEstimate)
        .unwrap();
    assert_same_spectrum(&sim, &dense);
    let open = Simulator::new(&estimate)
        .unwrap()
        .simulate(&u, Boundary::FromEstimate)
        .unwrap();
    let open_fit = fit_on_band(&estimate, &y, &open).unwrap();
    println!("closed-loop fit {fit:.5}, open-loop fit {open_fit:.5}");
}

/// Least squares of `a2 y'' + a1 y' + a0(t) y = u` on [0.05, 4] Hz, length scale 20 s.
fn fit_a0_varying(u: &[f64], y: &[f64], ts: f64) -> ltvid_estimator::LtvEstimate {
    LtvEstimator::builder()
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.05, 4.0)
        .length_scale_s(20.0)
        .method(ltvid_estimator::Method::Ls)
        .build()
        .unwrap()
        .fit(u, y, ts)
        .unwrap()
}

#[test]
fn the_residual_tests_pass_a_model_that_holds_and_fail_a_skewed_record() {
    // Exact open-loop LTV data with white output noise, then the same output read two
    // samples late (a skewed logger).
    use rand::SeedableRng;
    use rand_distr::Distribution;
    let a1 = |_t: f64| 3.0;
    let a0 = |t: f64| 40.0 + 20.0 * (2.0 * PI * t / 60.0).cos();
    let ode = LtvOde {
        a2: 1.0,
        a1: &a1,
        a0: &a0,
        pid: None,
    };
    let (n, ts) = (2400, 0.05);
    let signal = multisine(40.0, [0.05, 4.0], 1.0, LineSelection::All, None, 1);
    let (u, y) = simulate_ltv(&ode, &signal, n, ts, 4).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let normal = rand_distr::Normal::new(0.0, 1e-4).unwrap();
    let noisy: Vec<f64> = y.iter().map(|v| v + normal.sample(&mut rng)).collect();
    let skewed: Vec<f64> = (0..n).map(|i| noisy[i.saturating_sub(2)]).collect();
    let fit = |y: &[f64]| fit_a0_varying(&u, y, ts);
    let holds = ltvid_analysis::residual_tests(&fit(&noisy), &u).unwrap();
    assert!(
        !holds.correlates_with_input() && !holds.has_outlier(),
        "{holds:?}"
    );
    // The false-alarm rate over 40 noise realisations: the bound is a 1 % test (a union
    // bound, so conservative); 3 or more alarms in 40 would have probability 0.8 % at 1 %.
    let alarms = (0..40u64)
        .filter(|seed| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(100 + seed);
            let y: Vec<f64> = y.iter().map(|v| v + normal.sample(&mut rng)).collect();
            let tests = ltvid_analysis::residual_tests(&fit(&y), &u).unwrap();
            tests.correlates_with_input() || tests.has_outlier()
        })
        .count();
    println!("false alarms: {alarms} of 40");
    assert!(alarms <= 2, "{alarms} false alarms in 40");
    let skew = ltvid_analysis::residual_tests(&fit(&skewed), &u).unwrap();
    assert!(skew.correlates_with_input(), "{skew:?}");
    println!("holds: {holds:?}\nskewed: {skew:?}");
}

#[test]
fn the_closed_loop_simulation_with_a_varying_input_gain_matches_the_dense_oracle() {
    // a1 y' + a0(t) y = b0(t) u + b1 u' (a1 = 1 fixed), open-loop exact data: simulated
    // through any controller with w = u + C y, the exact model gives y back, and the
    // varying b0 exercises the input side's mirrored (D) terms of the band system.
    let a0 = |t: f64| 2.0 + 0.5 * (2.0 * PI * t / 400.0).cos();
    let b0 = |t: f64| 1.5 + 0.4 * (2.0 * PI * t / 400.0).sin();
    let ode = ltvid_sim::GeneralLtv {
        a: vec![Box::new(a0), Box::new(|_| 1.0)],
        b: vec![Box::new(b0), Box::new(|_| 0.5)],
    };
    let (n, ts) = (8000, 0.05);
    let mut spec = MultisineSpec::new(100.0, [0.02, 4.0], 1.0);
    spec.sample_rate_hz = 20.0;
    let (u, y) = ltvid_sim::simulate_general_ltv(&ode, &spec.design().unwrap(), n, ts, 4).unwrap();
    let estimate = LtvEstimator::builder()
        .orders(1, 1)
        .fixed(Coefficient::a(1))
        .varying([Coefficient::a(0), Coefficient::b(0)])
        .band_hz(0.005, 4.0)
        .length_scale_s(100.0)
        .method(ltvid_estimator::Method::Ls)
        .build()
        .unwrap()
        .fit(&u, &y, ts)
        .unwrap();
    let controller = ltvid_estimator::Controller::ContinuousPid {
        p: 2.0,
        i: 0.5,
        d: 0.1,
        derivative_filter_hz: Some(5.0),
    };
    let sim = Simulator::closed_loop(&estimate, &controller)
        .unwrap()
        .simulate_loop(&u, &y, Boundary::FromEstimate)
        .unwrap();
    let dense = Simulator::closed_loop_with_method(&estimate, &controller, Method::Dense)
        .unwrap()
        .simulate_loop(&u, &y, Boundary::FromEstimate)
        .unwrap();
    assert_same_spectrum(&sim, &dense);
    let fit = fit_on_band(&estimate, &y, &sim).unwrap();
    assert!(fit > 0.999, "closed-loop fit {fit}");
}

#[test]
fn the_residual_tests_on_a_validation_record_pass_the_same_system_and_fail_another() {
    // Estimated on one multisine realisation; tested on another of the same LTV system
    // (passes), of a system with twice the damping (fails), and of the same system read two
    // samples late (fails).
    use rand::SeedableRng;
    use rand_distr::Distribution;
    let a0 = |t: f64| 40.0 + 20.0 * (2.0 * PI * t / 60.0).cos();
    let record = |damping: f64, seed: u64| {
        let a1 = move |_t: f64| damping;
        let ode = LtvOde {
            a2: 1.0,
            a1: &a1,
            a0: &a0,
            pid: None,
        };
        let signal = multisine(40.0, [0.05, 4.0], 1.0, LineSelection::All, None, seed);
        let (u, y) = simulate_ltv(&ode, &signal, 2400, 0.05, 4).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed + 50);
        let normal = rand_distr::Normal::new(0.0, 1e-4).unwrap();
        let y: Vec<f64> = y.iter().map(|v| v + normal.sample(&mut rng)).collect();
        (u, y)
    };
    let (u, y) = record(3.0, 1);
    let estimate = fit_a0_varying(&u, &y, 0.05);
    let (uv, yv) = record(3.0, 2);
    let same = ltvid_analysis::residual_tests_on(&estimate, &uv, &yv).unwrap();
    assert!(
        !same.correlates_with_input() && !same.has_outlier(),
        "{same:?}"
    );
    let (uo, yo) = record(6.0, 2);
    let other = ltvid_analysis::residual_tests_on(&estimate, &uo, &yo).unwrap();
    assert!(other.correlates_with_input(), "{other:?}");
    let skewed: Vec<f64> = (0..yv.len()).map(|i| yv[i.saturating_sub(2)]).collect();
    let skew = ltvid_analysis::residual_tests_on(&estimate, &uv, &skewed).unwrap();
    assert!(skew.correlates_with_input(), "{skew:?}");
    // On its own record it reads as the estimation residual does, up to the smooth term
    // fitted without its prior.
    let own = ltvid_analysis::residual_tests_on(&estimate, &u, &y).unwrap();
    let reference = ltvid_analysis::residual_tests(&estimate, &u).unwrap();
    println!(
        "same {:.2}, other {:.2}, skewed {:.2}, own {:.2} vs {:.2}",
        same.input_correlation,
        other.input_correlation,
        skew.input_correlation,
        own.input_correlation,
        reference.input_correlation
    );
    assert!((own.input_correlation - reference.input_correlation).abs() < 0.5);
}

#[test]
fn simulating_a_model_with_varying_derivative_coefficients_fits_its_exact_data() {
    // a2(t) y'' + a1(t) y' + a0(t) y = u with every coefficient varying fast enough that
    // the adjoint-Leibniz terms of a1' and of a2', a2'' matter: the operator's terms of one
    // power of j w carry them with their signs (measured: 0.997; with the odd derivatives'
    // sign dropped, 0.824).
    let a2 = |t: f64| 1.0 + 0.5 * (2.0 * PI * t / 40.0).sin();
    let a1 = |t: f64| 2.0 + 1.5 * (2.0 * PI * t / 30.0).cos();
    let a0 = |t: f64| 40.0 + 15.0 * (2.0 * PI * t / 50.0).sin();
    let ode = ltvid_sim::GeneralLtv {
        a: vec![Box::new(a0), Box::new(a1), Box::new(a2)],
        b: vec![Box::new(|_| 1.0)],
    };
    let (n, ts) = (4000, 0.05);
    let mut spec = MultisineSpec::new(50.0, [0.02, 4.0], 1.0);
    spec.sample_rate_hz = 20.0;
    let (u, y) = ltvid_sim::simulate_general_ltv(&ode, &spec.design().unwrap(), n, ts, 4).unwrap();
    let estimate = LtvEstimator::builder()
        .orders(2, 0)
        .fixed(Coefficient::b(0))
        .varying([Coefficient::a(0), Coefficient::a(1), Coefficient::a(2)])
        .band_hz(0.02, 4.0)
        .length_scale_s(10.0)
        .method(ltvid_estimator::Method::Ls)
        .build()
        .unwrap()
        .fit(&u, &y, ts)
        .unwrap();
    let sim = simulated_as_the_dense_oracle(&estimate, &u);
    let fit = fit_on_band(&estimate, &y, &sim).unwrap();
    println!("varying a2, a1, a0: fit {fit:.5}");
    assert!(fit > 0.99, "fit {fit}");
}
