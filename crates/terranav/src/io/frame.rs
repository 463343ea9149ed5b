//! Reading camera frames and images from PNG, JPEG and TIFF files.
//!
//! PNG and JPEG (any bit depth) are decoded by the `image` crate; TIFF by
//! terranav's reader ([`crate::io::tiff`]: GDAL's pixels, any layout it
//! supports), its main image taken as:
//!
//! - u8 or u16 samples: 1 band gray, 2 bands gray + alpha, 3 bands RGB,
//!   4 bands RGBA, 5 or more bands the first three as RGB (a false-colour or
//!   multispectral composite goes through the BT.601 weights like any
//!   other); MinIsWhite gray inverted; 8-bit CMYK as the RGBA GDAL makes of
//!   it;
//! - f32 samples: 3 bands RGB, 4 bands RGBA.
//!
//! Other TIFFs (palette, single-band or 5+-band float, signed or 32/64-bit
//! integer samples, f64) are refused as frames with
//! [`crate::Error::TiffUnsupported`] naming the layout: read them as maps
//! ([`crate::io::map::Map`]).

use std::io::Cursor;
use std::path::Path;

use image::DynamicImage;

use crate::error::{Error, Result};
use crate::imagery::{GrayImage, grayscale};
use crate::io::geotiff::{GeoRaster, RasterOptions, Stretch, StretchRule};
use crate::io::limits::{self, ImageRole};
use crate::io::tiff::{Band, ColorInterp, SampleType, Samples, TiffFile, Window};

/// Reads an image file (PNG, JPEG or TIFF; 8-bit, 16-bit or float) as a
/// BT.601 grayscale frame (paper §3.2, `I(x, y) → C(x, y)`; see
/// [`grayscale`] for the scaling of each sample type).
///
/// # Errors
/// [`crate::Error::Io`] when the file cannot be read,
/// [`crate::Error::ImageDecode`] when it is not a decodable image (naming the
/// file), [`crate::Error::EmptyImage`] for a 0×0 image,
/// [`crate::Error::NonFinitePixel`] for a NaN or infinite float sample.
pub fn read_gray(path: &Path) -> Result<GrayImage> {
    grayscale(&read_image(path)?)
}

/// How to read a frame: its band and, for a frame of more than 8 bits per
/// sample, the stretch of its values (a base's, so frames and references
/// are treated the same).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameOptions {
    /// The band: an index, or r, g, b, nir, grey by the file's colour
    /// interpretation; `None`: BT.601 luma of a colour frame.
    pub band: Option<Band>,
    /// Applied to 16-bit and float samples (8-bit frames are always / 255).
    pub stretch: Option<Stretch>,
}

/// [`read_gray`] with a chosen band and stretch ([`FrameOptions`]).
///
/// A TIFF frame is read by [`GeoRaster`] (any band of a multispectral
/// file; its nodata value honoured); a PNG/JPEG frame's bands are gray
/// (+ alpha) or red, green, blue (+ alpha). `grey` of a colour frame is
/// its luma. A frame with nodata pixels (GDAL_NODATA, NaN) is refused:
/// nodata is never terrain.
///
/// # Errors
/// As [`read_gray`]; [`Error::UnknownBand`] for a band the frame does not
/// have; [`Error::InvalidParameter`] (field `frame`) for a frame with
/// nodata pixels.
pub fn read_gray_with(path: &Path, options: &FrameOptions) -> Result<GrayImage> {
    let plain = options.band.is_none() && options.stretch.is_none();
    if crate::io::tiff::is_tiff(path)? {
        let tif = TiffFile::open_with_limits(path, limits::tiff_limits(ImageRole::Frame))?;
        limits::check_image_size(path, tif.width(), tif.height(), ImageRole::Frame)?;
        let deep = tif.sample_type().bits() > 8;
        // A TIFF frame without a nodata value (and no band or stretch) is
        // read as `read_gray` reads it.
        if plain && tif.nodata(1).is_none() {
            return read_gray(path);
        }
        drop(tif);
        let mut raster = GeoRaster::open(
            path,
            &RasterOptions {
                band: options.band.clone(),
                stretch: options.stretch.filter(|_| deep),
                rule: StretchRule::Max,
            },
        )?;
        let (w, h) = (raster.width(), raster.height());
        let block = raster.read(Window::new(0, 0, w as u32, h as u32))?;
        if let Some(m) = &block.nodata {
            let n = m.iter().filter(|&&b| b).count();
            return Err(Error::invalid(
                "frame",
                path.display(),
                format!(
                    "{n} of its {} pixels are nodata (its nodata value or NaN): nodata is never terrain",
                    w * h
                ),
            ));
        }
        return GrayImage::new(w, h, block.values);
    }
    if plain {
        return read_gray(path);
    }
    let image = read_image(path)?;
    let channel = channel_of(&image, options.band.as_ref(), path)?;
    gray_of(&image, channel, options.stretch)
}

