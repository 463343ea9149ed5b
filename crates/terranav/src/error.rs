//! The library's one error type.
//!
//! Variants are sorted by who is at fault: the caller's data (images, signals,
//! configuration values), then the environment (files).

use std::path::PathBuf;

/// Result with the library's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in terranav on user data.
///
/// The library never panics on user data; each variant carries what a user
/// needs to find the cause (the file, field or value).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An image has no pixels.
    #[error("image has no pixels ({width}×{height})")]
    EmptyImage {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
    },
    /// The pixel buffer does not match the stated dimensions.
    #[error("pixel buffer has {len} values, expected {width}×{height} = {}", width * height)]
    PixelBufferSize {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
        /// Number of values given.
        len: usize,
    },
    /// A pixel value is NaN or infinite.
    #[error("pixel ({x}, {y}) is not finite ({value})")]
    NonFinitePixel {
        /// Column.
        x: usize,
        /// Row.
        y: usize,
        /// The offending value.
        value: f32,
    },
    /// The working area has (almost) no contrast: water, a uniform field, haze
    /// or a blank frame. Brightness normalisation would divide by σ ≈ 0, so the
    /// frame carries no structural signal.
    #[error(
        "flat terrain: the working area has no contrast (σ = {std_dev:.3e}); water, a uniform field or a blank frame carries no structural signal"
    )]
    FlatTerrain {
        /// Standard deviation of the working area before normalisation.
        std_dev: f64,
    },
    /// A structural signal with no samples.
    #[error("structural signal is empty")]
    EmptySignal,
    /// A structural signal with a NaN or infinite sample.
    #[error("structural signal sample S({index}) is not finite ({value})")]
    NonFiniteSignal {
        /// Index t of the sample.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// Two signals or feature vectors that must have equal length do not.
    #[error("length mismatch: reference has {reference} values, observed has {observed}")]
    LengthMismatch {
        /// Length of the reference.
        reference: usize,
        /// Length of the observed signal.
        observed: usize,
    },
    /// A configuration or argument value is out of its valid range.
    #[error("invalid {field} = {value}: {reason}")]
    InvalidParameter {
        /// Name of the field or option (as the user wrote it, e.g. `size`).
        field: String,
        /// The value given.
        value: String,
        /// What is expected instead.
        reason: String,
    },
    /// A recognition method name that is not one of the six.
    #[error(
        "unknown recognition method {name:?}: expected one of am, dm, dtw, ddtw, ft, wt (or all)"
    )]
    UnknownMethod {
        /// The name given.
        name: String,
    },
    /// A method named twice in a list.
    #[error("recognition method {name:?} is listed twice")]
    DuplicateMethod {
        /// The repeated name.
        name: String,
    },
    /// A linearisation operator name that is not known.
    #[error("unknown linearisation {name:?}: expected one of raster, snake, hilbert, profiles")]
    UnknownLinearization {
        /// The name given.
        name: String,
    },
    /// An image file could not be decoded.
    #[error("cannot decode image {}: {source}", path.display())]
    ImageDecode {
        /// The file.
        path: PathBuf,
        /// What the decoder said.
        #[source]
        source: image::ImageError,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A plot could not be drawn or written.
    #[error("cannot draw plot {}: {message}", path.display())]
    Plot {
        /// The output file.
        path: PathBuf,
        /// What the plotting backend said.
        message: String,
    },
    /// Too much of the working area falls outside the camera frame (after
    /// geometric correction), where it could only be filled by replicating
    /// the frame's border: the frame was taken lower than the altitude its
    /// ground sampling distance needs, the view is tilted too far, or the
    /// working area is too large for the heading.
    #[error(
        "working area is {:.0}% outside the frame (at most {:.0}% allowed): fly higher, choose a larger gsd_m or a smaller working_area.fraction",
        outside_fraction * 100.0,
        limit * 100.0
    )]
    WorkingAreaOutsideFrame {
        /// Share of the working area outside the frame, in [0, 1].
        outside_fraction: f64,
        /// The largest share accepted.
        limit: f64,
    },
    /// A TIFF/GeoTIFF file could not be decoded, or its georeference is not
    /// usable.
    #[error("GeoTIFF {}: {message}", path.display())]
    GeoTiff {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A TIFF file uses a layout or coding this reader does not support; it
    /// is refused rather than read with wrong pixels.
    #[error("TIFF {}: {feature} is not supported", path.display())]
    TiffUnsupported {
        /// The file.
        path: PathBuf,
        /// The feature, with the tag and value that declare it.
        feature: String,
    },
    /// A TIFF file declares a size beyond a limit of the reader (a guard
    /// against decompression bombs and absurd headers).
    #[error("TIFF {}: {what} is {value}, over the limit {limit} ({name})", path.display())]
    TiffLimit {
        /// The file.
        path: PathBuf,
        /// What was declared, e.g. `decoded size of tile 3`.
        what: String,
        /// The declared value.
        value: u64,
        /// The limit.
        limit: u64,
        /// Name of the limit, e.g. `Limits::max_block_bytes`.
        name: String,
    },
    /// A user file is over one of the input limits of
    /// [`crate::io::limits`] (a decompression bomb, or a file far larger
    /// than any real one): refused before the allocation it would cause.
    #[error(
        "{}: {what} is {value} {unit}, over the limit of {limit} {unit} ({name})",
        path.display()
    )]
    InputLimit {
        /// The file.
        path: PathBuf,
        /// What was declared or found, e.g. `the declared image size
        /// 60000×60000`.
        what: String,
        /// Its size.
        value: u64,
        /// The limit.
        limit: u64,
        /// Unit of both, e.g. `px`, `bytes`.
        unit: String,
        /// Name of the limit and how to raise it, e.g. `the frame pixel
        /// budget InputLimits::max_frame_pixels; raise it with
        /// --max-frame-mpx`.
        name: String,
    },
    /// A band selector (`r`, `g`, `b`, `nir`, `grey` or an index) names no
    /// band of a raster.
    #[error("{}: band {band:?} cannot be resolved: {reason}", path.display())]
    UnknownBand {
        /// The file.
        path: PathBuf,
        /// The selector as given.
        band: String,
        /// Why, listing the bands the file has.
        reason: String,
    },
    /// A map has no georeference and no ground sampling distance was given.
    #[error("map {} has no georeference; pass --gsd-m", path.display())]
    NoGeoreference {
        /// The map file.
        path: PathBuf,
    },
    /// A CSV file (route, preliminary flight) has a bad header, row or field.
    #[error("{}:{line}: {message}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line number (0 when the file as a whole is at fault).
        line: usize,
        /// What is wrong, naming the column where one is at fault.
        message: String,
    },
    /// A camera footprint, or a route waypoint, is not inside the map.
    #[error(
        "{what} at local ({x_m:.2}, {y_m:.2}) m leaves map {} (extent x {:.2}..{:.2} m, y {:.2}..{:.2} m)",
        map.display(), bounds_m[0], bounds_m[2], bounds_m[1], bounds_m[3]
    )]
    OutsideMap {
        /// The map file.
        map: PathBuf,
        /// What left the map, e.g. `footprint` or `waypoint on line 4 of route.csv`.
        what: String,
        /// The point, local x (east), metres.
        x_m: f64,
        /// The point, local y (north), metres.
        y_m: f64,
        /// The map's extent in local metres: `[min_x, min_y, max_x, max_y]`.
        bounds_m: [f64; 4],
    },
    /// A camera footprint covers too many nodata pixels of the map.
    #[error(
        "footprint at local ({x_m:.2}, {y_m:.2}) m covers {:.1} % nodata pixels of map {} (at most {:.1} % allowed)",
        fraction * 100.0, map.display(), max_fraction * 100.0
    )]
    NoData {
        /// The map file.
        map: PathBuf,
        /// Footprint centre, local x (east), metres.
        x_m: f64,
        /// Footprint centre, local y (north), metres.
        y_m: f64,
        /// Fraction of output pixels that touch nodata.
        fraction: f64,
        /// The allowed fraction.
        max_fraction: f64,
    },
    /// A coordinate transformation is not available for a map's CRS.
    #[error("map {}: {message}", map.display())]
    Crs {
        /// The map file.
        map: PathBuf,
        /// What is not supported.
        message: String,
    },
    /// A circular-shift family was asked for. A circular (wrap-around) shift
    /// leaves the Fourier magnitude spectrum of a raster signal unchanged, so
    /// FT would look perfectly stable; real camera motion brings new terrain
    /// in at one edge instead.
    #[error(
        "circular-shift families are refused: a circular shift leaves the Fourier magnitude spectrum unchanged, so FT would look perfectly stable; use crop (equal-size windows of the base, non-circular)"
    )]
    CircularShiftFamily,
    /// Every distance of a family is zero: the method does not see the
    /// transformation at all, so no adequacy criterion is defined.
    #[error(
        "degenerate family{context}: all {n}+{n} distances D(S_0, S_j) are zero, so the method cannot see the transformation and no adequacy criterion is defined"
    )]
    DegenerateFamily {
        /// Which method and step, e.g. ` (FT, step 4)`; empty when unknown.
        context: String,
        /// Members on each side.
        n: usize,
    },
    /// A reference base file is damaged or is not a reference base: not an
    /// SQLite database, truncated, failing SQLite's integrity check, or a
    /// blob whose checksum does not match.
    #[error("reference base {} is damaged or not a terranav base: {message}", path.display())]
    BaseCorrupt {
        /// The base file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A reference base lacks one of its tables.
    #[error("reference base {} has no table {table:?}: not a terranav base, or damaged", path.display())]
    BaseMissingTable {
        /// The base file.
        path: PathBuf,
        /// The missing table.
        table: String,
    },
    /// A reference base was written with another schema version.
    #[error(
        "reference base {} has schema version {found}, this terranav reads version {expected}: rebuild it with `terranav base build`",
        path.display()
    )]
    BaseSchemaVersion {
        /// The base file.
        path: PathBuf,
        /// Version in the file.
        found: String,
        /// Version this library reads.
        expected: i64,
    },
    /// A reference base was built with another configuration than the one
    /// asked for.
    #[error(
        "reference base {} was built with {field} = {base}, but the current configuration has {current}: rebuild the base or use its configuration",
        path.display()
    )]
    BaseConfigMismatch {
        /// The base file.
        path: PathBuf,
        /// The first differing field (dotted path, e.g. `signal.size`).
        field: String,
        /// Its value in the base.
        base: String,
        /// Its value in the current configuration.
        current: String,
    },
    /// An SQLite operation on a reference base failed.
    #[error("reference base {}: {message}", path.display())]
    Database {
        /// The base file.
        path: PathBuf,
        /// What SQLite said.
        message: String,
    },
    /// A scenario file (simulation) has a syntax error, an unknown key, a
    /// wrong type or a value out of range, or names a map or route that
    /// cannot be used.
    #[error(
        "scenario {}{}{}: {message}",
        path.display(),
        line.map(|l| format!(", line {l}")).unwrap_or_default(),
        if key.is_empty() { String::new() } else { format!(", key {key}") }
    )]
    Scenario {
        /// The scenario file.
        path: PathBuf,
        /// 1-based line, when known.
        line: Option<usize>,
        /// The key (`section.name`), when known.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A MAVLink link (socket or serial port) could not be opened or used.
    #[error("MAVLink link {address}: {source}")]
    Link {
        /// The connection string, e.g. `udpin:127.0.0.1:14550`.
        address: String,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
}

impl Error {
    /// Shorthand for [`Error::InvalidParameter`].
    pub fn invalid(
        field: impl Into<String>,
        value: impl ToString,
        reason: impl Into<String>,
    ) -> Self {
        Error::InvalidParameter {
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}
