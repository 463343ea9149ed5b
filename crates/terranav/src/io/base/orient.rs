//! The orientation image of a checkpoint in the base file: its three
//! channels (r = √|∇I|, doubled-angle pair r·cos 2φ, r·sin 2φ;
//! [`orientation_image`]) in 8 bits each, with a per-channel linear scale
//! `value = offset + step · byte` (docs/design.md §10–11).
//!
//! The channels' ranges differ by image (r ≥ 0, the pair within ±r, all in
//! units of the z-scored brightness's gradient), so the scale is per image
//! and channel, over the channel's own range, not a fixed mapping. The step
//! is the smallest power of two with `range ≤ 255 · step` and the offset a
//! multiple of it: the decoded values are then exact in f32, and
//! quantising a decoded image again gives the same values (a built base
//! equals the base read back from its file). That costs at most one bit
//! against a step of range/255: the error is at most step/2 ≤ range/255.
//!
//! [`orientation_image`]: crate::imagery::orientation_image

use crate::imagery::GrayImage;

/// Channels of the orientation image.
const CHANNELS: usize = 3;

/// Bytes of the per-channel scales (offset and step, f32 LE, per channel).
pub(crate) const HEADER_BYTES: usize = 8 * CHANNELS;

/// Bytes of the blob of an orientation image of side `m` (M × 3M).
pub(crate) fn blob_len(m: usize) -> usize {
    HEADER_BYTES + CHANNELS * m * m
}

/// The scale of one channel: (offset, step), both exact in f32.
fn channel_scale(values: &[f32]) -> (f32, f32) {
    let lo = values.iter().copied().fold(f32::INFINITY, f32::min);
    let hi = values.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    if hi <= lo {
        // Constant (or empty): every byte 0, the value the offset.
        return (if lo.is_finite() { lo } else { 0.0 }, 1.0);
    }
    let (lo, hi) = (f64::from(lo), f64::from(hi));
    let needed = (hi - lo) / 255.0;
    // Smallest power of two ≥ needed, not below the smallest normal f32
    // (so step · byte stays exact).
    let mut step = 2f64
        .powi(needed.log2().ceil() as i32)
        .max(f64::from(f32::MIN_POSITIVE));
    while step < needed {
        step *= 2.0;
    }
    while step / 2.0 >= needed && step / 2.0 >= f64::from(f32::MIN_POSITIVE) {
        step /= 2.0;
    }
    let mut offset = (lo / step).floor() * step;
    while (hi - offset) / step > 255.0 {
        step *= 2.0;
        offset = (lo / step).floor() * step;
    }
    (offset as f32, step as f32)
}

/// The value of `byte` under (offset, step): the decoding used everywhere.
fn decode(offset: f32, step: f32, byte: u8) -> f32 {
    offset + step * f32::from(byte)
}

/// The blob of an orientation image (M × 3M, the channels stacked): the
/// three (offset, step) pairs, then one byte per pixel in image order.
///
/// # Errors
/// A message when the height is not three times the width (the values of
/// a [`GrayImage`] are finite).
pub(crate) fn to_blob(image: &GrayImage) -> std::result::Result<Vec<u8>, String> {
    let (w, h) = (image.width(), image.height());
    if h != CHANNELS * w {
        return Err(format!("{w}×{h}, expected M × 3M"));
    }
    let mut out = Vec::with_capacity(blob_len(w));
    let channels: Vec<&[f32]> = image.pixels().chunks(w * w).collect();
    let scales: Vec<(f32, f32)> = channels.iter().map(|c| channel_scale(c)).collect();
    for &(offset, step) in &scales {
        out.extend_from_slice(&offset.to_le_bytes());
        out.extend_from_slice(&step.to_le_bytes());
    }
    for (values, &(offset, step)) in channels.iter().zip(&scales) {
        out.extend(values.iter().map(|&v| {
            ((f64::from(v) - f64::from(offset)) / f64::from(step))
                .round()
                .clamp(0.0, 255.0) as u8
        }));
    }
    Ok(out)
}

