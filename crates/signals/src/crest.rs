//! Crest-factor optimisation of multisine phases.
//!
//! The sampled periodic multisine with `N` samples per period is synthesised exactly by an
//! inverse FFT: `X(k_l) = (N/2) A_l exp(j phi_l)`. Two stages, from several starts
//! (Schroeder phases, then random ones), keeping the iterate with the lowest crest factor:
//!
//! 1. **Clipping with amplitude restoration** (Van der Ouderaa et al. 1988): clip the
//!    signal at a fraction of its peak, take the phases of the clipped signal's spectrum at
//!    the lines, restore the amplitudes.
//! 2. **`L_p` descent** (Guillaume et al. 1991): minimise `F_p(phi) = (1/p) ln mean |x/c|^p`
//!    for `p = 4, 8, 16, ...` (its limit is the peak), by gradient descent with
//!    Barzilai-Borwein steps. With `g_n = |x_n/c|^{p-1} sign(x_n) / (c M)`,
//!    `M = mean |x/c|^p`, the gradient is
//!
//!    ```text
//!    dF_p/dphi_l = -(A_l / N) Im( exp(j phi_l) conj(G(k_l)) ),   G = DFT(g),
//!    ```
//!
//!    one forward and one inverse FFT per step.

use std::f64::consts::PI;

use num_complex::Complex64;
use rand::Rng;
use rayon::prelude::*;

use crate::dft::RealDft;
use crate::phases::{crest_factor, random_phases, schroeder_phases};

/// Options of [`optimise_phases`]. The defaults reach crest factor 1.4 on dense grids.
#[derive(Debug, Clone, PartialEq)]
pub struct CrestOptions {
    /// Clipping iterations per start.
    pub clip_iterations: usize,
    /// Clip level as a fraction of the current peak.
    pub clip_ratio: f64,
    /// Largest exponent of the `L_p` stage (doubling from 4).
    pub max_p: u32,
    /// Descent steps per exponent.
    pub steps_per_p: usize,
    /// Random starts in addition to the Schroeder start.
    pub random_starts: usize,
}

impl Default for CrestOptions {
    fn default() -> Self {
        Self {
            clip_iterations: 200,
            clip_ratio: 0.9,
            max_p: 256,
            steps_per_p: 60,
            random_starts: 1,
        }
    }
}

/// What [`optimise_phases`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct CrestResult {
    /// The best phases, in rad.
    pub phases: Vec<f64>,
    /// Their sampled crest factor.
    pub crest_factor: f64,
    /// Crest factor of the Schroeder start, for comparison.
    pub schroeder_crest_factor: f64,
}

/// `t^b` for every `t` of `values` (`b >= 0`), by the square-and-multiply sequence of the
/// runtime's `__powidf2`, which `f64::powi` calls for an exponent not known at compile
/// time: the same products in the same order, so the same bits as `powi`, but a pass over
/// all values per bit of `b` (loops that vectorise) instead of one call per value.
fn powers(values: &[f64], b: i32) -> Vec<f64> {
    assert!(b >= 0, "powers: a negative exponent");
    let (mut result, mut base, mut bits) = (vec![1.0; values.len()], values.to_vec(), b as u32);
    loop {
        if bits & 1 != 0 {
            result.iter_mut().zip(&base).for_each(|(r, a)| *r *= a);
        }
        bits >>= 1;
        if bits == 0 {
            break;
        }
        base.iter_mut().for_each(|a| *a *= *a);
    }
    result
}

/// `F_p` at one point: its value, the sampled crest factor, the peak `max |x|`, the mean of
/// `(x / peak)^p`, the signal `x` and its ratios to the peak.
struct LpPoint {
    value: f64,
    crest_factor: f64,
    peak: f64,
    mean: f64,
    signal: Vec<f64>,
    /// `x / peak`.
    ratios: Vec<f64>,
}

struct Synthesiser<'a> {
    plan: RealDft,
    harmonics: &'a [usize],
    amplitudes: &'a [f64],
}

