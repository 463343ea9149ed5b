//! Orthophoto maps with their georeference, in terranav's local frame.
//!
//! # The local frame (the one convention of terranav)
//!
//! Metres; **x east, y north, z up**; the origin ("home") is the **centre of
//! the map** (the centre of its pixel extent) unless moved with
//! [`Map::with_home_local`] or [`Map::with_home_lat_lon`]. z is height above
//! the map's ground plane (terrain is taken as flat at z = 0). Headings are
//! degrees clockwise from the local +y axis (north), in [0, 360).
//!
//! "East" and "north" are the map's grid axes: for a UTM map, grid north
//! differs from true north by the meridian convergence,
//! [`Map::true_north_deg`] (about 1.4° at the Atlanta sample map, 2.5° from its
//! zone's central meridian). Local metres are ground metres: the map's CRS
//! units are divided by the CRS's point scale factor at the map centre
//! (UTM: 0.9996…1.001; Web Mercator: 1/cos φ, so the 30 m Landsat pixels of
//! the bundled San Francisco map are ≈ 23.7 m on the ground), separately for
//! the east and north axes.
//!
//! # Geographic maps (EPSG:4326)
//!
//! Degrees become local metres by an equirectangular approximation around
//! the map centre (φ₀, λ₀) with the WGS-84 radii of curvature,
//! `x = (λ − λ₀)·N(φ₀)·cos φ₀`, `y = (φ − φ₀)·M(φ₀)` (radians), so pixels are
//! not square (0.243 m × 0.300 m for the Las Vegas sample at φ = 36.14°). The
//! error against true ground distances grows with the square of the map's
//! size: ≈ 1 cm at the corners of a 500 m map at 36° latitude, ≈ 4 cm for
//! 1 km, ≈ 1 m for 5 km. Any geographic CRS is taken on the WGS-84 ellipsoid.
//!
//! # Pixel coordinates
//!
//! `(col, row)` as `f64`, **integer values at pixel centres**: pixel (0, 0)
//! covers col −0.5..0.5, row −0.5..0.5; row 0 is the north edge. The map
//! covers col −0.5..width−0.5, row −0.5..height−0.5 ([`Map::bounds_m`]).
//!
//! # Lat/lon
//!
//! [`Map::local_from_lat_lon`] needs a CRS that terranav can project to:
//! geographic, UTM WGS-84 (EPSG:326zz north, 327zz south; transverse Mercator
//! by the Krüger series to n⁴, sub-millimetre within a zone) or Web Mercator
//! (EPSG:3857). Other projected CRSs are read as metres, without lat/lon.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::imagery::GrayImage;
use crate::io::geotiff::{self, GeoTiff, ModelType};

/// WGS-84 semi-major axis, metres.
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS-84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// The coordinate reference system of a map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Crs {
    /// No georeference: a PNG/JPEG (or plain TIFF) with a stated ground
    /// sampling distance. Local metres only, no lat/lon.
    Unreferenced,
    /// Geographic longitude/latitude in degrees (taken on WGS-84).
    Geographic {
        /// EPSG code, e.g. 4326.
        epsg: Option<u16>,
    },
    /// UTM on WGS-84.
    Utm {
        /// EPSG code, 32601..32660 or 32701..32760.
        epsg: u16,
        /// Zone 1..=60.
        zone: u8,
        /// Northern hemisphere (false northing 0) or southern (10 000 km).
        north: bool,
    },
    /// Web Mercator (EPSG:3857) in metres of the projection.
    WebMercator {
        /// EPSG code (3857, or the older 3785).
        epsg: u16,
    },
    /// Another projected CRS, read as metres; no lat/lon conversion.
    OtherProjected {
        /// EPSG code, if given.
        epsg: Option<u16>,
    },
}

impl Crs {
    /// The projected CRS for an EPSG code: UTM, Web Mercator or other.
    pub fn projected(epsg: Option<u16>) -> Crs {
        match epsg {
            Some(c @ 32601..=32660) => Crs::Utm {
                epsg: c,
                zone: (c - 32600) as u8,
                north: true,
            },
            Some(c @ 32701..=32760) => Crs::Utm {
                epsg: c,
                zone: (c - 32700) as u8,
                north: false,
            },
            Some(c @ (3857 | 3785)) => Crs::WebMercator { epsg: c },
            other => Crs::OtherProjected { epsg: other },
        }
    }

