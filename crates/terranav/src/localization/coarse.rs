//! The coarse pyramid level of stage 1 (module docs of
//! [`crate::localization`]): the structural images downsampled by 2, the
//! mean and 1/σ of every coarse window, and the best coarse offset of a
//! query by one dot product per offset (in 16-bit fixed point,
//! [`super::fixed`]).

use super::fixed::{self, BlockI16, WindowI16};
use super::kernels::{WindowDotF64, window_dot_f64_kernel};
use crate::imagery::{GrayImage, Representation, SummedArea};
use crate::io::base::ReferenceBase;

/// A level's images, per checkpoint (mc × mc·channels), in 16-bit fixed
/// point at `scale`, with the largest window norm ‖w‖ (the bound of
/// [`fixed::query_scale`]).
#[derive(Clone, Debug)]
struct Fixed {
    images: Vec<Vec<i16>>,
    scale: f64,
    max_norm: f64,
}

/// A query's window on a level ([`CoarseLevel::query`],
/// [`CoarseLevel::query_as_is`]): z-scored (all zeros when flat), Σq and
/// Σq² of those values, and the values in the level's fixed point at
/// `scale`.
#[derive(Clone, Debug)]
pub(super) struct LevelQuery {
    fixed: Vec<i16>,
    scale: f64,
    sum: f64,
    sq: f64,
}

/// A pyramid level of the search (module docs of [`crate::localization`]):
/// every checkpoint's structural image downsampled by `factor` (f×f block
/// means, aligned so that the centred window's blocks are whole; f = 1 is
/// the structural image itself), and for every offset the mean and 1/σ of
/// its window (from a summed-area table), so a query costs one dot product
/// per offset. Stage 1 scans the coarse level (f = 2) and stage 0 the level
/// f = 4, in fixed point; the full-resolution guide evaluates single
/// offsets of the level f = 1, in fixed point for its hill climb and in f64
/// on the checkpoint's own image for the member's AM.
#[derive(Clone, Debug)]
pub(super) struct CoarseLevel {
    /// Downsampling factor f (2 for stage 1; 1 for N < 8, and for the full
    /// level).
    factor: usize,
    /// Window side N_c = ⌊N/f⌋.
    nc: usize,
    /// Search radius h = ⌊R/f⌋; offset o maps to f·o.
    h: usize,
    /// Image side.
    mc: usize,
    /// Channels of the representation (stacked: each image is mc × mc·c).
    channels: usize,
    /// Per checkpoint: the image in fixed point, which stages 0 and 1 scan
    /// and the guide's hill climb evaluates ([`CoarseLevel::best`],
    /// [`CoarseLevel::am`]).
    fixed: Fixed,
    /// Per checkpoint, per offset (row-major over (2h+1)²): (μ, 1/σ) of the
    /// window; 1/σ = 0 for a flat window.
    stats: Vec<Vec<(f64, f64)>>,
    /// The fixed-point kernels for N_c (AVX2 where the CPU has it), chosen
    /// once: every offset's sums, one window's.
    block16: BlockI16,
    window16: WindowI16,
    /// [`super::kernels::window_dot_f64_kernel`]'s sums, likewise.
    dot64: WindowDotF64,
}

impl CoarseLevel {
    /// The coarse level of stage 1 (f = 2, or 1 for N < 8) of
    /// representation `rep`.
    pub(super) fn new(base: &ReferenceBase, rep: Representation) -> CoarseLevel {
        let n = base.params.window_px();
        CoarseLevel::with_factor(base, if n >= 8 { 2 } else { 1 }, rep)
    }

    /// The full-resolution level (f = 1) of the guide.
    pub(super) fn full(base: &ReferenceBase, rep: Representation) -> CoarseLevel {
        CoarseLevel::with_factor(base, 1, rep)
    }

    /// The level of stage 0 (f = 4) for large bases; `None` for N < 16.
    pub(super) fn tiny(base: &ReferenceBase, rep: Representation) -> Option<CoarseLevel> {
        (base.params.window_px() >= 16).then(|| CoarseLevel::with_factor(base, 4, rep))
    }

