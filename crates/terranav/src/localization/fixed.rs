//! 16-bit fixed point for the scanned levels of stages 0 and 1 (module
//! docs of [`crate::localization`]): each checkpoint's level image and each
//! query window are rounded to integers at a scale, and Σ q·w at every
//! offset is an exact integer sum of i16 × i16 products.
//!
//! Integer sums do not depend on their order, so every kernel (the scalar
//! one, the AVX2 one, whatever a compiler makes of either) gives the same
//! value on every CPU (tested); the scales keep every partial sum inside
//! i32 (Cauchy–Schwarz, below). Against the f32 sums of before, the price
//! is the rounding of the values to 1/scale (scales of several hundred:
//! AM² moves by about 1e-4 at most), for about three times the speed of the
//! f32 kernel: AVX2 multiplies sixteen i16 pairs and adds them pairwise in
//! one instruction, from half the bytes loaded.

/// A bound of every |partial sum| of the kernels: half of i32's range, so
/// the rounding of the values (each within ½ of scale · v) has room.
const LIMIT: f64 = (1u64 << 30) as f64;

/// The largest magnitude of a rounded value.
const MAX_I16: f64 = i16::MAX as f64;

/// The scale of a level's images: at most `MAX_I16 / max|v|` (no value
/// clips) and at most √(LIMIT / (√len · ‖w‖max)), so that a query of norm
/// √len at [`query_scale`] keeps every Σ q·w within [`LIMIT`]. `max_abs`
/// is the largest |v| of the level's images, `max_norm` the largest norm
/// ‖w‖ of a window of it, `len` a window's samples (every channel). 1 for
/// a flat level.
pub(super) fn level_scale(max_abs: f64, max_norm: f64, len: usize) -> f64 {
    if !(max_abs > 0.0 && max_norm > 0.0 && max_abs.is_finite() && max_norm.is_finite()) {
        return 1.0;
    }
    let q_norm = (len as f64).sqrt();
    (MAX_I16 / max_abs).min((LIMIT / (q_norm * max_norm)).sqrt())
}

/// The scale of a query window `q` (z-scored, Σq² = `sq`) on a level of
/// scale `level_scale` and window norm `max_norm`: at most
/// `MAX_I16 / max|q|` and at most LIMIT / (‖q‖ · ‖w‖max · level_scale)
/// (Cauchy–Schwarz: |Σ q·w| ≤ ‖q‖ ‖w‖, for every subset of the products
/// that a kernel's lane adds). 1 for a flat query.
pub(super) fn query_scale(q: &[f32], sq: f64, level_scale: f64, max_norm: f64) -> f64 {
    // max|q| from the bits (the values are finite).
    let max_abs = f64::from(crate::imagery::max_abs_f32(q));
    if !(max_abs > 0.0 && max_abs.is_finite() && sq.is_finite()) {
        return 1.0;
    }
    let bound = sq.max(0.0).sqrt() * max_norm.max(f64::MIN_POSITIVE) * level_scale;
    (MAX_I16 / max_abs).min(LIMIT / bound)
}

/// `v` at `scale`, clamped to ±i16::MAX and rounded to the nearest
/// integer (ties to even): in f32, by adding 1.5·2²³, whose sum's low
/// mantissa bits are the rounded value — bit operations that vectorise on
/// every x86-64 (a rounding instruction needs SSE4.1, and a saturating
/// conversion is scalar code).
pub(super) fn quantize(v: &[f32], scale: f64) -> Vec<i16> {
    let mut out = vec![0i16; v.len()];
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        avx2::quantize_into(v, scale as f32, &mut out);
        return out;
    }
    quantize_into(v, scale as f32, &mut out);
    out
}

/// [`quantize`] into `out` (of `v`'s length).
#[inline(always)]
fn quantize_into(v: &[f32], s: f32, out: &mut [i16]) {
    const MAGIC: f32 = 12_582_912.0; // 1.5·2²³, bits 0x4B40_0000
    let max = MAX_I16 as f32;
    for (o, &x) in out.iter_mut().zip(v) {
        let y = (x * s).clamp(-max, max);
        *o = ((y + MAGIC).to_bits() as i32 - 0x4B40_0000) as i16;
    }
}

