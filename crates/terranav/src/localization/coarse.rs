//! The coarse pyramid level of stage 1 (module docs of
//! [`crate::localization`]): the structural images downsampled by 2, the
//! mean and 1/σ of every coarse window, and the best coarse offset of a
//! query by one dot product per offset.

use crate::imagery::GrayImage;
use crate::io::base::ReferenceBase;

/// The coarse pyramid level of stage 1 (module docs of
/// [`crate::localization`]): every checkpoint's structural image
/// downsampled once by `factor` (f×f block means, aligned so that the
/// centred window's blocks are whole), and for every coarse offset the mean
/// and 1/σ of its window, so a query costs one dot product per offset.
#[derive(Clone, Debug)]
pub(super) struct CoarseLevel {
    /// Downsampling factor f (2; 1 for N < 8).
    factor: usize,
    /// Coarse window side N_c = ⌊N/f⌋.
    nc: usize,
    /// Coarse search radius h = ⌊R/f⌋; coarse offset o maps to f·o.
    h: usize,
    /// Coarse image side.
    mc: usize,
    /// Per checkpoint: the coarse image (mc × mc).
    images: Vec<Vec<f32>>,
    /// Per checkpoint, per offset (row-major over (2h+1)²): (μ, 1/σ) of the
    /// window; 1/σ = 0 for a flat window.
    stats: Vec<Vec<(f64, f64)>>,
}

impl CoarseLevel {
    pub(super) fn new(base: &ReferenceBase) -> CoarseLevel {
        let p = &base.params;
        let n = p.window_px();
        let r = p.search_radius_px();
        let factor = if n >= 8 { 2 } else { 1 };
        let nc = n / factor;
        let h = r / factor;
        let start = r % factor;
        let m = p.structural_px();
        let mc = (m - start) / factor;
        let span = 2 * h + 1;
        let mut images = Vec::with_capacity(base.checkpoints.len());
        let mut stats = Vec::with_capacity(base.checkpoints.len());
        for c in &base.checkpoints {
            let img = downsample(&c.structural, start, factor, mc);
            let mut st = Vec::with_capacity(span * span);
            for oy in 0..span {
                for ox in 0..span {
                    let (mut s, mut s2) = (0.0f64, 0.0f64);
                    for y in 0..nc {
                        for &v in &img[(oy + y) * mc + ox..(oy + y) * mc + ox + nc] {
                            let v = f64::from(v);
                            s += v;
                            s2 += v * v;
                        }
                    }
                    let len = (nc * nc) as f64;
                    let mean = s / len;
                    let var = s2 / len - mean * mean;
                    let inv = if var.is_finite() && var.sqrt() > 1e-6 {
                        1.0 / var.sqrt()
                    } else {
                        0.0
                    };
                    st.push((mean, inv));
                }
            }
            images.push(img);
            stats.push(st);
        }
        CoarseLevel {
            factor,
            nc,
            h,
            mc,
            images,
            stats,
        }
    }

    /// The query's coarse window: f×f block means of its N×N structural
    /// image, z-scored (all zeros when flat).
    pub(super) fn query(&self, structural: &GrayImage) -> Vec<f32> {
        let mut v = downsample(structural, 0, self.factor, self.nc);
        let len = v.len().max(1) as f64;
        let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / len;
        let var = v
            .iter()
            .map(|&x| (f64::from(x) - mean).powi(2))
            .sum::<f64>()
            / len;
        let inv = if var.sqrt() > 1e-9 {
            1.0 / var.sqrt()
        } else {
            0.0
        };
        for x in &mut v {
            *x = ((f64::from(*x) - mean) * inv) as f32;
        }
        v
    }

    /// Stage 1 for checkpoint `index`: the best coarse offset, mapped to
    /// structural pixels (f·o), and its AM (RMS of the z-scored windows).
    pub(super) fn best(&self, index: usize, q: &[f32], q_sum: f64, q_sq: f64) -> ((i32, i32), f64) {
        let (nc, mc) = (self.nc, self.mc);
        let span = 2 * self.h + 1;
        let img = &self.images[index];
        let st = &self.stats[index];
        let len = (nc * nc) as f64;
        let dot: DotFn = match nc {
            16 => dot_window_fixed::<16>,
            8 => dot_window_fixed::<8>,
            _ => dot_window,
        };
        // The residual Σ(q − w̃)² (AM² · len), minimised; AM at the end.
        let mut best = (0usize, f64::INFINITY);
        for oy in 0..span {
            for ox in 0..span {
                let (mean, inv) = st[oy * span + ox];
                if inv == 0.0 {
                    continue;
                }
                let d = f64::from(dot(img, mc, ox, oy, q, nc));
                let sum = (q_sq - 2.0 * (d - mean * q_sum) * inv + len).max(0.0);
                // Row-major scan, strict improvement: ties keep the first.
                if sum < best.1 {
                    best = (oy * span + ox, sum);
                }
            }
        }
        let best = (best.0, (best.1 / len).sqrt());
        let f = self.factor as i32;
        let h = self.h as i32;
        let (ox, oy) = ((best.0 % span) as i32 - h, (best.0 / span) as i32 - h);
        ((f * ox, f * oy), best.1)
    }
}

