//! Reading camera frames and images from PNG, JPEG and TIFF files.

use std::path::Path;

use crate::error::Result;
use crate::imagery::GrayImage;

/// Reads an image file (PNG, JPEG or TIFF; 8-bit, 16-bit or float) as a
/// BT.601 grayscale frame.
///
/// # Errors
/// [`crate::Error::Io`] when the file cannot be read,
/// [`crate::Error::ImageDecode`] when it is not a decodable image (naming the
/// file), [`crate::Error::EmptyImage`] for a 0×0 image.
pub fn read_gray(path: &Path) -> Result<GrayImage> {
    let _ = path;
    unimplemented!("imagery helper")
}
