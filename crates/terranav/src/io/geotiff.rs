//! Reading GeoTIFF maps (the main image, as one grayscale raster) and their
//! georeference, with terranav's TIFF reader ([`crate::io::tiff`]: GDAL's
//! pixels, or an error naming what is not supported).
//!
//! # Georeference
//!
//! Read from the GeoTIFF tags ModelPixelScale (33550), ModelTiepoint (33922)
//! and the GeoKeyDirectory (34735): GTModelTypeGeoKey (1024, projected or
//! geographic), GTRasterTypeGeoKey (1025, PixelIsArea or PixelIsPoint),
//! GeographicTypeGeoKey (2048) and ProjectedCSTypeGeoKey (3072). A file with
//! ModelTransformation (34264) instead of pixel scale and tie point is read
//! when the transformation has no rotation or shear.
//!
//! # Bands and values
//!
//! - 1 band: gray. 2 bands (gray + alpha): the first band. Palette images
//!   are refused; 8-bit CMYK is read as the RGBA GDAL makes of it.
//! - 3 or more bands: BT.601 luma of the first three,
//!   `Y = 0.299·b₁ + 0.587·b₂ + 0.114·b₃`, whatever the bands are (for
//!   false-colour or multispectral rasters this is a fixed mix, not luma).
//! - Values are scaled to about [0, 1]: u8 by 255; u16 by 2ᵏ − 1 where k is
//!   the smallest bit depth ≥ 8 that holds the largest value in the file (so
//!   11-bit panchromatic data stored as u16 is divided by 2047, and a full
//!   16-bit raster by 65535); u32 by 2³² − 1; signed integers by the type's
//!   maximum; floats by the largest finite absolute value. The later z-score
//!   normalisation makes the scale irrelevant to the structural signal.
//! - PhotometricInterpretation WhiteIsZero is inverted (v → 1 − v).
//!
//! # Nodata
//!
//! The GDAL_NODATA tag (42113) gives one value for all bands. A pixel is
//! nodata when every band used equals it, or when a sample is NaN; such a
//! pixel gets value 0 in the image and `true` in [`GeoTiff::nodata_mask`].

use std::path::Path;

use crate::error::{Error, Result};
use crate::imagery::GrayImage;
use crate::io::limits::{self, ImageRole};
use crate::io::tiff::{Band, ColorInterp, Limits, SampleType, Samples, TiffFile, Window};

/// GeoKey ids used here.
const GT_MODEL_TYPE: u16 = 1024;
const GT_RASTER_TYPE: u16 = 1025;
const GEOGRAPHIC_TYPE: u16 = 2048;
const PROJECTED_CS_TYPE: u16 = 3072;

/// A decoded GeoTIFF (or plain TIFF) raster.
#[derive(Clone, Debug)]
pub struct GeoTiff {
    /// The grayscale raster, values scaled as described in the module doc.
    pub image: GrayImage,
    /// Row-major, `true` where the pixel is nodata; `None` when the file has
    /// no nodata value or no pixel equals it.
    pub nodata_mask: Option<Vec<bool>>,
    /// Number of bands (samples per pixel) in the file.
    pub bands: usize,
    /// Bits per sample in the file.
    pub bits_per_sample: u8,
    /// The divisor that scaled the raw values to the image's values.
    pub value_scale: f64,
    /// The georeference, if the file has one.
    pub georeference: Option<GeoReference>,
}

/// Model type from GTModelTypeGeoKey.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelType {
    /// Projected CRS (1): model coordinates in the projection's units.
    Projected,
    /// Geographic CRS (2): model coordinates are longitude, latitude in
    /// degrees.
    Geographic,
    /// Geocentric (3) or missing/unknown.
    Other(u16),
}

/// Where the tie point sits on a pixel (GTRasterTypeGeoKey).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RasterType {
    /// PixelIsArea (1, the default): raster (0, 0) is the outer corner of the
    /// top-left pixel.
    PixelIsArea,
    /// PixelIsPoint (2): raster (0, 0) is the centre of the top-left pixel.
    PixelIsPoint,
}