    /// The level of factor f.
    fn with_factor(base: &ReferenceBase, factor: usize, rep: Representation) -> CoarseLevel {
        let p = &base.params;
        let n = p.window_px();
        let r = p.search_radius_px();
        let nc = n / factor;
        let h = r / factor;
        let start = r % factor;
        let m = p.structural_px();
        let mc = (m - start) / factor;
        let span = 2 * h + 1;
        let mut stats = Vec::with_capacity(base.checkpoints.len());
        let channels = rep.channels();
        let len = (channels * nc * nc) as f64;
        let image_of = |c: &crate::io::base::ReferenceCheckpoint| -> Vec<f32> {
            let source = match rep {
                Representation::Brightness => Some(&c.structural),
                Representation::Orientation => c.orientation.as_ref(),
            };
            match source {
                Some(s) => downsample_channels(s, channels, start, factor, mc),
                None => vec![0.0; channels * mc * mc],
            }
        };
        // Two passes, one f32 image at a time (the peak memory of a large
        // base): the window statistics with the largest |v| and window norm
        // (the fixed-point scale's bounds), then the images at that scale.
        let (mut max_abs, mut max_sq) = (0.0f64, 0.0f64);
        for c in &base.checkpoints {
            let img = image_of(c);
            // Summed-area tables of v and v² of the stacked image: a
            // window's sums over every channel in four lookups per channel.
            let tables = SummedArea::new(&img, mc, (mc, mc * channels));
            let rect = |x: usize, y: usize| {
                (0..channels)
                    .map(|ch| tables.sums((x, y + ch * mc), (nc, nc)))
                    .fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
            };
            let mut st = Vec::with_capacity(span * span);
            for oy in 0..span {
                for ox in 0..span {
                    let (s, s2) = rect(ox, oy);
                    max_sq = max_sq.max(s2);
                    let mean = s / len;
                    let var = s2 / len - mean * mean;
                    let inv = if var.is_finite() && var > 0.0 && var.sqrt() > 1e-6 {
                        1.0 / var.sqrt()
                    } else {
                        0.0
                    };
                    st.push((mean, inv));
                }
            }
            max_abs = img.iter().fold(max_abs, |m, &v| m.max(f64::from(v).abs()));
            stats.push(st);
        }
        let max_norm = max_sq.sqrt();
        let scale = fixed::level_scale(max_abs, max_norm, channels * nc * nc);
        let fixed = Fixed {
            images: base
                .checkpoints
                .iter()
                .map(|c| fixed::quantize(&image_of(c), scale))
                .collect(),
            scale,
            max_norm,
        };
        CoarseLevel {
            factor,
            nc,
            h,
            mc,
            channels,
            fixed,
            stats,
            block16: fixed::block_kernel(nc),
            window16: fixed::window_kernel(nc),
            dot64: window_dot_f64_kernel(),
        }
    }

    /// The AM (RMS of the z-scored windows) of checkpoint `index`'s window
    /// at `offset` (level pixels, within ±h) against the query window
    /// `query`, Σ q·w in fixed point; ∞ for a flat window.
    pub(super) fn am(&self, index: usize, offset: (i32, i32), query: &LevelQuery) -> f64 {
        let Some(img) = self.fixed.images.get(index) else {
            return f64::INFINITY;
        };
        let unit = 1.0 / (self.fixed.scale * query.scale);
        self.am_by(index, offset, (query.sum, query.sq), |ox, oy| {
            let d = (self.window16)(img, self.mc, (ox, oy), &query.fixed, self.nc, self.channels);
            f64::from(d) * unit
        })
    }