/// Every offset's Σ q·w over every channel, in fixed point: (image,
/// side mc, query, n, channels, span, out) → out[oy·span + ox] = Σ over the
/// channels c of Σ q_c·w of the n×n window at (ox, oy) of channel c (the
/// image stacks the channels, mc × mc each, row stride mc; the query n×n
/// each), for ox, oy in 0..span. All zeros when the image or the query is
/// too small for that (never for the levels, whose images hold every
/// searched window).
pub(super) type BlockI16 = fn(&[i16], usize, &[i16], usize, usize, usize, &mut [i32]);

/// The window sides the AVX2 kernels are compiled for: the levels of
/// N = 16, 32 and 64 (f = 4, 2, 1).
const AVX2_SIDES: [usize; 4] = [8, 16, 32, 64];

/// The block kernel for window side `n`: AVX2 where the CPU has it and n
/// is one of [`AVX2_SIDES`], else the scalar one (the same integers).
pub(super) fn block_kernel(n: usize) -> BlockI16 {
    #[cfg(target_arch = "x86_64")]
    if AVX2_SIDES.contains(&n) && std::arch::is_x86_feature_detected!("avx2") {
        return avx2::dot_block;
    }
    let _ = n;
    dot_block
}

/// One window's Σ q·w over every channel, in fixed point: (image, side
/// mc, (ox, oy), query, n, channels) → the sum for the n×n windows at
/// (ox, oy) of every channel ([`BlockI16`]'s out[oy·span + ox]); 0 when the
/// window leaves the image or the query is too small.
pub(super) type WindowI16 = fn(&[i16], usize, (usize, usize), &[i16], usize, usize) -> i32;

/// The window kernel for side `n`, as [`block_kernel`].
pub(super) fn window_kernel(n: usize) -> WindowI16 {
    #[cfg(target_arch = "x86_64")]
    if AVX2_SIDES.contains(&n) && std::arch::is_x86_feature_detected!("avx2") {
        return avx2::dot_window;
    }
    let _ = n;
    dot_window
}

/// Whether the window at (ox, oy) lies in the image and the query holds
/// n² values per channel.
fn window_fits(
    img: &[i16],
    mc: usize,
    (ox, oy): (usize, usize),
    q: &[i16],
    n: usize,
    channels: usize,
) -> bool {
    n > 0
        && ox + n <= mc
        && oy + n <= mc
        && img.len() >= channels * mc * mc
        && q.len() >= channels * n * n
}

/// [`WindowI16`], scalar.
fn dot_window(
    img: &[i16],
    mc: usize,
    (ox, oy): (usize, usize),
    q: &[i16],
    n: usize,
    channels: usize,
) -> i32 {
    if !window_fits(img, mc, (ox, oy), q, n, channels) {
        return 0;
    }
    let mut s = 0i32;
    for c in 0..channels {
        for y in 0..n {
            let at = (c * mc + oy + y) * mc + ox;
            let qr = &q[(c * n + y) * n..(c * n + y + 1) * n];
            for (&a, &b) in img[at..at + n].iter().zip(qr) {
                s = s.wrapping_add(i32::from(a) * i32::from(b));
            }
        }
    }
    s
}

/// Whether the image (side `mc`, `channels` stacked) holds every n×n
/// window of the span² offsets, the query n² values per channel, and `out`
/// span² sums.
fn fits(
    img: &[i16],
    mc: usize,
    q: &[i16],
    n: usize,
    channels: usize,
    span: usize,
    out: &[i32],
) -> bool {
    n > 0
        && span > 0
        && span - 1 + n <= mc
        && img.len() >= channels * mc * mc
        && q.len() >= channels * n * n
        && out.len() == span * span
}

/// [`BlockI16`], scalar: i32 products summed with wrapping additions (the
/// scales keep them from wrapping; no overflow check on user data).
fn dot_block(
    img: &[i16],
    mc: usize,
    q: &[i16],
    n: usize,
    channels: usize,
    span: usize,
    out: &mut [i32],
) {
    if !fits(img, mc, q, n, channels, span, out) {
        out.fill(0);
        return;
    }
    for oy in 0..span {
        for ox in 0..span {
            out[oy * span + ox] = dot_window(img, mc, (ox, oy), q, n, channels);
        }
    }
}

