//! Navigation (paper §3.6): the position/velocity estimator that dead-reckons
//! from inertial data between checkpoint fixes and corrects at each accepted
//! fix ([`estimator`]), and route following over T = {P_1..P_N} with the
//! return along T⁻¹ and the position errors Δx, Δy, Δz ([`guidance`]).
//!
//! Independent of the simulator: the same [`Estimator`] can run on a real
//! vehicle's IMU, GNSS, barometer, magnetometer and camera fixes.
//!
//! Frame: local metres, x east, y north, z up (DESIGN.md §8).

pub mod estimator;
pub mod guidance;
pub mod heading;

pub use estimator::{Estimator, EstimatorConfig, Update, fix_sigma_m};
pub use guidance::{Guidance, Phase, ReturnMode, Target};
