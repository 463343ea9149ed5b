//! The NCC baseline: zero-mean normalised cross-correlation of the query's
//! working area against every reference image over all offsets, by FFT
//! (rustfft) with integral images for the window statistics.

use rustfft::FftPlanner;
use rustfft::num_complex::Complex;

use super::refine::parabola;
use super::{Fix, Query, Recognizer};
use crate::error::{Error, Result};
use crate::imagery::GrayImage;

impl Recognizer {
    /// The NCC baseline: zero-mean normalised cross-correlation (FFT-based)
    /// of the query's working area at the fine sampling against every
    /// checkpoint's fine image over all offsets; score 1 − ρ_max, κ as for D_A, and the fix at
    /// the correlation peak (parabola sub-pixel).
    ///
    /// # Errors
    /// Those of [`Recognizer::query_fine`] (a query without a frame).
    pub fn locate_ncc(&self, q: &Query) -> Result<Fix> {
        let all: Vec<usize> = (0..self.base.checkpoints.len()).collect();
        self.locate_ncc_among(q, &all)
    }

    /// [`Recognizer::locate_ncc`] among the checkpoints `among` (indices).
    ///
    /// # Errors
    /// As [`Recognizer::locate_ncc`]; [`Error::InvalidParameter`] for an
    /// empty or out-of-range gate.
    pub fn locate_ncc_among(&self, q: &Query, among: &[usize]) -> Result<Fix> {
        if among.is_empty() || among.iter().any(|&i| i >= self.base.checkpoints.len()) {
            return Err(Error::invalid(
                "checkpoints",
                among.len(),
                "gate empty or out of range",
            ));
        }
        let fine = self.query_fine(q)?;
        if self.ncc_spectra.get().is_none() {
            let mut made = Vec::with_capacity(self.base.checkpoints.len());
            for i in 0..self.base.checkpoints.len() {
                let r = self.base.fine(i)?.to_gray()?;
                made.push(fft2(&r, r.width(), false));
            }
            let _ = self.ncc_spectra.set(made);
        }
        let spectra = self
            .ncc_spectra
            .get()
            .map(Vec::as_slice)
            .unwrap_or_default();
        let side = self.base.params.fine_px();
        let lf = fine.width();
        // Zero-mean template, zero-padded.
        let mean = fine.pixels().iter().map(|&v| f64::from(v)).sum::<f64>() / (lf * lf) as f64;
        let mut t = vec![0.0f32; side * side];
        let mut tnorm = 0.0;
        for y in 0..lf {
            for x in 0..lf {
                let v = f64::from(fine.get(x, y)) - mean;
                t[y * side + x] = v as f32;
                tnorm += v * v;
            }
        }
        let timg = GrayImage::new(side, side, t)?;
        let tf = fft2(&timg, side, false);
        let mut planner = FftPlanner::<f64>::new();
        let inv = planner.plan_fft_inverse(side);
        let mut scores: Vec<(f64, usize, (f64, f64))> = Vec::with_capacity(spectra.len());
        for (i, rf) in among
            .iter()
            .filter_map(|&i| spectra.get(i).map(|rf| (i, rf)))
        {
            let mut prod: Vec<Complex<f64>> =
                rf.iter().zip(&tf).map(|(a, b)| a * b.conj()).collect();
            ifft2_in_place(&mut prod, side, &*inv);
            let reference = self.base.fine(i)?.to_gray()?;
            let (ii, ii2) = integrals(&reference);
            let span = side - lf + 1;
            let n = (lf * lf) as f64;
            let mut rho = vec![f64::NEG_INFINITY; span * span];
            for v in 0..span {
                for u in 0..span {
                    let s = rect(&ii, side, u, v, lf);
                    let s2 = rect(&ii2, side, u, v, lf);
                    let var = s2 - s * s / n;
                    if var > 1e-12 && tnorm > 0.0 {
                        rho[v * span + u] =
                            prod[v * side + u].re / (side * side) as f64 / (var * tnorm).sqrt();
                    }
                }
            }
            let (k, &best) = rho
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(b.1))
                .unwrap_or((0, &f64::NEG_INFINITY));
            let (u, v) = (k % span, k / span);
            let at = |x: usize, y: usize| rho[y * span + x];
            let sub = |l: f64, c: f64, r: f64| parabola(l, c, r);
            let du = if u > 0 && u + 1 < span {
                sub(at(u - 1, v), best, at(u + 1, v))
            } else {
                0.0
            };
            let dv = if v > 0 && v + 1 < span {
                sub(at(u, v - 1), best, at(u, v + 1))
            } else {
                0.0
            };
            scores.push((1.0 - best, i, (u as f64 + du, v as f64 + dv)));
        }
        scores.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let (d1, i, pos) = scores[0];
        let kappa = match scores.get(1) {
            Some(&(d2, ..)) if d2 > 0.0 => ((d2 - d1) / d2).clamp(0.0, 1.0),
            _ => 0.0,
        };
        let centre = (side as f64 - lf as f64) / 2.0;
        Ok(self.fix_at(i, (pos.0 - centre, pos.1 - centre), kappa, d1))
    }
}

fn integrals(img: &GrayImage) -> (Vec<f64>, Vec<f64>) {
    let (w, h) = (img.width(), img.height());
    let mut s = vec![0.0; (w + 1) * (h + 1)];
    let mut s2 = vec![0.0; (w + 1) * (h + 1)];
    for y in 0..h {
        for x in 0..w {
            let v = f64::from(img.get(x, y));
            let k = (y + 1) * (w + 1) + x + 1;
            s[k] = v + s[k - 1] + s[k - (w + 1)] - s[k - (w + 1) - 1];
            s2[k] = v * v + s2[k - 1] + s2[k - (w + 1)] - s2[k - (w + 1) - 1];
        }
    }
    (s, s2)
}

fn rect(ii: &[f64], w: usize, u: usize, v: usize, l: usize) -> f64 {
    let s = w + 1;
    ii[(v + l) * s + u + l] - ii[v * s + u + l] - ii[(v + l) * s + u] + ii[v * s + u]
}

fn fft2(img: &GrayImage, side: usize, inverse: bool) -> Vec<Complex<f64>> {
    let mut data: Vec<Complex<f64>> = img
        .pixels()
        .iter()
        .map(|&v| Complex::new(f64::from(v), 0.0))
        .collect();
    let mut planner = FftPlanner::<f64>::new();
    let fft = if inverse {
        planner.plan_fft_inverse(side)
    } else {
        planner.plan_fft_forward(side)
    };
    fft2_in_place(&mut data, side, &*fft);
    data
}

fn fft2_in_place(data: &mut [Complex<f64>], side: usize, fft: &dyn rustfft::Fft<f64>) {
    for row in data.chunks_exact_mut(side) {
        fft.process(row);
    }
    let mut col = vec![Complex::new(0.0, 0.0); side];
    for x in 0..side {
        for y in 0..side {
            col[y] = data[y * side + x];
        }
        fft.process(&mut col);
        for y in 0..side {
            data[y * side + x] = col[y];
        }
    }
}

fn ifft2_in_place(data: &mut [Complex<f64>], side: usize, inv: &dyn rustfft::Fft<f64>) {
    fft2_in_place(data, side, inv);
}
