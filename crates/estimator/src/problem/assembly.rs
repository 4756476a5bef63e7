//! The problem's columns assembled from its two sides (a child of `problem`): the output's
//! side with the columns that depend on neither signal ([`OutputSide`], built once for a
//! search over inputs against one output) and the input's.

use num_complex::Complex64;
use rayon::prelude::*;

use super::{Problem, Unknown};
use crate::basis::HilbertSe;
use crate::model::{Coefficient, Side};
use crate::settings::{Settings, TONE_MODULATORS};
use crate::spectra::{
    ModulatedSpectra, Spectra, adjoint_leibniz_weights, smooth_column, tone_column,
    transient_column,
};

/// One side's signal on the band: its DFT and, when a coefficient of the side varies, its
/// modulated spectra.
struct SideSpectra {
    dft: Vec<Complex64>,
    modulated: Option<ModulatedSpectra>,
}

/// The parts of the problem for one basis that do not move with the input: the output's
/// side, and the transient, smooth and tone columns (which depend on neither signal), each
/// built once for a search over inputs against one output ([`Settings::problem_against`]).
pub(crate) struct OutputSide {
    side: SideSpectra,
    /// The unknowns, columns and unit prior variances of the transient, smooth and tone
    /// terms.
    nuisance: (Vec<Unknown>, Vec<Vec<Complex64>>, Vec<f64>),
}
impl Settings {
    /// One side's signal `x` modulated by every basis function, once for all its varying
    /// coefficients and orders (`spectra.rs`, `ModulatedSpectra`); `None` for a side with
    /// no varying coefficient.
    fn modulated_side(
        &self,
        spectra: &Spectra,
        x: &[f64],
        basis: &HilbertSe,
        side: Side,
    ) -> Option<ModulatedSpectra> {
        let highest = self
            .structure
            .free
            .iter()
            .filter(|(c, varying)| *varying && c.side == side)
            .map(|(c, _)| c.order)
            .max()?;
        Some(spectra.modulated(basis, x, highest, side))
    }

    /// The output's side of the problem for `basis`, with the columns that depend on
    /// neither signal ([`OutputSide`]).
    pub(crate) fn output_side(
        &self,
        spectra: &Spectra,
        y: &[f64],
        basis: &HilbertSe,
    ) -> OutputSide {
        let (dft, modulated) = rayon::join(
            || spectra.band_dft(y, Side::Output),
            || self.modulated_side(spectra, y, basis, Side::Output),
        );
        let mut nuisance = (Vec::new(), Vec::new(), Vec::new());
        self.nuisance_columns(
            spectra,
            basis,
            (&mut nuisance.0, &mut nuisance.1, &mut nuisance.2),
        );
        OutputSide {
            side: SideSpectra { dft, modulated },
            nuisance,
        }
    }

    /// The input's side of the problem for `basis`.
    fn input_side(&self, spectra: &Spectra, u: &[f64], basis: &HilbertSe) -> SideSpectra {
        let (dft, modulated) = rayon::join(
            || spectra.band_dft(u, Side::Input),
            || self.modulated_side(spectra, u, basis, Side::Input),
        );
        SideSpectra { dft, modulated }
    }

    /// The transient, smooth and tone columns, after the coefficients'.
    fn nuisance_columns(
        &self,
        spectra: &Spectra,
        basis: &HilbertSe,
        (unknowns, columns, unit_variance): (
            &mut Vec<Unknown>,
            &mut Vec<Vec<Complex64>>,
            &mut Vec<f64>,
        ),
    ) {
        for r in 0..self.transient_terms {
            unknowns.push(Unknown::Transient(r));
            columns.push(transient_column(spectra, r));
            unit_variance.push(0.0);
        }
        if self.smooth_term {
            let smooth: Vec<Vec<Complex64>> = (0..basis.len())
                .into_par_iter()
                .map(|j| smooth_column(spectra, basis, j))
                .collect();
            for (j, col) in smooth.into_iter().enumerate() {
                unknowns.push(Unknown::Smooth(j));
                columns.push(col);
                unit_variance.push(basis.prior_variance(j, 1.0));
            }
        }
        for (unknown, col) in tone_columns(self, spectra) {
            unknowns.push(unknown);
            columns.push(col);
            unit_variance.push(0.0);
        }
    }

