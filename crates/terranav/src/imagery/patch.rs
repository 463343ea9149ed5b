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
    /// stacked (N × 3N), normalised ([`super::normalize_pair`]: the pair
    /// divided by r + δ, the first channel 0) and z-scored over all three.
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
        super::represent::normalize_pair(&mut v, nn);
        zscore(&mut v)?;
        GrayImage::new(self.n, 3 * self.n, v)
    }

    /// The N×N samples of each channel of `px` (the patch's 2×2 box
    /// means, [`box2`], `C` channels interleaved) under `h`, in one pass,
    /// into `values` (C·N², channel after channel): each structural pixel
    /// one bilinear sample of the box means at its rotated and scaled
    /// centre; the positions and weights are the same for every channel.
    fn sample<const C: usize>(&self, px: &[[f32; C]], h: PoseHypothesis, values: &mut [f32]) {
        let map = self.affine(h);
        let (w, hh, out) = (map.w, map.hh, map.out);
        debug_assert_eq!(values.len(), C * out * out);
        let finite = [map.xu, map.yu, map.xv, map.yv]
            .iter()
            .all(|v| v.is_finite());
        if w == 0 || hh == 0 || !finite || px.len() < w * hh || values.len() < C * out * out {
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if avx2::usable(w * hh) {
            avx2::sample(&map, px, values);
            return;
        }
        sample_scalar(&map, px, values);
    }

    /// The map of [`QueryPatch::sample`] under `h`.
    fn affine(&self, h: PoseHypothesis) -> Affine {
        // The map from output coordinates to the patch is affine:
        // (x, y) = c + k·R·((u + ½ − out/2)·f, (v + ½ − out/2)·f), stepped
        // per row and column; the box mean at (x, y) of the patch is the
        // box image's pixel (x − ½, y − ½).
        let out = self.n;
        let f = PATCH_FACTOR as f64;
        let (sin, cos) = h.rotation_deg.to_radians().sin_cos();
        let k = 1.0 / h.scale;
        Affine {
            // d(x, y)/du and d(x, y)/dv.
            xu: k * cos * f,
            yu: -k * sin * f,
            xv: k * sin * f,
            yv: k * cos * f,
            c: (self.patch.width() as f64 - 1.0) / 2.0 - 0.5,
            corner: 0.5 - out as f64 / 2.0,
            w: self.patch.width() - 1,
            hh: self.patch.height() - 1,
            out,
        }
    }
}

/// The affine map of [`QueryPatch::sample`] from the output's pixels to
/// the box image's (`w` × `hh` box means, an `out` × `out` output): pixel
/// (u, v) samples (x, y) = (c + (corner + u)·xu + (corner + v)·xv, c +
/// (corner + u)·yu + (corner + v)·yv), clamped to the image.
struct Affine {
    xu: f64,
    yu: f64,
    xv: f64,
    yv: f64,
    c: f64,
    corner: f64,
    w: usize,
    hh: usize,
    out: usize,
}

impl Affine {
    /// Row `v`'s first position, before clamping.
    fn row_start(&self, v: usize) -> (f64, f64) {
        let b = v as f64 + self.corner;
        (
            self.c + self.corner * self.xu + b * self.xv,
            self.c + self.corner * self.yu + b * self.yv,
        )
    }

    /// Pixel `u` of the row starting at `(x0, y0)`: its four box means'
    /// indices and its weights (x, y fractions).
    fn at(&self, (x0, y0): (f64, f64), u: usize) -> ((usize, usize, usize, usize), (f32, f32)) {
        let (w, hh) = (self.w, self.hh);
        let x = (x0 + u as f64 * self.xu).clamp(0.0, (w - 1) as f64);
        let y = (y0 + u as f64 * self.yu).clamp(0.0, (hh - 1) as f64);
        let (ix, iy) = (x as usize, y as usize);
        let (jx, jy) = ((ix + 1).min(w - 1), (iy + 1).min(hh - 1));
        (
            (iy * w + ix, iy * w + jx, jy * w + ix, jy * w + jx),
            ((x - ix as f64) as f32, (y - iy as f64) as f32),
        )
    }
}

