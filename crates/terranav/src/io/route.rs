//! Routes (waypoint CSVs), checkpoints along them, and the preliminary
//! flight's frame list.
//!
//! # CSV format
//!
//! Comma-separated, one header line naming the columns (any order), then one
//! row per waypoint. `#` starts a comment to the end of the line; blank lines
//! and whitespace around fields are ignored. Errors name the file, the line
//! and the column.
//!
//! - Route in local metres (see [`crate::io::map`] for the frame):
//!   `x_m,y_m,z_m`: east, north, height above the ground, from home.
//! - Route in WGS-84: `lat,lon,alt_m` (degrees, degrees, metres above the
//!   ground), converted with a georeferenced [`Map`].
//! - Checkpoints listed by the user, in route order:
//!   `x_m,y_m[,z_m][,name]` or `lat,lon[,alt_m][,name]`
//!   ([`read_checkpoints`]).
//! - The preliminary flight (paper §3.6): `image,x_m,y_m,z_m,heading_deg`
//!   or `image,lat,lon,alt_m,heading_deg`, optionally `roll_deg,pitch_deg`;
//!   image paths relative to the CSV's folder ([`read_flight`]).
//!
//! Example:
//!
//! ```text
//! # survey leg, 100 m above home
//! x_m, y_m, z_m
//! 0,   0,   100
//! 400, 0,   100
//! 400, 300, 120
//! ```

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::io::map::Map;

/// One waypoint in local metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Waypoint {
    /// East of home, metres.
    pub x_m: f64,
    /// North of home, metres.
    pub y_m: f64,
    /// Height above the ground, metres.
    pub z_m: f64,
}

/// A route: a polyline of at least two waypoints in local metres, with
/// positive horizontal length.
#[derive(Clone, Debug, PartialEq)]
pub struct Route {
    waypoints: Vec<Waypoint>,
    /// Where each waypoint came from (file, line), for error messages.
    source: Option<PathBuf>,
    lines: Vec<usize>,
}

/// A checkpoint: a point on the route where a reference image is taken.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Checkpoint {
    /// Sequence number along the route, from 0.
    pub seq: usize,
    /// East of home, metres.
    pub x_m: f64,
    /// North of home, metres.
    pub y_m: f64,
    /// Height above the ground, metres (linear along each leg).
    pub z_m: f64,
    /// Direction of travel, degrees clockwise from north, in [0, 360).
    pub heading_deg: f64,
    /// Horizontal distance along the route from its start, metres.
    pub distance_m: f64,
}

impl Route {
    /// A route from waypoints.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for an empty route, a single waypoint, a
    /// non-finite coordinate, or a route whose waypoints all share one
    /// horizontal position.
    pub fn new(waypoints: Vec<Waypoint>) -> Result<Route> {
        let lines = (1..=waypoints.len()).collect();
        Route::with_source(waypoints, None, lines)
    }

    fn with_source(
        waypoints: Vec<Waypoint>,
        source: Option<PathBuf>,
        lines: Vec<usize>,
    ) -> Result<Route> {
        let name = source
            .as_ref()
            .map_or_else(|| "route".to_string(), |p| p.display().to_string());
        match waypoints.len() {
            0 => return Err(Error::invalid("route", name, "has no waypoints")),
            1 => {
                return Err(Error::invalid(
                    "route",
                    name,
                    "has a single waypoint; a route needs at least two",
                ));
            }
            _ => {}
        }
        if let Some(i) = waypoints
            .iter()
            .position(|w| !(w.x_m.is_finite() && w.y_m.is_finite() && w.z_m.is_finite()))
        {
            return Err(Error::invalid(
                "route",
                name,
                format!("waypoint {} has a non-finite coordinate", i + 1),
            ));
        }
        let route = Route {
            waypoints,
            source,
            lines,
        };
        if route.length_m() <= 0.0 {
            return Err(Error::invalid(
                "route",
                name,
                "has zero horizontal length (all waypoints at one point)",
            ));
        }
        Ok(route)
    }

    /// Reads a route CSV: `x_m,y_m,z_m` in local metres, or `lat,lon,alt_m`
    /// converted by `map` (which must then be georeferenced).
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be read; [`Error::Csv`] naming the
    /// line and column of a bad header, row or field, or a `lat,lon,alt_m`
    /// route without a map that can convert lat/lon; the errors of
    /// [`Route::new`] for an empty or one-point route.
    pub fn read_csv(path: &Path, map: Option<&Map>) -> Result<Route> {
        let text = crate::io::limits::read_csv_text(path)?;
        Route::parse_csv(&text, path, map)
    }

