//! The nadir camera: frames rendered from the orthophoto for the TRUE pose
//! (position, height above ground, heading, roll and pitch), with
//! brightness/contrast drift, blur and noise.
//!
//! Each output pixel's ray is rotated from the tilted camera into the level
//! (nadir) camera, intersected with the flat ground at the true height and
//! sampled bilinearly from the map. This is the inverse of the geometric
//! correction of §3.2 ([`crate::imagery::structural_image`] with roll and
//! pitch), with the same camera conventions: image x right, y down, up axis
//! of the image towards the heading; the body axes forward–right–down; roll
//! right side down positive, pitch nose up positive. A frame any of whose
//! pixels falls off the map is an error ([`Error::OutsideMap`]), never
//! filled in.
//!
//! The camera may see another image than the reference base's map
//! ([`render_in`]): a second image co-registered with it (another band,
//! date or sensor), the pose's ground points carried into it through the
//! georeferences — the change of appearance between the reference and the
//! flight.

use rand::Rng;

use super::sensors::normal;
use crate::error::{Error, Result};
use crate::imagery::{Denoise, GrayImage, denoise};
use crate::io::footprint::tilt_rotation;
use crate::io::map::Map;

/// Camera and image-quality parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraModel {
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Square frame side, pixels.
    pub resolution_px: usize,
    /// Gaussian blur σ, pixels (0 = none).
    pub blur_sigma_px: f64,
    /// White noise 1σ, grey levels of [0, 1].
    pub noise_sigma: f64,
    /// Stationary 1σ of the brightness offset drift, grey levels.
    pub brightness_drift: f64,
    /// Stationary 1σ of the contrast gain drift (around 1).
    pub contrast_drift: f64,
    /// Correlation time of the drifts, s.
    pub drift_tau_s: f64,
}

impl CameraModel {
    /// The model of a scenario's `[camera]` section (drift correlation time
    /// 30 s).
    pub fn from_scenario(c: &crate::sim::scenario::CameraSection) -> CameraModel {
        CameraModel {
            hfov_deg: c.hfov_deg,
            resolution_px: c.resolution_px,
            blur_sigma_px: c.blur_sigma_px,
            noise_sigma: c.noise_sigma,
            brightness_drift: c.brightness_drift,
            contrast_drift: c.contrast_drift,
            drift_tau_s: 30.0,
        }
    }
}

/// Brightness and contrast drift state (Gauss–Markov, one per run).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Drift {
    /// Current offset, grey levels.
    pub offset: f64,
    /// Current gain − 1.
    pub gain: f64,
}

impl Drift {
    /// Advances the drift by `dt_s`.
    pub fn step(&mut self, model: &CameraModel, dt_s: f64, rng: &mut impl Rng) {
        if model.drift_tau_s <= 0.0 {
            return;
        }
        let phi = (-dt_s / model.drift_tau_s).exp();
        let q = (1.0 - phi * phi).sqrt();
        self.offset = phi * self.offset + q * model.brightness_drift * normal(rng);
        self.gain = phi * self.gain + q * model.contrast_drift * normal(rng);
    }
}

/// The true pose of the camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Position (local metres; z = height above the ground).
    pub position_m: [f64; 3],
    /// Heading of the image's up axis, degrees clockwise from north.
    pub heading_deg: f64,
    /// Roll, degrees, right side down positive.
    pub roll_deg: f64,
    /// Pitch, degrees, nose up positive.
    pub pitch_deg: f64,
}

/// Renders the geometric frame (no drift, blur or noise) for `pose`.
///
/// # Errors
/// [`Error::OutsideMap`] when a pixel's ground point leaves the map (the
/// frame is over the map edge); [`Error::NoData`] when a pixel touches
/// nodata; the errors of reading the map; [`Error::InvalidParameter`] for a height
/// that is not positive, a zero resolution, a field of view outside
/// (0°, 180°), or a view that does not see the ground.
pub fn render_geometry(map: &Map, model: &CameraModel, pose: &Pose) -> Result<GrayImage> {
    render_geometry_with(map, |x, y| Ok((x, y)), model, pose)
}

/// Renders the geometric frame for `pose`, given in the local frame of
/// `frame`, from `map`, a second image co-registered with `frame` (another
/// band, date or sensor; the same CRS, or CRSs joined through latitude and
/// longitude): what the camera sees when the world looks different from
/// the reference base's map. The mapping between the two local frames is
/// linearised at the pose (its curvature over a frame is far below a
/// pixel). `render_geometry_in(m, m, …)` is [`render_geometry`].
///
/// # Errors
/// As [`render_geometry`] (an [`Error::OutsideMap`] names the point in
/// `map`'s local frame); [`Error::Crs`] when the two CRSs differ and one
/// has no lat/lon conversion.
pub fn render_geometry_in(
    frame: &Map,
    map: &Map,
    model: &CameraModel,
    pose: &Pose,
) -> Result<GrayImage> {
    render_geometry_with(
        map,
        |x, y| crate::io::map::co_registered(frame, map, x, y),
        model,
        pose,
    )
}

