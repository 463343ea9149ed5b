//! WT, the wavelet method (DESIGN.md §3; paper §3.4, method M_WT).
//!
//! # The transform
//!
//! A multi-level discrete wavelet transform (Mallat, *A Wavelet Tour of
//! Signal Processing*, 3rd ed. 2009, §7.3: the fast orthogonal wavelet
//! transform, a filter bank of convolution with the decomposition filters
//! followed by downsampling by two, iterated on the approximation). One level
//! ([`dwt`]) of a signal x of length n with the decomposition filters h
//! (`dec_lo`) and g (`dec_hi`) of F taps is
//!
//! ```text
//! cA[o] = Σ_{j=0}^{F−1} h[j] · x̃[c + 2o − j],   cD[o] = Σ_j g[j] · x̃[c + 2o − j]
//! ```
//!
//! where x̃ is x extended beyond its ends ([`WaveletExtension`]) and c the
//! phase. This is exactly PyWavelets' `pywt.dwt(x, wavelet, mode)`:
//!
//! | extension | x̃ | c | output length |
//! |---|---|---|---|
//! | [`Periodization`](WaveletExtension::Periodization) (`mode='periodization'`) | x, padded to even length by repeating its last sample, then periodic | ⌊F/2⌋ | ⌈n/2⌉ |
//! | [`Symmetric`](WaveletExtension::Symmetric) (`mode='symmetric'`, PyWavelets' default) | half-sample symmetric: …, x₁, x₀, x₀, x₁, …, x_{n−1}, x_{n−1}, … (period 2n) | 1 | ⌊(n + F − 1)/2⌋ |
//!
//! [`wavedec`] iterates it like `pywt.wavedec(x, wavelet, mode, level)` and
//! orders the result the same way: `[cA_L, cD_L, cD_{L−1}, …, cD_1]`. The
//! filters are PyWavelets' `pywt.Wavelet('haar' | 'db4').dec_lo / dec_hi`,
//! to the last digit. Both agree with PyWavelets 1.9.0 to 10⁻⁹ relative
//! (`tests/golden_spectral.rs`), odd lengths included.
//!
//! ## Levels
//!
//! The number of levels is `pywt.dwt_max_level(n, F)` = ⌊log₂(n / (F − 1))⌋
//! (0 when n < F − 1; [`dwt_max_level`]) unless [`WaveletConfig::levels`]
//! asks for fewer. A request for more levels than the signal admits is
//! **clamped** to `dwt_max_level` (PyWavelets would warn and continue into
//! pure boundary effects). With 0 levels the "decomposition" is `[x]`.
//!
//! # The features and the distance
//!
//! - [`WaveletFeatures::SubbandStats`] (default; Kerimov 2024): for each band
//!   of `wavedec`, in its order, the mean and the population standard
//!   deviation (ddof = 0) of its coefficients:
//!   `[μ(cA_L), σ(cA_L), μ(cD_L), σ(cD_L), …, μ(cD_1), σ(cD_1)]`, 2(L + 1)
//!   values ([`subband_stats`]). An empty band gives (0, 0).
//!   D_WT is the L2 distance between the two vectors ([`subband_distance`]).
//!   If the vectors come from different numbers of levels, the
//!   approximation pairs are compared with each other, detail level j with
//!   detail level j (counted from the finest, cD_1), and a detail level only
//!   one side has is compared with (0, 0).
//! - [`WaveletFeatures::Coefficients`]: the bands concatenated in `wavedec`
//!   order; D_WT is the L2 distance, a coefficient beyond the shorter vector
//!   counting as 0 ([`coefficient_distance`]).
//!
//! Both distances are metrics on their feature vectors: ≥ 0, 0 for identical
//! signals, symmetric, and never NaN (features of finite signals are never
//! NaN; for hand-made vectors with non-finite entries the distance is 0 if
//! they are identical and +∞ if it is undefined).
//!
//! ## Relation to the paper
//!
//! The paper (§3.4) names WT as "wavelet transform" comparison without
//! fixing the wavelet, extension or features; it prefers WT on the strength of
//! its u-based Table 4 (DESIGN.md §5). The sub-band statistics follow
//! Kerimov 2024 (mean and standard deviation per sub-band as the feature
//! vector); Haar with periodization is this project's default because its
//! bands tile the signal exactly (an orthogonal transform: energy is
//! preserved, see the Parseval test) and it is the cheapest.

use serde::{Deserialize, Serialize};

use super::numeric::{guard_distance, max_abs, safe_scale, squared_distance};
use super::{Features, Method, RecognitionMethod};
use crate::error::{Error, Result};
use crate::signal::Signal;

