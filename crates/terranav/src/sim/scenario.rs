//! The scenario file (TOML): map, route, flight, camera, sensors, wind,
//! GNSS loss, return mode, seeds. Every key has a default except
//! `map.path` and `route.path`; unknown keys are errors. Paths are relative
//! to the scenario file. Every error names the file, the key and its line.
//!
//! ```toml
//! [map]
//! path = "../aerial/spacenet_atlanta_pan_0.5m.tif"   # GeoTIFF, or PNG/JPEG with gsd_m
//! [route]
//! path = "../routes/atlanta_lawnmower.csv"
//! spacing_m = 30            # checkpoint spacing along the route
//! [flight]
//! altitude_m = 50           # above ground (replaces the route's z)
//! speed_m_s = 8
//! return_mode = "reverse"   # T⁻¹, or "direct"
//! [camera]
//! map = "../aerial/other.tif"  # optional: the camera sees a co-registered image
//! band = "g"                # optional: the band of the camera's image
//! [gnss]
//! loss_time_s = 10          # or loss_region = [x_min, y_min, x_max, y_max]
//! [base]
//! flight = "flight.csv"     # optional: references from a preliminary flight's frames
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::sensors::ImuGrade;
use crate::error::{Error, Result};
use crate::nav::ReturnMode;

/// A whole scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// The orthophoto.
    pub map: MapSection,
    /// The route T.
    pub route: RouteSection,
    /// Flight.
    #[serde(default)]
    pub flight: FlightSection,
    /// Camera.
    #[serde(default)]
    pub camera: CameraSection,
    /// IMU.
    #[serde(default)]
    pub imu: ImuSection,
    /// Barometer.
    #[serde(default)]
    pub baro: BaroSection,
    /// Magnetometer.
    #[serde(default)]
    pub magnetometer: MagnetometerSection,
    /// GNSS and its loss.
    #[serde(default)]
    pub gnss: GnssSection,
    /// Wind.
    #[serde(default)]
    pub wind: WindSection,
    /// Vehicle limits.
    #[serde(default)]
    pub vehicle: VehicleSection,
    /// Terrain-aided navigation.
    #[serde(default)]
    pub navigation: NavigationSection,
    /// Pose uncertainty of the recognition.
    #[serde(default)]
    pub recognition: RecognitionSection,
    /// Simulation.
    #[serde(default)]
    pub sim: SimSection,
    /// How the reference base is made.
    #[serde(default)]
    pub base: BaseSection,
}

/// `[base]`: the reference base is cut from the map along the route (the
/// default), or made from a preliminary flight's frames.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BaseSection {
    /// The preliminary flight's CSV (`image,x_m,y_m,z_m,heading_deg
    /// [,roll_deg][,pitch_deg]`, or lat/lon; relative to the scenario):
    /// its frames, geometrically corrected, are the references
    /// ([`crate::io::base::ReferenceBase::from_frames`]).
    pub flight: Option<PathBuf>,
    /// The flight frames' band (an index, r, g, b, nir, grey); default:
    /// gray or luma.
    pub band: Option<String>,
    /// Frames closer than this (metres) to a kept frame are skipped;
    /// default: the offset search range.
    pub min_separation_m: Option<f64>,
    /// Frames below this fraction of the flight's median sharpness are
    /// skipped; default 0.5.
    pub blur_ratio: Option<f64>,
}

/// `[map]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapSection {
    /// Map file (relative to the scenario file).
    pub path: PathBuf,
    /// Ground sampling distance of a map without georeference, m/px.
    #[serde(default)]
    pub gsd_m: Option<f64>,
    /// The band of the map (an index, r, g, b, nir, grey); default: gray,
    /// or the luma of a colour map.
    #[serde(default)]
    pub band: Option<String>,
    /// How a map of more than 8 bits becomes grey levels: `percentile`
    /// (default) or `max`.
    #[serde(default)]
    pub stretch: Option<String>,
}

/// `[route]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RouteSection {
    /// Route CSV (relative to the scenario file).
    pub path: PathBuf,
    /// Checkpoint spacing along the route, metres.
    #[serde(default = "d_spacing")]
    pub spacing_m: f64,
}