    /// The EPSG code, if known.
    pub fn epsg(&self) -> Option<u16> {
        match *self {
            Crs::Unreferenced => None,
            Crs::Geographic { epsg } | Crs::OtherProjected { epsg } => epsg,
            Crs::Utm { epsg, .. } | Crs::WebMercator { epsg } => Some(epsg),
        }
    }

    /// `true` for geographic (degree) CRSs.
    pub fn is_geographic(&self) -> bool {
        matches!(self, Crs::Geographic { .. })
    }

    /// `true` for projected CRSs (UTM, Web Mercator, other).
    pub fn is_projected(&self) -> bool {
        matches!(
            self,
            Crs::Utm { .. } | Crs::WebMercator { .. } | Crs::OtherProjected { .. }
        )
    }

    /// CRS coordinates (X, Y) of a WGS-84 point, or `None` when the CRS has
    /// no known projection. Geographic: (lon, lat) in degrees.
    pub fn from_lat_lon(&self, lat_deg: f64, lon_deg: f64) -> Option<(f64, f64)> {
        match *self {
            Crs::Geographic { .. } => Some((lon_deg, lat_deg)),
            Crs::Utm { zone, north, .. } => Some(utm_from_lat_lon(lat_deg, lon_deg, zone, north)),
            Crs::WebMercator { .. } => Some(web_mercator_from_lat_lon(lat_deg, lon_deg)),
            Crs::Unreferenced | Crs::OtherProjected { .. } => None,
        }
    }

    /// WGS-84 (lat, lon) in degrees of CRS coordinates (X, Y), or `None`
    /// when the CRS has no known projection.
    pub fn to_lat_lon(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        match *self {
            Crs::Geographic { .. } => Some((y, x)),
            Crs::WebMercator { .. } => {
                let lon = (x / WGS84_A_M).to_degrees();
                let lat =
                    (2.0 * (y / WGS84_A_M).exp().atan() - std::f64::consts::FRAC_PI_2).to_degrees();
                Some((lat, lon))
            }
            Crs::Utm { zone, north, .. } => {
                // Newton on the forward projection, from a spherical guess.
                let lon0 = utm_central_meridian_deg(zone);
                let n = if north { y } else { y - 10_000_000.0 };
                let mut lat = n / 110_574.0;
                let mut lon = lon0 + (x - 500_000.0) / (111_320.0 * lat.to_radians().cos());
                for _ in 0..20 {
                    let (fx, fy) = utm_from_lat_lon(lat, lon, zone, north);
                    let (rx, ry) = (fx - x, fy - y);
                    if rx.abs() < 1e-7 && ry.abs() < 1e-7 {
                        break;
                    }
                    let h = 1e-6;
                    let (ax, ay) = utm_from_lat_lon(lat + h, lon, zone, north);
                    let (bx, by) = utm_from_lat_lon(lat, lon + h, zone, north);
                    let (j11, j21) = ((ax - fx) / h, (ay - fy) / h);
                    let (j12, j22) = ((bx - fx) / h, (by - fy) / h);
                    let det = j11 * j22 - j12 * j21;
                    if det == 0.0 || !det.is_finite() {
                        return None;
                    }
                    lat -= (j22 * rx - j12 * ry) / det;
                    lon -= (-j21 * rx + j11 * ry) / det;
                }
                (lat.is_finite() && lon.is_finite()).then_some((lat, lon))
            }
            Crs::Unreferenced | Crs::OtherProjected { .. } => None,
        }
    }
}

impl std::fmt::Display for Crs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self, self.epsg()) {
            (Crs::Unreferenced, _) => write!(f, "no georeference"),
            (_, Some(c)) => write!(f, "EPSG:{c}"),
            (Crs::Geographic { .. }, None) => write!(f, "geographic (unknown EPSG)"),
            (_, None) => write!(f, "projected (unknown EPSG)"),
        }
    }
}

/// Central meridian of a UTM zone, degrees.
pub fn utm_central_meridian_deg(zone: u8) -> f64 {
    -183.0 + 6.0 * f64::from(zone)
}

