//! Pose hypotheses (docs/design.md §10): a heading error rotates the
//! structural image, an altitude error scales it. The query's working area
//! is made once at [`PATCH_FACTOR`] samples per structural pixel over an
//! enlarged extent (the *patch*); the N×N structural image of any
//! hypothesis is then sampled from it — each structural pixel the mean of
//! 2×2 bilinear samples at the rotated and scaled positions — instead of
//! correcting the frame again (tested against the direct correction of
//! the frame with the corrected view: correlation > 0.98).

use super::{GrayImage, ImageryConfig, ViewGeometry, WorkingArea, structural_image};
use crate::error::{Error, Result};

/// One hypothesis of the pose error: the true heading is the reported one
/// plus `rotation_deg`, the true altitude the reported one times `scale`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseHypothesis {
    /// Heading correction, degrees (true = reported + this).
    pub rotation_deg: f64,
    /// Altitude factor (true = reported × this), > 0.
    pub scale: f64,
}

impl PoseHypothesis {
    /// No correction.
    pub const IDENTITY: PoseHypothesis = PoseHypothesis {
        rotation_deg: 0.0,
        scale: 1.0,
    };
}

/// Samples per structural pixel in the patch.
pub const PATCH_FACTOR: usize = 2;

/// The query's corrected working area at [`PATCH_FACTOR`] samples per
/// structural pixel, enlarged by a margin so rotated and scaled hypotheses
/// stay inside (as far as the frame allows).
#[derive(Clone, Debug)]
pub struct QueryPatch {
    patch: GrayImage,
    n: usize,
}

impl QueryPatch {
    /// The patch of `frame` seen with `view` under `signal` (its N, working
    /// area and GSD): side 2N + 2m samples, m chosen so the patch reaches
    /// the frame's shorter side (working-area fraction 1).
    ///
    /// # Errors
    /// Those of [`structural_image`].
    pub fn new(frame: &GrayImage, signal: &ImageryConfig, view: &ViewGeometry) -> Result<Self> {
        let n = signal.size;
        let inner = PATCH_FACTOR * n;
        let fraction = signal.working_area.fraction;
        // Largest side whose working area stays within the shorter side.
        let side = ((inner as f64 / fraction).floor() as usize).max(inner);
        let side = side - (side - inner) % 2;
        let config = ImageryConfig {
            size: side,
            working_area: WorkingArea {
                fraction: (fraction * side as f64 / inner as f64).min(1.0),
                ..signal.working_area
            },
            quantization_levels: None,
            ..*signal
        };
        let patch = structural_image(frame, config, Some(view))?;
        Ok(QueryPatch { patch, n })
    }

    /// The raw patch.
    pub fn image(&self) -> &GrayImage {
        &self.patch
    }

    /// The N×N structural image of hypothesis `h`, z-scored: each pixel the
    /// mean of 2×2 bilinear samples of the patch at the rotated and scaled
    /// positions.
    ///
    /// # Errors
    /// [`Error::FlatTerrain`] for a flat result; [`Error::InvalidParameter`]
    /// for a non-positive scale.
    pub fn brightness(&self, h: PoseHypothesis) -> Result<GrayImage> {
        let mut v = self.sample(&self.patch, h, self.n);
        zscore(&mut v)?;
        GrayImage::new(self.n, self.n, v)
    }

    /// The three orientation channels of hypothesis `h` at N×N (not
    /// normalised): gradient magnitude m and the doubled-angle pair
    /// m·cos 2φ, m·sin 2φ, computed on the patch, smoothed, sampled like
    /// [`QueryPatch::brightness`], the pair rotated with the hypothesis.
    pub fn orientation(&self, h: PoseHypothesis) -> [Vec<f32>; 3] {
        let ch = orientation_channels(&self.patch);
        let m = self.sample(&ch[0], h, self.n);
        let c = self.sample(&ch[1], h, self.n);
        let s = self.sample(&ch[2], h, self.n);
        let (sin2, cos2) = (2.0 * h.rotation_deg.to_radians()).sin_cos();
        let (sin2, cos2) = (sin2 as f32, cos2 as f32);
        let c2: Vec<f32> = c
            .iter()
            .zip(&s)
            .map(|(&c, &s)| cos2 * c - sin2 * s)
            .collect();
        let s2: Vec<f32> = c
            .iter()
            .zip(&s)
            .map(|(&c, &s)| sin2 * c + cos2 * s)
            .collect();
        [m, c2, s2]
    }

