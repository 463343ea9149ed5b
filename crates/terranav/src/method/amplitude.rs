//! AM, the amplitude method (DESIGN.md §3).
use super::{Features, Method, RecognitionMethod};
use crate::signal::Signal;

/// AM: RMS of S(t) − R(t) after bringing both to a common length.
#[derive(Clone, Copy, Debug, Default)]
pub struct Amplitude;

impl RecognitionMethod for Amplitude {
    fn method(&self) -> Method {
        Method::Amplitude
    }
    fn prepare(&self, signal: &Signal) -> Features {
        Features(signal.values().to_vec())
    }
    fn distance(&self, a: &Features, b: &Features) -> f64 {
        let _ = (a, b);
        unimplemented!("time-domain helper")
    }
}
