//! Geometric correction and placement of the working area as one projective
//! map from C_s to the source frame ([`SourceMap`]), and area averaging
//! through it by bilinear supersampling (§3.2).

use super::config::ImageryConfig;
use super::raster::{PixelBox, Raster};
use super::view::{IDENTITY, ViewGeometry, mat_mul, tilt_rotation};

/// Maps continuous C_s coordinates (U, V) ∈ [0, N]² (pixel (u, v) covers
/// [u, u+1] × [v, v+1]) to source *index* coordinates (pixel i's centre at
/// i) in homogeneous form: `[x', y', w'] = P·[U, V, 1]`, source = (x'/w',
/// y'/w').
///
/// P = K' · R_cn · A, where A takes (U, V) to the ground (east, south, metres
/// from the nadir point) and on to normalised nadir-camera coordinates
/// rotated into the camera's heading, R_cn rotates them into the tilted
/// camera, and K' is the camera matrix in index coordinates.
pub(super) struct SourceMap {
    p: [[f64; 3]; 3],
}

impl SourceMap {
    pub(super) fn new(
        width: usize,
        height: usize,
        config: &ImageryConfig,
        view: Option<&ViewGeometry>,
    ) -> Self {
        let n = config.size as f64;
        let (w, h) = (width as f64, height as f64);
        // Side of the working area, corrected pixels.
        let side = config.working_area.fraction * w.min(h);
        // (gsd of the corrected frame, metres/px; focal/altitude, 1/m;
        // heading; tilt rotation camera ← nadir camera).
        let (gsd_out, inv_gsd_src, heading, r_cn) = match view {
            None => (1.0, 1.0, 0.0, IDENTITY),
            Some(v) => {
                let gsd_src = v.gsd_m(width);
                (
                    config.gsd_m.unwrap_or(gsd_src),
                    1.0 / gsd_src,
                    v.heading_deg.to_radians(),
                    tilt_rotation(v.roll_deg.to_radians(), v.pitch_deg.to_radians()),
                )
            }
        };
        // (U, V) → (east, south) metres: e = (U/N − 1/2)·side·gsd_out.
        let m = side * gsd_out / n;
        let c = -side * gsd_out / 2.0;
        // (east, south) → nadir camera (x_n right, y_n down), scaled by
        // focal/altitude = 1/gsd_src so K' needs only the principal point:
        // up = n cosψ + e sinψ, right = −n sinψ + e cosψ, with n = −s.
        let (sin, cos) = (heading.sin(), heading.cos());
        // x = right = e cos + s sin;  y = −up = s cos − e sin.
        let rot = [[cos, sin], [-sin, cos]];
        let mut a = [[0.0; 3]; 3];
        for i in 0..2 {
            a[i][0] = rot[i][0] * m * inv_gsd_src;
            a[i][1] = rot[i][1] * m * inv_gsd_src;
            a[i][2] = (rot[i][0] + rot[i][1]) * c * inv_gsd_src;
        }
        a[2] = [0.0, 0.0, 1.0];
        // The homogeneous coordinate is scaled by the focal length in pixels
        // so that K' = [[1, 0, cx], [0, 1, cy], [0, 0, 1/f]] after R_cn.
        let focal_px = match view {
            None => 1.0,
            Some(v) => (w / 2.0) / (v.hfov_deg.to_radians() / 2.0).tan(),
        };
        // In normalised camera coordinates the third component is 1/f of
        // the pixel units used above; fold that into A's last row and K'.
        let mut a_norm = a;
        a_norm[2] = [0.0, 0.0, focal_px];
        // Now [x_px, y_px, f] = A·[U,V,1] with pixel offsets from the
        // principal point; R_cn acts on directions, which are (x, y, f).
        let rotated = mat_mul(&r_cn, &a_norm);
        let k = [
            [1.0, 0.0, (w - 1.0) / 2.0 / focal_px],
            [0.0, 1.0, (h - 1.0) / 2.0 / focal_px],
            [0.0, 0.0, 1.0 / focal_px],
        ];
        let mut p = mat_mul(&k, &rotated);
        // Scale so that P[2][2] = 1 in the level case (cosmetic, exact).
        let s = p[2][2];
        if s.abs() > 0.0 {
            for row in &mut p {
                for v in row.iter_mut() {
                    *v /= s;
                }
            }
        }
        SourceMap { p }
    }

