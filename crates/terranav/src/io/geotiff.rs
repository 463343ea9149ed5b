//! Reading GeoTIFF rasters and their georeference with the pure-Rust `tiff`
//! crate.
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
//! - 1 band: gray. 2 bands (gray + alpha): the first band. YCbCr: Y.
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

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::tags::Tag;

use crate::error::{Error, Result};
use crate::imagery::GrayImage;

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

fn tiff_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::GeoTiff {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn geo_err(path: &Path, message: impl Into<String>) -> Error {
    Error::GeoTiff {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Reads the first image of a TIFF file: pixels (as gray), nodata mask and
/// georeference.
///
/// # Errors
/// [`Error::Io`] when the file cannot be opened; [`Error::GeoTiff`] when it is
/// not a decodable TIFF, has an unsupported layout (palette, rotated
/// georeference) or inconsistent GeoTIFF tags.
pub fn read_geotiff(path: &Path) -> Result<GeoTiff> {
    let file = File::open(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut dec = Decoder::new(BufReader::new(file))
        .map_err(|e| tiff_err(path, e))?
        .with_limits(Limits::unlimited());
    let (w, h) = dec.dimensions().map_err(|e| tiff_err(path, e))?;
    let (width, height) = (w as usize, h as usize);
    let color = dec.colortype().map_err(|e| tiff_err(path, e))?;
    let (bands, bits) = match color {
        tiff::ColorType::Gray(b) => (1, b),
        tiff::ColorType::GrayA(b) => (2, b),
        tiff::ColorType::RGB(b) => (3, b),
        tiff::ColorType::YCbCr(b) => (3, b),
        tiff::ColorType::RGBA(b) => (4, b),
        tiff::ColorType::Multiband {
            bit_depth,
            num_samples,
        } => (num_samples as usize, bit_depth),
        other => {
            return Err(geo_err(path, format!("unsupported colour type {other:?}")));
        }
    };
    let white_is_zero = dec
        .find_tag_unsigned::<u16>(Tag::PhotometricInterpretation)
        .ok()
        .flatten()
        == Some(0);
    let nodata = read_nodata(&mut dec, path)?;
    let georeference = read_georeference(&mut dec, path)?;

    let mut buf = DecodingResult::U8(Vec::new());
    let layout = dec
        .read_image_to_buffer(&mut buf)
        .map_err(|e| tiff_err(path, e))?;
    let samples = match &buf {
        DecodingResult::U8(v) => Samples::new(v, |x| x as f64, 255.0),
        DecodingResult::U16(v) => {
            let max = v.iter().copied().max().unwrap_or(0);
            let k = (16 - max.leading_zeros()).max(8);
            Samples::new(v, |x| x as f64, ((1u32 << k) - 1) as f64)
        }
        DecodingResult::U32(v) => Samples::new(v, |x| x as f64, u32::MAX as f64),
        DecodingResult::U64(v) => Samples::new(v, |x| x as f64, u64::MAX as f64),
        DecodingResult::I8(v) => Samples::new(v, |x| x as f64, i8::MAX as f64),
        DecodingResult::I16(v) => Samples::new(v, |x| x as f64, i16::MAX as f64),
        DecodingResult::I32(v) => Samples::new(v, |x| x as f64, i32::MAX as f64),
        DecodingResult::I64(v) => Samples::new(v, |x| x as f64, i64::MAX as f64),
        DecodingResult::F16(v) => float_samples(v.iter().map(|x| f64::from(x.to_f32()))),
        DecodingResult::F32(v) => float_samples(v.iter().map(|&x| f64::from(x))),
        DecodingResult::F64(v) => float_samples(v.iter().copied()),
    };
    let n = width * height;
    let planar = layout.planes > 1;
    if planar && layout.planes != bands {
        return Err(geo_err(
            path,
            format!("{} planes for {bands} bands", layout.planes),
        ));
    }
    if samples.values.len() < n * bands {
        return Err(geo_err(
            path,
            format!(
                "decoded {} samples, expected {width}×{height}×{bands}",
                samples.values.len()
            ),
        ));
    }
    // YCbCr already carries luma in its first band.
    let ycbcr = matches!(color, tiff::ColorType::YCbCr(_));
    let used = if bands >= 3 && !ycbcr { 3 } else { 1 };
    let at = |p: usize, b: usize| -> f64 {
        if planar {
            samples.values[b * n + p]
        } else {
            samples.values[p * bands + b]
        }
    };
    let mut data = Vec::with_capacity(n);
    let mut mask = vec![false; n];
    let mut any_nodata = false;
    for (p, nodata_here) in mask.iter_mut().enumerate() {
        let raw: [f64; 3] = if used == 3 {
            [at(p, 0), at(p, 1), at(p, 2)]
        } else {
            let v = at(p, 0);
            [v, v, v]
        };
        let is_nodata =
            raw.iter().any(|v| v.is_nan()) || nodata.is_some_and(|nd| raw.iter().all(|&v| v == nd));
        if is_nodata {
            *nodata_here = true;
            any_nodata = true;
            data.push(0.0);
            continue;
        }
        let y = if used == 3 {
            0.299 * raw[0] + 0.587 * raw[1] + 0.114 * raw[2]
        } else {
            raw[0]
        };
        let mut v = y / samples.scale;
        if white_is_zero {
            v = 1.0 - v;
        }
        data.push(if v.is_finite() { v as f32 } else { 0.0 });
    }
    let image = GrayImage::new(width, height, data)?;
    Ok(GeoTiff {
        image,
        nodata_mask: any_nodata.then_some(mask),
        bands,
        bits_per_sample: bits,
        value_scale: samples.scale,
        georeference,
    })
}

/// Decoded samples as f64 with their scale divisor.
struct Samples {
    values: Vec<f64>,
    scale: f64,
}

impl Samples {
    fn new<T: Copy>(v: &[T], f: impl Fn(T) -> f64, scale: f64) -> Self {
        Samples {
            values: v.iter().map(|&x| f(x)).collect(),
            scale,
        }
    }
}

fn float_samples(it: impl Iterator<Item = f64>) -> Samples {
    let values: Vec<f64> = it.collect();
    let max = values
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    Samples {
        values,
        scale: if max > 0.0 { max } else { 1.0 },
    }
}

fn read_nodata<R: std::io::Read + std::io::Seek>(
    dec: &mut Decoder<R>,
    path: &Path,
) -> Result<Option<f64>> {
    let Some(value) = dec
        .find_tag(Tag::GdalNodata)
        .map_err(|e| tiff_err(path, e))?
    else {
        return Ok(None);
    };
    let text = value.into_string().map_err(|e| tiff_err(path, e))?;
    let text = text.trim_matches(char::from(0)).trim();
    if text.is_empty() {
        return Ok(None);
    }
    let v: f64 = match text.to_ascii_lowercase().as_str() {
        "nan" | "-nan" => f64::NAN,
        t => t
            .parse()
            .map_err(|_| geo_err(path, format!("GDAL_NODATA {text:?} is not a number")))?,
    };
    // NaN samples are always nodata; a NaN nodata value adds nothing.
    Ok((!v.is_nan()).then_some(v))
}

fn read_georeference<R: std::io::Read + std::io::Seek>(
    dec: &mut Decoder<R>,
    path: &Path,
) -> Result<Option<GeoReference>> {
    let f64s = |dec: &mut Decoder<R>, tag: Tag| -> Result<Option<Vec<f64>>> {
        match dec.find_tag(tag).map_err(|e| tiff_err(path, e))? {
            None => Ok(None),
            Some(v) => v.into_f64_vec().map(Some).map_err(|e| tiff_err(path, e)),
        }
    };
    let scale = f64s(dec, Tag::ModelPixelScaleTag)?;
    let tie = f64s(dec, Tag::ModelTiepointTag)?;
    let transform = f64s(dec, Tag::ModelTransformationTag)?;
    let keys: Vec<u16> = match dec
        .find_tag(Tag::GeoKeyDirectoryTag)
        .map_err(|e| tiff_err(path, e))?
    {
        None => Vec::new(),
        Some(v) => v.into_u16_vec().map_err(|e| tiff_err(path, e))?,
    };
    if scale.is_none() && tie.is_none() && transform.is_none() {
        return Ok(None);
    }
    let key = |id: u16| -> Option<u16> {
        // Header: version, revision, minor, count; then 4 shorts per key:
        // id, location (0 = value inline), count, value.
        let count = *keys.get(3)? as usize;
        (0..count).find_map(|i| {
            let k = keys.get(4 + 4 * i..8 + 4 * i)?;
            (k[0] == id && k[1] == 0).then_some(k[3])
        })
    };
    let model_type = match key(GT_MODEL_TYPE) {
        Some(1) => ModelType::Projected,
        Some(2) => ModelType::Geographic,
        other => ModelType::Other(other.unwrap_or(0)),
    };
    let raster_type = match key(GT_RASTER_TYPE) {
        Some(2) => RasterType::PixelIsPoint,
        _ => RasterType::PixelIsArea,
    };
    let epsg = match model_type {
        ModelType::Projected => key(PROJECTED_CS_TYPE),
        ModelType::Geographic => key(GEOGRAPHIC_TYPE),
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
                return Err(geo_err(
                    path,
                    "ModelTransformation with rotation or shear is not supported",
                ));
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
pub fn is_tiff(path: &Path) -> Result<bool> {
    use std::io::Read;
    let mut f = File::open(path).map_err(|source| Error::Io {
        path: PathBuf::from(path),
        source,
    })?;
    let mut magic = [0u8; 4];
    let n = f.read(&mut magic).map_err(|source| Error::Io {
        path: PathBuf::from(path),
        source,
    })?;
    Ok(n == 4
        && matches!(
            magic,
            [b'I', b'I', 42, 0] | [b'M', b'M', 0, 42] | [b'I', b'I', 43, 0] | [b'M', b'M', 0, 43]
        ))
}