/// [`render_geometry`] with `to_map` taking a point of the pose's local
/// frame to `map`'s local frame.
fn render_geometry_with(
    map: &Map,
    to_map: impl Fn(f64, f64) -> Result<(f64, f64)>,
    model: &CameraModel,
    pose: &Pose,
) -> Result<GrayImage> {
    let n = model.resolution_px;
    let h = pose.position_m[2];
    if !(h.is_finite() && h > 0.0) {
        return Err(Error::invalid(
            "altitude_m",
            h,
            "camera must be above the ground",
        ));
    }
    crate::io::footprint::Camera::new(model.hfov_deg, n, n)?;
    let focal_px = (n as f64 / 2.0) / (model.hfov_deg.to_radians() / 2.0).tan();
    let centre = (n as f64 - 1.0) / 2.0;
    let r = tilt_rotation(pose.roll_deg.to_radians(), pose.pitch_deg.to_radians());
    let (s, c) = pose.heading_deg.to_radians().sin_cos();
    // Map pixel coordinates are affine in local metres.
    let (x0, y0) = (pose.position_m[0], pose.position_m[1]);
    let pixel = |x: f64, y: f64| -> Result<(f64, f64)> {
        let (x, y) = to_map(x, y)?;
        Ok(map.pixel_from_local(x, y))
    };
    let (c0, r0) = pixel(x0, y0)?;
    let (ce, re) = {
        let (a, b) = pixel(x0 + 1.0, y0)?;
        (a - c0, b - r0)
    };
    let (cn, rn) = {
        let (a, b) = pixel(x0, y0 + 1.0)?;
        (a - c0, b - r0)
    };
    let (mw, mh) = (map.width(), map.height());
    // The ground point (map pixel) of frame pixel (i, j), or why none.
    let ground = |i: usize, j: usize| -> Result<(f64, f64)> {
        let dc = [i as f64 - centre, j as f64 - centre, focal_px];
        // nadir = R_cnᵀ · camera.
        let dn = [
            r[0][0] * dc[0] + r[1][0] * dc[1] + r[2][0] * dc[2],
            r[0][1] * dc[0] + r[1][1] * dc[1] + r[2][1] * dc[2],
            r[0][2] * dc[0] + r[1][2] * dc[1] + r[2][2] * dc[2],
        ];
        if dn[2] <= 1e-9 {
            return Err(Error::invalid(
                "attitude",
                format!("roll {} pitch {}", pose.roll_deg, pose.pitch_deg),
                "the camera does not see the ground",
            ));
        }
        let right = h * dn[0] / dn[2];
        let back = h * dn[1] / dn[2];
        // forward f = (sin ψ, cos ψ), right r = (cos ψ, −sin ψ).
        let ex = right * c - back * s;
        let ny = -right * s - back * c;
        let col = c0 + ex * ce + ny * cn;
        let row = r0 + ex * re + ny * rn;
        if !(col >= -0.5 && row >= -0.5 && col <= mw as f64 - 0.5 && row <= mh as f64 - 0.5) {
            let (x, y) = (x0 + ex, y0 + ny);
            let (x, y) = to_map(x, y).unwrap_or((x, y));
            return Err(map.outside("camera frame", x, y));
        }
        Ok((col, row))
    };
    // The rays are affine in (i, j) and the ground is a plane: the frame's
    // footprint is the convex quadrilateral of its corners' ground points.
    // Read those map pixels once.
    let mut lo = (f64::INFINITY, f64::INFINITY);
    let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    for (i, j) in [(0, 0), (n - 1, 0), (0, n - 1), (n - 1, n - 1)] {
        let Ok((col, row)) = ground(i, j) else {
            // Report the first pixel (in raster order) that has no ground
            // point on the map.
            for j in 0..n {
                for i in 0..n {
                    ground(i, j)?;
                }
            }
            continue;
        };
        lo = (lo.0.min(col), lo.1.min(row));
        hi = (hi.0.max(col), hi.1.max(row));
    }
    let cell = |v: f64, max: usize| v.clamp(0.0, (max - 1) as f64).floor() as usize;
    let window = (
        cell(lo.0 - 1e-6, mw),
        cell(lo.1 - 1e-6, mh),
        (cell(hi.0 + 1e-6, mw) + 1).min(mw - 1),
        (cell(hi.1 + 1e-6, mh) + 1).min(mh - 1),
    );
    let (out, nodata) = map.with_view(window, |view| -> Result<(Vec<f32>, usize)> {
        let mut out = Vec::with_capacity(n * n);
        let mut nodata = 0usize;
        for j in 0..n {
            for i in 0..n {
                let (col, row) = ground(i, j)?;
                let col = col.clamp(0.0, (mw - 1) as f64);
                let row = row.clamp(0.0, (mh - 1) as f64);
                let (i0, j0) = (col.floor() as usize, row.floor() as usize);
                let (fx, fy) = (col - i0 as f64, row - j0 as f64);
                let i1 = (i0 + 1).min(mw - 1);
                let j1 = (j0 + 1).min(mh - 1);
                let taps = [
                    view.at(i0, j0),
                    view.at(i1, j0),
                    view.at(i0, j1),
                    view.at(i1, j1),
                ];
                nodata += usize::from(taps.iter().any(|t| t.1));
                let [p00, p10, p01, p11] = taps.map(|t| f64::from(t.0));
                let v =
                    (1.0 - fy) * ((1.0 - fx) * p00 + fx * p10) + fy * ((1.0 - fx) * p01 + fx * p11);
                out.push(v as f32);
            }
        }
        Ok((out, nodata))
    })??;
    if nodata > 0 {
        // Nodata is never terrain: the frame is refused, not filled in.
        return Err(Error::NoData {
            map: map.path().to_path_buf(),
            x_m: x0,
            y_m: y0,
            fraction: nodata as f64 / (n * n) as f64,
            max_fraction: 0.0,
        });
    }
    GrayImage::new(n, n, out)
}