    /// Source index coordinates of C_s point (U, V), or `None` behind the
    /// camera.
    fn apply(&self, u: f64, v: f64) -> Option<(f64, f64)> {
        let p = &self.p;
        let w = p[2][0] * u + p[2][1] * v + p[2][2];
        if w <= 1e-9 {
            return None;
        }
        Some((
            (p[0][0] * u + p[0][1] * v + p[0][2]) / w,
            (p[1][0] * u + p[1][1] * v + p[1][2]) / w,
        ))
    }

    fn is_affine(&self) -> bool {
        self.p[2][0] == 0.0 && self.p[2][1] == 0.0
    }

    /// `Some((kx, x0, ky, y0))` when the map is x = kx·U + x0, y = ky·V + y0
    /// with kx, ky > 0 (no rotation, no tilt).
    pub(super) fn axis_aligned(&self) -> Option<(f64, f64, f64, f64)> {
        let p = &self.p;
        let tiny = 1e-12 * (p[0][0].abs() + p[1][1].abs());
        (self.is_affine()
            && p[0][1].abs() <= tiny
            && p[1][0].abs() <= tiny
            && p[0][0] > 0.0
            && p[1][1] > 0.0)
            .then(|| (p[0][0], p[0][2], p[1][1], p[1][2]))
    }

    /// Share of the C_s pixels inside the working area whose centre maps
    /// outside the frame (beyond its outer pixel edges) or behind the camera.
    pub(super) fn outside_fraction(
        &self,
        width: usize,
        height: usize,
        n: usize,
        mask: &[bool],
    ) -> f64 {
        let (w, h) = (width as f64, height as f64);
        // The four corner centres inside (by a margin of 1e-6 px) put every
        // centre inside: the map's denominator is affine in (u, v), so
        // positive at the corners it is positive on the square, and there
        // the map takes each centre into the convex hull of the corners'
        // images, which lies in the frame's (convex) rectangle.
        let nf = n as f64;
        let well_inside = |(x, y): (f64, f64)| {
            const M: f64 = 1e-6;
            x >= -0.5 + M && x <= w - 0.5 - M && y >= -0.5 + M && y <= h - 0.5 - M
        };
        let corners = [
            (0.5, 0.5),
            (nf - 0.5, 0.5),
            (0.5, nf - 0.5),
            (nf - 0.5, nf - 0.5),
        ];
        if n > 0
            && corners
                .iter()
                .all(|&(u, v)| self.apply(u, v).is_some_and(well_inside))
        {
            return 0.0;
        }
        self.counted_outside_fraction(width, height, n, mask)
    }

    /// [`SourceMap::outside_fraction`] by mapping every centre.
    fn counted_outside_fraction(
        &self,
        width: usize,
        height: usize,
        n: usize,
        mask: &[bool],
    ) -> f64 {
        let (w, h) = (width as f64, height as f64);
        let mut inside_area = 0usize;
        let mut outside = 0usize;
        for v in 0..n {
            for u in 0..n {
                if !mask[v * n + u] {
                    continue;
                }
                inside_area += 1;
                let out = match self.apply(u as f64 + 0.5, v as f64 + 0.5) {
                    None => true,
                    Some((x, y)) => !(x >= -0.5 && x <= w - 0.5 && y >= -0.5 && y <= h - 0.5),
                };
                outside += usize::from(out);
            }
        }
        outside as f64 / inside_area.max(1) as f64
    }

