//! Where a map's pixels are: in memory (PNG/JPEG, or an image given), or in
//! a TIFF read by window on demand through its bounded block cache.

use std::sync::{Arc, Mutex};

use super::Map;
use crate::error::{Error, Result};
use crate::imagery::GrayImage;
use crate::io::geotiff::{BandUse, GeoRaster, Stretch};
use crate::io::tiff::Window;

/// A map's raster.
#[derive(Clone, Debug)]
pub(super) enum Raster {
    /// Decoded into memory: grey levels and nodata mask.
    Memory(Arc<(GrayImage, Option<Vec<bool>>)>),
    /// A TIFF read by window (shared by the clones of a map).
    Tiff(Arc<Mutex<GeoRaster>>),
}

impl Raster {
    pub(super) fn memory(image: GrayImage, mask: Option<Vec<bool>>) -> Raster {
        Raster::Memory(Arc::new((image, mask)))
    }

    pub(super) fn tiff(raster: GeoRaster) -> Raster {
        Raster::Tiff(Arc::new(Mutex::new(raster)))
    }
}

/// A rectangle of a map's pixels: columns `x0..x0 + width`, rows
/// `y0..y0 + height`, grey levels row-major and the nodata flags (`None`
/// when no pixel of it is nodata; nodata pixels have value 0).
#[derive(Clone, Debug, PartialEq)]
pub struct MapBlock {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Grey levels.
    pub values: Vec<f32>,
    /// `true` where the pixel is nodata.
    pub nodata: Option<Vec<bool>>,
}

/// A borrowed rectangle of pixels addressed in map coordinates.
pub(crate) struct PixelView<'a> {
    x0: usize,
    y0: usize,
    stride: usize,
    values: &'a [f32],
    nodata: Option<&'a [bool]>,
}

impl PixelView<'_> {
    /// Value and nodata flag of map pixel (`col`, `row`), which must lie in
    /// the view.
    #[inline]
    pub(crate) fn at(&self, col: usize, row: usize) -> (f32, bool) {
        let k = (row - self.y0) * self.stride + (col - self.x0);
        (self.values[k], self.nodata.is_some_and(|m| m[k]))
    }
}