const HAAR_DEC_LO: [f64; 2] = [
    std::f64::consts::FRAC_1_SQRT_2,
    std::f64::consts::FRAC_1_SQRT_2,
];
const HAAR_DEC_HI: [f64; 2] = [
    -std::f64::consts::FRAC_1_SQRT_2,
    std::f64::consts::FRAC_1_SQRT_2,
];
// pywt.Wavelet('db4').dec_lo / dec_hi (PyWavelets 1.9.0), repr digits.
const DB4_DEC_LO: [f64; 8] = [
    -0.010597401785069032,
    0.0328830116668852,
    0.030841381835560764,
    -0.18703481171909309,
    -0.027983769416859854,
    0.6308807679298589,
    0.7148465705529157,
    0.2303778133088965,
];
const DB4_DEC_HI: [f64; 8] = [
    -0.2303778133088965,
    0.7148465705529157,
    -0.6308807679298589,
    -0.027983769416859854,
    0.18703481171909309,
    0.030841381835560764,
    -0.0328830116668852,
    -0.010597401785069032,
];

/// Wavelet family: which orthogonal filter pair the transform uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WaveletFamily {
    /// Haar (db1): 2 taps, h = (1, 1)/√2, g = (−1, 1)/√2.
    #[default]
    Haar,
    /// Daubechies-4 (db4): 8 taps, 4 vanishing moments (Mallat 2009, §7.2.3);
    /// filters as `pywt.Wavelet('db4')`.
    Db4,
}

impl WaveletFamily {
    /// Both families, in documentation order.
    pub const ALL: [WaveletFamily; 2] = [WaveletFamily::Haar, WaveletFamily::Db4];

    /// The PyWavelets name: `haar`, `db4`.
    pub fn name(self) -> &'static str {
        match self {
            WaveletFamily::Haar => "haar",
            WaveletFamily::Db4 => "db4",
        }
    }

    /// The decomposition low-pass filter h (PyWavelets `dec_lo`).
    pub fn dec_lo(self) -> &'static [f64] {
        match self {
            WaveletFamily::Haar => &HAAR_DEC_LO,
            WaveletFamily::Db4 => &DB4_DEC_LO,
        }
    }

    /// The decomposition high-pass filter g (PyWavelets `dec_hi`),
    /// `g[k] = (−1)^(k+1) · h[F − 1 − k]`.
    pub fn dec_hi(self) -> &'static [f64] {
        match self {
            WaveletFamily::Haar => &HAAR_DEC_HI,
            WaveletFamily::Db4 => &DB4_DEC_HI,
        }
    }

    /// Number of taps F (PyWavelets `dec_len`): 2 for Haar, 8 for db4.
    pub fn filter_len(self) -> usize {
        self.dec_lo().len()
    }
}

/// Signal extension at the borders (module docs give x̃ and the lengths).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WaveletExtension {
    /// PyWavelets `periodization`: periodic (odd lengths padded by repeating
    /// the last sample), ⌈n/2⌉ coefficients per band. Orthogonal: the bands
    /// of an even-length signal hold exactly its energy.
    #[default]
    Periodization,
    /// PyWavelets `symmetric`: half-sample mirror at each end,
    /// ⌊(n + F − 1)/2⌋ coefficients per band (redundant at the borders).
    Symmetric,
}

impl WaveletExtension {
    /// Both extensions, in documentation order.
    pub const ALL: [WaveletExtension; 2] =
        [WaveletExtension::Periodization, WaveletExtension::Symmetric];

    /// The PyWavelets mode name: `periodization`, `symmetric`.
    pub fn name(self) -> &'static str {
        match self {
            WaveletExtension::Periodization => "periodization",
            WaveletExtension::Symmetric => "symmetric",
        }
    }

    /// Length of each band of one level for an input of `len` samples and a
    /// filter of `filter_len` taps (`pywt.dwt_coeff_len`); 0 for no input.
    pub fn output_len(self, len: usize, filter_len: usize) -> usize {
        if len == 0 {
            return 0;
        }
        match self {
            WaveletExtension::Periodization => len.div_ceil(2),
            WaveletExtension::Symmetric => (len + filter_len.max(1) - 1) / 2,
        }
    }

    /// x̃[t]: the extended signal at any integer position (`x` non-empty).
    fn sample(self, x: &[f64], t: isize) -> f64 {
        let n = x.len() as isize;
        match self {
            WaveletExtension::Periodization => {
                let m = t.rem_euclid(n + (n & 1));
                x[m.min(n - 1) as usize]
            }
            WaveletExtension::Symmetric => {
                let m = t.rem_euclid(2 * n);
                x[if m < n { m } else { 2 * n - 1 - m } as usize]
            }
        }
    }

    /// The phase c of the first output (module docs).
    fn phase(self, filter_len: usize) -> usize {
        match self {
            WaveletExtension::Periodization => filter_len / 2,
            WaveletExtension::Symmetric => 1,
        }
    }
}