    /// Longest side of a C_s pixel's footprint on the source frame, source
    /// pixels (at least 1).
    pub(super) fn footprint_px(&self, n: usize) -> f64 {
        let nf = n as f64;
        let corners = [(0.0, 0.0), (nf, 0.0), (nf, nf), (0.0, nf)];
        let pts: Vec<Option<(f64, f64)>> = corners.iter().map(|&(u, v)| self.apply(u, v)).collect();
        let mut longest: f64 = 1.0;
        for i in 0..4 {
            if let (Some(a), Some(b)) = (pts[i], pts[(i + 1) % 4]) {
                longest = longest.max(((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt());
            }
        }
        (longest / nf).max(1.0)
    }

    /// Sub-samples per C_s pixel side: ⌈footprint in source pixels⌉, so the
    /// samples are at most one source pixel apart.
    #[cfg(test)]
    fn subsamples(&self, n: usize) -> usize {
        (self.footprint_px(n).ceil() as usize).clamp(1, 256)
    }

    /// The same map into the image of q×q blocks whose block (0, 0) starts at
    /// source pixel (x_min, y_min): block i's centre is at source index
    /// x_min + q·i + (q − 1)/2.
    pub(super) fn decimated(&self, q: usize, x_min: usize, y_min: usize) -> SourceMap {
        let q = q as f64;
        let t = [
            [1.0 / q, 0.0, -(x_min as f64 + (q - 1.0) / 2.0) / q],
            [0.0, 1.0 / q, -(y_min as f64 + (q - 1.0) / 2.0) / q],
            [0.0, 0.0, 1.0],
        ];
        SourceMap {
            p: mat_mul(&t, &self.p),
        }
    }

    /// Bounding box (clamped to the frame) of the source positions the
    /// sampling reads, including the bilinear neighbour.
    pub(super) fn source_bbox(
        &self,
        width: usize,
        height: usize,
        n: usize,
        sub: usize,
    ) -> PixelBox {
        let (w, h) = (width as f64 - 1.0, height as f64 - 1.0);
        let (lo, hi) = (0.5 / sub as f64, n as f64 - 0.5 / sub as f64);
        let mut x_min = f64::INFINITY;
        let mut x_max = f64::NEG_INFINITY;
        let mut y_min = f64::INFINITY;
        let mut y_max = f64::NEG_INFINITY;
        for (u, v) in [
            (lo, lo),
            (hi, lo),
            (hi, hi),
            (lo, hi),
            (0.0, 0.0),
            (n as f64, n as f64),
            (0.0, n as f64),
            (n as f64, 0.0),
        ] {
            match self.apply(u, v) {
                Some((x, y)) => {
                    let (x, y) = (x.clamp(0.0, w), y.clamp(0.0, h));
                    x_min = x_min.min(x);
                    x_max = x_max.max(x);
                    y_min = y_min.min(y);
                    y_max = y_max.max(y);
                }
                None => {
                    return PixelBox {
                        x_min: 0,
                        x_max: width - 1,
                        y_min: 0,
                        y_max: height - 1,
                    };
                }
            }
        }
        PixelBox {
            x_min: x_min.floor() as usize,
            x_max: (x_max.ceil() as usize + 1).min(width - 1),
            y_min: y_min.floor() as usize,
            y_max: (y_max.ceil() as usize + 1).min(height - 1),
        }
    }

    /// Area averaging by `sub`×`sub` bilinear samples per C_s pixel, in one
    /// inverse-mapped pass. Positions are clamped to the frame (border
    /// replicated); `raster` must cover [`SourceMap::source_bbox`].
    pub(super) fn supersample(
        &self,
        raster: &Raster<'_>,
        width: usize,
        height: usize,
        n: usize,
        sub: usize,
    ) -> Vec<f32> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            #[allow(unsafe_code)]
            // SAFETY: the CPU has AVX2; the function itself is safe code.
            return unsafe { self.supersample_avx2(raster, width, height, n, sub) };
        }
        self.supersample_of(raster, width, height, n, sub)
    }

