//! Scaling to N×N by exact area averaging (§3.2) when the map from C_s to
//! the frame is axis-aligned: separable box weights with border
//! replication, the Gaussian of the noise suppression folded in.

use super::denoise::{Denoise, gaussian_kernel, median_filter_raw};
use super::raster::{GrayImage, PixelBox, Raster};

/// Denoises `frame` (on the part `bbox` needs, border replicated) and area
/// averages it along the axis-aligned `axes`. The Gaussian is folded into
/// the averaging weights: exactly "blur the frame, then average".
pub(super) fn area_average_denoised(
    frame: &GrayImage,
    bbox: PixelBox,
    axes: [Axis; 2],
    denoise: Denoise,
) -> Vec<f32> {
    match denoise {
        Denoise::Gaussian { sigma_px } => {
            separable_area_average(&frame.view(), axes, &gaussian_kernel(sigma_px))
        }
        Denoise::None => separable_area_average(&frame.view(), axes, &[1.0]),
        Denoise::Median { radius_px } => {
            let crop = frame.crop_with_margin(bbox, radius_px);
            let filtered = median_filter_raw(&crop.view(), radius_px);
            let raster = Raster {
                data: &filtered,
                ..crop.view()
            };
            separable_area_average(&raster, axes, &[1.0])
        }
    }
}

/// Dense 1-D weights of one output sample: `weights[j]` applies to source
/// index `first + j`.
struct Taps {
    first: usize,
    weights: Vec<f32>,
}

/// Box weights of the N output samples along one axis: output u covers the
/// continuous source interval [k·u + x0 + 1/2, k·(u+1) + x0 + 1/2] (index
/// coordinates shifted to pixel edges), weighted by overlap, with indices
/// clamped to [0, len) (border replicated), convolved with `kernel` (also
/// clamped), and normalised to sum 1.
fn area_taps(k: f64, x0: f64, n: usize, len: usize, kernel: &[f32]) -> Vec<Taps> {
    let r = (kernel.len() / 2) as i64;
    let last = len as i64 - 1;
    (0..n)
        .map(|u| {
            let start = k * u as f64 + x0 + 0.5;
            let end = start + k;
            let i_first = start.floor() as i64;
            let i_last = ((end.ceil() as i64) - 1).max(i_first);
            let q_first = (i_first.clamp(0, last) - r).clamp(0, last);
            let q_last = (i_last.clamp(0, last) + r).clamp(0, last);
            let mut weights = vec![0.0f64; (q_last - q_first + 1) as usize];
            for i in i_first..=i_last {
                let overlap = (end.min((i + 1) as f64) - start.max(i as f64)).max(0.0);
                if overlap == 0.0 {
                    continue;
                }
                let ci = i.clamp(0, last);
                for (t, &g) in kernel.iter().enumerate() {
                    let q = (ci + t as i64 - r).clamp(0, last);
                    weights[(q - q_first) as usize] += overlap * f64::from(g);
                }
            }
            let sum: f64 = weights.iter().sum();
            Taps {
                first: q_first as usize,
                weights: weights.iter().map(|w| (w / sum) as f32).collect(),
            }
        })
        .collect()
}

/// One axis of an axis-aligned area averaging: output sample u covers source
/// index coordinates [scale·u + offset, scale·(u+1) + offset] (pixel centres
/// at integers, so edges at ±1/2), over a frame axis of `len` pixels.
#[derive(Clone, Copy, Debug)]
pub(super) struct Axis {
    pub(super) scale: f64,
    pub(super) offset: f64,
    pub(super) len: usize,
    pub(super) samples: usize,
}

/// Exact area averaging (box weights with border replication, optionally
/// convolved with a separable kernel) for an axis-aligned map. `axes` holds
/// (scale, offset, frame length) for x and y; `raster` must cover the taps.
pub(super) fn separable_area_average(
    raster: &Raster<'_>,
    axes: [Axis; 2],
    kernel: &[f32],
) -> Vec<f32> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[allow(unsafe_code)]
        // SAFETY: the CPU has AVX2; the function itself is safe code.
        return unsafe { separable_area_average_avx2(raster, axes, kernel) };
    }
    separable_area_average_of(raster, axes, kernel)
}

