//! Representations of the structural image (docs/design.md §10): what the
//! N×N image C_s holds.
//!
//! - **Brightness** (the paper's): the z-scored grey level.
//! - **Orientation**: local structure, which survives a change of band,
//!   season or light where brightness does not (vegetation is dark in the
//!   visible and bright in near-infrared, but its edges stay): the
//!   doubled-angle pair r·cos 2φ, r·sin 2φ (r = √|∇I|, φ the gradient
//!   direction; doubling makes the pair blind to the sign of the contrast,
//!   the square root less dependent on its strength), computed at two
//!   samples per structural pixel, smoothed by a 3×3 binomial filter and
//!   averaged over each structural pixel ([`orientation_channels`]), then
//!   divided by the local magnitude plus a constant ([`normalize_pair`]).
//!   It is the first circular harmonic of a CFOG-like orientation
//!   histogram (Ye et al., IEEE TGRS 2019, doi:10.1109/TGRS.2019.2924684),
//!   normalised per pixel as CFOG's is; a rotation by θ rotates the pair
//!   by 2θ. The image keeps three channels, the first (once r itself)
//!   zero: another band changes an edge's strength more than its
//!   direction, and r cost the near-infrared frames what the pair found.
//!
//! A multi-channel structural image is one [`GrayImage`] with the channels
//! stacked vertically (width M, height M·channels).

use serde::{Deserialize, Serialize};

use super::patch::orientation_channels;
use super::raster::GrayImage;
use super::scale::halve;
use crate::error::Result;

/// What a structural image represents.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Representation {
    /// The z-scored grey level (one channel).
    #[default]
    Brightness,
    /// The doubled-angle orientation pair, contrast-normalised (three
    /// channels, the first zero).
    Orientation,
}

impl Representation {
    /// Both, in order.
    pub const ALL: [Representation; 2] = [Representation::Brightness, Representation::Orientation];

    /// Channels of the structural image.
    pub fn channels(self) -> usize {
        match self {
            Representation::Brightness => 1,
            Representation::Orientation => 3,
        }
    }

    /// Code on the command line and in files: `brightness`, `orientation`.
    pub fn code(self) -> &'static str {
        match self {
            Representation::Brightness => "brightness",
            Representation::Orientation => "orientation",
        }
    }
}

impl std::str::FromStr for Representation {
    type Err = crate::error::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "brightness" | "b" => Ok(Representation::Brightness),
            "orientation" | "o" => Ok(Representation::Orientation),
            _ => Err(crate::error::Error::invalid(
                "representation",
                s,
                "expected brightness or orientation",
            )),
        }
    }
}

/// The orientation structural image of a region seen at two samples per
/// structural pixel (`twice`, side 2M): the three channels of
/// [`orientation_channels`], 2×2 block means, stacked (M × 3M), then
/// [`normalize_pair`].
pub fn orientation_image(twice: &GrayImage) -> Result<GrayImage> {
    let (w, h) = (twice.width() / 2, twice.height() / 2);
    let mut out = Vec::with_capacity(3 * w * h);
    for ch in orientation_channels(twice) {
        out.extend_from_slice(halve(&ch).pixels());
    }
    normalize_pair(&mut out, w * h);
    GrayImage::new(w, 3 * h, out)
}

/// δ of [`normalize_pair`] in units of the image's mean magnitude.
///
/// Measured (500 trials, seed 1, AM-O's top-1; docs/recognition.md,
/// "Near-infrared frames against a visible grey, and the orientation pair
/// normalised"): δ = 0.25, 1, 2, 4 mean magnitudes gave
/// near-infrared frames on the 1 m Rotterdam visible grey 89.8, 89.2, 88.2,
/// 87.0 % (80.0 % with r kept as a channel) and red frames on the
/// panchromatic base 98.4, 99.2, 99.4, 99.8 % (99.6 %): a small δ
/// amplifies the direction of faint texture, which another band does not
/// keep.
pub const PAIR_DELTA: f32 = 4.0;