    /// [`SourceMap::supersample`] compiled for AVX2: the compiler keeps
    /// most of its f64 arithmetic two lanes wide here, but its share of a
    /// pose-search frame fell from 3.8 to 2.7 % (`perf`, Landsat); each
    /// value by the same operations, so the same samples (tested).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn supersample_avx2(
        &self,
        raster: &Raster<'_>,
        width: usize,
        height: usize,
        n: usize,
        sub: usize,
    ) -> Vec<f32> {
        self.supersample_of(raster, width, height, n, sub)
    }

    #[inline(always)]
    fn supersample_of(
        &self,
        raster: &Raster<'_>,
        width: usize,
        height: usize,
        n: usize,
        sub: usize,
    ) -> Vec<f32> {
        let (fw, fh) = (width as f64 - 1.0, height as f64 - 1.0);
        let step = 1.0 / sub as f64;
        let weight = 1.0 / (sub * sub) as f32;
        let affine = self.is_affine();
        let p = &self.p;
        let mut out = Vec::with_capacity(n * n);
        if sub == 1 && affine {
            // One sample at each pixel's centre: the loop below for sub = 1
            // (the same positions and values) — the case of a frame turned
            // and scaled up (a working area of fewer frame pixels than C_s
            // has). A row's positions, indices and weights first, in f64
            // alone (⌊x⌋ and the indices by the 2⁵² rounding trick, selects
            // for the border: it vectorises, a float-to-integer conversion
            // does not), then the interpolation: [`bilinear`]'s arithmetic.
            const M52: f64 = 4_503_599_627_370_496.0; // 2⁵²
            let floor = |x: f64| {
                // x ≥ 0: x + 2⁵² rounds x to an integer.
                let r = (x + M52) - M52;
                if r > x { r - 1.0 } else { r }
            };
            let index = |i: f64| ((i + M52).to_bits() - M52.to_bits()) as usize;
            let (rw, last_x, last_y) = (
                raster.width as f64,
                (raster.width - 1) as f64,
                (raster.height - 1) as f64,
            );
            let (ox, oy) = (raster.x0 as f64, raster.y0 as f64);
            let mut at = vec![[0usize; 4]; n];
            let mut weights = vec![(0.0f32, 0.0f32); n];
            for v in 0..n {
                let vv = v as f64 + 0.5;
                let mut u0 = 0.5f64;
                for (a, wt) in at.iter_mut().zip(weights.iter_mut()) {
                    let x = (p[0][0] * u0 + p[0][1] * vv + p[0][2]).clamp(0.0, fw);
                    let y = (p[1][0] * u0 + p[1][1] * vv + p[1][2]).clamp(0.0, fh);
                    u0 += 1.0;
                    let (lx, ly) = ((x - ox).max(0.0), (y - oy).max(0.0));
                    let (x0, y0) = (floor(lx).min(last_x), floor(ly).min(last_y));
                    let dx = if x0 < last_x { 1.0 } else { 0.0 };
                    let dy = if y0 < last_y { rw } else { 0.0 };
                    let i00 = y0 * rw + x0;
                    *wt = ((lx - x0) as f32, (ly - y0) as f32);
                    *a = [
                        index(i00),
                        index(i00 + dx),
                        index(i00 + dy),
                        index(i00 + dy + dx),
                    ];
                }
                for (&[i00, i01, i10, i11], &(fx, fy)) in at.iter().zip(&weights) {
                    let d = raster.data;
                    let top = d[i00] + fx * (d[i01] - d[i00]);
                    let bottom = d[i10] + fx * (d[i11] - d[i10]);
                    out.push(top + fy * (bottom - top));
                }
            }
            return out;
        }
        for v in 0..n {
            for u in 0..n {
                let mut acc = 0.0f32;
                for j in 0..sub {
                    let vv = v as f64 + (j as f64 + 0.5) * step;
                    let u0 = u as f64 + 0.5 * step;
                    // Row start and increment along U, homogeneous.
                    let mut x = p[0][0] * u0 + p[0][1] * vv + p[0][2];
                    let mut y = p[1][0] * u0 + p[1][1] * vv + p[1][2];
                    let mut hw = p[2][0] * u0 + p[2][1] * vv + p[2][2];
                    let (dx, dy, dw) = (p[0][0] * step, p[1][0] * step, p[2][0] * step);
                    for _ in 0..sub {
                        let (sx, sy) = if affine {
                            (x, y)
                        } else if hw > 1e-9 {
                            (x / hw, y / hw)
                        } else {
                            // Behind the camera: counted by
                            // `outside_fraction`; any finite value will do.
                            (fw / 2.0, fh / 2.0)
                        };
                        acc += weight * bilinear(raster, sx.clamp(0.0, fw), sy.clamp(0.0, fh));
                        x += dx;
                        y += dy;
                        hw += dw;
                    }
                }
                out.push(acc);
            }
        }
        out
    }
}

