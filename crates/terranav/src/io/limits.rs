//! Bounds on every user file, checked before the allocation they would
//! cause: a guard against decompression bombs and absurd files on an
//! onboard computer with the flight still going.
//!
//! | input | limit ([`InputLimits`]) | default | raised by |
//! | --- | --- | --- | --- |
//! | camera frame (PNG, JPEG, TIFF) | declared width × height, [`InputLimits::max_frame_pixels`] | 100 Mpx | `--max-frame-mpx` |
//! | map read whole (PNG, JPEG; a GeoTIFF's `to_image`), or one window of a GeoTIFF map (read by window on demand, of any size) | declared width × height, [`InputLimits::max_map_pixels`] | 2²⁸ px (16 384²) | `--max-map-mpx` |
//! | route, checkpoint, flight, pose CSV | file size [`InputLimits::max_csv_bytes`], line length [`InputLimits::max_csv_line_bytes`], lines [`InputLimits::max_csv_lines`], fields per line [`InputLimits::max_csv_fields`] | 8 MiB, 8 KiB, 100 000, 16 | — |
//! | scenario and configuration TOML | file size [`InputLimits::max_toml_bytes`] | 1 MiB | — |
//! | reference base | each text value (parameters, profiles) [`InputLimits::max_base_text_bytes`]; each image blob exactly the size its parameters give, and within the file | 1 MiB | — |
//!
//! A PNG or JPEG is probed first: the decoder reads the header (and the
//! metadata chunks before the pixels, within [`IMAGE_HEADER_ALLOC_BYTES`])
//! and the declared size is checked against the budget before the pixel
//! buffer is allocated; the file itself is refused when it is larger than
//! any image within the budget can be ([`max_image_file_bytes`]). A TIFF's
//! size comes from its IFD ([`crate::io::tiff`] has its own
//! [`crate::io::tiff::Limits`] on tags and blocks as well).
//!
//! Every refusal is [`Error::InputLimit`], naming the file, what was
//! declared, the limit and how to raise it.
//!
//! The limits in force are process-wide ([`input_limits`],
//! [`set_input_limits`]): the binary sets them once from its flags, and
//! every reader takes them from there. They start at
//! [`InputLimits::DEFAULT`].

use std::io::{Cursor, Read};
use std::path::Path;
use std::sync::RwLock;

use image::error::{DecodingError, ImageFormatHint};
use image::{DynamicImage, ImageDecoder, ImageError, ImageReader};

use crate::error::{Error, Result};

/// Default [`InputLimits::max_frame_pixels`]: 100 Mpx.
pub const DEFAULT_MAX_FRAME_PIXELS: u64 = 100_000_000;
/// Default [`InputLimits::max_map_pixels`]: 2²⁸ px, a 16 384² map (the TIFF
/// reader's [`crate::io::tiff::Limits::max_samples`]).
pub const DEFAULT_MAX_MAP_PIXELS: u64 = 1 << 28;
/// Default [`InputLimits::max_csv_bytes`]: 8 MiB.
pub const DEFAULT_MAX_CSV_BYTES: u64 = 8 << 20;
/// Default [`InputLimits::max_csv_line_bytes`]: 8 KiB (twice Linux's
/// `PATH_MAX`, for the image paths of a flight CSV).
pub const DEFAULT_MAX_CSV_LINE_BYTES: usize = 8 << 10;
/// Default [`InputLimits::max_csv_lines`]: 100 000 (a 100 000-waypoint
/// route; a flight of 28 h at one frame a second).
pub const DEFAULT_MAX_CSV_LINES: usize = 100_000;
/// Default [`InputLimits::max_csv_fields`]: 16.
pub const DEFAULT_MAX_CSV_FIELDS: usize = 16;
/// Default [`InputLimits::max_toml_bytes`]: 1 MiB.
pub const DEFAULT_MAX_TOML_BYTES: u64 = 1 << 20;
/// Default [`InputLimits::max_base_text_bytes`]: 1 MiB.
pub const DEFAULT_MAX_BASE_TEXT_BYTES: u64 = 1 << 20;
/// Heap a PNG/JPEG decoder may use for the header and the metadata before
/// the pixels (ICC profiles, text chunks), 64 MiB.
pub const IMAGE_HEADER_ALLOC_BYTES: u64 = 64 << 20;
/// Largest decoded size of one pixel of a PNG or JPEG, bytes (RGBA, 16 bits
/// per sample).
pub const MAX_BYTES_PER_PIXEL: u64 = 8;

