//! Reusable buffers for many transforms of one length (a child of `dft`, which re-exports
//! [`DftBuffers`]): a record-sized buffer allocated per transform is a fresh `mmap` whose
//! pages fault in every time, which on a record of 10^7 samples cost more than the
//! transforms themselves.

use num_complex::Complex64;

use super::RealDft;

/// Reusable buffers of one [`RealDft`] length ([`RealDft::buffers`]).
#[derive(Debug, Clone)]
pub struct DftBuffers {
    /// The real signal of `N` samples: the forward transform's input (overwritten by it),
    /// the inverse transform's output.
    pub input: Vec<f64>,
    /// The `N/2 + 1` bins of the last forward transform.
    pub spectrum: Vec<Complex64>,
    scratch: Vec<Complex64>,
}

impl RealDft {
    /// Buffers for [`RealDft::forward_in_place`] and [`RealDft::inverse_on_bins_in_place`]
    /// of this plan's length.
    pub fn buffers(&self) -> DftBuffers {
        let scratch = self
            .forward
            .get_scratch_len()
            .max(self.inverse.get_scratch_len());
        DftBuffers {
            input: vec![0.0; self.len],
            spectrum: vec![Complex64::new(0.0, 0.0); self.bins()],
            scratch: vec![Complex64::new(0.0, 0.0); scratch],
        }
    }

    /// The forward DFT of `buffers.input` into `buffers.spectrum`, allocating nothing: the
    /// same numbers as [`RealDft::forward`] of the input, which is used as workspace and
    /// left unspecified.
    ///
    /// # Panics
    /// If the buffers were made for another length.
    pub fn forward_in_place(&self, buffers: &mut DftBuffers) {
        assert_eq!(buffers.input.len(), self.len, "RealDft: buffers' length");
        self.forward
            .process_with_scratch(
                &mut buffers.input,
                &mut buffers.spectrum,
                &mut buffers.scratch[..self.forward.get_scratch_len()],
            )
            .expect("the buffers were made for this plan");
    }

    /// [`RealDft::inverse_on_bins`] into `buffers.input`, allocating nothing (the same
    /// numbers; `buffers.spectrum` is used as workspace).
    ///
    /// # Panics
    /// If the buffers were made for another length, or a bin is out of range.
    pub fn inverse_on_bins_in_place(
        &self,
        bins: &[usize],
        values: impl IntoIterator<Item = Complex64>,
        buffers: &mut DftBuffers,
    ) {
        assert_eq!(buffers.input.len(), self.len, "RealDft: buffers' length");
        let half = &mut buffers.spectrum;
        half.fill(Complex64::new(0.0, 0.0));
        for (k, v) in bins.iter().zip(values) {
            half[*k] = v;
        }
        half[0].im = 0.0;
        if self.len.is_multiple_of(2) {
            half[self.len / 2].im = 0.0;
        }
        self.inverse
            .process_with_scratch(
                half,
                &mut buffers.input,
                &mut buffers.scratch[..self.inverse.get_scratch_len()],
            )
            .expect("the buffers were made for this plan");
        let scale = 1.0 / self.len as f64;
        buffers.input.iter_mut().for_each(|v| *v *= scale);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same_bits(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
    }

    /// The in-place transforms with reused buffers are `forward` and `inverse_on_bins` to
    /// the bit, call after call (odd and even lengths); `forward` itself is the naive DFT
    /// (`dft`'s tests).
    #[test]
    fn the_in_place_transforms_are_forward_and_inverse_on_bins_to_the_bit() {
        for n in [17usize, 64, 1000] {
            let plan = RealDft::new(n);
            let mut buffers = plan.buffers();
            for shift in 0..3 {
                let x: Vec<f64> = (0..n)
                    .map(|i| ((i * 7 + shift * 3) % 11) as f64 - 5.0 + 0.1 * shift as f64)
                    .collect();
                buffers.input.copy_from_slice(&x);
                plan.forward_in_place(&mut buffers);
                let direct = plan.forward(&x);
                let parts =
                    |s: &[Complex64]| -> Vec<f64> { s.iter().flat_map(|z| [z.re, z.im]).collect() };
                assert!(same_bits(&parts(&buffers.spectrum), &parts(&direct)));
                // The inverse on a few bins, in place, against `inverse_on_bins`.
                let bins: Vec<usize> = (0..plan.bins()).step_by(3 + shift).collect();
                let values: Vec<Complex64> = bins.iter().map(|k| direct[*k]).collect();
                plan.inverse_on_bins_in_place(&bins, values.iter().copied(), &mut buffers);
                let expected = plan.inverse_on_bins(&bins, values.iter().copied());
                assert!(same_bits(&buffers.input, &expected));
            }
        }
    }
}
