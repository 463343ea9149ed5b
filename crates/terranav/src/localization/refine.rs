//! The metric offset inside the recognised footprint (the last step of
//! the search, docs/recognition.md "The search"), coarse to fine
//! (docs/design.md §6, §11):
//!
//! 1. sub-pixel at the structural level: a parabola through the guide's AM
//!    (ZNCC) at the best integer offset and its four neighbours;
//! 2. ZNCC of the query's fine working area at half the fine sampling
//!    (2 samples per structural pixel) against the checkpoint's fine image
//!    (2×2 block means) within ±[`COARSE_RADIUS_PX`] of that prediction;
//! 3. ZNCC at the fine sampling within ±1 pixel of step 2's peak, and a
//!    parabola through the peak for sub-pixel;
//! 4. where brightness does not explain the frame (its peak under
//!    [`BRIGHTNESS_EXPLAINS`]: another band, sensor or light), steps 2 and
//!    3 again on the mean ZNCC of four channels, brightness and its three
//!    orientation channels, which survive a change of band
//!    ([`offset_channels`]).
//!
//! The work is bounded by the fine image's size, not by the map's
//! resolution: the part of the fine image steps 2 and 3 can reach, about
//! 0.35 M multiply-adds per fix at the defaults, four times that more
//! for step 4.

use super::kernels::{RowFn, row_kernel};
use super::pose::Hyp;
use super::{Fix, Query, Recognizer};
use crate::error::{Error, Result};
use crate::imagery::{
    GrayImage, PoseHypothesis, SummedArea, ViewGeometry, halve, lane_sum, orientation_channels,
    structural_image,
};

/// Search radius of step 2, pixels at half the fine sampling (±1.5
/// structural pixels around the structural-level prediction).
pub const COARSE_RADIUS_PX: i64 = 3;

impl Recognizer {
    /// The fix for checkpoint `index` at guide offset `offset_px`
    /// (structural pixels) under pose hypothesis `pose` (the candidate's,
    /// [`super::Candidate::pose`]): the hypothesis refined between its
    /// lattice neighbours, then the metric offset under it.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when the query has no fine working area;
    /// [`Error::BaseCorrupt`] when the checkpoint's fine image cannot be
    /// read; the errors of [`structural_image`] for the corrected view.
    pub fn fix(
        &self,
        q: &Query,
        index: usize,
        offset_px: (i32, i32),
        pose: PoseHypothesis,
        reliability: f64,
        score: f64,
    ) -> Result<Fix> {
        let p = &self.base.params;
        let (pose, sigma) = self.refine_hypothesis(q, index, q.lattice.nearest(pose), offset_px);
        // The structural image and the fine working area under `pose`.
        let under: Option<(Hyp, GrayImage)> = match &q.source {
            Some(src) if pose != PoseHypothesis::IDENTITY => {
                let view = ViewGeometry {
                    heading_deg: src.view.heading_deg + pose.rotation_deg,
                    altitude_m: src.view.altitude_m * pose.scale,
                    ..src.view
                };
                let fine = structural_image(&src.frame, &self.fine_config(), Some(&view))?;
                let hyp = self
                    .hyp_from_patch(&src.patch, pose)
                    .ok_or(Error::FlatTerrain { std_dev: 0.0 })?;
                Some((hyp, fine))
            }
            _ => None,
        };
        let (hyp, fine) = match &under {
            Some((h, f)) => (h, f),
            None => {
                let fine = self.query_fine(q)?;
                let hyp = self
                    .hyp(q, q.lattice.identity())
                    .ok_or(Error::FlatTerrain { std_dev: 0.0 })?;
                (hyp, fine)
            }
        };
        let reference = self.base.fine(index)?.to_gray()?;
        let f = p.fine_factor as f64;
        let sub = self.subpixel_offset(hyp, index, offset_px);
        let centre = (reference.width() as f64 - fine.width() as f64) / 2.0;
        let (u, v) = coarse_to_fine(fine, &reference, (sub.0 * f, sub.1 * f));
        let mut fix = self.fix_at(index, (u - centre, v - centre), reliability, score);
        fix.heading_correction_deg = pose.rotation_deg;
        fix.scale_correction = pose.scale;
        (fix.heading_sigma_deg, fix.scale_sigma) = sigma;
        Ok(fix)
    }

