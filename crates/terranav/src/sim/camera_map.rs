//! The image the camera sees when it is not the reference base's map
//! (`[camera] map`, `band`, `stretch`): a second image co-registered with
//! the `[map]` — another band, date or sensor, the change of appearance
//! between the reference and the flight.

use std::path::Path;

use super::camera::{self, CameraModel, Drift, Pose};
use super::{Mission, Scenario};
use crate::error::{Error, Result};
use crate::io::geotiff::{RasterOptions, StretchRule};
use crate::io::map::Map;

/// The image the camera sees when it is not the base's map.
pub(super) struct CameraMap {
    pub(super) map: Map,
    /// Its local frame is the mission's ([`Mission::with_camera_map`]);
    /// else it is co-registered through the georeferences.
    pub(super) same_frame: bool,
}

impl Mission {
    /// The same mission with the camera seeing `map` instead of the base's
    /// map (same local frame): e.g. the terrain changed, or water.
    pub fn with_camera_map(mut self, map: Map) -> Mission {
        self.camera_map = Some(CameraMap {
            map,
            same_frame: true,
        });
        self
    }

    /// The same mission with the camera seeing `map`, a second image
    /// co-registered with the base's map through their georeferences (the
    /// same CRS, or CRSs joined through latitude and longitude; another
    /// band, date or sensor): `[camera] map` of a scenario.
    ///
    /// # Errors
    /// [`Error::OutsideMap`] when the camera footprint plus the offset
    /// search range of a checkpoint or waypoint is not on `map` (the two
    /// images do not overlap where the route flies); [`Error::Crs`] when
    /// the CRSs differ and one has no lat/lon conversion.
    pub fn with_co_registered_camera_map(mut self, map: Map) -> Result<Mission> {
        let c = &self.scenario.camera;
        let cruise = self.route.waypoints()[0].z_m;
        let half = cruise * (c.hfov_deg.to_radians() / 2.0).tan()
            + self.search_radius_m()
            + c.offset_m[0].hypot(c.offset_m[1]);
        let points = self
            .checkpoints
            .iter()
            .map(|c| (c.x_m, c.y_m))
            .chain(self.route.waypoints().iter().map(|w| (w.x_m, w.y_m)));
        camera::check_coverage(&self.map, &map, points, half)?;
        self.camera_map = Some(CameraMap {
            map,
            same_frame: false,
        });
        Ok(self)
    }

    /// The image the camera sees: the base's map, or the one given by
    /// [`Mission::with_camera_map`] or [`Mission::with_co_registered_camera_map`].
    pub fn camera_map(&self) -> &Map {
        self.camera_map.as_ref().map_or(&self.map, |c| &c.map)
    }

    /// The camera's frame for `pose` (in the mission's local frame), from
    /// [`Mission::camera_map`].
    ///
    /// # Errors
    /// As [`camera::render_in`].
    pub fn render_frame(
        &self,
        model: &CameraModel,
        pose: &Pose,
        drift: &Drift,
        rng: &mut impl rand::Rng,
    ) -> Result<crate::GrayImage> {
        // `[camera] offset_m`: the image read that far from the vehicle.
        let [e, n] = self.scenario.camera.offset_m;
        let mut at = *pose;
        at.position_m[0] += e;
        at.position_m[1] += n;
        let pose = &at;
        match &self.camera_map {
            None => camera::render(&self.map, model, pose, drift, rng),
            Some(c) if c.same_frame => camera::render(&c.map, model, pose, drift, rng),
            Some(c) => camera::render_in(&self.map, &c.map, model, pose, drift, rng),
        }
    }
}

/// The raster options of a band and stretch rule of a scenario (`keys`
/// name them in errors).
pub(super) fn raster_options(
    band: &Option<String>,
    stretch: &Option<String>,
    keys: (&str, &str),
    text: &str,
    path: &Path,
) -> Result<RasterOptions> {
    Ok(RasterOptions {
        band: match band {
            Some(b) => Some(
                b.parse()
                    .map_err(|e: Error| Scenario::error(text, path, keys.0, e.to_string()))?,
            ),
            None => None,
        },
        stretch: None,
        rule: match stretch {
            Some(r) => r
                .parse()
                .map_err(|e: Error| Scenario::error(text, path, keys.1, e.to_string()))?,
            None => StretchRule::default(),
        },
    })
}

/// The image of `[camera] map`, `band`, `stretch` (`None` when none is
/// set: the camera sees the `[map]`). Without `map` it is the `[map]`'s
/// file (with its `gsd_m`) read with the camera's band and stretch, each
/// defaulting to the `[map]`'s; with `map`, the defaults are gray (or
/// luma) and `percentile`.
pub(super) fn open_camera_map(s: &Scenario, text: &str, path: &Path) -> Result<Option<Map>> {
    let c = &s.camera;
    if c.map.is_none() && c.band.is_none() && c.stretch.is_none() {
        return Ok(None);
    }
    let (file, gsd, band, stretch) = match &c.map {
        Some(m) => (m, None, &c.band, &c.stretch),
        None => (
            &s.map.path,
            s.map.gsd_m,
            if c.band.is_some() {
                &c.band
            } else {
                &s.map.band
            },
            if c.stretch.is_some() {
                &c.stretch
            } else {
                &s.map.stretch
            },
        ),
    };
    let options = raster_options(band, stretch, ("camera.band", "camera.stretch"), text, path)?;
    let map = Map::open_with(file, gsd, &options).map_err(|e| {
        let key = match e {
            Error::UnknownBand { .. } => "camera.band",
            _ => "camera.map",
        };
        Scenario::error(text, path, key, e.to_string())
    })?;
    Ok(Some(map))
}