/// UTM (easting, northing) in metres of a WGS-84 point in a given zone
/// (not necessarily the point's own zone): transverse Mercator with
/// k₀ = 0.9996, false easting 500 km, false northing 0 (north) or 10 000 km
/// (south).
pub fn utm_from_lat_lon(lat_deg: f64, lon_deg: f64, zone: u8, north: bool) -> (f64, f64) {
    let (x, y) = transverse_mercator(lat_deg, lon_deg, utm_central_meridian_deg(zone), 0.9996);
    (500_000.0 + x, if north { y } else { y + 10_000_000.0 })
}

/// Transverse Mercator on WGS-84 by the Krüger series (to n⁴; Karney 2011,
/// "Transverse Mercator with an accuracy of a few nanometers", eq. 7–11,
/// truncated): (x east, y north) in metres from the central meridian
/// `lon0_deg` and the equator, scaled by `k0`.
pub fn transverse_mercator(lat_deg: f64, lon_deg: f64, lon0_deg: f64, k0: f64) -> (f64, f64) {
    let n = WGS84_F / (2.0 - WGS84_F);
    let (n2, n3, n4) = (n * n, n * n * n, n * n * n * n);
    let a_rect = WGS84_A_M / (1.0 + n) * (1.0 + n2 / 4.0 + n4 / 64.0);
    let alpha = [
        n / 2.0 - 2.0 * n2 / 3.0 + 5.0 * n3 / 16.0 + 41.0 * n4 / 180.0,
        13.0 * n2 / 48.0 - 3.0 * n3 / 5.0 + 557.0 * n4 / 1440.0,
        61.0 * n3 / 240.0 - 103.0 * n4 / 140.0,
        49561.0 * n4 / 161_280.0,
    ];
    let phi = lat_deg.to_radians();
    let lam = (lon_deg - lon0_deg).to_radians();
    let e = (WGS84_F * (2.0 - WGS84_F)).sqrt();
    // Conformal latitude, as t = tan χ.
    let t = (phi.sin().atanh() - e * (e * phi.sin()).atanh()).sinh();
    let xi_p = t.atan2(lam.cos());
    let eta_p = (lam.sin() / (1.0 + t * t).sqrt()).atanh();
    let mut xi = xi_p;
    let mut eta = eta_p;
    for (j, a) in alpha.iter().enumerate() {
        let k = 2.0 * (j as f64 + 1.0);
        xi += a * (k * xi_p).sin() * (k * eta_p).cosh();
        eta += a * (k * xi_p).cos() * (k * eta_p).sinh();
    }
    (k0 * a_rect * eta, k0 * a_rect * xi)
}

/// Web Mercator (EPSG:3857) (x, y) in metres of a WGS-84 point: the spherical
/// Mercator formulas with R = 6 378 137 m applied to geodetic lat/lon.
pub fn web_mercator_from_lat_lon(lat_deg: f64, lon_deg: f64) -> (f64, f64) {
    let x = WGS84_A_M * lon_deg.to_radians();
    let y = WGS84_A_M
        * (std::f64::consts::FRAC_PI_4 + lat_deg.to_radians() / 2.0)
            .tan()
            .ln();
    (x, y)
}

/// WGS-84 radii of curvature at a latitude: (meridian M, prime vertical N),
/// metres.
pub fn wgs84_radii_m(lat_deg: f64) -> (f64, f64) {
    let e2 = WGS84_F * (2.0 - WGS84_F);
    let s = lat_deg.to_radians().sin();
    let w = 1.0 - e2 * s * s;
    (
        WGS84_A_M * (1.0 - e2) / (w * w.sqrt()),
        WGS84_A_M / w.sqrt(),
    )
}

/// An orthophoto map: a grayscale raster with its georeference in the local
/// frame (see the module doc).
#[derive(Clone, Debug)]
pub struct Map {
    path: PathBuf,
    image: GrayImage,
    nodata_mask: Option<Vec<bool>>,
    crs: Crs,
    /// CRS coordinates of the centre of pixel (0, 0), and per column / row.
    x0_crs: f64,
    y0_crs: f64,
    scale_x_crs: f64,
    scale_y_crs: f64,
    /// CRS coordinates of the map centre.
    centre_crs: (f64, f64),
    /// CRS units per ground metre, east and north, at the map centre.
    crs_per_m: (f64, f64),
    true_north_deg: f64,
    /// Home in metres east/north of the map centre.
    home_m: (f64, f64),
}

