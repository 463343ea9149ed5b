//! The six recognition methods D_k of the set M (paper §3.4):
//! `M = {M_AM, M_DM, M_DTW, M_DDTW, M_FT, M_WT}`.
//!
//! Every method implements [`RecognitionMethod`]: it prepares the features of
//! a structural signal once ([`RecognitionMethod::prepare`]) and compares two
//! prepared signals ([`RecognitionMethod::distance`]). A distance is ≥ 0, 0
//! for identical signals, and **smaller is more similar**. Definitions are in
//! DESIGN.md §3 and on each method's type.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::imagery::Representation;
use crate::signal::{Linearization, Signal};

pub mod amplitude;
pub mod ddtw;
pub mod derivative;
pub mod dtw;
pub mod fourier;
mod numeric;
pub mod wavelet;

pub use amplitude::Amplitude;
pub use ddtw::Ddtw;
pub use derivative::Derivative;
pub use dtw::Dtw;
pub use fourier::Fourier;
pub use wavelet::{Wavelet, WaveletConfig, WaveletExtension, WaveletFamily, WaveletFeatures};

/// One of the six recognition methods.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// AM, amplitude: RMS of S(t) − R(t) after bringing both to a common
    /// length. Smaller is better; symmetric.
    Amplitude,
    /// DM, derivative: AM on the Keogh–Pazzani derivative estimate. Smaller
    /// is better; symmetric.
    Derivative,
    /// DTW: dynamic time warping, squared-difference cost, square root at the
    /// end, Sakoe–Chiba band. Smaller is better; symmetric.
    Dtw,
    /// DDTW: DTW on the derivative estimate. Smaller is better; symmetric.
    Ddtw,
    /// FT: L2 distance between normalised magnitude spectra of the real FFT.
    /// Smaller is better; symmetric; unchanged by a circular shift.
    Fourier,
    /// WT: distance between multi-level DWT sub-band features. Smaller is
    /// better; symmetric.
    Wavelet,
}

impl Method {
    /// The six methods, in the paper's order.
    pub const ALL: [Method; 6] = [
        Method::Amplitude,
        Method::Derivative,
        Method::Dtw,
        Method::Ddtw,
        Method::Fourier,
        Method::Wavelet,
    ];

    /// Short code, as in the paper and on the command line: `am`, `dm`,
    /// `dtw`, `ddtw`, `ft`, `wt`.
    pub fn code(self) -> &'static str {
        match self {
            Method::Amplitude => "am",
            Method::Derivative => "dm",
            Method::Dtw => "dtw",
            Method::Ddtw => "ddtw",
            Method::Fourier => "ft",
            Method::Wavelet => "wt",
        }
    }

    /// The paper's label: `AM`, `DM`, `DTW`, `DDTW`, `FT`, `WT`.
    pub fn label(self) -> &'static str {
        match self {
            Method::Amplitude => "AM",
            Method::Derivative => "DM",
            Method::Dtw => "DTW",
            Method::Ddtw => "DDTW",
            Method::Fourier => "FT",
            Method::Wavelet => "WT",
        }
    }

    /// Default linearisation operator (DESIGN.md §2): FT on the row-major
    /// raster (its magnitude spectrum is nearly invariant to a translation of
    /// the frame), DTW/DDTW on projection profiles (warping absorbs the shift
    /// of the profiles), the pointwise methods and WT on the snake (no jumps
    /// at row ends).
    pub fn default_linearization(self) -> Linearization {
        match self {
            Method::Fourier => Linearization::Raster,
            Method::Dtw | Method::Ddtw => Linearization::Profiles,
            Method::Amplitude | Method::Derivative | Method::Wavelet => Linearization::Snake,
        }
    }

    /// Position in [`Method::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}

impl std::str::FromStr for Method {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        let lower = s.trim().to_ascii_lowercase();
        match lower.as_str() {
            "am" | "amplitude" => Ok(Method::Amplitude),
            "dm" | "derivative" => Ok(Method::Derivative),
            "dtw" => Ok(Method::Dtw),
            "ddtw" => Ok(Method::Ddtw),
            "ft" | "fourier" => Ok(Method::Fourier),
            "wt" | "wavelet" => Ok(Method::Wavelet),
            _ => Err(Error::UnknownMethod {
                name: s.to_string(),
            }),
        }
    }
}

/// Parses a comma-separated list of methods, or `all`.
///
/// # Errors
/// [`Error::UnknownMethod`] for a name not among the six,
/// [`Error::DuplicateMethod`] for a name given twice, [`Error::InvalidParameter`]
/// for an empty list.
pub fn parse_methods(list: &str) -> Result<Vec<Method>> {
    if list.trim().eq_ignore_ascii_case("all") {
        return Ok(Method::ALL.to_vec());
    }
    let mut methods = Vec::new();
    for name in list.split(',') {
        let method: Method = name.parse()?;
        if methods.contains(&method) {
            return Err(Error::DuplicateMethod {
                name: name.trim().to_string(),
            });
        }
        methods.push(method);
    }
    if methods.is_empty() {
        return Err(Error::invalid(
            "methods",
            list,
            "name at least one method, or all",
        ));
    }
    Ok(methods)
}