    /// Parses route CSV text; `path` names it in errors. See
    /// [`Route::read_csv`].
    ///
    /// # Errors
    /// As [`Route::read_csv`].
    pub fn parse_csv(text: &str, path: &Path, map: Option<&Map>) -> Result<Route> {
        let table = Table::parse(text, path)?;
        let local = ["x_m", "y_m", "z_m"];
        let geo = ["lat", "lon", "alt_m"];
        let (is_geo, cols) = if let Some(c) = table.columns(&local) {
            (false, c)
        } else if let Some(c) = table.columns(&geo) {
            (true, c)
        } else {
            return Err(table.header_error(
                "expected the columns x_m,y_m,z_m (local metres) or lat,lon,alt_m (WGS-84)",
            ));
        };
        if is_geo && map.is_none() {
            return Err(Error::Csv {
                path: path.to_path_buf(),
                line: table.header_line,
                message: "a lat,lon,alt_m route needs a georeferenced map (GeoTIFF)".into(),
            });
        }
        let mut waypoints = Vec::with_capacity(table.rows.len());
        let mut lines = Vec::with_capacity(table.rows.len());
        for row in &table.rows {
            let a = table.number(row, cols[0])?;
            let b = table.number(row, cols[1])?;
            let z_m = table.number(row, cols[2])?;
            let (x_m, y_m) = match (is_geo, map) {
                (true, Some(m)) => m.local_from_lat_lon(a, b).map_err(|e| Error::Csv {
                    path: path.to_path_buf(),
                    line: row.line,
                    message: format!("lat {a}, lon {b}: {e}"),
                })?,
                _ => (a, b),
            };
            waypoints.push(Waypoint { x_m, y_m, z_m });
            lines.push(row.line);
        }
        if waypoints.is_empty() {
            return Err(Error::Csv {
                path: path.to_path_buf(),
                line: table.header_line,
                message: "route has no waypoints (only a header)".into(),
            });
        }
        if waypoints.len() == 1 {
            return Err(Error::Csv {
                path: path.to_path_buf(),
                line: lines[0],
                message: "route has a single waypoint; a route needs at least two".into(),
            });
        }
        Route::with_source(waypoints, Some(path.to_path_buf()), lines)
    }

    /// The waypoints, in order.
    pub fn waypoints(&self) -> &[Waypoint] {
        &self.waypoints
    }

    /// The file the route was read from, if any.
    pub fn source(&self) -> Option<&Path> {
        self.source.as_deref()
    }

    /// The return route T⁻¹ (paper §3.6): the same waypoints in reverse
    /// order.
    pub fn reversed(&self) -> Route {
        Route {
            waypoints: self.waypoints.iter().rev().copied().collect(),
            source: self.source.clone(),
            lines: self.lines.iter().rev().copied().collect(),
        }
    }

    /// Horizontal length of the polyline, metres.
    pub fn length_m(&self) -> f64 {
        self.waypoints
            .windows(2)
            .map(|w| (w[1].x_m - w[0].x_m).hypot(w[1].y_m - w[0].y_m))
            .sum()
    }

    /// Checks that every waypoint lies on the map.
    ///
    /// # Errors
    /// [`Error::OutsideMap`] naming the first waypoint (and its line) that
    /// does not.
    pub fn check_inside(&self, map: &Map) -> Result<()> {
        for (i, w) in self.waypoints.iter().enumerate() {
            if !map.contains_local(w.x_m, w.y_m) {
                let what = match &self.source {
                    Some(p) => format!("waypoint on line {} of {}", self.lines[i], p.display()),
                    None => format!("waypoint {}", i + 1),
                };
                return Err(map.outside(what, w.x_m, w.y_m));
            }
        }
        Ok(())
    }

    /// Checkpoints every `spacing_m` metres along the route, all of them:
    /// [`Route::checkpoints_separated`] with no minimum separation.
    ///
    /// # Errors
    /// As [`Route::checkpoints_separated`].
    pub fn checkpoints(&self, spacing_m: f64) -> Result<Vec<Checkpoint>> {
        self.checkpoints_separated(spacing_m, 0.0)
    }

