//! Frame → corrected, normalised, scaled working area C_s(x, y) (paper §3.2).
//!
//! The pipeline, in order: BT.601 grayscale `I(x, y) → C(x, y)`, noise
//! suppression, geometric correction (north-up by heading, a fixed ground
//! sampling distance from altitude and field of view), the informative region
//! ("working area"), scaling to N×N, brightness normalisation and optional
//! quantisation. The result is the input of the linearisation operator
//! ([`crate::signal::Signal::linearize`], eq. 1).
//!
//! Grayscale comes first: luma is a linear function of the sRGB values, so the
//! linear steps (Gaussian blur, resampling) give the same result before or
//! after it, at a third of the cost.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// A single-channel raster, row-major, `f32` values (finite).
///
/// Row 0 is the top of the image (north, once corrected); x grows to the
/// right (east).
#[derive(Clone, Debug, PartialEq)]
pub struct GrayImage {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

impl GrayImage {
    /// Wraps a row-major buffer.
    ///
    /// # Errors
    /// [`Error::EmptyImage`] for a 0-pixel size, [`Error::PixelBufferSize`]
    /// when `data.len() != width * height`, [`Error::NonFinitePixel`] for a NaN
    /// or infinite value.
    pub fn new(width: usize, height: usize, data: Vec<f32>) -> Result<Self> {
        if width == 0 || height == 0 {
            return Err(Error::EmptyImage { width, height });
        }
        if data.len() != width * height {
            return Err(Error::PixelBufferSize {
                width,
                height,
                len: data.len(),
            });
        }
        if let Some(i) = data.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinitePixel {
                x: i % width,
                y: i / width,
                value: data[i],
            });
        }
        Ok(GrayImage {
            width,
            height,
            data,
        })
    }

    /// Width in pixels (never 0).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels (never 0).
    pub fn height(&self) -> usize {
        self.height
    }

    /// The pixel values, row-major.
    pub fn pixels(&self) -> &[f32] {
        &self.data
    }

    /// The value at column `x`, row `y`.
    ///
    /// # Panics
    /// If `x >= width` or `y >= height` (a caller bug).
    pub fn get(&self, x: usize, y: usize) -> f32 {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside {}×{}",
            self.width,
            self.height
        );
        self.data[y * self.width + x]
    }
}

/// How the structural signal of a frame is made: every step of §3.2 and the
/// linearisation of each method. Serialisable, so a reference base records
/// exactly how its signals were made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SignalConfig {
    /// Noise suppression before any resampling.
    pub denoise: Denoise,
    /// Brightness normalisation over the working area.
    pub normalization: Normalization,
    /// Ground sampling distance of the corrected frame, metres per pixel.
    /// `None` keeps the frame's own (only rotation by heading is applied).
    pub gsd_m: Option<f64>,
    /// The informative region: shape and size.
    pub working_area: WorkingArea,
    /// Side N of the scaled working area C_s (N×N). DESIGN.md §2: larger N is
    /// not better; at 64 the pointwise methods lose tolerance to small shifts.
    pub size: usize,
    /// Optional quantisation into K grey levels after normalisation.
    pub quantization_levels: Option<u32>,
    /// Linearisation operator per recognition method.
    pub linearization: crate::method::PerMethod<crate::signal::Linearization>,
}

impl Default for SignalConfig {
    fn default() -> Self {
        SignalConfig {
            denoise: Denoise::default(),
            normalization: Normalization::default(),
            gsd_m: None,
            working_area: WorkingArea::default(),
            size: 32,
            quantization_levels: None,
            linearization: crate::method::PerMethod::from_fn(
                crate::method::Method::default_linearization,
            ),
        }
    }
}

/// Noise suppression (paper §3.2, "noise suppression").
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Denoise {
    /// No filtering.
    None,
    /// Gaussian blur with standard deviation `sigma_px` source pixels.
    Gaussian {
        /// Standard deviation, source pixels (> 0).
        sigma_px: f64,
    },
    /// Median filter over a (2r+1)×(2r+1) window: removes salt-and-pepper
    /// noise, keeps edges.
    Median {
        /// Window radius r, pixels (≥ 1).
        radius_px: usize,
    },
}

impl Default for Denoise {
    fn default() -> Self {
        Denoise::Gaussian { sigma_px: 1.0 }
    }
}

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

/// The informative region: a centred square or disc of the corrected frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorkingArea {
    /// Square or disc.
    pub shape: AreaShape,
    /// Side (square) or diameter (disc) as a fraction of the shorter side of
    /// the corrected frame, in (0, 1].
    pub fraction: f64,
}

impl Default for WorkingArea {
    fn default() -> Self {
        WorkingArea {
            shape: AreaShape::Square,
            fraction: 1.0,
        }
    }
}

/// Shape of the working area.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AreaShape {
    /// Centred square.
    #[default]
    Square,
    /// Centred disc; pixels of C_s outside it are set to the mean (0 after
    /// normalisation) and excluded from it.
    Disc,
}

/// Viewing geometry of one frame, for geometric correction.
///
/// # Units
/// Degrees and metres; heading clockwise from north (the camera's "up" axis
/// points to the heading).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViewGeometry {
    /// Heading of the camera's up axis, degrees clockwise from north.
    pub heading_deg: f64,
    /// Altitude above ground, metres (> 0).
    pub altitude_m: f64,
    /// Horizontal field of view of the camera, degrees (0 < F < 180).
    pub hfov_deg: f64,
    /// Roll, degrees (small; corrected by a homography).
    pub roll_deg: f64,
    /// Pitch, degrees (small; corrected by a homography).
    pub pitch_deg: f64,
}

impl SignalConfig {
    /// Checks every field's range.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        unimplemented!("imagery helper")
    }
}

/// The whole of §3.2 for one frame: grayscale frame → C_s (N×N, normalised).
///
/// `view` enables geometric correction; without it the frame is taken as
/// north-up at its own resolution.
///
/// # Errors
/// Invalid configuration, [`Error::FlatTerrain`] when the working area has
/// no contrast.
pub fn structural_image(
    frame: &GrayImage,
    config: &SignalConfig,
    view: Option<&ViewGeometry>,
) -> Result<GrayImage> {
    let _ = (frame, config, view);
    unimplemented!("imagery helper")
}

/// BT.601 luma of an 8/16-bit or float image, values in [0, 1] (16-bit data
/// scaled by 1/65535; float data kept as is).
///
/// # Errors
/// [`Error::EmptyImage`] for a 0×0 image.
pub fn grayscale(image: &image::DynamicImage) -> Result<GrayImage> {
    let _ = image;
    unimplemented!("imagery helper")
}
