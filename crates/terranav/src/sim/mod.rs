//! The closed-loop simulator (paper §3.6): a multicopter flies a route over
//! a real orthophoto with GNSS lost right after take-off, its camera frames
//! rendered from the map for the true pose are recognised against the
//! reference base, the fixes correct the [`crate::nav::Estimator`], the
//! errors Δx, Δy, Δz to the target drive the [`crate::control::Controller`],
//! and the vehicle comes home along T⁻¹ and lands.
//!
//! In the same run, on the same sensor samples, an INS-only estimator dead
//! reckons without fixes (GNSS until the loss, then IMU, barometer and
//! magnetometer only): its error is what the vehicle would have had without
//! terrain-aided navigation.
//!
//! Everything is deterministic for a seed (ChaCha8).
//!
//! # Figures of a run ([`Summary`])
//! Errors are horizontal. `rmse_m` and `max_error_m` are over the steps
//! after the GNSS loss. The terrain-aided `final_distance_to_home_m` is the
//! true distance of the landed vehicle from home; the INS-only one is the
//! error of its estimate at the same moment, i.e. how far from home it would
//! have landed (to first order). A fix is *wrong* when it was applied to the
//! filter and lies farther than `navigation.wrong_fix_m` from the truth.

pub mod camera;
mod camera_map;
pub mod report;
pub mod scenario;
pub mod sensors;
pub mod vehicle;

use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::control::{Controller, ControllerConfig};
use crate::error::{Error, Result};
use crate::imagery::ViewGeometry;
use crate::io::base::{BaseParams, FlightRules, ReferenceBase};
use crate::io::frame::{FrameOptions, read_gray_with};
use crate::io::map::Map;
use crate::io::route::{Checkpoint, Route, Waypoint, read_flight};
use crate::localization::{MAX_HEADING_SIGMA_DEG, PoseUncertainty, Recognizer, SearchOptions};
use crate::nav::estimator::wrap_deg;
use crate::nav::{Estimator, EstimatorConfig, Guidance, Phase, fix_sigma_m};

pub use report::{Figures, FixRecord, Summary, TraceRow};
pub use scenario::Scenario;

use camera::{CameraModel, Drift, Pose};
use camera_map::{CameraMap, open_camera_map, raster_options};
use sensors::{Baro, Gnss, Imu, Magnetometer, local_from_body, normal};
use vehicle::{Vehicle, VehicleParams, Wind};

/// A prepared mission: scenario, map, route at the flight altitude, its
/// checkpoints and the reference base (built from the map), ready to run
/// for any seed.
pub struct Mission {
    /// The scenario.
    pub scenario: Scenario,
    map: Map,
    camera_map: Option<CameraMap>,
    route: Route,
    checkpoints: Vec<Checkpoint>,
    recognizer: Option<Recognizer>,
    home: [f64; 3],
}

/// One run: the trace, the fixes and the figures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Run {
    /// The figures.
    pub summary: Summary,
    /// The trace at `sim.trace_rate_hz`.
    pub trace: Vec<TraceRow>,
    /// Every processed camera frame.
    pub fixes: Vec<FixRecord>,
}

impl Mission {
    /// Loads a scenario file, its map and route, and builds the reference
    /// base.
    ///
    /// # Errors
    /// Those of [`Scenario::load`]; [`Error::Scenario`] naming `map.path`
    /// or `route.path` (with the line) when the map or route cannot be read
    /// or the route's camera footprints leave the map; naming `camera.map`
    /// or `camera.band` when the camera's image cannot be read, lacks the
    /// band, or does not cover the route.
    pub fn load(path: &Path) -> Result<Mission> {
        let scenario = Scenario::load(path)?;
        let text = crate::io::limits::read_toml_text(path)?;
        let options = raster_options(
            &scenario.map.band,
            &scenario.map.stretch,
            ("map.band", "map.stretch"),
            &text,
            path,
        )?;
        let map =
            Map::open_with(&scenario.map.path, scenario.map.gsd_m, &options).map_err(|e| {
                let key = match e {
                    Error::UnknownBand { .. } => "map.band",
                    _ => "map.path",
                };
                Scenario::error(&text, path, key, e.to_string())
            })?;
        let route = Route::read_csv(&scenario.route.path, Some(&map))
            .map_err(|e| Scenario::error(&text, path, "route.path", e.to_string()))?;
        let key = if scenario.base.flight.is_some() {
            "base.flight"
        } else {
            "route.path"
        };
        let camera_map = open_camera_map(&scenario, &text, path)?;
        let mission = Mission::new(scenario, map, route)
            .map_err(|e| Scenario::error(&text, path, key, e.to_string()))?;
        match camera_map {
            None => Ok(mission),
            Some(c) => mission
                .with_co_registered_camera_map(c)
                .map_err(|e| Scenario::error(&text, path, "camera.map", e.to_string())),
        }
    }