    /// The hypothesis at lattice point `h` refined along each axis by a
    /// parabola through the guide's AM at `h` and one lattice step either
    /// side (each with its own offset hill climb from `offset`; sampled
    /// from the patch, so also beyond the lattice's ends), and the σ of
    /// each axis (`None` for an axis not searched).
    fn refine_hypothesis(
        &self,
        q: &Query,
        index: usize,
        h: usize,
        offset: (i32, i32),
    ) -> (PoseHypothesis, (Option<f64>, Option<f64>)) {
        let at = q.lattice.hypothesis(h);
        if q.lattice.len() == 1 {
            return (at, (None, None));
        }
        let Some(src) = &q.source else {
            return (at, (None, None));
        };
        // A lattice point's query is the search's (sampled once); beyond the
        // lattice's ends it is sampled here.
        let am = |pose: PoseHypothesis, at: Option<usize>| {
            let sampled;
            let hyp = match at {
                Some(k) => self.hyp(q, k),
                None => {
                    sampled = self.hyp_from_patch(&src.patch, pose);
                    sampled.as_ref()
                }
            };
            hyp.map_or(f64::NAN, |x| self.refine_guide(x, index, offset).1)
        };
        let c = self
            .hyp(q, h)
            .map_or(f64::NAN, |x| self.refine_guide(x, index, offset).1);
        let (rotation_step, scale_step) = q.lattice.steps();
        let along = |step: f64, axis: usize, shifted: &dyn Fn(f64) -> PoseHypothesis| -> f64 {
            if step <= 0.0 || !c.is_finite() {
                return 0.0;
            }
            let (l, r) = (
                am(shifted(-step), q.lattice.step(h, axis, false)),
                am(shifted(step), q.lattice.step(h, axis, true)),
            );
            if l.is_finite() && r.is_finite() {
                step * parabola(l, c, r)
            } else {
                0.0
            }
        };
        let rot = along(rotation_step, 0, &|d| PoseHypothesis {
            rotation_deg: at.rotation_deg + d,
            ..at
        });
        let scale = along(scale_step, 1, &|d| PoseHypothesis {
            scale: at.scale + d,
            ..at
        });
        // σ: an eighth of the lattice step (0.47° and 0.5 % at the default
        // steps; the median error measured on Atlanta is 0.23° and 0.35 %,
        // docs/recognition.md "Pose search").
        let sigma = |step: f64| (step > 0.0).then_some(step / 8.0);
        (
            PoseHypothesis {
                rotation_deg: at.rotation_deg + rot,
                scale: at.scale + scale,
            },
            (sigma(rotation_step), sigma(scale_step)),
        )
    }

    /// The guide's offset at sub-pixel precision: a parabola through the AM
    /// of the windows at `offset` and ±1 along each axis (structural
    /// pixels; the integer offset where a neighbour is outside the search).
    fn subpixel_offset(&self, q: &Hyp, index: usize, offset: (i32, i32)) -> (f64, f64) {
        let r = self.base.params.search_radius_px() as i32;
        let am = |x: i32, y: i32| {
            if x.abs() > r || y.abs() > r {
                f64::NAN
            } else {
                self.window_am(q, index, (x, y))
            }
        };
        let (x, y) = offset;
        let c = am(x, y);
        let along = |l: f64, rr: f64| {
            if l.is_finite() && rr.is_finite() && c.is_finite() {
                parabola(l, c, rr)
            } else {
                0.0
            }
        };
        (
            x as f64 + along(am(x - 1, y), am(x + 1, y)),
            y as f64 + along(am(x, y - 1), am(x, y + 1)),
        )
    }