fn d_spacing() -> f64 {
    30.0
}

/// `[flight]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FlightSection {
    /// Height above ground of the whole route (replaces the CSV's z), m.
    pub altitude_m: Option<f64>,
    /// Cruise speed, m/s.
    pub speed_m_s: f64,
    /// Waypoint acceptance radius, m.
    pub acceptance_radius_m: f64,
    /// Return along T⁻¹ (`reverse`) or straight home (`direct`).
    pub return_mode: ReturnMode,
    /// The run stops after this simulated time, s.
    pub max_time_s: f64,
}

impl Default for FlightSection {
    fn default() -> Self {
        FlightSection {
            altitude_m: None,
            speed_m_s: 8.0,
            acceptance_radius_m: 2.0,
            return_mode: ReturnMode::Reverse,
            max_time_s: 3600.0,
        }
    }
}

/// `[camera]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraSection {
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Square frame side, pixels.
    pub resolution_px: usize,
    /// Frame rate, Hz (frames are processed near checkpoints only).
    pub rate_hz: f64,
    /// White noise 1σ, grey levels of [0, 1].
    pub noise_sigma: f64,
    /// Gaussian blur σ, pixels.
    pub blur_sigma_px: f64,
    /// Brightness offset drift 1σ, grey levels.
    pub brightness_drift: f64,
    /// Contrast gain drift 1σ.
    pub contrast_drift: f64,
    /// 1σ of the roll/pitch the navigation knows for a frame, degrees.
    pub attitude_sigma_deg: f64,
    /// Switch the camera off (INS and GNSS only).
    pub enabled: bool,
    /// The image the camera sees (relative to the scenario file), when it
    /// is not the `[map]`: a second image co-registered with the `[map]`
    /// (the same CRS, or CRSs joined through latitude and longitude):
    /// another band, date or sensor. The reference base is still cut from
    /// the `[map]`. Default: the `[map]`.
    pub map: Option<PathBuf>,
    /// The band of the camera's image the camera sees (an index, r, g, b,
    /// nir, grey). Default: `map.band` when the camera sees the `[map]`,
    /// else gray, or the luma of a colour image.
    pub band: Option<String>,
    /// How a camera image of more than 8 bits becomes grey levels:
    /// `percentile` or `max`. Default: `map.stretch` when the camera sees
    /// the `[map]`, else `percentile`.
    pub stretch: Option<String>,
    /// [east, north] metres: the camera's image is read this far from
    /// where the vehicle is (its pose shifted, the truth not). With
    /// `[camera] map`, the correction of a measured misregistration of the
    /// two images (an image whose content sits east and south of its
    /// georeference's ground by (e, s) m is read at [e, −s]); with the
    /// `[map]` itself, a base whose map is off by −offset_m (a
    /// georeference error). |offset| ≤ 1000 m. Default [0, 0].
    pub offset_m: [f64; 2],
}

impl Default for CameraSection {
    fn default() -> Self {
        CameraSection {
            hfov_deg: 60.0,
            resolution_px: 128,
            rate_hz: 4.0,
            noise_sigma: 0.02,
            blur_sigma_px: 0.7,
            brightness_drift: 0.05,
            contrast_drift: 0.1,
            attitude_sigma_deg: 0.3,
            enabled: true,
            map: None,
            band: None,
            stretch: None,
            offset_m: [0.0, 0.0],
        }
    }
}

/// `[imu]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuSection {
    /// Grade: perfect, consumer, industrial, tactical.
    pub grade: ImuGrade,
    /// Sample rate, Hz (= the simulation step).
    pub rate_hz: f64,
}

impl Default for ImuSection {
    fn default() -> Self {
        ImuSection {
            grade: ImuGrade::Consumer,
            rate_hz: 100.0,
        }
    }
}

/// `[baro]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BaroSection {
    /// White noise 1σ, m.
    pub sigma_m: f64,
    /// Bias random walk, m/√s.
    pub drift_m_rts: f64,
    /// Rate, Hz.
    pub rate_hz: f64,
}