impl Map {
    /// Opens a map: a GeoTIFF (detected by content) with its georeference, or
    /// a PNG/JPEG (or TIFF without georeference) with the ground sampling
    /// distance `gsd_m` (metres per pixel, square pixels).
    ///
    /// # Errors
    /// [`Error::NoGeoreference`] when the file has no georeference and
    /// `gsd_m` is `None`; [`Error::InvalidParameter`] for a `gsd_m` that is not
    /// positive and finite, or given for a georeferenced GeoTIFF; the errors
    /// of [`Map::from_geotiff`] and [`Map::from_png_jpeg`].
    pub fn open(path: &Path, gsd_m: Option<f64>) -> Result<Map> {
        if geotiff::is_tiff(path)? {
            let tif = geotiff::read_geotiff(path)?;
            return match (tif.georeference.is_some(), gsd_m) {
                (true, None) => Map::from_decoded_geotiff(path, tif),
                (true, Some(g)) => Err(Error::invalid(
                    "gsd-m",
                    g,
                    format!(
                        "map {} is georeferenced; --gsd-m is only for maps without one",
                        path.display()
                    ),
                )),
                (false, Some(g)) => {
                    check_gsd(g)?;
                    Ok(Map::unreferenced(path, tif.image, tif.nodata_mask, g))
                }
                (false, None) => Err(Error::NoGeoreference {
                    path: path.to_path_buf(),
                }),
            };
        }
        match gsd_m {
            Some(g) => Map::from_png_jpeg(path, g),
            None => Err(Error::NoGeoreference {
                path: path.to_path_buf(),
            }),
        }
    }

