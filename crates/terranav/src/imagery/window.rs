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
    let w = image.width();
    let px = image.pixels();
    let side = image.height() / channels.max(1);
    let mut vals = Vec::with_capacity(channels * n * n);
    for c in 0..channels.max(1) {
        for y in y0..y0 + n {
            let row = (c * side + y) * w;
            vals.extend_from_slice(&px[row + x0..row + x0 + n]);
        }
    }
    let len = vals.len() as f64;
    let mean = vals.iter().map(|&v| f64::from(v)).sum::<f64>() / len;
    let var = vals
        .iter()
        .map(|&v| (f64::from(v) - mean).powi(2))
        .sum::<f64>()
        / len;
    if var.is_nan() || var.sqrt() <= 1e-6 {
        return None;
    }
    let inv = 1.0 / var.sqrt();
    for v in &mut vals {
        *v = ((f64::from(*v) - mean) * inv) as f32;
    }
    GrayImage::new(n, channels.max(1) * n, vals).ok()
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
    }
}
