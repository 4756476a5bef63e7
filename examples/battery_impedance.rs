//! The battery stand-in through the estimator: frozen impedance `-B/A` against the truth
//! at 7 states of charge. Run: `cargo run --release --example battery_impedance`.

use ltvid::estimator::{BinWeighting, Coefficient, LtvEstimate, LtvEstimator, Method};
use ltvid::signals::MultisineSpec;
use ltvid::sim::{BatteryExperiment, BatteryRecord};

/// The stand-in's experiment: 1C from 90 % over 2600 s at 20 Hz, a 0.15-A multisine on all
/// lines of [0.005, 2] Hz (period 200 s).
fn experiment() -> BatteryExperiment {
    let mut spec = MultisineSpec::new(200.0, [0.005, 2.0], 0.15);
    spec.sample_rate_hz = 20.0;
    BatteryExperiment::new(spec)
}

/// Orders `(na, na)` with `fixed` = 1 and every other coefficient varying, on the band,
/// length scale 260 s (a tenth of the record).
fn fit(
    record: &BatteryRecord,
    na: usize,
    fixed: Coefficient,
    weighting: BinWeighting,
    method: Method,
) -> Result<LtvEstimate, Box<dyn std::error::Error>> {
    let varying: Vec<Coefficient> = Coefficient::all(na, na).filter(|c| *c != fixed).collect();
    Ok(LtvEstimator::builder()
        .orders(na, na)
        .fixed(fixed)
        .varying(varying)
        .band_hz(0.005, 2.0)
        .length_scale_s(260.0)
        .weighting(weighting)
        .method(method)
        .build()?
        .fit(&record.current, &record.voltage, record.ts)?)
}

/// 40 log-spaced frequencies over [0.005, 2] Hz.
fn frequencies() -> Vec<f64> {
    (0..40)
        .map(|k| 0.005 * 400f64.powf(k as f64 / 39.0))
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("mc") {
        let runs = args.get(2).map_or(10, |a| a.parse().unwrap());
        let method = match args.get(3).map(String::as_str) {
            Some("ls") => Method::Ls,
            _ => Method::Gtls,
        };
        let noise_std = args.get(4).map_or(3.0e-5, |a| a.parse().unwrap());
        let na = args.get(5).map_or(3, |a| a.parse().unwrap());
        return monte_carlo(runs, method, noise_std, na);
    }
    let na: usize = args.get(1).map_or(2, |a| a.parse().unwrap());
    let fixed = Coefficient::try_from(args.get(2).map_or("a2", String::as_str))?;
    let weighting = match args.get(3).map(String::as_str) {
        Some("residual") => BinWeighting::Residual,
        _ => BinWeighting::OutputError,
    };
    let method = match args.get(4).map(String::as_str) {
        Some("ls") => Method::Ls,
        _ => Method::Gtls,
    };
    let start = std::time::Instant::now();
    let record = experiment().simulate()?;
    println!(
        "simulated {} samples in {:.2} s",
        record.t.len(),
        start.elapsed().as_secs_f64()
    );
    let start = std::time::Instant::now();
    let estimate = fit(&record, na, fixed, weighting, method)?;
    println!("estimated in {:.2} s", start.elapsed().as_secs_f64());
    let freqs = frequencies();
    for soc in [0.85, 0.75, 0.65, 0.55, 0.45, 0.35, 0.25] {
        let index = record.soc_slow.iter().position(|z| *z <= soc).unwrap();
        let t = record.t[index];
        let truth = record.frozen_impedance(index, &freqs)?;
        let estimated = ltvid::analysis::frozen_response(&estimate, &[t], &freqs, -1.0)?;
        let mut errors: Vec<f64> = estimated
            .iter()
            .zip(&truth)
            .map(|(v, z)| (v.value - z).norm() / z.norm())
            .collect();
        let worst_at = freqs[errors
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap()
            .0];
        errors.sort_by(f64::total_cmp);
        println!(
            "SOC {soc:.2} (t = {t:.0} s): median {:.2} %, max {:.2} % (at {worst_at:.3} Hz)",
            100.0 * errors[errors.len() / 2],
            100.0 * errors[errors.len() - 1]
        );
    }
    Ok(())
}