/// [`QueryPatch::sample`] pixel by pixel (the oracle of the AVX2 kernel):
/// per output row, each sample's four box-mean indices and weights first,
/// then the channels' interpolation from them.
fn sample_scalar<const C: usize>(map: &Affine, px: &[[f32; C]], values: &mut [f32]) {
    let out = map.out;
    let nn = out * out;
    let mut at: Vec<(usize, usize, usize, usize)> = vec![(0, 0, 0, 0); out];
    let mut weights: Vec<(f32, f32)> = vec![(0.0, 0.0); out];
    for v in 0..out {
        let start = map.row_start(v);
        for (u, (a, wt)) in at.iter_mut().zip(weights.iter_mut()).enumerate() {
            (*a, *wt) = map.at(start, u);
        }
        let row = v * out;
        for (u, (&(i00, i01, i10, i11), &(fx, fy))) in at.iter().zip(&weights).enumerate() {
            let (p00, p01, p10, p11) = (px[i00], px[i01], px[i10], px[i11]);
            for k in 0..C {
                values[k * nn + row + u] = lerp2(p00[k], p01[k], p10[k], p11[k], fx, fy);
            }
        }
    }
}

/// The bilinear interpolation of four corner values, in the order the AVX2
/// kernel repeats (no fused multiply-add: the same roundings).
fn lerp2(p00: f32, p01: f32, p10: f32, p11: f32, fx: f32, fy: f32) -> f32 {
    let top = p00 * (1.0 - fx) + p01 * fx;
    let bottom = p10 * (1.0 - fx) + p11 * fx;
    top * (1.0 - fy) + bottom * fy
}

