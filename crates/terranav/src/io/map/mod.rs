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
use crate::io::geotiff::{self, GeoRaster, GeoReference, GeoTiff, ModelType, RasterOptions};
use crate::io::tiff::Band;

mod crs;
mod raster;

use crs::local_scale;
pub use crs::{
    Crs, WGS84_A_M, WGS84_F, transverse_mercator, utm_central_meridian_deg, utm_from_lat_lon,
    web_mercator_from_lat_lon, wgs84_radii_m,
};
pub use raster::MapBlock;
use raster::Raster;

/// An orthophoto map: a grayscale raster with its georeference in the local
/// frame (see the module doc). A TIFF map is read by window on demand
/// (through the TIFF reader's bounded block cache, shared by the clones of
/// a map), so it may be larger than memory; a PNG/JPEG map is decoded
/// into memory (those formats have no windows, and are small by nature).
#[derive(Clone, Debug)]
pub struct Map {
    path: PathBuf,
    raster: Raster,
    width: usize,
    height: usize,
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
    /// distance `gsd_m` (metres per pixel, square pixels). A TIFF is read by
    /// window on demand; only its header and directories are read here
    /// (and, for a u16 or float file, its samples once for the stretch).
    ///
    /// # Errors
    /// [`Error::NoGeoreference`] when the file has no georeference and
    /// `gsd_m` is `None`; [`Error::InvalidParameter`] for a `gsd_m` that is not
    /// positive and finite, or given for a georeferenced GeoTIFF; the errors
    /// of [`GeoRaster::open`] and [`Map::from_png_jpeg`].
    pub fn open(path: &Path, gsd_m: Option<f64>) -> Result<Map> {
        Map::open_with(path, gsd_m, &RasterOptions::default())
    }

    /// [`Map::open`] with a chosen band and stretch (a TIFF's; a PNG/JPEG
    /// map takes only `band` r, g, b or grey).
    ///
    /// # Errors
    /// As [`Map::open`]; [`Error::UnknownBand`] for a band the file does
    /// not have.
    pub fn open_with(path: &Path, gsd_m: Option<f64>, options: &RasterOptions) -> Result<Map> {
        if geotiff::is_tiff(path)? {
            let limits = crate::io::limits::tiff_limits(crate::io::limits::ImageRole::Map);
            let raster = GeoRaster::open_with_limits(path, options, limits)?;
            return match (raster.georeference().is_some(), gsd_m) {
                (true, None) => Map::from_raster(path, raster),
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
                    let (w, h) = (raster.width(), raster.height());
                    Ok(Map::unreferenced(path, Raster::tiff(raster), (w, h), g))
                }
                (false, None) => Err(Error::NoGeoreference {
                    path: path.to_path_buf(),
                }),
            };
        }
        match gsd_m {
            Some(g) => Map::from_png_jpeg_band(path, g, options.band.as_ref()),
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
        Map::from_png_jpeg_band(path, gsd_m, None)
    }

    fn from_png_jpeg_band(path: &Path, gsd_m: f64, band: Option<&Band>) -> Result<Map> {
        check_gsd(gsd_m)?;
        let img = crate::io::limits::read_png_jpeg(path, crate::io::limits::ImageRole::Map)?;
        let channel = crate::io::frame::channel_of(&img, band, path)?;
        let rgb = img.to_rgb32f();
        let (w, h) = (rgb.width() as usize, rgb.height() as usize);
        let data = match channel {
            None => rgb
                .pixels()
                .map(|p| 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2])
                .collect(),
            Some(c) => rgb.pixels().map(|p| p[c]).collect(),
        };
        let image = GrayImage::new(w, h, data)?;
        Ok(Map::unreferenced(
            path,
            Raster::memory(image, None),
            (w, h),
            gsd_m,
        ))
    }

    /// Opens a GeoTIFF map with its georeference, read by window on demand
    /// (see [`crate::io::geotiff`] for bands, value scaling and nodata).
    ///
    /// # Errors
    /// [`Error::NoGeoreference`] when the file has no georeference;
    /// [`Error::GeoTiff`] / [`Error::Io`] naming the file.
    pub fn from_geotiff(path: &Path) -> Result<Map> {
        let limits = crate::io::limits::tiff_limits(crate::io::limits::ImageRole::Map);
        let raster = GeoRaster::open_with_limits(path, &RasterOptions::default(), limits)?;
        Map::from_raster(path, raster)
    }

    /// A map over an opened raster, with its georeference.
    ///
    /// # Errors
    /// As [`Map::from_decoded_geotiff`].
    pub fn from_raster(path: &Path, raster: GeoRaster) -> Result<Map> {
        let Some(g) = raster.georeference().cloned() else {
            return Err(Error::NoGeoreference {
                path: path.to_path_buf(),
            });
        };
        let size = (raster.width(), raster.height());
        Map::georeferenced(path, Raster::tiff(raster), size, &g)
    }

    /// Builds an in-memory map from a decoded GeoTIFF.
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
        let size = (tif.image.width(), tif.image.height());
        Map::georeferenced(path, Raster::memory(tif.image, tif.nodata_mask), size, &g)
    }

    fn georeferenced(
        path: &Path,
        raster: Raster,
        (width, height): (usize, usize),
        g: &GeoReference,
    ) -> Result<Map> {
        let crs = match (g.model_type, g.epsg) {
            (ModelType::Geographic, epsg) => Crs::Geographic { epsg },
            (ModelType::Projected, epsg) => Crs::projected(epsg),
            (ModelType::Other(_), Some(c @ 4000..=4999)) => Crs::Geographic { epsg: Some(c) },
            (ModelType::Other(_), epsg) => Crs::projected(epsg),
        };
        let (w, h) = (width as f64, height as f64);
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
            raster,
            width,
            height,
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
        raster: Raster,
        (width, height): (usize, usize),
        gsd_m: f64,
    ) -> Map {
        let (w, h) = (width as f64, height as f64);
        Map {
            path: path.to_path_buf(),
            raster,
            width,
            height,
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
        let size = (image.width(), image.height());
        Ok(Map::unreferenced(
            &name.into(),
            Raster::memory(image, nodata_mask),
            size,
            gsd_m,
        ))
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

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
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

/// The local coordinates in `other` of the place at local (x, y) in `map`:
/// the same projected coordinates when both share a CRS (or neither has
/// one), else through latitude and longitude (a second image co-registered
/// with `map`: another band, date or sensor).
///
/// # Errors
/// [`Error::Crs`] when the CRSs differ and one of them has no lat/lon
/// conversion; [`Error::InvalidParameter`] for a place outside the valid
/// latitudes and longitudes.
pub(crate) fn co_registered(map: &Map, other: &Map, x: f64, y: f64) -> Result<(f64, f64)> {
    if std::ptr::eq(map, other) {
        return Ok((x, y));
    }
    if map.crs() == other.crs() {
        let (cx, cy) = map.crs_from_local(x, y);
        return Ok(other.local_from_crs(cx, cy));
    }
    let (lat, lon) = map.lat_lon_from_local(x, y)?;
    other.local_from_lat_lon(lat, lon)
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
