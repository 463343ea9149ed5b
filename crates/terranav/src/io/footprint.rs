//! The camera's ground footprint, and cutting it from a map.
//!
//! A nadir camera at height H above flat ground sees a rectangle of
//! `2H·tan(hfov/2)` metres across (along the image's x axis) and, with square
//! pixels, `width_m · height_px / width_px` metres along the image's y axis.
//! [`Map::cut`] resamples that rectangle from the map, rotated so that the
//! output's up axis points to the heading: what the camera would see. The same
//! function cuts reference images (north up, [`Map::cut_north_up`]) and
//! simulates frames.

use crate::error::{Error, Result};
use crate::imagery::GrayImage;
use crate::io::map::Map;

/// Largest fraction of a cut's pixels that may touch nodata map pixels before
/// [`Map::cut`] fails with [`Error::NoData`]: none. Nodata is never taken
/// for terrain, so a reference or a simulated frame over it is refused.
pub const MAX_NODATA_FRACTION: f64 = 0.0;

/// A nadir pinhole camera: horizontal field of view and resolution, square
/// pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Horizontal (along the image width) field of view, degrees, in (0, 180).
    pub hfov_deg: f64,
    /// Image width, pixels.
    pub width_px: usize,
    /// Image height, pixels.
    pub height_px: usize,
}

impl Camera {
    /// A camera, validated.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a field of view outside (0°, 180°) or
    /// a zero size.
    pub fn new(hfov_deg: f64, width_px: usize, height_px: usize) -> Result<Camera> {
        if !(hfov_deg.is_finite() && hfov_deg > 0.0 && hfov_deg < 180.0) {
            return Err(Error::invalid(
                "hfov_deg",
                hfov_deg,
                "field of view must be within (0, 180) degrees",
            ));
        }
        if width_px == 0 || height_px == 0 {
            return Err(Error::invalid(
                "camera resolution",
                format!("{width_px}×{height_px}"),
                "must be at least 1×1 pixels",
            ));
        }
        Ok(Camera {
            hfov_deg,
            width_px,
            height_px,
        })
    }

    /// Ground footprint (width, height) in metres at height `altitude_m` above
    /// the ground: width = 2H·tan(hfov/2), height = width·height_px/width_px.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a non-positive or non-finite altitude,
    /// or an invalid camera.
    pub fn footprint_m(&self, altitude_m: f64) -> Result<(f64, f64)> {
        let cam = Camera::new(self.hfov_deg, self.width_px, self.height_px)?;
        if !(altitude_m.is_finite() && altitude_m > 0.0) {
            return Err(Error::invalid(
                "altitude_m",
                altitude_m,
                "height above ground must be positive and finite",
            ));
        }
        let w = 2.0 * altitude_m * (cam.hfov_deg.to_radians() / 2.0).tan();
        Ok((w, w * cam.height_px as f64 / cam.width_px as f64))
    }

    /// Ground sampling distance of the camera at `altitude_m`, metres per
    /// pixel.
    ///
    /// # Errors
    /// As [`Camera::footprint_m`].
    pub fn gsd_m(&self, altitude_m: f64) -> Result<f64> {
        Ok(self.footprint_m(altitude_m)?.0 / self.width_px as f64)
    }
}