    /// Checkpoints along the route every `spacing_m` metres of horizontal
    /// distance: the first at the start, then at spacing_m, 2·spacing_m, …,
    /// and the last at the end (unless a regular one already falls within
    /// 1 mm of it). Heights are interpolated linearly along each leg; the
    /// heading is the direction of the leg the checkpoint lies on (at a
    /// waypoint, the leg leaving it; at the end, the last leg). Legs of zero
    /// horizontal length are skipped.
    ///
    /// Then a checkpoint closer than `min_separation_m` (horizontal, straight
    /// line) to one already kept is skipped — the start and the end are
    /// always kept (the end unless it returns to within 1 mm of the start),
    /// the rest are considered in route order — and the kept ones are
    /// renumbered 0, 1, … in route order (`distance_m` stays the distance
    /// along the route). Such near-duplicates appear after a turn (30 m
    /// spacing around a 90° corner puts two checkpoints 21 m apart), where
    /// the route passes itself, and in a short last gap. Their references
    /// overlap within the offset search: a frame between them matches both,
    /// so which of the two it is recognised as is a coin flip (its metric
    /// fix is right either way) and κ is near zero. In flight that costs
    /// nothing — frames are localised near a checkpoint's centre, out of
    /// the other's search, and every checkpoint adds fixes — so the default
    /// keeps them all (`min_separation_m = 0`); a base for recognition
    /// statistics (`terranav eval`) should not.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a spacing that is not positive and
    /// finite, or a minimum separation that is negative or not finite.
    pub fn checkpoints_separated(
        &self,
        spacing_m: f64,
        min_separation_m: f64,
    ) -> Result<Vec<Checkpoint>> {
        if !(spacing_m.is_finite() && spacing_m > 0.0) {
            return Err(Error::invalid(
                "spacing",
                spacing_m,
                "checkpoint spacing must be positive and finite (metres)",
            ));
        }
        if !(min_separation_m.is_finite() && min_separation_m >= 0.0) {
            return Err(Error::invalid(
                "min_separation",
                min_separation_m,
                "the minimum checkpoint separation must be ≥ 0 and finite (metres)",
            ));
        }
        let all = self.checkpoints_every(spacing_m);
        if min_separation_m == 0.0 {
            return Ok(all);
        }
        let gap = |a: &Checkpoint, b: &Checkpoint| (a.x_m - b.x_m).hypot(a.y_m - b.y_m);
        let last = all.len() - 1;
        let mut keep = vec![false; all.len()];
        keep[last] = gap(&all[0], &all[last]) >= min_separation_m.min(1e-3);
        keep[0] = true;
        let mut kept: Vec<usize> = (0..all.len()).filter(|&i| keep[i]).collect();
        for i in 1..last {
            if kept
                .iter()
                .all(|&k| gap(&all[k], &all[i]) >= min_separation_m)
            {
                keep[i] = true;
                kept.push(i);
            }
        }
        Ok(all
            .into_iter()
            .zip(keep)
            .filter_map(|(c, k)| k.then_some(c))
            .enumerate()
            .map(|(seq, c)| Checkpoint { seq, ..c })
            .collect())
    }

    /// Every `spacing_m` along the route, the start and the end, unthinned
    /// (spacing checked by the caller).
    fn checkpoints_every(&self, spacing_m: f64) -> Vec<Checkpoint> {
        let total = self.length_m();
        let legs: Vec<(Waypoint, Waypoint, f64, f64)> = {
            let mut start = 0.0;
            self.waypoints
                .windows(2)
                .filter_map(|w| {
                    let len = (w[1].x_m - w[0].x_m).hypot(w[1].y_m - w[0].y_m);
                    let leg = (w[0], w[1], start, len);
                    start += len;
                    (len > 0.0).then_some(leg)
                })
                .collect()
        };
        let mut distances = Vec::new();
        let mut k = 0usize;
        loop {
            let d = k as f64 * spacing_m;
            if d > total - 1e-3 {
                break;
            }
            distances.push(d);
            k += 1;
        }
        distances.push(total);
        let mut out = Vec::with_capacity(distances.len());
        let mut leg_i = 0;
        for (seq, &d) in distances.iter().enumerate() {
            while leg_i + 1 < legs.len() && d >= legs[leg_i + 1].2 {
                leg_i += 1;
            }
            let (a, b, start, len) = legs[leg_i];
            let t = ((d - start) / len).clamp(0.0, 1.0);
            let (dx, dy) = (b.x_m - a.x_m, b.y_m - a.y_m);
            let heading = dx.atan2(dy).to_degrees().rem_euclid(360.0);
            out.push(Checkpoint {
                seq,
                x_m: a.x_m + t * dx,
                y_m: a.y_m + t * dy,
                z_m: a.z_m + t * (b.z_m - a.z_m),
                heading_deg: if heading >= 360.0 { 0.0 } else { heading },
                distance_m: d,
            });
        }
        out
    }
}