/// Bounds on user files (see the module doc for what each guards).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InputLimits {
    /// Largest declared width × height of a camera frame, pixels.
    pub max_frame_pixels: u64,
    /// Largest declared width × height of a map that is read whole (or of
    /// a window of a GeoTIFF map decoded at once), pixels.
    pub max_map_pixels: u64,
    /// Largest CSV file (route, checkpoints, preliminary flight, poses),
    /// bytes.
    pub max_csv_bytes: u64,
    /// Longest CSV line, bytes.
    pub max_csv_line_bytes: usize,
    /// Most lines of a CSV file (header, rows, comments and blank lines).
    pub max_csv_lines: usize,
    /// Most fields of a CSV line (commas before a `#` comment, plus one).
    pub max_csv_fields: usize,
    /// Largest TOML file (scenario, pipeline configuration), bytes.
    pub max_toml_bytes: u64,
    /// Largest text value of a reference base (`meta` values, checkpoint
    /// profiles), bytes.
    pub max_base_text_bytes: u64,
}

impl InputLimits {
    /// The defaults (the `DEFAULT_*` constants of this module).
    pub const DEFAULT: InputLimits = InputLimits {
        max_frame_pixels: DEFAULT_MAX_FRAME_PIXELS,
        max_map_pixels: DEFAULT_MAX_MAP_PIXELS,
        max_csv_bytes: DEFAULT_MAX_CSV_BYTES,
        max_csv_line_bytes: DEFAULT_MAX_CSV_LINE_BYTES,
        max_csv_lines: DEFAULT_MAX_CSV_LINES,
        max_csv_fields: DEFAULT_MAX_CSV_FIELDS,
        max_toml_bytes: DEFAULT_MAX_TOML_BYTES,
        max_base_text_bytes: DEFAULT_MAX_BASE_TEXT_BYTES,
    };
}

impl Default for InputLimits {
    fn default() -> Self {
        InputLimits::DEFAULT
    }
}

static CURRENT: RwLock<InputLimits> = RwLock::new(InputLimits::DEFAULT);

/// The limits in force in this process.
pub fn input_limits() -> InputLimits {
    *CURRENT.read().unwrap_or_else(|e| e.into_inner())
}

/// Sets the limits in force in this process (the binary does it once, from
/// its flags, before reading any file).
pub fn set_input_limits(limits: InputLimits) {
    *CURRENT.write().unwrap_or_else(|e| e.into_inner()) = limits;
}

/// What an image is read as: which pixel budget applies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageRole {
    /// A camera frame: [`InputLimits::max_frame_pixels`].
    Frame,
    /// A map read whole, or a window of one decoded at once:
    /// [`InputLimits::max_map_pixels`].
    Map,
}

impl ImageRole {
    /// The budget in force, pixels.
    pub fn max_pixels(self) -> u64 {
        let l = input_limits();
        match self {
            ImageRole::Frame => l.max_frame_pixels,
            ImageRole::Map => l.max_map_pixels,
        }
    }

    /// The limit's name and how to raise it, for error messages.
    pub fn limit_name(self) -> &'static str {
        match self {
            ImageRole::Frame => {
                "the frame pixel budget InputLimits::max_frame_pixels; raise it with --max-frame-mpx"
            }
            ImageRole::Map => {
                "the map pixel budget InputLimits::max_map_pixels; raise it with --max-map-mpx"
            }
        }
    }
}

/// Checks a declared image size against the budget of `role`.
///
/// # Errors
/// [`Error::InputLimit`] naming the file, the size and the budget.
pub fn check_image_size(path: &Path, width: u32, height: u32, role: ImageRole) -> Result<()> {
    check_pixels(path, width, height, role.max_pixels(), role.limit_name())
}

fn check_pixels(path: &Path, width: u32, height: u32, max: u64, name: &str) -> Result<()> {
    let n = u64::from(width) * u64::from(height);
    if n > max {
        return Err(Error::InputLimit {
            path: path.to_path_buf(),
            what: format!("the declared image size {width}×{height}"),
            value: n,
            limit: max,
            unit: "px".into(),
            name: name.into(),
        });
    }
    Ok(())
}

