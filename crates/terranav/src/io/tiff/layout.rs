//! The pixel layout of one TIFF image (an IFD), validated: everything the
//! reader does not support is refused here, naming the tag and value.

use std::path::Path;

use super::codec::Compression;
use super::ifd::{Ifd, Source, malformed, tag};
use super::{Limits, SampleType};
use crate::error::{Error, Result};

/// How the pixels of one image are stored.
#[derive(Clone, Debug)]
pub(crate) struct Layout {
    pub width: u32,
    pub height: u32,
    pub samples: usize,
    pub sample_type: SampleType,
    pub compression: Compression,
    pub predictor: u16,
    /// PlanarConfiguration 2: one set of blocks per band.
    pub separate: bool,
    pub photometric: u16,
    pub extra_samples: Vec<u16>,
    pub has_colormap: bool,
    /// 8-bit CMYK read as RGBA, as GDAL does (through libtiff's RGBA
    /// interface): the stored photometric is Separated, `photometric` and
    /// `extra_samples` describe RGBA.
    pub cmyk: bool,
    pub tiled: bool,
    /// Block width (image width for strips) and height (rows per strip).
    pub block_w: u32,
    pub block_h: u32,
    pub across: u32,
    pub down: u32,
    pub offsets: Vec<u64>,
    pub counts: Vec<u64>,
}

fn unsupported(path: &Path, feature: impl Into<String>) -> Error {
    Error::TiffUnsupported {
        path: path.to_path_buf(),
        feature: feature.into(),
    }
}

impl Layout {
    /// NewSubfileType and Photometric of an IFD, without validating the rest
    /// (to tell images, overviews and masks apart).
    pub fn kind(src: &mut Source, ifd: &Ifd) -> Result<(u64, Option<u64>)> {
        let one = |src: &mut Source, t: u16| -> Result<Option<u64>> {
            match ifd.get(t) {
                Some(e) => Ok(src.uints(e)?.first().copied()),
                None => Ok(None),
            }
        };
        Ok((
            one(src, tag::NEW_SUBFILE_TYPE)?.unwrap_or(0),
            one(src, tag::PHOTOMETRIC)?,
        ))
    }