/// The georeference of a north-up GeoTIFF: an axis-aligned affine map from
/// raster to model (CRS) coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct GeoReference {
    /// Model type (projected or geographic).
    pub model_type: ModelType,
    /// EPSG code of the CRS (ProjectedCSTypeGeoKey for projected,
    /// GeographicTypeGeoKey for geographic), if given and not user-defined.
    pub epsg: Option<u16>,
    /// Raster type of the tie point.
    pub raster_type: RasterType,
    /// Model X of the centre of pixel (0, 0) (column 0, row 0), CRS units.
    pub x0: f64,
    /// Model Y of the centre of pixel (0, 0), CRS units.
    pub y0: f64,
    /// Model X per column (> 0), CRS units.
    pub scale_x: f64,
    /// Model Y per row going down (> 0; Y decreases downwards), CRS units.
    pub scale_y: f64,
}

fn geo_err(path: &Path, message: impl Into<String>) -> Error {
    Error::GeoTiff {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Reads the main image of a TIFF file (see [`crate::io::tiff`]): pixels (as
/// gray), nodata mask and georeference, within the map pixel budget.
///
/// # Errors
/// [`Error::Io`] when the file cannot be opened; [`Error::GeoTiff`] when it is
/// not a well-formed TIFF or has inconsistent GeoTIFF tags;
/// [`Error::TiffUnsupported`] for a layout the reader refuses, or a palette
/// or CMYK image, or a rotated georeference; [`Error::TiffLimit`] for a map
/// over the reader's limits; [`Error::InputLimit`] over the map pixel
/// budget ([`crate::io::limits::InputLimits::max_map_pixels`]).
pub fn read_geotiff(path: &Path) -> Result<GeoTiff> {
    let tif = TiffFile::open(path)?;
    limits::check_image_size(path, tif.width(), tif.height(), ImageRole::Map)?;
    read_geotiff_with_limits(path, limits::tiff_limits(ImageRole::Map))
}

/// [`read_geotiff`] with chosen limits: the map's pixel count must be within
/// [`Limits::max_samples`].
///
/// # Errors
/// As [`read_geotiff`].
pub fn read_geotiff_with_limits(path: &Path, limits: Limits) -> Result<GeoTiff> {
    // The raw values over `value_scale`: the type's range or the largest
    // value (the percentile stretch is the maps', `Map::open`).
    let options = RasterOptions {
        rule: StretchRule::Max,
        ..RasterOptions::default()
    };
    let mut raster = GeoRaster::open_with_limits(path, &options, limits)?;
    let (w, h) = (raster.width(), raster.height());
    let n = w * h;
    if n as u64 > limits.max_samples {
        return Err(Error::TiffLimit {
            path: path.to_path_buf(),
            what: format!("the map's pixel count ({w}×{h})"),
            value: n as u64,
            limit: limits.max_samples,
            name: "Limits::max_samples".into(),
        });
    }
    let chunk = raster.chunk_rows();
    let mut data = Vec::with_capacity(n);
    let mut mask: Option<Vec<bool>> = None;
    for y0 in (0..h).step_by(chunk) {
        let rows = chunk.min(h - y0);
        let block = raster.read(Window::new(0, y0 as u32, w as u32, rows as u32))?;
        if let Some(m) = &block.nodata {
            let all = mask.get_or_insert_with(|| vec![false; n]);
            all[y0 * w..y0 * w + m.len()].copy_from_slice(m);
        }
        data.extend_from_slice(&block.values);
    }
    let image = GrayImage::new(w, h, data)?;
    Ok(GeoTiff {
        image,
        nodata_mask: mask,
        bands: raster.tif.band_count(),
        bits_per_sample: raster.tif.sample_type().bits(),
        value_scale: raster.stretch.high - raster.stretch.low,
        georeference: raster.georeference.clone(),
    })
}

/// How a raster's samples become grey levels:
/// `v = (y − low) / (high − low)`, clipped to [0, 1] when `clip`, where y
/// is the sample of the band used (or the BT.601 luma of the red, green and
/// blue samples).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stretch {
    /// The sample value that becomes 0.
    pub low: f64,
    /// The sample value that becomes 1 (> `low`).
    pub high: f64,
    /// Values outside [low, high] are clipped to [0, 1].
    pub clip: bool,
}

impl Stretch {
    /// `y` → grey level.
    pub fn apply(&self, y: f64) -> f64 {
        let v = (y - self.low) / (self.high - self.low);
        if self.clip { v.clamp(0.0, 1.0) } else { v }
    }

    /// Checks that the range is finite and not empty.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `stretch`.
    pub fn validate(&self) -> Result<()> {
        if self.low.is_finite() && self.high.is_finite() && self.high > self.low {
            Ok(())
        } else {
            Err(Error::invalid(
                "stretch",
                format!("{}..{}", self.low, self.high),
                "needs finite values with high > low",
            ))
        }
    }
}

/// Which samples of a pixel make its grey level.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BandUse {
    /// One band (1-based).
    Single(usize),
    /// BT.601 luma of the red, green and blue bands (1-based).
    Luma([usize; 3]),
}

impl BandUse {
    /// The bands read, 1-based.
    pub fn bands(&self) -> Vec<usize> {
        match *self {
            BandUse::Single(b) => vec![b],
            BandUse::Luma(rgb) => rgb.to_vec(),
        }
    }
}

/// How the stretch of a raster is chosen when none is given.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum StretchRule {
    /// More than 8 bits per sample (and floats): from the
    /// [`PERCENTILES`] of the samples, nodata excluded, clipped; 8-bit
    /// samples / 255 (i8 / 127).
    #[default]
    Percentile,
    /// By the type's range or the file's largest value, unclipped (u16 by
    /// 2ᵏ − 1 for the smallest k ≥ 8 that holds the largest value, floats
    /// by the largest |value|, other integers by the type's maximum):
    /// terranav's values before the percentile stretch.
    Max,
}