/// The largest PNG/JPEG file that can hold an image within `max_pixels`:
/// every pixel at [`MAX_BYTES_PER_PIXEL`] stored uncompressed, plus
/// [`IMAGE_HEADER_ALLOC_BYTES`] of metadata.
pub fn max_image_file_bytes(max_pixels: u64) -> u64 {
    max_pixels
        .saturating_mul(MAX_BYTES_PER_PIXEL)
        .saturating_add(IMAGE_HEADER_ALLOC_BYTES)
}

/// Reads a PNG or JPEG file (the format from its content) within the
/// budget of `role`: the file size, then the declared size from the
/// header, are checked before the pixels are decoded ([`decode_png_jpeg`]).
///
/// # Errors
/// [`Error::Io`] when the file cannot be read, [`Error::InputLimit`] for a
/// file or image over the budget, [`Error::ImageDecode`] when it is not a
/// decodable PNG/JPEG.
pub fn read_png_jpeg(path: &Path, role: ImageRole) -> Result<DynamicImage> {
    let max = role.max_pixels();
    let bytes = read_bounded(path, max_image_file_bytes(max), role.limit_name())?;
    decode_png_jpeg(path, &bytes, max, role.limit_name())
}

/// Decodes PNG or JPEG bytes (`path` names them in errors) whose declared
/// width × height is at most `max_pixels`; `limit_name` names the budget in
/// the error. The decoder reads the header with at most
/// [`IMAGE_HEADER_ALLOC_BYTES`] of heap; the pixel buffer is allocated only
/// after the check. A panic inside a decoder on a malformed file is caught
/// and reported as a decoding error: the library does not panic on user
/// data.
///
/// # Errors
/// [`Error::InputLimit`] over the budget, [`Error::ImageDecode`] when the
/// bytes are not a decodable PNG/JPEG.
pub fn decode_png_jpeg(
    path: &Path,
    bytes: &[u8],
    max_pixels: u64,
    limit_name: &str,
) -> Result<DynamicImage> {
    let decode_err = |source| Error::ImageDecode {
        path: path.to_path_buf(),
        source,
    };
    let decoded = std::panic::catch_unwind(|| -> Result<DynamicImage> {
        let mut reader = ImageReader::new(Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| decode_err(ImageError::IoError(e)))?;
        let mut limits = image::Limits::default();
        limits.max_alloc = Some(IMAGE_HEADER_ALLOC_BYTES);
        reader.limits(limits);
        let decoder = reader.into_decoder().map_err(decode_err)?;
        let (w, h) = decoder.dimensions();
        check_pixels(path, w, h, max_pixels, limit_name)?;
        DynamicImage::from_decoder(decoder).map_err(decode_err)
    });
    decoded.unwrap_or_else(|_| {
        Err(decode_err(ImageError::Decoding(DecodingError::new(
            ImageFormatHint::Unknown,
            "the decoder panicked on this file",
        ))))
    })
}

/// Reads a whole file of at most `max_bytes`, refusing a larger one before
/// reading it (`limit_name` names the limit in the error).
///
/// # Errors
/// [`Error::Io`] when the file cannot be read, [`Error::InputLimit`] when
/// it is larger than `max_bytes`.
pub fn read_bounded(path: &Path, max_bytes: u64, limit_name: &str) -> Result<Vec<u8>> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let over = |size: u64| Error::InputLimit {
        path: path.to_path_buf(),
        what: "the file size".into(),
        value: size,
        limit: max_bytes,
        unit: "bytes".into(),
        name: limit_name.into(),
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    if size > max_bytes {
        return Err(over(size));
    }
    // The size may change while reading (a pipe, a growing file): read at
    // most one byte more than the limit.
    let mut bytes = Vec::with_capacity(size as usize);
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > max_bytes {
        return Err(over(bytes.len() as u64));
    }
    Ok(bytes)
}

/// [`read_bounded`] as UTF-8 text.
///
/// # Errors
/// As [`read_bounded`]; [`Error::Io`] (invalid data) for text that is not
/// UTF-8.
pub fn read_text_bounded(path: &Path, max_bytes: u64, limit_name: &str) -> Result<String> {
    let bytes = read_bounded(path, max_bytes, limit_name)?;
    String::from_utf8(bytes).map_err(|_| Error::Io {
        path: path.to_path_buf(),
        source: std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "stream did not contain valid UTF-8",
        ),
    })
}

/// Reads a CSV file within [`InputLimits::max_csv_bytes`].
///
/// # Errors
/// As [`read_text_bounded`].
pub fn read_csv_text(path: &Path) -> Result<String> {
    read_text_bounded(
        path,
        input_limits().max_csv_bytes,
        "InputLimits::max_csv_bytes",
    )
}