/// [`separable_area_average`] compiled for AVX2: the vertical pass's
/// multiply-adds eight columns at a time, each value by the same
/// operations, so the same image (tested).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn separable_area_average_avx2(raster: &Raster<'_>, axes: [Axis; 2], kernel: &[f32]) -> Vec<f32> {
    separable_area_average_of(raster, axes, kernel)
}

#[inline(always)]
fn separable_area_average_of(raster: &Raster<'_>, axes: [Axis; 2], kernel: &[f32]) -> Vec<f32> {
    let [ax, ay] = axes;
    let (nx, ny) = (ax.samples, ay.samples);
    let taps_x = area_taps(ax.scale, ax.offset, nx, ax.len, kernel);
    let taps_y = area_taps(ay.scale, ay.offset, ny, ay.len, kernel);
    let col_first = taps_x.iter().map(|t| t.first).min().unwrap_or(0);
    let col_last = taps_x
        .iter()
        .map(|t| t.first + t.weights.len() - 1)
        .max()
        .unwrap_or(0);
    // Vertical pass first, as row-wise multiply-adds over the columns the
    // horizontal taps need (vectorises); it leaves only `ny` rows.
    let cols = col_last - col_first + 1;
    let mut tmp = vec![0.0f32; ny * cols];
    for (v, t) in taps_y.iter().enumerate() {
        let dst = &mut tmp[v * cols..(v + 1) * cols];
        for (j, &wgt) in t.weights.iter().enumerate() {
            let row = t.first + j - raster.y0;
            let src = &raster.data[row * raster.width + col_first - raster.x0..][..cols];
            for (d, s) in dst.iter_mut().zip(src) {
                *d += wgt * s;
            }
        }
    }
    // Horizontal pass on the `ny` rows.
    let mut out = Vec::with_capacity(nx * ny);
    for v in 0..ny {
        let src = &tmp[v * cols..(v + 1) * cols];
        for t in &taps_x {
            let seg = &src[t.first - col_first..][..t.weights.len()];
            out.push(seg.iter().zip(&t.weights).map(|(a, b)| a * b).sum());
        }
    }
    out
}