    /// [`CoarseLevel::am`] with Σ q·w in f64
    /// ([`super::kernels::window_dot_f64_kernel`]) on the full-resolution level, whose image is checkpoint `index`'s own
    /// (`image`, its structural or orientation image: f = 1 is a copy, so
    /// the level keeps none in f32): AM of the z-scored windows to a
    /// relative 1e-12 or so, so that it can stand for AM on the z-scored
    /// window's signal (eq. 2 on a permutation of the same samples) as a
    /// member's distance; ∞ for a flat window, or an image of another size
    /// or another level.
    pub(super) fn am_exact(
        &self,
        (index, image): (usize, &[f32]),
        offset: (i32, i32),
        q: &[f32],
        q_sum: f64,
        q_sq: f64,
    ) -> f64 {
        let (nc, mc) = (self.nc, self.mc);
        let img = image;
        if self.factor != 1 || img.len() != self.channels * mc * mc {
            return f64::INFINITY;
        }
        self.am_by(index, offset, (q_sum, q_sq), |ox, oy| {
            (self.dot64)(img, mc, (ox, oy), q, (nc, self.channels))
        })
    }

    /// AM from Σ q·w (`dot` of the window at level pixels (ox, oy) from the
    /// image's corner), the window's mean and 1/σ and the query's Σq, Σq²:
    /// √((Σq² − 2(Σ q·w − μΣq)/σ + n)/n); ∞ for a flat window.
    fn am_by(
        &self,
        index: usize,
        offset: (i32, i32),
        (q_sum, q_sq): (f64, f64),
        dot: impl FnOnce(usize, usize) -> f64,
    ) -> f64 {
        let (ox, oy) = self.corner(offset);
        let (mean, inv) = self.window_z(index, offset);
        if inv == 0.0 {
            return f64::INFINITY;
        }
        let len = (self.channels * self.nc * self.nc) as f64;
        let d = dot(ox, oy);
        ((q_sq - 2.0 * (d - mean * q_sum) * inv + len).max(0.0) / len).sqrt()
    }

    /// The mean and 1/σ of checkpoint `index`'s window at `offset` (level
    /// pixels, within ±h); 1/σ = 0 for a flat one.
    pub(super) fn window_z(&self, index: usize, offset: (i32, i32)) -> (f64, f64) {
        let (ox, oy) = self.corner(offset);
        self.stats[index][oy * (2 * self.h + 1) + ox]
    }

    /// The window's corner (level pixels from the image's) of `offset`.
    fn corner(&self, offset: (i32, i32)) -> (usize, usize) {
        (
            (offset.0 + self.h as i32) as usize,
            (offset.1 + self.h as i32) as usize,
        )
    }

    /// The query's window on this scanned level: f×f block means of its
    /// N×N structural image, z-scored (all zeros when flat), with Σq, Σq²
    /// and in the level's fixed point.
    pub(super) fn query(&self, structural: &GrayImage) -> LevelQuery {
        let mut v = downsample_channels(structural, self.channels, 0, self.factor, self.nc);
        let (mean, var) = crate::imagery::mean_and_variance(&v);
        let inv = if var.sqrt() > 1e-9 {
            1.0 / var.sqrt()
        } else {
            0.0
        };
        for x in &mut v {
            *x = ((f64::from(*x) - mean) * inv) as f32;
        }
        self.query_as_is(&v, super::query::sum_and_squares(&v))
    }

    /// The query window `v` (z-scored, N_c × N_c·channels) with its Σq and
    /// Σq² as they are, in the level's fixed point.
    pub(super) fn query_as_is(&self, v: &[f32], (sum, sq): (f64, f64)) -> LevelQuery {
        let scale = fixed::query_scale(v, sq, self.fixed.scale, self.fixed.max_norm);
        LevelQuery {
            fixed: fixed::quantize(v, scale),
            scale,
            sum,
            sq,
        }
    }