/// The stretch for frames of more than 8 bits per sample (TIFF): the
/// [`crate::io::geotiff::PERCENTILES`] of the samples of `band` (or the
/// luma) pooled over up to 16 of `paths`, evenly spread, nodata excluded;
/// `None` when the first frame is not a TIFF of more than 8 bits (8-bit
/// frames are / 255; 16-bit PNGs / 65535).
///
/// # Errors
/// The errors of reading the frames; [`Error::UnknownBand`].
pub fn frames_stretch(paths: &[&Path], band: Option<&Band>) -> Result<Option<Stretch>> {
    let Some(first) = paths.first() else {
        return Ok(None);
    };
    if !crate::io::tiff::is_tiff(first)? || TiffFile::open(first)?.sample_type().bits() <= 8 {
        return Ok(None);
    }
    let step = paths.len().div_ceil(16).max(1);
    let mut values = Vec::new();
    for path in paths.iter().step_by(step) {
        let mut raster = GeoRaster::open(
            path,
            &RasterOptions {
                band: band.cloned(),
                stretch: Some(Stretch {
                    low: 0.0,
                    high: 1.0,
                    clip: false,
                }),
                rule: StretchRule::Max,
            },
        )?;
        let (w, h) = (raster.width() as u32, raster.height() as u32);
        let (y, bad) = raster.read_samples(Window::new(0, 0, w, h))?;
        values.extend(y.into_iter().zip(bad).filter(|(_, b)| !b).map(|(v, _)| v));
    }
    if values.is_empty() {
        return Ok(None);
    }
    values.sort_unstable_by(f64::total_cmp);
    let (lo_pct, hi_pct) = crate::io::geotiff::PERCENTILES;
    let at = |q: f64| values[((values.len() - 1) as f64 * q / 100.0).round() as usize];
    let (low, mut high) = (at(lo_pct), at(hi_pct));
    if high <= low {
        high = low + 1.0;
    }
    Ok(Some(Stretch {
        low,
        high,
        clip: true,
    }))
}

/// The colour interpretation of a decoded image's channels.
fn colors_of(image: &DynamicImage) -> Vec<ColorInterp> {
    use ColorInterp as C;
    match image.color().channel_count() {
        1 => vec![C::Gray],
        2 => vec![C::Gray, C::Alpha],
        3 => vec![C::Red, C::Green, C::Blue],
        _ => vec![C::Red, C::Green, C::Blue, C::Alpha],
    }
}

/// The 0-based channel a band selector names in a decoded PNG/JPEG image,
/// or `None` for the BT.601 luma (no selector, or `grey` of a colour
/// image).
///
/// # Errors
/// [`Error::UnknownBand`] listing the image's channels.
pub(crate) fn channel_of(
    image: &DynamicImage,
    band: Option<&Band>,
    path: &Path,
) -> Result<Option<usize>> {
    let colors = colors_of(image);
    match band {
        None => Ok(None),
        Some(Band::Grey) if colors.len() >= 3 => Ok(None),
        Some(b) => Ok(Some(
            b.resolve(&colors, &vec![None; colors.len()], path)? - 1,
        )),
    }
}