/// Contrast normalisation of a stacked orientation image `v` (three
/// channels of `nn` values: r, r·cos 2φ, r·sin 2φ): the pair divided by
/// r + δ at each pixel, δ = [`PAIR_DELTA`] × the mean of r over the image
/// (strong edges compressed, faint ones kept in proportion, a change of
/// contrast over the whole image undone), and the first channel set to 0.
/// An image without gradient is left flat.
pub fn normalize_pair(v: &mut [f32], nn: usize) {
    if nn == 0 || v.len() < 3 * nn {
        return;
    }
    let (m, pair) = v.split_at_mut(nn);
    let mean = m.iter().sum::<f32>() / nn as f32;
    let delta = PAIR_DELTA * mean;
    if !(delta > 0.0 && delta.is_finite()) {
        m.fill(0.0);
        return;
    }
    let (c, s) = pair.split_at_mut(nn);
    for ((r, c), s) in m.iter_mut().zip(c.iter_mut()).zip(s.iter_mut()) {
        let k = 1.0 / (*r + delta);
        *c *= k;
        *s *= k;
        *r = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texture(w: usize, h: usize) -> GrayImage {
        let data = (0..h)
            .flat_map(|y| {
                (0..w).map(move |x| {
                    let (x, y) = (x as f32, y as f32);
                    0.5 + 0.3 * (0.7 * x + 0.2 * y).sin() * (0.3 * y).cos() + 0.01 * x
                })
            })
            .collect();
        GrayImage::new(w, h, data).unwrap()
    }

    #[test]
    fn orientation_is_blind_to_the_sign_of_the_contrast() {
        // Vegetation dark in the visible, bright in near-infrared: the
        // negative image has the same edges, so the same orientation image.
        let img = texture(24, 24);
        let neg = GrayImage::new(24, 24, img.pixels().iter().map(|v| 1.0 - v).collect()).unwrap();
        let (a, b) = (
            orientation_image(&img).unwrap(),
            orientation_image(&neg).unwrap(),
        );
        assert_eq!((a.width(), a.height()), (12, 36));
        let worst = a
            .pixels()
            .iter()
            .zip(b.pixels())
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f32, f32::max);
        assert!(worst < 1e-5, "{worst}");
        // Brightness is not: the grey levels of the negative differ.
        assert!(
            img.pixels()
                .iter()
                .zip(neg.pixels())
                .any(|(x, y)| (x - y).abs() > 0.1)
        );
    }

    #[test]
    fn the_channels_grow_as_the_square_root_of_the_contrast() {
        // Twice the contrast: every channel √2 times larger (before the
        // z-score), the angle unchanged.
        let img = texture(20, 20);
        let twice = GrayImage::new(20, 20, img.pixels().iter().map(|v| 2.0 * v).collect()).unwrap();
        let (a, b) = (orientation_channels(&img), orientation_channels(&twice));
        let mut largest = 0.0f32;
        for (ca, cb) in a.iter().zip(&b) {
            for (&x, &y) in ca.pixels().iter().zip(cb.pixels()) {
                assert!(
                    (y - std::f32::consts::SQRT_2 * x).abs() <= 1e-5 * (1.0 + x.abs()),
                    "{x} {y}"
                );
                largest = largest.max(x.abs());
            }
        }
        assert!(largest > 0.1, "{largest}");
    }

    #[test]
    fn the_pair_is_the_block_means_over_the_local_magnitude_plus_delta() {
        let img = texture(16, 16);
        let o = orientation_image(&img).unwrap();
        let ch = orientation_channels(&img);
        let block = |chan: &GrayImage, x: usize, y: usize| {
            (chan.get(2 * x, 2 * y)
                + chan.get(2 * x + 1, 2 * y)
                + chan.get(2 * x, 2 * y + 1)
                + chan.get(2 * x + 1, 2 * y + 1))
                / 4.0
        };
        // δ from the 8×8 block means of r, by its definition.
        let mean = (0..64).map(|k| block(&ch[0], k % 8, k / 8)).sum::<f32>() / 64.0;
        let delta = PAIR_DELTA * mean;
        assert!(delta > 0.0);
        for (y, x) in [(0, 0), (3, 5), (7, 7)] {
            let r = block(&ch[0], x, y);
            assert_eq!(o.get(x, y), 0.0, "the first channel is zero");
            for (c, chan) in ch.iter().enumerate().skip(1) {
                let want = block(chan, x, y) / (r + delta);
                let got = o.get(x, c * 8 + y);
                assert!(
                    (got - want).abs() <= 1e-6 * (1.0 + want.abs()),
                    "{got} {want}"
                );
            }
        }
        // Twice the contrast leaves the pair nearly as it was (r and δ
        // both grow by √2), where the unnormalised pair grows by √2.
        let twice = GrayImage::new(16, 16, img.pixels().iter().map(|v| 2.0 * v).collect()).unwrap();
        let o2 = orientation_image(&twice).unwrap();
        for k in 64..192 {
            let (a, b) = (o.pixels()[k], o2.pixels()[k]);
            assert!((a - b).abs() <= 1e-5 * (1.0 + a.abs()), "{a} {b}");
        }
        // The magnitude channel is non-negative; the pair is bounded by it.
        let m = &ch[0];
        for (i, &v) in m.pixels().iter().enumerate() {
            let (c, s) = (ch[1].pixels()[i], ch[2].pixels()[i]);
            assert!(v >= 0.0 && c.hypot(s) <= v * 1.0001 + 1e-6);
        }
    }
}
