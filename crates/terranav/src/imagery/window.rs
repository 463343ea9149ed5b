//! Windows of a structural image: the z-scored N×N crops that the reference
//! base stores and the localisation search compares with the query's
//! central working area (§3.5).

use super::raster::GrayImage;

/// Z-scores an N×N crop of `image` at top-left (x0, y0); `None` when flat.
pub fn window(image: &GrayImage, x0: usize, y0: usize, n: usize) -> Option<GrayImage> {
    window_channels(image, 1, x0, y0, n)
}

/// [`window`] of a structural image of `channels` channels stacked
/// vertically (each `image.height() / channels` rows): the N×N crop at
/// (x0, y0) of every channel, stacked (N × N·channels), z-scored over all
/// of them together; `None` when flat.
pub fn window_channels(
    image: &GrayImage,
    channels: usize,
    x0: usize,
    y0: usize,
    n: usize,
) -> Option<GrayImage> {
    let mut vals = crop_channels(image, channels, x0, y0, n);
    let (mean, var) = mean_and_variance(&vals);
    if flat(var) {
        return None;
    }
    let inv = 1.0 / var.sqrt();
    for v in &mut vals {
        *v = ((f64::from(*v) - mean) * inv) as f32;
    }
    GrayImage::new(n, channels.max(1) * n, vals).ok()
}

/// Whether [`window_channels`] of the same arguments is `None` (the crop is
/// flat), without z-scoring it.
pub fn window_is_flat(image: &GrayImage, channels: usize, x0: usize, y0: usize, n: usize) -> bool {
    flat(mean_and_variance(&crop_channels(image, channels, x0, y0, n)).1)
}

/// The N×N crop at (x0, y0) of every channel, stacked.
fn crop_channels(image: &GrayImage, channels: usize, x0: usize, y0: usize, n: usize) -> Vec<f32> {
    let w = image.width();
    let px = image.pixels();
    let side = image.height() / channels.max(1);
    let mut vals = Vec::with_capacity(channels.max(1) * n * n);
    for c in 0..channels.max(1) {
        for y in y0..y0 + n {
            let row = (c * side + y) * w;
            vals.extend_from_slice(&px[row + x0..row + x0 + n]);
        }
    }
    vals
}

/// Summed-area tables of v and v² (f64, zero border) of a `w`×`h` region
/// of an image: a rectangle's Σv and Σv² in four lookups each. The
/// search's windows and the metric fix's ZNCC take their statistics from
/// these.
pub(crate) struct SummedArea {
    /// Region width + 1.
    stride: usize,
    sat: Vec<f64>,
    sat2: Vec<f64>,
}

impl SummedArea {
    /// The tables of the `w`×`h` region of `px` (row stride `stride`) that
    /// starts at its first sample.
    pub(crate) fn new(px: &[f32], stride: usize, region: (usize, usize)) -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            #[allow(unsafe_code)]
            // SAFETY: the CPU has AVX2; the function itself is safe code.
            return unsafe { Self::new_avx2(px, stride, region) };
        }
        Self::new_of(px, stride, region)
    }

    /// [`SummedArea::new`] compiled for AVX2 (the same additions, so the
    /// same tables: tested).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn new_avx2(px: &[f32], stride: usize, region: (usize, usize)) -> Self {
        Self::new_of(px, stride, region)
    }

    #[inline(always)]
    fn new_of(px: &[f32], stride: usize, (w, h): (usize, usize)) -> Self {
        let st = w + 1;
        let (mut sat, mut sat2) = (vec![0.0f64; st * (h + 1)], vec![0.0f64; st * (h + 1)]);
        // Each row's running sums first, four rows at a time (eight
        // independent chains of additions instead of two), then the table
        // row above added to each: the same additions on the same values as
        // one pass of sat[y][x] = sat[y−1][x] + Σ_{x' ≤ x} v, so the same
        // tables bit for bit.
        let row = |y: usize| &px[y * stride..y * stride + w];
        let mut y = 0;
        while y + 4 <= h {
            let rows = [row(y), row(y + 1), row(y + 2), row(y + 3)];
            let (mut s, mut s2) = ([0.0f64; 4], [0.0f64; 4]);
            #[allow(clippy::needless_range_loop)] // x indexes the four rows
            for x in 0..w {
                for r in 0..4 {
                    let v = f64::from(rows[r][x]);
                    s[r] += v;
                    s2[r] += v * v;
                    let at = (y + r + 1) * st + x + 1;
                    sat[at] = s[r];
                    sat2[at] = s2[r];
                }
            }
            y += 4;
        }
        for y in y..h {
            let (mut s, mut s2) = (0.0f64, 0.0f64);
            for (x, &v) in row(y).iter().enumerate() {
                let v = f64::from(v);
                s += v;
                s2 += v * v;
                let at = (y + 1) * st + x + 1;
                sat[at] = s;
                sat2[at] = s2;
            }
        }
        for t in [&mut sat, &mut sat2] {
            for y in 1..=h {
                let (above, here) = t[(y - 1) * st..(y + 1) * st].split_at_mut(st);
                for (h, a) in here.iter_mut().zip(above.iter()) {
                    *h += *a;
                }
            }
        }
        SummedArea {
            stride: st,
            sat,
            sat2,
        }
    }

    /// (Σv, Σv²) of the `w`×`h` rectangle at (x, y) of the region.
    pub(crate) fn sums(&self, (x, y): (usize, usize), (w, h): (usize, usize)) -> (f64, f64) {
        let st = self.stride;
        let rect = |t: &[f64]| {
            t[(y + h) * st + x + w] - t[y * st + x + w] - t[(y + h) * st + x] + t[y * st + x]
        };
        (rect(&self.sat), rect(&self.sat2))
    }
}

