//! GeoTIFF georeference (GeoTIFF 1.1, OGC 19-008r4: ModelPixelScale,
//! ModelTiepoint, ModelTransformation, GeoKeyDirectory), GDAL's nodata and
//! metadata tags, and the colour interpretation of bands as GDAL derives it.

use std::path::Path;

use super::ifd::{Ifd, Source, malformed, tag};
use crate::error::Result;

/// GTRasterTypeGeoKey.
pub const GT_RASTER_TYPE: u16 = 1025;

/// A GeoKey's value.
#[derive(Clone, Debug, PartialEq)]
pub enum GeoKeyValue {
    /// SHORT values stored in the directory itself.
    Short(Vec<u16>),
    /// Values from GeoDoubleParams.
    Double(Vec<f64>),
    /// Text from GeoAsciiParams (the trailing `|` removed).
    Ascii(String),
}

/// The GeoKeyDirectory: key id → value, in the file's order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GeoKeys {
    /// The keys.
    pub keys: Vec<(u16, GeoKeyValue)>,
}

impl GeoKeys {
    /// The first SHORT value of a key, if it has one.
    pub fn short(&self, id: u16) -> Option<u16> {
        self.keys.iter().find_map(|(k, v)| match v {
            GeoKeyValue::Short(s) if *k == id => s.first().copied(),
            _ => None,
        })
    }
}

/// The GeoTIFF tags of the main image, as stored.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GeoTags {
    /// ModelPixelScale (33550): ScaleX, ScaleY, ScaleZ.
    pub pixel_scale: Option<Vec<f64>>,
    /// ModelTiepoint (33922): groups of (I, J, K, X, Y, Z).
    pub tiepoints: Option<Vec<f64>>,
    /// ModelTransformation (34264): a 4×4 row-major matrix.
    pub transformation: Option<Vec<f64>>,
    /// GeoKeyDirectory (34735) with its double and ASCII parameters.
    pub keys: GeoKeys,
}

/// An affine transform from raster to model coordinates in GDAL's
/// convention: `X = t[0] + col·t[1] + row·t[2]`,
/// `Y = t[3] + col·t[4] + row·t[5]`, with (col, row) = (0, 0) the outer
/// corner of the top-left pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeoTransform(pub [f64; 6]);

impl GeoTransform {
    /// Model coordinates of raster point (`col`, `row`) (pixel corners at
    /// integers).
    pub fn apply(&self, col: f64, row: f64) -> (f64, f64) {
        let t = &self.0;
        (
            t[0] + col * t[1] + row * t[2],
            t[3] + col * t[4] + row * t[5],
        )
    }
}

impl GeoTags {
    pub(crate) fn read(src: &mut Source, ifd: &Ifd) -> Result<GeoTags> {
        let mut floats = |t: u16| -> Result<Option<Vec<f64>>> {
            match ifd.get(t) {
                Some(e) => src.floats(e).map(Some),
                None => Ok(None),
            }
        };
        let pixel_scale = floats(tag::MODEL_PIXEL_SCALE)?;
        let tiepoints = floats(tag::MODEL_TIEPOINT)?;
        let transformation = floats(tag::MODEL_TRANSFORMATION)?;
        let doubles = floats(tag::GEO_DOUBLE_PARAMS)?.unwrap_or_default();
        let ascii = match ifd.get(tag::GEO_ASCII_PARAMS) {
            Some(e) => src.ascii(e)?,
            None => String::new(),
        };
        let dir = match ifd.get(tag::GEO_KEY_DIRECTORY) {
            Some(e) => src.uints(e)?,
            None => Vec::new(),
        };
        let keys = parse_keys(&dir, &doubles, &ascii, &src.path)?;
        Ok(GeoTags {
            pixel_scale,
            tiepoints,
            transformation,
            keys,
        })
    }

    /// `true` when GTRasterTypeGeoKey says PixelIsPoint (2).
    pub fn pixel_is_point(&self) -> bool {
        self.keys.short(GT_RASTER_TYPE) == Some(2)
    }