impl std::str::FromStr for StretchRule {
    type Err = Error;

    fn from_str(s: &str) -> Result<StretchRule> {
        match s.trim().to_ascii_lowercase().as_str() {
            "percentile" | "percentiles" => Ok(StretchRule::Percentile),
            "max" => Ok(StretchRule::Max),
            _ => Err(Error::invalid("stretch", s, "expected percentile or max")),
        }
    }
}

/// The percentiles (in %) of a raster's samples that [`StretchRule::Percentile`]
/// maps to 0 and 1.
pub const PERCENTILES: (f64, f64) = (0.5, 99.5);

/// Largest raster whose every sample goes into the percentiles; a larger
/// one is sampled in a grid of 32 × 32 windows of 32 × 32 px (about a
/// million samples), never read whole.
pub const PERCENTILE_EXACT_PX: usize = 1 << 22;

/// How to read a raster: the band and the stretch (each chosen from the
/// file when `None`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RasterOptions {
    /// The band; `None`: see the module doc (gray, or the luma of red,
    /// green and blue).
    pub band: Option<Band>,
    /// The stretch; `None`: by `rule`.
    pub stretch: Option<Stretch>,
    /// How the stretch is chosen when none is given.
    pub rule: StretchRule,
}

/// Grey levels of a window of a raster, row-major, with the nodata flags
/// (`None` when no pixel of the window is nodata; nodata pixels are 0).
#[derive(Clone, Debug, PartialEq)]
pub struct RasterBlock {
    /// Grey levels.
    pub values: Vec<f32>,
    /// `true` where the pixel is nodata.
    pub nodata: Option<Vec<bool>>,
}

/// A TIFF raster read as grey levels by window, on demand: the band (or
/// luma) chosen, the stretch, the nodata value and the georeference, over
/// [`TiffFile`]'s bounded cache of decoded blocks.
#[derive(Debug)]
pub struct GeoRaster {
    tif: TiffFile,
    band_use: BandUse,
    white_is_zero: bool,
    nodata: Option<f64>,
    stretch: Stretch,
    georeference: Option<GeoReference>,
}

impl GeoRaster {
    /// Opens a TIFF as a raster of grey levels with the default [`Limits`].
    ///
    /// # Errors
    /// As [`GeoRaster::open_with_limits`].
    pub fn open(path: &Path, options: &RasterOptions) -> Result<GeoRaster> {
        GeoRaster::open_with_limits(path, options, Limits::default())
    }

