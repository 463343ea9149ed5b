//! FT, the Fourier method (DESIGN.md §3; paper §3.4, method M_FT).
//!
//! # Definition
//!
//! For a structural signal S(t), t = 0..n−1, the real DFT (Oppenheim &
//! Schafer, *Discrete-Time Signal Processing*, 3rd ed. 2010, eq. 8.67) is
//!
//! ```text
//! X_k = Σ_{t=0}^{n−1} S(t) · e^{−2πi·k·t/n},   k = 0..=⌊n/2⌋
//! ```
//!
//! (exactly `numpy.fft.rfft`, unscaled; [`Fourier::rfft`]). The FT features
//! of S are the **AC magnitude spectrum normalised to unit L2 norm**:
//!
//! ```text
//! m_k = |X_k|,  k = 1..=⌊n/2⌋          (DC, k = 0, dropped)
//! F(S) = m / ‖m‖₂                       (length ⌊n/2⌋)
//! F(S) = 0 (the zero vector)  if ‖m‖₂ ≤ 10⁻¹² · √n · ‖S‖₂
//! ```
//!
//! - DC is dropped because structural signals are z-scored and X_0 carries
//!   only the mean brightness.
//! - Unit norm makes FT blind to contrast (a gain on S scales m).
//! - The threshold is relative to √n·‖S‖₂ = ‖X‖₂ over all n bins
//!   (Parseval), so it catches exactly the signals whose AC energy is rounding
//!   noise: a constant signal gives the zero vector, never a NaN. A signal of
//!   one sample has no AC bin and gives an empty vector.
//!
//! The distance is the L2 distance of the feature vectors,
//!
//! ```text
//! D_FT(S, R) = ‖F(S) − F(R)‖₂   ∈ [0, √2]
//! ```
//!
//! (both vectors are non-negative, so their inner product is ≥ 0; a zero
//! vector is at distance 1 from any unit vector and 0 from another zero
//! vector). It is symmetric, 0 for identical signals, and unchanged by a
//! circular shift of S (the shift only multiplies X_k by a unit phase
//! e^{−2πik·s/n}), which is why FT is the natural partner of the row-major
//! raster (DESIGN.md §2).
//!
//! ## Unequal lengths
//!
//! The reference base always compares signals of equal length, but a user may
//! not. Feature vectors of lengths p < q are compared on a common relative
//! frequency axis: bin j = 1..=q of the longer vector sits at relative
//! position u = j/q; the shorter vector is linearly interpolated at bin
//! position u·p (1-based, held constant below its first bin), renormalised to
//! unit norm (or left zero), and the L2 distance is taken over q entries. An
//! empty vector (a one-sample signal) counts as the zero vector. The result
//! does not depend on the argument order.
//!
//! ## Relation to the paper
//!
//! The paper (§3.4) names FT as "comparison of Fourier spectra" without a
//! formula; the choice of magnitudes (phase dropped → shift tolerance), no DC,
//! unit L2 norm and Euclidean distance is this project's and is fixed here.
//! Tested against a direct O(n²) DFT (`tests/spectral_oracle.rs`) and
//! `numpy.fft.rfft` (`tests/golden_spectral.rs`,
//! `scripts/golden/spectral_golden.py`).

use std::collections::HashMap;
use std::sync::{Arc, RwLock};

use realfft::num_complex::Complex;
use realfft::{RealFftPlanner, RealToComplex};

use super::numeric::{guard_distance, max_abs, safe_scale, squared_distance, sum_of_squares};
use super::{Features, Method, RecognitionMethod};
use crate::signal::Signal;

/// Relative threshold below which the AC magnitude spectrum counts as zero:
/// ‖m‖₂ ≤ `ZERO_SPECTRUM_TOLERANCE` · √n · ‖S‖₂ (see the module docs).
pub const ZERO_SPECTRUM_TOLERANCE: f64 = 1e-12;

type Plan = Arc<dyn RealToComplex<f64>>;

/// FT: L2 distance between unit-norm AC magnitude spectra of the real FFT
/// (module docs give the exact formula). Smaller is more similar; symmetric;
/// unchanged by a circular shift of the signal; values in [0, √2].
///
/// FFT plans are made once per signal length and cached in the method
/// (behind a read-write lock, so one `Fourier` serves many threads).
pub struct Fourier {
    plans: RwLock<HashMap<usize, Plan>>,
}