/// A checkpoint listed by the user (`terranav base build --checkpoints`),
/// with its name and the line it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct ListedCheckpoint {
    /// The checkpoint: position, height, heading towards the next one
    /// (the last: from the previous one), distance along the list.
    pub checkpoint: Checkpoint,
    /// Its name (empty when the file has no `name` column).
    pub name: String,
    /// Line of the CSV.
    pub line: usize,
}

/// Reads a list of checkpoints, in route order: `x_m,y_m[,z_m][,name]` in
/// local metres or `lat,lon[,alt_m][,name]` (WGS-84, converted by `map`,
/// which must then be georeferenced); columns in any order, no others. A
/// missing height is `default_z_m`. Each checkpoint's heading is the
/// direction to the next one (the last one's from the previous one; a
/// single checkpoint's 0) and `distance_m` the straight-line distance along
/// the list.
///
/// # Errors
/// [`Error::Io`] when the file cannot be read; [`Error::Csv`] naming the
/// line and column of a bad header, field or lat/lon, for a file without
/// rows, or for lat/lon without a map that converts them.
pub fn read_checkpoints(
    path: &Path,
    map: Option<&Map>,
    default_z_m: f64,
) -> Result<Vec<ListedCheckpoint>> {
    let text = crate::io::limits::read_csv_text(path)?;
    let table = Table::parse(&text, path)?;
    let layout = table
        .layout(&["x_m", "y_m"], &["z_m", "name"])
        .map(|c| (false, c))
        .or_else(|| {
            table
                .layout(&["lat", "lon"], &["alt_m", "name"])
                .map(|c| (true, c))
        });
    let Some((geo, (req, opt))) = layout else {
        return Err(table.header_error(
            "expected the columns x_m,y_m[,z_m][,name] (local metres) or lat,lon[,alt_m][,name] (WGS-84)",
        ));
    };
    let mut out: Vec<ListedCheckpoint> = Vec::with_capacity(table.rows.len());
    for row in &table.rows {
        let (x_m, y_m) = table.position(row, (req[0], req[1]), geo, map)?;
        let z_m = match opt[0] {
            Some(c) => table.number(row, c)?,
            None => default_z_m,
        };
        let name = opt[1].map_or(String::new(), |c| row.fields[c].clone());
        let checkpoint = Checkpoint {
            seq: out.len(),
            x_m,
            y_m,
            z_m,
            heading_deg: 0.0,
            distance_m: 0.0,
        };
        out.push(ListedCheckpoint {
            checkpoint,
            name,
            line: row.line,
        });
    }
    if out.is_empty() {
        return Err(Error::Csv {
            path: path.to_path_buf(),
            line: table.header_line,
            message: "no checkpoints (only a header)".into(),
        });
    }
    let mut along = 0.0;
    for i in 0..out.len() {
        if i > 0 {
            let (a, b) = (&out[i - 1].checkpoint, &out[i].checkpoint);
            along += (b.x_m - a.x_m).hypot(b.y_m - a.y_m);
        }
        let (a, b) = match (i.checked_sub(1), out.get(i + 1)) {
            (_, Some(next)) => (out[i].checkpoint, next.checkpoint),
            (Some(prev), None) => (out[prev].checkpoint, out[i].checkpoint),
            (None, None) => (out[i].checkpoint, out[i].checkpoint),
        };
        let (dx, dy) = (b.x_m - a.x_m, b.y_m - a.y_m);
        let heading = if dx == 0.0 && dy == 0.0 {
            0.0
        } else {
            dx.atan2(dy).to_degrees().rem_euclid(360.0) % 360.0
        };
        out[i].checkpoint.heading_deg = heading;
        out[i].checkpoint.distance_m = along;
    }
    Ok(out)
}

/// One frame of the preliminary flight: an image and where it was taken.
#[derive(Clone, Debug, PartialEq)]
pub struct FlightFrame {
    /// The image file (resolved against the CSV's folder).
    pub image: PathBuf,
    /// East of home, metres.
    pub x_m: f64,
    /// North of home, metres.
    pub y_m: f64,
    /// Height above the ground, metres.
    pub z_m: f64,
    /// Camera heading, degrees clockwise from north.
    pub heading_deg: f64,
    /// Roll, degrees, right side down positive (0 when not given).
    pub roll_deg: f64,
    /// Pitch, degrees, nose up positive (0 when not given).
    pub pitch_deg: f64,
    /// Line of the CSV the frame came from.
    pub line: usize,
}

