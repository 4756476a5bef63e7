use ltvid_estimator::{Hyper, LtvEstimator};
use ltvid_signals::{TrendTerms, detrend};
use ltvid_sim::PendulumExperiment;

#[test]
fn explore_pendulum() {
    let rec = PendulumExperiment::default().simulate().unwrap();
    let du = detrend(&rec.u, rec.ts, TrendTerms::Fixed(4), Some(0.01)).unwrap();
    let dy = detrend(&rec.y, rec.ts, TrendTerms::Fixed(4), Some(0.01)).unwrap();
    for (iwls, prior) in [(0, Hyper::Auto), (3, Hyper::Auto), (3, Hyper::Fixed(100.0))] {
        let t0 = std::time::Instant::now();
        let est = LtvEstimator::builder()
            .orders(2, 0)
            .varying(["a0"])
            .band_hz(0.01, 4.0)
            .length_scale_s(80.0)
            .prior(prior)
            .iwls(iwls)
            .build()
            .unwrap()
            .fit(&du.detrended, &dy.detrended, rec.ts)
            .unwrap();
        let el = t0.elapsed();
        let a2 = est.coefficient("a2", 0.0).unwrap();
        let a1 = est.coefficient("a1", 0.0).unwrap();
        let n = rec.y.len();
        let (lo, hi) = (n / 10, n - n / 10);
        let mut se = 0.0;
        for i in lo..hi {
            let e = est.coefficient("a0", rec.t[i]).unwrap() - rec.truth.coefficients[0][i];
            se += e * e;
        }
        let rms = (se / (hi - lo) as f64).sqrt() / 98.1;
        println!(
            "iwls {iwls} prior {prior:?}: a2 {:.3e} a1 {:.3e} a0 rms {:.3}% std a2 {:.2e} | {:?} ms {:.1}",
            (a2 - 10.0) / 10.0,
            a1 - 1.0,
            100.0 * rms,
            est.coefficient_std("a2", 0.0).unwrap(),
            (
                est.diagnostics.prior_std.clone(),
                est.diagnostics.iwls_iterations,
                est.diagnostics.condition_number,
                est.diagnostics.log_evidence
            ),
            el.as_secs_f64() * 1e3
        );
    }
}