impl Fourier {
    /// A Fourier method with an empty plan cache (plans are made on first use
    /// of each length, or ahead of time by [`Fourier::with_lengths`]).
    pub fn new() -> Self {
        Fourier {
            plans: RwLock::new(HashMap::new()),
        }
    }

    /// A Fourier method with plans already made for `lengths` (allocate at
    /// setup: the reference base knows its signal length).
    pub fn with_lengths(lengths: &[usize]) -> Self {
        let fourier = Fourier::new();
        for &len in lengths {
            if len > 0 {
                let _ = fourier.plan(len);
            }
        }
        fourier
    }

    /// The cached forward plan for `len` (> 0) samples, made on first use.
    fn plan(&self, len: usize) -> Plan {
        // A poisoned lock only means another thread panicked while holding
        // it; the map itself is always consistent, so keep using it.
        if let Some(plan) = self
            .plans
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .get(&len)
        {
            return Arc::clone(plan);
        }
        let mut plans = self.plans.write().unwrap_or_else(|e| e.into_inner());
        Arc::clone(
            plans
                .entry(len)
                .or_insert_with(|| RealFftPlanner::<f64>::new().plan_fft_forward(len)),
        )
    }

    /// The real DFT X_k, k = 0..=⌊n/2⌋, of `signal` (unscaled, as
    /// `numpy.fft.rfft`); empty for an empty slice. Non-finite samples give
    /// non-finite bins.
    pub fn rfft(&self, signal: &[f64]) -> Vec<Complex<f64>> {
        let mut scratch = FourierScratch::new();
        self.rfft_with_scratch(signal, &mut scratch).to_vec()
    }

    /// [`Fourier::rfft`] into the buffers of `scratch` (no allocation once
    /// they have grown to the signal's length); returns the ⌊n/2⌋ + 1 bins.
    pub fn rfft_with_scratch<'s>(
        &self,
        signal: &[f64],
        scratch: &'s mut FourierScratch,
    ) -> &'s [Complex<f64>] {
        scratch.input.clear();
        scratch.input.extend_from_slice(signal);
        self.transform_input(scratch)
    }

    /// The real DFT of `scratch.input` into `scratch.spectrum`.
    fn transform_input<'s>(&self, scratch: &'s mut FourierScratch) -> &'s [Complex<f64>] {
        let n = scratch.input.len();
        scratch.spectrum.clear();
        if n == 0 {
            return &scratch.spectrum;
        }
        let plan = self.plan(n);
        scratch
            .spectrum
            .resize(plan.complex_len(), Complex::new(0.0, 0.0));
        scratch
            .fft
            .resize(plan.get_scratch_len(), Complex::new(0.0, 0.0));
        // The buffer lengths are set from the plan just above, so the only
        // error realfft reports (a length mismatch) cannot happen.
        let _ =
            plan.process_with_scratch(&mut scratch.input, &mut scratch.spectrum, &mut scratch.fft);
        &scratch.spectrum
    }

    /// The FT features of `signal` (module docs) using the buffers of
    /// `scratch`: the twin of [`RecognitionMethod::prepare`] for loops that
    /// prepare many signals.
    ///
    /// The features do not depend on the signal's gain, so a signal with
    /// extreme sample magnitudes (outside about 10^±90) is first multiplied
    /// by an exact power of two: no overflow or underflow, for any finite
    /// signal, and bit-identical features otherwise.
    pub fn prepare_with_scratch(&self, signal: &Signal, scratch: &mut FourierScratch) -> Features {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            #[allow(unsafe_code)]
            // SAFETY: the CPU has AVX2; the function itself is safe code.
            return unsafe { self.prepare_avx2(signal, scratch) };
        }
        self.prepare_of(signal, scratch)
    }

    /// [`Fourier::prepare_of`] compiled for AVX2: the loops over the samples
    /// and bins (largest magnitude, energy, |X_k|, the division by the norm)
    /// in four lanes, each value by the same operations, so the same
    /// features (tested). The transform itself picks its own kernels.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn prepare_avx2(&self, signal: &Signal, scratch: &mut FourierScratch) -> Features {
        self.prepare_of(signal, scratch)
    }

    #[inline(always)]
    fn prepare_of(&self, signal: &Signal, scratch: &mut FourierScratch) -> Features {
        let x = signal.values();
        let scale = safe_scale(max_abs(x));
        scratch.input.clear();
        scratch.input.extend(x.iter().map(|v| v * scale));
        let energy_norm = sum_of_squares(&scratch.input).sqrt();
        let spectrum = self.transform_input(scratch);
        Features(normalized_ac_magnitudes(spectrum, x.len(), energy_norm))
    }
}