    /// The transform as GDAL computes it (GTiffDataset, default
    /// configuration): from ModelPixelScale and the first tie point, else
    /// from ModelTransformation; PixelIsPoint moves the origin by half a
    /// pixel so that the transform addresses pixel corners. A negative
    /// ScaleY is taken, as GDAL does, as a north-up raster. `None` when the
    /// tags give no transform (none at all, or tie points only — GCPs).
    pub fn transform(&self) -> Option<GeoTransform> {
        let mut t = [0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let scale = self
            .pixel_scale
            .as_deref()
            .filter(|s| s.len() >= 2 && s[0] != 0.0 && s[1] != 0.0);
        let tie = self.tiepoints.as_deref().filter(|t| t.len() >= 6);
        if let Some(s) = scale {
            t[1] = s[0];
            t[5] = if s[1] < 0.0 { s[1] } else { -s[1] };
            let p = tie?;
            t[0] = p[3] - p[0] * t[1];
            t[3] = p[4] - p[1] * t[5];
        } else if let Some(m) = self.transformation.as_deref().filter(|m| m.len() == 16) {
            t = [m[3], m[0], m[1], m[7], m[4], m[5]];
        } else {
            return None;
        }
        if self.pixel_is_point() {
            t[0] -= t[1] * 0.5 + t[2] * 0.5;
            t[3] -= t[4] * 0.5 + t[5] * 0.5;
        }
        Some(GeoTransform(t))
    }
}

fn parse_keys(dir: &[u64], doubles: &[f64], ascii: &str, path: &Path) -> Result<GeoKeys> {
    if dir.is_empty() {
        return Ok(GeoKeys::default());
    }
    if dir.len() < 4 {
        return Err(malformed(path, "GeoKeyDirectory has fewer than 4 values"));
    }
    let n = dir[3] as usize;
    if n > (dir.len() - 4) / 4 {
        return Err(malformed(
            path,
            format!(
                "GeoKeyDirectory declares {n} keys but holds {}",
                (dir.len() - 4) / 4
            ),
        ));
    }
    let mut keys = Vec::with_capacity(n);
    for k in dir[4..4 + 4 * n].chunks_exact(4) {
        let (id, loc, count, off) = (k[0] as u16, k[1], k[2] as usize, k[3] as usize);
        let bad = || {
            malformed(
                path,
                format!("GeoKey {id}: {count} values at {off} of tag {loc} are out of range"),
            )
        };
        let value = match loc {
            0 => GeoKeyValue::Short(vec![off as u16]),
            l if l == u64::from(tag::GEO_KEY_DIRECTORY) => {
                let s = dir.get(off..off.saturating_add(count)).ok_or_else(bad)?;
                GeoKeyValue::Short(s.iter().map(|&v| v as u16).collect())
            }
            l if l == u64::from(tag::GEO_DOUBLE_PARAMS) => {
                let d = doubles
                    .get(off..off.saturating_add(count))
                    .ok_or_else(bad)?;
                GeoKeyValue::Double(d.to_vec())
            }
            l if l == u64::from(tag::GEO_ASCII_PARAMS) => {
                let s = ascii.get(off..off.saturating_add(count)).ok_or_else(bad)?;
                GeoKeyValue::Ascii(s.trim_end_matches('|').to_string())
            }
            _ => continue,
        };
        keys.push((id, value));
    }
    Ok(GeoKeys { keys })
}

/// The GDAL_NODATA tag (42113): one value for every band, parsed as GDAL
/// does (`nan`, `inf` and `-inf` included). Empty text is no nodata.
pub(crate) fn read_nodata(src: &mut Source, ifd: &Ifd) -> Result<Option<f64>> {
    let Some(e) = ifd.get(tag::GDAL_NODATA) else {
        return Ok(None);
    };
    let text = src.ascii(e)?;
    let text = text.trim();
    if text.is_empty() {
        return Ok(None);
    }
    let v = match text.to_ascii_lowercase().as_str() {
        "nan" | "-nan" | "+nan" => f64::NAN,
        t => t
            .parse()
            .map_err(|_| malformed(&src.path, format!("GDAL_NODATA {text:?} is not a number")))?,
    };
    Ok(Some(v))
}

/// One `<Item>` of GDAL's metadata tag (42112).
#[derive(Clone, Debug, PartialEq)]
pub struct MetadataItem {
    /// The item's name, e.g. `COLORINTERP`, `DESCRIPTION`, `OFFSET`.
    pub name: String,
    /// The 0-based band (`sample`), `None` for dataset items.
    pub sample: Option<usize>,
    /// The role (`colorinterp`, `description`, …), if given.
    pub role: Option<String>,
    /// The domain, if given.
    pub domain: Option<String>,
    /// The text.
    pub value: String,
}

/// Parses the GDAL_METADATA XML (`<GDALMetadata><Item name=… sample=…
/// role=…>value</Item>…`). Unknown markup is skipped.
pub(crate) fn parse_gdal_metadata(xml: &str) -> Vec<MetadataItem> {
    let mut items = Vec::new();
    let mut rest = xml;
    while let Some(start) = rest.find("<Item") {
        rest = &rest[start + 5..];
        let Some(close) = rest.find('>') else { break };
        let attrs = &rest[..close];
        rest = &rest[close + 1..];
        let Some(end) = rest.find("</Item>") else {
            break;
        };
        let value = unescape(&rest[..end]);
        rest = &rest[end + 7..];
        let attr = |name: &str| -> Option<String> {
            let pat = format!("{name}=\"");
            let i = attrs.find(&pat)? + pat.len();
            let j = attrs[i..].find('"')? + i;
            Some(unescape(&attrs[i..j]))
        };
        let Some(name) = attr("name") else { continue };
        items.push(MetadataItem {
            name,
            sample: attr("sample").and_then(|s| s.trim().parse().ok()),
            role: attr("role"),
            domain: attr("domain"),
            value,
        });
    }
    items
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

/// The colour interpretation of a band, with GDAL's names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[allow(missing_docs)]
pub enum ColorInterp {
    Undefined,
    Gray,
    Palette,
    Red,
    Green,
    Blue,
    Alpha,
    Hue,
    Saturation,
    Lightness,
    Cyan,
    Magenta,
    Yellow,
    Black,
    YCbCrY,
    YCbCrCb,
    YCbCrCr,
    Pan,
    Coastal,
    RedEdge,
    Nir,
    Swir,
    Mwir,
    Lwir,
    Tir,
    OtherIr,
}

const COLOR_NAMES: [(ColorInterp, &str, &str); 26] = [
    (ColorInterp::Undefined, "Undefined", "undefined"),
    (ColorInterp::Gray, "Gray", "gray"),
    (ColorInterp::Palette, "Palette", "palette"),
    (ColorInterp::Red, "Red", "red"),
    (ColorInterp::Green, "Green", "green"),
    (ColorInterp::Blue, "Blue", "blue"),
    (ColorInterp::Alpha, "Alpha", "alpha"),
    (ColorInterp::Hue, "Hue", "hue"),
    (ColorInterp::Saturation, "Saturation", "saturation"),
    (ColorInterp::Lightness, "Lightness", "lightness"),
    (ColorInterp::Cyan, "Cyan", "cyan"),
    (ColorInterp::Magenta, "Magenta", "magenta"),
    (ColorInterp::Yellow, "Yellow", "yellow"),
    (ColorInterp::Black, "Black", "black"),
    (ColorInterp::YCbCrY, "YCbCr_Y", "Y"),
    (ColorInterp::YCbCrCb, "YCbCr_Cb", "Cb"),
    (ColorInterp::YCbCrCr, "YCbCr_Cr", "Cr"),
    (ColorInterp::Pan, "Pan", "pan"),
    (ColorInterp::Coastal, "Coastal", "coastal"),
    (ColorInterp::RedEdge, "RedEdge", "rededge"),
    (ColorInterp::Nir, "NIR", "nir"),
    (ColorInterp::Swir, "SWIR", "swir"),
    (ColorInterp::Mwir, "MWIR", "mwir"),
    (ColorInterp::Lwir, "LWIR", "lwir"),
    (ColorInterp::Tir, "TIR", "tir"),
    (ColorInterp::OtherIr, "OtherIR", "other_ir"),
];

impl ColorInterp {
    /// The name as rasterio spells it (`gray`, `red`, `nir`, `undefined`, …).
    pub fn name(self) -> &'static str {
        COLOR_NAMES
            .iter()
            .find(|(c, _, _)| *c == self)
            .map_or("undefined", |(_, _, n)| n)
    }

    /// The interpretation for a GDAL name (`Red`, `NIR`, `YCbCr_Y`, …;
    /// case-insensitive), as GDAL writes it in its metadata tag.
    pub fn from_gdal_name(name: &str) -> Option<ColorInterp> {
        let name = name.trim();
        COLOR_NAMES
            .iter()
            .find(|(_, g, _)| g.eq_ignore_ascii_case(name))
            .map(|(c, _, _)| *c)
    }
}

/// The colour interpretation of every band, as GDAL's GTiff driver derives
/// it: the Photometric tag for the base bands (palette when a colour map is
/// present, red/green/blue for RGB, cyan/magenta/yellow/black for
/// separated, gray for the first band of MinIsBlack), ExtraSamples for the
/// rest (alpha for associated or unassociated alpha, else undefined), then
/// the `COLORINTERP` items of GDAL's metadata tag override.
pub(crate) fn color_interps(
    photometric: u16,
    has_colormap: bool,
    samples: usize,
    extra: &[u16],
    metadata: &[MetadataItem],
) -> Vec<ColorInterp> {
    use ColorInterp as C;
    let mut out: Vec<C> = (0..samples)
        .map(|i| {
            let base = match (photometric, i) {
                (3, 0) if has_colormap => Some(C::Palette),
                (2, 0) => Some(C::Red),
                (2, 1) => Some(C::Green),
                (2, 2) => Some(C::Blue),
                (6, 0) => Some(C::YCbCrY),
                (6, 1) => Some(C::YCbCrCb),
                (6, 2) => Some(C::YCbCrCr),
                (5, 0) => Some(C::Cyan),
                (5, 1) => Some(C::Magenta),
                (5, 2) => Some(C::Yellow),
                (5, 3) => Some(C::Black),
                (1, 0) => Some(C::Gray),
                _ => None,
            };
            base.unwrap_or_else(|| {
                let base_samples = samples as i64 - extra.len() as i64;
                let k = i as i64 - base_samples;
                match usize::try_from(k).ok().and_then(|k| extra.get(k)) {
                    Some(1 | 2) => C::Alpha,
                    _ => C::Undefined,
                }
            })
        })
        .collect();
    for item in metadata {
        if item.role.as_deref() == Some("colorinterp")
            && let Some(s) = item.sample
            && s < out.len()
            && let Some(c) = ColorInterp::from_gdal_name(&item.value)
        {
            out[s] = c;
        }
    }
    out
}