impl Default for BaroSection {
    fn default() -> Self {
        BaroSection {
            sigma_m: 0.3,
            drift_m_rts: 0.005,
            rate_hz: 10.0,
        }
    }
}

/// `[magnetometer]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MagnetometerSection {
    /// White noise 1σ, degrees.
    pub sigma_deg: f64,
    /// 1σ of the per-run bias, degrees.
    pub bias_sigma_deg: f64,
    /// Rate, Hz.
    pub rate_hz: f64,
}

impl Default for MagnetometerSection {
    fn default() -> Self {
        MagnetometerSection {
            sigma_deg: 2.0,
            bias_sigma_deg: 0.5,
            rate_hz: 10.0,
        }
    }
}

/// `[gnss]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GnssSection {
    /// Horizontal 1σ per axis, m.
    pub sigma_h_m: f64,
    /// Vertical 1σ, m.
    pub sigma_v_m: f64,
    /// Rate, Hz.
    pub rate_hz: f64,
    /// GNSS is lost for good at this time, s (none: never by time).
    pub loss_time_s: Option<f64>,
    /// GNSS is lost for good on entering this rectangle `[x_min, y_min,
    /// x_max, y_max]`, local m.
    pub loss_region: Option<[f64; 4]>,
}

impl Default for GnssSection {
    fn default() -> Self {
        GnssSection {
            sigma_h_m: 1.5,
            sigma_v_m: 3.0,
            rate_hz: 5.0,
            loss_time_s: Some(10.0),
            loss_region: None,
        }
    }
}

/// `[wind]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindSection {
    /// Mean wind (towards) east and north, m/s.
    pub mean_m_s: [f64; 2],
    /// Gust 1σ per axis, m/s.
    pub gust_sigma_m_s: f64,
    /// Gust correlation time, s.
    pub gust_tau_s: f64,
}

impl Default for WindSection {
    fn default() -> Self {
        WindSection {
            mean_m_s: [2.0, 1.0],
            gust_sigma_m_s: 1.0,
            gust_tau_s: 5.0,
        }
    }
}

/// `[vehicle]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleSection {
    /// Largest acceleration, m/s².
    pub max_accel_m_s2: f64,
    /// Largest ground speed, m/s.
    pub max_speed_m_s: f64,
    /// Linear drag, 1/s.
    pub drag_1_s: f64,
}

impl Default for VehicleSection {
    fn default() -> Self {
        VehicleSection {
            max_accel_m_s2: 3.0,
            max_speed_m_s: 15.0,
            drag_1_s: 0.1,
        }
    }
}

/// `[navigation]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NavigationSection {
    /// Offset accuracy of a fix with κ = 1, m (σ = this / √κ).
    pub fix_sigma_m: f64,
    /// Fixes with κ below this are rejected.
    pub min_reliability: f64,
    /// An applied fix farther than this from the truth counts as wrong, m.
    pub wrong_fix_m: f64,
    /// Checkpoints ahead of the last recognised one (in flight order) that
    /// may be recognised.
    pub order_window: usize,
    /// A frame is taken when the estimate is within this fraction of the
    /// offset search range of a gated checkpoint.
    pub trigger_fraction: f64,
}

impl Default for NavigationSection {
    fn default() -> Self {
        NavigationSection {
            fix_sigma_m: 0.5,
            min_reliability: crate::localization::DEFAULT_MIN_RELIABILITY,
            wrong_fix_m: 5.0,
            order_window: 3,
            trigger_fraction: 0.5,
        }
    }
}

/// `[recognition]`: the uncertainty of the heading and altitude that the
/// pose search covers (±3σ, docs/design.md §10). Each key is an override;
/// by default both come from the navigation ([`super::search_pose`]: the
/// estimator's heading σ, the barometer's error).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecognitionSection {
    /// σ of the heading, degrees (0..=45; 0 = trust the heading).
    pub heading_sigma_deg: Option<f64>,
    /// σ of the altitude above ground, a fraction (0..=0.25; 0 = trust it).
    pub altitude_sigma: Option<f64>,
}