/// What WT compares.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WaveletFeatures {
    /// Mean and population standard deviation of the approximation and of
    /// each detail band, `[μ(cA_L), σ(cA_L), μ(cD_L), σ(cD_L), …, μ(cD_1),
    /// σ(cD_1)]` (Kerimov 2024); L2 distance with levels aligned from the
    /// finest ([`subband_distance`]).
    #[default]
    SubbandStats,
    /// The full coefficient vectors, concatenated in `wavedec` order; L2
    /// distance, missing coefficients counted as 0
    /// ([`coefficient_distance`]).
    Coefficients,
}

/// Parameters of WT.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WaveletConfig {
    /// Wavelet family (default Haar).
    pub family: WaveletFamily,
    /// Extension mode (default periodization).
    pub extension: WaveletExtension,
    /// Decomposition levels L ≥ 1; `None` (default) = `dwt_max_level(n, F)`.
    /// More than the signal admits is clamped to `dwt_max_level(n, F)`.
    pub levels: Option<usize>,
    /// Features compared (default sub-band statistics).
    pub features: WaveletFeatures,
}

impl WaveletConfig {
    /// Checks the ranges: `levels`, when given, must be in 1..=`usize::BITS`
    /// (no signal that fits in memory admits more levels).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] with field `wavelet.levels`.
    pub fn validate(&self) -> Result<()> {
        match self.levels {
            Some(0) => Err(Error::invalid(
                "wavelet.levels",
                0,
                "must be at least 1 (or omitted for the maximum level)",
            )),
            Some(l) if l > usize::BITS as usize => Err(Error::invalid(
                "wavelet.levels",
                l,
                format!(
                    "must be at most {} (or omitted for the maximum level)",
                    usize::BITS
                ),
            )),
            _ => Ok(()),
        }
    }

    /// The number of levels used for a signal of `len` samples:
    /// `min(levels, dwt_max_level(len, F))`, or `dwt_max_level` itself when
    /// `levels` is `None`.
    pub fn levels_for(&self, len: usize) -> usize {
        let max = dwt_max_level(len, self.family.filter_len());
        self.levels.map_or(max, |l| l.min(max))
    }
}

/// `pywt.dwt_max_level(len, filter_len)`: ⌊log₂(len / (filter_len − 1))⌋,
/// the deepest level at which a band still has at least one filter's worth
/// of samples; 0 when `len < filter_len − 1` or `filter_len < 2`.
pub fn dwt_max_level(len: usize, filter_len: usize) -> usize {
    if filter_len < 2 || len < filter_len - 1 {
        return 0;
    }
    (len / (filter_len - 1)).ilog2() as usize
}

/// One level of the DWT (module docs), as `pywt.dwt(x, family, mode)`:
/// returns (cA, cD), each [`WaveletExtension::output_len`] long; both empty
/// for an empty input.
pub fn dwt(
    signal: &[f64],
    family: WaveletFamily,
    extension: WaveletExtension,
) -> (Vec<f64>, Vec<f64>) {
    let (mut approx, mut detail) = (Vec::new(), Vec::new());
    dwt_into(signal, family, extension, &mut approx, &mut detail);
    (approx, detail)
}

/// [`dwt`] into caller-owned buffers (cleared first; no allocation once they
/// have grown).
pub fn dwt_into(
    signal: &[f64],
    family: WaveletFamily,
    extension: WaveletExtension,
    approx: &mut Vec<f64>,
    detail: &mut Vec<f64>,
) {
    match family {
        WaveletFamily::Haar => dwt_kernel(
            signal,
            &HAAR_DEC_LO,
            &HAAR_DEC_HI,
            extension,
            approx,
            detail,
        ),
        WaveletFamily::Db4 => {
            dwt_kernel(signal, &DB4_DEC_LO, &DB4_DEC_HI, extension, approx, detail)
        }
    }
}