    /// A mission from a scenario and an opened map and route (the
    /// scenario's paths are not used).
    ///
    /// # Errors
    /// [`Error::OutsideMap`] when a checkpoint's reference footprint (the
    /// camera footprint plus the offset search range) leaves the map; the
    /// errors of [`ReferenceBase::build`] and [`Recognizer::new`].
    pub fn new(scenario: Scenario, map: Map, route: Route) -> Result<Mission> {
        let altitude = scenario.flight.altitude_m;
        let waypoints: Vec<Waypoint> = route
            .waypoints()
            .iter()
            .map(|w| Waypoint {
                z_m: altitude.unwrap_or(w.z_m),
                ..*w
            })
            .collect();
        if let Some(w) = waypoints.iter().find(|w| w.z_m.is_nan() || w.z_m <= 0.0) {
            return Err(Error::invalid(
                "route z_m",
                w.z_m,
                "height above ground must be positive (or set flight.altitude_m)",
            ));
        }
        let route = Route::new(waypoints)?;
        route.check_inside(&map)?;
        let checkpoints = route.checkpoints(scenario.route.spacing_m)?;
        let c = &scenario.camera;
        let cruise = route.waypoints()[0].z_m;
        let mut params = BaseParams::new(c.hfov_deg, (c.resolution_px, c.resolution_px), cruise)?;
        params.spacing_m = scenario.route.spacing_m;
        // The reference footprint (camera footprint plus the search range)
        // of every checkpoint and waypoint must lie on the map.
        let half = params.reference_px() as f64 * params.gsd_m() / 2.0;
        let points = checkpoints
            .iter()
            .map(|c| (c.x_m, c.y_m))
            .chain(route.waypoints().iter().map(|w| (w.x_m, w.y_m)));
        for (x, y) in points {
            for (dx, dy) in [(-half, -half), (half, -half), (-half, half), (half, half)] {
                if !map.contains_local(x + dx, y + dy) {
                    return Err(map.outside(
                        format!(
                            "camera footprint (±{half:.1} m with the search range) of the route point"
                        ),
                        x,
                        y,
                    ));
                }
            }
        }
        params.source.stretch = map.stretch();
        params.source.band = scenario.map.band.clone();
        let (base, checkpoints) = match (&scenario.base.flight, c.enabled) {
            (_, false) => (None, checkpoints),
            (None, true) => (
                Some(ReferenceBase::build(
                    &map,
                    &checkpoints,
                    &params,
                    |_, _| {},
                )?),
                checkpoints,
            ),
            (Some(csv), true) => {
                let base = flight_base(csv, &scenario.base, &map, &params)?;
                let cps = base.checkpoints.iter().map(|c| c.checkpoint).collect();
                (Some(base), cps)
            }
        };
        let recognizer = if let Some(base) = base {
            let options = SearchOptions {
                min_reliability: scenario.navigation.min_reliability,
                ..SearchOptions::default()
            };
            Some(Recognizer::new(base, options)?)
        } else {
            None
        };
        let first = route.waypoints()[0];
        Ok(Mission {
            scenario,
            map,
            camera_map: None,
            route,
            checkpoints,
            recognizer,
            home: [first.x_m, first.y_m, 0.0],
        })
    }

    /// The map of the reference base.
    pub fn map(&self) -> &Map {
        &self.map
    }

    /// The route at the flight altitude.
    pub fn route(&self) -> &Route {
        &self.route
    }

    /// The checkpoints P_1..P_N.
    pub fn checkpoints(&self) -> &[Checkpoint] {
        &self.checkpoints
    }

    /// Home (the route's first waypoint, on the ground).
    pub fn home(&self) -> [f64; 3] {
        self.home
    }