/// The same sums with AVX2 (`vpmaddwd`: sixteen i16 products added
/// pairwise into eight i32 lanes): four neighbouring offsets at a time
/// share each query load, every channel adds into the same lanes, and the
/// four offsets' lanes are reduced together.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    #![allow(unsafe_code)]
    use std::arch::x86_64::{
        __m128i, __m256i, _mm_add_epi32, _mm_cvtsi128_si32, _mm_loadu_si128, _mm_shuffle_epi32,
        _mm_storeu_si128, _mm256_add_epi32, _mm256_castsi256_si128, _mm256_extracti128_si256,
        _mm256_hadd_epi32, _mm256_loadu_si256, _mm256_madd_epi16, _mm256_set_m128i,
        _mm256_setzero_si256,
    };

    /// [`super::dot_block`] on AVX2; only handed out by
    /// [`super::block_kernel`] after `is_x86_feature_detected!("avx2")`.
    pub(super) fn dot_block(
        img: &[i16],
        mc: usize,
        q: &[i16],
        n: usize,
        channels: usize,
        span: usize,
        out: &mut [i32],
    ) {
        if !super::fits(img, mc, q, n, channels, span, out) {
            out.fill(0);
            return;
        }
        // SAFETY: the CPU has AVX2 (block_kernel checked it); `fits`
        // checked that every window and query row read below lies inside
        // `img` and `q`.
        unsafe {
            match n {
                8 => block::<8>(img, mc, q, channels, span, out),
                16 => block::<16>(img, mc, q, channels, span, out),
                32 => block::<32>(img, mc, q, channels, span, out),
                64 => block::<64>(img, mc, q, channels, span, out),
                _ => super::dot_block(img, mc, q, n, channels, span, out),
            }
        }
    }

    #[target_feature(enable = "avx2")]
    fn quantize_avx2(v: &[f32], s: f32, out: &mut [i16]) {
        super::quantize_into(v, s, out);
    }

    /// [`super::quantize_into`] compiled for AVX2 (the same values);
    /// called after `is_x86_feature_detected!("avx2")`.
    pub(super) fn quantize_into(v: &[f32], s: f32, out: &mut [i16]) {
        // SAFETY: the CPU has AVX2 (checked by the caller, `quantize`);
        // the function itself is safe code.
        unsafe { quantize_avx2(v, s, out) }
    }

    /// [`super::dot_window`] on AVX2; only handed out by
    /// [`super::window_kernel`] after `is_x86_feature_detected!("avx2")`.
    pub(super) fn dot_window(
        img: &[i16],
        mc: usize,
        at: (usize, usize),
        q: &[i16],
        n: usize,
        channels: usize,
    ) -> i32 {
        if !super::window_fits(img, mc, at, q, n, channels) {
            return 0;
        }
        let ptrs = (img.as_ptr(), q.as_ptr());
        // SAFETY: AVX2 (window_kernel checked it); `window_fits` checked
        // the window and the query.
        unsafe {
            match n {
                8 => single::<8>(ptrs, mc, channels, at),
                16 => single::<16>(ptrs, mc, channels, at),
                32 => single::<32>(ptrs, mc, channels, at),
                64 => single::<64>(ptrs, mc, channels, at),
                _ => super::dot_window(img, mc, at, q, n, channels),
            }
        }
    }

    /// The eight lanes' sum.
    #[target_feature(enable = "avx2")]
    fn hsum(v: __m256i) -> i32 {
        let s: __m128i = _mm_add_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256::<1>(v));
        let s = _mm_add_epi32(s, _mm_shuffle_epi32::<0b01_00_11_10>(s));
        let s = _mm_add_epi32(s, _mm_shuffle_epi32::<0b10_11_00_01>(s));
        _mm_cvtsi128_si32(s)
    }

    /// The four sums of four vectors' lanes, in order.
    #[target_feature(enable = "avx2")]
    fn hsum4(a: &[__m256i; 4]) -> __m128i {
        let t = _mm256_hadd_epi32(_mm256_hadd_epi32(a[0], a[1]), _mm256_hadd_epi32(a[2], a[3]));
        _mm_add_epi32(_mm256_castsi256_si128(t), _mm256_extracti128_si256::<1>(t))
    }

    /// The 16 samples of a window's row piece at `at` (N ≥ 16, from column
    /// k), or rows `at` and `at + mc` side by side (N = 8).
    ///
    /// # Safety
    /// AVX2; those samples inside the image.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn piece<const N: usize>(ip: *const i16, at: usize, mc: usize) -> __m256i {
        // SAFETY: as the function's.
        unsafe {
            if N == 8 {
                _mm256_set_m128i(
                    _mm_loadu_si128(ip.add(at + mc).cast()),
                    _mm_loadu_si128(ip.add(at).cast()),
                )
            } else {
                _mm256_loadu_si256(ip.add(at).cast())
            }
        }
    }

    /// Steps over a channel's window: rows of 16 samples (N ≥ 16) or pairs
    /// of rows (N = 8), as (image offset, query offset) of step (y, k).
    #[inline(always)]
    fn step<const N: usize>(mc: usize, y: usize, k: usize) -> (usize, usize) {
        if N == 8 {
            (2 * y * mc, 16 * y)
        } else {
            (y * mc + 16 * k, y * N + 16 * k)
        }
    }

    /// The steps' counts (rows, pieces per row) of [`step`].
    const fn steps<const N: usize>() -> (usize, usize) {
        if N == 8 { (4, 1) } else { (N, N / 16) }
    }

    /// The sum at one offset (ox, oy) over every channel.
    ///
    /// # Safety
    /// AVX2 and `fits` with n = N, (ox, oy) within the span.
    #[target_feature(enable = "avx2")]
    unsafe fn single<const N: usize>(
        (ip, qp): (*const i16, *const i16),
        mc: usize,
        channels: usize,
        (ox, oy): (usize, usize),
    ) -> i32 {
        let (rows, pieces) = steps::<N>();
        let mut a = _mm256_setzero_si256();
        for c in 0..channels {
            let (ic, qc) = ((c * mc + oy) * mc + ox, c * N * N);
            for y in 0..rows {
                for k in 0..pieces {
                    let (di, dq) = step::<N>(mc, y, k);
                    // SAFETY: inside the window at (ox, oy) and the query
                    // (`fits`).
                    unsafe {
                        let qv = _mm256_loadu_si256(qp.add(qc + dq).cast());
                        let w = piece::<N>(ip, ic + di, mc);
                        a = _mm256_add_epi32(a, _mm256_madd_epi16(w, qv));
                    }
                }
            }
        }
        hsum(a)
    }

    /// # Safety
    /// AVX2 and `fits` with n = N (8 or a multiple of 16).
    #[target_feature(enable = "avx2")]
    unsafe fn block<const N: usize>(
        img: &[i16],
        mc: usize,
        q: &[i16],
        channels: usize,
        span: usize,
        out: &mut [i32],
    ) {
        let ptrs = (img.as_ptr(), q.as_ptr());
        let (ip, qp) = ptrs;
        let (rows, pieces) = steps::<N>();
        let mut oy = 0;
        // Rows of offsets in pairs (N ≥ 16): each image row piece of four
        // neighbouring offsets is read once for both rows (row y of the
        // upper offsets' windows is row y − 1 of the lower ones'), eight
        // sums in the registers at a time.
        while N >= 16 && oy + 2 <= span {
            let mut ox = 0;
            while ox + 4 <= span {
                let mut acc = [[_mm256_setzero_si256(); 4]; 2];
                for c in 0..channels {
                    let (ic, qc) = ((c * mc + oy) * mc + ox, c * N * N);
                    for yi in 0..=N {
                        for k in 0..pieces {
                            let (di, dq) = (yi * mc + 16 * k, yi * N + 16 * k);
                            // SAFETY: image rows oy + yi ≤ oy + N ≤ mc − 1
                            // of the channel, columns within ox + 3 + N − 1
                            // ≤ mc − 1 (`fits`); query rows yi − 1 and yi of
                            // the N, read only where they exist.
                            unsafe {
                                let w: [__m256i; 4] =
                                    std::array::from_fn(|j| piece::<N>(ip, ic + di + j, mc));
                                if yi < N {
                                    let qv = _mm256_loadu_si256(qp.add(qc + dq).cast());
                                    for (a, w) in acc[0].iter_mut().zip(&w) {
                                        *a = _mm256_add_epi32(*a, _mm256_madd_epi16(*w, qv));
                                    }
                                }
                                if yi >= 1 {
                                    let qv = _mm256_loadu_si256(qp.add(qc + dq - N).cast());
                                    for (a, w) in acc[1].iter_mut().zip(&w) {
                                        *a = _mm256_add_epi32(*a, _mm256_madd_epi16(*w, qv));
                                    }
                                }
                            }
                        }
                    }
                }
                for (r, acc) in acc.iter().enumerate() {
                    let mut four = [0i32; 4];
                    // SAFETY: four i32 into a four-element array.
                    unsafe { _mm_storeu_si128(four.as_mut_ptr().cast(), hsum4(acc)) };
                    let at = (oy + r) * span + ox;
                    out[at..at + 4].copy_from_slice(&four);
                }
                ox += 4;
            }
            for r in oy..oy + 2 {
                for x in ox..span {
                    // SAFETY: (x, r) within the span.
                    out[r * span + x] = unsafe { single::<N>(ptrs, mc, channels, (x, r)) };
                }
            }
            oy += 2;
        }
        for oy in oy..span {
            let mut ox = 0;
            while ox + 4 <= span {
                let mut acc = [_mm256_setzero_si256(); 4];
                for c in 0..channels {
                    let (ic, qc) = ((c * mc + oy) * mc + ox, c * N * N);
                    for y in 0..rows {
                        for k in 0..pieces {
                            let (di, dq) = step::<N>(mc, y, k);
                            // SAFETY: inside the windows of offsets
                            // ox..ox + 4 and the query (`fits`).
                            unsafe {
                                let qv = _mm256_loadu_si256(qp.add(qc + dq).cast());
                                for (j, a) in acc.iter_mut().enumerate() {
                                    let w = piece::<N>(ip, ic + di + j, mc);
                                    *a = _mm256_add_epi32(*a, _mm256_madd_epi16(w, qv));
                                }
                            }
                        }
                    }
                }
                let mut four = [0i32; 4];
                // SAFETY: four i32 into a four-element array.
                unsafe { _mm_storeu_si128(four.as_mut_ptr().cast(), hsum4(&acc)) };
                out[oy * span + ox..oy * span + ox + 4].copy_from_slice(&four);
                ox += 4;
            }
            for x in ox..span {
                // SAFETY: (x, oy) within the span.
                out[oy * span + x] = unsafe { single::<N>(ptrs, mc, channels, (x, oy)) };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Σ over the channels of Σ q·w of every window, by i64 arithmetic,
    /// from the definition.
    fn naive(
        img: &[i16],
        mc: usize,
        q: &[i16],
        n: usize,
        channels: usize,
        span: usize,
    ) -> Vec<i32> {
        let mut out = Vec::new();
        for oy in 0..span {
            for ox in 0..span {
                let mut s = 0i64;
                for c in 0..channels {
                    for y in 0..n {
                        for x in 0..n {
                            s += i64::from(img[(c * mc + oy + y) * mc + ox + x])
                                * i64::from(q[(c * n + y) * n + x]);
                        }
                    }
                }
                out.push(i32::try_from(s).unwrap());
            }
        }
        out
    }

    #[test]
    fn every_kernel_gives_the_exact_integer_sums() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        // n, span, channels: the defaults' levels (N = 32: 16 at f = 2, 8 at
        // f = 4, 32 at f = 1; 3 channels of orientation), N = 64's full
        // level, and sides the scalar kernel alone serves.
        for (n, span, channels) in [
            (16usize, 11usize, 3usize),
            (8, 5, 1),
            (32, 9, 1),
            (64, 3, 2),
            (24, 7, 2),
            (40, 3, 1),
            (5, 6, 3),
            (16, 1, 1),
        ] {
            let mc = n + span - 1 + 2;
            // Values at the scales' bound: the largest magnitudes a level
            // holds.
            let img: Vec<i16> = (0..channels * mc * mc)
                .map(|_| rng.random_range(-3000..=3000))
                .collect();
            let q: Vec<i16> = (0..channels * n * n)
                .map(|_| rng.random_range(-3000..=3000))
                .collect();
            let want = naive(&img, mc, &q, n, channels, span);
            let mut out = vec![0i32; span * span];
            dot_block(&img, mc, &q, n, channels, span, &mut out);
            assert_eq!(out, want, "scalar, n {n}");
            let mut fast = vec![0i32; span * span];
            block_kernel(n)(&img, mc, &q, n, channels, span, &mut fast);
            assert_eq!(fast, want, "chosen kernel, n {n}");
            for (k, &w) in want.iter().enumerate() {
                let at = (k % span, k / span);
                assert_eq!(
                    dot_window(&img, mc, at, &q, n, channels),
                    w,
                    "window, n {n}"
                );
                assert_eq!(window_kernel(n)(&img, mc, at, &q, n, channels), w, "n {n}");
            }
        }
    }

    #[test]
    fn quantize_rounds_to_the_nearest_integer_and_clamps() {
        let v = [
            0.0f32, 0.26, -0.26, 0.74, -0.74, 1.25, -3.75, 1e9, -1e9, 40.0,
        ];
        let want = [0i16, 1, -1, 3, -3, 5, -15, i16::MAX, -i16::MAX, 160];
        assert_eq!(quantize(&v, 4.0), want);
        let mut out = [0i16; 10];
        quantize_into(&v, 4.0, &mut out);
        assert_eq!(out, want);
        // Ties to even, as IEEE rounding: 0.5 → 0, 1.5 → 2, −2.5 → −2.
        assert_eq!(quantize(&[0.5, 1.5, -2.5], 1.0), [0, 2, -2]);
    }

    #[test]
    fn a_window_past_the_image_gives_zeros_not_a_panic() {
        let img = vec![1i16; 20 * 20];
        let q = vec![1i16; 16 * 16];
        let mut out = vec![7i32; 36];
        block_kernel(16)(&img, 20, &q, 16, 1, 6, &mut out);
        assert_eq!(out, vec![0; 36]);
        let mut out = vec![7i32; 4];
        dot_block(&img, 20, &q, 16, 2, 2, &mut out);
        assert_eq!(out, vec![0; 4]);
        assert_eq!(window_kernel(16)(&img, 20, (5, 0), &q, 16, 1), 0);
        assert_eq!(dot_window(&img, 20, (0, 0), &q, 16, 2), 0);
    }

    #[test]
    fn the_scales_keep_the_extreme_sums_inside_i32() {
        // A window as large as a z-scored image allows and a query equal
        // to it: the sum is ‖w‖·‖q‖·scales, the Cauchy–Schwarz bound.
        let n = 16;
        let len = n * n;
        let w: Vec<f32> = (0..len).map(|k| if k == 0 { 50.0 } else { 1.0 }).collect();
        let max_norm = w.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>().sqrt();
        let s_w = level_scale(50.0, max_norm, len);
        let qz: Vec<f32> = {
            let m = w.iter().sum::<f32>() / len as f32;
            let sd = (w.iter().map(|v| (v - m).powi(2)).sum::<f32>() / len as f32).sqrt();
            w.iter().map(|v| (v - m) / sd).collect()
        };
        let sq = qz.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>();
        let s_q = query_scale(&qz, sq, s_w, max_norm);
        let (wi, qi) = (quantize(&w, s_w), quantize(&qz, s_q));
        let exact: i64 = wi
            .iter()
            .zip(&qi)
            .map(|(&a, &b)| i64::from(a) * i64::from(b))
            .sum();
        assert!(exact.abs() < i64::from(i32::MAX), "{exact}");
        let mut out = [0i32];
        block_kernel(n)(&wi, n, &qi, n, 1, 1, &mut out);
        assert_eq!(i64::from(out[0]), exact);
        // And the rounding is fine: the dot product to 1e-3 relative.
        let f: f64 = w
            .iter()
            .zip(&qz)
            .map(|(&a, &b)| f64::from(a) * f64::from(b))
            .sum();
        let back = exact as f64 / (s_w * s_q);
        assert!((back - f).abs() < 1e-3 * f.abs().max(1.0), "{back} vs {f}");
        // A flat level or query has scale 1 and no NaN.
        assert_eq!(level_scale(0.0, 0.0, len), 1.0);
        assert_eq!(query_scale(&[0.0; 4], 0.0, s_w, max_norm), 1.0);
    }
}
