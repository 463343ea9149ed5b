#![doc = include_str!("../README.md")]
//!
//! # Architecture
//!
//! The modules follow the data flow of the paper (§3.2–3.6), one folder per
//! stage that has several steps:
//!
//! ```text
//! frame ─▶ imagery ─▶ signal ─▶ method ─────▶ recognition ─▶ localization ─▶ nav ─▶ control
//!          (§3.2)     (eq. 1)   (D_k, §3.4)   (D_A, eq. 5)   (P*, κ, fix)    (EKF)   (§3.6)
//!                                  ▲                ▲              ▲
//!              family ─▶ adequacy ─┘ (w_k, eq. 3–6) │              │
//!              (eq. 2)                              └── io::base ──┘ (the reference base)
//! ```
//!
//! | module | what it holds |
//! |---|---|
//! | [`error`] | [`Error`]: every failure, naming the file, field or value |
//! | [`imagery`] | §3.2 by step: `grayscale`, `denoise`, `view` (geometric correction), `source` (inverse mapping), `area` (working area), `scale`, `normalize` (and quantisation), `represent` (brightness and orientation structural images), `patch` (the pose search's patch), `window`; [`ImageryConfig`] |
//! | [`signal`] | the structural signal S(t) = 𝔍{C_s} by a [`Linearization`] (eq. 1) |
//! | [`method`] | the six distances D_k (`amplitude`, `derivative`, `dtw`, `ddtw`, `fourier`, `wavelet`), shared `numeric` helpers, [`method::Member`] = (method, representation) |
//! | [`pipeline`] | [`SignalConfig`]: the frame → signals configuration (the §3.2 steps and a linearisation per method) a base records |
//! | [`family`] | artificial families Ω_h and perturbations of an image (eq. 2, §3.3) |
//! | [`adequacy`] | criteria C1–C5, Φ_k, M*, w_k (eq. 3–6; `criteria`, `score`, `paper` reproduces Tables 3–4, `evaluation`) |
//! | [`recognition`] | prepared features of every member, the integral distance D_A (eq. 5) |
//! | [`io`] | files: `frame`, `map` (GeoTIFF/PNG maps and their CRS), `tiff` (the windowed TIFF reader), `geotiff`, `route`, `footprint`, `limits` (input budgets), `plot`, and `base` (the SQLite reference base: `params`, `build`, `profile`, `fine`, `store`) |
//! | [`localization`] | the recogniser over a base: `query` (a frame → its hypotheses), `pose` (rotation × scale lattice), `coarse` (pyramid levels, stages 0–1), `guide` (offset hill climb), `recognizer` (shortlist, eq. 7), `prune` (exact lower bounds), `refine` (the metric fix), `ncc` (the baseline), `resample`, `sequential` (§3.6 gating along the route) |
//! | [`eval`] | the `terranav eval` harness: perturbed frames, every member, the ensemble and NCC |
//! | [`nav`] | the navigation filter: position/velocity, heading with magnetometer and gyro bias, fixes as observations |
//! | [`control`] | route following and cascaded control |
//! | [`sim`] | the closed-loop simulator: `camera` over a map, `sensors`, `vehicle`, `scenario` files, `report` |
//!
//! # Module graph
//!
//! Imports go one way only (tests and doc links aside):
//! `error` ← `imagery` ← `signal` ← `method` ← `pipeline` ←
//! {`family`, `recognition`} ← `adequacy` ← `io` ← `localization` ←
//! `eval`; `nav` (which needs only `error`) and `control` (nothing) are
//! independent of recognition, and `sim` alone joins them with
//! `localization`, `io` and `imagery`. `imagery` knows nothing of methods
//! or signals: the per-method choice of linearisation lives in
//! [`pipeline`].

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
pub mod pipeline;
pub mod recognition;
pub mod signal;
pub mod sim;

pub use error::{Error, Result};
pub use imagery::{GrayImage, ImageryConfig, ViewGeometry};
pub use method::{Features, Method, MethodConfig, Methods, RecognitionMethod};
pub use pipeline::SignalConfig;
pub use signal::{Linearization, Signal};
