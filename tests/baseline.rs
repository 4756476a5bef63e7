//! The frozen-LTI-on-windows baseline (`[baseline] windows`; `docs/method.md`,
//! "Baselines"): exact where its assumption holds (an LTI record), and what the LTV
//! estimate gains over it on the pendulum.

use crate::common;

use ltvid_signals::{LineSelection, MultisineSpec, PhaseMethod};
use ltvid_sim::{CoefficientFn, GeneralLtv, simulate_general_ltv};
use rand::SeedableRng;
use rand_distr::Distribution;

#[test]
fn on_an_lti_record_every_window_holds_the_truth_within_its_band() {
    // y'' + 0.8 y' + 4 y = u, 400 s at 20 Hz, output noise at about 40 dB.
    let (n, ts) = (8000, 0.05);
    let mut spec = MultisineSpec::new(100.0, [0.02, 4.0], 1.0);
    spec.selection = LineSelection::Random;
    spec.lines = Some(150);
    spec.phases = PhaseMethod::Random;
    spec.seed = 11;
    spec.sample_rate_hz = 20.0;
    let ms = spec.design().unwrap();
    let constant = |v: f64| -> CoefficientFn<'static> { Box::new(move |_| v) };
    let ode = GeneralLtv {
        a: vec![constant(4.0), constant(0.8), constant(1.0)],
        b: vec![constant(1.0)],
    };
    let (u, y) = simulate_general_ltv(&ode, &ms, n, ts, 4).unwrap();
    let rms = (y.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    let noise = rand_distr::Normal::new(0.0, 0.01 * rms).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let dir = common::temp_dir("baseline-lti");
    let csv = dir.join("lti.csv");
    let mut text = String::from("t,u,y\n");
    for i in 0..n {
        let noisy = y[i] + noise.sample(&mut rng);
        text.push_str(&format!("{:?},{:?},{noisy:?}\n", i as f64 * ts, u[i]));
    }
    std::fs::write(&csv, text).unwrap();
    let experiment = common::csv_experiment(&csv, &dir.join("out"), |t| {
        t.replace("varying = [\"a0\"]", "varying = []")
            .replace("[analysis]", "[baseline]\nwindows = true\n\n[analysis]")
    });
    let run = common::run_text(&experiment).unwrap();
    let baseline = run.baseline.as_ref().unwrap();
    let truth = [("a0", 4.0), ("a1", 0.8), ("a2", 1.0)];
    let (mut held, mut total) = (0usize, 0usize);
    for length in &baseline.lengths {
        assert!(
            length.failed.is_empty(),
            "T/{}: {:?}",
            length.divisor,
            length.failed
        );
        assert_eq!(length.fits.len(), 2 * length.divisor - 1);
        for fit in &length.fits {
            for (name, value) in truth {
                let (_, estimate, std) = fit.coefficients.iter().find(|c| c.0 == name).unwrap();
                total += 1;
                if (estimate - value).abs() <= 2.0 * std {
                    held += 1;
                }
                // No window is far off either.
                assert!(
                    (estimate - value).abs() <= 5.0 * std,
                    "T/{} at {:.1} s: {name} {estimate} +- {std}",
                    length.divisor,
                    fit.t_center_s
                );
            }
        }
    }
    let share = held as f64 / total as f64;
    println!(
        "LTI record: ±2σ of the windows hold the truth at {:.1} % of {total}",
        100.0 * share
    );
    assert!(share >= 0.9, "{share}");
    // The two methods agree where the system is LTI (the agreement that measured data get).
    for length in &baseline.lengths {
        println!("T/{}: agreement {:?}", length.divisor, length.agreement);
        assert_eq!(length.agreement.len(), 3);
        let bound = if length.divisor == 4 { 0.002 } else { 0.01 };
        for (name, d) in &length.agreement {
            assert!(*d < bound, "T/{} {name}: {d}", length.divisor);
        }
    }
}

#[test]
fn on_the_pendulum_the_ltv_estimate_beats_every_window_length() {
    let (config, _) = common::shipped("pendulum.toml");
    assert!(
        config.baseline.windows,
        "the shipped pendulum runs the baseline"
    );
    let run = ltvid::pipeline::run_experiment(&config, &mut |_| {}).unwrap();
    let baseline = run.baseline.as_ref().unwrap();
    let ltv = &run.errors.as_ref().unwrap().coefficients;
    let ltv_error = |name: &str| ltv.iter().find(|c| c.0 == name).unwrap().1.abs();
    for (name, gain) in [("a0", 3.0), ("a1", 10.0), ("a2", 10.0)] {
        let (divisor, best) = baseline.best(name).unwrap();
        println!(
            "{name}: LTV {:.3e}, best window T/{divisor} {best:.3e} ({:.1} x)",
            ltv_error(name),
            best / ltv_error(name)
        );
        assert!(
            best >= gain * ltv_error(name),
            "{name}: {best} against {}",
            ltv_error(name)
        );
    }
    // Frozen poles: the best window length is 2.4 times farther from the truth (0.41 %
    // against 0.17 % of sqrt(g/l)).
    let ltv_poles = run.errors.as_ref().unwrap().poles_median;
    let best_poles = baseline
        .lengths
        .iter()
        .filter_map(|l| l.poles_median)
        .fold(f64::INFINITY, f64::min);
    println!("frozen poles: LTV {ltv_poles:.2e}, best window {best_poles:.2e}");
    assert!(
        best_poles >= 2.0 * ltv_poles,
        "{best_poles} against {ltv_poles}"
    );
}

#[test]
fn on_the_battery_the_ltv_response_has_a_smaller_worst_error_than_the_nonparametric_one() {
    let config =
        ltvid::pipeline::ExperimentConfig::read(&common::root().join("configs/battery.toml"))
            .unwrap();
    assert!(config.baseline.nonparametric, "the shipped battery runs it");
    let run = ltvid::pipeline::run_experiment(&config, &mut |_| {}).unwrap();
    let np = run.nonparametric.as_ref().unwrap();
    assert_eq!(np.periods, 12); // 13 periods of 200 s, the first dropped
    assert_eq!(np.points.len(), 7 * 400); // every line of [0.005, 2] Hz is excited
    assert_eq!(np.errors.len(), 7);
    for e in &np.errors {
        println!(
            "t {:.0} s: nonparametric {:.3} % / {:.2} %, LTV {:.3} % / {:.2} %",
            e.t_s,
            100.0 * e.nonparametric[0],
            100.0 * e.nonparametric[1],
            100.0 * e.ltv[0],
            100.0 * e.ltv[1]
        );
        // The per-period ratio leaks the drift at the lowest lines; the LTV model does not.
        assert!(e.ltv[1] < e.nonparametric[1], "{e:?}");
    }
    let mean =
        |f: &dyn Fn(&ltvid::pipeline::baselines::nonparametric::NonparametricErrors) -> f64| {
            np.errors.iter().map(f).sum::<f64>() / np.errors.len() as f64
        };
    assert!(mean(&|e| e.ltv[0]) < mean(&|e| e.nonparametric[0]));
    // The windows' frozen response at the points of impedance.csv: the LTV median is
    // smaller than every window length's (0.10 % against 0.22-0.58 %).
    let ltv = run.impedance_errors.as_ref().unwrap();
    let windows = run.baseline.as_ref().unwrap();
    for length in &windows.lengths {
        let [median, max] = length.impedance_errors.unwrap();
        println!(
            "T/{}: windows {:.3} % / {:.2} %, LTV {:.3} % / {:.2} %",
            length.divisor,
            100.0 * median,
            100.0 * max,
            100.0 * ltv.median,
            100.0 * ltv.max
        );
        assert!(ltv.median < median, "T/{}", length.divisor);
    }
    // baseline.csv has both baselines' rows.
    let dir = common::temp_dir("baseline-battery");
    ltvid::pipeline::outputs::write_outputs(&run, &dir, false).unwrap();
    let csv = std::fs::read_to_string(dir.join("baseline.csv")).unwrap();
    assert!(csv.starts_with("method,window,t,quantity,f_hz,value,std\n"));
    assert!(csv.contains("\nnonparametric,degree 3,"));
    assert!(csv.contains("\nwindows,T/32,"));
}