    /// Opens a TIFF (header and IFDs only; a u16 or float file without a
    /// given stretch is scanned once for its largest value).
    ///
    /// # Errors
    /// As [`read_geotiff`]; [`Error::UnknownBand`] for a band selector that
    /// names no band; [`Error::InvalidParameter`] for an empty stretch.
    pub fn open_with_limits(
        path: &Path,
        options: &RasterOptions,
        limits: Limits,
    ) -> Result<GeoRaster> {
        let mut tif = TiffFile::open_with_limits(path, limits)?;
        if tif.photometric() == 3 {
            return Err(Error::TiffUnsupported {
                path: path.to_path_buf(),
                feature: "a palette image (Photometric = 3) as a map".into(),
            });
        }
        let band_use = band_use(&tif, options.band.as_ref())?;
        let white_is_zero = tif.photometric() == 0;
        // NaN samples are always nodata; a NaN nodata value adds nothing.
        let nodata = tif.nodata(1).filter(|v| !v.is_nan());
        let georeference = georeference(&tif, path)?;
        let deep = !matches!(tif.sample_type(), SampleType::U8 | SampleType::I8);
        let given = match options.stretch {
            Some(s) => {
                s.validate()?;
                Some(s)
            }
            None if options.rule == StretchRule::Max || !deep => {
                let chunk = chunk_rows(&tif, tif.band_count());
                Some(Stretch {
                    low: 0.0,
                    high: value_scale(&mut tif, chunk)?,
                    clip: false,
                })
            }
            None => None,
        };
        let mut raster = GeoRaster {
            tif,
            band_use,
            white_is_zero,
            nodata,
            stretch: Stretch {
                low: 0.0,
                high: 1.0,
                clip: false,
            },
            georeference,
        };
        raster.stretch = match given {
            Some(s) => s,
            None => raster.percentile_stretch(PERCENTILES)?,
        };
        Ok(raster)
    }