/// The filter bank for a filter length known at compile time (so the tap
/// loop is unrolled and free of bounds checks).
fn dwt_kernel<const F: usize>(
    signal: &[f64],
    lo: &[f64; F],
    hi: &[f64; F],
    extension: WaveletExtension,
    approx: &mut Vec<f64>,
    detail: &mut Vec<f64>,
) {
    approx.clear();
    detail.clear();
    let n = signal.len();
    if n == 0 {
        return;
    }
    let out_len = extension.output_len(n, F);
    let phase = extension.phase(F);
    approx.resize(out_len, 0.0);
    detail.resize(out_len, 0.0);
    for (o, (a_out, d_out)) in approx.iter_mut().zip(detail.iter_mut()).enumerate() {
        // cA[o] = Σ_j h[j]·x̃[i − j] with i = c + 2o.
        let i = phase + 2 * o;
        let (mut a, mut d) = (0.0, 0.0);
        // Interior (x̃[i − j] = x[i − j] for every tap) when the window
        // x[i + 1 − F ..= i] lies inside the signal.
        let window = if i + 1 >= F && i < n {
            signal[i + 1 - F..].first_chunk::<F>()
        } else {
            None
        };
        if let Some(w) = window {
            for j in 0..F {
                a += lo[j] * w[F - 1 - j];
                d += hi[j] * w[F - 1 - j];
            }
        } else {
            for j in 0..F {
                let v = extension.sample(signal, i as isize - j as isize);
                a += lo[j] * v;
                d += hi[j] * v;
            }
        }
        *a_out = a;
        *d_out = d;
    }
}

/// Multi-level DWT as `pywt.wavedec(x, family, mode, level)`, ordered
/// `[cA_L, cD_L, …, cD_1]` (L + 1 bands). `levels = None` means
/// [`dwt_max_level`]; a larger request is clamped to it (module docs), so
/// for a signal shorter than F − 1 the result is `[x]`.
pub fn wavedec(
    signal: &[f64],
    family: WaveletFamily,
    extension: WaveletExtension,
    levels: Option<usize>,
) -> Vec<Vec<f64>> {
    let max = dwt_max_level(signal.len(), family.filter_len());
    let levels = levels.map_or(max, |l| l.min(max));
    let mut details = Vec::with_capacity(levels);
    let mut approx = signal.to_vec();
    let mut next = Vec::new();
    for _ in 0..levels {
        let mut detail = Vec::new();
        dwt_into(&approx, family, extension, &mut next, &mut detail);
        std::mem::swap(&mut approx, &mut next);
        details.push(detail);
    }
    let mut bands = Vec::with_capacity(levels + 1);
    bands.push(approx);
    bands.extend(details.into_iter().rev());
    bands
}

