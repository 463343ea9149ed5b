//! DM, the derivative method (DESIGN.md §3), and the Keogh–Pazzani derivative
//! estimate shared with DDTW.
//!
//! DM is [`Amplitude`] over [`derivative_estimate`]: it compares the shapes
//! (slopes) of two signals rather than their levels, so it is unchanged by a
//! constant brightness offset.
use super::{Amplitude, Features, Method, RecognitionMethod};
use crate::signal::Signal;

/// The derivative estimate of Keogh & Pazzani (2001, "Derivative Dynamic Time
/// Warping", SIAM SDM), used by DM and DDTW:
///
/// `∂q_t = ((q_t − q_{t−1}) + (q_{t+1} − q_{t−1}) / 2) / 2` for interior
/// `t = 1 … n − 2`, evaluated in exactly this order; the ends are copied from
/// their neighbours, `∂q_0 = ∂q_1` and `∂q_{n−1} = ∂q_{n−2}`.
///
/// Short inputs, where there is no interior sample:
/// - length 2: both values are the only finite difference, `q_1 − q_0`;
/// - length 1: `[0.0]` (a single sample has no slope);
/// - length 0: empty.
///
/// The output always has the input's length. (dtaidistance's
/// `preprocessing.derivative` uses the same interior formula but one-sided
/// differences `q_1 − q_0`, `q_{n−1} − q_{n−2}` at the ends instead.)
///
/// # Examples
/// ```
/// use terranav::method::derivative::derivative_estimate;
/// // A linear ramp of slope 2 has derivative 2 everywhere.
/// assert_eq!(derivative_estimate(&[1.0, 3.0, 5.0, 7.0]), vec![2.0; 4]);
/// ```
pub fn derivative_estimate(values: &[f64]) -> Vec<f64> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[allow(unsafe_code)]
        // SAFETY: the CPU has AVX2; the function itself is safe code.
        return unsafe { derivative_estimate_avx2(values) };
    }
    derivative_estimate_of(values)
}

/// [`derivative_estimate`] compiled for AVX2: four interior samples at a
/// time, each by the same operations, so the same values (tested).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn derivative_estimate_avx2(values: &[f64]) -> Vec<f64> {
    derivative_estimate_of(values)
}

#[inline(always)]
fn derivative_estimate_of(values: &[f64]) -> Vec<f64> {
    let n = values.len();
    match n {
        0 => Vec::new(),
        1 => vec![0.0],
        2 => vec![values[1] - values[0]; 2],
        _ => {
            let mut out = vec![0.0; n];
            for (((d, &prev), &here), &next) in out[1..n - 1]
                .iter_mut()
                .zip(&values[..n - 2])
                .zip(&values[1..n - 1])
                .zip(&values[2..])
            {
                *d = ((here - prev) + (next - prev) / 2.0) / 2.0;
            }
            out[0] = out[1];
            out[n - 1] = out[n - 2];
            out
        }
    }
}

/// DM: AM on the Keogh–Pazzani derivative estimate ([`derivative_estimate`]).
///
/// Prepared features are the derivative; the distance is
/// [`Amplitude::distance_slices`] (so the common-length rule of AM applies).
/// Smaller is more similar; 0 for identical signals; symmetric; unchanged by
/// adding a constant to either signal.
#[derive(Clone, Copy, Debug, Default)]
pub struct Derivative;

impl RecognitionMethod for Derivative {
    fn method(&self) -> Method {
        Method::Derivative
    }

    /// The derivative estimate of the samples.
    fn prepare(&self, signal: &Signal) -> Features {
        Features(derivative_estimate(signal.values()))
    }

