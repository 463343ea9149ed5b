//! DDTW (Keogh–Pazzani 2001), DESIGN.md §3.
use super::{Features, Method, RecognitionMethod};
use crate::signal::Signal;

/// DDTW: DTW on the derivative estimate.
#[derive(Clone, Debug)]
pub struct Ddtw {
    band_fraction: f64,
}

impl Ddtw {
    /// DDTW whose band is `band_fraction` of the signal length.
    pub fn new(band_fraction: f64) -> Self {
        Ddtw { band_fraction }
    }
}

impl RecognitionMethod for Ddtw {
    fn method(&self) -> Method {
        Method::Ddtw
    }
    fn prepare(&self, signal: &Signal) -> Features {
        let _ = signal;
        unimplemented!("time-domain helper")
    }
    fn distance(&self, a: &Features, b: &Features) -> f64 {
        let _ = (a, b, self.band_fraction);
        unimplemented!("time-domain helper")
    }
}
