//! Windows of a structural image: the z-scored N×N crops that the reference
//! base stores and the localisation search compares with the query's
//! central working area (§3.5).

use super::raster::GrayImage;

/// Z-scores an N×N crop of `image` at top-left (x0, y0); `None` when flat.
pub fn window(image: &GrayImage, x0: usize, y0: usize, n: usize) -> Option<GrayImage> {
    window_channels(image, 1, x0, y0, n)
}

/// [`window`] of a structural image of `channels` channels stacked
/// vertically (each `image.height() / channels` rows): the N×N crop at
/// (x0, y0) of every channel, stacked (N × N·channels), z-scored over all
/// of them together; `None` when flat.
pub fn window_channels(
    image: &GrayImage,
    channels: usize,
    x0: usize,
    y0: usize,
    n: usize,
) -> Option<GrayImage> {
    let mut vals = crop_channels(image, channels, x0, y0, n);
    let (mean, var) = mean_and_variance(&vals);
    if flat(var) {
        return None;
    }
    let inv = 1.0 / var.sqrt();
    for v in &mut vals {
        *v = ((f64::from(*v) - mean) * inv) as f32;
    }
    GrayImage::new(n, channels.max(1) * n, vals).ok()
}

/// Whether [`window_channels`] of the same arguments is `None` (the crop is
/// flat), without z-scoring it.
pub fn window_is_flat(image: &GrayImage, channels: usize, x0: usize, y0: usize, n: usize) -> bool {
    flat(mean_and_variance(&crop_channels(image, channels, x0, y0, n)).1)
}

/// The N×N crop at (x0, y0) of every channel, stacked.
fn crop_channels(image: &GrayImage, channels: usize, x0: usize, y0: usize, n: usize) -> Vec<f32> {
    let w = image.width();
    let px = image.pixels();
    let side = image.height() / channels.max(1);
    let mut vals = Vec::with_capacity(channels.max(1) * n * n);
    for c in 0..channels.max(1) {
        for y in y0..y0 + n {
            let row = (c * side + y) * w;
            vals.extend_from_slice(&px[row + x0..row + x0 + n]);
        }
    }
    vals
}

/// A crop of variance `var` is flat: σ ≤ 1e-6 (or no samples).
fn flat(var: f64) -> bool {
    var.is_nan() || var.sqrt() <= 1e-6
}

/// The mean and the (population) variance of `v` in f64, two passes of
/// [`lane_sum`]; NaN for an empty slice.
pub(crate) fn mean_and_variance(v: &[f32]) -> (f64, f64) {
    let len = v.len() as f64;
    let mean = lane_sum(v, f64::from) / len;
    let var = lane_sum(v, |x| (f64::from(x) - mean).powi(2)) / len;
    (mean, var)
}

/// Σ f(v_i) in f64 over four lanes (independent chains of additions: a
/// frame z-scores hundreds of windows of 3N², and one chain would wait on
/// every addition), the lanes added pairwise, then the tail.
pub(crate) fn lane_sum(v: &[f32], f: impl Fn(f32) -> f64) -> f64 {
    let mut acc = [0.0f64; 4];
    let mut c = v.chunks_exact(4);
    for x in c.by_ref() {
        for k in 0..4 {
            acc[k] += f(x[k]);
        }
    }
    let tail: f64 = c.remainder().iter().map(|&x| f(x)).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_window_is_the_z_scored_crop_and_a_flat_one_is_none() {
        let image = GrayImage::new(5, 4, (0..20).map(|i| (i * i % 7) as f32).collect()).unwrap();
        let w = window(&image, 1, 1, 3).unwrap();
        assert_eq!((w.width(), w.height()), (3, 3));
        let crop: Vec<f64> = (1..4)
            .flat_map(|y| (1..4).map(move |x| (x, y)))
            .map(|(x, y)| f64::from(image.get(x, y)))
            .collect();
        let mean = crop.iter().sum::<f64>() / 9.0;
        let std = (crop.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 9.0).sqrt();
        for (got, v) in w.pixels().iter().zip(&crop) {
            assert!(
                (f64::from(*got) - (v - mean) / std).abs() < 1e-6,
                "{got} vs {v}"
            );
        }
        let flat = GrayImage::new(4, 4, vec![0.5; 16]).unwrap();
        assert_eq!(window(&flat, 0, 0, 4), None);
        // window_is_flat says so without z-scoring, for one channel and for
        // three stacked (one textured channel is enough for both).
        assert!(window_is_flat(&flat, 1, 0, 0, 4));
        assert!(!window_is_flat(&image, 1, 1, 1, 3));
        let mut three = vec![0.5f32; 4 * 12];
        assert!(window_is_flat(
            &GrayImage::new(4, 12, three.clone()).unwrap(),
            3,
            0,
            0,
            4
        ));
        three[4 * 9 + 1] = 0.7;
        let three = GrayImage::new(4, 12, three).unwrap();
        assert!(!window_is_flat(&three, 3, 0, 0, 4));
        assert!(window_channels(&three, 3, 0, 0, 4).is_some());
    }

    #[test]
    fn mean_and_variance_are_the_naive_ones() {
        for len in [1usize, 3, 4, 9, 3072] {
            let v: Vec<f32> = (0..len)
                .map(|i| ((i * 37 % 101) as f32 - 40.0) * 0.3)
                .collect();
            let n = len as f64;
            let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
            let var = v
                .iter()
                .map(|&x| (f64::from(x) - mean).powi(2))
                .sum::<f64>()
                / n;
            let (m, s2) = mean_and_variance(&v);
            assert!(
                (m - mean).abs() < 1e-12 && (s2 - var).abs() < 1e-10,
                "{len}"
            );
        }
        assert!(mean_and_variance(&[]).0.is_nan());
    }
}
