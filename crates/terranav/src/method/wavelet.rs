//! WT, the wavelet method (DESIGN.md §3).
use serde::{Deserialize, Serialize};

use super::{Features, Method, RecognitionMethod};
use crate::error::Result;
use crate::signal::Signal;

/// Wavelet family.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WaveletFamily {
    /// Haar (db1).
    #[default]
    Haar,
    /// Daubechies-4 (db4, 8 taps).
    Db4,
}

/// Signal extension at the borders.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WaveletExtension {
    /// PyWavelets `periodization`.
    #[default]
    Periodization,
    /// PyWavelets `symmetric`.
    Symmetric,
}

/// What WT compares.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WaveletFeatures {
    /// Mean and standard deviation of each detail band and the approximation.
    #[default]
    SubbandStats,
    /// The full coefficient vectors.
    Coefficients,
}

/// Parameters of WT.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WaveletConfig {
    /// Wavelet family.
    pub family: WaveletFamily,
    /// Extension mode.
    pub extension: WaveletExtension,
    /// Decomposition levels; `None` = the maximum useful level.
    pub levels: Option<usize>,
    /// Features compared.
    pub features: WaveletFeatures,
}

impl WaveletConfig {
    /// Checks the ranges.
    ///
    /// # Errors
    /// [`crate::Error::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        Ok(())
    }
}

/// WT: distance between multi-level DWT sub-band features.
pub struct Wavelet {
    config: WaveletConfig,
}

impl Wavelet {
    /// A wavelet method.
    ///
    /// # Errors
    /// An invalid configuration.
    pub fn new(config: WaveletConfig) -> Result<Self> {
        config.validate()?;
        Ok(Wavelet { config })
    }
}

impl RecognitionMethod for Wavelet {
    fn method(&self) -> Method {
        Method::Wavelet
    }
    fn prepare(&self, signal: &Signal) -> Features {
        let _ = (signal, &self.config);
        unimplemented!("spectral helper")
    }
    fn distance(&self, a: &Features, b: &Features) -> f64 {
        let _ = (a, b);
        unimplemented!("spectral helper")
    }
}