    /// Reads and validates the layout of an IFD.
    pub fn read(src: &mut Source, ifd: &Ifd, limits: &Limits) -> Result<Layout> {
        let path = src.path.clone();
        let path = path.as_path();
        let mut all = |t: u16| -> Result<Option<Vec<u64>>> {
            match ifd.get(t) {
                Some(e) => src.uints(e).map(Some),
                None => Ok(None),
            }
        };
        let first = |v: &Option<Vec<u64>>| v.as_ref().and_then(|v| v.first().copied());
        let required = |v: Option<u64>, name: &str| {
            v.ok_or_else(|| malformed(path, format!("the image has no {name} tag")))
        };
        let width = required(first(&all(tag::IMAGE_WIDTH)?), "ImageWidth")?;
        let height = required(first(&all(tag::IMAGE_LENGTH)?), "ImageLength")?;
        if width == 0 || height == 0 || width > u64::from(u32::MAX) || height > u64::from(u32::MAX)
        {
            return Err(malformed(path, format!("image size {width}×{height}")));
        }
        let samples = first(&all(tag::SAMPLES_PER_PIXEL)?).unwrap_or(1);
        if samples == 0 {
            return Err(malformed(path, "SamplesPerPixel is 0"));
        }
        let samples = samples as usize;
        let bits = all(tag::BITS_PER_SAMPLE)?
            .filter(|v| !v.is_empty())
            .unwrap_or_else(|| vec![1]);
        if bits.iter().any(|&b| b != bits[0]) {
            return Err(unsupported(
                path,
                format!("different bit depths per band (BitsPerSample = {bits:?})"),
            ));
        }
        let bits = bits[0];
        let formats = all(tag::SAMPLE_FORMAT)?
            .filter(|v| !v.is_empty())
            .unwrap_or_else(|| vec![1]);
        if formats.iter().any(|&f| f != formats[0]) {
            return Err(unsupported(
                path,
                format!("different sample formats per band (SampleFormat = {formats:?})"),
            ));
        }
        let format = formats[0];
        let sample_type = match (format, bits) {
            (1 | 4, 8) => SampleType::U8,
            (1 | 4, 16) => SampleType::U16,
            (1 | 4, 32) => SampleType::U32,
            (1 | 4, 64) => SampleType::U64,
            (2, 8) => SampleType::I8,
            (2, 16) => SampleType::I16,
            (2, 32) => SampleType::I32,
            (2, 64) => SampleType::I64,
            (3, 32) => SampleType::F32,
            (3, 64) => SampleType::F64,
            (3, 16) => return Err(unsupported(path, "16-bit (half) float samples")),
            (5 | 6, _) => {
                return Err(unsupported(
                    path,
                    format!("complex samples (SampleFormat = {format})"),
                ));
            }
            (1..=4, b) => {
                return Err(unsupported(
                    path,
                    format!("{b}-bit samples (BitsPerSample = {b}; 8, 16, 32 and 64 are read)"),
                ));
            }
            (f, _) => return Err(unsupported(path, format!("SampleFormat = {f}"))),
        };
        let compression = Compression::from_tag(first(&all(tag::COMPRESSION)?).unwrap_or(1), path)?;
        let photometric = match first(&all(tag::PHOTOMETRIC)?) {
            Some(p) => p,
            None if samples >= 3 => 2,
            None => 1,
        };
        let has_colormap = ifd.get(tag::COLOR_MAP).is_some();
        let ink_set = first(&all(tag::INK_SET)?).unwrap_or(1);
        let planar = first(&all(tag::PLANAR_CONFIGURATION)?).unwrap_or(1);
        let cmyk = photometric == 5;
        if cmyk && !(ink_set == 1 && samples == 4 && sample_type == SampleType::U8 && planar == 1) {
            return Err(unsupported(
                path,
                format!(
                    "Separated (Photometric = 5) other than 4-band 8-bit pixel-interleaved CMYK \
                     ({samples} {} samples, InkSet = {ink_set}, PlanarConfiguration = {planar})",
                    sample_type.name()
                ),
            ));
        }
        match photometric {
            0 | 1 | 5 => {}
            2 if samples >= 3 => {}
            2 => {
                return Err(malformed(
                    path,
                    format!("RGB photometric with {samples} samples per pixel"),
                ));
            }
            3 if has_colormap && matches!(sample_type, SampleType::U8 | SampleType::U16) => {}
            3 => {
                return Err(unsupported(
                    path,
                    format!(
                        "palette image of {} samples or without ColorMap",
                        sample_type.name()
                    ),
                ));
            }
            6 => {
                return Err(unsupported(
                    path,
                    "YCbCr photometric interpretation (Photometric = 6)",
                ));
            }
            p => {
                let name = match p {
                    4 => "transparency mask",
                    8 => "CIE L*a*b*",
                    9 => "ICC L*a*b*",
                    10 => "ITU L*a*b*",
                    32844 => "LogL",
                    32845 => "LogLuv",
                    _ => "unknown",
                };
                return Err(unsupported(
                    path,
                    format!("{name} photometric interpretation (Photometric = {p})"),
                ));
            }
        }
        let separate = match planar {
            1 => false,
            2 => samples > 1,
            p => {
                return Err(unsupported(path, format!("PlanarConfiguration = {p}")));
            }
        };
        let predictor = first(&all(tag::PREDICTOR)?).unwrap_or(1);
        match predictor {
            1 | 2 => {}
            3 if sample_type.is_float() => {}
            3 => {
                return Err(unsupported(
                    path,
                    format!(
                        "floating-point predictor (Predictor = 3) on {} samples",
                        sample_type.name()
                    ),
                ));
            }
            p => return Err(unsupported(path, format!("Predictor = {p}"))),
        }
        if let Some(f) = first(&all(tag::FILL_ORDER)?)
            && f != 1
        {
            return Err(unsupported(
                path,
                format!("FillOrder = {f} (bit-reversed bytes)"),
            ));
        }
        if let Some(o) = first(&all(tag::ORIENTATION)?)
            && o != 1
        {
            return Err(unsupported(
                path,
                format!("Orientation = {o} (only 1, row 0 at the top and column 0 at the left)"),
            ));
        }
        if let Some(d) = first(&all(tag::IMAGE_DEPTH)?)
            && d > 1
        {
            return Err(unsupported(
                path,
                format!("volumetric image (ImageDepth = {d})"),
            ));
        }
        let extra_samples = if cmyk {
            vec![2]
        } else {
            all(tag::EXTRA_SAMPLES)?
                .unwrap_or_default()
                .into_iter()
                .map(|v| v as u16)
                .collect()
        };

        let tile_w = first(&all(tag::TILE_WIDTH)?);
        let tile_h = first(&all(tag::TILE_LENGTH)?);
        let (tiled, block_w, block_h, offsets, counts) = match (tile_w, tile_h) {
            (Some(tw), Some(th)) => {
                if tw == 0 || th == 0 || tw > u64::from(u32::MAX) || th > u64::from(u32::MAX) {
                    return Err(malformed(path, format!("tile size {tw}×{th}")));
                }
                let offsets = all(tag::TILE_OFFSETS)?
                    .ok_or_else(|| malformed(path, "tiled image without TileOffsets"))?;
                let counts = all(tag::TILE_BYTE_COUNTS)?
                    .ok_or_else(|| malformed(path, "tiled image without TileByteCounts"))?;
                (true, tw as u32, th as u32, offsets, counts)
            }
            _ => {
                let rps = first(&all(tag::ROWS_PER_STRIP)?)
                    .unwrap_or(height)
                    .clamp(1, height);
                let offsets = all(tag::STRIP_OFFSETS)?
                    .ok_or_else(|| malformed(path, "image without StripOffsets or TileOffsets"))?;
                let counts = all(tag::STRIP_BYTE_COUNTS)?
                    .ok_or_else(|| unsupported(path, "strips without StripByteCounts"))?;
                (false, width as u32, rps as u32, offsets, counts)
            }
        };
        let across = (width as u32).div_ceil(block_w);
        let down = (height as u32).div_ceil(block_h);
        let planes = if separate { samples as u64 } else { 1 };
        let blocks = u64::from(across) * u64::from(down) * planes;
        if (offsets.len() as u64) < blocks || (counts.len() as u64) < blocks {
            return Err(malformed(
                path,
                format!(
                    "{} offsets and {} byte counts for {blocks} {}",
                    offsets.len(),
                    counts.len(),
                    if tiled { "tiles" } else { "strips" }
                ),
            ));
        }
        let per_pixel = if separate { 1 } else { samples as u64 };
        let block_bytes = u64::from(block_w)
            .checked_mul(u64::from(block_h))
            .and_then(|v| v.checked_mul(per_pixel))
            .and_then(|v| v.checked_mul(sample_type.bytes() as u64))
            .unwrap_or(u64::MAX);
        if block_bytes > limits.max_block_bytes {
            return Err(Error::TiffLimit {
                path: path.to_path_buf(),
                what: format!(
                    "the decoded size of one {} ({block_w}×{block_h} px × {per_pixel} × {} bytes)",
                    if tiled { "tile" } else { "strip" },
                    sample_type.bytes()
                ),
                value: block_bytes,
                limit: limits.max_block_bytes,
                name: "Limits::max_block_bytes".into(),
            });
        }
        Ok(Layout {
            width: width as u32,
            height: height as u32,
            samples,
            sample_type,
            compression,
            predictor: predictor as u16,
            separate,
            photometric: if cmyk { 2 } else { photometric as u16 },
            extra_samples,
            has_colormap,
            cmyk,
            tiled,
            block_w,
            block_h,
            across,
            down,
            offsets,
            counts,
        })
    }

    /// Rows of block row `by` that hold image rows (the last strip or tile
    /// row may be shorter; a tile is still stored whole).
    pub fn stored_rows(&self, by: u32) -> u32 {
        if self.tiled {
            self.block_h
        } else {
            self.block_h.min(self.height - by * self.block_h)
        }
    }

    /// Samples per pixel within one block.
    pub fn block_samples(&self) -> usize {
        if self.separate { 1 } else { self.samples }
    }
}