/// The N×N windows of a stacked structural image (`channels` channels,
/// each `image.height() / channels` rows) whose top-left corners lie in a
/// `cols` × `rows` block from (x0, y0): each window's mean and variance over
/// all channels from summed-area tables (f64) of the region they cover,
/// and the window z-scored in one pass. The search's nine windows around a
/// guide offset overlap almost entirely; this reads each pixel of them
/// once for the statistics instead of twice per window. A window is the
/// [`window_channels`] of the same crop up to the rounding of its mean and
/// σ (`windows_are_window_channels` checks them).
pub struct Windows<'a> {
    image: &'a GrayImage,
    channels: usize,
    n: usize,
    corner: (usize, usize),
    stats: Stats,
}

/// Where [`Windows`] takes its windows' statistics from.
enum Stats {
    /// Each channel's tables of the region.
    Tables(Vec<SummedArea>),
    /// Given: per corner, row-major over `cols` of them, (mean, 1/σ), 1/σ
    /// 0 for a flat window.
    Given { cols: usize, z: Vec<(f64, f64)> },
}

impl<'a> Windows<'a> {
    /// [`Windows::new`] with each window's mean and 1/σ given (1/σ = 0:
    /// flat), row-major over the `cols` × `rows` corners (a pyramid level
    /// of the search keeps them for every offset); `None` as there, or when
    /// `z` has another length.
    pub fn with_stats(
        image: &'a GrayImage,
        channels: usize,
        (x0, y0): (usize, usize),
        (cols, rows): (usize, usize),
        n: usize,
        z: Vec<(f64, f64)>,
    ) -> Option<Self> {
        let channels = channels.max(1);
        if z.len() != cols * rows || !fits(image, channels, (x0, y0), (cols, rows), n) {
            return None;
        }
        Some(Windows {
            image,
            channels,
            n,
            corner: (x0, y0),
            stats: Stats::Given { cols, z },
        })
    }

    /// The windows of side `n` at corners (x0 + i, y0 + j), i < `cols`,
    /// j < `rows`; `None` when any of them leaves a channel's image.
    pub fn new(
        image: &'a GrayImage,
        channels: usize,
        (x0, y0): (usize, usize),
        (cols, rows): (usize, usize),
        n: usize,
    ) -> Option<Self> {
        let channels = channels.max(1);
        if !fits(image, channels, (x0, y0), (cols, rows), n) {
            return None;
        }
        let (w, side) = (image.width(), image.height() / channels);
        let region = (cols + n - 1, rows + n - 1);
        let tables = (0..channels)
            .map(|c| SummedArea::new(&image.pixels()[(c * side + y0) * w + x0..], w, region))
            .collect();
        Some(Windows {
            image,
            channels,
            n,
            corner: (x0, y0),
            stats: Stats::Tables(tables),
        })
    }

    /// The mean and 1/σ over every channel of the window at corner
    /// (x0 + i, y0 + j); `None` when it is flat.
    fn z(&self, i: usize, j: usize) -> Option<(f64, f64)> {
        match &self.stats {
            Stats::Given { cols, z } => {
                let (mean, inv) = z[j * cols + i];
                (inv != 0.0).then_some((mean, inv))
            }
            Stats::Tables(tables) => {
                let n = self.n;
                let (s, s2) = tables
                    .iter()
                    .map(|t| t.sums((i, j), (n, n)))
                    .fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
                let len = (self.channels * n * n) as f64;
                let mean = s / len;
                let var = (s2 / len - mean * mean).max(0.0);
                (!flat(var)).then(|| (mean, 1.0 / var.sqrt()))
            }
        }
    }