/// Bilinear interpolation at frame index coordinates (x, y), already clamped
/// to the frame and inside `raster`.
#[inline(always)]
fn bilinear(raster: &Raster<'_>, x: f64, y: f64) -> f32 {
    let lx = (x - raster.x0 as f64).max(0.0);
    let ly = (y - raster.y0 as f64).max(0.0);
    let x0 = (lx as usize).min(raster.width - 1);
    let y0 = (ly as usize).min(raster.height - 1);
    let x1 = (x0 + 1).min(raster.width - 1);
    let y1 = (y0 + 1).min(raster.height - 1);
    let fx = (lx - x0 as f64) as f32;
    let fy = (ly - y0 as f64) as f32;
    let row0 = &raster.data[y0 * raster.width..];
    let row1 = &raster.data[y1 * raster.width..];
    let top = row0[x0] + fx * (row0[x1] - row0[x0]);
    let bottom = row1[x0] + fx * (row1[x1] - row1[x0]);
    top + fy * (bottom - top)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_corner_check_agrees_with_mapping_every_centre() {
        // Views turned, tilted and low, working areas from a third of the
        // frame to all of it: wherever the corners say "all inside", every
        // centre is (and the check is taken often enough to matter).
        let mut fast = 0;
        for fraction in [0.3, 0.7, 0.9, 1.0] {
            for heading in [0.0, 17.0, 45.0, 133.0] {
                for (roll, pitch) in [(0.0, 0.0), (6.0, -4.0), (-12.0, 9.0)] {
                    let config = ImageryConfig {
                        size: 24,
                        working_area: super::super::WorkingArea {
                            fraction,
                            ..Default::default()
                        },
                        ..ImageryConfig::default()
                    };
                    let view = ViewGeometry {
                        roll_deg: roll,
                        pitch_deg: pitch,
                        ..ViewGeometry::level(heading, 50.0, 60.0)
                    };
                    let map = SourceMap::new(120, 90, &config, Some(&view));
                    let mask = vec![true; 24 * 24];
                    let (quick, counted) = (
                        map.outside_fraction(120, 90, 24, &mask),
                        map.counted_outside_fraction(120, 90, 24, &mask),
                    );
                    if quick == 0.0 {
                        fast += 1;
                        assert_eq!(counted, 0.0, "{fraction} {heading} {roll} {pitch}");
                    } else {
                        assert_eq!(quick, counted);
                    }
                }
            }
        }
        assert!(fast >= 10, "{fast} of 48 by the corners");
    }
    use crate::imagery::scale::{Axis, separable_area_average};
    use crate::imagery::testing::{image, pattern, raw_config};

    #[test]
    fn supersampling_agrees_with_exact_area_averaging() {
        let frame = image(96, 80, pattern);
        let config = raw_config(16);
        let map = SourceMap::new(96, 80, &config, None);
        let (kx, x0, ky, y0) = map.axis_aligned().unwrap();
        let axes = [
            Axis {
                scale: kx,
                offset: x0,
                len: 96,
                samples: 16,
            },
            Axis {
                scale: ky,
                offset: y0,
                len: 80,
                samples: 16,
            },
        ];
        let exact = separable_area_average(&frame.view(), axes, &[1.0]);
        let sub = map.subsamples(16);
        assert_eq!(sub, 5);
        let sampled = map.supersample(&frame.view(), 96, 80, 16, sub);
        for (a, b) in exact.iter().zip(&sampled) {
            assert!((a - b).abs() < 5e-3, "{a} vs {b}");
        }
    }

    #[test]
    fn the_dispatched_supersampling_is_the_portable_one_bit_for_bit() {
        // Turned views (affine, one and three samples a pixel) and a tilted
        // one (projective): AVX2 where the CPU has it against the portable
        // build.
        let frame = image(96, 80, pattern);
        let config = raw_config(16);
        let tilted = ViewGeometry {
            roll_deg: 12.0,
            ..ViewGeometry::level(30.0, 50.0, 70.0)
        };
        for geometry in [ViewGeometry::level(37.0, 50.0, 70.0), tilted] {
            let map = SourceMap::new(96, 80, &config, Some(&geometry));
            for sub in [1, 3] {
                let a = map.supersample(&frame.view(), 96, 80, 16, sub);
                let b = map.supersample_of(&frame.view(), 96, 80, 16, sub);
                let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&a), bits(&b), "{geometry:?} {sub}");
            }
        }
    }

    #[test]
    fn level_north_view_at_own_gsd_is_the_identity_map() {
        let config = ImageryConfig::default();
        let none = SourceMap::new(64, 48, &config, None);
        let level = SourceMap::new(64, 48, &config, Some(&ViewGeometry::level(0.0, 50.0, 70.0)));
        let a = none.axis_aligned().unwrap();
        let b = level.axis_aligned().unwrap();
        assert!(
            (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9,
            "{a:?} {b:?}"
        );
        assert!(
            (a.2 - b.2).abs() < 1e-9 && (a.3 - b.3).abs() < 1e-9,
            "{a:?} {b:?}"
        );
        // Working area 48 px centred in 64: x from 8 to 56 (edges).
        assert!((a.0 - 1.5).abs() < 1e-12 && (a.1 + 0.5 - 8.0).abs() < 1e-12);
    }

    #[test]
    fn heading_east_reads_the_top_of_the_frame_into_the_east() {
        // Camera up axis east: the ground to the east is at the frame's top.
        let config = ImageryConfig::default();
        let map = SourceMap::new(
            64,
            64,
            &config,
            Some(&ViewGeometry::level(90.0, 50.0, 70.0)),
        );
        let n = config.size as f64;
        let (x, y) = map.apply(n - 0.5, n / 2.0).unwrap(); // east edge of C_s
        assert!(y < 2.0 && (x - 31.5).abs() < 1e-6, "({x}, {y})");
        let (x, y) = map.apply(n / 2.0, 0.5).unwrap(); // north edge of C_s
        assert!(x < 2.0 && (y - 31.5).abs() < 1e-6, "({x}, {y})");
    }

    #[test]
    fn nose_up_pitch_puts_the_nadir_below_the_frame_centre() {
        let config = ImageryConfig::default();
        let n = config.size as f64;
        let pitched = ViewGeometry {
            pitch_deg: 10.0,
            ..ViewGeometry::level(0.0, 50.0, 70.0)
        };
        let map = SourceMap::new(64, 64, &config, Some(&pitched));
        let (x, y) = map.apply(n / 2.0, n / 2.0).unwrap();
        let focal = 32.0 / 35f64.to_radians().tan();
        assert!((x - 31.5).abs() < 1e-9, "{x}");
        assert!(
            (y - 31.5 - focal * 10f64.to_radians().tan()).abs() < 1e-9,
            "{y}"
        );
        let rolled = ViewGeometry {
            roll_deg: 10.0,
            ..ViewGeometry::level(0.0, 50.0, 70.0)
        };
        let map = SourceMap::new(64, 64, &config, Some(&rolled));
        let (x, y) = map.apply(n / 2.0, n / 2.0).unwrap();
        assert!(
            (x - 31.5 - focal * 10f64.to_radians().tan()).abs() < 1e-9,
            "{x}"
        );
        assert!((y - 31.5).abs() < 1e-9, "{y}");
    }
}
