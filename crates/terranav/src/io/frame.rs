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
use crate::io::limits::{self, ImageRole};
use crate::io::tiff::{SampleType, Samples, TiffFile, Window};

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
