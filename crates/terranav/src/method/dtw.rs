//! DTW (Sakoe–Chiba 1978), DESIGN.md §3.
use super::{Features, Method, RecognitionMethod};
use crate::signal::Signal;

/// DTW with a Sakoe–Chiba band.
#[derive(Clone, Debug)]
pub struct Dtw {
    band_fraction: f64,
}

impl Dtw {
    /// DTW whose band is `band_fraction` of the signal length.
    pub fn new(band_fraction: f64) -> Self {
        Dtw { band_fraction }
    }
}

impl RecognitionMethod for Dtw {
    fn method(&self) -> Method {
        Method::Dtw
    }
    fn prepare(&self, signal: &Signal) -> Features {
        Features(signal.values().to_vec())
    }
    fn distance(&self, a: &Features, b: &Features) -> f64 {
        let _ = (a, b, self.band_fraction);
        unimplemented!("time-domain helper")
    }
}
