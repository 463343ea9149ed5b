//! Sensors: IMU (accelerometer and yaw gyro, bias and white noise by
//! grade), barometer (noise and a drifting bias), magnetometer heading
//! (noise and a constant bias), GNSS (white noise) until its loss.
//!
//! The accelerometer measures in the body-level frame (forward, right, up):
//! a_m = Rᵀ(ψ)·a + b + n; the navigation rotates it back with its own
//! heading estimate, so a heading error leaks into the dead reckoning.

use rand::Rng;
use serde::{Deserialize, Serialize};

/// A standard normal sample (Box–Muller).
pub fn normal(rng: &mut impl Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// IMU grade: accelerometer bias (1σ, drawn per run) and white noise,
/// gyro bias and white noise.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ImuGrade {
    /// No error at all (tests).
    Perfect,
    /// Consumer MEMS: bias 0.05 m/s² (≈ 5 mg), noise 0.003 m/s²/√Hz; gyro
    /// bias 0.1 °/s, noise 0.01 °/s/√Hz.
    #[default]
    Consumer,
    /// Industrial MEMS: bias 0.01 m/s², noise 0.001 m/s²/√Hz; gyro 0.02 °/s,
    /// 0.005 °/s/√Hz.
    Industrial,
    /// Tactical: bias 0.002 m/s², noise 0.0005 m/s²/√Hz; gyro 0.002 °/s,
    /// 0.002 °/s/√Hz.
    Tactical,
}

/// Numbers of an [`ImuGrade`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuSpec {
    /// Accelerometer bias 1σ, m/s².
    pub accel_bias_m_s2: f64,
    /// Accelerometer white noise, m/s²/√Hz.
    pub accel_noise_m_s2_rthz: f64,
    /// Gyro bias 1σ, deg/s.
    pub gyro_bias_deg_s: f64,
    /// Gyro white noise, deg/s/√Hz.
    pub gyro_noise_deg_s_rthz: f64,
}

impl ImuGrade {
    /// The grade's numbers.
    pub fn spec(self) -> ImuSpec {
        let (ab, an, gb, gn) = match self {
            ImuGrade::Perfect => (0.0, 0.0, 0.0, 0.0),
            ImuGrade::Consumer => (0.05, 0.003, 0.1, 0.01),
            ImuGrade::Industrial => (0.01, 0.001, 0.02, 0.005),
            ImuGrade::Tactical => (0.002, 0.0005, 0.002, 0.002),
        };
        ImuSpec {
            accel_bias_m_s2: ab,
            accel_noise_m_s2_rthz: an,
            gyro_bias_deg_s: gb,
            gyro_noise_deg_s_rthz: gn,
        }
    }
}

/// The IMU with its biases for one run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Imu {
    /// Numbers.
    pub spec: ImuSpec,
    /// Accelerometer bias (forward, right, up), m/s².
    pub accel_bias_m_s2: [f64; 3],
    /// Gyro yaw-rate bias, deg/s.
    pub gyro_bias_deg_s: f64,
}

impl Imu {
    /// An IMU of `grade` with biases drawn from `rng`.
    pub fn new(grade: ImuGrade, rng: &mut impl Rng) -> Self {
        let spec = grade.spec();
        Imu {
            spec,
            accel_bias_m_s2: [
                spec.accel_bias_m_s2 * normal(rng),
                spec.accel_bias_m_s2 * normal(rng),
                spec.accel_bias_m_s2 * normal(rng),
            ],
            gyro_bias_deg_s: spec.gyro_bias_deg_s * normal(rng),
        }
    }

    /// Measured acceleration (forward, right, up) for the true local
    /// acceleration `accel_m_s2` at heading `heading_deg`, sampled over
    /// `dt_s`.
    pub fn accel(
        &self,
        accel_m_s2: [f64; 3],
        heading_deg: f64,
        dt_s: f64,
        rng: &mut impl Rng,
    ) -> [f64; 3] {
        let body = body_from_local(accel_m_s2, heading_deg);
        let sd = self.spec.accel_noise_m_s2_rthz / dt_s.sqrt();
        [
            body[0] + self.accel_bias_m_s2[0] + sd * normal(rng),
            body[1] + self.accel_bias_m_s2[1] + sd * normal(rng),
            body[2] + self.accel_bias_m_s2[2] + sd * normal(rng),
        ]
    }

