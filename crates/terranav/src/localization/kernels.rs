//! The f32 window dot products of the coarse levels (the guide's
//! full-resolution AM, [`super::coarse`]) and of the metric fix's ZNCC
//! ([`super::refine`]): Σ q·w over windows of a stacked image, row by row
//! or a window at a time, in portable builds and AVX2 copies that add the
//! same products in the same order (bit for bit the same sums, tested).

/// The row kernel for window side `nc`: fixed-size for 8, 16 and 32, AVX2
/// builds where the CPU has AVX2.
pub(super) fn row_kernel(nc: usize) -> RowFn {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        return match nc {
            32 => avx2::dot_row_fixed::<32>,
            16 => avx2::dot_row_fixed::<16>,
            8 => avx2::dot_row_fixed::<8>,
            _ => avx2::dot_row,
        };
    }
    match nc {
        32 => dot_row_fixed::<32>,
        16 => dot_row_fixed::<16>,
        8 => dot_row_fixed::<8>,
        _ => dot_row,
    }
}

/// Σ a·b in f64 of two rows of one length: four lanes, added pairwise,
/// then the tail.
#[inline(always)]
fn dot_f64(a: &[f32], b: &[f32]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (ac, bc) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ac
        .remainder()
        .iter()
        .zip(bc.remainder())
        .map(|(&x, &y)| f64::from(x) * f64::from(y))
        .sum();
    for (x, y) in ac.zip(bc) {
        for k in 0..4 {
            acc[k] += f64::from(x[k]) * f64::from(y[k]);
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// Σ q·w in f64 of the `nc`×`nc` window at (ox, oy) of each of the
/// `channels` stacked `mc`×`mc` channels of `img` with the stacked query
/// `q`: [`dot_f64`] row by row, the rows added in order; NaN where the
/// window or the query runs past its slice.
#[inline(always)]
fn window_dot_f64(
    img: &[f32],
    mc: usize,
    (ox, oy): (usize, usize),
    q: &[f32],
    (nc, channels): (usize, usize),
) -> f64 {
    let mut d = 0.0f64;
    for c in 0..channels {
        for y in 0..nc {
            let start = (c * mc + oy + y) * mc + ox;
            let (Some(row), Some(qr)) = (
                img.get(start..start + nc),
                q.get((c * nc + y) * nc..(c * nc + y + 1) * nc),
            ) else {
                return f64::NAN;
            };
            d += dot_f64(row, qr);
        }
    }
    d
}

/// A [`window_dot_f64`] kernel.
pub(super) type WindowDotF64 = fn(&[f32], usize, (usize, usize), &[f32], (usize, usize)) -> f64;

/// [`window_dot_f64`], compiled for AVX2 where the CPU has it (the same
/// sums): one call a window, its rows' loop inside the AVX2 build.
pub(super) fn window_dot_f64_kernel() -> WindowDotF64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        return avx2::window_dot_f64;
    }
    window_dot_f64
}

/// A row of window dot products: (image, stride, y0, query, n, out) →
/// `out[x0]` = Σ q·w of the n×n window at (x0, y0), for x0 in 0..out.len().
pub(super) type RowFn = fn(&[f32], usize, usize, &[f32], usize, &mut [f32]);

/// [`RowFn`] for a window side known at compile time: four neighbouring
/// windows at a time share each query row's loads and run 4·N independent
/// accumulator lanes (one window's N lanes wait on their own additions);
/// each window's lanes add the same products in the same order as
/// [`dot_window_fixed`], so every sum is bit for bit its sum (tested).
#[inline(always)]
fn dot_row_fixed<const N: usize>(
    img: &[f32],
    stride: usize,
    y0: usize,
    q: &[f32],
    n: usize,
    out: &mut [f32],
) {
    debug_assert_eq!(n, N);
    let count = out.len();
    let mut x0 = 0;
    while x0 + 4 <= count {
        let mut acc = [[0.0f32; N]; 4];
        for (y, qr) in q.chunks_exact(N).take(N).enumerate() {
            let start = (y0 + y) * stride + x0;
            let (Some(row), Ok(qr)) = (img.get(start..start + N + 3), <&[f32; N]>::try_from(qr))
            else {
                out.fill(f32::NAN);
                return;
            };
            for (j, a) in acc.iter_mut().enumerate() {
                let Ok(r) = <&[f32; N]>::try_from(&row[j..j + N]) else {
                    continue;
                };
                for k in 0..N {
                    a[k] += r[k] * qr[k];
                }
            }
        }
        for (j, a) in acc.iter().enumerate() {
            out[x0 + j] = a.iter().sum();
        }
        x0 += 4;
    }
    for (x, o) in out.iter_mut().enumerate().skip(x0) {
        *o = dot_window_fixed::<N>(img, stride, x, y0, q, n);
    }
}

/// [`RowFn`] for any window side: [`dot_window`] at each offset.
#[inline(always)]
fn dot_row(img: &[f32], stride: usize, y0: usize, q: &[f32], n: usize, out: &mut [f32]) {
    for (x, o) in out.iter_mut().enumerate() {
        *o = dot_window(img, stride, x, y0, q, n);
    }
}

/// [`dot_window`] for a window side known at compile time (`n` = N): the
/// rows are fixed-size arrays, so the loops unroll without per-row
/// iterator bookkeeping; N accumulator lanes.
#[inline(always)]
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
#[inline(always)]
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

/// The same kernels compiled for AVX2 (twice the lanes of the baseline
/// x86-64 SSE2 per instruction; the guide's full-resolution AM and the
/// metric fix's ZNCC). No FMA: every lane performs the same multiplications and
/// additions in the same order as the baseline kernels, so the sums are
/// bit for bit the same (tested below).
#[cfg(target_arch = "x86_64")]
mod avx2 {
    #[target_feature(enable = "avx2")]
    fn row_fixed<const N: usize>(
        img: &[f32],
        stride: usize,
        y0: usize,
        q: &[f32],
        n: usize,
        out: &mut [f32],
    ) {
        super::dot_row_fixed::<N>(img, stride, y0, q, n, out);
    }

    #[target_feature(enable = "avx2")]
    fn row_any(img: &[f32], stride: usize, y0: usize, q: &[f32], n: usize, out: &mut [f32]) {
        super::dot_row(img, stride, y0, q, n, out);
    }

    /// [`super::dot_row_fixed`] on AVX2; only handed out by
    /// [`super::row_kernel`] after `is_x86_feature_detected!("avx2")`.
    pub(super) fn dot_row_fixed<const N: usize>(
        img: &[f32],
        stride: usize,
        y0: usize,
        q: &[f32],
        n: usize,
        out: &mut [f32],
    ) {
        #[allow(unsafe_code)]
        // SAFETY: this function is only selected where the CPU reports
        // AVX2 (`row_kernel`); the kernel itself is safe code.
        unsafe {
            row_fixed::<N>(img, stride, y0, q, n, out);
        }
    }

    #[target_feature(enable = "avx2")]
    fn window_dot_f64_any(
        img: &[f32],
        mc: usize,
        corner: (usize, usize),
        q: &[f32],
        size: (usize, usize),
    ) -> f64 {
        super::window_dot_f64(img, mc, corner, q, size)
    }

    /// [`super::window_dot_f64`] on AVX2; only handed out by
    /// [`super::window_dot_f64_kernel`] after
    /// `is_x86_feature_detected!("avx2")`.
    pub(super) fn window_dot_f64(
        img: &[f32],
        mc: usize,
        corner: (usize, usize),
        q: &[f32],
        size: (usize, usize),
    ) -> f64 {
        #[allow(unsafe_code)]
        // SAFETY: as for `dot_row_fixed`.
        unsafe {
            window_dot_f64_any(img, mc, corner, q, size)
        }
    }

    /// [`super::dot_row`] on AVX2, selected as above.
    pub(super) fn dot_row(
        img: &[f32],
        stride: usize,
        y0: usize,
        q: &[f32],
        n: usize,
        out: &mut [f32],
    ) {
        #[allow(unsafe_code)]
        // SAFETY: as for `dot_row_fixed`.
        unsafe {
            row_any(img, stride, y0, q, n, out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_f64_window_dot_gives_the_baseline_sums_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        // Windows of 1..130 px rows (tails of 0..3 past the lanes), one to
        // three channels, at corners inside a larger image.
        for (nc, channels) in [
            (1usize, 1usize),
            (3, 2),
            (4, 1),
            (31, 3),
            (32, 3),
            (96, 1),
            (130, 1),
        ] {
            let mc = nc + 5;
            let img: Vec<f32> = (0..channels * mc * mc)
                .map(|i| ((i * 7919 % 257) as f32 - 128.0) / 37.0)
                .collect();
            let q: Vec<f32> = (0..channels * nc * nc)
                .map(|i| ((i * 104729 % 211) as f32 - 99.0) / 13.0)
                .collect();
            for corner in [(0, 0), (5, 0), (2, 3), (5, 5)] {
                let naive: f64 = (0..channels)
                    .flat_map(|c| (0..nc).flat_map(move |y| (0..nc).map(move |x| (c, y, x))))
                    .map(|(c, y, x)| {
                        f64::from(img[(c * mc + corner.1 + y) * mc + corner.0 + x])
                            * f64::from(q[(c * nc + y) * nc + x])
                    })
                    .sum();
                let base = window_dot_f64(&img, mc, corner, &q, (nc, channels));
                let fast = avx2::window_dot_f64(&img, mc, corner, &q, (nc, channels));
                assert_eq!(base.to_bits(), fast.to_bits(), "{nc} {channels} {corner:?}");
                assert!(
                    (base - naive).abs() <= 1e-12 * naive.abs().max(1.0),
                    "{nc} {channels} {corner:?}"
                );
            }
            // Past the image's end: NaN, not a panic.
            let past = window_dot_f64(&img, mc, (6, 5), &q, (nc, channels));
            assert!(past.is_nan(), "{nc} {channels}");
        }
    }

    #[test]
    fn the_avx2_row_kernels_give_the_baseline_kernels_sums_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        type Single = fn(&[f32], usize, usize, usize, &[f32], usize) -> f32;
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let img: Vec<f32> = (0..60 * 60).map(|_| rng.random_range(-3.0..3.0)).collect();
        for n in [8usize, 16, 20, 32] {
            let q: Vec<f32> = (0..n * n).map(|_| rng.random_range(-3.0..3.0)).collect();
            let (single, rows): (Single, [RowFn; 2]) = match n {
                8 => (
                    dot_window_fixed::<8>,
                    [dot_row_fixed::<8>, avx2::dot_row_fixed::<8>],
                ),
                16 => (
                    dot_window_fixed::<16>,
                    [dot_row_fixed::<16>, avx2::dot_row_fixed::<16>],
                ),
                32 => (
                    dot_window_fixed::<32>,
                    [dot_row_fixed::<32>, avx2::dot_row_fixed::<32>],
                ),
                _ => (dot_window, [dot_row, avx2::dot_row]),
            };
            for (x0, y0) in [(0, 0), (3, 7), (60 - n, 60 - n)] {
                let want = single(&img, 60, x0, y0, &q, n);
                // The kernels compute the dot product at all.
                let naive: f64 = (0..n * n)
                    .map(|k| f64::from(img[(y0 + k / n) * 60 + x0 + k % n]) * f64::from(q[k]))
                    .sum();
                assert!((f64::from(want) - naive).abs() < 1e-3, "{want} vs {naive}");
                // Rows of offsets from x0 (4 at a time and the remainder;
                // one offset, as the metric fix's ZNCC reads them), baseline
                // and AVX2, against single windows.
                let count = (60 - n - x0).min(11);
                for row in rows {
                    for len in [count, 1] {
                        let mut out = vec![0.0f32; len];
                        row(&img[x0..], 60, y0, &q, n, &mut out);
                        for (x, o) in out.iter().enumerate() {
                            let w = single(&img, 60, x0 + x, y0, &q, n);
                            assert_eq!(o.to_bits(), w.to_bits(), "n {n} at ({}, {y0})", x0 + x);
                        }
                    }
                }
            }
        }
    }
}
