use super::*;

/// The naive DFT at bin `k` (any integer), each phase reduced exactly (`n k mod N`), in
/// compensated sums: the oracle.
fn naive(x: &[f64], k: isize) -> Complex64 {
    let n = x.len() as i128;
    let (mut sum, mut carry) = (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
    for (i, v) in x.iter().enumerate() {
        let e = (i as i128 * k as i128).rem_euclid(n);
        let term = Complex64::from_polar(*v, -2.0 * PI * e as f64 / n as f64) - carry;
        let next = sum + term;
        carry = (next - sum) - term;
        sum = next;
    }
    sum
}

fn signal(n: usize, seed: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let t = i as f64;
            (0.013 * t + seed as f64).sin()
                + 0.3 * (1.7 * t).cos()
                + ((i * 7919 + seed) % 13) as f64 * 0.01
        })
        .collect()
}

/// Both routes, one signal (`forward`, `forward_with`) and two at once, against the naive
/// DFT: prime, odd and even lengths, ranges through bin 0, negative bins and bins beyond
/// Nyquist and `N`.
#[test]
fn the_range_dft_is_the_naive_dft() {
    let cases: [(usize, RangeInclusive<isize>, bool); 6] = [
        (4099, 3..=400, true),
        (4099, -30..=250, true),
        (2 * 2053, 10..=700, true),
        (4096, 3..=400, false),
        (4099, 1000..=2100, false),
        (1009, 1000..=1030, false),
    ];
    for (n, bins, chirp) in cases {
        let plan = BandDft::new(n, bins.clone());
        assert_eq!(plan.is_chirp(), chirp, "n {n}, bins {bins:?}");
        let (a, b) = (signal(n, 1), signal(n, 2));
        let size: f64 = a.iter().chain(&b).map(|v| v.abs()).sum();
        let single = plan.forward(&a);
        let alone = plan.forward_with(a.iter().copied(), &mut plan.workspace());
        let [pa, pb] = plan.forward_pair_with(
            a.iter().copied().zip(b.iter().copied()),
            &mut plan.workspace(),
        );
        for (i, k) in bins.clone().enumerate() {
            let (ta, tb) = (naive(&a, k), naive(&b, k));
            for (ours, truth) in [(single[i], ta), (alone[i], ta), (pa[i], ta), (pb[i], tb)] {
                let gap = (ours - truth).norm();
                assert!(
                    gap <= 1e-13 * size,
                    "n {n}, bin {k}: gap {gap:e} of {size:e}"
                );
            }
        }
    }
}

/// A long prime record (HWFET's length) on its band: the chirp-z route, equal to the whole
/// real transform to 1e-13 of the signal's size at every bin, for a reused workspace.
#[test]
fn a_long_prime_record_takes_the_chirp_and_keeps_the_whole_transforms_values() {
    let n = 73_121;
    let plan = BandDft::new(n, 36..=3656);
    assert!(plan.is_chirp());
    let whole = RealDft::new(n);
    let mut workspace = plan.workspace();
    for seed in 0..2 {
        let (a, b) = (signal(n, seed), signal(n, seed + 5));
        let size: f64 = a.iter().chain(&b).map(|v| v.abs()).sum();
        let [pa, pb] =
            plan.forward_pair_with(a.iter().copied().zip(b.iter().copied()), &mut workspace);
        let (fa, fb) = (whole.forward(&a), whole.forward(&b));
        for (i, k) in (36..=3656usize).enumerate() {
            for (ours, truth) in [(pa[i], fa[k]), (pb[i], fb[k])] {
                assert!((ours - truth).norm() <= 1e-13 * size, "bin {k}");
            }
        }
    }
}

#[test]
fn smooth_lengths_and_prime_factors() {
    assert_eq!(smooth_length(76_742), 78_732);
    assert_eq!(smooth_length(1), 1);
    assert_eq!(smooth_length(1025), 1152);
    assert_eq!(largest_prime_factor(73_121), 73_121);
    assert_eq!(largest_prime_factor(45_189), 5021);
    assert_eq!(largest_prime_factor(40_000), 5);
    assert_eq!(largest_prime_factor(1), 1);
}