    pub(super) fn fix_at(
        &self,
        index: usize,
        offset_fine_px: (f64, f64),
        reliability: f64,
        score: f64,
    ) -> Fix {
        let g = self.base.params.fine_gsd_m();
        let cp = &self.base.checkpoints[index].checkpoint;
        let offset_m = (offset_fine_px.0 * g, -offset_fine_px.1 * g);
        Fix {
            index,
            seq: cp.seq,
            x_m: cp.x_m + offset_m.0,
            y_m: cp.y_m + offset_m.1,
            offset_m,
            reliability,
            invariant_reliability: None,
            orientation_reliability: None,
            accepted: reliability >= self.options.min_reliability,
            consistent: true,
            score,
            heading_correction_deg: 0.0,
            heading_sigma_deg: None,
            scale_correction: 1.0,
            scale_sigma: None,
        }
    }
}

/// Vertex of the parabola through (−1, l), (0, c), (1, r), clamped to ±½.
pub(super) fn parabola(l: f64, c: f64, r: f64) -> f64 {
    let den = l - 2.0 * c + r;
    if den.abs() < 1e-12 || !den.is_finite() {
        return 0.0;
    }
    (0.5 * (l - r) / den).clamp(-0.5, 0.5)
}

/// A ZNCC template: its samples less their mean, the norm of those, and
/// the dot-product row kernel of its side (the guide's, AVX2 where the
/// CPU has it).
pub(super) struct Template {
    side: usize,
    centred: Vec<f32>,
    /// Σ of the centred samples (≈ 0; kept so the covariance is exact).
    sum: f64,
    norm: f64,
    row: RowFn,
}

impl Template {
    pub(super) fn new(image: &GrayImage) -> Self {
        let px = image.pixels();
        let mean = lane_sum(px, f64::from) / px.len() as f64;
        let centred: Vec<f32> = px.iter().map(|&v| (f64::from(v) - mean) as f32).collect();
        let sum = lane_sum(&centred, f64::from);
        let norm = lane_sum(&centred, |v| f64::from(v) * f64::from(v)).sqrt();
        Template {
            side: image.width(),
            centred,
            sum,
            norm,
            row: row_kernel(image.width()),
        }
    }
}

/// A reference searched by ZNCC for a template of side `side`, at the
/// window corners (u, v) of `u_range` × `v_range` (clamped to the
/// reference): its samples and the summed-area tables of r and r² (f64,
/// zero border) of the region those windows cover, so a window's Σr and
/// Σr² take four lookups.
pub(super) struct Searched<'a> {
    image: &'a GrayImage,
    side: usize,
    /// The corners searched, inclusive; empty when `hi < lo`.
    lo: (i64, i64),
    hi: (i64, i64),
    tables: SummedArea,
}

impl<'a> Searched<'a> {
    pub(super) fn new(
        image: &'a GrayImage,
        side: usize,
        u_range: (i64, i64),
        v_range: (i64, i64),
    ) -> Self {
        let max = (
            image.width() as i64 - side as i64,
            image.height() as i64 - side as i64,
        );
        let lo = (u_range.0.max(0), v_range.0.max(0));
        let hi = (u_range.1.min(max.0), v_range.1.min(max.1));
        let (region, start) = if hi.0 >= lo.0 && hi.1 >= lo.1 {
            (
                ((hi.0 - lo.0) as usize + side, (hi.1 - lo.1) as usize + side),
                lo.1 as usize * image.width() + lo.0 as usize,
            )
        } else {
            ((0, 0), 0)
        };
        let tables = SummedArea::new(&image.pixels()[start..], image.width(), region);
        Searched {
            image,
            side,
            lo,
            hi,
            tables,
        }
    }

    /// Every corner of `image` for a template of side `side`.
    #[cfg(test)]
    fn whole(image: &'a GrayImage, side: usize) -> Self {
        Searched::new(image, side, (0, i64::MAX), (0, i64::MAX))
    }

    /// Whether the window at corner (u, v) is one searched.
    fn contains(&self, u: i64, v: i64) -> bool {
        (self.lo.0..=self.hi.0).contains(&u) && (self.lo.1..=self.hi.1).contains(&v)
    }

    /// (Σr, Σr²) of the window at corner (u, v) (one searched).
    fn sums(&self, u: usize, v: usize) -> (f64, f64) {
        let at = (u - self.lo.0 as usize, v - self.lo.1 as usize);
        self.tables.sums(at, (self.side, self.side))
    }
}

