#![doc = include_str!("../README.md")]
//!
//! # Pipeline types, in data-flow order
//!
//! 1. [`imagery`]: a frame ([`imagery::GrayImage`]) → the corrected, scaled
//!    working area C_s, configured by [`imagery::SignalConfig`] (§3.2).
//! 2. [`signal`]: the structural signal [`signal::Signal`] S(t) = 𝔍{C_s}
//!    by a [`signal::Linearization`] (eq. 1).
//! 3. [`method`]: the six distances D_k, one [`method::RecognitionMethod`]
//!    each, selected by [`method::Method`] (§3.4).
//! 4. [`family`]: artificial families Ω_h of a base image (eq. 2).
//! 5. [`adequacy`]: criteria C1–C5, Φ_k, M*, w_k (eq. 3–6).
//! 6. [`recognition`]: the integral distance D_A (eq. 5).
//! 7. [`io`]: image files, plots.
//! 8. [`nav`], [`control`], [`sim`]: the closed loop of §3.6 — estimator,
//!    route following, cascaded control, and the simulator over a real
//!    orthophoto.

pub mod adequacy;
pub mod control;
pub mod error;
pub mod eval;
pub mod family;
pub mod imagery;
pub mod io;
pub mod localization;
pub mod method;
pub mod nav;
pub mod recognition;
pub mod signal;
pub mod sim;

pub use error::{Error, Result};
pub use imagery::{GrayImage, SignalConfig, ViewGeometry};
pub use method::{Features, Method, MethodConfig, Methods, RecognitionMethod};
pub use signal::{Linearization, Signal};