/// A member of the ensemble (docs/design.md §10): a recognition method on
/// one representation of the structural image. The paper's six members are
/// the six methods on brightness.
/// Serialised as its code (`"am"`, `"am-o"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub struct Member {
    /// The distance D_k.
    pub method: Method,
    /// What the signals it compares are made from.
    pub representation: Representation,
}

impl From<Method> for Member {
    /// The method on brightness (the paper's member).
    fn from(method: Method) -> Member {
        Member {
            method,
            representation: Representation::Brightness,
        }
    }
}

impl Member {
    /// The members of `methods` on each of `representations`, representation
    /// by representation.
    pub fn product(methods: &[Method], representations: &[Representation]) -> Vec<Member> {
        Member::select(methods, methods, representations)
    }

    /// The members of a base or an assessment: `methods` on brightness and
    /// those of `methods` that are also in `orientation_methods` on
    /// orientation, for each of `representations` in order.
    pub fn select(
        methods: &[Method],
        orientation_methods: &[Method],
        representations: &[Representation],
    ) -> Vec<Member> {
        representations
            .iter()
            .flat_map(|&representation| {
                methods
                    .iter()
                    .filter(move |m| {
                        representation == Representation::Brightness
                            || orientation_methods.contains(m)
                    })
                    .map(move |&method| Member {
                        method,
                        representation,
                    })
            })
            .collect()
    }

    /// `AM` on brightness, `AM-O` on orientation.
    pub fn label(self) -> String {
        match self.representation {
            Representation::Brightness => self.method.label().to_string(),
            Representation::Orientation => format!("{}-O", self.method.label()),
        }
    }

    /// `am` on brightness, `am-o` on orientation.
    pub fn code(self) -> String {
        match self.representation {
            Representation::Brightness => self.method.code().to_string(),
            Representation::Orientation => format!("{}-o", self.method.code()),
        }
    }
}

impl std::str::FromStr for Member {
    type Err = Error;
    /// `am` (brightness) or `am-o` (orientation), any method code.
    fn from_str(s: &str) -> Result<Self> {
        let t = s.trim();
        match t.strip_suffix("-o").or_else(|| t.strip_suffix("-O")) {
            Some(m) => Ok(Member {
                method: m.parse()?,
                representation: Representation::Orientation,
            }),
            None => Ok(Member::from(t.parse::<Method>()?)),
        }
    }
}

impl From<Member> for String {
    fn from(m: Member) -> String {
        m.code()
    }
}

impl TryFrom<String> for Member {
    type Error = Error;
    fn try_from(s: String) -> Result<Member> {
        s.parse()
    }
}

impl std::fmt::Display for Member {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.label())
    }
}

/// One value per member (method × representation); serialised as
/// `{brightness = {am = …, …}, orientation = {am = …, …}}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerMember<T> {
    /// The six methods on brightness.
    pub brightness: PerMethod<T>,
    /// The six methods on orientation.
    pub orientation: PerMethod<T>,
}

impl<T> PerMember<T> {
    /// Builds the value of each member from `f`.
    pub fn from_fn(mut f: impl FnMut(Member) -> T) -> Self {
        PerMember {
            brightness: PerMethod::from_fn(|method| {
                f(Member {
                    method,
                    representation: Representation::Brightness,
                })
            }),
            orientation: PerMethod::from_fn(|method| {
                f(Member {
                    method,
                    representation: Representation::Orientation,
                })
            }),
        }
    }

    /// The value of `member`.
    pub fn get(&self, member: impl Into<Member>) -> &T {
        let m = member.into();
        match m.representation {
            Representation::Brightness => self.brightness.get(m.method),
            Representation::Orientation => self.orientation.get(m.method),
        }
    }

    /// The value of `member`, mutably.
    pub fn get_mut(&mut self, member: impl Into<Member>) -> &mut T {
        let m = member.into();
        match m.representation {
            Representation::Brightness => self.brightness.get_mut(m.method),
            Representation::Orientation => self.orientation.get_mut(m.method),
        }
    }
}

/// One value per method, indexed by [`Method`]; serialised as a map keyed by
/// the method codes (`am = …`, `dtw = …`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerMethod<T> {
    /// AM.
    pub am: T,
    /// DM.
    pub dm: T,
    /// DTW.
    pub dtw: T,
    /// DDTW.
    pub ddtw: T,
    /// FT.
    pub ft: T,
    /// WT.
    pub wt: T,
}

impl<T> PerMethod<T> {
    /// Builds the value of each method from `f`.
    pub fn from_fn(mut f: impl FnMut(Method) -> T) -> Self {
        PerMethod {
            am: f(Method::Amplitude),
            dm: f(Method::Derivative),
            dtw: f(Method::Dtw),
            ddtw: f(Method::Ddtw),
            ft: f(Method::Fourier),
            wt: f(Method::Wavelet),
        }
    }

    /// The value of `method`.
    pub fn get(&self, method: Method) -> &T {
        match method {
            Method::Amplitude => &self.am,
            Method::Derivative => &self.dm,
            Method::Dtw => &self.dtw,
            Method::Ddtw => &self.ddtw,
            Method::Fourier => &self.ft,
            Method::Wavelet => &self.wt,
        }
    }