/// `[sim]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimSection {
    /// Seed of the first run.
    pub seed: u64,
    /// Number of Monte-Carlo runs (seeds seed, seed + 1, …).
    pub runs: usize,
    /// Trace rate, Hz.
    pub trace_rate_hz: f64,
}

impl Default for SimSection {
    fn default() -> Self {
        SimSection {
            seed: 1,
            runs: 1,
            trace_rate_hz: 10.0,
        }
    }
}

impl Scenario {
    /// Reads and validates a scenario file; its paths are made relative to
    /// the file's folder.
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be read; [`Error::Scenario`]
    /// naming the key and line for a syntax error, an unknown key, a wrong
    /// type or a value out of range.
    pub fn load(path: &Path) -> Result<Scenario> {
        let text = crate::io::limits::read_toml_text(path)?;
        let mut s = Scenario::parse(&text, path)?;
        let dir = path.parent().unwrap_or(Path::new(""));
        s.map.path = dir.join(&s.map.path);
        s.route.path = dir.join(&s.route.path);
        if let Some(f) = &mut s.base.flight {
            *f = dir.join(&*f);
        }
        if let Some(m) = &mut s.camera.map {
            *m = dir.join(&*m);
        }
        Ok(s)
    }

    /// Parses and validates scenario text (`path` names it in errors; paths
    /// are left as written).
    ///
    /// # Errors
    /// As [`Scenario::load`].
    pub fn parse(text: &str, path: &Path) -> Result<Scenario> {
        let s: Scenario = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|r| line_of_offset(text, r.start));
            let message = e.message().to_string();
            let key = message
                .split('`')
                .nth(1)
                .map(str::to_string)
                .unwrap_or_default();
            Error::Scenario {
                path: path.to_path_buf(),
                line,
                key,
                message,
            }
        })?;
        s.validate(text, path)?;
        Ok(s)
    }

    /// The error for `key` (`section.name`) with its line in `text`.
    pub fn error(text: &str, path: &Path, key: &str, message: impl Into<String>) -> Error {
        Error::Scenario {
            path: path.to_path_buf(),
            line: line_of_key(text, key),
            key: key.to_string(),
            message: message.into(),
        }
    }

    fn validate(&self, text: &str, path: &Path) -> Result<()> {
        let err = |key: &str, msg: String| Scenario::error(text, path, key, msg);
        let positive = |key: &str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(err(key, format!("{v} must be positive and finite")))
            }
        };
        let non_negative = |key: &str, v: f64| -> Result<()> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(err(key, format!("{v} must be ≥ 0 and finite")))
            }
        };
        if let Some(g) = self.map.gsd_m {
            positive("map.gsd_m", g)?;
        }
        for (key, band) in [
            ("map.band", &self.map.band),
            ("base.band", &self.base.band),
            ("camera.band", &self.camera.band),
        ] {
            if let Some(b) = band {
                b.parse::<crate::io::tiff::Band>()
                    .map_err(|e| err(key, e.to_string()))?;
            }
        }
        for (key, rule) in [
            ("map.stretch", &self.map.stretch),
            ("camera.stretch", &self.camera.stretch),
        ] {
            if let Some(r) = rule {
                r.parse::<crate::io::geotiff::StretchRule>()
                    .map_err(|e| err(key, e.to_string()))?;
            }
        }
        if self
            .camera
            .map
            .as_ref()
            .is_some_and(|m| m.as_os_str().is_empty())
        {
            return Err(err("camera.map", "must name a file".into()));
        }
        if let Some(d) = self.base.min_separation_m {
            non_negative("base.min_separation_m", d)?;
        }
        if let Some(r) = self.base.blur_ratio {
            non_negative("base.blur_ratio", r)?;
        }
        positive("route.spacing_m", self.route.spacing_m)?;
        if let Some(a) = self.flight.altitude_m {
            positive("flight.altitude_m", a)?;
        }
        positive("flight.speed_m_s", self.flight.speed_m_s)?;
        positive(
            "flight.acceptance_radius_m",
            self.flight.acceptance_radius_m,
        )?;
        positive("flight.max_time_s", self.flight.max_time_s)?;
        let c = &self.camera;
        if !(c.hfov_deg.is_finite() && c.hfov_deg > 0.0 && c.hfov_deg < 180.0) {
            return Err(err(
                "camera.hfov_deg",
                format!("{} must be within (0, 180) degrees", c.hfov_deg),
            ));
        }
        if !(16..=2048).contains(&c.resolution_px) {
            return Err(err(
                "camera.resolution_px",
                format!("{} must be within 16..=2048 pixels", c.resolution_px),
            ));
        }
        positive("camera.rate_hz", c.rate_hz)?;
        non_negative("camera.noise_sigma", c.noise_sigma)?;
        non_negative("camera.blur_sigma_px", c.blur_sigma_px)?;
        non_negative("camera.brightness_drift", c.brightness_drift)?;
        non_negative("camera.contrast_drift", c.contrast_drift)?;
        non_negative("camera.attitude_sigma_deg", c.attitude_sigma_deg)?;
        if !(c.offset_m.iter().all(|v| v.is_finite())
            && c.offset_m[0].hypot(c.offset_m[1]) <= 1000.0)
        {
            return Err(err(
                "camera.offset_m",
                format!(
                    "{:?} must be [east, north] metres, finite, at most 1000 m long",
                    c.offset_m
                ),
            ));
        }
        positive("imu.rate_hz", self.imu.rate_hz)?;
        non_negative("baro.sigma_m", self.baro.sigma_m)?;
        non_negative("baro.drift_m_rts", self.baro.drift_m_rts)?;
        positive("baro.rate_hz", self.baro.rate_hz)?;
        non_negative("magnetometer.sigma_deg", self.magnetometer.sigma_deg)?;
        non_negative(
            "magnetometer.bias_sigma_deg",
            self.magnetometer.bias_sigma_deg,
        )?;
        positive("magnetometer.rate_hz", self.magnetometer.rate_hz)?;
        non_negative("gnss.sigma_h_m", self.gnss.sigma_h_m)?;
        non_negative("gnss.sigma_v_m", self.gnss.sigma_v_m)?;
        positive("gnss.rate_hz", self.gnss.rate_hz)?;
        if let Some(t) = self.gnss.loss_time_s {
            non_negative("gnss.loss_time_s", t)?;
        }
        if let Some(r) = self.gnss.loss_region
            && !(r.iter().all(|v| v.is_finite()) && r[0] < r[2] && r[1] < r[3])
        {
            return Err(err(
                "gnss.loss_region",
                format!("{r:?} must be [x_min, y_min, x_max, y_max] with min < max"),
            ));
        }
        if !self.wind.mean_m_s.iter().all(|v| v.is_finite()) {
            return Err(err("wind.mean_m_s", "must be finite".into()));
        }
        non_negative("wind.gust_sigma_m_s", self.wind.gust_sigma_m_s)?;
        positive("wind.gust_tau_s", self.wind.gust_tau_s)?;
        positive("vehicle.max_accel_m_s2", self.vehicle.max_accel_m_s2)?;
        positive("vehicle.max_speed_m_s", self.vehicle.max_speed_m_s)?;
        non_negative("vehicle.drag_1_s", self.vehicle.drag_1_s)?;
        if self.flight.speed_m_s > self.vehicle.max_speed_m_s {
            return Err(err(
                "flight.speed_m_s",
                format!(
                    "{} exceeds vehicle.max_speed_m_s = {}",
                    self.flight.speed_m_s, self.vehicle.max_speed_m_s
                ),
            ));
        }
        positive("navigation.fix_sigma_m", self.navigation.fix_sigma_m)?;
        non_negative(
            "navigation.min_reliability",
            self.navigation.min_reliability,
        )?;
        positive("navigation.wrong_fix_m", self.navigation.wrong_fix_m)?;
        positive(
            "navigation.trigger_fraction",
            self.navigation.trigger_fraction,
        )?;
        let within = |key: &str, v: f64, max: f64, unit: &str| -> Result<()> {
            if v.is_finite() && (0.0..=max).contains(&v) {
                Ok(())
            } else {
                Err(err(key, format!("{v} must be a σ within 0..={max}{unit}")))
            }
        };
        if let Some(h) = self.recognition.heading_sigma_deg {
            within(
                "recognition.heading_sigma_deg",
                h,
                crate::localization::MAX_HEADING_SIGMA_DEG,
                " degrees",
            )?;
        }
        if let Some(a) = self.recognition.altitude_sigma {
            within(
                "recognition.altitude_sigma",
                a,
                crate::localization::MAX_ALTITUDE_SIGMA,
                " (a fraction of the altitude)",
            )?;
        }
        if self.sim.runs == 0 {
            return Err(err("sim.runs", "must be ≥ 1".into()));
        }
        positive("sim.trace_rate_hz", self.sim.trace_rate_hz)?;
        Ok(())
    }
}

