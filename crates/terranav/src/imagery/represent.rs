//! Representations of the structural image (docs/design.md §10): what the
//! N×N image C_s holds.
//!
//! - **Brightness** (the paper's): the z-scored grey level.
//! - **Orientation**: local structure, which survives a change of band,
//!   season or light where brightness does not (vegetation is dark in the
//!   visible and bright in near-infrared, but its edges stay): three
//!   channels — the square root of the gradient magnitude r = √|∇I| and
//!   the doubled-angle pair r·cos 2φ, r·sin 2φ (φ the gradient direction;
//!   doubling makes the pair blind to the sign of the contrast, the square
//!   root less dependent on its strength) — computed at two samples per
//!   structural pixel, smoothed by a 3×3 binomial filter and averaged over
//!   each structural pixel ([`orientation_channels`]). It is the first
//!   circular harmonic of a CFOG-like orientation histogram (Ye et al.,
//!   IEEE TGRS 2019, doi:10.1109/TGRS.2019.2924684); a rotation by θ
//!   rotates the pair by 2θ.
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
    /// Compressed gradient magnitude and doubled-angle orientation (three
    /// channels).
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
/// [`orientation_channels`], 2×2 block means, stacked (M × 3M).
pub fn orientation_image(twice: &GrayImage) -> Result<GrayImage> {
    let (w, h) = (twice.width() / 2, twice.height() / 2);
    let mut out = Vec::with_capacity(3 * w * h);
    for ch in orientation_channels(twice) {
        out.extend_from_slice(halve(&ch).pixels());
    }
    GrayImage::new(w, 3 * h, out)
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
    fn the_channels_are_block_means_of_the_magnitude_and_doubled_angle_pair() {
        let img = texture(16, 16);
        let o = orientation_image(&img).unwrap();
        let ch = orientation_channels(&img);
        for (c, chan) in ch.iter().enumerate() {
            for (y, x) in [(0, 0), (3, 5), (7, 7)] {
                let want = (chan.get(2 * x, 2 * y)
                    + chan.get(2 * x + 1, 2 * y)
                    + chan.get(2 * x, 2 * y + 1)
                    + chan.get(2 * x + 1, 2 * y + 1))
                    / 4.0;
                assert_eq!(o.get(x, c * 8 + y), want);
            }
        }
        // The magnitude channel is non-negative; the pair is bounded by it.
        let m = &ch[0];
        for (i, &v) in m.pixels().iter().enumerate() {
            let (c, s) = (ch[1].pixels()[i], ch[2].pixels()[i]);
            assert!(v >= 0.0 && c.hypot(s) <= v * 1.0001 + 1e-6);
        }
    }
}
