//! Brightness normalisation and quantisation over the working area (§3.2),
//! the last steps: z-score, histogram equalisation by rank, K grey levels.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Brightness normalisation (paper §3.2, "brightness normalisation").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Normalization {
    /// Zero mean, unit variance over the working area (z-score).
    #[default]
    ZScore,
    /// Histogram equalisation of the working area, then z-score.
    HistogramEqualization,
}

/// Relative contrast below which a working area is flat: σ ≤ this × the
/// largest absolute value in the area ([`Error::FlatTerrain`]).
pub const FLAT_RELATIVE_STD: f64 = 1e-6;

/// Mean and population standard deviation over the mask (f64); `full`:
/// the mask is all true.
#[inline(always)]
fn mean_std(values: &[f32], mask: &[bool], full: bool) -> (f64, f64) {
    if !values.is_empty() && full {
        // The square working area: every value, in four lanes.
        let (mean, var) = super::mean_and_variance(values);
        return (mean, var.sqrt());
    }
    let inside = || {
        values
            .iter()
            .zip(mask)
            .filter(|(_, m)| **m)
            .map(|(v, _)| f64::from(*v))
    };
    let count = inside().count().max(1) as f64;
    let mean = inside().sum::<f64>() / count;
    let var = inside().map(|v| (v - mean).powi(2)).sum::<f64>() / count;
    (mean, var.sqrt())
}

/// z-score over the mask, 0 outside.
fn z_score(values: &mut [f32], mask: &[bool]) {
    let (mean, std) = mean_std(values, mask, mask.iter().all(|&m| m));
    z_score_with(values, mask, mean, std);
}

/// [`z_score`] with the mean and σ of `values` over the mask given.
#[inline(always)]
fn z_score_with(values: &mut [f32], mask: &[bool], mean: f64, std: f64) {
    let inv = 1.0 / std;
    for (v, &m) in values.iter_mut().zip(mask) {
        *v = if m {
            ((f64::from(*v) - mean) * inv) as f32
        } else {
            0.0
        };
    }
}

/// Brightness normalisation (paper §3.2) over the working area, in place.
pub(super) fn normalize(
    values: &mut [f32],
    mask: &[bool],
    normalization: Normalization,
) -> Result<()> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[allow(unsafe_code)]
        // SAFETY: the CPU has AVX2; the function itself is safe code.
        return unsafe { normalize_avx2(values, mask, normalization) };
    }
    normalize_of(values, mask, normalization)
}

/// [`normalize`] compiled for AVX2: the statistics, the largest |v| and
/// the z-score in twice the lanes, each value by the same operations, so
/// the same result (tested).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn normalize_avx2(values: &mut [f32], mask: &[bool], normalization: Normalization) -> Result<()> {
    normalize_of(values, mask, normalization)
}

#[inline(always)]
fn normalize_of(values: &mut [f32], mask: &[bool], normalization: Normalization) -> Result<()> {
    let full = mask.iter().all(|&m| m);
    let (mean, std) = mean_std(values, mask, full);
    // The largest |v| inside (values outside count as 0), from the bits: a
    // non-negative finite f32's bits order as its value, and an integer
    // maximum vectorises where a float fold is one long chain.
    let scale = f64::from(if full {
        crate::imagery::max_abs_f32(values)
    } else {
        f32::from_bits(
            values
                .iter()
                .zip(mask)
                .map(|(&v, &m)| if m { v.to_bits() & 0x7fff_ffff } else { 0 })
                .max()
                .unwrap_or(0),
        )
    });
    if !(std.is_finite() && std > FLAT_RELATIVE_STD * scale && std > 0.0) {
        return Err(Error::FlatTerrain { std_dev: std });
    }
    if normalization == Normalization::HistogramEqualization {
        equalize(values, mask);
        z_score(values, mask);
    } else {
        z_score_with(values, mask, mean, std);
    }
    Ok(())
}

/// Histogram equalisation by rank: each value becomes its empirical CDF,
/// (mid-rank + 1/2)/n, ties sharing their mean rank, so the result is as
/// uniform as the data allow and equal inputs stay equal.
fn equalize(values: &mut [f32], mask: &[bool]) {
    let mut order: Vec<usize> = (0..values.len()).filter(|&i| mask[i]).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let n = order.len() as f64;
    let mut start = 0;
    while start < order.len() {
        let mut end = start + 1;
        while end < order.len() && values[order[end]] == values[order[start]] {
            end += 1;
        }
        let cdf = ((start + end - 1) as f64 / 2.0 + 0.5) / n;
        for &i in &order[start..end] {
            values[i] = cdf as f32;
        }
        start = end;
    }
}

