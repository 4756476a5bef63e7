//! The DFT of real signals on a range of bins only (a child of `dft`, which re-exports
//! [`BandDft`]): a record's band is a small share of its bins, and a measured record's
//! length is whatever the logger gave, often with a large prime factor (HWFET's 73 121
//! samples is a prime), where a whole transform takes Bluestein's detour through two
//! transforms of more than twice the length.
//!
//! # The chirp-z route
//! With `W = exp(-j 2 pi / N)` and `nk = (n^2 + m^2 - (m - n)^2) / 2` for `k = lo + m`,
//!
//! ```text
//! X(lo + m) = sum_n x_n W^{n (lo + m)}
//!           = W^{m^2/2} sum_n [x_n W^{n lo + n^2/2}] W^{-(m - n)^2/2},   m = 0..M-1,
//! ```
//!
//! a linear convolution of the modulated signal with the chirp `W^{-d^2/2}`, `d` in
//! `-(N-1)..M`, taken by FFTs of a length `L >= N + M - 1` of the form `2^a 3^b`
//! (rustfft's fastest): one forward and one inverse transform per call, the chirp's
//! transform planned once (Rabiner, Schafer and Rader 1969; Bluestein 1970). Every phase
//! is reduced exactly in integers (`n^2 mod 2N`) before it is scaled, so that the chirp
//! keeps full precision on long records. Two real signals share one transform: with `z =
//! a + j b`, `A(k) = (Z(k) + conj Z(-k)) / 2` and `B(k) = (Z(k) - conj Z(-k)) / 2j`, so
//! the range is widened to hold the mirrored bins.
//!
//! Where the whole transform is cheap (no prime factor of `N` above
//! [`SMOOTH_FACTOR`]) or the range is not a small share of the bins, the whole real
//! transform is taken instead ([`BandDft::is_chirp`] tells which). Both give the DFT's
//! values to rounding: the chirp-z values equal the naive sums to `1e-13` of the signal's
//! size (`tests`).
//!
//! # References
//! L. R. Rabiner, R. W. Schafer, C. M. Rader, "The chirp z-transform algorithm", IEEE
//! Transactions on Audio and Electroacoustics 17(2), 1969. L. I. Bluestein, "A linear
//! filtering approach to the computation of discrete Fourier transform", IEEE
//! Transactions on Audio and Electroacoustics 18(4), 1970.

use std::f64::consts::PI;
use std::ops::RangeInclusive;
use std::sync::{Arc, Mutex};

use num_complex::Complex64;
use rustfft::{Fft, FftPlanner};

use super::cache::Recent;
use super::{DftBuffers, RealDft};

/// The largest prime factor of a length whose whole real transform is taken: up to it,
/// rustfft has its own butterflies and the whole transform is about as cheap as a range's.
pub const SMOOTH_FACTOR: usize = 31;

/// The DFT of real signals of `N` samples at the integer bins of a range (negative bins
/// and bins beyond `N` included, by the DFT's period), by the cheaper of the chirp-z
/// route and the whole real transform (module docs). Cheap to clone and share between
/// threads.
///
/// # Example
/// ```
/// use ltvid_signals::{BandDft, RealDft};
///
/// let n = 4099; // a prime: the chirp-z route
/// let x: Vec<f64> = (0..n).map(|i| (0.01 * i as f64).sin() + (i % 7) as f64).collect();
/// let band = BandDft::new(n, 3..=200);
/// assert!(band.is_chirp());
/// let whole = RealDft::new(n).forward(&x);
/// for (value, k) in band.forward(&x).iter().zip(3..=200usize) {
///     assert!((value - whole[k]).norm() < 1e-9);
/// }
/// ```
#[derive(Clone)]
pub struct BandDft {
    n: usize,
    bins: RangeInclusive<isize>,
    route: Route,
}

#[derive(Clone)]
enum Route {
    Whole(RealDft),
    Chirp(Arc<Chirp>),
}

/// The chirp-z plan of one length and range of bins (module docs).
struct Chirp {
    /// The first bin of the transformed range (which holds the mirrored bins).
    first: isize,
    /// `W^{n lo + n^2/2}`, `n < N`.
    modulation: Vec<Complex64>,
    /// The chirp's transform, with the inverse's `1/L`.
    kernel: Vec<Complex64>,
    /// `W^{m^2/2}`, `m < M`.
    demodulation: Vec<Complex64>,
    forward: Arc<dyn Fft<f64>>,
    inverse: Arc<dyn Fft<f64>>,
}

impl std::fmt::Debug for BandDft {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BandDft")
            .field("n", &self.n)
            .field("bins", &self.bins)
            .field("chirp", &self.is_chirp())
            .finish()
    }
}

/// Reusable buffers of one [`BandDft`] ([`BandDft::workspace`]).
pub struct BandWorkspace {
    route: RouteBuffers,
}

enum RouteBuffers {
    Whole([DftBuffers; 2]),
    Chirp {
        work: Vec<Complex64>,
        scratch: Vec<Complex64>,
    },
}