/// Grey levels of one channel (or the luma) of a decoded image: 8-bit
/// samples / 255; 16-bit and float samples through `stretch` (or / 65535
/// and as they are without one).
fn gray_of(
    image: &DynamicImage,
    channel: Option<usize>,
    stretch: Option<Stretch>,
) -> Result<GrayImage> {
    use image::DynamicImage as D;
    let (w, h) = (image.width() as usize, image.height() as usize);
    let k = image.color().channel_count() as usize;
    let pick = |p: &[f64]| match channel {
        Some(c) => p[c],
        None if k >= 3 => 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2],
        None => p[0],
    };
    let (raw, unit): (Vec<f64>, f64) = match image {
        D::ImageLuma8(_) | D::ImageLumaA8(_) | D::ImageRgb8(_) | D::ImageRgba8(_) => (
            image.as_bytes().iter().map(|&v| f64::from(v)).collect(),
            255.0,
        ),
        D::ImageLuma16(b) => (b.as_raw().iter().map(|&v| f64::from(v)).collect(), 65535.0),
        D::ImageLumaA16(b) => (b.as_raw().iter().map(|&v| f64::from(v)).collect(), 65535.0),
        D::ImageRgb16(b) => (b.as_raw().iter().map(|&v| f64::from(v)).collect(), 65535.0),
        D::ImageRgba16(b) => (b.as_raw().iter().map(|&v| f64::from(v)).collect(), 65535.0),
        other => {
            let f = other.to_rgba32f();
            let v: Vec<f64> = f.as_raw().iter().map(|&v| f64::from(v)).collect();
            let channel = channel.map(|c| if k < 3 && c == 1 { 3 } else { c });
            let px: Vec<f32> = v
                .chunks_exact(4)
                .map(|p| {
                    let y = match channel {
                        Some(c) => p[c],
                        None => 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2],
                    };
                    stretch.map_or(y, |s| s.apply(y)) as f32
                })
                .collect();
            return grayscale_checked(w, h, px);
        }
    };
    let eight_bit = unit == 255.0;
    let px: Vec<f32> = raw
        .chunks_exact(k)
        .map(|p| {
            let y = pick(p);
            match stretch {
                Some(s) if !eight_bit => s.apply(y) as f32,
                _ => (y / unit) as f32,
            }
        })
        .collect();
    grayscale_checked(w, h, px)
}

fn grayscale_checked(w: usize, h: usize, px: Vec<f32>) -> Result<GrayImage> {
    if let Some(i) = px.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinitePixel {
            x: i % w.max(1),
            y: i / w.max(1),
            value: px[i],
        });
    }
    GrayImage::new(w, h, px)
}

/// Reads an image file (PNG, JPEG or TIFF) as decoded, with its own sample
/// type and channels: for callers that need the colour (plots, reports) or
/// the raw 16-bit values. The format is recognised from the file's content,
/// not its name.
///
/// The declared width × height (PNG/JPEG header, TIFF IFD) is checked
/// against the frame pixel budget before decoding
/// ([`crate::io::limits::InputLimits::max_frame_pixels`]), and a TIFF is
/// read within the TIFF reader's [`crate::io::tiff::Limits`], so a file
/// whose header claims a huge size is refused rather than allocated. A
/// panic inside a decoder on a malformed file is caught and reported as a
/// decoding error: the library does not panic on user data.
///
/// # Errors
/// [`crate::Error::Io`] when the file cannot be read,
/// [`crate::Error::ImageDecode`] when it is not a decodable PNG/JPEG,
/// [`crate::Error::GeoTiff`], [`crate::Error::TiffUnsupported`] or
/// [`crate::Error::TiffLimit`] for a TIFF the reader refuses,
/// [`crate::Error::InputLimit`] for an image over the frame pixel budget,
/// [`crate::Error::EmptyImage`] for a 0×0 image.
pub fn read_image(path: &Path) -> Result<DynamicImage> {
    if crate::io::tiff::is_tiff(path)? {
        return read_tiff_image(path);
    }
    let image = limits::read_png_jpeg(path, ImageRole::Frame)?;
    if image.width() == 0 || image.height() == 0 {
        return Err(Error::EmptyImage {
            width: image.width() as usize,
            height: image.height() as usize,
        });
    }
    Ok(image)
}