    /// The value of `method`, mutably.
    pub fn get_mut(&mut self, method: Method) -> &mut T {
        match method {
            Method::Amplitude => &mut self.am,
            Method::Derivative => &mut self.dm,
            Method::Dtw => &mut self.dtw,
            Method::Ddtw => &mut self.ddtw,
            Method::Fourier => &mut self.ft,
            Method::Wavelet => &mut self.wt,
        }
    }
}

impl<T: Default> Default for PerMethod<T> {
    fn default() -> Self {
        PerMethod::from_fn(|_| T::default())
    }
}

/// Prepared features of one structural signal for one method: the series
/// itself (AM, DTW), its derivative (DM, DDTW), the normalised magnitude
/// spectrum (FT) or the wavelet features (WT). What a reference base stores.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Features(pub Vec<f64>);

impl Features {
    /// The feature values.
    pub fn as_slice(&self) -> &[f64] {
        &self.0
    }
}

/// A recognition method D_k: prepare once per signal, compare prepared pairs.
pub trait RecognitionMethod: Send + Sync {
    /// Which of the six this is.
    fn method(&self) -> Method;

    /// Prepares the features of `signal` (once per signal).
    fn prepare(&self, signal: &Signal) -> Features;

    /// [`Self::prepare`] of a signal no one needs afterwards (a method whose
    /// features are the samples themselves takes them instead of copying).
    fn prepare_owned(&self, signal: Signal) -> Features {
        self.prepare(&signal)
    }

    /// D_k between two prepared signals: ≥ 0, 0 for identical inputs, smaller
    /// is more similar. Never NaN for features made by [`Self::prepare`].
    fn distance(&self, a: &Features, b: &Features) -> f64;

    /// Prepares both signals and returns their distance.
    fn distance_signals(&self, a: &Signal, b: &Signal) -> f64 {
        self.distance(&self.prepare(a), &self.prepare(b))
    }
}

/// Parameters of the methods that have any.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MethodConfig {
    /// Sakoe–Chiba band of DTW and DDTW as a fraction of the signal length
    /// (0.1 = 10 %); 1.0 is unconstrained DTW.
    pub dtw_band_fraction: f64,
    /// Wavelet family, extension, levels and features of WT.
    pub wavelet: WaveletConfig,
}

impl Default for MethodConfig {
    fn default() -> Self {
        MethodConfig {
            dtw_band_fraction: 0.1,
            wavelet: WaveletConfig::default(),
        }
    }
}

impl MethodConfig {
    /// Checks every field's range.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        if !(self.dtw_band_fraction > 0.0 && self.dtw_band_fraction <= 1.0) {
            return Err(Error::invalid(
                "dtw_band_fraction",
                self.dtw_band_fraction,
                "must be in (0, 1]",
            ));
        }
        self.wavelet.validate()
    }
}

/// The six methods, configured: one instance each.
pub struct Methods {
    amplitude: Amplitude,
    derivative: Derivative,
    dtw: Dtw,
    ddtw: Ddtw,
    fourier: Fourier,
    wavelet: Wavelet,
}

impl Methods {
    /// Configures all six methods.
    ///
    /// # Errors
    /// An invalid [`MethodConfig`].
    pub fn new(config: &MethodConfig) -> Result<Self> {
        config.validate()?;
        Ok(Methods {
            amplitude: Amplitude,
            derivative: Derivative,
            dtw: Dtw::new(config.dtw_band_fraction),
            ddtw: Ddtw::new(config.dtw_band_fraction),
            fourier: Fourier::new(),
            wavelet: Wavelet::new(config.wavelet.clone())?,
        })
    }

    /// The instance of `method`.
    pub fn get(&self, method: Method) -> &dyn RecognitionMethod {
        match method {
            Method::Amplitude => &self.amplitude,
            Method::Derivative => &self.derivative,
            Method::Dtw => &self.dtw,
            Method::Ddtw => &self.ddtw,
            Method::Fourier => &self.fourier,
            Method::Wavelet => &self.wavelet,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn method_codes_round_trip_and_index_matches_all() {
        for (i, m) in Method::ALL.into_iter().enumerate() {
            assert_eq!(m.code().parse::<Method>().unwrap(), m);
            assert_eq!(m.label().parse::<Method>().unwrap(), m);
            assert_eq!(m.index(), i);
        }
    }

    #[test]
    fn method_lists_reject_unknown_duplicate_and_empty_names() {
        assert_eq!(parse_methods("all").unwrap(), Method::ALL.to_vec());
        assert_eq!(
            parse_methods("ft, wt").unwrap(),
            vec![Method::Fourier, Method::Wavelet]
        );
        assert!(
            matches!(parse_methods("am,sift"), Err(Error::UnknownMethod { name }) if name == "sift")
        );
        assert!(matches!(
            parse_methods("dtw,DTW"),
            Err(Error::DuplicateMethod { .. })
        ));
        assert!(matches!(
            parse_methods(""),
            Err(Error::UnknownMethod { .. })
        ));
    }
}