    /// AM between the prepared derivatives.
    fn distance(&self, a: &Features, b: &Features) -> f64 {
        Amplitude.distance(a, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_build_gives_the_portable_derivative_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        for n in [0usize, 1, 2, 3, 4, 5, 7, 33, 1024] {
            let v: Vec<f64> = (0..n)
                .map(|i| (i as f64 * 0.37).sin() * 1e3 / 7.0)
                .collect();
            #[allow(unsafe_code)]
            // SAFETY: the CPU has AVX2 (checked above).
            let fast = unsafe { derivative_estimate_avx2(&v) };
            let base = derivative_estimate_of(&v);
            let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&fast), bits(&base), "{n}");
            // and the formula, sample by sample
            for t in 1..n.saturating_sub(1) {
                let e = ((v[t] - v[t - 1]) + (v[t + 1] - v[t - 1]) / 2.0) / 2.0;
                assert_eq!(base[t].to_bits(), e.to_bits(), "{n} {t}");
            }
        }
    }

    fn dm(a: &[f64], b: &[f64]) -> f64 {
        let (a, b) = (
            Signal::new(a.to_vec()).unwrap(),
            Signal::new(b.to_vec()).unwrap(),
        );
        Derivative.distance_signals(&a, &b)
    }

    #[test]
    fn derivative_of_a_ramp_is_its_slope_and_ends_copy_neighbours() {
        let ramp: Vec<f64> = (0..8).map(|t| 0.5 * t as f64 - 1.0).collect();
        assert_eq!(derivative_estimate(&ramp), vec![0.5; 8]);
        // q = t²: interior ∂q_t = ((2t − 1) + 2t) / 2 = 2t − 0.5.
        let sq = [0.0, 1.0, 4.0, 9.0, 16.0];
        assert_eq!(derivative_estimate(&sq), vec![1.5, 1.5, 3.5, 5.5, 5.5]);
    }

    #[test]
    fn derivative_of_short_signals_is_defined() {
        assert_eq!(derivative_estimate(&[]), Vec::<f64>::new());
        assert_eq!(derivative_estimate(&[4.0]), vec![0.0]);
        assert_eq!(derivative_estimate(&[4.0, 1.0]), vec![-3.0, -3.0]);
        // ((1 − 0) + (0 − 0) / 2) / 2 = 0.5.
        assert_eq!(derivative_estimate(&[0.0, 1.0, 0.0]), vec![0.5; 3]);
    }

    #[test]
    fn dm_of_identical_signals_is_zero() {
        let a = [0.3, -1.2, 4.0, 2.5, 0.0];
        assert_eq!(dm(&a, &a), 0.0);
    }

    #[test]
    fn dm_of_a_ramp_and_a_shifted_ramp_is_zero() {
        // Shifted in time or in level: same slope everywhere.
        let ramp: Vec<f64> = (0..32).map(|t| 0.25 * t as f64).collect();
        let delayed: Vec<f64> = (0..32).map(|t| 0.25 * (t as f64 - 3.0)).collect();
        let raised: Vec<f64> = ramp.iter().map(|v| v + 10.0).collect();
        assert_eq!(dm(&ramp, &delayed), 0.0);
        assert_eq!(dm(&ramp, &raised), 0.0);
        // AM sees the offset, DM does not.
        assert_eq!(Amplitude::distance_slices(&ramp, &raised), 10.0);
        // Ramps of different slope differ by the slope difference.
        let steeper: Vec<f64> = (0..32).map(|t| 0.75 * t as f64).collect();
        assert!((dm(&ramp, &steeper) - 0.5).abs() < 1e-15);
    }

    #[test]
    fn dm_is_symmetric_and_non_negative() {
        let a = [0.1, 0.7, -0.4, 2.2, 1.0, -3.0, 0.5];
        let b = [1.1, -0.7, 0.4, 0.2, 1.9];
        let d = dm(&a, &b);
        assert!(d > 0.0);
        assert_eq!(d, dm(&b, &a));
        assert!(dm(&[1.0], &[2.0]) == 0.0);
        assert!(dm(&[1.0, 2.0], &[2.0]) >= 0.0);
    }
}
