//! Pose hypotheses (docs/design.md §10): a heading error rotates the
//! structural image, an altitude error scales it. The query's working area
//! is made once at [`PATCH_FACTOR`] samples per structural pixel over an
//! enlarged extent (the *patch*); the N×N structural image of any
//! hypothesis is then sampled from it — each structural pixel a bilinear
//! sample, at its rotated and scaled centre, of the patch's 2×2 box means
//! (made once: at the reported pose exactly the 2×2 block means of the
//! patch) — instead of correcting the frame again (tested against the
//! direct correction of the frame with the corrected view: correlation >
//! 0.98).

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
    /// The patch's 2×2 box means ([`box2`]), as [`QueryPatch::sample`]
    /// reads them.
    brightness: Vec<[f32; 1]>,
    n: usize,
    /// The 2×2 box means of the patch's orientation channels, interleaved
    /// per pixel (r, r·cos 2φ, r·sin 2φ), made on first use.
    channels: std::sync::OnceLock<Vec<[f32; 3]>>,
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
        // Largest side whose working area stays within the shorter side;
        // where that much of it falls outside the frame (a rotated view, a
        // frame taken low), smaller sides in steps of 2 m down to the working
        // area itself: hypotheses reaching past the patch take its border.
        let largest = ((inner as f64 / fraction).floor() as usize).max(inner);
        let largest = largest - (largest - inner) % 2;
        let step = ((largest - inner) / 8).max(2);
        let step = step + step % 2;
        let mut side = largest;
        loop {
            let config = ImageryConfig {
                size: side,
                working_area: WorkingArea {
                    fraction: (fraction * side as f64 / inner as f64).min(1.0),
                    ..signal.working_area
                },
                quantization_levels: None,
                ..*signal
            };
            match structural_image(frame, config, Some(view)) {
                Ok(patch) => {
                    let px: Vec<[f32; 1]> = patch.pixels().iter().map(|&v| [v]).collect();
                    return Ok(QueryPatch {
                        brightness: box2(&px, patch.width(), patch.height()),
                        patch,
                        n,
                        channels: std::sync::OnceLock::new(),
                    });
                }
                Err(Error::WorkingAreaOutsideFrame { .. }) if side > inner => {
                    side = side.saturating_sub(step).max(inner);
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// The raw patch.
    pub fn image(&self) -> &GrayImage {
        &self.patch
    }

    /// The N×N structural image of hypothesis `h`, z-scored: each pixel a
    /// bilinear sample of the patch's 2×2 box means at its rotated and
    /// scaled centre.
    ///
    /// # Errors
    /// [`Error::FlatTerrain`] for a flat result; [`Error::InvalidParameter`]
    /// for a non-positive scale.
    pub fn brightness(&self, h: PoseHypothesis) -> Result<GrayImage> {
        let mut v = vec![0.0; self.n * self.n];
        self.sample(&self.brightness, h, &mut v);
        zscore(&mut v)?;
        GrayImage::new(self.n, self.n, v)
    }

    /// The orientation structural image of hypothesis `h` ([`super::Representation::Orientation`]):
    /// the three channels of [`orientation_channels`] (r = √|∇I| and the
    /// doubled-angle pair r·cos 2φ, r·sin 2φ) computed once on the patch, sampled like
    /// [`QueryPatch::brightness`], the pair rotated with the hypothesis,
    /// stacked (N × 3N) and z-scored over all three.
    ///
    /// # Errors
    /// [`Error::FlatTerrain`] for a flat result.
    pub fn orientation(&self, h: PoseHypothesis) -> Result<GrayImage> {
        let px = self.channels.get_or_init(|| {
            let [m, c, s] = orientation_channels(&self.patch);
            let [m, c, s] = [m.pixels(), c.pixels(), s.pixels()];
            let px: Vec<[f32; 3]> = (0..m.len()).map(|k| [m[k], c[k], s[k]]).collect();
            box2(&px, self.patch.width(), self.patch.height())
        });
        let nn = self.n * self.n;
        let mut v = vec![0.0; 3 * nn];
        self.sample(px, h, &mut v);
        let (sin2, cos2) = (2.0 * h.rotation_deg.to_radians()).sin_cos();
        let (sin2, cos2) = (sin2 as f32, cos2 as f32);
        let (_, cs) = v.split_at_mut(nn);
        let (c, s) = cs.split_at_mut(nn);
        for (c, s) in c.iter_mut().zip(s.iter_mut()) {
            (*c, *s) = (cos2 * *c - sin2 * *s, sin2 * *c + cos2 * *s);
        }
        zscore(&mut v)?;
        GrayImage::new(self.n, 3 * self.n, v)
    }

    /// The N×N samples of each channel of `px` (the patch's 2×2 box
    /// means, [`box2`], `C` channels interleaved) under `h`, in one pass,
    /// into `values` (C·N², channel after channel): each structural pixel
    /// one bilinear sample of the box means at its rotated and scaled
    /// centre; the positions and weights are the same for every channel.
    fn sample<const C: usize>(&self, px: &[[f32; C]], h: PoseHypothesis, values: &mut [f32]) {
        // The map from output coordinates to the patch is affine:
        // (x, y) = c + k·R·((u + ½ − out/2)·f, (v + ½ − out/2)·f), stepped
        // per row and column; the box mean at (x, y) of the patch is the
        // box image's pixel (x − ½, y − ½).
        let out = self.n;
        let f = PATCH_FACTOR as f64;
        let (w, hh) = (self.patch.width() - 1, self.patch.height() - 1);
        let c = (self.patch.width() as f64 - 1.0) / 2.0 - 0.5;
        let (sin, cos) = h.rotation_deg.to_radians().sin_cos();
        let k = 1.0 / h.scale;
        // d(x, y)/du and d(x, y)/dv.
        let (xu, yu) = (k * cos * f, -k * sin * f);
        let (xv, yv) = (k * sin * f, k * cos * f);
        let corner = 0.5 - out as f64 / 2.0;
        let (xmax, ymax) = ((w - 1) as f64, (hh - 1) as f64);
        let nn = out * out;
        debug_assert_eq!(values.len(), C * nn);
        if px.len() < w * hh || values.len() < C * nn {
            return;
        }
        // Per output row: each sample's four box-mean indices and weights
        // first (the f64 positions of before, step by step), then the
        // channels' interpolation from them.
        let mut at: Vec<(usize, usize, usize, usize)> = vec![(0, 0, 0, 0); out];
        let mut weights: Vec<(f32, f32)> = vec![(0.0, 0.0); out];
        for v in 0..out {
            let b = v as f64 + corner;
            let (x0, y0) = (c + corner * xu + b * xv, c + corner * yu + b * yv);
            for (u, (a, wt)) in at.iter_mut().zip(weights.iter_mut()).enumerate() {
                let x = (x0 + u as f64 * xu).clamp(0.0, xmax);
                let y = (y0 + u as f64 * yu).clamp(0.0, ymax);
                let (ix, iy) = (x as usize, y as usize);
                let (jx, jy) = ((ix + 1).min(w - 1), (iy + 1).min(hh - 1));
                *wt = ((x - ix as f64) as f32, (y - iy as f64) as f32);
                *a = (iy * w + ix, iy * w + jx, jy * w + ix, jy * w + jx);
            }
            let row = v * out;
            for (u, (&(i00, i01, i10, i11), &(fx, fy))) in at.iter().zip(&weights).enumerate() {
                let (p00, p01, p10, p11) = (px[i00], px[i01], px[i10], px[i11]);
                for k in 0..C {
                    let top = p00[k] * (1.0 - fx) + p01[k] * fx;
                    let bottom = p10[k] * (1.0 - fx) + p11[k] * fx;
                    values[k * nn + row + u] = top * (1.0 - fy) + bottom * fy;
                }
            }
        }
    }
}

/// The 2×2 box means of a `w` × `h` image of `C` interleaved channels:
/// (w − 1) × (h − 1), pixel (x, y) the mean of (x..=x+1, y..=y+1), at
/// (x + ½, y + ½) of the image.
fn box2<const C: usize>(px: &[[f32; C]], w: usize, h: usize) -> Vec<[f32; C]> {
    let mut out = Vec::with_capacity((w - 1) * (h - 1));
    for y in 0..h - 1 {
        for x in 0..w - 1 {
            let (a, b, c, d) = (
                px[y * w + x],
                px[y * w + x + 1],
                px[(y + 1) * w + x],
                px[(y + 1) * w + x + 1],
            );
            out.push(std::array::from_fn(|k| {
                ((a[k] + b[k]) + (c[k] + d[k])) * 0.25
            }));
        }
    }
    out
}

/// The orientation channels of `img`: the square root of the gradient
/// magnitude r = √|∇I| and the doubled-angle pair r·cos 2φ, r·sin 2φ
/// (central differences, border replicated), each smoothed by a 3×3
/// binomial filter.
///
/// The square root (as HOG and SIFT compress their histograms) makes the
/// channels depend less on how strong an edge is than on where it is and
/// how it runs: another band changes the contrast of each material, not
/// the edges between them. Measured on the near-infrared pairs of
/// docs/recognition.md ("Pose error and appearance change"), AM-O's top-1
/// rose from 93.6 to 99.0 % on Rotterdam and from 65.0 to 70.2 % on
/// Landsat 7 (500 trials) against the uncompressed magnitude.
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
            // r = √|∇|: cos 2φ = (gx² − gy²)/|∇|², sin 2φ = 2·gx·gy/|∇|².
            let r = mag.sqrt();
            m[k] = r;
            if mag > 0.0 {
                let f = r / (mag * mag);
                c[k] = (gx * gx - gy * gy) * f;
                s[k] = 2.0 * gx * gy * f;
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

fn zscore(v: &mut [f32]) -> Result<()> {
    let (mean, var) = super::mean_and_variance(v);
    let sd = var.sqrt();
    if sd.is_nan() || sd <= 1e-9 {
        return Err(Error::FlatTerrain { std_dev: sd });
    }
    // In f32, so it vectorises (as the search's windows, imagery::Windows).
    let (mean, inv) = (mean as f32, (1.0 / sd) as f32);
    for x in v.iter_mut() {
        *x = (*x - mean) * inv;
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

    /// A 116 px frame of the Atlanta orthophoto at (x, y) m, 50 m up,
    /// heading `heading_deg`, and the pipeline of a base of that camera
    /// (working area 70 %).
    fn atlanta_frame(x: f64, y: f64, heading_deg: f64) -> (GrayImage, ImageryConfig) {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/aerial");
        let map = Map::open(&root.join("spacenet_atlanta_pan_0.5m.tif"), None).unwrap();
        let camera = Camera::new(60.0, 116, 116).unwrap();
        let frame = map.camera_view(&camera, x, y, 50.0, heading_deg).unwrap();
        let mut signal = ImageryConfig {
            gsd_m: Some(camera.gsd_m(50.0).unwrap()),
            ..ImageryConfig::default()
        };
        signal.working_area.fraction = 0.7;
        (frame, signal)
    }

    #[test]
    fn hypotheses_equal_direct_structural_images_of_the_corrected_view() {
        let (frame, signal) = atlanta_frame(10.0, -20.0, 37.0);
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
            // Orientation: against the channels of the direct 2N image,
            // 2×2 averaged (orientation_image), channel by channel.
            let big = ImageryConfig {
                size: 2 * signal.size,
                ..signal
            };
            let direct = structural_image(&frame, big, Some(&view)).unwrap();
            let want = super::super::orientation_image(&direct).unwrap();
            let got = patch.orientation(h).unwrap();
            let z = |img: &GrayImage, k: usize| {
                let mut v = img.pixels()[k * 1024..(k + 1) * 1024].to_vec();
                zscore(&mut v).unwrap();
                GrayImage::new(32, 32, v).unwrap()
            };
            for k in 0..3 {
                let cc = corr(&z(&got, k), &z(&want, k));
                assert!(cc > 0.97, "rot {rot} scale {scale} channel {k}: corr {cc}");
            }
        }
    }

    #[test]
    fn at_the_reported_pose_a_hypothesis_is_the_patchs_2x2_block_means() {
        // The identity maps structural pixel (u, v) onto patch pixels
        // (2u + m, 2v + m) … (2u + m + 1, 2v + m + 1), m the patch's margin:
        // the bilinear sample of the box means lands on one box mean.
        let (frame, signal) = atlanta_frame(-30.0, 15.0, 0.0);
        let view = ViewGeometry::level(0.0, 50.0, 60.0);
        let patch = QueryPatch::new(&frame, &signal, &view).unwrap();
        let n = signal.size;
        let img = patch.image();
        let m = (img.width() - 2 * n) / 2;
        let mut want: Vec<f32> = (0..n * n)
            .map(|k| {
                let (x, y) = (2 * (k % n) + m, 2 * (k / n) + m);
                ((img.get(x, y) + img.get(x + 1, y)) + (img.get(x, y + 1) + img.get(x + 1, y + 1)))
                    * 0.25
            })
            .collect();
        zscore(&mut want).unwrap();
        let got = patch.brightness(PoseHypothesis::IDENTITY).unwrap();
        for (k, (g, w)) in got.pixels().iter().zip(&want).enumerate() {
            assert!((g - w).abs() < 1e-5, "pixel {k}: {g} vs {w}");
        }
        // A rotated hypothesis is not that image (the test can fail).
        let turned = patch
            .brightness(PoseHypothesis {
                rotation_deg: 8.0,
                scale: 1.0,
            })
            .unwrap();
        let far = turned
            .pixels()
            .iter()
            .zip(&want)
            .filter(|(g, w)| (*g - *w).abs() > 0.1)
            .count();
        assert!(far > n * n / 4, "{far} of {} pixels moved", n * n);
    }
}