/// 1-based line of byte `offset` in `text`.
fn line_of_offset(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// 1-based line where `section.name` is set in `text` (the `[section]`
/// header when the key is not written; `None` when neither is).
pub fn line_of_key(text: &str, key: &str) -> Option<usize> {
    let (section, name) = key.split_once('.').unwrap_or(("", key));
    let mut current = String::new();
    let mut header = None;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if let Some(h) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            current = h.trim().to_string();
            if current == section {
                header = Some(i + 1);
            }
            continue;
        }
        if current == section
            && let Some((k, _)) = line.split_once('=')
            && k.trim() == name
        {
            return Some(i + 1);
        }
    }
    header
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = "[map]\npath = \"m.tif\"\n[route]\npath = \"r.csv\"\n";

    #[test]
    fn a_minimal_scenario_takes_the_defaults() {
        let s = Scenario::parse(MINIMAL, Path::new("s.toml")).unwrap();
        assert_eq!(s.flight, FlightSection::default());
        assert_eq!(s.route.spacing_m, 30.0);
    }

    #[test]
    fn an_unknown_key_names_key_and_line() {
        let text = format!("{MINIMAL}[flight]\nspeed_m_s = 5\nsped = 3\n");
        let e = Scenario::parse(&text, Path::new("s.toml")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("sped") && msg.contains("line 7"), "{msg}");
    }

    #[test]
    fn a_negative_speed_names_key_and_line() {
        let text = format!("{MINIMAL}[flight]\nspeed_m_s = -5\n");
        let e = Scenario::parse(&text, Path::new("s.toml")).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("flight.speed_m_s") && msg.contains("line 6"),
            "{msg}"
        );
    }

    #[test]
    fn recognition_overrides_are_validated_by_key_and_line() {
        let text =
            format!("{MINIMAL}[recognition]\nheading_sigma_deg = 2\naltitude_sigma = 0.02\n");
        let s = Scenario::parse(&text, Path::new("s.toml")).unwrap();
        assert_eq!(s.recognition.heading_sigma_deg, Some(2.0));
        assert_eq!(s.recognition.altitude_sigma, Some(0.02));
        assert_eq!(
            Scenario::parse(MINIMAL, Path::new("s.toml"))
                .unwrap()
                .recognition,
            RecognitionSection::default()
        );
        for (extra, key, line) in [
            (
                "heading_sigma_deg = 50",
                "recognition.heading_sigma_deg",
                "line 6",
            ),
            (
                "heading_sigma_deg = -1",
                "recognition.heading_sigma_deg",
                "line 6",
            ),
            (
                "altitude_sigma = 0.3",
                "recognition.altitude_sigma",
                "line 6",
            ),
        ] {
            let text = format!("{MINIMAL}[recognition]\n{extra}\n");
            let e = Scenario::parse(&text, Path::new("s.toml")).unwrap_err();
            let msg = e.to_string();
            assert!(
                msg.contains(key) && msg.contains(line) && msg.contains("s.toml"),
                "{msg}"
            );
        }
    }

    #[test]
    fn a_missing_map_section_is_reported() {
        let e = Scenario::parse("[route]\npath = \"r.csv\"\n", Path::new("s.toml")).unwrap_err();
        assert!(e.to_string().contains("map"), "{e}");
    }
}