/// `cargo run --release --example battery_impedance -- mc RUNS METHOD [NOISE_STD [NA]]`: coverage
/// of the frozen impedance's +-2 sigma bands with voltage noise (default 3e-5 V: 40 dB below
/// the small-signal voltage of about 3 mV RMS), over 7 times x 40 frequencies, Re and Im.
/// Each run is also fitted on its noiseless twin (same multisine), which splits the error
/// into the part the noise adds (what the posterior bands are for) and the model's own
/// misfit; the bands of noise and misfit add `ltvid::analysis::misfit_map`'s estimate.
fn monte_carlo(
    runs: u64,
    method: Method,
    noise_std: f64,
    na: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    let fixed = Coefficient::a(na);
    let freqs = frequencies();
    let times: Vec<f64> = (0..7)
        .map(|k| 2600.0 * (0.1 + 0.8 * k as f64 / 6.0))
        .collect();
    // Per frequency range [0.005, 0.05), [0.05, 0.5), [0.5, 2] Hz and in total.
    let mut tallies = [Tally::default(); 4];
    for seed in 0..runs {
        let mut experiment = experiment();
        experiment.seed = 100 + seed;
        experiment.voltage_noise_std = noise_std;
        let record = experiment.simulate()?;
        let estimate = fit(&record, na, fixed, BinWeighting::OutputError, method)?;
        experiment.voltage_noise_std = 0.0;
        let twin = fit(
            &experiment.simulate()?,
            na,
            fixed,
            BinWeighting::OutputError,
            method,
        )?;
        // The model's own misfit on windows of the length scale, beyond GTLS's noise.
        let noise = estimate.diagnostics.sensor_noise_variance.unwrap_or(0.0);
        let window = estimate.diagnostics.length_scale_s;
        let misfit =
            ltvid::analysis::misfit_map(&estimate, &record.voltage, noise, window, &freqs)?;
        let values = ltvid::analysis::frozen_response(&estimate, &times, &freqs, -1.0)?;
        let twin_values = ltvid::analysis::frozen_response(&twin, &times, &freqs, -1.0)?;
        for (v, w) in values.iter().zip(&twin_values) {
            let index = (v.t_s / record.ts).round() as usize;
            let truth = record.frozen_impedance(index, &[v.f_hz])?[0];
            let range = if v.f_hz < 0.05 {
                0
            } else if v.f_hz < 0.5 {
                1
            } else {
                2
            };
            let fi = freqs.iter().position(|f| *f == v.f_hz).unwrap_or(0);
            // Per component: the misfit's RMS |Z| delta over sqrt(2).
            let misfit_var = (misfit.relative_at(v.t_s, fi) * v.value.norm()).powi(2) / 2.0;
            for (error, added, std) in [
                (v.value.re - truth.re, v.value.re - w.value.re, v.std_re),
                (v.value.im - truth.im, v.value.im - w.value.im, v.std_im),
            ] {
                let total = (std * std + misfit_var).sqrt();
                for t in [range, 3] {
                    tallies[t].add(error / std, added / std, error / total);
                }
            }
        }
        let sensor = estimate.diagnostics.sensor_noise_variance.map(f64::sqrt);
        println!("run {seed}: sensor noise std estimated {sensor:?} for {noise_std:e} V");
    }
    println!(
        "+-2 sigma coverage of the truth by the noise bands / of the noise-added part / of the truth by the bands of noise and misfit; RMS z of the error, the noise-added part, the twin's misfit (noise bands), the error (bands of noise and misfit):"
    );
    for (name, t) in ["0.005-0.05 Hz", "0.05-0.5 Hz", "0.5-2 Hz", "all"]
        .iter()
        .zip(&tallies)
    {
        println!("{name}: {}", t.summary());
    }
    Ok(())
}

/// Sums over points of the z-scores of the error against the truth and of the part the
/// noise adds (noisy minus noiseless twin) in noise std, and of the error in the std of
/// noise and misfit.
#[derive(Clone, Copy, Debug, Default)]
struct Tally {
    points: usize,
    covered: usize,
    added_covered: usize,
    total_covered: usize,
    z_sq: f64,
    added_sq: f64,
    misfit_sq: f64,
    total_sq: f64,
}

impl Tally {
    fn add(&mut self, z: f64, z_added: f64, z_total: f64) {
        self.points += 1;
        self.covered += usize::from(z.abs() <= 2.0);
        self.added_covered += usize::from(z_added.abs() <= 2.0);
        self.total_covered += usize::from(z_total.abs() <= 2.0);
        self.z_sq += z * z;
        self.added_sq += z_added * z_added;
        self.misfit_sq += (z - z_added).powi(2);
        self.total_sq += z_total * z_total;
    }

    fn summary(&self) -> String {
        let n = self.points as f64;
        let rms = |s: f64| (s / n).sqrt();
        format!(
            "coverage {:.3} / {:.3} / {:.3} of {}; RMS z {:.2}, {:.2}, {:.2}, {:.2}",
            self.covered as f64 / n,
            self.added_covered as f64 / n,
            self.total_covered as f64 / n,
            self.points,
            rms(self.z_sq),
            rms(self.added_sq),
            rms(self.misfit_sq),
            rms(self.total_sq)
        )
    }
}