/// 2×2 block means (the odd last row/column dropped).
pub fn halve(img: &GrayImage) -> GrayImage {
    let (w, h) = (img.width() / 2, img.height() / 2);
    let stride = img.width();
    let mut out = vec![0.0f32; w * h];
    // Each output row from the two source rows' pairs, written in place
    // (a push per value kept the loop scalar).
    for (y, o) in out.chunks_exact_mut(w.max(1)).take(h).enumerate() {
        let top = &img.pixels()[2 * y * stride..(2 * y + 1) * stride];
        let bottom = &img.pixels()[(2 * y + 1) * stride..(2 * y + 2) * stride];
        for ((o, t), b) in o
            .iter_mut()
            .zip(top.chunks_exact(2))
            .zip(bottom.chunks_exact(2))
        {
            let s = t[0] + t[1] + b[0] + b[1];
            *o = s / 4.0;
        }
    }
    GrayImage::new(
        w.max(1),
        h.max(1),
        if out.is_empty() { vec![0.0] } else { out },
    )
    .unwrap_or_else(|_| img.clone())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imagery::testing::{image, mean_and_std, pattern, raw_config};
    use crate::imagery::{ImageryConfig, Normalization, denoise, structural_image};

    #[test]
    fn halving_is_the_two_by_two_block_means_bit_for_bit() {
        for (w, h) in [(2, 2), (3, 5), (8, 4), (65, 33)] {
            let img = image(w, h, |x, y| {
                ((x * 7919 + y * 104729) % 263) as f32 / 17.0 - 7.0
            });
            let half = halve(&img);
            assert_eq!((half.width(), half.height()), (w / 2, h / 2));
            for y in 0..h / 2 {
                for x in 0..w / 2 {
                    let s = img.get(2 * x, 2 * y)
                        + img.get(2 * x + 1, 2 * y)
                        + img.get(2 * x, 2 * y + 1)
                        + img.get(2 * x + 1, 2 * y + 1);
                    assert_eq!(
                        half.get(x, y).to_bits(),
                        (s / 4.0).to_bits(),
                        "{w}×{h} {x} {y}"
                    );
                }
            }
        }
    }

    #[test]
    fn area_averaging_of_blocks_gives_the_block_means() {
        // 4×4 blocks of distinct values in a 16×16 frame, scaled to 4×4:
        // each C_s pixel is its block, up to the z-score.
        let block = |x: usize, y: usize| ((x / 4) * 4 + (y / 4) * 13 % 7) as f32 / 20.0;
        let frame = image(16, 16, block);
        let cs = structural_image(&frame, raw_config(4), None).unwrap();
        let expected: Vec<f32> = (0..16).map(|i| block((i % 4) * 4, (i / 4) * 4)).collect();
        let (mean, std) = mean_and_std(&expected);
        for (v, e) in cs.pixels().iter().zip(&expected) {
            let z = ((f64::from(*e) - mean) / std) as f32;
            assert!((v - z).abs() < 1e-5, "{v} vs {z}");
        }
    }

    #[test]
    fn area_averaging_with_fractional_footprints_is_exact() {
        // A staircase 10 px wide (pixel i has value i over [i, i+1]) scaled
        // to 4 samples of 2.5 px: sample 0 covers [0, 2.5], so its mean is
        // (0 + 1 + 2/2)/2.5 = 0.8, and so on.
        let taps = area_taps(2.5, -0.5, 4, 10, &[1.0]);
        let expected = [0.8, 3.2, 5.8, 8.2];
        for (t, e) in taps.iter().zip(expected) {
            let sum: f32 = t.weights.iter().sum();
            assert!((sum - 1.0).abs() < 1e-6);
            let mean: f32 = t
                .weights
                .iter()
                .enumerate()
                .map(|(j, w)| w * (t.first + j) as f32)
                .sum();
            assert!((mean - e).abs() < 1e-5, "{mean} vs {e}");
        }
    }

    #[test]
    fn the_area_average_is_the_same_whatever_the_cpu_runs() {
        let frame = image(57, 43, pattern);
        let raster = Raster {
            data: frame.pixels(),
            width: 57,
            height: 43,
            x0: 0,
            y0: 0,
        };
        for (samples, kernel) in [
            (13, &[1.0f32][..]),
            (32, &[0.25, 0.5, 0.25][..]),
            (40, &[1.0][..]),
        ] {
            let axis = |len: usize| Axis {
                scale: (len - 4) as f64 / samples as f64,
                offset: 1.5,
                len,
                samples,
            };
            let axes = [axis(57), axis(43)];
            let got = separable_area_average(&raster, axes, kernel);
            let want = separable_area_average_of(&raster, axes, kernel);
            assert_eq!(got.len(), samples * samples);
            assert_eq!(got, want, "{samples} samples, kernel {kernel:?}");
        }
    }

    #[test]
    fn folded_gaussian_equals_blur_then_average() {
        let frame = image(40, 30, pattern);
        let config = ImageryConfig {
            denoise: Denoise::Gaussian { sigma_px: 1.5 },
            size: 8,
            normalization: Normalization::ZScore,
            ..ImageryConfig::default()
        };
        let folded = structural_image(&frame, config, None).unwrap();
        let blurred = denoise(&frame, config.denoise).unwrap();
        let two_step = structural_image(&blurred, raw_config(8), None).unwrap();
        for (a, b) in folded.pixels().iter().zip(two_step.pixels()) {
            assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        }
    }
}