/// Reads a TOML file within [`InputLimits::max_toml_bytes`].
///
/// # Errors
/// As [`read_text_bounded`].
pub fn read_toml_text(path: &Path) -> Result<String> {
    read_text_bounded(
        path,
        input_limits().max_toml_bytes,
        "InputLimits::max_toml_bytes",
    )
}

/// The lines of CSV text with their 1-based numbers, each checked against
/// [`InputLimits::max_csv_lines`], [`InputLimits::max_csv_line_bytes`] and
/// [`InputLimits::max_csv_fields`] (in force when called); the first line
/// over a limit yields [`Error::InputLimit`] naming the file and line, and
/// ends the iteration.
pub fn csv_lines<'a>(text: &'a str, path: &'a Path) -> CsvLines<'a> {
    CsvLines {
        lines: text.lines(),
        number: 0,
        path,
        limits: input_limits(),
        done: false,
    }
}

/// Iterator of [`csv_lines`].
#[derive(Debug)]
pub struct CsvLines<'a> {
    lines: std::str::Lines<'a>,
    number: usize,
    path: &'a Path,
    limits: InputLimits,
    done: bool,
}

impl<'a> Iterator for CsvLines<'a> {
    type Item = Result<(usize, &'a str)>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let raw = self.lines.next()?;
        self.number += 1;
        let l = &self.limits;
        let fields = raw
            .split('#')
            .next()
            .map_or(1, |c| c.bytes().filter(|&b| b == b',').count() + 1);
        let over = [
            (
                "the number of lines",
                self.number,
                l.max_csv_lines,
                "lines",
                "InputLimits::max_csv_lines",
            ),
            (
                "the length",
                raw.len(),
                l.max_csv_line_bytes,
                "bytes",
                "InputLimits::max_csv_line_bytes",
            ),
            (
                "the number of fields",
                fields,
                l.max_csv_fields,
                "fields",
                "InputLimits::max_csv_fields",
            ),
        ]
        .into_iter()
        .find(|&(_, value, limit, _, _)| value > limit);
        if let Some((what, value, limit, unit, name)) = over {
            self.done = true;
            return Some(Err(Error::InputLimit {
                path: self.path.to_path_buf(),
                what: format!("line {}: {what}", self.number),
                value: value as u64,
                limit: limit as u64,
                unit: unit.into(),
                name: name.into(),
            }));
        }
        Some(Ok((self.number, raw)))
    }
}

/// Limits of the TIFF reader for a whole image read in the role `role`:
/// the defaults, with [`crate::io::tiff::Limits::max_samples`] large
/// enough for the budget at up to four bands (the budget itself is checked
/// by [`check_image_size`]).
pub fn tiff_limits(role: ImageRole) -> crate::io::tiff::Limits {
    crate::io::tiff::Limits {
        max_samples: role.max_pixels().saturating_mul(4),
        ..crate::io::tiff::Limits::default()
    }
}