    /// Reads a PNG or JPEG orthophoto (north up) with a ground sampling
    /// distance `gsd_m` (metres per pixel). Colour is converted by BT.601
    /// luma (`0.299 R + 0.587 G + 0.114 B`) to [0, 1]; alpha is ignored.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when `gsd_m` is not positive and finite;
    /// [`Error::Io`] / [`Error::ImageDecode`] naming the file;
    /// [`Error::InputLimit`] over the map pixel budget.
    pub fn from_png_jpeg(path: &Path, gsd_m: f64) -> Result<Map> {
        check_gsd(gsd_m)?;
        let img = crate::io::limits::read_png_jpeg(path, crate::io::limits::ImageRole::Map)?;
        let rgb = img.to_rgb32f();
        let (w, h) = (rgb.width() as usize, rgb.height() as usize);
        let data = rgb
            .pixels()
            .map(|p| 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2])
            .collect();
        let image = GrayImage::new(w, h, data)?;
        Ok(Map::unreferenced(path, image, None, gsd_m))
    }

    /// Reads a GeoTIFF map with its georeference (see [`crate::io::geotiff`]
    /// for bands, value scaling and nodata).
    ///
    /// # Errors
    /// [`Error::NoGeoreference`] when the file has no georeference;
    /// [`Error::GeoTiff`] / [`Error::Io`] naming the file.
    pub fn from_geotiff(path: &Path) -> Result<Map> {
        let tif = geotiff::read_geotiff(path)?;
        Map::from_decoded_geotiff(path, tif)
    }

    /// Builds a map from a decoded GeoTIFF.
    ///
    /// # Errors
    /// [`Error::NoGeoreference`] when it has no georeference,
    /// [`Error::GeoTiff`] when its centre cannot be converted to lat/lon.
    pub fn from_decoded_geotiff(path: &Path, tif: GeoTiff) -> Result<Map> {
        let Some(g) = tif.georeference else {
            return Err(Error::NoGeoreference {
                path: path.to_path_buf(),
            });
        };
        let crs = match (g.model_type, g.epsg) {
            (ModelType::Geographic, epsg) => Crs::Geographic { epsg },
            (ModelType::Projected, epsg) => Crs::projected(epsg),
            (ModelType::Other(_), Some(c @ 4000..=4999)) => Crs::Geographic { epsg: Some(c) },
            (ModelType::Other(_), epsg) => Crs::projected(epsg),
        };
        let (w, h) = (tif.image.width() as f64, tif.image.height() as f64);
        let centre_crs = (
            g.x0 + g.scale_x * (w - 1.0) / 2.0,
            g.y0 - g.scale_y * (h - 1.0) / 2.0,
        );
        let (crs_per_m, true_north_deg) = match crs.to_lat_lon(centre_crs.0, centre_crs.1) {
            Some((lat, lon)) => {
                if lat.is_nan() || lat.abs() >= 89.0 {
                    return Err(Error::GeoTiff {
                        path: path.to_path_buf(),
                        message: format!("map centre latitude {lat:.3}° is not usable"),
                    });
                }
                local_scale(&crs, lat, lon)
            }
            None if crs.is_geographic()
                || matches!(crs, Crs::Utm { .. } | Crs::WebMercator { .. }) =>
            {
                return Err(Error::GeoTiff {
                    path: path.to_path_buf(),
                    message: format!("cannot locate the map centre {centre_crs:?} in {crs}"),
                });
            }
            None => ((1.0, 1.0), 0.0),
        };
        Ok(Map {
            path: path.to_path_buf(),
            image: tif.image,
            nodata_mask: tif.nodata_mask,
            crs,
            x0_crs: g.x0,
            y0_crs: g.y0,
            scale_x_crs: g.scale_x,
            scale_y_crs: g.scale_y,
            centre_crs,
            crs_per_m,
            true_north_deg,
            home_m: (0.0, 0.0),
        })
    }

    /// A map from a raster and a ground sampling distance, without
    /// georeference (the local frame is the only frame). `gsd_m` must be
    /// positive and finite (not checked here).
    fn unreferenced(
        path: &Path,
        image: GrayImage,
        nodata_mask: Option<Vec<bool>>,
        gsd_m: f64,
    ) -> Map {
        let (w, h) = (image.width() as f64, image.height() as f64);
        Map {
            path: path.to_path_buf(),
            image,
            nodata_mask,
            crs: Crs::Unreferenced,
            x0_crs: 0.0,
            y0_crs: 0.0,
            scale_x_crs: gsd_m,
            scale_y_crs: gsd_m,
            centre_crs: (gsd_m * (w - 1.0) / 2.0, -gsd_m * (h - 1.0) / 2.0),
            crs_per_m: (1.0, 1.0),
            true_north_deg: 0.0,
            home_m: (0.0, 0.0),
        }
    }

    /// Wraps an in-memory raster as a map without georeference, with a ground
    /// sampling distance `gsd_m` and a name used in error messages.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when `gsd_m` is not positive and finite, or
    /// the mask's length is not the image's pixel count.
    pub fn from_image(
        name: impl Into<PathBuf>,
        image: GrayImage,
        nodata_mask: Option<Vec<bool>>,
        gsd_m: f64,
    ) -> Result<Map> {
        check_gsd(gsd_m)?;
        if let Some(m) = &nodata_mask
            && m.len() != image.pixels().len()
        {
            return Err(Error::invalid(
                "nodata_mask",
                m.len(),
                format!("must have one entry per pixel ({})", image.pixels().len()),
            ));
        }
        Ok(Map::unreferenced(&name.into(), image, nodata_mask, gsd_m))
    }

    /// The same map with home moved to the local point (`x_m`, `y_m`) of the
    /// current frame; that point becomes (0, 0).
    pub fn with_home_local(mut self, x_m: f64, y_m: f64) -> Map {
        self.home_m = (self.home_m.0 + x_m, self.home_m.1 + y_m);
        self
    }

    /// The same map with home moved to a WGS-84 point.
    ///
    /// # Errors
    /// [`Error::Crs`] when the map's CRS has no lat/lon conversion;
    /// [`Error::InvalidParameter`] for a non-finite or out-of-range lat/lon.
    pub fn with_home_lat_lon(self, lat_deg: f64, lon_deg: f64) -> Result<Map> {
        let (x, y) = self.local_from_lat_lon(lat_deg, lon_deg)?;
        Ok(self.with_home_local(x, y))
    }

    /// The file the map was read from (or the name it was given).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The grayscale raster, row 0 north.
    pub fn image(&self) -> &GrayImage {
        &self.image
    }

    /// Row-major nodata mask (`true` = nodata), if the map has nodata pixels.
    pub fn nodata_mask(&self) -> Option<&[bool]> {
        self.nodata_mask.as_deref()
    }

    /// `true` when pixel (`col`, `row`) is nodata. Panics like
    /// [`GrayImage::get`] outside the raster.
    pub fn is_nodata(&self, col: usize, row: usize) -> bool {
        assert!(col < self.width() && row < self.height());
        self.nodata_mask
            .as_ref()
            .is_some_and(|m| m[row * self.image.width() + col])
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.image.width()
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.image.height()
    }

    /// The map's CRS.
    pub fn crs(&self) -> Crs {
        self.crs
    }

    /// Ground sampling distance along x (east), metres per pixel.
    pub fn gsd_x_m(&self) -> f64 {
        self.scale_x_crs / self.crs_per_m.0
    }

    /// Ground sampling distance along y (north), metres per pixel.
    pub fn gsd_y_m(&self) -> f64 {
        self.scale_y_crs / self.crs_per_m.1
    }

    /// Pixel size in the CRS's own units (ModelPixelScale): (x, y).
    pub fn pixel_scale_crs(&self) -> (f64, f64) {
        (self.scale_x_crs, self.scale_y_crs)
    }

    /// CRS coordinates of the centre of pixel (0, 0).
    pub fn origin_crs(&self) -> (f64, f64) {
        (self.x0_crs, self.y0_crs)
    }

    /// CRS coordinates of the map centre.
    pub fn centre_crs(&self) -> (f64, f64) {
        self.centre_crs
    }

    /// CRS units per ground metre at the map centre, (east, north): the
    /// point scale factor (UTM ≈ 0.9996…1.001, Web Mercator ≈ 1/cos φ;
    /// geographic: degrees per metre). 1 for unreferenced maps.
    pub fn crs_per_m(&self) -> (f64, f64) {
        self.crs_per_m
    }

    /// Direction of true north in the local frame at the map centre, degrees
    /// clockwise from the local +y axis (grid north): a true heading h is the
    /// local heading `h + true_north_deg()`. 0 for geographic, Web Mercator
    /// and unreferenced maps.
    pub fn true_north_deg(&self) -> f64 {
        self.true_north_deg
    }

    /// Local (x, y) in metres of pixel coordinates (integers at pixel
    /// centres).
    pub fn local_from_pixel(&self, col: f64, row: f64) -> (f64, f64) {
        let x = self.x0_crs + col * self.scale_x_crs;
        let y = self.y0_crs - row * self.scale_y_crs;
        self.local_from_crs(x, y)
    }

    /// Pixel coordinates (col, row) of a local point (integers at pixel
    /// centres; may be outside the raster).
    pub fn pixel_from_local(&self, x_m: f64, y_m: f64) -> (f64, f64) {
        let (x, y) = self.crs_from_local(x_m, y_m);
        (
            (x - self.x0_crs) / self.scale_x_crs,
            (self.y0_crs - y) / self.scale_y_crs,
        )
    }

    /// Local (x, y) metres of CRS coordinates.
    pub fn local_from_crs(&self, x: f64, y: f64) -> (f64, f64) {
        (
            (x - self.centre_crs.0) / self.crs_per_m.0 - self.home_m.0,
            (y - self.centre_crs.1) / self.crs_per_m.1 - self.home_m.1,
        )
    }

    /// CRS coordinates of a local point.
    pub fn crs_from_local(&self, x_m: f64, y_m: f64) -> (f64, f64) {
        (
            self.centre_crs.0 + (x_m + self.home_m.0) * self.crs_per_m.0,
            self.centre_crs.1 + (y_m + self.home_m.1) * self.crs_per_m.1,
        )
    }

    /// Local (x, y) metres of a WGS-84 point.
    ///
    /// # Errors
    /// [`Error::Crs`] when the CRS has no lat/lon conversion (unreferenced or
    /// another projected CRS); [`Error::InvalidParameter`] for a latitude
    /// outside ±90°, longitude outside ±180° or a non-finite value.
    pub fn local_from_lat_lon(&self, lat_deg: f64, lon_deg: f64) -> Result<(f64, f64)> {
        if !(lat_deg.is_finite() && lat_deg.abs() <= 90.0) {
            return Err(Error::invalid("lat", lat_deg, "must be within −90..90°"));
        }
        if !(lon_deg.is_finite() && lon_deg.abs() <= 180.0) {
            return Err(Error::invalid("lon", lon_deg, "must be within −180..180°"));
        }
        let (x, y) = self
            .crs
            .from_lat_lon(lat_deg, lon_deg)
            .ok_or_else(|| self.no_lat_lon())?;
        Ok(self.local_from_crs(x, y))
    }

    /// WGS-84 (lat, lon) in degrees of a local point.
    ///
    /// # Errors
    /// [`Error::Crs`] when the CRS has no lat/lon conversion.
    pub fn lat_lon_from_local(&self, x_m: f64, y_m: f64) -> Result<(f64, f64)> {
        let (x, y) = self.crs_from_local(x_m, y_m);
        self.crs.to_lat_lon(x, y).ok_or_else(|| self.no_lat_lon())
    }

    fn no_lat_lon(&self) -> Error {
        Error::Crs {
            map: self.path.clone(),
            message: format!(
                "no lat/lon conversion for {} (supported: geographic, UTM WGS-84 EPSG:326xx/327xx, Web Mercator EPSG:3857)",
                self.crs
            ),
        }
    }

    /// The map's extent in local metres, `[min_x, min_y, max_x, max_y]`, of
    /// the outer pixel edges.
    pub fn bounds_m(&self) -> [f64; 4] {
        let (w, h) = (self.width() as f64, self.height() as f64);
        let (x0, y1) = self.local_from_pixel(-0.5, -0.5);
        let (x1, y0) = self.local_from_pixel(w - 0.5, h - 0.5);
        [x0, y0, x1, y1]
    }

    /// `true` when the local point lies on the map (within its outer pixel
    /// edges).
    pub fn contains_local(&self, x_m: f64, y_m: f64) -> bool {
        let (c, r) = self.pixel_from_local(x_m, y_m);
        c >= -0.5 && r >= -0.5 && c <= self.width() as f64 - 0.5 && r <= self.height() as f64 - 0.5
    }

    /// [`Error::OutsideMap`] for a point.
    pub(crate) fn outside(&self, what: impl Into<String>, x_m: f64, y_m: f64) -> Error {
        Error::OutsideMap {
            map: self.path.clone(),
            what: what.into(),
            x_m,
            y_m,
            bounds_m: self.bounds_m(),
        }
    }
}