/// ZNCC of template `t` against the windows of `r` at (u0 + i, v) for i
/// in 0..out.len(), into `out`: Σ t'·r / (‖t'‖ · √(Σr² − (Σr)²/n)) with
/// t' the centred template (the covariance corrected by Σt', which
/// rounding leaves ≈ 0); −∞ for a flat window. Σ t'·r by the row kernel in
/// f32 lanes (the images are structural images, z-scored, so the sums are
/// of order n), Σr and Σr² from the tables. The windows must be ones `r`
/// searches, and `t` of its side.
fn zncc_row(t: &Template, r: &Searched, u0: usize, v: usize, out: &mut [f64]) {
    let mut dots = vec![0.0f32; out.len()];
    let px = &r.image.pixels()[u0..];
    (t.row)(px, r.image.width(), v, &t.centred, t.side, &mut dots);
    let n = (t.side * t.side) as f64;
    for (i, (o, &dot)) in out.iter_mut().zip(&dots).enumerate() {
        let (sr, srr) = r.sums(u0 + i, v);
        let cov = f64::from(dot) - t.sum * sr / n;
        let den = t.norm * (srr - sr * sr / n).max(0.0).sqrt();
        *o = if den > 1e-12 {
            cov / den
        } else {
            f64::NEG_INFINITY
        };
    }
}

/// [`zncc_row`] at one window.
pub(super) fn zncc_at(t: &Template, r: &Searched, u: usize, v: usize) -> f64 {
    let mut out = [0.0];
    zncc_row(t, r, u, v, &mut out);
    out[0]
}

/// ZNCC of brightness alone above which steps 2 and 3 keep its offset
/// (brightness explains 90 % of the frame's variance at the peak; frames
/// of the map's own image reach 0.99, the 5th percentile 0.93–0.94 in
/// seed 1 of the closed loops of docs/closed-loop.md). Below it the frame is placed
/// again on the four [`offset_channels`].
pub const BRIGHTNESS_EXPLAINS: f64 = 0.95;

/// Steps 2 and 3 of the module docs: the position of `fine` in
/// `reference` (top-left, fine pixels), predicted at `predicted` fine
/// pixels from the centred position: the best integer score at half the
/// sampling within ±[`COARSE_RADIUS_PX`] of the prediction, then at the
/// fine sampling ±1 around it with a parabola through the peak. The score
/// is the ZNCC of brightness where its peak reaches
/// [`BRIGHTNESS_EXPLAINS`], else the mean ZNCC of the [`offset_channels`].
fn coarse_to_fine(fine: &GrayImage, reference: &GrayImage, predicted: (f64, f64)) -> (f64, f64) {
    let side = fine.width();
    // Half-sampling corners within the radius of the prediction, so fine
    // corners within 2·radius + 2 of twice it (step 3's ±1 and its
    // parabola's neighbours): the part of the reference they cover, with
    // the 2 px the orientation channels look beyond a pixel, from an even
    // corner (so its 2×2 blocks are the whole reference's).
    let g2 = half_prediction(reference.width(), side, predicted);
    let reach = 2 * COARSE_RADIUS_PX + 2 + 2;
    let (region, origin) = crop(
        reference,
        (2 * g2.0 - reach, 2 * g2.1 - reach),
        side + 2 * reach as usize,
    );
    let (at, peak) = steps_2_and_3(
        std::slice::from_ref(fine),
        std::slice::from_ref(&region),
        g2,
        origin,
    );
    if peak >= BRIGHTNESS_EXPLAINS {
        return at;
    }
    let (tc, rc) = (offset_channels(fine), offset_channels(&region));
    steps_2_and_3(&tc, &rc, g2, origin).0
}

/// The half-sampling corner (the whole reference's, of side `reference`)
/// predicted for a template of side `side` at `predicted` fine pixels
/// from the centred position.
fn half_prediction(reference: usize, side: usize, predicted: (f64, f64)) -> (i64, i64) {
    let c2 = (reference / 2) as f64 / 2.0 - (side / 2) as f64 / 2.0;
    (
        (c2 + predicted.0 / 2.0).round() as i64,
        (c2 + predicted.1 / 2.0).round() as i64,
    )
}

