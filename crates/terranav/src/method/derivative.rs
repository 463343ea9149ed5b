//! DM, the derivative method (DESIGN.md §3).
use super::{Features, Method, RecognitionMethod};
use crate::signal::Signal;

/// DM: AM on the Keogh–Pazzani derivative estimate.
#[derive(Clone, Copy, Debug, Default)]
pub struct Derivative;

impl RecognitionMethod for Derivative {
    fn method(&self) -> Method {
        Method::Derivative
    }
    fn prepare(&self, signal: &Signal) -> Features {
        let _ = signal;
        unimplemented!("time-domain helper")
    }
    fn distance(&self, a: &Features, b: &Features) -> f64 {
        let _ = (a, b);
        unimplemented!("time-domain helper")
    }
}
