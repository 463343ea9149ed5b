//! FT, the Fourier method (DESIGN.md §3).
use super::{Features, Method, RecognitionMethod};
use crate::signal::Signal;

/// FT: L2 distance between normalised magnitude spectra of the real FFT.
pub struct Fourier {}

impl Fourier {
    /// A Fourier method (FFT plans are cached per length).
    pub fn new() -> Self {
        Fourier {}
    }
}

impl Default for Fourier {
    fn default() -> Self {
        Self::new()
    }
}

impl RecognitionMethod for Fourier {
    fn method(&self) -> Method {
        Method::Fourier
    }
    fn prepare(&self, signal: &Signal) -> Features {
        let _ = signal;
        unimplemented!("spectral helper")
    }
    fn distance(&self, a: &Features, b: &Features) -> f64 {
        let _ = (a, b);
        unimplemented!("spectral helper")
    }
}