    /// Whether the window at (x0 + i, y0 + j) is flat (σ ≤ 1e-6).
    pub fn is_flat(&self, i: usize, j: usize) -> bool {
        self.z(i, j).is_none()
    }

    /// The window at (x0 + i, y0 + j), every channel's N×N crop stacked
    /// (N × N·channels) and z-scored over all of them; `None` when flat.
    pub fn window(&self, i: usize, j: usize) -> Option<GrayImage> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            #[allow(unsafe_code)]
            // SAFETY: the CPU has AVX2; the function itself is safe code.
            return unsafe { self.window_avx2(i, j) };
        }
        self.window_of(i, j)
    }

    /// [`Windows::window`] compiled for AVX2: the z-scoring eight values at
    /// a time, each by the same operations, so the same window (tested).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn window_avx2(&self, i: usize, j: usize) -> Option<GrayImage> {
        self.window_of(i, j)
    }

    #[inline(always)]
    fn window_of(&self, i: usize, j: usize) -> Option<GrayImage> {
        let (mean, inv) = self.z(i, j)?;
        // In f32, so it vectorises: each value to a relative 1e-7, plus one
        // offset common to the window from rounding the mean to f32
        // (≤ 6e-8·|μ|/σ, μ and σ of order 1 on a z-scored image).
        let (mean, inv) = (mean as f32, inv as f32);
        let (n, w) = (self.n, self.image.width());
        let side = self.image.height() / self.channels;
        let (x, y) = (self.corner.0 + i, self.corner.1 + j);
        let px = self.image.pixels();
        let mut vals = Vec::with_capacity(self.channels * n * n);
        for c in 0..self.channels {
            for row in y..y + n {
                let start = (c * side + row) * w + x;
                vals.extend(px[start..start + n].iter().map(|&v| (v - mean) * inv));
            }
        }
        GrayImage::new(n, self.channels * n, vals).ok()
    }
}

/// Whether windows of side `n` at the `cols` × `rows` corners from
/// (x0, y0) lie inside each channel of `image` (and there is one).
fn fits(
    image: &GrayImage,
    channels: usize,
    (x0, y0): (usize, usize),
    (cols, rows): (usize, usize),
    n: usize,
) -> bool {
    let (w, side) = (image.width(), image.height() / channels);
    n > 0 && cols > 0 && rows > 0 && x0 + cols + n - 1 <= w && y0 + rows + n - 1 <= side
}

/// A crop of variance `var` is flat: σ ≤ 1e-6 (or no samples).
fn flat(var: f64) -> bool {
    var.is_nan() || var.sqrt() <= 1e-6
}

/// The mean and the (population) variance of `v` in f64, two passes of
/// [`lane_sum`]; NaN for an empty slice.
#[inline(always)]
pub(crate) fn mean_and_variance(v: &[f32]) -> (f64, f64) {
    let len = v.len() as f64;
    let mean = lane_sum(v, f64::from) / len;
    let var = lane_sum(v, |x| (f64::from(x) - mean).powi(2)) / len;
    (mean, var)
}

/// The largest |v| of finite values (0 for an empty slice), from their
/// bits: a non-negative finite f32's bits order as its value, so it is an
/// integer maximum of `bits & 0x7fff_ffff`, in eight lanes (independent of
/// the order). On the x86-64 baseline (SSE2: no unsigned 32-bit maximum)
/// the compiler leaves that a scalar fold, so it is compiled for AVX2 where
/// the CPU has it.
pub(crate) fn max_abs_f32(v: &[f32]) -> f32 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[allow(unsafe_code)]
        // SAFETY: the CPU has AVX2; the function itself is safe code.
        return unsafe { max_abs_f32_avx2(v) };
    }
    max_abs_f32_of(v)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn max_abs_f32_avx2(v: &[f32]) -> f32 {
    max_abs_f32_of(v)
}

#[inline(always)]
fn max_abs_f32_of(v: &[f32]) -> f32 {
    let mut m = [0u32; 8];
    let mut c = v.chunks_exact(8);
    for x in c.by_ref() {
        for k in 0..8 {
            m[k] = m[k].max(x[k].to_bits() & 0x7fff_ffff);
        }
    }
    let tail = c
        .remainder()
        .iter()
        .fold(0, |a, x| a.max(x.to_bits() & 0x7fff_ffff));
    f32::from_bits(m.iter().fold(tail, |a, &b| a.max(b)))
}