/// Steps 2 and 3 on the channels `tc` of the query against the channels
/// `rc` of the part of the reference at `origin` (even), from the
/// half-sampling prediction `g2` (the whole reference's corners): the
/// position in the whole reference and the score at its integer peak.
fn steps_2_and_3(
    tc: &[GrayImage],
    rc: &[GrayImage],
    g2: (i64, i64),
    origin: (usize, usize),
) -> ((f64, f64), f64) {
    let (ox, oy) = (origin.0 as f64, origin.1 as f64);
    let half_t: Vec<GrayImage> = tc.iter().map(halve).collect();
    let half_r: Vec<GrayImage> = rc.iter().map(halve).collect();
    let guess = (g2.0 as f64 - ox / 2.0, g2.1 as f64 - oy / 2.0);
    let (u2, v2) = best_score(
        &templates(&half_t),
        &searched(&half_r, half_t[0].width(), guess, COARSE_RADIUS_PX),
        guess,
        COARSE_RADIUS_PX,
    );
    let guess = (2.0 * u2, 2.0 * v2);
    // ±1 around the best for its parabola.
    let side = tc[0].width();
    let ((u, v), peak) = refine_score(&templates(tc), &searched(rc, side, guess, 2), guess, 1);
    ((u + ox, v + oy), peak)
}

/// The images the metric offset is searched on: the fine structural image
/// (brightness) and its three orientation channels ([`orientation_channels`]:
/// √|∇I| and the doubled-angle pair, blind to the sign of the contrast).
/// Brightness alone places a frame of another band less precisely: with
/// a near-infrared camera over the panchromatic Rotterdam base (the
/// pair's misregistration undone) the closed loop's RMSE median was
/// 0.81 m with brightness alone and 0.42 m with the four below
/// [`BRIGHTNESS_EXPLAINS`] (20 seeds, docs/closed-loop.md), the same-band
/// scenarios unchanged.
fn offset_channels(img: &GrayImage) -> [GrayImage; 4] {
    let [m, c, s] = orientation_channels(img);
    [img.clone(), m, c, s]
}

/// The square of `image` of side `side` + 1 at corner `corner` (moved
/// into the image, then to even coordinates by rounding down: the extra
/// pixel keeps the square's end; the whole image where it is smaller),
/// and the corner used.
fn crop(image: &GrayImage, corner: (i64, i64), side: usize) -> (GrayImage, (usize, usize)) {
    let span = |c: i64, n: usize| -> (usize, usize) {
        let len = side + 1;
        if len >= n {
            return (0, n);
        }
        let lo = c.clamp(0, (n - len) as i64) as usize & !1;
        (lo, lo + len)
    };
    let (x0, x1) = span(corner.0, image.width());
    let (y0, y1) = span(corner.1, image.height());
    let (w, px) = (image.width(), image.pixels());
    let mut out = Vec::with_capacity((x1 - x0) * (y1 - y0));
    for y in y0..y1 {
        out.extend_from_slice(&px[y * w + x0..y * w + x1]);
    }
    match GrayImage::new(x1 - x0, y1 - y0, out) {
        Ok(region) => (region, (x0, y0)),
        Err(_) => (image.clone(), (0, 0)),
    }
}

fn templates(images: &[GrayImage]) -> Vec<Template> {
    images.iter().map(Template::new).collect()
}

fn searched<'a>(
    images: &'a [GrayImage],
    side: usize,
    guess: (f64, f64),
    radius: i64,
) -> Vec<Searched<'a>> {
    images
        .iter()
        .map(|r| around(r, side, guess, radius))
        .collect()
}

/// The corners within `radius` of `guess` (rounded) of `image`, searched
/// for a template of side `side`.
fn around(image: &GrayImage, side: usize, guess: (f64, f64), radius: i64) -> Searched<'_> {
    let (gx, gy) = (guess.0.round() as i64, guess.1.round() as i64);
    Searched::new(
        image,
        side,
        (gx - radius, gx + radius),
        (gy - radius, gy + radius),
    )
}

/// The mean ZNCC of templates `ts` against their references `rs` (one per
/// channel, the same corners searched) at corner (u, v).
fn score_at(ts: &[Template], rs: &[Searched], u: usize, v: usize) -> f64 {
    ts.iter()
        .zip(rs)
        .map(|(t, r)| zncc_at(t, r, u, v))
        .sum::<f64>()
        / ts.len() as f64
}