/// Quantisation into `levels` equal-width grey levels between the minimum
/// and maximum of the working area, then z-scored again, so C_s keeps zero
/// mean and unit variance and takes exactly `levels` values where the data
/// fill every level (0 outside a disc).
pub(super) fn quantize(values: &mut [f32], mask: &[bool], levels: u32) {
    let inside = || {
        values
            .iter()
            .zip(mask)
            .filter(|(_, m)| **m)
            .map(|(v, _)| *v)
    };
    let lo = inside().fold(f32::INFINITY, f32::min);
    let hi = inside().fold(f32::NEG_INFINITY, f32::max);
    let k = levels as f32;
    let span = hi - lo;
    for (v, &m) in values.iter_mut().zip(mask) {
        if m {
            let level = if span > 0.0 {
                ((*v - lo) / span * k).floor().min(k - 1.0)
            } else {
                0.0
            };
            *v = level;
        }
    }
    z_score(values, mask);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imagery::area::area_mask;
    use crate::imagery::testing::{image, mean_and_std, pattern, raw_config};
    use crate::imagery::{AreaShape, ImageryConfig, ViewGeometry, WorkingArea, structural_image};

    #[test]
    fn the_dispatched_normalisation_is_the_portable_one_bit_for_bit() {
        // A square (every sample inside) and a disc-like mask; z-score and
        // equalisation; AVX2 where the CPU has it against the portable build.
        for len in [1usize, 7, 64, 1024, 1031] {
            let v: Vec<f32> = (0..len)
                .map(|i| ((i * 7919 % 263) as f32 - 131.0) / 17.0 + (i % 5) as f32 * 0.01)
                .collect();
            for mask in [vec![true; len], (0..len).map(|i| i % 7 != 3).collect()] {
                for n in [Normalization::ZScore, Normalization::HistogramEqualization] {
                    let (mut a, mut b) = (v.clone(), v.clone());
                    let (ra, rb) = (normalize(&mut a, &mask, n), normalize_of(&mut b, &mask, n));
                    assert_eq!(ra.is_ok(), rb.is_ok(), "{len} {n:?}");
                    let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&a), bits(&b), "{len} {n:?}");
                }
            }
        }
    }

    #[test]
    fn z_score_gives_zero_mean_unit_std_over_the_square() {
        let frame = image(64, 48, pattern);
        let cs = structural_image(&frame, ImageryConfig::default(), None).unwrap();
        assert_eq!((cs.width(), cs.height()), (32, 32));
        let (mean, std) = mean_and_std(cs.pixels());
        assert!(
            mean.abs() < 1e-5 && (std - 1.0).abs() < 1e-5,
            "{mean} {std}"
        );
    }

    #[test]
    fn z_score_over_a_disc_uses_only_the_disc_and_zeroes_the_rest() {
        let frame = image(64, 64, pattern);
        let config = ImageryConfig {
            working_area: WorkingArea {
                shape: AreaShape::Disc,
                fraction: 1.0,
            },
            ..ImageryConfig::default()
        };
        let cs = structural_image(&frame, config, None).unwrap();
        let mask = area_mask(32, AreaShape::Disc);
        let inside: Vec<f32> = cs
            .pixels()
            .iter()
            .zip(&mask)
            .filter(|(_, m)| **m)
            .map(|(v, _)| *v)
            .collect();
        let (mean, std) = mean_and_std(&inside);
        assert!(
            mean.abs() < 1e-5 && (std - 1.0).abs() < 1e-5,
            "{mean} {std}"
        );
        assert!(
            inside.len() < 32 * 32 && inside.len() > 700,
            "{}",
            inside.len()
        );
        for (v, m) in cs.pixels().iter().zip(&mask) {
            if !m {
                assert_eq!(*v, 0.0);
            }
        }
        assert_eq!(cs.get(0, 0), 0.0, "corner is outside the disc");
    }

    #[test]
    fn histogram_equalization_gives_a_uniform_histogram() {
        // Skewed input: most values dark.
        let frame = image(64, 64, |x, y| (pattern(x, y) - 0.1).powi(4));
        let config = ImageryConfig {
            normalization: Normalization::HistogramEqualization,
            ..ImageryConfig::default()
        };
        let cs = structural_image(&frame, config, None).unwrap();
        let (mean, std) = mean_and_std(cs.pixels());
        assert!(mean.abs() < 1e-5 && (std - 1.0).abs() < 1e-5);
        let (lo, hi) = cs
            .pixels()
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        let mut bins = [0usize; 8];
        for &v in cs.pixels() {
            bins[(((v - lo) / (hi - lo) * 8.0) as usize).min(7)] += 1;
        }
        for b in bins {
            assert!((b as f64 - 128.0).abs() <= 4.0, "{bins:?}");
        }
        // Without equalisation the same frame is far from uniform.
        let plain = structural_image(&frame, ImageryConfig::default(), None).unwrap();
        let (lo, hi) = plain
            .pixels()
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        let mut bins = [0usize; 8];
        for &v in plain.pixels() {
            bins[(((v - lo) / (hi - lo) * 8.0) as usize).min(7)] += 1;
        }
        assert!(
            bins.iter().any(|&b| (b as f64 - 128.0).abs() > 40.0),
            "{bins:?}"
        );
    }

    #[test]
    fn quantization_gives_k_levels_with_unit_variance() {
        let frame = image(64, 64, pattern);
        for k in [2u32, 5, 16] {
            let config = ImageryConfig {
                quantization_levels: Some(k),
                ..ImageryConfig::default()
            };
            let cs = structural_image(&frame, config, None).unwrap();
            let mut levels: Vec<f32> = cs.pixels().to_vec();
            levels.sort_by(f32::total_cmp);
            levels.dedup();
            assert_eq!(levels.len(), k as usize);
            let (mean, std) = mean_and_std(cs.pixels());
            assert!(mean.abs() < 1e-5 && (std - 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn a_constant_frame_is_flat_terrain() {
        for value in [0.0, 0.5, 1000.0] {
            let frame = image(50, 40, |_, _| value);
            for config in [ImageryConfig::default(), raw_config(16)] {
                let err = structural_image(&frame, config, None).unwrap_err();
                assert!(matches!(err, Error::FlatTerrain { .. }), "{err}");
                let view = ViewGeometry::level(33.0, 100.0, 60.0);
                let err = structural_image(&frame, config, Some(&view)).unwrap_err();
                assert!(matches!(err, Error::FlatTerrain { .. }), "{err}");
            }
        }
        // One grey level of 8-bit data is not flat.
        let frame = image(50, 40, |x, _| if x < 25 { 0.5 } else { 0.5 + 1.0 / 255.0 });
        assert!(structural_image(&frame, ImageryConfig::default(), None).is_ok());
    }
}