    /// The offset search range of the base, ± metres (0 without camera).
    pub fn search_radius_m(&self) -> f64 {
        self.recognizer.as_ref().map_or(0.0, |r| {
            let p = &r.base().params;
            p.search_fraction * p.frame_width_px.min(p.frame_height_px) as f64 * p.gsd_m()
        })
    }

    /// Runs the mission once with `seed`.
    ///
    /// # Errors
    /// Only for invalid parameters (the scenario is validated when loaded);
    /// frames off the map or without contrast are counted, not errors.
    pub fn run(&self, seed: u64) -> Result<Run> {
        Runner::new(self, seed)?.run()
    }
}

/// The base of `[base] flight`: the preliminary flight's frames (read with
/// `[base] band` and the map's stretch) by [`ReferenceBase::from_frames`]
/// with the section's rules.
fn flight_base(
    csv: &Path,
    section: &scenario::BaseSection,
    map: &Map,
    params: &BaseParams,
) -> Result<ReferenceBase> {
    let flight = read_flight(csv, Some(map))?;
    let mut params = params.clone();
    params.source.band = section.band.clone();
    params.source.file = csv
        .file_name()
        .map_or(String::new(), |n| n.to_string_lossy().into_owned());
    let options = FrameOptions {
        band: match &section.band {
            Some(b) => Some(b.parse()?),
            None => None,
        },
        stretch: params.source.stretch,
    };
    let mut rules = FlightRules::for_params(&params);
    if let Some(d) = section.min_separation_m {
        rules.min_separation_m = d;
    }
    if let Some(r) = section.blur_ratio {
        rules.blur_ratio = r;
    }
    let made = ReferenceBase::from_frames(
        &flight.frames,
        |f| read_gray_with(&f.image, &options),
        &params,
        &rules,
        |_, _| {},
    )?;
    Ok(made.base)
}

/// Fewest candidates of a recognition (so κ compares several places).
pub const GATE_MIN: usize = 5;

/// Smallest σ of the heading the pose search is given, degrees: below it
/// the filter's σ is not trusted (the lattice then spans ±3°).
pub const HEADING_SIGMA_FLOOR_DEG: f64 = 1.0;
/// Smallest σ of the altitude the pose search is given, relative.
pub const ALTITUDE_SIGMA_FLOOR: f64 = 0.01;
/// Smallest σ of a fix's heading observation, degrees.
pub const HEADING_FIX_SIGMA_FLOOR_DEG: f64 = 0.2;

/// The pose uncertainty a frame is recognised with (docs/design.md §10):
/// the scenario's `[recognition]` overrides, else the heading σ of the
/// estimator (which includes the magnetometer bias's), floored at
/// [`HEADING_SIGMA_FLOOR_DEG`] and capped at a third of
/// [`MAX_HEADING_SIGMA_DEG`] (the lattice's ±3σ), and the barometer's
/// error at `t_s` — white noise and the random walk of its bias,
/// √(σ² + drift²·t) — relative to `altitude_m`, floored at
/// [`ALTITUDE_SIGMA_FLOOR`].
pub fn search_pose(
    s: &Scenario,
    estimator_heading_sigma_deg: f64,
    altitude_m: f64,
    t_s: f64,
) -> PoseUncertainty {
    let heading = s.recognition.heading_sigma_deg.unwrap_or_else(|| {
        let h = if estimator_heading_sigma_deg.is_finite() {
            estimator_heading_sigma_deg
        } else {
            MAX_HEADING_SIGMA_DEG
        };
        h.clamp(HEADING_SIGMA_FLOOR_DEG, MAX_HEADING_SIGMA_DEG / 3.0)
    });
    let altitude = s.recognition.altitude_sigma.unwrap_or_else(|| {
        let b = &s.baro;
        let sigma_m = b.sigma_m.hypot(b.drift_m_rts * t_s.max(0.0).sqrt());
        (sigma_m / altitude_m.max(1.0)).clamp(
            ALTITUDE_SIGMA_FLOOR,
            crate::localization::MAX_ALTITUDE_SIGMA / 3.0,
        )
    });
    PoseUncertainty {
        heading_sigma_deg: heading,
        altitude_sigma: altitude,
    }
}

struct Runner<'a> {
    m: &'a Mission,
    rng: ChaCha8Rng,
    seed: u64,
}