    /// Build the columns for `basis`.
    pub(crate) fn problem(
        &self,
        spectra: &Spectra,
        u: &[f64],
        y: &[f64],
        basis: &HilbertSe,
    ) -> Problem {
        let (output, input) = rayon::join(
            || self.output_side(spectra, y, basis),
            || self.input_side(spectra, u, basis),
        );
        self.assembled(spectra, basis, &output, &input)
    }

    /// The columns for `basis` with the output's side built before (a search over inputs
    /// against one output): [`Settings::problem`]'s to the bit.
    pub(crate) fn problem_against(
        &self,
        spectra: &Spectra,
        u: &[f64],
        basis: &HilbertSe,
        output: &OutputSide,
    ) -> Problem {
        self.assembled(spectra, basis, output, &self.input_side(spectra, u, basis))
    }

    /// The problem from its two sides: each free coefficient's constant and deviation
    /// columns in the structure's order, then the transient, smooth and tone columns.
    fn assembled(
        &self,
        spectra: &Spectra,
        basis: &HilbertSe,
        output: &OutputSide,
        input: &SideSpectra,
    ) -> Problem {
        let side_of = |side: Side| match side {
            Side::Output => &output.side,
            Side::Input => input,
        };
        let plain = |c: Coefficient| -> Vec<Complex64> {
            side_of(c.side)
                .dft
                .iter()
                .zip(&spectra.jw)
                .map(|(v, s)| v * s.powu(c.order as u32) * c.sign())
                .collect()
        };
        let (mut unknowns, mut columns, mut unit_variance) = (Vec::new(), Vec::new(), Vec::new());
        for (index, (c, varying)) in self.structure.free.iter().enumerate() {
            unknowns.push(Unknown::Constant(index));
            columns.push(plain(*c));
            unit_variance.push(0.0);
            if *varying {
                let modulated = side_of(c.side)
                    .modulated
                    .as_ref()
                    .expect("a side with a varying coefficient");
                let weights = adjoint_leibniz_weights(c.order, &spectra.jw);
                let deviation: Vec<Vec<Complex64>> = (0..basis.len())
                    .into_par_iter()
                    .map(|j| {
                        modulated
                            .deviation_column(basis, j, &weights)
                            .into_iter()
                            .map(|v| v * c.sign())
                            .collect()
                    })
                    .collect();
                for (j, col) in deviation.into_iter().enumerate() {
                    unknowns.push(Unknown::Deviation(index, j));
                    columns.push(col);
                    unit_variance.push(basis.prior_variance(j, 1.0));
                }
            }
        }
        unknowns.extend_from_slice(&output.nuisance.0);
        columns.extend(output.nuisance.1.iter().cloned());
        unit_variance.extend_from_slice(&output.nuisance.2);
        let rhs = plain(self.structure.fixed)
            .into_iter()
            .map(|v| -v)
            .collect();
        Problem {
            unknowns,
            columns,
            rhs,
            unit_variance,
        }
    }
}

/// Every tone unknown with its column, tone by tone, modulator by modulator, cosine first.
fn tone_columns(settings: &Settings, spectra: &Spectra) -> Vec<(Unknown, Vec<Complex64>)> {
    let keys: Vec<(usize, usize, bool)> = (0..settings.tones_hz.len())
        .flat_map(|i| (0..TONE_MODULATORS).flat_map(move |m| [(i, m, false), (i, m, true)]))
        .collect();
    keys.into_par_iter()
        .map(|(i, m, sine)| {
            let column = tone_column(spectra, settings.tones_hz[i], m, sine);
            (Unknown::Tone(i, m, sine), column)
        })
        .collect()
}