/// Best integer position of the mean ZNCC of `ts` against `rs` among the
/// corners within `radius` of `guess` (ties: the first in row-major
/// order).
fn best_score(ts: &[Template], rs: &[Searched], guess: (f64, f64), radius: i64) -> (f64, f64) {
    let r = &rs[0];
    let (gx, gy) = (guess.0.round() as i64, guess.1.round() as i64);
    let mut best = (
        f64::NEG_INFINITY,
        gx.clamp(r.lo.0, r.hi.0.max(r.lo.0)),
        gy.clamp(r.lo.1, r.hi.1.max(r.lo.1)),
    );
    let (u0, u1) = ((gx - radius).max(r.lo.0), (gx + radius).min(r.hi.0));
    let (v0, v1) = ((gy - radius).max(r.lo.1), (gy + radius).min(r.hi.1));
    if u1 < u0 || v1 < v0 {
        return (best.1 as f64, best.2 as f64);
    }
    let n = (u1 - u0 + 1) as usize;
    let (mut row, mut sum) = (vec![0.0; n], vec![0.0; n]);
    for v in v0..=v1 {
        sum.iter_mut().for_each(|s| *s = 0.0);
        for (t, rr) in ts.iter().zip(rs) {
            zncc_row(t, rr, u0 as usize, v as usize, &mut row);
            sum.iter_mut().zip(&row).for_each(|(s, z)| *s += z);
        }
        for (i, &s) in sum.iter().enumerate() {
            if s > best.0 {
                best = (s, u0 + i as i64, v);
            }
        }
    }
    (best.1 as f64, best.2 as f64)
}

