//! The length-scale search built side by side against one candidate after another (a
//! child of `estimator`, tests only).

use num_complex::Complex64;

use super::*;
use crate::settings::Intersample;

/// The five length scales of `Hyper::Auto` on a record with a varying `a0`: built in
/// parallel and one after another, the chosen basis, its evidence and its problem's
/// columns are the same to the bit; and the choice is the first largest of the
/// evidences each basis gets alone.
#[test]
fn the_length_scales_side_by_side_equal_one_after_another() {
    let (n, ts) = (4000, 0.05);
    let t = |i: usize| i as f64 * ts;
    let u: Vec<f64> = (0..n)
        .map(|i| (0.7 * t(i)).sin() + 0.3 * (2.9 * t(i)).cos() + 0.2 * (1.3 * t(i)).sin())
        .collect();
    let y: Vec<f64> = (0..n)
        .map(|i| {
            let gain = 1.0 + 0.3 * (0.02 * t(i)).sin();
            gain * (0.5 * (0.7 * t(i) - 0.4).sin() + 0.1 * (2.9 * t(i)).sin())
        })
        .collect();
    let settings = crate::LtvEstimator::builder()
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.02, 3.0)
        .build()
        .expect("valid settings")
        .settings()
        .clone();
    let spectra = Spectra::new(n, ts, [0.02, 3.0], Intersample::BandLimited).expect("band");
    let record_s = n as f64 * ts;
    let bases: Vec<HilbertSe> = settings
        .length_scale_candidates(record_s)
        .into_iter()
        .map(|l| settings.basis_for(record_s, l))
        .collect();
    assert_eq!(bases.len(), 5);
    let signals = (&spectra, u.as_slice(), y.as_slice());
    let best = |bases: Vec<HilbertSe>, side_by_side: bool| {
        settings
            .best_length_scale(signals, bases, true, side_by_side)
            .expect("solvable")
            .expect("a candidate")
    };
    let parallel = best(bases.clone(), true);
    let sequential = best(bases.clone(), false);
    assert_eq!(parallel.0.to_bits(), sequential.0.to_bits());
    assert_eq!(parallel.1, sequential.1);
    let same_columns = |a: &[Vec<Complex64>], b: &[Vec<Complex64>]| {
        a.len() == b.len()
            && a.iter().zip(b).all(|(x, y)| {
                x.len() == y.len()
                    && x.iter().zip(y).all(|(p, q)| {
                        p.re.to_bits() == q.re.to_bits() && p.im.to_bits() == q.im.to_bits()
                    })
            })
    };
    assert!(same_columns(&parallel.2.columns, &sequential.2.columns));
    let alone: Vec<f64> = bases
        .iter()
        .map(|b| best(vec![b.clone()], false).0)
        .collect();
    let first_largest = (0..alone.len()).fold(0, |m, i| if alone[i] > alone[m] { i } else { m });
    assert_eq!(parallel.1, bases[first_largest], "evidences {alone:?}");
    assert_eq!(parallel.0.to_bits(), alone[first_largest].to_bits());
}