    /// Measured yaw rate, deg/s.
    pub fn yaw_rate(&self, yaw_rate_deg_s: f64, dt_s: f64, rng: &mut impl Rng) -> f64 {
        yaw_rate_deg_s
            + self.gyro_bias_deg_s
            + self.spec.gyro_noise_deg_s_rthz / dt_s.sqrt() * normal(rng)
    }
}

/// (forward, right, up) of a local (east, north, up) vector at a heading.
pub fn body_from_local(v: [f64; 3], heading_deg: f64) -> [f64; 3] {
    let (s, c) = heading_deg.to_radians().sin_cos();
    [v[0] * s + v[1] * c, v[0] * c - v[1] * s, v[2]]
}

/// Local (east, north, up) of a (forward, right, up) vector at a heading.
pub fn local_from_body(v: [f64; 3], heading_deg: f64) -> [f64; 3] {
    let (s, c) = heading_deg.to_radians().sin_cos();
    [v[0] * s + v[1] * c, v[0] * c - v[1] * s, v[2]]
}

/// Barometer: height above the home ground plus a random-walk bias and
/// white noise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Baro {
    /// White noise 1σ, metres.
    pub sigma_m: f64,
    /// Bias random walk, m/√s.
    pub drift_m_rts: f64,
    bias_m: f64,
}

impl Baro {
    /// A barometer with zero initial bias.
    pub fn new(sigma_m: f64, drift_m_rts: f64) -> Self {
        Baro {
            sigma_m,
            drift_m_rts,
            bias_m: 0.0,
        }
    }

    /// Advances the bias by `dt_s` and measures the height `z_m`.
    pub fn measure(&mut self, z_m: f64, dt_s: f64, rng: &mut impl Rng) -> f64 {
        self.bias_m += self.drift_m_rts * dt_s.sqrt() * normal(rng);
        z_m + self.bias_m + self.sigma_m * normal(rng)
    }
}

/// Magnetometer heading: constant bias drawn per run plus white noise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Magnetometer {
    /// White noise 1σ, degrees.
    pub sigma_deg: f64,
    /// This run's bias, degrees.
    pub bias_deg: f64,
}

impl Magnetometer {
    /// A magnetometer with its bias drawn with 1σ `bias_sigma_deg`.
    pub fn new(sigma_deg: f64, bias_sigma_deg: f64, rng: &mut impl Rng) -> Self {
        Magnetometer {
            sigma_deg,
            bias_deg: bias_sigma_deg * normal(rng),
        }
    }

    /// Measured heading, degrees in [0, 360).
    pub fn measure(&self, heading_deg: f64, rng: &mut impl Rng) -> f64 {
        (heading_deg + self.bias_deg + self.sigma_deg * normal(rng)).rem_euclid(360.0)
    }
}

/// GNSS position with white noise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gnss {
    /// Horizontal 1σ per axis, metres.
    pub sigma_h_m: f64,
    /// Vertical 1σ, metres.
    pub sigma_v_m: f64,
}

impl Gnss {
    /// Measured position.
    pub fn measure(&self, p: [f64; 3], rng: &mut impl Rng) -> [f64; 3] {
        [
            p[0] + self.sigma_h_m * normal(rng),
            p[1] + self.sigma_h_m * normal(rng),
            p[2] + self.sigma_v_m * normal(rng),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn body_and_local_are_inverse() {
        for h in [0.0, 30.0, 90.0, 181.0, 300.0] {
            let v = [1.0, -2.0, 3.0];
            let b = body_from_local(v, h);
            let l = local_from_body(b, h);
            for i in 0..3 {
                assert!((l[i] - v[i]).abs() < 1e-12);
            }
        }
        // Heading east: east is forward.
        let b = body_from_local([1.0, 0.0, 0.0], 90.0);
        assert!((b[0] - 1.0).abs() < 1e-12 && b[1].abs() < 1e-12);
    }
}
