//! DDTW, derivative dynamic time warping (Keogh & Pazzani 2001, "Derivative
//! Dynamic Time Warping", SIAM SDM), DESIGN.md §3.
//!
//! DDTW is [`Dtw`] over the Keogh–Pazzani [`derivative_estimate`]: warping
//! aligns slopes instead of levels, which avoids the "singularities" of DTW
//! (one point mapped onto a long stretch to match a level difference).
use super::derivative::derivative_estimate;
use super::dtw::{DtwScratch, Envelope};
use super::{Dtw, Features, Method, RecognitionMethod};
use crate::signal::Signal;

/// DDTW: DTW on the derivative estimate, with the same Sakoe–Chiba band as
/// [`Dtw`] (radius `ceil(band_fraction · max(n, m))`, see [`Dtw::radius`]).
///
/// Prepared features are the derivative; the distance is the held
/// [`Dtw`]'s. Smaller is more similar; 0 for identical signals; symmetric;
/// unchanged by adding a constant to either signal.
#[derive(Clone, Debug)]
pub struct Ddtw {
    dtw: Dtw,
}

impl Ddtw {
    /// DDTW whose band radius is `band_fraction` of the longer signal's
    /// length (clamped as in [`Dtw::new`]).
    pub fn new(band_fraction: f64) -> Self {
        Ddtw {
            dtw: Dtw::new(band_fraction),
        }
    }

    /// The DTW applied to the derivatives.
    pub fn dtw(&self) -> &Dtw {
        &self.dtw
    }

    /// DDTW between prepared features (derivatives), reusing `scratch`.
    pub fn distance_with_scratch(
        &self,
        a: &Features,
        b: &Features,
        scratch: &mut DtwScratch,
    ) -> f64 {
        self.dtw.distance_with_scratch(a, b, scratch)
    }

    /// DDTW between prepared features with early abandoning against
    /// `best_so_far`; see [`Dtw::distance_with_cutoff`].
    pub fn distance_with_cutoff(
        &self,
        a: &Features,
        b: &Features,
        best_so_far: f64,
        scratch: &mut DtwScratch,
    ) -> f64 {
        self.dtw
            .distance_with_cutoff(a.as_slice(), b.as_slice(), best_so_far, scratch)
    }

    /// The LB_Keogh envelope of prepared features (a derivative), for
    /// [`super::dtw::lb_keogh`] against a query's prepared features.
    pub fn envelope(&self, features: &Features) -> Envelope {
        self.dtw.envelope(features.as_slice())
    }
}

impl RecognitionMethod for Ddtw {
    fn method(&self) -> Method {
        Method::Ddtw
    }

    /// The derivative estimate of the samples.
    fn prepare(&self, signal: &Signal) -> Features {
        Features(derivative_estimate(signal.values()))
    }

    /// DTW between the prepared derivatives.
    fn distance(&self, a: &Features, b: &Features) -> f64 {
        self.dtw.distance(a, b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sig(v: &[f64]) -> Signal {
        Signal::new(v.to_vec()).unwrap()
    }

    #[test]
    fn ddtw_of_identical_signals_is_zero() {
        let a = sig(&[0.3, -1.2, 4.0, 2.5, 0.0, 1.0]);
        assert_eq!(Ddtw::new(0.1).distance_signals(&a, &a), 0.0);
        let one = sig(&[2.0]);
        assert_eq!(Ddtw::new(0.1).distance_signals(&one, &one), 0.0);
    }

    #[test]
    fn ddtw_ignores_a_level_offset_that_dtw_sees() {
        let a = [0.0, 1.0, 3.0, 2.0, 5.0, 4.0, 4.5, 1.0];
        let b: Vec<f64> = a.iter().map(|v| v + 2.0).collect();
        let (sa, sb) = (sig(&a), sig(&b));
        assert_eq!(Ddtw::new(0.1).distance_signals(&sa, &sb), 0.0);
        assert!(Dtw::new(0.1).distance_signals(&sa, &sb) > 1.0);
    }

    #[test]
    fn ddtw_is_dtw_over_the_derivative() {
        let a = [0.1, 0.7, -0.4, 2.2, 1.0, -3.0, 0.5, 0.9, 1.7];
        let b = [1.1, -0.7, 0.4, 0.2, 1.9, 0.0, -1.0];
        let ddtw = Ddtw::new(0.3);
        let expected =
            Dtw::new(0.3).distance_slices(&derivative_estimate(&a), &derivative_estimate(&b));
        let (fa, fb) = (ddtw.prepare(&sig(&a)), ddtw.prepare(&sig(&b)));
        assert_eq!(ddtw.distance(&fa, &fb), expected);
        assert_eq!(ddtw.distance(&fb, &fa), expected);
        let mut scratch = DtwScratch::new();
        assert_eq!(ddtw.distance_with_scratch(&fa, &fb, &mut scratch), expected);
        assert_eq!(
            ddtw.distance_with_cutoff(&fa, &fb, expected, &mut scratch),
            expected
        );
        let cut = ddtw.distance_with_cutoff(&fa, &fb, 0.5 * expected, &mut scratch);
        assert!(cut == f64::INFINITY || cut == expected);
    }
}