    fn sample(&self, src: &GrayImage, h: PoseHypothesis, out: usize) -> Vec<f32> {
        let f = (PATCH_FACTOR * self.n) as f64 / out as f64;
        let c = (src.width() as f64 - 1.0) / 2.0;
        let (sin, cos) = h.rotation_deg.to_radians().sin_cos();
        let k = 1.0 / h.scale;
        let sub = [-0.25, 0.25];
        let mut values = Vec::with_capacity(out * out);
        for v in 0..out {
            for u in 0..out {
                let mut s = 0.0f64;
                for dy in sub {
                    for dx in sub {
                        let a = (u as f64 + 0.5 + dx - out as f64 / 2.0) * f;
                        let b = (v as f64 + 0.5 + dy - out as f64 / 2.0) * f;
                        let x = c + k * (cos * a + sin * b);
                        let y = c + k * (-sin * a + cos * b);
                        s += f64::from(bilinear(src, x, y));
                    }
                }
                values.push((s / 4.0) as f32);
            }
        }
        values
    }
}

/// Gradient magnitude and doubled-angle channels of `img` (central
/// differences, border replicated), each smoothed by a 3×3 binomial filter.
pub fn orientation_channels(img: &GrayImage) -> [GrayImage; 3] {
    let (w, h) = (img.width(), img.height());
    let at = |x: isize, y: isize| {
        img.get(
            x.clamp(0, w as isize - 1) as usize,
            y.clamp(0, h as isize - 1) as usize,
        )
    };
    let mut m = vec![0.0f32; w * h];
    let mut c = vec![0.0f32; w * h];
    let mut s = vec![0.0f32; w * h];
    for y in 0..h as isize {
        for x in 0..w as isize {
            let gx = (at(x + 1, y) - at(x - 1, y)) / 2.0;
            let gy = (at(x, y + 1) - at(x, y - 1)) / 2.0;
            let mag = (gx * gx + gy * gy).sqrt();
            let k = y as usize * w + x as usize;
            m[k] = mag;
            if mag > 0.0 {
                c[k] = (gx * gx - gy * gy) / mag;
                s[k] = 2.0 * gx * gy / mag;
            }
        }
    }
    let smooth = |v: Vec<f32>| -> GrayImage {
        let g = |x: isize, y: isize| {
            v[y.clamp(0, h as isize - 1) as usize * w + x.clamp(0, w as isize - 1) as usize]
        };
        let mut out = vec![0.0f32; w * h];
        for y in 0..h as isize {
            for x in 0..w as isize {
                let mut acc = 0.0;
                for (dy, wy) in [(-1, 1.0), (0, 2.0), (1, 1.0)] {
                    for (dx, wx) in [(-1, 1.0), (0, 2.0), (1, 1.0)] {
                        acc += wx * wy * g(x + dx, y + dy);
                    }
                }
                out[y as usize * w + x as usize] = acc / 16.0;
            }
        }
        GrayImage::new(w, h, out).unwrap_or_else(|_| img.clone())
    };
    [smooth(m), smooth(c), smooth(s)]
}

fn bilinear(img: &GrayImage, x: f64, y: f64) -> f32 {
    let (w, h) = (img.width(), img.height());
    let x = x.clamp(0.0, (w - 1) as f64);
    let y = y.clamp(0.0, (h - 1) as f64);
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
    let top = img.get(x0, y0) * (1.0 - fx) + img.get(x1, y0) * fx;
    let bottom = img.get(x0, y1) * (1.0 - fx) + img.get(x1, y1) * fx;
    top * (1.0 - fy) + bottom * fy
}