impl Synthesiser<'_> {
    fn signal(&self, phases: &[f64]) -> Vec<f64> {
        let mut spectrum = vec![Complex64::new(0.0, 0.0); self.plan.bins()];
        let half = self.plan.len() as f64 / 2.0;
        for ((k, a), phi) in self.harmonics.iter().zip(self.amplitudes).zip(phases) {
            spectrum[*k] = Complex64::from_polar(half * a, *phi);
        }
        self.plan.inverse(&spectrum)
    }

    /// `F_p` and its gradient at `phases`, plus the sampled crest factor there.
    fn lp_objective(&self, phases: &[f64], p: i32) -> (f64, Vec<f64>, f64, Vec<f64>) {
        let point = self.lp_value(phases, p);
        let grad = self.lp_gradient(&point, phases, p);
        (point.value, grad, point.crest_factor, point.signal)
    }

    /// `F_p` and the sampled crest factor at `phases`, with what its gradient needs
    /// ([`Self::lp_gradient`]): a backtracking trial that is rejected needs no gradient.
    fn lp_value(&self, phases: &[f64], p: i32) -> LpPoint {
        let x = self.signal(phases);
        let c = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let n = x.len() as f64;
        let ratios: Vec<f64> = x.iter().map(|v| v / c).collect();
        let mean: f64 = powers(&ratios, p).iter().sum::<f64>() / n;
        let value = mean.ln() / p as f64 + c.ln();
        let cf = crest_factor(&x);
        LpPoint {
            value,
            crest_factor: cf,
            peak: c,
            mean,
            signal: x,
            ratios,
        }
    }

    /// The gradient of `F_p` over the phases at `point` (the value at `phases`).
    fn lp_gradient(&self, point: &LpPoint, phases: &[f64], p: i32) -> Vec<f64> {
        let (c, mean) = (point.peak, point.mean);
        let n = point.signal.len() as f64;
        let g: Vec<f64> = powers(&point.ratios, p - 1)
            .iter()
            .map(|t| t / (c * mean))
            .collect();
        let big_g = self.plan.forward(&g);
        self.harmonics
            .iter()
            .zip(self.amplitudes)
            .zip(phases)
            .map(|((k, a), phi)| {
                -(a / n) * (Complex64::from_polar(1.0, *phi) * big_g[*k].conj()).im
            })
            .collect()
    }

    fn clip_step(&self, phases: &mut [f64], ratio: f64) -> f64 {
        let x = self.signal(phases);
        let cf = crest_factor(&x);
        let level = ratio * x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let clipped: Vec<f64> = x.iter().map(|v| v.clamp(-level, level)).collect();
        let spectrum = self.plan.forward(&clipped);
        for (phi, k) in phases.iter_mut().zip(self.harmonics) {
            *phi = spectrum[*k].arg();
        }
        cf
    }
}

/// Minimise the sampled crest factor of the multisine with the given harmonics and
/// amplitudes, on a grid of `samples_per_period` samples.
///
/// # Panics
/// If a harmonic is not below `samples_per_period / 2` or the slices differ in length
/// (programmer errors; [`crate::MultisineSpec::design`] validates user input first).
pub fn optimise_phases(
    harmonics: &[usize],
    amplitudes: &[f64],
    samples_per_period: usize,
    options: &CrestOptions,
    rng: &mut impl Rng,
) -> CrestResult {
    assert_eq!(
        harmonics.len(),
        amplitudes.len(),
        "optimise_phases: lengths"
    );
    assert!(
        harmonics.iter().all(|k| 2 * k < samples_per_period),
        "optimise_phases: a harmonic is at or above Nyquist of the grid"
    );
    let synth = Synthesiser {
        plan: RealDft::new(samples_per_period),
        harmonics,
        amplitudes,
    };
    let schroeder = schroeder_phases(amplitudes);
    let schroeder_cf = crest_factor(&synth.signal(&schroeder));
    let mut starts = vec![schroeder.clone()];
    for _ in 0..options.random_starts {
        starts.push(random_phases(harmonics.len(), rng));
    }
    // The starts are independent (the best iterate is only recorded), so they run in
    // parallel and the best of each is compared in order: the same result as one after the
    // other, to the bit.
    let initial = (schroeder_cf, schroeder);
    let bests: Vec<(f64, Vec<f64>)> = starts
        .into_par_iter()
        .map(|start| optimise_from(&synth, start, options, initial.clone()))
        .collect();
    let mut best = initial;
    for candidate in bests {
        if candidate.0 < best.0 {
            best = candidate;
        }
    }
    let (crest_factor, mut phases) = best;
    phases
        .iter_mut()
        .for_each(|phi| *phi = phi.rem_euclid(2.0 * PI));
    CrestResult {
        phases,
        crest_factor,
        schroeder_crest_factor: schroeder_cf,
    }
}

/// Clipping, then the `L_p` descent for each exponent, from `start`: the lowest crest
/// factor met and its phases (`best` if none is lower).
fn optimise_from(
    synth: &Synthesiser<'_>,
    start: Vec<f64>,
    options: &CrestOptions,
    mut best: (f64, Vec<f64>),
) -> (f64, Vec<f64>) {
    let mut phases = start;
    for _ in 0..options.clip_iterations {
        let before = phases.clone();
        let cf = synth.clip_step(&mut phases, options.clip_ratio);
        if cf < best.0 {
            best = (cf, before);
        }
    }
    let mut p = 4u32;
    while p <= options.max_p {
        descend(synth, &mut phases, p as i32, options.steps_per_p, &mut best);
        p *= 2;
    }
    best
}