/// `exp(-j pi e / N)` for an exact integer `e` reduced modulo `2N`.
fn unit(e: i128, n: usize) -> Complex64 {
    let reduced = e.rem_euclid(2 * n as i128);
    Complex64::from_polar(1.0, -PI * reduced as f64 / n as f64)
}

/// The smallest `2^a 3^b` at or above `target`.
fn smooth_length(target: usize) -> usize {
    let mut best = target.next_power_of_two();
    let mut three = 1usize;
    while three < best {
        let mut length = three;
        while length < target {
            length *= 2;
        }
        best = best.min(length);
        three *= 3;
    }
    best
}

/// The largest prime factor of `n` (1 for `n <= 1`).
fn largest_prime_factor(mut n: usize) -> usize {
    let mut largest = 1;
    let mut p = 2;
    while p * p <= n {
        while n.is_multiple_of(p) {
            largest = p;
            n /= p;
        }
        p += 1;
    }
    largest.max(if n > 1 { n } else { 1 })
}

impl Chirp {
    fn new(n: usize, first: isize, count: usize) -> Self {
        let length = smooth_length(n + count - 1);
        let mut planner = FftPlanner::<f64>::new();
        let forward = planner.plan_fft_forward(length);
        let inverse = planner.plan_fft_inverse(length);
        let lo = first as i128;
        let modulation = (0..n as i128)
            .map(|k| unit(2 * k * lo + k * k, n))
            .collect();
        let demodulation = (0..count as i128).map(|m| unit(m * m, n)).collect();
        // `W^{-d^2/2}` at `d mod L` for `d` in `-(N-1)..M`.
        let mut kernel = vec![Complex64::new(0.0, 0.0); length];
        for d in -(n as i128 - 1)..count as i128 {
            kernel[d.rem_euclid(length as i128) as usize] = unit(d * d, n).conj();
        }
        let mut scratch = vec![Complex64::new(0.0, 0.0); forward.get_inplace_scratch_len()];
        forward.process_with_scratch(&mut kernel, &mut scratch);
        let scale = 1.0 / length as f64;
        kernel.iter_mut().for_each(|v| *v *= scale);
        Self {
            first,
            modulation,
            kernel,
            demodulation,
            forward,
            inverse,
        }
    }

    /// `Z(first + m)`, `m < M`, of the complex signal `z`, into `work[..M]`.
    fn transform(
        &self,
        z: impl Iterator<Item = Complex64>,
        work: &mut [Complex64],
        scratch: &mut [Complex64],
    ) {
        let n = self.modulation.len();
        for ((w, v), c) in work.iter_mut().zip(z).zip(&self.modulation) {
            *w = v * c;
        }
        work[n..].fill(Complex64::new(0.0, 0.0));
        self.forward.process_with_scratch(work, scratch);
        for (w, h) in work.iter_mut().zip(&self.kernel) {
            *w *= h;
        }
        self.inverse.process_with_scratch(work, scratch);
        for (w, c) in work.iter_mut().zip(&self.demodulation) {
            *w *= c;
        }
    }
}

impl BandDft {
    /// Plan the DFT of `n` samples at the bins `bins` (module docs).
    ///
    /// # Panics
    /// If `n == 0` or the range is empty (programmer errors).
    pub fn new(n: usize, bins: RangeInclusive<isize>) -> Self {
        assert!(n > 0, "BandDft::new: length must be positive");
        assert!(!bins.is_empty(), "BandDft::new: empty range of bins");
        let (lo, hi) = (*bins.start(), *bins.end());
        // The range with its mirror, for two real signals in one transform.
        let (first, last) = (lo.min(-hi), hi.max(-lo));
        let count = (last - first + 1) as usize;
        let chirp = largest_prime_factor(n) > SMOOTH_FACTOR && 2 * count <= n;
        let route = match chirp {
            true => Route::Chirp(Arc::new(Chirp::new(n, first, count))),
            false => Route::Whole(RealDft::cached(n)),
        };
        Self { n, bins, route }
    }

    /// A plan from a process-wide cache (planning a long record's chirp costs a few
    /// transforms). The cache keeps the plans of the 32 lengths and bands most recently
    /// used.
    ///
    /// # Panics
    /// As [`BandDft::new`].
    pub fn cached(n: usize, bins: RangeInclusive<isize>) -> Self {
        type Cache = Mutex<Recent<(usize, isize, isize), BandDft>>;
        static CACHE: Cache = Mutex::new(Recent::new(super::cache::CAPACITY));
        let mut cache = CACHE
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let key = (n, *bins.start(), *bins.end());
        cache.get_or_insert_with(key, || BandDft::new(n, bins))
    }

    /// The signals' length `N`.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false: a plan has a positive length.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The bins transformed.
    pub fn bins(&self) -> RangeInclusive<isize> {
        self.bins.clone()
    }

    /// Whether the chirp-z route is taken (else the whole real transform).
    pub fn is_chirp(&self) -> bool {
        matches!(self.route, Route::Chirp(_))
    }

