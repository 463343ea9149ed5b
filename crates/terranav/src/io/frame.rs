//! Reading camera frames and images from PNG, JPEG and TIFF files.
//!
//! Supported (by the `image` crate): PNG and JPEG of any bit depth; TIFF with
//! 8- or 16-bit gray, gray + alpha, RGB, RGBA or CMYK samples (including
//! 11-bit panchromatic data stored in 16 bits), 32-bit float RGB/RGBA,
//! compressed (deflate, LZW, PackBits) and tiled. A 3-band TIFF is read as
//! RGB (a false-colour composite goes through the BT.601 weights like any
//! other). Not supported, reported as [`crate::Error::ImageDecode`]: TIFF
//! with more than four bands or with single-channel float samples.

use std::io::Cursor;
use std::path::Path;

use image::error::{DecodingError, ImageFormatHint};
use image::{DynamicImage, ImageError, ImageReader};

use crate::error::{Error, Result};
use crate::imagery::{GrayImage, grayscale};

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
/// Decoding runs with the `image` crate's default memory limits, so a file
/// whose header claims a huge size is refused rather than allocated. A panic
/// inside a decoder on a malformed file is caught and reported as a decoding
/// error: the library does not panic on user data.
///
/// # Errors
/// [`crate::Error::Io`] when the file cannot be read,
/// [`crate::Error::ImageDecode`] when it is not a decodable image,
/// [`crate::Error::EmptyImage`] for a 0×0 image.
pub fn read_image(path: &Path) -> Result<DynamicImage> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let decoded = std::panic::catch_unwind(|| {
        ImageReader::new(Cursor::new(bytes.as_slice()))
            .with_guessed_format()
            .map_err(ImageError::IoError)?
            .decode()
    })
    .unwrap_or_else(|_| {
        Err(ImageError::Decoding(DecodingError::new(
            ImageFormatHint::Unknown,
            "the decoder panicked on this file",
        )))
    });
    let image = decoded.map_err(|source| Error::ImageDecode {
        path: path.to_path_buf(),
        source,
    })?;
    if image.width() == 0 || image.height() == 0 {
        return Err(Error::EmptyImage {
            width: image.width() as usize,
            height: image.height() as usize,
        });
    }
    Ok(image)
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