/// f×f block means of `img` from (start, start), `side` × `side` blocks.
fn downsample(img: &GrayImage, start: usize, f: usize, side: usize) -> Vec<f32> {
    let w = img.width();
    let px = img.pixels();
    let inv = 1.0 / (f * f) as f64;
    let mut out = Vec::with_capacity(side * side);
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
    out
}

/// A window dot product: (image, stride, x0, y0, query, n) → Σ q·w.
type DotFn = fn(&[f32], usize, usize, usize, &[f32], usize) -> f32;

/// [`dot_window`] for a window side known at compile time (`n` = N): the
/// rows are fixed-size arrays, so the loops unroll without per-row
/// iterator bookkeeping; N accumulator lanes.
fn dot_window_fixed<const N: usize>(
    img: &[f32],
    stride: usize,
    x0: usize,
    y0: usize,
    q: &[f32],
    n: usize,
) -> f32 {
    debug_assert_eq!(n, N);
    let mut acc = [0.0f32; N];
    for (y, qr) in q.chunks_exact(N).take(N).enumerate() {
        let start = (y0 + y) * stride + x0;
        let (Some(row), Ok(qr)) = (
            img.get(start..start + N)
                .and_then(|r| <&[f32; N]>::try_from(r).ok()),
            <&[f32; N]>::try_from(qr),
        ) else {
            return f32::NAN;
        };
        for k in 0..N {
            acc[k] += row[k] * qr[k];
        }
    }
    acc.iter().sum()
}

/// Σ q·w over the n×n window of `img` (row stride `stride`) at (x0, y0):
/// sixteen f32 lanes (vectorised by the compiler; four independent chains
/// of additions per row), then eight, then a scalar tail, summed in a fixed
/// order.
fn dot_window(img: &[f32], stride: usize, x0: usize, y0: usize, q: &[f32], n: usize) -> f32 {
    let mut acc = [0.0f32; 16];
    let mut acc8 = [0.0f32; 8];
    let mut tail = 0.0f32;
    for y in 0..n {
        let row = &img[(y0 + y) * stride + x0..(y0 + y) * stride + x0 + n];
        let qr = &q[y * n..(y + 1) * n];
        let mut a = row.chunks_exact(16);
        let mut b = qr.chunks_exact(16);
        for (ra, rb) in (&mut a).zip(&mut b) {
            for k in 0..16 {
                acc[k] += ra[k] * rb[k];
            }
        }
        let mut a8 = a.remainder().chunks_exact(8);
        let mut b8 = b.remainder().chunks_exact(8);
        for (ra, rb) in (&mut a8).zip(&mut b8) {
            for k in 0..8 {
                acc8[k] += ra[k] * rb[k];
            }
        }
        for (x, y) in a8.remainder().iter().zip(b8.remainder()) {
            tail += x * y;
        }
    }
    acc.iter().sum::<f32>() + acc8.iter().sum::<f32>() + tail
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
            let c = &rec.hyp(&query, query.lattice.identity()).unwrap().coarse;
            for i in 0..base.checkpoints.len() {
                let (off, d) = rec.coarse.best(i, &c.0, c.1, c.2);
                let (off_n, d_n) = naive_stage1(base, i, &q);
                // AM² to f32 rounding of the dot products (AM itself is a
                // square root, steep near 0).
                assert!((d * d - d_n * d_n).abs() < 1e-5, "{d} vs naive {d_n}");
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
            let c = &rec.hyp(&query, query.lattice.identity()).unwrap().coarse;
            let (off, d) = rec.coarse.best(2, &c.0, c.1, c.2);
            assert_eq!(off, (dx, dy));
            assert!(d < 1e-3, "{d}");
            let rec2 = rec.recognize(&query);
            assert_eq!(rec2.candidates[0].index, 2);
            assert_eq!(rec2.candidates[0].offset_px, (dx, dy));
        }
    }
}