    /// Buffers for [`BandDft::forward_pair_with`].
    pub fn workspace(&self) -> BandWorkspace {
        let route = match &self.route {
            Route::Whole(plan) => RouteBuffers::Whole([plan.buffers(), plan.buffers()]),
            Route::Chirp(chirp) => RouteBuffers::Chirp {
                work: vec![Complex64::new(0.0, 0.0); chirp.kernel.len()],
                scratch: vec![
                    Complex64::new(0.0, 0.0);
                    chirp
                        .forward
                        .get_inplace_scratch_len()
                        .max(chirp.inverse.get_inplace_scratch_len())
                ],
            },
        };
        BandWorkspace { route }
    }

    /// The DFT of `x` at the plan's bins (`X(k)` for `k` in [`BandDft::bins`], in order).
    ///
    /// # Panics
    /// If `x.len() != N`.
    pub fn forward(&self, x: &[f64]) -> Vec<Complex64> {
        assert_eq!(x.len(), self.n, "BandDft::forward: input length");
        match &self.route {
            Route::Whole(plan) => self.on_bins(&plan.forward(x)),
            Route::Chirp(_) => self.forward_with(x.iter().copied(), &mut self.workspace()),
        }
    }

    /// The plan's bins of a real signal's half spectrum `half` (`N/2 + 1` bins; the others
    /// by the DFT's symmetry and period).
    fn on_bins(&self, half: &[Complex64]) -> Vec<Complex64> {
        let n = self.n as isize;
        self.bins
            .clone()
            .map(|k| {
                let k = k.rem_euclid(n) as usize;
                match k < half.len() {
                    true => half[k],
                    false => half[self.n - k].conj(),
                }
            })
            .collect()
    }

    /// The DFT of one real signal at the plan's bins, from its samples: as the first of
    /// [`BandDft::forward_pair_with`] with zeros for the second, without transforming those
    /// zeros on the whole-transform route.
    ///
    /// # Panics
    /// If `samples` does not give `N` samples, or the workspace is another plan's.
    pub fn forward_with(
        &self,
        samples: impl Iterator<Item = f64>,
        workspace: &mut BandWorkspace,
    ) -> Vec<Complex64> {
        match (&self.route, &mut workspace.route) {
            (Route::Whole(plan), RouteBuffers::Whole([a, _])) => {
                let mut count = 0;
                for (into, sample) in a.input.iter_mut().zip(samples) {
                    *into = sample;
                    count += 1;
                }
                assert_eq!(count, self.n, "BandDft: the samples' length");
                plan.forward_in_place(a);
                self.on_bins(&a.spectrum)
            }
            _ => {
                let [a, _] = self.forward_pair_with(samples.map(|v| (v, 0.0)), workspace);
                a
            }
        }
    }

    /// The DFTs of two real signals at the plan's bins, from their samples in pairs `(a_n,
    /// b_n)`, in one transform on the chirp-z route (module docs).
    ///
    /// # Panics
    /// If `samples` does not give `N` pairs, or the workspace is another plan's.
    pub fn forward_pair_with(
        &self,
        samples: impl Iterator<Item = (f64, f64)>,
        workspace: &mut BandWorkspace,
    ) -> [Vec<Complex64>; 2] {
        let (lo, hi) = (*self.bins.start(), *self.bins.end());
        match (&self.route, &mut workspace.route) {
            (Route::Whole(plan), RouteBuffers::Whole([a, b])) => {
                let mut count = 0;
                let inputs = a.input.iter_mut().zip(b.input.iter_mut());
                for ((into_a, into_b), (sample_a, sample_b)) in inputs.zip(samples) {
                    (*into_a, *into_b) = (sample_a, sample_b);
                    count += 1;
                }
                assert_eq!(count, self.n, "BandDft: the samples' length");
                plan.forward_in_place(a);
                plan.forward_in_place(b);
                [self.on_bins(&a.spectrum), self.on_bins(&b.spectrum)]
            }
            (Route::Chirp(chirp), RouteBuffers::Chirp { work, scratch }) => {
                assert_eq!(
                    work.len(),
                    chirp.kernel.len(),
                    "BandDft: another plan's workspace"
                );
                let mut count = 0;
                let z = samples.map(|(a, b)| {
                    count += 1;
                    Complex64::new(a, b)
                });
                chirp.transform(z, work, scratch);
                assert_eq!(count, self.n, "BandDft: the samples' length");
                let at = |k: isize| work[(k - chirp.first) as usize];
                let half = Complex64::new(0.5, 0.0);
                let minus_half_j = Complex64::new(0.0, -0.5);
                let (mut a, mut b) = (Vec::new(), Vec::new());
                for k in lo..=hi {
                    let (z, mirror) = (at(k), at(-k).conj());
                    a.push((z + mirror) * half);
                    b.push((z - mirror) * minus_half_j);
                }
                [a, b]
            }
            _ => panic!("BandDft: another plan's workspace"),
        }
    }
}

#[cfg(test)]
mod tests;