/// The preliminary flight's frames, and the WGS-84 point of the local
/// origin when lat/lon were converted without a map.
#[derive(Clone, Debug, PartialEq)]
pub struct Flight {
    /// The frames in flight order.
    pub frames: Vec<FlightFrame>,
    /// (lat, lon) of local (0, 0) for a lat/lon flight read without a map
    /// (then the first frame's ground point).
    pub origin_lat_lon: Option<(f64, f64)>,
}

/// Reads the preliminary flight's CSV
/// `image,x_m,y_m,z_m,heading_deg[,roll_deg][,pitch_deg]`; image paths are
/// relative to the CSV's folder (absolute paths are kept). See
/// [`read_flight`] for lat/lon.
///
/// # Errors
/// As [`read_flight`].
pub fn read_preliminary_flight(path: &Path) -> Result<Vec<FlightFrame>> {
    Ok(read_flight(path, None)?.frames)
}

/// Reads the preliminary flight's CSV: `image`, the position as
/// `x_m,y_m,z_m` (local metres) or `lat,lon,alt_m` (WGS-84, height above
/// the ground), `heading_deg`, and optionally `roll_deg`, `pitch_deg`;
/// columns in any order. Lat/lon go through `map` when given; without one,
/// local metres are east and north of the first frame by an
/// equirectangular approximation on WGS-84 (as [`crate::io::map`] does
/// for geographic maps), and that point is returned as the origin.
///
/// # Errors
/// [`Error::Io`] when the file cannot be read; [`Error::Csv`] naming the line
/// and column of a bad header, field, or an image file that does not exist,
/// or for a file without rows.
pub fn read_flight(path: &Path, map: Option<&Map>) -> Result<Flight> {
    let text = crate::io::limits::read_csv_text(path)?;
    let table = Table::parse(&text, path)?;
    let extra = ["roll_deg", "pitch_deg"];
    let layout = table
        .layout(&["image", "x_m", "y_m", "z_m", "heading_deg"], &extra)
        .map(|c| (false, c))
        .or_else(|| {
            table
                .layout(&["image", "lat", "lon", "alt_m", "heading_deg"], &extra)
                .map(|c| (true, c))
        });
    let Some((geo, (cols, opt))) = layout else {
        return Err(table.header_error(
            "expected the columns image,x_m,y_m,z_m,heading_deg (or image,lat,lon,alt_m,heading_deg), optionally roll_deg,pitch_deg",
        ));
    };
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut frames = Vec::with_capacity(table.rows.len());
    let mut origin = None;
    for row in &table.rows {
        let name = row.fields[cols[0]].as_str();
        if name.is_empty() {
            return Err(table.field_error(row, cols[0], "empty image path"));
        }
        let image = dir.join(name);
        if !image.is_file() {
            return Err(table.field_error(
                row,
                cols[0],
                &format!("image {} does not exist", image.display()),
            ));
        }
        let (x_m, y_m) = if geo && map.is_none() {
            let lat = table.number(row, cols[1])?;
            let lon = table.number(row, cols[2])?;
            if !(lat.abs() < 89.0 && lon.abs() <= 180.0) {
                return Err(table.field_error(row, cols[1], "lat/lon out of range"));
            }
            let (lat0, lon0) = *origin.get_or_insert((lat, lon));
            let (m, n) = crate::io::map::wgs84_radii_m(lat0);
            (
                (lon - lon0).to_radians() * n * lat0.to_radians().cos(),
                (lat - lat0).to_radians() * m,
            )
        } else {
            table.position(row, (cols[1], cols[2]), geo, map)?
        };
        let angle = |c: Option<usize>| c.map_or(Ok(0.0), |c| table.number(row, c));
        frames.push(FlightFrame {
            image,
            x_m,
            y_m,
            z_m: table.number(row, cols[3])?,
            heading_deg: table.number(row, cols[4])?,
            roll_deg: angle(opt[0])?,
            pitch_deg: angle(opt[1])?,
            line: row.line,
        });
    }
    if frames.is_empty() {
        return Err(Error::Csv {
            path: path.to_path_buf(),
            line: table.header_line,
            message: "preliminary flight has no frames (only a header)".into(),
        });
    }
    Ok(Flight {
        frames,
        origin_lat_lon: origin,
    })
}

