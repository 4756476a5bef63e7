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

use crate::dft::{DftBuffers, RealDft};
use crate::phases::{crest_factor, crest_factor_of, peak, random_phases, schroeder_phases};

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

/// `t^b` for every `t` of `values` (`b >= 0`) into `result`, by the square-and-multiply
/// sequence of the runtime's `__powidf2`, which `f64::powi` calls for an exponent not known
/// at compile time: the same products in the same order, so the same bits as `powi`, but a
/// pass over all values per bit of `b` (loops that vectorise) instead of one call per
/// value. `base` is workspace.
fn powers_into(values: &[f64], b: i32, result: &mut Vec<f64>, base: &mut Vec<f64>) {
    assert!(b >= 0, "powers: a negative exponent");
    result.clear();
    result.resize(values.len(), 1.0);
    base.clear();
    base.extend_from_slice(values);
    let mut bits = b as u32;
    loop {
        if bits & 1 != 0 {
            result
                .iter_mut()
                .zip(base.iter())
                .for_each(|(r, a)| *r *= a);
        }
        bits >>= 1;
        if bits == 0 {
            break;
        }
        base.iter_mut().for_each(|a| *a *= *a);
    }
}

/// `F_p` at one point: its value, the sampled crest factor, the peak `max |x|` and the mean
/// of `(x / peak)^p`; the ratios `x / peak` are in the [`Workspace`] that computed it.
struct LpPoint {
    value: f64,
    crest_factor: f64,
    peak: f64,
    mean: f64,
}

/// One start's buffers, reused by every step (a buffer allocated per step cost the
/// optimisation's page faults): the transforms', the ratios `x / peak` of the last
/// [`Synthesiser::lp_value`], and the powers'.
struct Workspace {
    transform: DftBuffers,
    ratios: Vec<f64>,
    power: Vec<f64>,
    base: Vec<f64>,
}

struct Synthesiser<'a> {
    plan: RealDft,
    harmonics: &'a [usize],
    amplitudes: &'a [f64],
}

