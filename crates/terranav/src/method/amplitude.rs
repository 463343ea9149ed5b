//! AM, the amplitude method (DESIGN.md §3).
//!
//! `AM(S, R) = sqrt( (1/n) Σ_t (S(t) − R(t))² )`, the root mean square of the
//! pointwise difference, after bringing both signals to a common length n.
//!
//! # Common length
//!
//! When the lengths differ, the **longer** signal is resampled to the length
//! of the shorter one by linear interpolation, with the end samples aligned:
//! sample k of the resampled signal (k = 0 … m − 1) is the longer signal read
//! at the fractional position `k · (n − 1) / (m − 1)` (n the longer length, m
//! the shorter), i.e. `x[i] + f · (x[i + 1] − x[i])` with `i` the integer and
//! `f` the fractional part. Positions are computed in exact integer
//! arithmetic, so integral positions read the sample exactly. A shorter signal
//! of length 1 is compared with the longer signal read at its midpoint
//! `(n − 1) / 2`. See [`resample_linear`].
//!
//! On z-scored windows of equal length (population σ), `AM² = 2(1 − ρ)` with
//! ρ the Pearson correlation, so AM over dense offsets ranks like ZNCC.
use super::numeric::squared_distance;
use super::{Features, Method, RecognitionMethod};
use crate::signal::Signal;

/// AM: RMS of S(t) − R(t) after bringing both to a common length (the longer
/// signal is linearly resampled to the shorter one's length, ends aligned; see
/// the [module documentation](self)).
///
/// Smaller is more similar; 0 for identical signals; symmetric.
///
/// # Examples
/// ```
/// use terranav::method::Amplitude;
/// let d = Amplitude::distance_slices(&[1.0, 2.0, 3.0], &[1.0, 2.0, 5.0]);
/// assert!((d - (4.0_f64 / 3.0).sqrt()).abs() < 1e-15);
/// ```
#[derive(Clone, Copy, Debug, Default)]
pub struct Amplitude;

impl Amplitude {
    /// AM between two raw sample slices (what [`RecognitionMethod::distance`]
    /// computes on prepared features). Does not allocate.
    ///
    /// Two empty slices are at distance 0; an empty and a non-empty slice are
    /// at distance `f64::INFINITY` (nothing to compare). Never NaN for finite
    /// inputs (an overflowing sum gives `f64::INFINITY`).
    pub fn distance_slices(a: &[f64], b: &[f64]) -> f64 {
        let (long, short) = if a.len() >= b.len() { (a, b) } else { (b, a) };
        let m = short.len();
        if m == 0 {
            return if long.is_empty() { 0.0 } else { f64::INFINITY };
        }
        let sum: f64 = if long.len() == m {
            // Four lanes: a frame compares hundreds of windows of 3N².
            squared_distance(long, short)
        } else {
            let grid = ResampleGrid::new(long.len(), m);
            short
                .iter()
                .enumerate()
                .map(|(k, &y)| {
                    let d = grid.value(long, k) - y;
                    d * d
                })
                .sum()
        };
        (sum / m as f64).sqrt()
    }
}

/// Resamples `values` to `len` samples by linear interpolation, end samples
/// aligned: output sample k is `values` read at position
/// `k · (values.len() − 1) / (len − 1)` (at `(values.len() − 1) / 2` when
/// `len` is 1). This is how [`Amplitude`] brings the longer signal to the
/// shorter one's length; it works for upsampling too.
///
/// Returns an empty vector when `len` is 0 or `values` is empty.
pub fn resample_linear(values: &[f64], len: usize) -> Vec<f64> {
    if len == 0 || values.is_empty() {
        return Vec::new();
    }
    let grid = ResampleGrid::new(values.len(), len);
    (0..len).map(|k| grid.value(values, k)).collect()
}

/// Positions `k · num / den` of a resampling from `n` to `m` samples, in
/// exact integer arithmetic.
struct ResampleGrid {
    num: u128,
    den: u128,
    offset: u128,
}

impl ResampleGrid {
    fn new(n: usize, m: usize) -> Self {
        debug_assert!(n > 0 && m > 0);
        if m == 1 {
            // Midpoint: position (n − 1) / 2 = ((n − 1) + 0·…) / 2.
            ResampleGrid {
                num: 0,
                den: 2,
                offset: (n - 1) as u128,
            }
        } else {
            ResampleGrid {
                num: (n - 1) as u128,
                den: (m - 1) as u128,
                offset: 0,
            }
        }
    }

    /// `values` read at position `(k · num + offset) / den`.
    fn value(&self, values: &[f64], k: usize) -> f64 {
        let pos = k as u128 * self.num + self.offset;
        let i = (pos / self.den) as usize;
        let rem = pos % self.den;
        if rem == 0 || i + 1 >= values.len() {
            values[i.min(values.len() - 1)]
        } else {
            let f = rem as f64 / self.den as f64;
            values[i] + f * (values[i + 1] - values[i])
        }
    }
}