impl Map {
    /// Calls `f` with a view of the pixels of columns `c0..=c1`, rows
    /// `r0..=r1` (clamped to the map): the memory raster itself, or that
    /// window read from the TIFF.
    ///
    /// # Errors
    /// The errors of reading the window ([`GeoRaster::read`]).
    pub(crate) fn with_view<T>(
        &self,
        (c0, r0, c1, r1): (usize, usize, usize, usize),
        f: impl FnOnce(&PixelView<'_>) -> T,
    ) -> Result<T> {
        match &self.raster {
            Raster::Memory(m) => {
                let (image, mask) = &**m;
                Ok(f(&PixelView {
                    x0: 0,
                    y0: 0,
                    stride: image.width(),
                    values: image.pixels(),
                    nodata: mask.as_deref(),
                }))
            }
            Raster::Tiff(_) => {
                let c1 = c1.min(self.width - 1);
                let r1 = r1.min(self.height - 1);
                let (c0, r0) = (c0.min(c1), r0.min(r1));
                let block = self.read_window(c0, r0, c1 - c0 + 1, r1 - r0 + 1)?;
                Ok(f(&PixelView {
                    x0: block.x0,
                    y0: block.y0,
                    stride: block.width,
                    values: &block.values,
                    nodata: block.nodata.as_deref(),
                }))
            }
        }
    }

    /// Reads a rectangle of pixels. A TIFF map is decoded only under the
    /// rectangle, which must be within the map pixel budget
    /// ([`crate::io::limits::InputLimits::max_map_pixels`]): the map itself
    /// may be larger than memory.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a rectangle that is empty or not
    /// inside the map; [`Error::InputLimit`] for a rectangle over the map
    /// pixel budget; the errors of the TIFF reader ([`GeoRaster::read`]:
    /// limits, damaged blocks).
    pub fn read_window(
        &self,
        x0: usize,
        y0: usize,
        width: usize,
        height: usize,
    ) -> Result<MapBlock> {
        if width == 0
            || height == 0
            || x0.saturating_add(width) > self.width
            || y0.saturating_add(height) > self.height
        {
            return Err(Error::invalid(
                "window",
                format!("({x0}, {y0}, {width}×{height})"),
                format!(
                    "must be a non-empty part of map {} ({}×{} px)",
                    self.path.display(),
                    self.width,
                    self.height
                ),
            ));
        }
        match &self.raster {
            Raster::Memory(m) => {
                let (image, mask) = &**m;
                let w = image.width();
                let mut values = Vec::with_capacity(width * height);
                let mut flags = mask.as_ref().map(|_| Vec::with_capacity(width * height));
                for row in y0..y0 + height {
                    let k = row * w + x0;
                    values.extend_from_slice(&image.pixels()[k..k + width]);
                    if let (Some(f), Some(m)) = (&mut flags, mask) {
                        f.extend_from_slice(&m[k..k + width]);
                    }
                }
                let nodata = flags.filter(|f| f.iter().any(|&b| b));
                Ok(MapBlock {
                    x0,
                    y0,
                    width,
                    height,
                    values,
                    nodata,
                })
            }
            Raster::Tiff(t) => {
                let (w32, h32) = (width as u32, height as u32);
                let role = crate::io::limits::ImageRole::Map;
                crate::io::limits::check_image_size(&self.path, w32, h32, role)?;
                let window = Window::new(x0 as u32, y0 as u32, w32, h32);
                let block = self.lock(t)?.read(window)?;
                Ok(MapBlock {
                    x0,
                    y0,
                    width,
                    height,
                    values: block.values,
                    nodata: block.nodata,
                })
            }
        }
    }

    fn lock<'a>(&self, t: &'a Mutex<GeoRaster>) -> Result<std::sync::MutexGuard<'a, GeoRaster>> {
        t.lock().map_err(|_| Error::GeoTiff {
            path: self.path.clone(),
            message: "the map's reader was poisoned by a panic".into(),
        })
    }

    /// The whole raster in memory (for small maps: plots, tests).
    ///
    /// # Errors
    /// As [`Map::read_window`] (a TIFF map over the map pixel budget is
    /// refused with [`Error::InputLimit`]).
    pub fn to_image(&self) -> Result<GrayImage> {
        if let Raster::Memory(m) = &self.raster {
            return Ok(m.0.clone());
        }
        let b = self.read_window(0, 0, self.width, self.height)?;
        GrayImage::new(b.width, b.height, b.values)
    }

    /// `true` when pixel (`col`, `row`) is nodata.
    ///
    /// # Errors
    /// As [`Map::read_window`] (a pixel outside the map is
    /// [`Error::InvalidParameter`]).
    pub fn is_nodata(&self, col: usize, row: usize) -> Result<bool> {
        Ok(self.read_window(col, row, 1, 1)?.nodata.is_some())
    }

    /// The stretch that makes the grey levels of a TIFF map of more than 8
    /// bits per sample (`None` for an 8-bit TIFF, a PNG/JPEG or an
    /// in-memory map, whose values are / 255 or given): what a base keeps
    /// so that frames of more than 8 bits are read the same way, while
    /// frames for an 8-bit map keep their own scaling.
    pub fn stretch(&self) -> Option<Stretch> {
        match &self.raster {
            Raster::Memory(_) => None,
            Raster::Tiff(t) => t
                .lock()
                .ok()
                .filter(|r| r.tiff().sample_type().bits() > 8)
                .map(|r| r.stretch()),
        }
    }

    /// The bands that make a TIFF map's grey levels (`None` for other maps).
    pub fn band_use(&self) -> Option<BandUse> {
        match &self.raster {
            Raster::Memory(_) => None,
            Raster::Tiff(t) => t.lock().ok().map(|r| r.band_use()),
        }
    }

    /// A point-sampled overview of the map at most `max_side` pixels on its
    /// longer side: every k-th pixel (k = ⌈longer side / max_side⌉), rows
    /// read one at a time so a map larger than memory is never held whole.
    /// Returns the image and k. Nodata pixels are 0.
    ///
    /// # Errors
    /// As [`Map::read_window`]; [`Error::InvalidParameter`] for
    /// `max_side` 0.
    pub fn preview(&self, max_side: usize) -> Result<(GrayImage, usize)> {
        if max_side == 0 {
            return Err(Error::invalid("max_side", 0, "must be ≥ 1"));
        }
        let k = self.width.max(self.height).div_ceil(max_side).max(1);
        let (pw, ph) = (self.width.div_ceil(k), self.height.div_ceil(k));
        let mut out = Vec::with_capacity(pw * ph);
        for row in (0..self.height).step_by(k) {
            let line = self.read_window(0, row, self.width, 1)?;
            out.extend(line.values.iter().step_by(k));
        }
        Ok((GrayImage::new(pw, ph, out)?, k))
    }
}