fn zscore(v: &mut [f32]) -> Result<()> {
    let n = v.len().max(1) as f64;
    let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
    let var = v
        .iter()
        .map(|&x| (f64::from(x) - mean).powi(2))
        .sum::<f64>()
        / n;
    let sd = var.sqrt();
    if sd.is_nan() || sd <= 1e-9 {
        return Err(Error::FlatTerrain { std_dev: sd });
    }
    for x in v.iter_mut() {
        *x = ((f64::from(*x) - mean) / sd) as f32;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::footprint::Camera;
    use crate::io::map::Map;

    fn corr(a: &GrayImage, b: &GrayImage) -> f64 {
        let n = a.pixels().len() as f64;
        a.pixels()
            .iter()
            .zip(b.pixels())
            .map(|(&x, &y)| f64::from(x) * f64::from(y))
            .sum::<f64>()
            / n
    }

    #[test]
    fn hypotheses_equal_direct_structural_images_of_the_corrected_view() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/aerial");
        let map = Map::open(&root.join("spacenet_atlanta_pan_0.5m.tif"), None).unwrap();
        let camera = Camera::new(60.0, 116, 116).unwrap();
        let frame = map.camera_view(&camera, 10.0, -20.0, 50.0, 37.0).unwrap();
        let mut signal = ImageryConfig {
            gsd_m: Some(camera.gsd_m(50.0).unwrap()),
            ..ImageryConfig::default()
        };
        signal.working_area.fraction = 0.7;
        let reported = ViewGeometry::level(37.0, 50.0, 60.0);
        let patch = QueryPatch::new(&frame, &signal, &reported).unwrap();
        for (rot, scale) in [(0.0, 1.0), (8.0, 1.0), (-12.0, 1.0), (0.0, 1.1), (6.0, 0.9)] {
            let h = PoseHypothesis {
                rotation_deg: rot,
                scale,
            };
            let got = patch.brightness(h).unwrap();
            let view = ViewGeometry::level(37.0 + rot, 50.0 * scale, 60.0);
            let want = structural_image(&frame, signal, Some(&view)).unwrap();
            let c = corr(&got, &want);
            let wrong = structural_image(
                &frame,
                signal,
                Some(&ViewGeometry::level(37.0 - rot, 50.0 / scale, 60.0)),
            )
            .unwrap();
            // The opposite correction is clearly worse: the test can fail.
            let opposite = corr(&got, &wrong);
            assert!(c > 0.98, "rot {rot} scale {scale}: corr {c}");
            if (rot, scale) != (0.0, 1.0) {
                assert!(
                    opposite < 0.9,
                    "rot {rot} scale {scale}: opposite {opposite}"
                );
            }
            // Orientation: against channels of the direct 2N image, 2×2 averaged.
            let big = ImageryConfig {
                size: 2 * signal.size,
                ..signal
            };
            let direct = structural_image(&frame, big, Some(&view)).unwrap();
            let ch = orientation_channels(&direct);
            let got = patch.orientation(h);
            for k in 0..3 {
                let want: Vec<f32> = (0..32 * 32)
                    .map(|i| {
                        let (u, v) = (i % 32, i / 32);
                        let g = |x, y| ch[k].get(x, y);
                        (g(2 * u, 2 * v)
                            + g(2 * u + 1, 2 * v)
                            + g(2 * u, 2 * v + 1)
                            + g(2 * u + 1, 2 * v + 1))
                            / 4.0
                    })
                    .collect();
                let z = |v: &[f32]| {
                    let mut v = v.to_vec();
                    zscore(&mut v).unwrap();
                    GrayImage::new(32, 32, v).unwrap()
                };
                let cc = corr(&z(&got[k]), &z(&want));
                assert!(cc > 0.97, "rot {rot} scale {scale} channel {k}: corr {cc}");
            }
        }
    }
}