/// Decodes the blob of an orientation image of side `m`.
///
/// # Errors
/// A message (for [`crate::Error::BaseCorrupt`]) when the length is not
/// [`blob_len`]`(m)` or a scale is not finite and positive.
pub(crate) fn from_blob(blob: &[u8], m: usize) -> std::result::Result<GrayImage, String> {
    if blob.len() != blob_len(m) {
        return Err(format!(
            "{} bytes, expected {} ({HEADER_BYTES} + 3·{m}²)",
            blob.len(),
            blob_len(m)
        ));
    }
    let f = |i: usize| f32::from_le_bytes([blob[i], blob[i + 1], blob[i + 2], blob[i + 3]]);
    let mut px = Vec::with_capacity(CHANNELS * m * m);
    for (c, bytes) in blob[HEADER_BYTES..].chunks(m * m).enumerate() {
        let (offset, step) = (f(8 * c), f(8 * c + 4));
        if !(offset.is_finite() && step.is_finite() && step > 0.0) {
            return Err(format!("channel {c}: scale offset {offset}, step {step}"));
        }
        let value: [f32; 256] = std::array::from_fn(|b| decode(offset, step, b as u8));
        px.extend(bytes.iter().map(|&b| value[usize::from(b)]));
    }
    GrayImage::new(m, CHANNELS * m, px).map_err(|e| e.to_string())
}

/// The image as the base file gives it back (quantised and decoded); the
/// image itself when it cannot be quantised (then writing it fails).
pub(crate) fn snap(image: GrayImage) -> GrayImage {
    match to_blob(&image).and_then(|b| from_blob(&b, image.width())) {
        Ok(back) => back,
        Err(_) => image,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An orientation-like image: m ≥ 0, the pair within ±m.
    fn image(m: usize, gain: f32) -> GrayImage {
        let n = m * m;
        let mag: Vec<f32> = (0..n)
            .map(|i| gain * (1.1 + ((i * 37 % 101) as f32 / 13.0).sin()))
            .collect();
        let mut px = mag.clone();
        px.extend(
            mag.iter()
                .enumerate()
                .map(|(i, v)| v * (i as f32 / 7.0).cos()),
        );
        px.extend(
            mag.iter()
                .enumerate()
                .map(|(i, v)| v * (i as f32 / 7.0).sin()),
        );
        GrayImage::new(m, 3 * m, px).unwrap()
    }

    #[test]
    fn the_error_is_at_most_a_255th_of_each_channels_range() {
        for gain in [1e-3f32, 0.37, 1.0, 41.0] {
            let img = image(20, gain);
            let blob = to_blob(&img).unwrap();
            assert_eq!(blob.len(), blob_len(20));
            let back = from_blob(&blob, 20).unwrap();
            for (a, b) in img.pixels().chunks(400).zip(back.pixels().chunks(400)) {
                let lo = a.iter().copied().fold(f32::INFINITY, f32::min);
                let hi = a.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                let worst = a
                    .iter()
                    .zip(b)
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0f32, f32::max);
                assert!(worst > 0.0 && worst <= (hi - lo) / 255.0, "{gain}: {worst}");
            }
        }
    }

    #[test]
    fn quantising_a_decoded_image_gives_the_same_values() {
        for gain in [1e-3f32, 0.37, 1.0, 41.0] {
            let once = snap(image(16, gain));
            assert_eq!(snap(once.clone()), once, "{gain}");
        }
        // A constant channel, and values away from zero.
        let mut px = vec![2.5f32; 64];
        px.extend((0..128).map(|i| 1000.0 + i as f32 * 0.01));
        let img = GrayImage::new(8, 24, px).unwrap();
        let once = snap(img);
        assert!(once.pixels()[..64].iter().all(|&v| v == 2.5));
        assert_eq!(snap(once.clone()), once);
    }

    #[test]
    fn bad_blobs_and_images_are_refused() {
        let blob = to_blob(&image(8, 1.0)).unwrap();
        assert!(from_blob(&blob[1..], 8).is_err());
        assert!(from_blob(&blob, 9).is_err());
        let mut bad = blob.clone();
        bad[4..8].copy_from_slice(&0.0f32.to_le_bytes());
        assert!(from_blob(&bad, 8).unwrap_err().contains("channel 0"));
        bad[4..8].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(from_blob(&bad, 8).is_err());
        assert!(to_blob(&GrayImage::new(8, 8, vec![0.0; 64]).unwrap()).is_err());
    }
}
