//! Numeric helpers shared by the methods: overflow-safe scaling of a signal
//! before a transform (FT, WT), the four-accumulator squared L2 distance,
//! and the guard that keeps a distance of hand-made feature vectors from
//! being NaN (FT, WT).

/// Largest |v| (0 for an empty slice; NaNs ignored), in four lanes: the
/// maximum does not depend on the order.
#[inline(always)]
pub(super) fn max_abs(v: &[f64]) -> f64 {
    let mut m = [0.0f64; 4];
    let mut c = v.chunks_exact(4);
    for x in c.by_ref() {
        for k in 0..4 {
            m[k] = m[k].max(x[k].abs());
        }
    }
    c.remainder()
        .iter()
        .fold(m[0].max(m[1]).max(m[2].max(m[3])), |a, x| a.max(x.abs()))
}

/// Σ v², with four accumulators (independent chains of additions; the
/// rounding is not the sequential sum's).
#[inline(always)]
pub(super) fn sum_of_squares(v: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let mut c = v.chunks_exact(4);
    for x in c.by_ref() {
        for k in 0..4 {
            acc[k] += x[k] * x[k];
        }
    }
    let tail: f64 = c.remainder().iter().map(|x| x * x).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// An exact power of two 2^−e that brings `max_abs` to about 1 when it lies
/// outside [2^−300, 2^300]; 1.0 inside that range, for 0 and for non-finite
/// values. Multiplying by it is exact, so linear transforms of the scaled
/// signal are the scaled transforms, bit for bit.
pub(super) fn safe_scale(max_abs: f64) -> f64 {
    const LOW: f64 = f64::from_bits((1023 - 300) << 52); // 2^-300
    const HIGH: f64 = f64::from_bits((1023 + 300) << 52); // 2^300
    if !(max_abs.is_finite() && max_abs > 0.0) || (LOW..=HIGH).contains(&max_abs) {
        return 1.0;
    }
    let e = (max_abs.log2().floor() as i64).clamp(-1022, 1022);
    // Biased exponent 1023 − e ∈ [1, 2045]: a normal number, exactly 2^−e.
    f64::from_bits(((1023 - e) as u64) << 52)
}

/// A distance computed from finite sums: keeps it finite-or-infinite, never
/// NaN, for hand-made feature vectors with infinities or NaNs (identical
/// vectors are at 0, anything else undefined is infinitely far).
pub(super) fn guard_distance(d: f64, a: &[f64], b: &[f64]) -> f64 {
    if d.is_finite() {
        d
    } else if a == b {
        0.0
    } else if d.is_nan() {
        f64::INFINITY
    } else {
        d
    }
}

/// Σ (a_i − b_i)² over the common prefix, with four accumulators (lane k
/// sums the elements 4j + k, then (l₀ + l₁) + (l₂ + l₃) + the tail; on
/// AVX2 the four lanes in one register, the same operations in the same
/// order, so the same value: tested).
pub(super) fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let whole = n - n % 4;
    let (a, b) = (&a[..n], &b[..n]);
    let l = squared_lanes(&a[..whole], &b[..whole]);
    let tail: f64 = a[whole..]
        .iter()
        .zip(&b[whole..])
        .map(|(x, y)| (x - y) * (x - y))
        .sum();
    (l[0] + l[1]) + (l[2] + l[3]) + tail
}

/// The four lanes of [`squared_distance`] over `a` and `b` (equal lengths,
/// a multiple of four).
fn squared_lanes(a: &[f64], b: &[f64]) -> [f64; 4] {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[allow(unsafe_code)]
        // SAFETY: the CPU has AVX2.
        return unsafe { squared_lanes_avx2(a, b) };
    }
    squared_lanes_of(a, b)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn squared_lanes_avx2(a: &[f64], b: &[f64]) -> [f64; 4] {
    use std::arch::x86_64::{
        _mm256_add_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_setzero_pd, _mm256_storeu_pd,
        _mm256_sub_pd,
    };
    let mut acc = _mm256_setzero_pd();
    for (x, y) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        // SAFETY: each chunk holds four f64.
        #[allow(unsafe_code)]
        let d = unsafe { _mm256_sub_pd(_mm256_loadu_pd(x.as_ptr()), _mm256_loadu_pd(y.as_ptr())) };
        acc = _mm256_add_pd(acc, _mm256_mul_pd(d, d));
    }
    let mut l = [0.0f64; 4];
    // SAFETY: `l` holds four f64.
    #[allow(unsafe_code)]
    unsafe {
        _mm256_storeu_pd(l.as_mut_ptr(), acc)
    };
    l
}