/// A TIFF's main image as a [`DynamicImage`] (see the module doc).
fn read_tiff_image(path: &Path) -> Result<DynamicImage> {
    let mut tif = TiffFile::open_with_limits(path, limits::tiff_limits(ImageRole::Frame))?;
    let (w, h) = (tif.width(), tif.height());
    limits::check_image_size(path, w, h, ImageRole::Frame)?;
    let (n, t, photometric) = (tif.band_count(), tif.sample_type(), tif.photometric());
    let refuse = |what: String| {
        Err(Error::TiffUnsupported {
            path: path.to_path_buf(),
            feature: format!("{what} as a camera frame (read it as a map)"),
        })
    };
    if photometric == 3 {
        return refuse("a palette image".into());
    }
    let channels = match (t, n) {
        (SampleType::U8 | SampleType::U16, 1..=4) => n,
        (SampleType::U8 | SampleType::U16, _) => 3,
        (SampleType::F32, 3 | 4) => n,
        _ => return refuse(format!("a {n}-band {} image", t.name())),
    };
    let bands: Vec<usize> = (1..=channels).collect();
    let planes = tif.read(0, &bands, Window::new(0, 0, w, h))?;
    let invert = photometric == 0 && channels <= 2;
    let bad = |e: &str| Error::GeoTiff {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    macro_rules! interleave {
        ($variant:ident, $max:expr) => {{
            let v: Vec<&Vec<_>> = planes
                .iter()
                .map(|p| match p {
                    Samples::$variant(v) => Ok(v),
                    _ => Err(bad("band types differ")),
                })
                .collect::<Result<_>>()?;
            let mut out = Vec::with_capacity(v[0].len() * v.len());
            for i in 0..v[0].len() {
                for (c, band) in v.iter().enumerate() {
                    out.push(if invert && c == 0 {
                        $max - band[i]
                    } else {
                        band[i]
                    });
                }
            }
            out
        }};
    }
    let image = match t {
        SampleType::U8 => buffer8(w, h, channels, interleave!(U8, u8::MAX)),
        SampleType::U16 => buffer16(w, h, channels, interleave!(U16, u16::MAX)),
        _ => {
            let raw = interleave!(F32, 1.0);
            if channels == 3 {
                image::Rgb32FImage::from_raw(w, h, raw).map(DynamicImage::ImageRgb32F)
            } else {
                image::Rgba32FImage::from_raw(w, h, raw).map(DynamicImage::ImageRgba32F)
            }
        }
    };
    image.ok_or_else(|| bad("decoded buffer does not match the image size"))
}

fn buffer8(w: u32, h: u32, channels: usize, raw: Vec<u8>) -> Option<DynamicImage> {
    match channels {
        1 => image::GrayImage::from_raw(w, h, raw).map(DynamicImage::ImageLuma8),
        2 => image::GrayAlphaImage::from_raw(w, h, raw).map(DynamicImage::ImageLumaA8),
        3 => image::RgbImage::from_raw(w, h, raw).map(DynamicImage::ImageRgb8),
        _ => image::RgbaImage::from_raw(w, h, raw).map(DynamicImage::ImageRgba8),
    }
}

fn buffer16(w: u32, h: u32, channels: usize, raw: Vec<u16>) -> Option<DynamicImage> {
    use image::{ImageBuffer, Luma, LumaA, Rgb, Rgba};
    match channels {
        1 => ImageBuffer::<Luma<u16>, _>::from_raw(w, h, raw).map(DynamicImage::ImageLuma16),
        2 => ImageBuffer::<LumaA<u16>, _>::from_raw(w, h, raw).map(DynamicImage::ImageLumaA16),
        3 => ImageBuffer::<Rgb<u16>, _>::from_raw(w, h, raw).map(DynamicImage::ImageRgb16),
        _ => ImageBuffer::<Rgba<u16>, _>::from_raw(w, h, raw).map(DynamicImage::ImageRgba16),
    }
}

/// Writes `frame` (grey levels in [0, 1], clamped) as an 8-bit grayscale PNG,
/// atomically ([`crate::io::write_atomic`]): the inverse of [`read_gray`] up
/// to 8-bit rounding.
///
/// # Errors
/// [`crate::Error::Io`] when the file cannot be written (no partial file is
/// left).
pub fn write_gray_png(path: &Path, frame: &GrayImage) -> Result<()> {
    let bytes: Vec<u8> = frame
        .pixels()
        .iter()
        .map(|&v| (f64::from(v).clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect();
    let io = |e: String| Error::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    };
    let gray = image::GrayImage::from_raw(frame.width() as u32, frame.height() as u32, bytes)
        .ok_or_else(|| io("frame buffer size".into()))?;
    let mut png = Vec::new();
    gray.write_to(&mut Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| io(e.to_string()))?;
    crate::io::write_atomic(path, &png)
}
