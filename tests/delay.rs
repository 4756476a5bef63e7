//! A delay between the logged input and output (`[data] delay_s`): a skew of a fraction of
//! a sample in a noisy open-loop record is estimated as a parameter within its std, and the
//! coefficients come back within 3 posterior std of the truth.

use ltvid::estimator::{Coefficient, Method};
use ltvid::pipeline::config::AutoOr;
use ltvid::pipeline::model::delay::delayed;
use ltvid::pipeline::run::memory::{MemoryRecord, run_record};
use ltvid::signals::MultisineSpec;
use ltvid::sim::{GeneralLtv, simulate_general_ltv};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// `10 y'' + y' + 50 y = u` (constant), 400 s at 20 Hz, the input logged `skew_s` early
/// (the output lags the logged input by `skew_s`), 40 dB white noise on the output.
fn skewed_record(skew_s: f64, seed: u64) -> MemoryRecord {
    let (n, ts) = (8000, 0.05);
    let mut spec = MultisineSpec::new(100.0, [0.02, 4.0], 1.0);
    spec.lines = Some(150);
    spec.sample_rate_hz = 40.0;
    let ode = GeneralLtv {
        a: vec![Box::new(|_| 50.0), Box::new(|_| 1.0), Box::new(|_| 10.0)],
        b: vec![Box::new(|_| 1.0)],
    };
    let (u, mut y) = simulate_general_ltv(&ode, &spec.design().unwrap(), n, ts, 4).unwrap();
    let rms = (y.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    let noise = Normal::new(0.0, 0.01 * rms).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    for v in &mut y {
        *v += noise.sample(&mut rng);
    }
    MemoryRecord {
        ts,
        u: delayed(&u, ts, -skew_s),
        y,
        reference: None,
        scheduling: None,
        scheduling_second: None,
    }
}

fn config(delay: &str) -> ltvid::pipeline::ExperimentConfig {
    let text = format!(
        r#"name = "skew"
[data]
csv = "unused.csv"
delay_s = {delay}
[detrend]
mode = "small_signal"
terms = 0
[model]
na = 2
nb = 0
varying = []
fixed = "b0"
[estimator]
band_hz = [0.02, 4.0]
input_intersample = "band_limited"
"#
    );
    ltvid::pipeline::ExperimentConfig::from_toml(&text, "skew.toml", std::path::Path::new("."))
        .unwrap()
}

/// `(a_n - truth) / std` of a run for `a0, a1, a2` (truth 50, 1, 10).
fn z_scores(run: &ltvid::pipeline::RunOutput) -> [f64; 3] {
    let e = &run.estimate;
    let z = |n: usize, truth: f64| {
        (e.coefficient(Coefficient::a(n), 0.0).unwrap() - truth)
            / e.coefficient_std(Coefficient::a(n), 0.0).unwrap()
    };
    [z(0, 50.0), z(1, 1.0), z(2, 10.0)]
}

fn largest(z: [f64; 3]) -> f64 {
    z.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

#[test]
fn a_skew_of_a_fraction_of_a_sample_is_estimated_and_the_coefficients_come_back() {
    let ts = 0.05;
    for (samples, seed) in [(0.5, 3), (1.0, 4), (-0.3, 5)] {
        let skew = samples * ts;
        let record = skewed_record(skew, seed);
        let ignored = run_record(&config("0.0"), record.clone(), &mut |_| {}).unwrap();
        assert_eq!(ignored.estimate.diagnostics.method, Method::Gtls);
        let before = z_scores(&ignored);
        let estimated = run_record(&config("\"auto\""), record.clone(), &mut |_| {}).unwrap();
        let delay = estimated.delay;
        let std = delay.std_s.unwrap();
        let after = z_scores(&estimated);
        println!(
            "skew {samples} samples: estimated {:.4} samples ± {:.4}; a0, a1, a2 off by {before:.1?} std ignored, {after:.1?} estimated",
            delay.delay_s / ts,
            std / ts
        );
        assert!((delay.delay_s - skew).abs() < 3.0 * std, "{delay:?}");
        assert!(std < 0.02 * ts, "{std}");
        assert!(largest(after) < 3.0, "{after:?}");
        if samples == 1.0 {
            // The errors-in-variables passes take up much of a skew, not all: a whole
            // sample leaves a2 off by 4.6 std (measured).
            assert!(largest(before) > 3.5, "{before:?}");
        }
        // Given, the same delay gives the same coefficients.
        let given =
            run_record(&config(&format!("{}", delay.delay_s)), record, &mut |_| {}).unwrap();
        assert_eq!(given.delay.std_s, None);
        assert_eq!(z_scores(&given), after);
    }
}

#[test]
fn a_delay_that_is_not_a_number_is_refused_by_name() {
    let text = "name = \"d\"\n[data]\ncsv = \"x.csv\"\ndelay_s = \"soon\"\n[model]\nna = 1\n[estimator]\nband_hz = [0.1, 1.0]\n";
    let err =
        ltvid::pipeline::ExperimentConfig::from_toml(text, "d.toml", std::path::Path::new("."))
            .err()
            .unwrap()
            .to_string();
    assert!(err.contains("line 4") && err.contains("\"auto\""), "{err}");
    assert_eq!(config("0.0").data.unwrap().delay_s, AutoOr::Value(0.0));
}