fn check_gsd(gsd_m: f64) -> Result<()> {
    if gsd_m.is_finite() && gsd_m > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            "gsd-m",
            gsd_m,
            "ground sampling distance must be positive and finite (metres per pixel)",
        ))
    }
}

/// CRS units per ground metre (east, north) and the direction of true north
/// (degrees clockwise from grid north) at a point, by central differences of
/// the forward projection over ±10 m of ground.
fn local_scale(crs: &Crs, lat_deg: f64, lon_deg: f64) -> ((f64, f64), f64) {
    let (m, n) = wgs84_radii_m(lat_deg);
    let d = 10.0;
    let dlat = (d / m).to_degrees();
    let dlon = (d / (n * lat_deg.to_radians().cos())).to_degrees();
    let p = |lat: f64, lon: f64| crs.from_lat_lon(lat, lon).unwrap_or((0.0, 0.0));
    let (ex1, ey1) = p(lat_deg, lon_deg + dlon);
    let (ex0, ey0) = p(lat_deg, lon_deg - dlon);
    let (nx1, ny1) = p(lat_deg + dlat, lon_deg);
    let (nx0, ny0) = p(lat_deg - dlat, lon_deg);
    let kx = (ex1 - ex0).hypot(ey1 - ey0) / (2.0 * d);
    let ky = (nx1 - nx0).hypot(ny1 - ny0) / (2.0 * d);
    let north = (nx1 - nx0).atan2(ny1 - ny0).to_degrees();
    ((kx, ky), north)
}