    /// Stage 1 (or 0) for checkpoint `index`: the best offset of this
    /// level, mapped to structural pixels (f·o), and its AM (RMS of the
    /// z-scored windows, Σ q·w in fixed point).
    pub(super) fn best(&self, index: usize, query: &LevelQuery) -> ((i32, i32), f64) {
        let (Some(img), Some(st)) = (self.fixed.images.get(index), self.stats.get(index)) else {
            return ((0, 0), f64::INFINITY);
        };
        let nc = self.nc;
        let span = 2 * self.h + 1;
        let q = &query.fixed;
        let (q_sum, q_sq) = (query.sum, query.sq);
        let unit = 1.0 / (self.fixed.scale * query.scale);
        let len = (self.channels * nc * nc) as f64;
        // Every offset's Σ q·w over the channels.
        // (On the stack for the levels of the defaults: 11 × 11 at f = 2.)
        let mut stack = [0i32; 128];
        let mut heap = Vec::new();
        let dots: &mut [i32] = if span * span <= stack.len() {
            &mut stack[..span * span]
        } else {
            heap.resize(span * span, 0);
            &mut heap
        };
        (self.block16)(img, self.mc, q, nc, self.channels, span, dots);
        // The residual Σ(q − w̃)² (AM² · len), minimised; AM at the end.
        let mut best = (0usize, f64::INFINITY);
        for (k, (&dot, &(mean, inv))) in dots.iter().zip(st).enumerate() {
            if inv == 0.0 {
                continue;
            }
            let d = f64::from(dot) * unit;
            let sum = (q_sq - 2.0 * (d - mean * q_sum) * inv + len).max(0.0);
            // Row-major scan, strict improvement: ties keep the first.
            if sum < best.1 {
                best = (k, sum);
            }
        }
        let best = (best.0, (best.1 / len).sqrt());
        let f = self.factor as i32;
        let h = self.h as i32;
        let (ox, oy) = ((best.0 % span) as i32 - h, (best.0 / span) as i32 - h);
        ((f * ox, f * oy), best.1)
    }
}

/// [`downsample`] of each of the `channels` channels of a stacked image
/// (each `img.height() / channels` rows), stacked again.
fn downsample_channels(
    img: &GrayImage,
    channels: usize,
    start: usize,
    f: usize,
    side: usize,
) -> Vec<f32> {
    let (w, rows) = (img.width(), img.height() / channels.max(1));
    let mut out = Vec::with_capacity(channels.max(1) * side * side);
    for c in 0..channels.max(1) {
        downsample(
            &img.pixels()[c * rows * w..(c + 1) * rows * w],
            w,
            start,
            f,
            side,
            &mut out,
        );
    }
    out
}

/// f×f block means of the image `px` (row stride `w`) from (start, start),
/// `side` × `side` blocks, appended to `out`.
fn downsample(px: &[f32], w: usize, start: usize, f: usize, side: usize, out: &mut Vec<f32>) {
    match f {
        // The full-resolution level: each "mean" is the value itself (the
        // f64 round trip of an f32 is exact), so copy the rows.
        1 => {
            for by in 0..side {
                let row = (start + by) * w + start;
                out.extend_from_slice(&px[row..row + side]);
            }
        }
        2 => downsample_by::<2>(px, w, start, side, out),
        4 => downsample_by::<4>(px, w, start, side, out),
        _ => downsample_any(px, w, start, f, side, out),
    }
}

/// [`downsample`] block by block, for any factor.
fn downsample_any(px: &[f32], w: usize, start: usize, f: usize, side: usize, out: &mut Vec<f32>) {
    let inv = 1.0 / (f * f) as f64;
    for by in 0..side {
        for bx in 0..side {
            let mut s = 0.0f64;
            for y in 0..f {
                let row = (start + by * f + y) * w + start + bx * f;
                s += px[row..row + f].iter().map(|&v| f64::from(v)).sum::<f64>();
            }
            out.push((s * inv) as f32);
        }
    }
}