/// A parsed CSV: header names and rows of trimmed fields.
struct Table<'a> {
    path: &'a Path,
    header: Vec<String>,
    header_line: usize,
    rows: Vec<Row>,
}

struct Row {
    line: usize,
    fields: Vec<String>,
}

impl<'a> Table<'a> {
    fn parse(text: &str, path: &'a Path) -> Result<Table<'a>> {
        let mut header: Option<(usize, Vec<String>)> = None;
        let mut rows = Vec::new();
        for item in crate::io::limits::csv_lines(text, path) {
            let (line, raw) = item?;
            let content = raw.split('#').next().unwrap_or("").trim();
            let content = content.trim_start_matches('\u{feff}');
            if content.is_empty() {
                continue;
            }
            let fields: Vec<String> = content.split(',').map(|f| f.trim().to_string()).collect();
            match &header {
                None => header = Some((line, fields)),
                Some((_, h)) => {
                    if fields.len() != h.len() {
                        return Err(Error::Csv {
                            path: path.to_path_buf(),
                            line,
                            message: format!(
                                "{} fields, the header has {} ({})",
                                fields.len(),
                                h.len(),
                                h.join(",")
                            ),
                        });
                    }
                    rows.push(Row { line, fields });
                }
            }
        }
        let Some((header_line, header)) = header else {
            return Err(Error::Csv {
                path: path.to_path_buf(),
                line: 0,
                message: "empty file: no header and no rows".into(),
            });
        };
        Ok(Table {
            path,
            header,
            header_line,
            rows,
        })
    }

    /// Indices of exactly these columns (in any order, no others).
    fn columns<const N: usize>(&self, names: &[&str; N]) -> Option<[usize; N]> {
        if self.header.len() != N {
            return None;
        }
        let mut out = [0; N];
        for (k, name) in names.iter().enumerate() {
            out[k] = self
                .header
                .iter()
                .position(|h| h.eq_ignore_ascii_case(name))?;
        }
        Some(out)
    }

    /// Indices of the `required` columns (all present) and of the
    /// `optional` ones (when present), in the given orders; `None` when a
    /// required column is missing or a column is neither.
    fn layout(
        &self,
        required: &[&str],
        optional: &[&str],
    ) -> Option<(Vec<usize>, Vec<Option<usize>>)> {
        let find = |name: &str| {
            self.header
                .iter()
                .position(|h| h.eq_ignore_ascii_case(name))
        };
        let req: Vec<usize> = required.iter().map(|n| find(n)).collect::<Option<_>>()?;
        let opt: Vec<Option<usize>> = optional.iter().map(|n| find(n)).collect();
        let known = req.len() + opt.iter().flatten().count();
        (known == self.header.len()).then_some((req, opt))
    }

    /// Local (x, y) metres of a row's position columns: local metres, or
    /// lat/lon converted by `map`.
    fn position(
        &self,
        row: &Row,
        (ca, cb): (usize, usize),
        geo: bool,
        map: Option<&Map>,
    ) -> Result<(f64, f64)> {
        let a = self.number(row, ca)?;
        let b = self.number(row, cb)?;
        if !geo {
            return Ok((a, b));
        }
        let Some(map) = map else {
            return Err(Error::Csv {
                path: self.path.to_path_buf(),
                line: row.line,
                message: "lat/lon positions need a georeferenced map (GeoTIFF)".into(),
            });
        };
        map.local_from_lat_lon(a, b).map_err(|e| Error::Csv {
            path: self.path.to_path_buf(),
            line: row.line,
            message: format!("lat {a}, lon {b}: {e}"),
        })
    }

    fn header_error(&self, expected: &str) -> Error {
        Error::Csv {
            path: self.path.to_path_buf(),
            line: self.header_line,
            message: format!("header {:?}: {expected}", self.header.join(",")),
        }
    }

    fn field_error(&self, row: &Row, col: usize, message: &str) -> Error {
        Error::Csv {
            path: self.path.to_path_buf(),
            line: row.line,
            message: format!("column {} ({}): {message}", col + 1, self.header[col]),
        }
    }

    fn number(&self, row: &Row, col: usize) -> Result<f64> {
        let text = &row.fields[col];
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(v) => Err(self.field_error(row, col, &format!("{v} is not finite"))),
            Err(_) => Err(self.field_error(row, col, &format!("{text:?} is not a number"))),
        }
    }
}
