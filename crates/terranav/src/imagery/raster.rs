//! The rasters the steps work on: [`GrayImage`] (a frame, C_s), and the
//! borrowed views and owned crops through which a step reads only the part
//! of a frame it needs.

use crate::error::{Error, Result};

/// A single-channel raster, row-major, `f32` values (finite).
///
/// Row 0 is the top of the image (north, once corrected); x grows to the
/// right (east).
#[derive(Clone, Debug, PartialEq)]
pub struct GrayImage {
    pub(super) width: usize,
    pub(super) height: usize,
    pub(super) data: Vec<f32>,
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
        // The check without an early exit vectorises (every window of a
        // frame is wrapped here); the position is looked for only on failure.
        if !data.iter().fold(true, |ok, v| ok & v.is_finite()) {
            let i = data.iter().position(|v| !v.is_finite()).unwrap_or(0);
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

/// A borrowed row-major raster with its position in the frame.
#[derive(Clone, Copy)]
pub(super) struct Raster<'a> {
    pub(super) data: &'a [f32],
    pub(super) width: usize,
    pub(super) height: usize,
    /// Column of the frame where this raster starts.
    pub(super) x0: usize,
    /// Row of the frame where this raster starts.
    pub(super) y0: usize,
}

/// An owned crop of a frame.
pub(super) struct Crop {
    data: Vec<f32>,
    width: usize,
    height: usize,
    x0: usize,
    y0: usize,
}

impl Crop {
    pub(super) fn view(&self) -> Raster<'_> {
        Raster {
            data: &self.data,
            width: self.width,
            height: self.height,
            x0: self.x0,
            y0: self.y0,
        }
    }
}

/// Inclusive pixel rectangle `[x_min, x_max] × [y_min, y_max]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct PixelBox {
    pub(super) x_min: usize,
    pub(super) x_max: usize,
    pub(super) y_min: usize,
    pub(super) y_max: usize,
}

impl GrayImage {
    pub(super) fn view(&self) -> Raster<'_> {
        Raster {
            data: &self.data,
            width: self.width,
            height: self.height,
            x0: 0,
            y0: 0,
        }
    }

    /// The rectangle `bbox` grown by `margin` pixels on each side, clipped to
    /// the frame. A filter of radius ≤ `margin` run on the crop (border
    /// replicated) then gives, inside `bbox`, exactly what it gives on the
    /// whole frame.
    pub(super) fn crop_with_margin(&self, bbox: PixelBox, margin: usize) -> Crop {
        let x0 = bbox.x_min.saturating_sub(margin);
        let y0 = bbox.y_min.saturating_sub(margin);
        let x1 = (bbox.x_max + margin).min(self.width - 1);
        let y1 = (bbox.y_max + margin).min(self.height - 1);
        let (width, height) = (x1 - x0 + 1, y1 - y0 + 1);
        let mut data = Vec::with_capacity(width * height);
        for y in y0..=y1 {
            data.extend_from_slice(&self.data[y * self.width + x0..=y * self.width + x1]);
        }
        Crop {
            data,
            width,
            height,
            x0,
            y0,
        }
    }
}