impl<'a> Runner<'a> {
    fn new(m: &'a Mission, seed: u64) -> Result<Self> {
        Ok(Runner {
            m,
            rng: ChaCha8Rng::seed_from_u64(seed),
            seed,
        })
    }

    fn run(mut self) -> Result<Run> {
        let m = self.m;
        let s = &m.scenario;
        let dt = 1.0 / s.imu.rate_hz;
        let every = |rate_hz: f64| ((1.0 / (rate_hz * dt)).round() as u64).max(1);
        let (gnss_every, baro_every, mag_every, cam_every, trace_every) = (
            every(s.gnss.rate_hz),
            every(s.baro.rate_hz),
            every(s.magnetometer.rate_hz),
            every(s.camera.rate_hz),
            every(s.sim.trace_rate_hz),
        );
        let rng = &mut self.rng;
        let imu = Imu::new(s.imu.grade, rng);
        let mut baro = Baro::new(s.baro.sigma_m, s.baro.drift_m_rts);
        let mag = Magnetometer::new(s.magnetometer.sigma_deg, s.magnetometer.bias_sigma_deg, rng);
        let biases = (mag.bias_deg, imu.gyro_bias_deg_s);
        let gnss = Gnss {
            sigma_h_m: s.gnss.sigma_h_m,
            sigma_v_m: s.gnss.sigma_v_m,
        };
        let mut wind = Wind::new(s.wind.mean_m_s, s.wind.gust_sigma_m_s, s.wind.gust_tau_s);
        let vp = VehicleParams {
            max_accel_m_s2: s.vehicle.max_accel_m_s2,
            max_speed_m_s: s.vehicle.max_speed_m_s,
            drag_1_s: s.vehicle.drag_1_s,
            ..VehicleParams::default()
        };
        let route_pts: Vec<[f64; 3]> = m
            .route
            .waypoints()
            .iter()
            .map(|w| [w.x_m, w.y_m, w.z_m])
            .collect();
        let first_heading = match route_pts.as_slice() {
            [a, b, ..] => (b[0] - a[0])
                .atan2(b[1] - a[1])
                .to_degrees()
                .rem_euclid(360.0),
            _ => 0.0,
        };
        let mut truth = Vehicle::new(vp, m.home, first_heading);
        let ctrl_cfg = ControllerConfig {
            max_accel_m_s2: s.vehicle.max_accel_m_s2,
            ..ControllerConfig::default()
        };
        let mut controller = Controller::new(ctrl_cfg);
        let lookahead = 1.25 * s.flight.speed_m_s / ctrl_cfg.position_gain_1_s;
        let mut guidance = Guidance::new(
            route_pts,
            m.home,
            s.flight.return_mode,
            s.flight.acceptance_radius_m,
            lookahead,
            s.flight.speed_m_s,
        )?;
        let spec = imu.spec;
        let est_cfg = EstimatorConfig {
            // The floor covers what the filter does not model: heading error
            // leaking into the rotated acceleration, the body-frame bias
            // turning with the vehicle.
            accel_noise_m_s2_rthz: spec.accel_noise_m_s2_rthz.max(0.02),
            bias_walk_m_s3_rthz: 1e-3,
            initial_bias_sigma_m_s2: spec.accel_bias_m_s2.max(0.005),
            gyro_noise_deg_s_rthz: spec.gyro_noise_deg_s_rthz.max(0.005),
            // The heading filter estimates the gyro's and the
            // magnetometer's biases (nav::heading); the magnetometer's is
            // learned from the fixes' heading corrections.
            gyro_bias_sigma_deg_s: spec.gyro_bias_deg_s.max(0.005),
            gyro_bias_walk_deg_s_rts: 1e-4,
            mag_bias_sigma_deg: s.magnetometer.bias_sigma_deg.max(0.05),
            mag_bias_walk_deg_rts: 0.002,
            gating: true,
        };
        let floor = |v: f64| v.max(0.05);
        let p0 = gnss.measure(m.home, rng);
        let h0 = mag.measure(first_heading, rng);
        let mag_sigma = floor(s.magnetometer.sigma_deg);
        let mut tan = Estimator::new(est_cfg, p0, floor(s.gnss.sigma_h_m), 0.1, h0, mag_sigma);
        tan.align_heading_to_magnetometer(h0, mag_sigma);
        let mut ins = tan.clone();
        let model = CameraModel::from_scenario(&s.camera);
        let mut drift = Drift::default();
        let search_radius = m.search_radius_m();
        let nav = &s.navigation;

        let mut fixes: Vec<FixRecord> = Vec::new();
        let mut trace: Vec<TraceRow> = Vec::new();
        let mut lost_at: Option<f64> = None;
        let mut last_seq: Option<usize> = None;
        let mut missed = 0usize;
        let mut a_cmd = [0.0; 3];
        let mut heading_cmd = first_heading;
        let (mut sq_tan, mut sq_ins, mut n_err) = (0.0, 0.0, 0usize);
        let (mut max_tan, mut max_ins) = (0.0f64, 0.0f64);
        let mut distance = 0.0;
        let mut landed_steps = 0u64;
        let mut frames_off_map = 0usize;
        let mut frames_flat = 0usize;
        let mut step: u64 = 0;
        let mut t = 0.0;
        let max_steps = (s.flight.max_time_s / dt).ceil() as u64;
        let mut completed = false;
        while step < max_steps {
            step += 1;
            t = step as f64 * dt;
            let w = wind.step(dt, rng);
            let before = truth.position_m;
            // On the ground the vehicle is held until take-off thrust.
            truth.step(dt, a_cmd, heading_cmd, w);
            distance += (truth.position_m[0] - before[0]).hypot(truth.position_m[1] - before[1]);
            let acc = imu.accel(truth.accel_m_s2, truth.heading_deg, dt, rng);
            let gyro = imu.yaw_rate(truth.yaw_rate_deg_s, dt, rng);
            for e in [&mut tan, &mut ins] {
                e.predict_heading(dt, gyro);
                let a = local_from_body(acc, e.heading_deg());
                e.predict(dt, a);
            }
            if lost_at.is_none() {
                let p = truth.position_m;
                let by_time = s.gnss.loss_time_s.is_some_and(|lt| t >= lt);
                let by_region = s
                    .gnss
                    .loss_region
                    .is_some_and(|r| p[0] >= r[0] && p[0] <= r[2] && p[1] >= r[1] && p[1] <= r[3]);
                if by_time || by_region {
                    lost_at = Some(t);
                    guidance.on_gnss_loss(tan.position());
                } else if step.is_multiple_of(gnss_every) {
                    let z = gnss.measure(p, rng);
                    for e in [&mut tan, &mut ins] {
                        e.update_gnss(z, floor(s.gnss.sigma_h_m), floor(s.gnss.sigma_v_m));
                    }
                }
            }
            if step.is_multiple_of(baro_every) {
                let z = baro.measure(truth.position_m[2], baro_every as f64 * dt, rng);
                for e in [&mut tan, &mut ins] {
                    e.update_baro(z, floor(s.baro.sigma_m));
                }
            }
            if step.is_multiple_of(mag_every) {
                let h = mag.measure(truth.heading_deg, rng);
                for e in [&mut tan, &mut ins] {
                    e.update_heading(h, mag_sigma);
                }
            }
            drift.step(&model, dt, rng);
            let phase = guidance.phase();
            let direction_return = phase == Phase::Return;
            if let Some(rec) = &m.recognizer
                && lost_at.is_some()
                && matches!(phase, Phase::Outbound | Phase::Return)
                && step.is_multiple_of(cam_every)
            {
                let est = tan.position();
                let reach = 3.0 * tan.horizontal_sigma_m() + search_radius;
                let ahead = nav.order_window + missed;
                let in_order = |seq: usize| match last_seq {
                    None => true,
                    Some(l) if direction_return => seq + ahead >= l && seq <= l + 1,
                    Some(l) => seq + 1 >= l && seq <= l + ahead,
                };
                // Candidates: the checkpoints in route order, nearest to
                // the estimate first; those within reach (3σ plus the
                // search range) and at least `GATE_MIN` of them, so that κ
                // compares the best with other places.
                let mut ranked: Vec<(f64, usize)> = m
                    .checkpoints
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| in_order(c.seq))
                    .map(|(i, c)| ((c.x_m - est[0]).hypot(c.y_m - est[1]), i))
                    .collect();
                ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
                let nearest = ranked.first().map_or(f64::INFINITY, |r| r.0);
                let gate: Vec<usize> = ranked
                    .iter()
                    .enumerate()
                    .take_while(|(k, r)| *k < GATE_MIN || r.0 <= reach)
                    .map(|(_, r)| r.1)
                    .collect();
                if !gate.is_empty() && nearest <= nav.trigger_fraction * search_radius {
                    let (roll, pitch) = truth.roll_pitch_deg();
                    let pose = Pose {
                        position_m: truth.position_m,
                        heading_deg: truth.heading_deg,
                        roll_deg: roll,
                        pitch_deg: pitch,
                    };
                    let mut record = FixRecord {
                        t_s: t,
                        phase,
                        seq: None,
                        x_m: f64::NAN,
                        y_m: f64::NAN,
                        true_x_m: truth.position_m[0],
                        true_y_m: truth.position_m[1],
                        reliability: f64::NAN,
                        accepted: false,
                        applied: false,
                        nis: f64::NAN,
                        error_m: f64::NAN,
                        wrong: false,
                        note: String::new(),
                        search_heading_sigma_deg: f64::NAN,
                        search_altitude_sigma: f64::NAN,
                        heading_correction_deg: f64::NAN,
                        heading_sigma_deg: f64::NAN,
                        true_heading_correction_deg: f64::NAN,
                        heading_applied: false,
                        scale_correction: f64::NAN,
                        true_scale_correction: f64::NAN,
                    };
                    match m.render_frame(&model, &pose, &drift, rng) {
                        Err(e) => {
                            frames_off_map += 1;
                            record.note = format!("frame not rendered: {e}");
                        }
                        Ok(frame) => {
                            let att = s.camera.attitude_sigma_deg;
                            let view = ViewGeometry {
                                heading_deg: tan.heading_deg(),
                                altitude_m: tan.position()[2].max(1.0),
                                hfov_deg: s.camera.hfov_deg,
                                roll_deg: roll + att * normal(rng),
                                pitch_deg: pitch + att * normal(rng),
                            };
                            let pose = search_pose(s, tan.heading_sigma_deg(), view.altitude_m, t);
                            record.search_heading_sigma_deg = pose.heading_sigma_deg;
                            record.search_altitude_sigma = pose.altitude_sigma;
                            record.true_heading_correction_deg =
                                wrap_deg(truth.heading_deg - view.heading_deg);
                            record.true_scale_correction = truth.position_m[2] / view.altitude_m;
                            let located = rec
                                .query_with_pose(&frame, &view, &pose)
                                .and_then(|q| rec.locate_among(&q, &gate));
                            match located {
                                Err(e) => {
                                    frames_flat += 1;
                                    record.note = format!("no fix: {e}");
                                }
                                Ok((fix, _)) => {
                                    record.seq = Some(fix.seq);
                                    record.x_m = fix.x_m;
                                    record.y_m = fix.y_m;
                                    record.reliability = fix.reliability;
                                    record.accepted = fix.accepted;
                                    record.error_m = (fix.x_m - truth.position_m[0])
                                        .hypot(fix.y_m - truth.position_m[1]);
                                    record.heading_correction_deg = fix.heading_correction_deg;
                                    record.heading_sigma_deg =
                                        fix.heading_sigma_deg.unwrap_or(f64::NAN);
                                    record.scale_correction = fix.scale_correction;
                                    if fix.accepted {
                                        let sigma = fix_sigma_m(fix.reliability, nav.fix_sigma_m);
                                        let u = tan.update_fix(fix.x_m, fix.y_m, sigma);
                                        record.nis = u.nis;
                                        record.applied = u.applied;
                                        record.wrong =
                                            u.applied && record.error_m > nav.wrong_fix_m;
                                    }
                                    if record.applied {
                                        last_seq = Some(fix.seq);
                                        missed = 0;
                                        // The heading the frame was
                                        // corrected with plus the pose
                                        // search's correction: an
                                        // observation of ψ, which teaches
                                        // the filter the magnetometer bias.
                                        if let Some(sigma) = fix.heading_sigma_deg {
                                            let u = tan.update_heading_fix(
                                                view.heading_deg + fix.heading_correction_deg,
                                                sigma.max(HEADING_FIX_SIGMA_FLOOR_DEG),
                                            );
                                            record.heading_applied = u.applied;
                                        }
                                    } else {
                                        missed += 1;
                                    }
                                }
                            }
                        }
                    }
                    fixes.push(record);
                }
            }
            let est = tan.position();
            let target = guidance.update(est);
            let d = [
                target.setpoint_m[0] - est[0],
                target.setpoint_m[1] - est[1],
                target.setpoint_m[2] - est[2],
            ];
            a_cmd = if target.phase == Phase::Landed {
                [0.0, 0.0, -1.0]
            } else {
                controller.step(d, tan.velocity(), target.speed_m_s, dt)
            };
            if d[0].hypot(d[1]) > 2.0 {
                heading_cmd = d[0].atan2(d[1]).to_degrees().rem_euclid(360.0);
            }
            if lost_at.is_some() {
                let p = truth.position_m;
                let e_tan = (est[0] - p[0]).hypot(est[1] - p[1]);
                let ie = ins.position();
                let e_ins = (ie[0] - p[0]).hypot(ie[1] - p[1]);
                sq_tan += e_tan * e_tan;
                sq_ins += e_ins * e_ins;
                n_err += 1;
                max_tan = max_tan.max(e_tan);
                max_ins = max_ins.max(e_ins);
            }
            if step.is_multiple_of(trace_every) {
                trace.push(self_row(
                    t,
                    &truth,
                    &tan,
                    &ins,
                    target.phase,
                    lost_at.is_none(),
                    biases,
                ));
            }
            if target.phase == Phase::Landed {
                landed_steps += 1;
                if landed_steps as f64 * dt >= 1.0 {
                    completed = true;
                    break;
                }
            }
        }
        trace.push(self_row(
            t,
            &truth,
            &tan,
            &ins,
            guidance.phase(),
            lost_at.is_none(),
            biases,
        ));
        let p = truth.position_m;
        let home = m.home;
        let ie = ins.position();
        let n = n_err.max(1) as f64;
        let summary = Summary {
            seed: self.seed,
            completed,
            duration_s: t,
            distance_flown_m: distance,
            gnss_loss_s: lost_at.map_or(0.0, |l| t - l),
            tan: Figures {
                rmse_m: (sq_tan / n).sqrt(),
                max_error_m: max_tan,
                final_distance_to_home_m: (p[0] - home[0]).hypot(p[1] - home[1]),
            },
            ins: Figures {
                rmse_m: (sq_ins / n).sqrt(),
                max_error_m: max_ins,
                final_distance_to_home_m: (ie[0] - p[0]).hypot(ie[1] - p[1]),
            },
            frames: fixes.len(),
            frames_off_map,
            frames_without_fix: frames_flat,
            fixes_accepted: fixes.iter().filter(|f| f.applied).count(),
            fixes_rejected: fixes
                .iter()
                .filter(|f| f.seq.is_some() && !f.applied)
                .count(),
            fixes_wrong: fixes.iter().filter(|f| f.wrong).count(),
            heading_fixes_applied: fixes.iter().filter(|f| f.heading_applied).count(),
            mag_bias_deg: mag.bias_deg,
            mag_bias_estimate_deg: tan.mag_bias_deg(),
            mag_bias_sigma_deg: tan.mag_bias_sigma_deg(),
        };
        Ok(Run {
            summary,
            trace,
            fixes,
        })
    }
}

/// The trace row of this step; `biases` are the true magnetometer (deg)
/// and gyro (deg/s) biases.
fn self_row(
    t: f64,
    truth: &Vehicle,
    tan: &Estimator,
    ins: &Estimator,
    phase: Phase,
    gnss: bool,
    biases: (f64, f64),
) -> TraceRow {
    let p = truth.position_m;
    let e = tan.position();
    let i = ins.position();
    TraceRow {
        t_s: t,
        phase,
        gnss,
        true_m: p,
        est_m: e,
        ins_m: i,
        error_m: (e[0] - p[0]).hypot(e[1] - p[1]),
        ins_error_m: (i[0] - p[0]).hypot(i[1] - p[1]),
        sigma_m: tan.horizontal_sigma_m(),
        heading_deg: truth.heading_deg,
        est_heading_deg: tan.heading_deg(),
        heading_sigma_deg: tan.heading_sigma_deg(),
        mag_bias_deg: tan.mag_bias_deg(),
        mag_bias_sigma_deg: tan.mag_bias_sigma_deg(),
        true_mag_bias_deg: biases.0,
        gyro_bias_deg_s: tan.gyro_bias_deg_s(),
        true_gyro_bias_deg_s: biases.1,
    }
}