impl Default for Fourier {
    fn default() -> Self {
        Self::new()
    }
}

impl std::fmt::Debug for Fourier {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut lengths: Vec<usize> = self
            .plans
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .keys()
            .copied()
            .collect();
        lengths.sort_unstable();
        f.debug_struct("Fourier")
            .field("planned_lengths", &lengths)
            .finish()
    }
}

/// Reusable buffers for [`Fourier::rfft_with_scratch`] and
/// [`Fourier::prepare_with_scratch`]; they grow to the longest signal seen.
#[derive(Clone, Debug, Default)]
pub struct FourierScratch {
    input: Vec<f64>,
    spectrum: Vec<Complex<f64>>,
    fft: Vec<Complex<f64>>,
}

impl FourierScratch {
    /// Empty buffers.
    pub fn new() -> Self {
        Self::default()
    }
}

/// m_k = |X_k| for k = 1..=⌊n/2⌋, divided by their L2 norm, or all zero when
/// that norm is at most [`ZERO_SPECTRUM_TOLERANCE`]·√n·‖S‖₂. Always
/// inlined, so [`Fourier::prepare_avx2`] compiles it for AVX2 too (a plain
/// `#[inline]` left it a call to the portable build).
#[inline(always)]
fn normalized_ac_magnitudes(spectrum: &[Complex<f64>], n: usize, signal_norm: f64) -> Vec<f64> {
    let bins = spectrum.get(1..=n / 2).unwrap_or_default();
    let mut m = vec![0.0; bins.len()];
    // The input was scaled to a safe range, so re² + im² cannot overflow
    // (and is several times faster than hypot).
    for (v, c) in m.iter_mut().zip(bins) {
        *v = (c.re * c.re + c.im * c.im).sqrt();
    }
    let norm = sum_of_squares(&m).sqrt();
    let floor = ZERO_SPECTRUM_TOLERANCE * (n as f64).sqrt() * signal_norm;
    if norm > floor && norm > 0.0 {
        m.iter_mut().for_each(|v| *v /= norm);
    } else {
        m.iter_mut().for_each(|v| *v = 0.0);
    }
    m
}

/// D_FT between two FT feature vectors (module docs): ‖a − b‖₂ for equal
/// lengths; for unequal lengths the shorter vector is interpolated onto the
/// longer one's relative frequency axis and renormalised first. Symmetric,
/// ≥ 0, 0 for identical inputs, in [0, √2] for vectors made by
/// [`RecognitionMethod::prepare`]; never panics, never NaN (for hand-made
/// vectors with non-finite entries: 0 if identical, +∞ if undefined).
pub fn spectrum_distance(a: &[f64], b: &[f64]) -> f64 {
    let d = if a.len() == b.len() {
        squared_distance(a, b).sqrt()
    } else {
        resampled_distance(a, b)
    };
    guard_distance(d, a, b)
}

fn resampled_distance(a: &[f64], b: &[f64]) -> f64 {
    let (short, long) = if a.len() < b.len() { (a, b) } else { (b, a) };
    let q = long.len();
    let resampled = |j: usize| resample_bin(short, j, q);
    let norm = (0..q)
        .map(|j| {
            let v = resampled(j);
            v * v
        })
        .sum::<f64>()
        .sqrt();
    let scale = if norm > 0.0 { 1.0 / norm } else { 0.0 };
    long.iter()
        .enumerate()
        .map(|(j, y)| {
            let d = resampled(j) * scale - y;
            d * d
        })
        .sum::<f64>()
        .sqrt()
}