/// [`downsample`] for a factor known at compile time, a block row at a
/// time: each block's sum is still 0 + Σ_y (Σ_x v), the rows in order and
/// each row's values in order, so the same means bit for bit (the sign of
/// a zero row sum aside, which `0 +` erases in both), but the blocks of a
/// row are independent chains the compiler can run side by side.
fn downsample_by<const F: usize>(
    px: &[f32],
    w: usize,
    start: usize,
    side: usize,
    out: &mut Vec<f32>,
) {
    let inv = 1.0 / (F * F) as f64;
    let mut acc = vec![0.0f64; side];
    for by in 0..side {
        acc.fill(0.0);
        for y in 0..F {
            let at = (start + by * F + y) * w + start;
            for (a, block) in acc.iter_mut().zip(px[at..at + side * F].chunks_exact(F)) {
                let mut r = -0.0f64;
                for &v in block {
                    r += f64::from(v);
                }
                *a += r;
            }
        }
        out.extend(acc.iter().map(|&s| (s * inv) as f32));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imagery::window;
    use crate::io::route::Checkpoint;
    use crate::localization::{Recognizer, SearchOptions};
    use crate::method::Methods;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A base of `count` random (unsmoothed) references, window side `n`.
    fn random_base(count: usize, seed: u64, n: usize) -> ReferenceBase {
        let mut params = crate::io::base::BaseParams::new(60.0, (4 * n, 4 * n), 40.0).unwrap();
        params.signal.size = n;
        // Queries made from structural images: brightness members only.
        params.representations = vec![Representation::Brightness];
        let methods = Methods::new(&params.method_config).unwrap();
        let side = params.reference_px();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let cps = (0..count)
            .map(|i| {
                let px = (0..side * side)
                    .map(|_| rng.random_range(0.0..1.0))
                    .collect();
                let cp = Checkpoint {
                    seq: i,
                    x_m: 10.0 * i as f64,
                    y_m: 0.0,
                    z_m: 40.0,
                    heading_deg: 0.0,
                    distance_m: 10.0 * i as f64,
                };
                ReferenceBase::reference_checkpoint(
                    cp,
                    &GrayImage::new(side, side, px).unwrap(),
                    &params,
                )
                .unwrap()
            })
            .collect();
        ReferenceBase::from_checkpoints(params, cps, &methods).unwrap()
    }

    #[test]
    fn downsample_is_the_block_means_for_every_factor() {
        // A 13-wide image of mixed signs (and a negative zero), blocks from
        // (start, start): each output the mean of its f×f block in f64.
        let (w, h) = (13usize, 11usize);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut px: Vec<f32> = (0..w * h).map(|_| rng.random_range(-3.0..3.0)).collect();
        px[w + 1] = -0.0;
        for (f, start) in [(1, 0), (1, 1), (2, 1), (3, 1), (4, 0), (4, 1)] {
            let side = (h - start) / f;
            let mut out = Vec::new();
            downsample(&px, w, start, f, side, &mut out);
            assert_eq!(out.len(), side * side);
            // The copies and the factor-specialised loops: the block-by-block
            // loop's values bit for bit.
            let mut any = Vec::new();
            downsample_any(&px, w, start, f, side, &mut any);
            assert!(
                out.iter()
                    .zip(&any)
                    .all(|(a, b)| a.to_bits() == b.to_bits() || (*a == 0.0 && *b == 0.0)),
                "f {f}"
            );
            for by in 0..side {
                for bx in 0..side {
                    let mut sum = 0.0f64;
                    for y in 0..f {
                        for x in 0..f {
                            sum += f64::from(px[(start + by * f + y) * w + start + bx * f + x]);
                        }
                    }
                    let mean = (sum / (f * f) as f64) as f32;
                    assert!(
                        (out[by * side + bx] - mean).abs() <= 1e-6,
                        "f {f} start {start} block ({bx}, {by}): {} vs {mean}",
                        out[by * side + bx]
                    );
                }
            }
        }
    }

    /// Naive stage 1: block means by explicit loops, every window z-scored
    /// on its own, RMS against the z-scored coarse query, minimum over all
    /// coarse offsets (first in row-major order on ties).
    fn naive_stage1(base: &ReferenceBase, index: usize, q: &GrayImage) -> ((i32, i32), f64) {
        let p = &base.params;
        let (n, r) = (p.window_px(), p.search_radius_px());
        let (nc, h, start) = (n / 2, r / 2, r % 2);
        let img = &base.checkpoints[index].structural;
        let block = |im: &GrayImage, x0: usize, y0: usize| {
            (im.get(x0, y0) as f64
                + im.get(x0 + 1, y0) as f64
                + im.get(x0, y0 + 1) as f64
                + im.get(x0 + 1, y0 + 1) as f64)
                / 4.0
        };
        let zscore = |v: Vec<f64>| {
            let m = v.iter().sum::<f64>() / v.len() as f64;
            let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
            v.into_iter().map(|x| (x - m) / sd).collect::<Vec<f64>>()
        };
        let mut qc = Vec::new();
        for y in 0..nc {
            for x in 0..nc {
                qc.push(block(q, 2 * x, 2 * y));
            }
        }
        let qc = zscore(qc);
        let mut best = ((0, 0), f64::INFINITY);
        for oy in -(h as i32)..=h as i32 {
            for ox in -(h as i32)..=h as i32 {
                let mut w = Vec::new();
                for y in 0..nc {
                    for x in 0..nc {
                        let bx = start + 2 * ((h as i32 + ox) as usize + x);
                        let by = start + 2 * ((h as i32 + oy) as usize + y);
                        w.push(block(img, bx, by));
                    }
                }
                let w = zscore(w);
                let d = (qc.iter().zip(&w).map(|(a, b)| (a - b).powi(2)).sum::<f64>()
                    / qc.len() as f64)
                    .sqrt();
                if d < best.1 {
                    best = ((2 * ox, 2 * oy), d);
                }
            }
        }
        best
    }

    #[test]
    fn stage_one_equals_a_naive_coarse_search() {
        // N = 16 (odd R = 5: the aligned crop; 8-lane kernel), N = 32 (the
        // default, 16-lane kernel), N = 20 (the generic kernel).
        for (n, radius) in [(16, 5), (32, 10), (20, 6)] {
            let base = random_base(6, 3, n);
            assert_eq!(base.params.search_radius_px(), radius);
            check_stage_one(&base);
        }
    }

    fn check_stage_one(base: &ReferenceBase) {
        let rec = Recognizer::new(base.clone(), SearchOptions::default()).unwrap();
        let r = base.params.search_radius_px();
        let n = base.params.window_px();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for _ in 0..5 {
            let from = rng.random_range(0..base.checkpoints.len());
            let (ox, oy) = (rng.random_range(0..=2 * r), rng.random_range(0..=2 * r));
            let q = window(&base.checkpoints[from].structural, ox, oy, n).unwrap();
            let query = rec.query_from_structural(q.clone()).unwrap();
            let c = rec.coarse_window(rec.hyp(&query, query.lattice.identity()).unwrap());
            for i in 0..base.checkpoints.len() {
                let (off, d) = rec.coarse.best(i, c);
                let (off_n, d_n) = naive_stage1(base, i, &q);
                // AM² to the fixed point's rounding (values to 1/scale,
                // scales of a few thousand here: 1e-4; AM itself is a
                // square root, steep near 0).
                assert!((d * d - d_n * d_n).abs() < 1e-4, "{d} vs naive {d_n}");
                if i == from {
                    assert_eq!(off, off_n);
                }
            }
        }
    }

    #[test]
    fn the_coarse_level_of_a_window_at_an_even_offset_matches_it_exactly() {
        // A query cut at an even offset from the centre of checkpoint i is
        // found by stage 1 at that offset with AM ≈ 0.
        let base = random_base(4, 8, 16);
        let rec = Recognizer::new(base.clone(), SearchOptions::default()).unwrap();
        let (r, n) = (base.params.search_radius_px(), base.params.window_px());
        for (dx, dy) in [(0i32, 0i32), (2, -4), (-4, 2)] {
            let q = window(
                &base.checkpoints[2].structural,
                (r as i32 + dx) as usize,
                (r as i32 + dy) as usize,
                n,
            )
            .unwrap();
            let query = rec.query_from_structural(q).unwrap();
            let c = rec.coarse_window(rec.hyp(&query, query.lattice.identity()).unwrap());
            let (off, d) = rec.coarse.best(2, c);
            assert_eq!(off, (dx, dy));
            // AM = 0 up to the fixed point's rounding (AM² ≈ 2e-5).
            assert!(d < 1e-2, "{d}");
            let rec2 = rec.recognize(&query);
            assert_eq!(rec2.candidates[0].index, 2);
            assert_eq!(rec2.candidates[0].offset_px, (dx, dy));
        }
    }
}