impl RecognitionMethod for Amplitude {
    fn method(&self) -> Method {
        Method::Amplitude
    }

    /// The samples themselves.
    fn prepare(&self, signal: &Signal) -> Features {
        Features(signal.values().to_vec())
    }

    fn prepare_owned(&self, signal: Signal) -> Features {
        Features(signal.into_values())
    }

    /// [`Amplitude::distance_slices`] on the prepared samples.
    fn distance(&self, a: &Features, b: &Features) -> f64 {
        Amplitude::distance_slices(a.as_slice(), b.as_slice())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn am(a: &[f64], b: &[f64]) -> f64 {
        Amplitude::distance_slices(a, b)
    }

    #[test]
    fn am_of_identical_signals_is_zero() {
        let a = [0.3, -1.2, 4.0, 2.5, 0.0];
        assert_eq!(am(&a, &a), 0.0);
        let s = Signal::new(a.to_vec()).unwrap();
        assert_eq!(Amplitude.distance_signals(&s, &s), 0.0);
    }

    #[test]
    fn am_of_known_vectors_is_the_rms_difference() {
        // Differences 1, −1, 1, −1 → RMS 1.
        assert_eq!(am(&[1.0, 2.0, 3.0, 4.0], &[0.0, 3.0, 2.0, 5.0]), 1.0);
        // Differences 0, 0, 3, 4 → sqrt(25/4) = 2.5.
        assert_eq!(am(&[0.0, 0.0, 3.0, 4.0], &[0.0; 4]), 2.5);
        // A constant offset c gives exactly |c|.
        assert_eq!(am(&[1.0, 5.0, -2.0], &[3.0, 7.0, 0.0]), 2.0);
    }

    #[test]
    fn am_is_symmetric_and_non_negative() {
        let a = [0.1, 0.7, -0.4, 2.2, 1.0, -3.0, 0.5];
        let b = [1.1, -0.7, 0.4, 0.2, 1.9];
        for (x, y) in [(&a[..], &b[..]), (&a[..5], &b[..]), (&a[..1], &b[..])] {
            let d = am(x, y);
            assert!(d >= 0.0);
            assert_eq!(d, am(y, x));
        }
    }

    #[test]
    fn am_resamples_the_longer_signal_linearly_with_ends_aligned() {
        // A ramp of 5 samples resampled to 3 reads positions 0, 2, 4 exactly.
        assert_eq!(
            resample_linear(&[0.0, 1.0, 2.0, 3.0, 4.0], 3),
            vec![0.0, 2.0, 4.0]
        );
        // 4 → 3 reads positions 0, 1.5, 3.
        assert_eq!(
            resample_linear(&[0.0, 2.0, 4.0, 6.0], 3),
            vec![0.0, 3.0, 6.0]
        );
        // To one sample: the midpoint.
        assert_eq!(resample_linear(&[0.0, 2.0, 4.0, 6.0], 1), vec![3.0]);
        assert_eq!(resample_linear(&[7.0], 1), vec![7.0]);
        // A ramp and the same ramp sampled more densely are at distance 0.
        let coarse: Vec<f64> = (0..11).map(|t| t as f64 * 0.1).collect();
        let fine: Vec<f64> = (0..101).map(|t| t as f64 * 0.01).collect();
        assert!(am(&coarse, &fine) < 1e-15);
        assert!(am(&fine, &coarse) < 1e-15);
        assert_eq!(am(&[1.0], &[0.0, 2.0, 4.0]), 1.0);
    }

    #[test]
    fn am_of_empty_features_does_not_panic() {
        assert_eq!(am(&[], &[]), 0.0);
        assert_eq!(am(&[], &[1.0]), f64::INFINITY);
        assert_eq!(am(&[1.0], &[]), f64::INFINITY);
        assert!(resample_linear(&[], 3).is_empty());
        assert!(resample_linear(&[1.0], 0).is_empty());
    }

    #[test]
    fn am_of_z_scored_signals_is_sqrt_two_one_minus_rho() {
        fn z(v: &[f64]) -> Vec<f64> {
            let n = v.len() as f64;
            let mean = v.iter().sum::<f64>() / n;
            let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
            v.iter().map(|x| (x - mean) / sd).collect()
        }
        let a = z(&[0.0, 1.0, 3.0, 2.0, 5.0, 4.0]);
        let b = z(&[1.0, 0.0, 2.0, 3.0, 4.0, 6.0]);
        let rho = a.iter().zip(&b).map(|(x, y)| x * y).sum::<f64>() / a.len() as f64;
        assert!((am(&a, &b) - (2.0 * (1.0 - rho)).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn am_never_returns_nan_for_huge_finite_values() {
        let d = am(&[1e300, -1e300], &[-1e300, 1e300]);
        assert!(!d.is_nan());
        assert_eq!(d, f64::INFINITY);
    }
}