/// The shorter vector `short` (p bins, 1-based bin b at relative position
/// b/p) linearly interpolated at the relative position (j+1)/q of the
/// longer vector's 0-based entry j; held at its first bin below it; 0 if
/// `short` is empty.
fn resample_bin(short: &[f64], j: usize, q: usize) -> f64 {
    let p = short.len();
    if p == 0 {
        return 0.0;
    }
    // 1-based position in `short`; ≤ p because j + 1 ≤ q.
    let x = (j + 1) as f64 * p as f64 / q as f64;
    if x <= 1.0 {
        return short[0];
    }
    let lo = (x.floor() as usize).clamp(1, p);
    let frac = x - lo as f64;
    let hi = (lo + 1).min(p);
    short[lo - 1] * (1.0 - frac) + short[hi - 1] * frac
}

impl RecognitionMethod for Fourier {
    fn method(&self) -> Method {
        Method::Fourier
    }

    fn prepare(&self, signal: &Signal) -> Features {
        thread_local! {
            static SCRATCH: std::cell::RefCell<FourierScratch> = std::cell::RefCell::default();
        }
        SCRATCH.with(|s| match s.try_borrow_mut() {
            Ok(mut s) => self.prepare_with_scratch(signal, &mut s),
            Err(_) => self.prepare_with_scratch(signal, &mut FourierScratch::new()),
        })
    }

    fn distance(&self, a: &Features, b: &Features) -> f64 {
        spectrum_distance(a.as_slice(), b.as_slice())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn l2_norm(v: &[f64]) -> f64 {
        v.iter().map(|x| x * x).sum::<f64>().sqrt()
    }

    fn random_signal(rng: &mut ChaCha8Rng, n: usize) -> Signal {
        Signal::new((0..n).map(|_| rng.random_range(-2.0..2.0)).collect()).unwrap()
    }

    #[test]
    fn fourier_is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<Fourier>();
    }

    #[test]
    fn ft_of_identical_signals_is_zero_and_distances_are_symmetric_and_bounded() {
        let ft = Fourier::new();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for n in [1, 2, 3, 8, 31, 64, 100, 1024] {
            let a = ft.prepare(&random_signal(&mut rng, n));
            let b = ft.prepare(&random_signal(&mut rng, n));
            assert_eq!(ft.distance(&a, &a), 0.0);
            let (dab, dba) = (ft.distance(&a, &b), ft.distance(&b, &a));
            assert_eq!(dab, dba);
            assert!((0.0..=2f64.sqrt() + 1e-12).contains(&dab), "{dab}");
        }
    }

    #[test]
    fn ft_features_have_unit_norm_and_no_dc() {
        let ft = Fourier::new();
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for n in [2, 5, 16, 33] {
            let s = random_signal(&mut rng, n);
            let f = ft.prepare(&s);
            assert_eq!(f.0.len(), n / 2);
            assert!((l2_norm(&f.0) - 1.0).abs() < 1e-12);
            // Adding a constant changes only DC: the features stay.
            let shifted = Signal::new(s.values().iter().map(|v| v + 10.0).collect()).unwrap();
            assert!(ft.distance(&f, &ft.prepare(&shifted)) < 1e-9);
            // A gain does not matter either.
            let gained = Signal::new(s.values().iter().map(|v| v * 3.5).collect()).unwrap();
            assert!(ft.distance(&f, &ft.prepare(&gained)) < 1e-12);
        }
    }

    #[test]
    fn ft_is_unchanged_by_a_circular_shift() {
        let ft = Fourier::new();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for n in [7, 64, 257, 1024] {
            let s = random_signal(&mut rng, n);
            let f = ft.prepare(&s);
            for shift in [1, 3, n / 2, n - 1] {
                let mut v = s.values().to_vec();
                v.rotate_left(shift % n);
                let d = ft.distance(&f, &ft.prepare(&Signal::new(v).unwrap()));
                assert!(d < 1e-12, "n={n} shift={shift} d={d}");
            }
            // A non-circular change does move it.
            let mut v = s.values().to_vec();
            v.reverse();
            v[0] += 1.0;
            assert!(ft.distance(&f, &ft.prepare(&Signal::new(v).unwrap())) > 1e-6);
        }
    }