/// Σ f(v_i) in f64 over four lanes (independent chains of additions: a
/// frame z-scores hundreds of windows of 3N², and one chain would wait on
/// every addition), the lanes added pairwise, then the tail.
#[inline(always)]
pub(crate) fn lane_sum(v: &[f32], f: impl Fn(f32) -> f64) -> f64 {
    let mut acc = [0.0f64; 4];
    let mut c = v.chunks_exact(4);
    for x in c.by_ref() {
        for k in 0..4 {
            acc[k] += f(x[k]);
        }
    }
    let tail: f64 = c.remainder().iter().map(|&x| f(x)).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_window_is_the_z_scored_crop_and_a_flat_one_is_none() {
        let image = GrayImage::new(5, 4, (0..20).map(|i| (i * i % 7) as f32).collect()).unwrap();
        let w = window(&image, 1, 1, 3).unwrap();
        assert_eq!((w.width(), w.height()), (3, 3));
        let crop: Vec<f64> = (1..4)
            .flat_map(|y| (1..4).map(move |x| (x, y)))
            .map(|(x, y)| f64::from(image.get(x, y)))
            .collect();
        let mean = crop.iter().sum::<f64>() / 9.0;
        let std = (crop.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 9.0).sqrt();
        for (got, v) in w.pixels().iter().zip(&crop) {
            assert!(
                (f64::from(*got) - (v - mean) / std).abs() < 1e-6,
                "{got} vs {v}"
            );
        }
        let flat = GrayImage::new(4, 4, vec![0.5; 16]).unwrap();
        assert_eq!(window(&flat, 0, 0, 4), None);
        // window_is_flat says so without z-scoring, for one channel and for
        // three stacked (one textured channel is enough for both).
        assert!(window_is_flat(&flat, 1, 0, 0, 4));
        assert!(!window_is_flat(&image, 1, 1, 1, 3));
        let mut three = vec![0.5f32; 4 * 12];
        assert!(window_is_flat(
            &GrayImage::new(4, 12, three.clone()).unwrap(),
            3,
            0,
            0,
            4
        ));
        three[4 * 9 + 1] = 0.7;
        let three = GrayImage::new(4, 12, three).unwrap();
        assert!(!window_is_flat(&three, 3, 0, 0, 4));
        assert!(window_channels(&three, 3, 0, 0, 4).is_some());
    }

    #[test]
    fn windows_are_window_channels() {
        // One and three stacked channels; every corner of a 3×3 block, and
        // a block touching the image's far edge.
        let px = |i: usize| ((i * 7919 % 257) as f32 / 64.0 - 1.5).sin() * 2.0 + 0.3;
        let one = GrayImage::new(12, 12, (0..144).map(px).collect()).unwrap();
        let three = GrayImage::new(12, 36, (0..432).map(px).collect()).unwrap();
        for (image, channels) in [(&one, 1), (&three, 3)] {
            for corner in [(0, 0), (2, 1), (5, 5)] {
                let ws = Windows::new(image, channels, corner, (3, 3), 5).unwrap();
                for j in 0..3 {
                    for i in 0..3 {
                        let want = window_channels(image, channels, corner.0 + i, corner.1 + j, 5)
                            .unwrap();
                        let got = ws.window(i, j).unwrap();
                        // The dispatched build (AVX2 where the CPU has it)
                        // is the portable one bit for bit.
                        let portable = ws.window_of(i, j).unwrap();
                        assert!(
                            got.pixels()
                                .iter()
                                .zip(portable.pixels())
                                .all(|(a, b)| a.to_bits() == b.to_bits())
                        );
                        assert_eq!((got.width(), got.height()), (want.width(), want.height()));
                        for (a, b) in got.pixels().iter().zip(want.pixels()) {
                            assert!((a - b).abs() <= 1e-6, "{channels} {corner:?} {i} {j}");
                        }
                        assert!(!ws.is_flat(i, j));
                    }
                }
            }
            // Past the edge: refused.
            assert!(Windows::new(image, channels, (6, 5), (3, 3), 5).is_none());
            assert!(Windows::new(image, channels, (5, 6), (3, 3), 5).is_none());
        }
        // Given statistics are used as given.
        let ws = Windows::with_stats(&three, 3, (2, 1), (2, 1), 5, vec![(0.5, 0.5), (0.0, 0.0)])
            .unwrap();
        let want: Vec<f32> = (0..3)
            .flat_map(|c| (1..6).flat_map(move |y| (2..7).map(move |x| (c, x, y))))
            .map(|(c, x, y)| (three.get(x, c * 12 + y) - 0.5) / 2.0)
            .collect();
        for (a, b) in ws.window(0, 0).unwrap().pixels().iter().zip(&want) {
            assert!((a - b).abs() <= 1e-6);
        }
        assert!(ws.is_flat(1, 0) && ws.window(1, 0).is_none());
        assert!(Windows::with_stats(&three, 3, (2, 1), (2, 1), 5, vec![(0.0, 1.0)]).is_none());
        assert!(Windows::with_stats(&three, 3, (7, 1), (2, 1), 5, vec![(0.0, 1.0); 2]).is_none());
        // A flat window is flat, and has no z-scored window.
        let mut v = vec![0.5f32; 144];
        v[143] = 2.0;
        let image = GrayImage::new(12, 12, v).unwrap();
        let ws = Windows::new(&image, 1, (0, 0), (3, 3), 5).unwrap();
        assert!(ws.is_flat(0, 0) && ws.window(0, 0).is_none());
        let ws = Windows::new(&image, 1, (7, 7), (1, 1), 5).unwrap();
        assert!(!ws.is_flat(0, 0) && ws.window(0, 0).is_some());
    }

    #[test]
    fn summed_area_tables_are_the_one_pass_tables_bit_for_bit() {
        // The one pass the rows-first construction replaces: row y's table
        // entry is the entry above plus the row's running sum.
        let one_pass = |px: &[f32], stride: usize, (w, h): (usize, usize)| {
            let st = w + 1;
            let (mut sat, mut sat2) = (vec![0.0f64; st * (h + 1)], vec![0.0f64; st * (h + 1)]);
            for y in 0..h {
                let (mut s, mut s2) = (0.0f64, 0.0f64);
                for x in 0..w {
                    let v = f64::from(px[y * stride + x]);
                    s += v;
                    s2 += v * v;
                    let at = (y + 1) * st + x + 1;
                    sat[at] = sat[at - st] + s;
                    sat2[at] = sat2[at - st] + s2;
                }
            }
            (sat, sat2)
        };
        let bits = |t: &[f64]| t.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        let stride = 41;
        let px: Vec<f32> = (0..stride * 40)
            .map(|i| ((i * 7919 % 263) as f32 - 131.0) / 17.0)
            .collect();
        for (w, h) in [(0, 0), (1, 1), (3, 2), (5, 4), (7, 5), (34, 34), (40, 39)] {
            let (sat, sat2) = one_pass(&px[3..], stride, (w, h));
            // The dispatched build (AVX2 where the CPU has it) and the
            // portable one.
            for t in [
                SummedArea::new(&px[3..], stride, (w, h)),
                SummedArea::new_of(&px[3..], stride, (w, h)),
            ] {
                assert_eq!(bits(&t.sat), bits(&sat), "{w}×{h}");
                assert_eq!(bits(&t.sat2), bits(&sat2), "{w}×{h}");
            }
        }
    }

    #[test]
    fn max_abs_f32_is_the_largest_magnitude() {
        for len in [0usize, 1, 7, 8, 9, 100, 3072] {
            let v: Vec<f32> = (0..len)
                .map(|i| {
                    ((i * 7919 % 263) as f32 - 131.0) / 17.0 * if i % 3 == 0 { -1.0 } else { 1.0 }
                })
                .collect();
            let want = v.iter().fold(0.0f32, |a, x| a.max(x.abs()));
            assert_eq!(max_abs_f32(&v).to_bits(), want.to_bits(), "{len}");
            assert_eq!(max_abs_f32_of(&v).to_bits(), want.to_bits(), "{len}");
        }
        assert_eq!(max_abs_f32(&[-0.0, -3.5, 2.0]), 3.5);
    }

    #[test]
    fn mean_and_variance_are_the_naive_ones() {
        for len in [1usize, 3, 4, 9, 3072] {
            let v: Vec<f32> = (0..len)
                .map(|i| ((i * 37 % 101) as f32 - 40.0) * 0.3)
                .collect();
            let n = len as f64;
            let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
            let var = v
                .iter()
                .map(|&x| (f64::from(x) - mean).powi(2))
                .sum::<f64>()
                / n;
            let (m, s2) = mean_and_variance(&v);
            assert!(
                (m - mean).abs() < 1e-12 && (s2 - var).abs() < 1e-10,
                "{len}"
            );
        }
        assert!(mean_and_variance(&[]).0.is_nan());
    }
}