/// Barzilai-Borwein gradient descent on `F_p`, with a backtracking safeguard; updates
/// `best` with every iterate's crest factor.
fn descend(
    synth: &Synthesiser<'_>,
    phases: &mut Vec<f64>,
    p: i32,
    steps: usize,
    best: &mut (f64, Vec<f64>),
) {
    let (mut value, mut grad, cf, _) = synth.lp_objective(phases, p);
    if cf < best.0 {
        *best = (cf, phases.clone());
    }
    let grad_norm2: f64 = grad.iter().map(|g| g * g).sum();
    if grad_norm2 == 0.0 {
        return;
    }
    // First step: a phase change of about 0.05 rad on the largest component.
    let gmax = grad.iter().fold(0.0f64, |m, g| m.max(g.abs()));
    let mut step = 0.05 / gmax;
    for _ in 0..steps {
        let mut accepted = None;
        for _ in 0..20 {
            let trial: Vec<f64> = phases
                .iter()
                .zip(&grad)
                .map(|(phi, g)| phi - step * g)
                .collect();
            let point = synth.lp_value(&trial, p);
            if point.crest_factor < best.0 {
                *best = (point.crest_factor, trial.clone());
            }
            let decrease: f64 = grad.iter().map(|g| g * g).sum::<f64>() * step * 1e-4;
            if point.value <= value - decrease {
                let g = synth.lp_gradient(&point, &trial, p);
                accepted = Some((trial, point.value, g));
                break;
            }
            step *= 0.5;
        }
        let Some((trial, v, g)) = accepted else {
            return;
        };
        let s: Vec<f64> = trial
            .iter()
            .zip(phases.iter())
            .map(|(a, b)| a - b)
            .collect();
        let y: Vec<f64> = g.iter().zip(&grad).map(|(a, b)| a - b).collect();
        let sy: f64 = s.iter().zip(&y).map(|(a, b)| a * b).sum();
        let ss: f64 = s.iter().map(|a| a * a).sum();
        step = if sy > 0.0 { ss / sy } else { step * 2.0 };
        *phases = trial;
        value = v;
        grad = g;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The vectorised powers are `powi`'s to the bit, for the descent's exponents and others.
    #[test]
    fn powers_are_powi_to_the_bit() {
        let values: Vec<f64> = (0..2000)
            .map(|i| ((i as f64 * 0.7361).sin() * 1.3).clamp(-1.0, 1.0))
            .collect();
        for b in [
            0, 1, 2, 3, 4, 7, 8, 15, 16, 31, 63, 64, 127, 128, 255, 256, 1000,
        ] {
            let ours = powers(&values, b);
            for (v, o) in values.iter().zip(&ours) {
                assert_eq!(v.powi(b).to_bits(), o.to_bits(), "{v}^{b}");
            }
        }
    }

    /// The analytic gradient of `F_p` against central finite differences of `F_p` itself,
    /// on a 20-line multisine at 256 samples per period.
    #[test]
    fn the_lp_gradient_matches_central_differences() {
        let harmonics: Vec<usize> = (0..20).map(|l| 3 + 5 * l).collect();
        let amplitudes: Vec<f64> = (0..20).map(|l| 1.0 + 0.05 * l as f64).collect();
        let synthesiser = Synthesiser {
            plan: RealDft::new(256),
            harmonics: &harmonics,
            amplitudes: &amplitudes,
        };
        let phases: Vec<f64> = (0..20)
            .map(|l| ((l as f64 * 12.9898).sin() * 43758.5453).fract() * 2.0 * PI)
            .collect();
        for p in [4, 16] {
            let (_, gradient, _, _) = synthesiser.lp_objective(&phases, p);
            let scale = gradient.iter().fold(0.0f64, |m, g| m.max(g.abs()));
            let h = 1e-5;
            for l in 0..20 {
                let shifted = |d: f64| {
                    let mut q = phases.clone();
                    q[l] += d;
                    synthesiser.lp_objective(&q, p).0
                };
                let numeric = (shifted(h) - shifted(-h)) / (2.0 * h);
                assert!(
                    (numeric - gradient[l]).abs() <= 1e-6 * scale,
                    "p {p}, line {l}: analytic {} vs numeric {numeric}",
                    gradient[l]
                );
            }
        }
    }
}