    /// The stretch from the percentiles `(low, high)` (in %) of the
    /// samples y (nodata excluded): of every pixel of a raster of at most
    /// [`PERCENTILE_EXACT_PX`], else of a 32 × 32 grid of 32 × 32 px
    /// windows spread over it; clipped. A raster whose samples are all
    /// equal gets `low..low + 1`.
    ///
    /// # Errors
    /// The errors of reading; [`Error::GeoTiff`] when every sample read is
    /// nodata.
    pub fn percentile_stretch(&mut self, (low, high): (f64, f64)) -> Result<Stretch> {
        let (w, h) = (self.width(), self.height());
        let mut windows = Vec::new();
        if w * h <= PERCENTILE_EXACT_PX {
            let chunk = self.chunk_rows();
            for y0 in (0..h).step_by(chunk) {
                windows.push(Window::new(
                    0,
                    y0 as u32,
                    w as u32,
                    chunk.min(h - y0) as u32,
                ));
            }
        } else {
            let (g, s) = (32usize, 32usize);
            let (sw, sh) = (s.min(w), s.min(h));
            for j in 0..g {
                for i in 0..g {
                    let x = ((2 * i + 1) * w / (2 * g))
                        .saturating_sub(sw / 2)
                        .min(w - sw);
                    let y = ((2 * j + 1) * h / (2 * g))
                        .saturating_sub(sh / 2)
                        .min(h - sh);
                    windows.push(Window::new(x as u32, y as u32, sw as u32, sh as u32));
                }
            }
        }
        let mut values = Vec::new();
        for win in windows {
            let (y, bad) = self.read_samples(win)?;
            values.extend(y.into_iter().zip(bad).filter(|(_, b)| !b).map(|(v, _)| v));
        }
        if values.is_empty() {
            return Err(geo_err(
                self.path(),
                "every sample read for the stretch is nodata",
            ));
        }
        values.sort_unstable_by(f64::total_cmp);
        let at = |q: f64| values[((values.len() - 1) as f64 * q / 100.0).round() as usize];
        let (mut lo, mut hi) = (at(low), at(high));
        if hi <= lo {
            (lo, hi) = (values[0], values[values.len() - 1]);
        }
        if hi <= lo {
            hi = lo + 1.0;
        }
        Ok(Stretch {
            low: lo,
            high: hi,
            clip: true,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        self.tif.path()
    }

    /// Width, pixels.
    pub fn width(&self) -> usize {
        self.tif.width() as usize
    }

    /// Height, pixels.
    pub fn height(&self) -> usize {
        self.tif.height() as usize
    }

    /// The underlying file.
    pub fn tiff(&self) -> &TiffFile {
        &self.tif
    }

    /// The bands that make a pixel's grey level.
    pub fn band_use(&self) -> BandUse {
        self.band_use
    }

    /// The stretch in use.
    pub fn stretch(&self) -> Stretch {
        self.stretch
    }

    /// The georeference, if the file has one.
    pub fn georeference(&self) -> Option<&GeoReference> {
        self.georeference.as_ref()
    }

    /// Rows per read of the whole width: about 8 MiB of f64 samples.
    pub fn chunk_rows(&self) -> usize {
        chunk_rows(
            &self.tif,
            self.band_use.bands().len().max(self.tif.band_count()),
        )
    }

    /// The grey levels of a window (see [`Stretch`]; WhiteIsZero inverted;
    /// a pixel is nodata when a sample used is NaN or every sample used
    /// equals the nodata value).
    ///
    /// # Errors
    /// The errors of [`TiffFile::read`].
    pub fn read(&mut self, window: Window) -> Result<RasterBlock> {
        let (y, nodata) = self.read_samples(window)?;
        let values = y
            .iter()
            .zip(&nodata)
            .map(|(&y, &bad)| {
                if bad {
                    return 0.0;
                }
                let mut v = self.stretch.apply(y);
                if self.white_is_zero {
                    v = 1.0 - v;
                }
                if v.is_finite() { v as f32 } else { 0.0 }
            })
            .collect();
        Ok(RasterBlock {
            values,
            nodata: nodata.iter().any(|&b| b).then_some(nodata),
        })
    }

    /// The samples y of a window before the stretch (the band's, or the
    /// luma), with the nodata flags.
    ///
    /// # Errors
    /// The errors of [`TiffFile::read`].
    pub fn read_samples(&mut self, window: Window) -> Result<(Vec<f64>, Vec<bool>)> {
        let bands = self.band_use.bands();
        let v = self.tif.read_f64(0, &bands, window)?;
        let nodata = self.nodata;
        let n = v[0].len();
        let mut y = Vec::with_capacity(n);
        let mut bad = Vec::with_capacity(n);
        for p in 0..n {
            let raw: [f64; 3] = if bands.len() == 3 {
                [v[0][p], v[1][p], v[2][p]]
            } else {
                [v[0][p]; 3]
            };
            let is_nodata = raw.iter().any(|v| v.is_nan())
                || nodata.is_some_and(|nd| raw.iter().all(|&v| v == nd));
            bad.push(is_nodata);
            y.push(if bands.len() == 3 {
                0.299 * raw[0] + 0.587 * raw[1] + 0.114 * raw[2]
            } else {
                raw[0]
            });
        }
        Ok((y, bad))
    }
}

/// The bands of the module doc for a selector (or none).
fn band_use(tif: &TiffFile, band: Option<&Band>) -> Result<BandUse> {
    let luma = || {
        let pick = |b: Band| tif.resolve_band(&b).ok();
        match (pick(Band::Red), pick(Band::Green), pick(Band::Blue)) {
            (Some(r), Some(g), Some(b)) => BandUse::Luma([r, g, b]),
            _ => BandUse::Luma([1, 2, 3]),
        }
    };
    let colour = tif.band_count() >= 3;
    Ok(match band {
        None if colour => luma(),
        None => BandUse::Single(1),
        Some(Band::Grey) if colour && tif.resolve_band(&Band::Grey).is_err() => luma(),
        Some(b) => BandUse::Single(tif.resolve_band(b)?),
    })
}

/// Rows per read: about 8 MiB of f64 samples, a whole number of blocks
/// when a block is shorter than that.
fn chunk_rows(tif: &TiffFile, bands: usize) -> usize {
    let w = tif.width() as usize;
    let target = ((8 << 20) / (w * bands.max(1) * 8)).max(1);
    let bh = tif.block_size().1 as usize;
    if bh <= target {
        target / bh * bh
    } else {
        target
    }
}

/// The divisor of the module doc, from the largest sample of all bands for
/// u16 and float rasters.
fn value_scale(tif: &mut TiffFile, chunk: usize) -> Result<f64> {
    let t = tif.sample_type();
    Ok(match t {
        SampleType::U8 => 255.0,
        SampleType::U32 => f64::from(u32::MAX),
        SampleType::U64 => u64::MAX as f64,
        SampleType::I8 => f64::from(i8::MAX),
        SampleType::I16 => f64::from(i16::MAX),
        SampleType::I32 => f64::from(i32::MAX),
        SampleType::I64 => i64::MAX as f64,
        SampleType::U16 | SampleType::F32 | SampleType::F64 => {
            let (w, h) = (tif.width(), tif.height() as usize);
            let all: Vec<usize> = (1..=tif.band_count()).collect();
            let (mut max_u16, mut max_f) = (0u16, 0.0f64);
            for y0 in (0..h).step_by(chunk) {
                let rows = chunk.min(h - y0) as u32;
                for s in tif.read(0, &all, Window::new(0, y0 as u32, w, rows))? {
                    match s {
                        Samples::U16(v) => {
                            max_u16 = max_u16.max(v.iter().copied().max().unwrap_or(0));
                        }
                        other => {
                            max_f = other
                                .to_f64()
                                .iter()
                                .filter(|v| v.is_finite())
                                .fold(max_f, |m, v| m.max(v.abs()));
                        }
                    }
                }
            }
            if t == SampleType::U16 {
                let k = (16 - max_u16.leading_zeros()).max(8);
                ((1u32 << k) - 1) as f64
            } else if max_f > 0.0 {
                max_f
            } else {
                1.0
            }
        }
    })
}

/// The georeference of the module doc from the main image's GeoTIFF tags.
fn georeference(tif: &TiffFile, path: &Path) -> Result<Option<GeoReference>> {
    let g = tif.geo_tags();
    let (scale, tie, transform) = (&g.pixel_scale, &g.tiepoints, &g.transformation);
    if scale.is_none() && tie.is_none() && transform.is_none() {
        return Ok(None);
    }
    let model_type = match g.keys.short(GT_MODEL_TYPE) {
        Some(1) => ModelType::Projected,
        Some(2) => ModelType::Geographic,
        other => ModelType::Other(other.unwrap_or(0)),
    };
    let raster_type = match g.keys.short(GT_RASTER_TYPE) {
        Some(2) => RasterType::PixelIsPoint,
        _ => RasterType::PixelIsArea,
    };
    let epsg = match model_type {
        ModelType::Projected => g.keys.short(PROJECTED_CS_TYPE),
        ModelType::Geographic => g.keys.short(GEOGRAPHIC_TYPE),
        ModelType::Other(_) => None,
    }
    .filter(|&c| c != 0 && c != 32767);

    // Model coordinates of raster point (i, j): X = a + sx·i, Y = b − sy·j.
    let (a, b, sx, sy) = match (scale, tie, transform) {
        (Some(s), Some(t), _) => {
            if s.len() < 2 || t.len() < 6 {
                return Err(geo_err(
                    path,
                    "ModelPixelScale needs 3 values and ModelTiepoint 6",
                ));
            }
            if t.len() > 6 {
                return Err(geo_err(
                    path,
                    format!(
                        "{} tie points: only a single tie point with a pixel scale is supported",
                        t.len() / 6
                    ),
                ));
            }
            (t[3] - t[0] * s[0], t[4] + t[1] * s[1], s[0], s[1])
        }
        (_, _, Some(m)) if m.len() >= 16 => {
            if m[1] != 0.0 || m[4] != 0.0 {
                return Err(Error::TiffUnsupported {
                    path: path.to_path_buf(),
                    feature: "a ModelTransformation with rotation or shear, for a map".into(),
                });
            }
            (m[3], m[7], m[0], -m[5])
        }
        _ => {
            return Err(geo_err(
                path,
                "incomplete georeference: needs ModelPixelScale with ModelTiepoint, or ModelTransformation",
            ));
        }
    };
    if !(sx.is_finite() && sy.is_finite() && sx > 0.0 && sy > 0.0 && a.is_finite() && b.is_finite())
    {
        return Err(geo_err(
            path,
            format!(
                "pixel scale ({sx}, {sy}) must be positive (north-up raster) and the tie point finite"
            ),
        ));
    }
    // Pixel centres: PixelIsArea puts raster (0,0) at the pixel's corner.
    let (x0, y0) = match raster_type {
        RasterType::PixelIsArea => (a + 0.5 * sx, b - 0.5 * sy),
        RasterType::PixelIsPoint => (a, b),
    };
    Ok(Some(GeoReference {
        model_type,
        epsg,
        raster_type,
        x0,
        y0,
        scale_x: sx,
        scale_y: sy,
    }))
}

/// Returns `true` when the file starts with a TIFF or BigTIFF signature.
///
/// # Errors
/// [`Error::Io`] when the file cannot be read.
pub fn is_tiff(path: &Path) -> Result<bool> {
    crate::io::tiff::is_tiff(path)
}

/// The colour interpretation of a raster's bands, for callers that choose
/// bands (see [`crate::io::tiff::Band`]).
pub fn band_colors(path: &Path) -> Result<Vec<ColorInterp>> {
    Ok(TiffFile::open(path)?.color_interps().to_vec())
}