    #[test]
    fn a_constant_signal_gives_the_zero_vector_not_nan() {
        let ft = Fourier::new();
        for n in [1, 2, 3, 7, 100, 1000] {
            let c = ft.prepare(&Signal::new(vec![0.37; n]).unwrap());
            assert!(c.0.iter().all(|&v| v == 0.0), "n={n}: {:?}", &c.0[..]);
            let zero = ft.prepare(&Signal::new(vec![0.0; n]).unwrap());
            assert_eq!(ft.distance(&c, &zero), 0.0);
            if n >= 2 {
                let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
                let r = ft.prepare(&random_signal(&mut rng, n));
                assert!((ft.distance(&c, &r) - 1.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn ft_of_unequal_lengths_is_defined_symmetric_and_finite() {
        let ft = Fourier::new();
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        let lengths = [1, 2, 3, 10, 64, 65, 200];
        for &p in &lengths {
            for &q in &lengths {
                let a = ft.prepare(&random_signal(&mut rng, p));
                let b = ft.prepare(&random_signal(&mut rng, q));
                let d = ft.distance(&a, &b);
                assert!(d.is_finite() && d >= 0.0);
                assert!(d <= 2f64.sqrt() + 1e-12);
                assert_eq!(d, ft.distance(&b, &a));
            }
        }
        // A spectrum compared with its own upsampled copy on a finer grid.
        let a = Features(vec![0.0, 1.0]);
        let b = Features(vec![0.0, 0.0, 0.0, 1.0]);
        let expected_short = [0.0, 0.0, 0.5, 1.0]; // interpolated at 0.5, 1, 1.5, 2
        let norm = l2_norm(&expected_short);
        let want = expected_short
            .iter()
            .zip(&b.0)
            .map(|(x, y)| (x / norm - y).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!((ft.distance(&a, &b) - want).abs() < 1e-15);
        // Arbitrary hand-made features never panic.
        assert_eq!(ft.distance(&Features(vec![]), &Features(vec![])), 0.0);
        assert_eq!(
            ft.distance(&Features(vec![]), &Features(vec![0.6, 0.8])),
            1.0
        );
    }

    #[test]
    fn extreme_but_finite_signals_give_the_same_features_and_no_nan() {
        let ft = Fourier::new();
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let s = random_signal(&mut rng, 100);
        let f = ft.prepare(&s);
        for gain in [1e300, 1e-300, f64::MAX / 4.0, 1e-320] {
            let g = Signal::new(s.values().iter().map(|v| v * gain).collect()).unwrap();
            let fg = ft.prepare(&g);
            assert!(fg.0.iter().all(|v| v.is_finite()), "gain {gain}");
            // Subnormal samples keep only a few digits of the original.
            let tol = if gain < 1e-310 { 1e-2 } else { 1e-12 };
            assert!(ft.distance(&f, &fg) < tol, "gain {gain}");
        }
        // Hand-made features with non-finite values: never NaN.
        let inf = Features(vec![f64::INFINITY, 0.0]);
        let nan = Features(vec![f64::NAN, 0.0]);
        assert_eq!(ft.distance(&inf, &inf), 0.0);
        assert_eq!(ft.distance(&inf, &Features(vec![0.0, 1.0])), f64::INFINITY);
        assert_eq!(ft.distance(&nan, &nan), f64::INFINITY);
    }

    #[test]
    fn the_features_are_the_same_whatever_the_cpu_runs() {
        let ft = Fourier::new();
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let mut scratch = FourierScratch::new();
        for n in [1, 2, 7, 33, 1024, 3072] {
            let s = random_signal(&mut rng, n);
            let got = ft.prepare_with_scratch(&s, &mut scratch);
            let want = ft.prepare_of(&s, &mut FourierScratch::new());
            assert_eq!(got.0.len(), n / 2);
            let bits = |f: &Features| f.0.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "n = {n}");
        }
    }

    #[test]
    fn plans_are_cached_per_length_and_scratch_is_reused() {
        let ft = Fourier::with_lengths(&[0, 16]);
        assert!(format!("{ft:?}").contains("[16]"));
        let mut scratch = FourierScratch::new();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for n in [16, 9, 16, 9] {
            let s = random_signal(&mut rng, n);
            assert_eq!(ft.prepare_with_scratch(&s, &mut scratch), ft.prepare(&s));
        }
        assert!(format!("{ft:?}").contains("[9, 16]"));
        assert!(ft.rfft(&[]).is_empty());
    }
}