/// Renders a frame for `pose` with the image effects: blur, gain and
/// offset of `drift`, white noise, clamped to [0, 1].
///
/// # Errors
/// As [`render_geometry`].
pub fn render(
    map: &Map,
    model: &CameraModel,
    pose: &Pose,
    drift: &Drift,
    rng: &mut impl Rng,
) -> Result<GrayImage> {
    effects(render_geometry(map, model, pose)?, model, drift, rng)
}

/// [`render`] from `map`, co-registered with `frame` (the local frame of
/// `pose`), as [`render_geometry_in`].
///
/// # Errors
/// As [`render_geometry_in`].
pub fn render_in(
    frame: &Map,
    map: &Map,
    model: &CameraModel,
    pose: &Pose,
    drift: &Drift,
    rng: &mut impl Rng,
) -> Result<GrayImage> {
    effects(
        render_geometry_in(frame, map, model, pose)?,
        model,
        drift,
        rng,
    )
}

/// Blur, gain and offset of `drift`, white noise, clamped to [0, 1].
fn effects(
    mut frame: GrayImage,
    model: &CameraModel,
    drift: &Drift,
    rng: &mut impl Rng,
) -> Result<GrayImage> {
    if model.blur_sigma_px > 0.0 {
        frame = denoise(
            &frame,
            Denoise::Gaussian {
                sigma_px: model.blur_sigma_px,
            },
        )?;
    }
    let gain = 1.0 + drift.gain;
    let values = frame
        .pixels()
        .iter()
        .map(|&v| {
            let noisy = gain * f64::from(v) + drift.offset + model.noise_sigma * normal(rng);
            noisy.clamp(0.0, 1.0) as f32
        })
        .collect();
    GrayImage::new(frame.width(), frame.height(), values)
}

/// Checks that `map`, co-registered with `frame`, covers the square of
/// ±`half_m` around each of `points` (local metres of `frame`): the camera
/// can see every route point from `map`.
///
/// # Errors
/// [`Error::OutsideMap`] naming the first corner (in `map`'s local frame)
/// off `map`; [`Error::Crs`] when the CRSs differ and one has no lat/lon
/// conversion.
pub fn check_coverage(
    frame: &Map,
    map: &Map,
    points: impl IntoIterator<Item = (f64, f64)>,
    half_m: f64,
) -> Result<()> {
    for (x, y) in points {
        for (dx, dy) in [
            (-half_m, -half_m),
            (half_m, -half_m),
            (-half_m, half_m),
            (half_m, half_m),
        ] {
            let (cx, cy) = crate::io::map::co_registered(frame, map, x + dx, y + dy)?;
            if !map.contains_local(cx, cy) {
                return Err(map.outside(
                    format!(
                        "camera footprint (±{half_m:.1} m with the search range) of the route point ({x:.1}, {y:.1}) m of map {}: the camera's image does not cover the route; the corner",
                        frame.path().display()
                    ),
                    cx,
                    cy,
                ));
            }
        }
    }
    Ok(())
}