impl Map {
    /// Resamples a rectangle of the map (bilinear) into a `out_px` = (width,
    /// height) image.
    ///
    /// The rectangle is `size_m` = (width, height) metres, centred on the
    /// local point `center_local` = (x, y) metres, and rotated so that the
    /// output's up axis (row 0 side) points to `heading_deg` (clockwise from
    /// local north); the output's x axis points to `heading_deg + 90°`.
    /// Output pixel (i, j) samples the point at `(i + ½ − w/2)·size_w/w`
    /// metres right and `(h/2 − j − ½)·size_h/h` metres forward of the centre,
    /// so a north-up cut at the map's own sampling with a centre on the
    /// pixel grid reproduces the map's pixels exactly.
    ///
    /// Sample points within half a pixel of the map's edge take the edge
    /// pixels. There is no prefilter: an output much coarser than the map
    /// aliases, so blur first (or cut at the map's sampling and scale down
    /// with an area filter) when downsampling by more than about 2×.
    ///
    /// # Errors
    /// [`Error::OutsideMap`] (naming the centre) when a sample point leaves
    /// the map; [`Error::NoData`] when an output pixel touches a nodata map
    /// pixel ([`MAX_NODATA_FRACTION`]); the errors of reading a TIFF map;
    /// [`Error::InvalidParameter`] for a non-finite centre or heading, a size
    /// that is not positive and finite, or a zero output size.
    pub fn cut(
        &self,
        center_local: (f64, f64),
        heading_deg: f64,
        size_m: (f64, f64),
        out_px: (usize, usize),
    ) -> Result<GrayImage> {
        let (cx, cy) = center_local;
        if !(cx.is_finite() && cy.is_finite()) {
            return Err(Error::invalid(
                "center",
                format!("({cx}, {cy})"),
                "must be finite",
            ));
        }
        if !heading_deg.is_finite() {
            return Err(Error::invalid("heading_deg", heading_deg, "must be finite"));
        }
        let (sw, sh) = size_m;
        if !(sw.is_finite() && sh.is_finite() && sw > 0.0 && sh > 0.0) {
            return Err(Error::invalid(
                "size_m",
                format!("({sw}, {sh})"),
                "footprint must be positive and finite",
            ));
        }
        let (ow, oh) = out_px;
        if ow == 0 || oh == 0 {
            return Err(Error::invalid(
                "out_px",
                format!("{ow}×{oh}"),
                "must be at least 1×1",
            ));
        }
        let (s, c) = heading_deg.to_radians().sin_cos();
        // Forward f = (sin θ, cos θ), right r = (cos θ, −sin θ), in local m.
        // Pixel coordinates are affine in local metres, so work in pixels.
        let (c0, r0) = self.pixel_from_local(cx, cy);
        let (c_f, r_f) = {
            let (a, b) = self.pixel_from_local(cx + s, cy + c);
            (a - c0, b - r0)
        };
        let (c_r, r_r) = {
            let (a, b) = self.pixel_from_local(cx + c, cy - s);
            (a - c0, b - r0)
        };
        let (dx, dy) = (sw / ow as f64, sh / oh as f64);
        let (mw, mh) = (self.width(), self.height());
        // The sample point of output pixel (i, j), in map pixels.
        let point = |i: usize, j: usize| {
            let v = (oh as f64 / 2.0 - j as f64 - 0.5) * dy;
            let u = (i as f64 + 0.5 - ow as f64 / 2.0) * dx;
            (snap(c0 + u * c_r + v * c_f), snap(r0 + u * r_r + v * r_f))
        };
        // Pixel coordinates are affine in (i, j): the extremes are at the
        // corners. Read those pixels (and the next ones for the bilinear
        // taps) once.
        let corners = [
            point(0, 0),
            point(ow - 1, 0),
            point(0, oh - 1),
            point(ow - 1, oh - 1),
        ];
        let span = |f: fn(&(f64, f64)) -> f64, max: usize| {
            let lo = corners.iter().map(f).fold(f64::INFINITY, f64::min);
            let hi = corners.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
            let clamp = |v: f64| v.clamp(0.0, (max - 1) as f64).floor() as usize;
            (clamp(lo - 1e-5), (clamp(hi + 1e-5) + 1).min(max - 1))
        };
        let inside = |(col, row): (f64, f64)| {
            col >= -0.5 && row >= -0.5 && col <= mw as f64 - 0.5 && row <= mh as f64 - 0.5
        };
        if !corners.iter().all(|&p| inside(p)) {
            return Err(self.outside("footprint", cx, cy));
        }
        let (i_lo, i_hi) = span(|p| p.0, mw);
        let (j_lo, j_hi) = span(|p| p.1, mh);
        let (out, nodata) = self.with_view((i_lo, j_lo, i_hi, j_hi), |view| {
            let mut out = Vec::with_capacity(ow * oh);
            let mut nodata = 0usize;
            for j in 0..oh {
                for i in 0..ow {
                    let (col, row) = point(i, j);
                    let col = col.clamp(0.0, (mw - 1) as f64);
                    let row = row.clamp(0.0, (mh - 1) as f64);
                    let (i0, j0) = (col.floor() as usize, row.floor() as usize);
                    let (fx, fy) = (col - i0 as f64, row - j0 as f64);
                    let i1 = (i0 + 1).min(mw - 1);
                    let j1 = (j0 + 1).min(mh - 1);
                    let taps = [
                        (i0, j0, (1.0 - fx) * (1.0 - fy)),
                        (i1, j0, fx * (1.0 - fy)),
                        (i0, j1, (1.0 - fx) * fy),
                        (i1, j1, fx * fy),
                    ];
                    let mut value = 0.0f64;
                    let mut bad = false;
                    for (ti, tj, wgt) in taps {
                        if wgt == 0.0 {
                            continue;
                        }
                        let (p, is_nodata) = view.at(ti, tj);
                        bad |= is_nodata;
                        value += wgt * f64::from(p);
                    }
                    if bad {
                        nodata += 1;
                        value = 0.0;
                    }
                    out.push(value as f32);
                }
            }
            (out, nodata)
        })?;
        let fraction = nodata as f64 / (ow * oh) as f64;
        if fraction > MAX_NODATA_FRACTION {
            return Err(Error::NoData {
                map: self.path().to_path_buf(),
                x_m: cx,
                y_m: cy,
                fraction,
                max_fraction: MAX_NODATA_FRACTION,
            });
        }
        GrayImage::new(ow, oh, out)
    }