/// Checks the text values of a reference base before any is read: every
/// `meta` value and checkpoint profile within
/// [`InputLimits::max_base_text_bytes`] (SQLite gives their lengths without
/// loading them).
///
/// # Errors
/// [`Error::InputLimit`] naming the value; [`Error::BaseCorrupt`] when the
/// lengths cannot be read.
pub(crate) fn check_base_text(conn: &rusqlite::Connection, path: &Path) -> Result<()> {
    let max = input_limits().max_base_text_bytes;
    let sql = |e: rusqlite::Error| Error::BaseCorrupt {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let found: Option<(String, i64)> = conn
        .query_row(
            "SELECT what, n FROM (
               SELECT 'meta.' || key AS what, octet_length(value) AS n FROM meta
               UNION ALL
               SELECT 'the profile of checkpoint ' || seq, octet_length(profile) FROM checkpoints)
             WHERE n > ?1 LIMIT 1",
            [max as i64],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .map(Some)
        .or_else(|e| match e {
            rusqlite::Error::QueryReturnedNoRows => Ok(None),
            e => Err(sql(e)),
        })?;
    match found {
        Some((what, n)) => Err(Error::InputLimit {
            path: path.to_path_buf(),
            what,
            value: n as u64,
            limit: max,
            unit: "bytes".into(),
            name: "InputLimits::max_base_text_bytes".into(),
        }),
        None => Ok(()),
    }
}

/// Checks every image blob of a reference base before any is read: a
/// structural image is `4 · m²` bytes, an orientation image (three
/// channels stacked, 8-bit) `24 + 3 · m²`, a fine image `8 + f²` (`m`, `f`: the
/// sides its parameters give), and none can be larger than the file
/// (SQLite gives the lengths without loading the blobs). So no blob read
/// later allocates more than its parameters and the file allow.
///
/// # Errors
/// [`Error::BaseCorrupt`] naming the first blob of another size or kind, or
/// parameters whose images cannot fit in the file.
pub(crate) fn check_base_blobs(
    conn: &rusqlite::Connection,
    path: &Path,
    structural_px: usize,
    fine_px: usize,
) -> Result<()> {
    let corrupt = |message: String| Error::BaseCorrupt {
        path: path.to_path_buf(),
        message,
    };
    let file_len = std::fs::metadata(path)
        .map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?
        .len();
    let (m, f) = (structural_px as u128, fine_px as u128);
    let (structural, fine) = (4 * m * m, 8 + f * f);
    let orientation = crate::io::base::ORIENTATION_HEADER_BYTES as u128 + 3 * m * m;
    if structural.max(fine) > u128::from(file_len) {
        return Err(corrupt(format!(
            "its parameters give images of {m}² and {f}² px ({structural} and {fine} bytes), more than the file's {file_len} bytes"
        )));
    }
    let found: Option<(i64, String, i64)> = conn
        .query_row(
            "SELECT seq, kind, length(data) FROM images
             WHERE NOT ((kind = 'structural' AND length(data) = ?1)
                     OR (kind = 'fine' AND length(data) = ?2)
                     OR (kind = 'orientation' AND length(data) = ?3))
             LIMIT 1",
            [structural as i64, fine as i64, orientation as i64],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
        )
        .map(Some)
        .or_else(|e| match e {
            rusqlite::Error::QueryReturnedNoRows => Ok(None),
            e => Err(corrupt(format!("the sizes of the image blobs: {e}"))),
        })?;
    match found {
        Some((seq, kind, n)) => {
            let expected = match kind.as_str() {
                "structural" => format!("{structural} bytes ({m}×{m} f32)"),
                "fine" => format!("{fine} bytes (8 + {f}×{f})"),
                "orientation" => format!("{orientation} bytes (24 + {m}×3·{m})"),
                _ => "kind structural, orientation or fine".into(),
            };
            Err(corrupt(format!(
                "checkpoint {seq} {kind} image: the blob has {n} bytes, expected {expected} (file: {file_len} bytes)"
            )))
        }
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_lines_stop_at_the_first_line_over_a_limit() {
        let path = Path::new("r.csv");
        let long = format!(
            "x_m,y_m\n1,2\n{}\n3,4\n",
            "9".repeat(DEFAULT_MAX_CSV_LINE_BYTES + 1)
        );
        let items: Vec<_> = csv_lines(&long, path).collect();
        assert_eq!(items.len(), 3);
        assert_eq!(items[1].as_ref().unwrap(), &(2, "1,2"));
        let e = items[2].as_ref().unwrap_err().to_string();
        assert!(e.contains("r.csv") && e.contains("line 3") && e.contains("max_csv_line_bytes"));

        let wide = format!("{}\n", ",".repeat(DEFAULT_MAX_CSV_FIELDS));
        let e = csv_lines(&wide, path).next().unwrap().unwrap_err();
        assert!(e.to_string().contains("17 fields"), "{e}");
        // Commas in a comment do not count.
        let commented = format!("a,b # {}\n", ",".repeat(100));
        assert!(csv_lines(&commented, path).next().unwrap().is_ok());
    }

    #[test]
    fn an_image_size_over_the_budget_names_file_size_and_flag() {
        let e = check_image_size(Path::new("bomb.png"), 60_000, 60_000, ImageRole::Frame)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bomb.png"), "{e}");
        assert!(e.contains("60000×60000"), "{e}");
        assert!(e.contains("3600000000 px"), "{e}");
        assert!(e.contains("100000000 px"), "{e}");
        assert!(e.contains("--max-frame-mpx"), "{e}");
        assert!(check_image_size(Path::new("f.png"), 10_000, 10_000, ImageRole::Frame).is_ok());
        assert!(check_image_size(Path::new("m.png"), 16_384, 16_384, ImageRole::Map).is_ok());
        assert!(check_image_size(Path::new("m.png"), 16_385, 16_384, ImageRole::Map).is_err());
    }
}