impl Synthesiser<'_> {
    fn workspace(&self) -> Workspace {
        Workspace {
            transform: self.plan.buffers(),
            ratios: Vec::new(),
            power: Vec::new(),
            base: Vec::new(),
        }
    }

    /// The line values `X(k_l) = (N/2) A_l exp(j phi_l)`.
    fn lines<'b>(&'b self, phases: &'b [f64]) -> impl Iterator<Item = Complex64> + 'b {
        let half = self.plan.len() as f64 / 2.0;
        self.amplitudes
            .iter()
            .zip(phases)
            .map(move |(a, phi)| Complex64::from_polar(half * a, *phi))
    }

    fn signal(&self, phases: &[f64]) -> Vec<f64> {
        self.plan
            .inverse_on_bins(self.harmonics, self.lines(phases))
    }

    /// The signal into `workspace.transform.input` (the same numbers as [`Self::signal`]).
    fn signal_into(&self, phases: &[f64], workspace: &mut Workspace) {
        let lines = self.lines(phases);
        self.plan
            .inverse_on_bins_in_place(self.harmonics, lines, &mut workspace.transform);
    }

    /// `F_p` and its gradient at `phases`, plus the sampled crest factor there.
    #[cfg(test)]
    fn lp_objective(&self, phases: &[f64], p: i32) -> (f64, Vec<f64>, f64) {
        let mut workspace = self.workspace();
        let point = self.lp_value(phases, p, &mut workspace);
        let grad = self.lp_gradient(&point, phases, p, &mut workspace);
        (point.value, grad, point.crest_factor)
    }

    /// `F_p` and the sampled crest factor at `phases`, with what its gradient needs
    /// ([`Self::lp_gradient`], right after, with the same workspace): a backtracking trial
    /// that is rejected needs no gradient.
    fn lp_value(&self, phases: &[f64], p: i32, workspace: &mut Workspace) -> LpPoint {
        self.signal_into(phases, workspace);
        let x = &workspace.transform.input;
        let c = peak(x);
        let n = x.len() as f64;
        workspace.ratios.clear();
        workspace.ratios.extend(x.iter().map(|v| v / c));
        powers_into(
            &workspace.ratios,
            p,
            &mut workspace.power,
            &mut workspace.base,
        );
        // The sum of the powers and the sum of squares (the crest factor's) in one pass:
        // two independent chains of additions, each in its own order (the same bits as
        // summing them one after the other).
        let (power_sum, square_sum) = workspace
            .power
            .iter()
            .zip(x)
            .fold((-0.0f64, -0.0f64), |(a, b), (t, v)| (a + t, b + v * v));
        let mean = power_sum / n;
        let value = mean.ln() / p as f64 + c.ln();
        let cf = crest_factor_of(c, square_sum, x.len());
        LpPoint {
            value,
            crest_factor: cf,
            peak: c,
            mean,
        }
    }

    /// The gradient of `F_p` over the phases at `point` (the value at `phases`, computed
    /// last with this workspace).
    fn lp_gradient(
        &self,
        point: &LpPoint,
        phases: &[f64],
        p: i32,
        workspace: &mut Workspace,
    ) -> Vec<f64> {
        let (c, mean) = (point.peak, point.mean);
        let n = workspace.ratios.len() as f64;
        powers_into(
            &workspace.ratios,
            p - 1,
            &mut workspace.power,
            &mut workspace.base,
        );
        let g = &mut workspace.transform.input;
        for (slot, t) in g.iter_mut().zip(&workspace.power) {
            *slot = t / (c * mean);
        }
        self.plan.forward_in_place(&mut workspace.transform);
        let big_g = &workspace.transform.spectrum;
        self.harmonics
            .iter()
            .zip(self.amplitudes)
            .zip(phases)
            .map(|((k, a), phi)| {
                -(a / n) * (Complex64::from_polar(1.0, *phi) * big_g[*k].conj()).im
            })
            .collect()
    }

    fn clip_step(&self, phases: &mut [f64], ratio: f64, workspace: &mut Workspace) -> f64 {
        self.signal_into(phases, workspace);
        let x = &mut workspace.transform.input;
        let top = peak(x);
        let cf = crest_factor_of(top, x.iter().map(|v| v * v).sum::<f64>(), x.len());
        let level = ratio * top;
        x.iter_mut().for_each(|v| *v = v.clamp(-level, level));
        self.plan.forward_in_place(&mut workspace.transform);
        let spectrum = &workspace.transform.spectrum;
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
    let mut workspace = synth.workspace();
    for _ in 0..options.clip_iterations {
        let before = phases.clone();
        let cf = synth.clip_step(&mut phases, options.clip_ratio, &mut workspace);
        if cf < best.0 {
            best = (cf, before);
        }
    }
    let mut p = 4u32;
    while p <= options.max_p {
        let exponent = p as i32;
        descend(
            synth,
            &mut phases,
            exponent,
            options.steps_per_p,
            &mut best,
            &mut workspace,
        );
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
    workspace: &mut Workspace,
) {
    let point = synth.lp_value(phases, p, workspace);
    let (mut value, cf) = (point.value, point.crest_factor);
    let mut grad = synth.lp_gradient(&point, phases, p, workspace);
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
            let point = synth.lp_value(&trial, p, workspace);
            if point.crest_factor < best.0 {
                *best = (point.crest_factor, trial.clone());
            }
            let decrease: f64 = grad.iter().map(|g| g * g).sum::<f64>() * step * 1e-4;
            if point.value <= value - decrease {
                let g = synth.lp_gradient(&point, &trial, p, workspace);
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
            let (mut ours, mut base) = (Vec::new(), Vec::new());
            powers_into(&values, b, &mut ours, &mut base);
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
            let (_, gradient, _) = synthesiser.lp_objective(&phases, p);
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