    /// [`Map::cut`] with heading 0: north up, as reference images are stored.
    ///
    /// # Errors
    /// As [`Map::cut`].
    pub fn cut_north_up(
        &self,
        center_local: (f64, f64),
        size_m: (f64, f64),
        out_px: (usize, usize),
    ) -> Result<GrayImage> {
        self.cut(center_local, 0.0, size_m, out_px)
    }

    /// What `camera` sees from the local point (`x_m`, `y_m`) at `z_m` above
    /// the ground, heading `heading_deg`: [`Map::cut`] with the camera's
    /// footprint and resolution.
    ///
    /// # Errors
    /// As [`Camera::footprint_m`] and [`Map::cut`].
    pub fn camera_view(
        &self,
        camera: &Camera,
        x_m: f64,
        y_m: f64,
        z_m: f64,
        heading_deg: f64,
    ) -> Result<GrayImage> {
        let size = camera.footprint_m(z_m)?;
        self.cut(
            (x_m, y_m),
            heading_deg,
            size,
            (camera.width_px, camera.height_px),
        )
    }
}

/// The frame pixel (x right, y down; pixel centres at integers) that sees
/// the ground point `east_m`, `north_m` metres from the nadir point, for a
/// pinhole camera of `width_px` × `height_px` with `view` (heading, height
/// above the flat ground, horizontal field of view, roll and pitch; the
/// conventions of [`crate::imagery::ViewGeometry`], principal point at the
/// frame centre). `None` when the point is behind the camera.
pub fn frame_pixel_of_ground(
    view: &crate::imagery::ViewGeometry,
    (width_px, height_px): (usize, usize),
    (east_m, north_m): (f64, f64),
) -> Option<(f64, f64)> {
    let (s, c) = view.heading_deg.to_radians().sin_cos();
    // forward f = (sin ψ, cos ψ), right r = (cos ψ, −sin ψ).
    let right = east_m * c - north_m * s;
    let back = -(east_m * s + north_m * c);
    let dn = [right, back, view.altitude_m];
    let r = tilt_rotation(view.roll_deg.to_radians(), view.pitch_deg.to_radians());
    // camera = R_cn · nadir.
    let dc: Vec<f64> = (0..3)
        .map(|i| r[i][0] * dn[0] + r[i][1] * dn[1] + r[i][2] * dn[2])
        .collect();
    if dc[2] <= 1e-9 {
        return None;
    }
    let focal_px = (width_px as f64 / 2.0) / (view.hfov_deg.to_radians() / 2.0).tan();
    Some((
        (width_px as f64 - 1.0) / 2.0 + focal_px * dc[0] / dc[2],
        (height_px as f64 - 1.0) / 2.0 + focal_px * dc[1] / dc[2],
    ))
}

/// R_cn, directions of the level (nadir) camera → the tilted camera
/// (image x right, y down, z along the optical axis; body axes
/// forward–right–down; roll right side down positive, pitch nose up
/// positive): the rotation of the geometric correction of
/// [`crate::imagery`].
pub(crate) fn tilt_rotation(roll: f64, pitch: f64) -> [[f64; 3]; 3] {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let rx = [[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]];
    let ry = [[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]];
    let level_from_body = mul3(&ry, &rx);
    let body_from_camera = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
    let level_from_camera = mul3(&level_from_body, &body_from_camera);
    mul3(&transpose3(&level_from_camera), &body_from_camera)
}

fn mul3(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

fn transpose3(a: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut t = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            t[i][j] = a[j][i];
        }
    }
    t
}

/// Rounds pixel coordinates within 1e-6 of an integer to it, so cuts on the
/// pixel grid copy pixels exactly despite rounding in the transforms.
fn snap(v: f64) -> f64 {
    let r = v.round();
    if (v - r).abs() < 1e-6 { r } else { v }
}