/// Best position of the mean ZNCC of `ts` against `rs` within `radius` of
/// `guess`, sub-pixel (a parabola through the best and its neighbours
/// where the references search them), and the score at the best integer
/// position.
pub(super) fn refine_score(
    ts: &[Template],
    rs: &[Searched],
    guess: (f64, f64),
    radius: i64,
) -> ((f64, f64), f64) {
    let (u, v) = best_score(ts, rs, guess, radius);
    let (u, v) = (u as i64, v as i64);
    let at = |x: i64, y: i64| {
        if rs[0].contains(x, y) {
            score_at(ts, rs, x as usize, y as usize)
        } else {
            f64::NAN
        }
    };
    let c = at(u, v);
    let sub = |l: f64, rr: f64| {
        if l.is_finite() && rr.is_finite() {
            parabola(l, c, rr)
        } else {
            0.0
        }
    };
    (
        (
            u as f64 + sub(at(u - 1, v), at(u + 1, v)),
            v as f64 + sub(at(u, v - 1), at(u, v + 1)),
        ),
        c,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A real frame: the bundled Atlanta orthophoto under a camera.
    fn atlanta_frame(side: usize, x: f64, y: f64) -> GrayImage {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../data/aerial/spacenet_atlanta_pan_0.5m.tif");
        let map = crate::io::map::Map::open(&path, None).unwrap();
        let camera = crate::io::footprint::Camera::new(60.0, side, side).unwrap();
        map.camera_view(&camera, x, y, 40.0, 0.0).unwrap()
    }

    /// ZNCC in f64, the textbook way: both windows centred, then
    /// Σab / √(Σa² Σb²).
    fn naive_zncc(t: &GrayImage, r: &GrayImage, u: usize, v: usize) -> f64 {
        let s = t.width();
        let tv: Vec<f64> = t.pixels().iter().map(|&x| f64::from(x)).collect();
        let rv: Vec<f64> = (0..s * s)
            .map(|i| f64::from(r.get(u + i % s, v + i / s)))
            .collect();
        let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
        let (mt, mr) = (mean(&tv), mean(&rv));
        let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
        for (a, b) in tv.iter().zip(&rv) {
            ab += (a - mt) * (b - mr);
            aa += (a - mt) * (a - mt);
            bb += (b - mr) * (b - mr);
        }
        ab / (aa * bb).sqrt()
    }

    #[test]
    fn zncc_is_the_naive_one() {
        // Real windows (a structural image of the Atlanta orthophoto), the
        // template cut elsewhere and of a side that leaves a tail of the
        // eight lanes; also with the reference shifted by +3 (σ ≈ 1).
        let z = |img: GrayImage| {
            let px = img.pixels();
            let n = px.len() as f64;
            let m = px.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
            let sd = (px.iter().map(|&v| (f64::from(v) - m).powi(2)).sum::<f64>() / n).sqrt();
            let v = px
                .iter()
                .map(|&v| ((f64::from(v) - m) / sd) as f32)
                .collect();
            GrayImage::new(img.width(), img.height(), v).unwrap()
        };
        let reference = z(atlanta_frame(96, 10.0, -20.0));
        let template = {
            let other = z(atlanta_frame(96, 12.0, -17.0));
            let s = 61;
            let px = (0..s * s)
                .map(|i| other.get(7 + i % s, 5 + i / s))
                .collect();
            GrayImage::new(s, s, px).unwrap()
        };
        let shifted = GrayImage::new(
            96,
            96,
            reference.pixels().iter().map(|&v| v + 3.0).collect(),
        )
        .unwrap();
        let t = Template::new(&template);
        for r in [&reference, &shifted] {
            let searched = Searched::whole(r, template.width());
            for (u, v) in [(0, 0), (3, 17), (35, 35), (20, 4)] {
                let (got, want) = (zncc_at(&t, &searched, u, v), naive_zncc(&template, r, u, v));
                assert!(
                    (got - want).abs() < 1e-6,
                    "({u}, {v}): {got} against {want}"
                );
            }
        }
        // A flat window has no correlation.
        let flat = GrayImage::new(96, 96, vec![0.25; 96 * 96]).unwrap();
        assert_eq!(
            zncc_at(&t, &Searched::whole(&flat, 61), 0, 0),
            f64::NEG_INFINITY
        );
        // A row of windows is those windows one at a time.
        let searched = Searched::whole(&reference, 61);
        let mut row = [0.0; 9];
        zncc_row(&t, &searched, 26, 30, &mut row);
        for (i, &z) in row.iter().enumerate() {
            assert_eq!(z, zncc_at(&t, &searched, 26 + i, 30));
        }
        // Tables of a part of the reference give the same window sums.
        let part = Searched::new(&reference, 61, (20, 34), (25, 33));
        assert!(!part.contains(19, 30) && !part.contains(26, 34) && part.contains(34, 25));
        for (u, v) in [(20, 25), (26, 30), (34, 33)] {
            let (a, b) = (zncc_at(&t, &part, u, v), zncc_at(&t, &searched, u, v));
            assert!((a - b).abs() < 1e-9, "({u}, {v}): {a} against {b}");
        }
    }

    #[test]
    fn the_coarse_to_fine_search_finds_what_an_exhaustive_fine_search_finds() {
        // Seeded real windows: a template cut from a real reference at a
        // random offset, with sensor noise, predicted up to ±2.5 fine
        // pixels off (inside step 2's reach); the coarse-to-fine position
        // (on the part of the reference it can reach) equals the best
        // score over every position of the whole reference, with its
        // parabola, to 0.1 px (and lands within 0.1 px of the cut): the
        // brightness ZNCC for the window, the four channels' mean for its
        // negative.
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let (side, t_side) = (112, 80);
        let mut checked = 0;
        for k in 0..12 {
            let reference = atlanta_frame(side, -60.0 + 10.0 * k as f64, 25.0 - 4.0 * k as f64);
            let (u0, v0) = (
                rng.random_range(0..=side - t_side),
                rng.random_range(0..=side - t_side),
            );
            let sd = {
                let px = reference.pixels();
                let m = px.iter().map(|&v| f64::from(v)).sum::<f64>() / px.len() as f64;
                (px.iter().map(|&v| (f64::from(v) - m).powi(2)).sum::<f64>() / px.len() as f64)
                    .sqrt()
            };
            let mut t = Vec::with_capacity(t_side * t_side);
            for y in 0..t_side {
                for x in 0..t_side {
                    let noise: f64 = rng.random_range(-1.0..=1.0) * 0.05 * sd;
                    t.push((f64::from(reference.get(u0 + x, v0 + y)) + noise) as f32);
                }
            }
            let template = GrayImage::new(t_side, t_side, t).unwrap();
            let centre = (side - t_side) as f64 / 2.0;
            let predicted = (
                u0 as f64 - centre + rng.random_range(-2.5..=2.5),
                v0 as f64 - centre + rng.random_range(-2.5..=2.5),
            );
            // The noisy window (brightness explains it) and its negative
            // (brightness anticorrelated: the four channels place it).
            let negative = GrayImage::new(
                t_side,
                t_side,
                template.pixels().iter().map(|v| -v).collect(),
            )
            .unwrap();
            for (what, t, channels) in [("window", &template, false), ("negative", &negative, true)]
            {
                let (u, v) = coarse_to_fine(t, &reference, predicted);
                let (tc, rc) = if channels {
                    (
                        offset_channels(t).to_vec(),
                        offset_channels(&reference).to_vec(),
                    )
                } else {
                    (vec![t.clone()], vec![reference.clone()])
                };
                let whole: Vec<Searched> = rc.iter().map(|r| Searched::whole(r, t_side)).collect();
                let ((eu, ev), peak) =
                    refine_score(&templates(&tc), &whole, (centre, centre), side as i64);
                if !channels {
                    assert!(peak >= BRIGHTNESS_EXPLAINS, "{what} {k}: peak {peak}");
                }
                assert!(
                    (u - eu).abs() <= 0.1 && (v - ev).abs() <= 0.1,
                    "{what} {k}: coarse to fine ({u:.3}, {v:.3}), exhaustive ({eu:.3}, {ev:.3})"
                );
                assert!(
                    (u - u0 as f64).abs() <= 0.1 && (v - v0 as f64).abs() <= 0.1,
                    "{what} {k}: ({u:.3}, {v:.3}) against the cut at ({u0}, {v0})"
                );
            }
            checked += 1;
        }
        assert_eq!(checked, 12);
    }

    #[test]
    fn the_offset_survives_a_contrast_inversion() {
        // A band where the ground's contrast is inverted (vegetation dark
        // in the visible, bright in near-infrared; here the whole window,
        // the extreme case): the negative of a real window, with noise,
        // is placed within 0.25 px of its cut by the four channels. Its
        // brightness alone is anticorrelated there and lands elsewhere.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (side, t_side) = (112, 80);
        for k in 0..6 {
            let reference = atlanta_frame(side, -40.0 + 15.0 * k as f64, 10.0 - 6.0 * k as f64);
            let (u0, v0) = (
                rng.random_range(4..=side - t_side - 4),
                rng.random_range(4..=side - t_side - 4),
            );
            let mut t = Vec::with_capacity(t_side * t_side);
            for y in 0..t_side {
                for x in 0..t_side {
                    let noise: f32 = rng.random_range(-0.05..=0.05);
                    t.push(-reference.get(u0 + x, v0 + y) + noise);
                }
            }
            let negative = GrayImage::new(t_side, t_side, t).unwrap();
            let centre = (side - t_side) as f64 / 2.0;
            let predicted = (
                u0 as f64 - centre + rng.random_range(-2.0..=2.0),
                v0 as f64 - centre + rng.random_range(-2.0..=2.0),
            );
            let (u, v) = coarse_to_fine(&negative, &reference, predicted);
            assert!(
                (u - u0 as f64).abs() <= 0.25 && (v - v0 as f64).abs() <= 0.25,
                "window {k}: ({u:.3}, {v:.3}) against the cut at ({u0}, {v0})"
            );
            // Steps 2 and 3 on brightness alone, over the whole reference.
            let g2 = half_prediction(side, t_side, predicted);
            let ((bu, bv), _) = steps_2_and_3(
                std::slice::from_ref(&negative),
                std::slice::from_ref(&reference),
                g2,
                (0, 0),
            );
            assert!(
                (bu - u0 as f64).abs() > 0.5 || (bv - v0 as f64).abs() > 0.5,
                "window {k}: brightness alone placed the negative at ({bu:.3}, {bv:.3})"
            );
        }
    }
}