fn squared_lanes_of(a: &[f64], b: &[f64]) -> [f64; 4] {
    let mut acc = [0.0f64; 4];
    for (x, y) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        for k in 0..4 {
            let d = x[k] - y[k];
            acc[k] += d * d;
        }
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn safe_scale_is_an_exact_power_of_two_outside_the_safe_range() {
        assert_eq!(safe_scale(1.0), 1.0);
        assert_eq!(safe_scale(0.0), 1.0);
        assert_eq!(safe_scale(2f64.powi(400)), 2f64.powi(-400));
        assert_eq!(safe_scale(3.0 * 2f64.powi(-500)), 2f64.powi(499));
        assert_eq!(safe_scale(f64::MAX), 2f64.powi(-1022));
    }

    #[test]
    fn squared_distance_is_the_plain_sum_over_the_common_prefix() {
        for len in 0..12 {
            let a: Vec<f64> = (0..len).map(|i| (i as f64 * 0.7).sin()).collect();
            let b: Vec<f64> = (0..len + 3).map(|i| (i as f64 * 0.3).cos()).collect();
            let naive: f64 = a.iter().zip(&b).map(|(x, y)| (x - y).powi(2)).sum();
            let d = squared_distance(&a, &b);
            assert!(
                (d - naive).abs() <= 1e-12 * naive.max(1.0),
                "{len}: {d} vs {naive}"
            );
            assert_eq!(d, squared_distance(&b, &a));
        }
    }

    #[test]
    fn squared_distance_is_the_same_whatever_the_cpu_runs() {
        for len in [0, 1, 3, 4, 5, 31, 1024, 3073] {
            let a: Vec<f64> = (0..len).map(|i| (i as f64 * 0.37).sin() * 1e3).collect();
            let b: Vec<f64> = (0..len).map(|i| (i as f64 * 0.11).cos()).collect();
            let whole = len - len % 4;
            let (a, b) = (&a[..whole], &b[..whole]);
            let (l, l0) = (squared_lanes(a, b), squared_lanes_of(a, b));
            assert_eq!(l.map(f64::to_bits), l0.map(f64::to_bits), "{len}");
        }
    }

    #[test]
    fn guard_distance_never_returns_nan() {
        let (inf, nan) = ([f64::INFINITY], [f64::NAN]);
        assert_eq!(guard_distance(0.5, &[1.0], &[2.0]), 0.5);
        assert_eq!(guard_distance(f64::NAN, &inf, &inf), 0.0);
        assert_eq!(guard_distance(f64::NAN, &inf, &[0.0]), f64::INFINITY);
        assert_eq!(guard_distance(f64::NAN, &nan, &nan), f64::INFINITY);
        assert_eq!(
            guard_distance(f64::INFINITY, &[f64::MAX], &[-f64::MAX]),
            f64::INFINITY
        );
        assert_eq!(max_abs(&[]), 0.0);
        assert_eq!(max_abs(&[-3.0, 2.0]), 3.0);
        // Every lane and the tail: the largest anywhere, NaNs ignored.
        for at in 0..9 {
            let mut v = vec![0.5f64; 9];
            v[at] = -7.0;
            v[(at + 3) % 9] = f64::NAN;
            assert_eq!(max_abs(&v), 7.0, "at {at}");
            let naive: f64 = v.iter().filter(|x| !x.is_nan()).map(|x| x * x).sum();
            let w: Vec<f64> = v
                .iter()
                .map(|x| if x.is_nan() { 0.0 } else { *x })
                .collect();
            assert!((sum_of_squares(&w) - naive).abs() < 1e-12, "at {at}");
        }
    }
}