/// Mean and population standard deviation (ddof = 0, two-pass as numpy) of
/// `band`; (0, 0) for an empty band.
pub fn mean_std(band: &[f64]) -> (f64, f64) {
    if band.is_empty() {
        return (0.0, 0.0);
    }
    let n = band.len() as f64;
    let mean = band.iter().sum::<f64>() / n;
    let var = band.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// The sub-band statistics of a decomposition (Kerimov 2024):
/// `[μ(b₀), σ(b₀), μ(b₁), σ(b₁), …]` for the bands in the given order
/// (`wavedec` order: cA_L first).
pub fn subband_stats(bands: &[Vec<f64>]) -> Vec<f64> {
    bands
        .iter()
        .flat_map(|b| {
            let (m, s) = mean_std(b);
            [m, s]
        })
        .collect()
}

/// D_WT for [`WaveletFeatures::SubbandStats`]: the L2 distance between two
/// sub-band-statistics vectors. The first two entries (the approximation)
/// are compared with each other; the rest (detail bands, coarsest first) are
/// aligned at their ends (finest level with finest level), and an entry only
/// one side has is compared with 0. Symmetric, ≥ 0, 0 for identical inputs;
/// never panics, never NaN (a non-finite result between different vectors
/// is +∞).
pub fn subband_distance(a: &[f64], b: &[f64]) -> f64 {
    if a.len() == b.len() {
        return guard_distance(squared_distance(a, b).sqrt(), a, b);
    }
    let (a_head, a_tail) = a.split_at(a.len().min(2));
    let (b_head, b_tail) = b.split_at(b.len().min(2));
    let head = padded_squared_distance(a_head, b_head, false);
    let tail = padded_squared_distance(a_tail, b_tail, true);
    guard_distance((head + tail).sqrt(), a, b)
}

/// D_WT for [`WaveletFeatures::Coefficients`]: the L2 distance between two
/// concatenated coefficient vectors, entries beyond the shorter one counted
/// as 0. Symmetric, ≥ 0, 0 for identical inputs; never panics, never NaN.
pub fn coefficient_distance(a: &[f64], b: &[f64]) -> f64 {
    guard_distance(padded_squared_distance(a, b, false).sqrt(), a, b)
}

/// Σ (a_i − b_i)² with the shorter slice padded by zeros, at its start
/// (`align_end`) or its end.
fn padded_squared_distance(a: &[f64], b: &[f64], align_end: bool) -> f64 {
    let (short, long) = if a.len() <= b.len() { (a, b) } else { (b, a) };
    let extra = long.len() - short.len();
    let (unmatched, matched) = if align_end {
        long.split_at(extra)
    } else {
        let (m, u) = long.split_at(short.len());
        (u, m)
    };
    squared_distance(short, matched) + unmatched.iter().map(|v| v * v).sum::<f64>()
}

/// Reusable buffers for [`Wavelet::prepare_with_scratch`].
#[derive(Clone, Debug, Default)]
pub struct WaveletScratch {
    approx: Vec<f64>,
    next: Vec<f64>,
    detail: Vec<f64>,
}

impl WaveletScratch {
    /// Empty buffers.
    pub fn new() -> Self {
        Self::default()
    }
}

/// WT: distance between multi-level DWT features (module docs give the exact
/// transform, features and distance). Smaller is more similar; symmetric.
#[derive(Clone, Debug)]
pub struct Wavelet {
    config: WaveletConfig,
}

impl Wavelet {
    /// A wavelet method with `config` (the filters are static tables).
    ///
    /// # Errors
    /// An invalid configuration ([`WaveletConfig::validate`]).
    pub fn new(config: WaveletConfig) -> Result<Self> {
        config.validate()?;
        Ok(Wavelet { config })
    }

    /// The configuration.
    pub fn config(&self) -> &WaveletConfig {
        &self.config
    }

    /// The decomposition of `signal` under this configuration
    /// (`[cA_L, cD_L, …, cD_1]`, L = [`WaveletConfig::levels_for`]).
    pub fn wavedec(&self, signal: &[f64]) -> Vec<Vec<f64>> {
        let c = &self.config;
        wavedec(signal, c.family, c.extension, c.levels)
    }

    /// The WT features of `signal` using the buffers of `scratch`: the twin
    /// of [`RecognitionMethod::prepare`]. For sub-band statistics no band is
    /// kept: each detail band's statistics are taken as it is produced.
    /// Features of signals with huge samples (near `f64::MAX`) may be
    /// infinite, never NaN.
    pub fn prepare_with_scratch(&self, signal: &Signal, scratch: &mut WaveletScratch) -> Features {
        let c = &self.config;
        let x = signal.values();
        // The transform and the statistics are positively homogeneous, so an
        // extreme signal (|S| outside about 10^±90) is computed at an exact
        // power-of-two scale and scaled back: no intermediate overflow, and
        // bit-identical features otherwise.
        let scale = safe_scale(max_abs(x));
        let WaveletScratch {
            approx,
            next,
            detail,
        } = scratch;
        approx.clear();
        approx.extend(x.iter().map(|v| v * scale));
        let mut features = match c.features {
            WaveletFeatures::Coefficients => {
                wavedec(approx, c.family, c.extension, c.levels).concat()
            }
            WaveletFeatures::SubbandStats => {
                let levels = c.levels_for(x.len());
                let mut features = vec![0.0; 2 * (levels + 1)];
                for level in 1..=levels {
                    dwt_into(approx, c.family, c.extension, next, detail);
                    std::mem::swap(approx, next);
                    // cD_level sits at band index levels − level + 1.
                    let at = 2 * (levels - level + 1);
                    let (m, s) = mean_std(detail);
                    features[at] = m;
                    features[at + 1] = s;
                }
                let (m, s) = mean_std(approx);
                features[0] = m;
                features[1] = s;
                features
            }
        };
        if scale != 1.0 {
            let unscale = 1.0 / scale;
            features.iter_mut().for_each(|v| *v *= unscale);
        }
        Features(features)
    }
}

impl RecognitionMethod for Wavelet {
    fn method(&self) -> Method {
        Method::Wavelet
    }

    fn prepare(&self, signal: &Signal) -> Features {
        thread_local! {
            static SCRATCH: std::cell::RefCell<WaveletScratch> = std::cell::RefCell::default();
        }
        SCRATCH.with(|s| match s.try_borrow_mut() {
            Ok(mut s) => self.prepare_with_scratch(signal, &mut s),
            Err(_) => self.prepare_with_scratch(signal, &mut WaveletScratch::new()),
        })
    }

    fn distance(&self, a: &Features, b: &Features) -> f64 {
        match self.config.features {
            WaveletFeatures::SubbandStats => subband_distance(a.as_slice(), b.as_slice()),
            WaveletFeatures::Coefficients => coefficient_distance(a.as_slice(), b.as_slice()),
        }
    }
}

#[cfg(test)]
mod tests;