/// [`sample_scalar`] on AVX2: the positions eight output pixels at a time
/// in f64 lanes (the same operations as [`Affine::at`]), then per pixel
/// the interpolation of [`lerp2`] with the three orientation channels of
/// a corner in one SSE register (one load per corner); bit for bit the
/// scalar result (tested). Gathers (`vpgatherdps`) were slower on this
/// project's machines.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    #![allow(unsafe_code)]
    use std::arch::x86_64::{
        __m128, __m128i, __m256d, _mm_add_ps, _mm_loadu_ps, _mm_mul_ps, _mm_set1_ps, _mm_storeu_ps,
        _mm256_add_epi32, _mm256_add_pd, _mm256_cvtepi32_pd, _mm256_cvtpd_ps, _mm256_cvttpd_epi32,
        _mm256_max_pd, _mm256_min_epi32, _mm256_min_pd, _mm256_mul_pd, _mm256_mullo_epi32,
        _mm256_set_m128, _mm256_set_m128i, _mm256_set_pd, _mm256_set1_epi32, _mm256_set1_pd,
        _mm256_setzero_pd, _mm256_storeu_ps, _mm256_storeu_si256, _mm256_sub_pd,
    };

    use super::{Affine, lerp2};

    /// Whether the kernel runs here: AVX2, and every box-mean index (below
    /// `len`) fits in an i32.
    pub(super) fn usable(len: usize) -> bool {
        len < i32::MAX as usize && std::arch::is_x86_feature_detected!("avx2")
    }

    /// [`super::sample_scalar`] on AVX2; called after [`usable`] and the
    /// caller's checks (w, hh ≥ 1, `px` holds w·hh box means, `values`
    /// C·out² samples).
    pub(super) fn sample<const C: usize>(map: &Affine, px: &[[f32; C]], values: &mut [f32]) {
        // SAFETY: the CPU has AVX2 (`usable`); the function reads memory
        // only where its comments say why that is inside `px`.
        unsafe { sample_avx2::<C>(map, px, values) }
    }

    #[target_feature(enable = "avx2")]
    fn sample_avx2<const C: usize>(map: &Affine, px: &[[f32; C]], values: &mut [f32]) {
        let out = map.out;
        let nn = out * out;
        let (w, hh) = (map.w, map.hh);
        let base = px.as_ptr().cast::<f32>();
        let zero = _mm256_setzero_pd();
        let (xmax, ymax) = (
            _mm256_set1_pd((w - 1) as f64),
            _mm256_set1_pd((hh - 1) as f64),
        );
        let (xu, yu) = (_mm256_set1_pd(map.xu), _mm256_set1_pd(map.yu));
        let (wm1, hm1) = (
            _mm256_set1_epi32(w as i32 - 1),
            _mm256_set1_epi32(hh as i32 - 1),
        );
        let (stride, one) = (_mm256_set1_epi32(w as i32), _mm256_set1_epi32(1));
        // Four pixels of one axis from `start`: the clamped positions
        // truncated, and their fractions. max/min return their second
        // operand for a NaN, so a position is always in 0..=max.
        let lanes = |start: f64, step: __m256d, max: __m256d, u: usize| -> (__m128i, __m128) {
            let uf = _mm256_set_pd((u + 3) as f64, (u + 2) as f64, (u + 1) as f64, u as f64);
            let x = _mm256_add_pd(_mm256_set1_pd(start), _mm256_mul_pd(uf, step));
            let x = _mm256_min_pd(_mm256_max_pd(x, zero), max);
            let ix = _mm256_cvttpd_epi32(x);
            (
                ix,
                _mm256_cvtpd_ps(_mm256_sub_pd(x, _mm256_cvtepi32_pd(ix))),
            )
        };
        // Eight pixels: the four corners' indices and the two fractions.
        let eight = |(x0, y0): (f64, f64), u: usize| -> ([[i32; 8]; 4], [[f32; 8]; 2]) {
            let (ixl, fxl) = lanes(x0, xu, xmax, u);
            let (ixh, fxh) = lanes(x0, xu, xmax, u + 4);
            let (iyl, fyl) = lanes(y0, yu, ymax, u);
            let (iyh, fyh) = lanes(y0, yu, ymax, u + 4);
            let (ix, iy) = (_mm256_set_m128i(ixh, ixl), _mm256_set_m128i(iyh, iyl));
            let jx = _mm256_min_epi32(_mm256_add_epi32(ix, one), wm1);
            let jy = _mm256_min_epi32(_mm256_add_epi32(iy, one), hm1);
            let (ry, sy) = (
                _mm256_mullo_epi32(iy, stride),
                _mm256_mullo_epi32(jy, stride),
            );
            let mut at = [[0i32; 8]; 4];
            let mut f = [[0f32; 8]; 2];
            let corners = [
                _mm256_add_epi32(ry, ix),
                _mm256_add_epi32(ry, jx),
                _mm256_add_epi32(sy, ix),
                _mm256_add_epi32(sy, jx),
            ];
            // SAFETY: each array holds eight lanes.
            unsafe {
                for (d, c) in at.iter_mut().zip(corners) {
                    _mm256_storeu_si256(d.as_mut_ptr().cast(), c);
                }
                _mm256_storeu_ps(f[0].as_mut_ptr(), _mm256_set_m128(fxh, fxl));
                _mm256_storeu_ps(f[1].as_mut_ptr(), _mm256_set_m128(fyh, fyl));
            }
            (at, f)
        };
        for v in 0..out {
            let start = map.row_start(v);
            let row = v * out;
            let mut u = 0;
            while u + 8 <= out {
                let (at, f) = eight(start, u);
                for l in 0..8 {
                    let (fx, fy) = (f[0][l], f[1][l]);
                    let i = at.map(|r| r[l] as usize);
                    let dst = row + u + l;
                    if C == 3 && i[3] + 1 < px.len() {
                        // SAFETY: corner 3 has the largest index and it is
                        // below px.len() − 1, so each corner's four f32
                        // (its three channels and the next value, weighted
                        // but not stored) lie inside `px`.
                        let s = unsafe {
                            let ld = |j: usize| _mm_loadu_ps(base.add(3 * i[j]));
                            let (gx, fx) = (_mm_set1_ps(1.0 - fx), _mm_set1_ps(fx));
                            let top = _mm_add_ps(_mm_mul_ps(ld(0), gx), _mm_mul_ps(ld(1), fx));
                            let bottom = _mm_add_ps(_mm_mul_ps(ld(2), gx), _mm_mul_ps(ld(3), fx));
                            _mm_add_ps(
                                _mm_mul_ps(top, _mm_set1_ps(1.0 - fy)),
                                _mm_mul_ps(bottom, _mm_set1_ps(fy)),
                            )
                        };
                        let mut lanes = [0f32; 4];
                        // SAFETY: `lanes` holds four f32.
                        unsafe { _mm_storeu_ps(lanes.as_mut_ptr(), s) };
                        for (k, &x) in lanes.iter().take(C).enumerate() {
                            values[k * nn + dst] = x;
                        }
                    } else {
                        let (p00, p01, p10, p11) = (px[i[0]], px[i[1]], px[i[2]], px[i[3]]);
                        for k in 0..C {
                            values[k * nn + dst] = lerp2(p00[k], p01[k], p10[k], p11[k], fx, fy);
                        }
                    }
                }
                u += 8;
            }
            for u in u..out {
                let ((i00, i01, i10, i11), (fx, fy)) = map.at(start, u);
                let (p00, p01, p10, p11) = (px[i00], px[i01], px[i10], px[i11]);
                for k in 0..C {
                    values[k * nn + row + u] = lerp2(p00[k], p01[k], p10[k], p11[k], fx, fy);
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
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[allow(unsafe_code)]
        // SAFETY: the CPU has AVX2; the function itself is safe code.
        return unsafe { orientation_channels_avx2(img) };
    }
    orientation_channels_of(img)
}

/// [`orientation_channels`] compiled for AVX2: eight pixels at a time
/// inside the border, each by the same operations, so the same channels
/// (tested against the pixel-by-pixel definition).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn orientation_channels_avx2(img: &GrayImage) -> [GrayImage; 3] {
    orientation_channels_of(img)
}

/// The pixel-by-pixel definition, border replicated by clamping, run
/// row by row: the first and last column through the clamps, the columns
/// between from the three rows' slices directly (no clamp, so the loop
/// vectorises), by the same operations in the same order.
#[inline(always)]
fn orientation_channels_of(img: &GrayImage) -> [GrayImage; 3] {
    let (w, h) = (img.width(), img.height());
    let px = img.pixels();
    // Row y's samples, y clamped into the image.
    let row = |y: isize| -> std::ops::Range<usize> {
        let y = y.clamp(0, h as isize - 1) as usize;
        y * w..(y + 1) * w
    };
    let mut m = vec![0.0f32; w * h];
    let mut c = vec![0.0f32; w * h];
    let mut s = vec![0.0f32; w * h];
    // r = √|∇|: cos 2φ = (gx² − gy²)/|∇|², sin 2φ = 2·gx·gy/|∇|².
    let cell = |gx: f32, gy: f32| -> (f32, f32, f32) {
        let mag = (gx * gx + gy * gy).sqrt();
        let r = mag.sqrt();
        let f = r / (mag * mag);
        if mag > 0.0 {
            (r, (gx * gx - gy * gy) * f, 2.0 * gx * gy * f)
        } else {
            (r, 0.0, 0.0)
        }
    };
    for y in 0..h as isize {
        let (up, mid, down) = (&px[row(y - 1)], &px[row(y)], &px[row(y + 1)]);
        let k0 = y as usize * w;
        let (mr, cr, sr) = (&mut m[k0..k0 + w], &mut c[k0..k0 + w], &mut s[k0..k0 + w]);
        let at = |x: isize| mid[x.clamp(0, w as isize - 1) as usize];
        let edge = |x: usize| {
            cell(
                (at(x as isize + 1) - at(x as isize - 1)) / 2.0,
                (down[x] - up[x]) / 2.0,
            )
        };
        for x in [0, w - 1] {
            (mr[x], cr[x], sr[x]) = edge(x);
        }
        if w > 2 {
            for (x, ((mv, cv), sv)) in (1..w - 1).zip(
                mr[1..w - 1]
                    .iter_mut()
                    .zip(cr[1..w - 1].iter_mut())
                    .zip(sr[1..w - 1].iter_mut()),
            ) {
                (*mv, *cv, *sv) = cell((mid[x + 1] - mid[x - 1]) / 2.0, (down[x] - up[x]) / 2.0);
            }
        }
    }
    // No closure for the three: a closure is its own function, compiled
    // without the caller's AVX2.
    let [m, c, s] = [
        binomial3(&m, w, h),
        binomial3(&c, w, h),
        binomial3(&s, w, h),
    ];
    [m, c, s].map(|v| GrayImage::new(w, h, v).unwrap_or_else(|_| img.clone()))
}

/// The 3×3 binomial filter of a `w`×`h` image (border replicated), the
/// nine taps added in raster order as in Σ_dy Σ_dx (w_x·w_y)·v, then
/// divided by 16: the first and last column through clamped reads, the
/// columns between from the three rows' slices. Always inlined, so
/// [`orientation_channels_avx2`] compiles it for AVX2 too.
#[inline(always)]
fn binomial3(v: &[f32], w: usize, h: usize) -> Vec<f32> {
    let row = |y: isize| {
        let y = y.clamp(0, h as isize - 1) as usize;
        &v[y * w..(y + 1) * w]
    };
    let mut out = vec![0.0f32; w * h];
    for y in 0..h as isize {
        let rows = [row(y - 1), row(y), row(y + 1)];
        let o = &mut out[y as usize * w..(y as usize + 1) * w];
        let g = |r: usize, x: isize| rows[r][x.clamp(0, w as isize - 1) as usize];
        let edge = |x: isize| {
            let mut acc = 0.0;
            for (r, wy) in [(0, 1.0), (1, 2.0), (2, 1.0)] {
                for (dx, wx) in [(-1, 1.0), (0, 2.0), (1, 1.0)] {
                    acc += wx * wy * g(r, x + dx);
                }
            }
            acc / 16.0
        };
        for x in [0, w - 1] {
            o[x] = edge(x as isize);
        }
        if w > 2 {
            let [a, b, d] = rows;
            for (x, ov) in (1..w - 1).zip(o[1..w - 1].iter_mut()) {
                let mut acc = 0.0f32;
                acc += a[x - 1];
                acc += 2.0 * a[x];
                acc += a[x + 1];
                acc += 2.0 * b[x - 1];
                acc += 4.0 * b[x];
                acc += 2.0 * b[x + 1];
                acc += d[x - 1];
                acc += 2.0 * d[x];
                acc += d[x + 1];
                *ov = acc / 16.0;
            }
        }
    }
    out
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

    /// The channels pixel by pixel through clamped reads: the definition
    /// the row-sliced build must reproduce bit for bit.
    fn orientation_channels_by_pixel(img: &GrayImage) -> [Vec<f32>; 3] {
        let (w, h) = (img.width(), img.height());
        let at = |x: isize, y: isize| {
            img.get(
                x.clamp(0, w as isize - 1) as usize,
                y.clamp(0, h as isize - 1) as usize,
            )
        };
        let (mut m, mut c, mut s) = (
            vec![0.0f32; w * h],
            vec![0.0f32; w * h],
            vec![0.0f32; w * h],
        );
        for y in 0..h as isize {
            for x in 0..w as isize {
                let gx = (at(x + 1, y) - at(x - 1, y)) / 2.0;
                let gy = (at(x, y + 1) - at(x, y - 1)) / 2.0;
                let mag = (gx * gx + gy * gy).sqrt();
                let k = y as usize * w + x as usize;
                let r = mag.sqrt();
                m[k] = r;
                if mag > 0.0 {
                    let f = r / (mag * mag);
                    c[k] = (gx * gx - gy * gy) * f;
                    s[k] = 2.0 * gx * gy * f;
                }
            }
        }
        let smooth = |v: Vec<f32>| {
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
            out
        };
        [smooth(m), smooth(c), smooth(s)]
    }

    #[test]
    fn orientation_channels_are_the_pixel_by_pixel_definition_bit_for_bit() {
        // Sizes with no interior, a one-pixel interior and a wide one; a
        // texture with flat patches (zero gradients) and signed zeros.
        for (w, h) in [(1, 1), (2, 1), (1, 3), (3, 3), (5, 2), (64, 64), (67, 13)] {
            let v: Vec<f32> = (0..w * h)
                .map(|i| match i % 11 {
                    0 | 1 => -0.0,
                    2 => 0.0,
                    _ => ((i * 7919 % 263) as f32 - 131.0) / 17.0,
                })
                .collect();
            let img = GrayImage::new(w, h, v).unwrap();
            let want = orientation_channels_by_pixel(&img);
            for got in [orientation_channels(&img), orientation_channels_of(&img)] {
                for (g, e) in got.iter().zip(&want) {
                    let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(g.pixels()), bits(e), "{w}×{h}");
                }
            }
        }
    }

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
    fn the_sampling_kernel_is_the_scalar_one_bit_for_bit() {
        // Poses out to where the samples leave the patch (clamped).
        let (frame, signal) = atlanta_frame(-30.0, 15.0, 11.0);
        let patch =
            QueryPatch::new(&frame, &signal, &ViewGeometry::level(11.0, 50.0, 60.0)).unwrap();
        // The orientation channels' box means, as `orientation` makes them.
        patch.orientation(PoseHypothesis::IDENTITY).unwrap();
        let orientation = patch.channels.get().unwrap();
        let n = patch.n;
        for (rot, scale) in [
            (0.0, 1.0),
            (3.75, 1.0375),
            (-15.0, 0.85),
            (41.0, 0.6),
            (-90.0, 1.3),
        ] {
            let h = PoseHypothesis {
                rotation_deg: rot,
                scale,
            };
            let mut b = vec![0.0; n * n];
            let mut o = vec![0.0; 3 * n * n];
            patch.sample(&patch.brightness, h, &mut b);
            patch.sample(orientation, h, &mut o);
            let map = patch.affine(h);
            let mut b0 = vec![0.0; n * n];
            let mut o0 = vec![0.0; 3 * n * n];
            sample_scalar(&map, &patch.brightness, &mut b0);
            sample_scalar(&map, orientation, &mut o0);
            assert!(b0.iter().any(|&v| v != 0.0) && o0.iter().any(|&v| v != 0.0));
            assert_eq!(b, b0, "brightness at {rot}°, ×{scale}");
            assert_eq!(o, o0, "orientation at {rot}°, ×{scale}");
        }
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
            for k in 1..3 {
                let cc = corr(&z(&got, k), &z(&want, k));
                assert!(cc > 0.97, "rot {rot} scale {scale} channel {k}: corr {cc}");
            }
            // The first channel is zero (normalize_pair), so constant once z-scored.
            let first = &got.pixels()[..1024];
            assert!(
                first.iter().all(|&v| v == first[0]),
                "rot {rot} scale {scale}"
            );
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
