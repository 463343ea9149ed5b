//! Point-mass multicopter: the commanded acceleration (thrust, limited,
//! first-order lag) plus linear drag against the air, with a speed limit;
//! yaw follows the commanded heading at a limited rate; roll and pitch are
//! those that tilt the thrust to the horizontal acceleration commanded.
//! Wind: a mean vector plus gusts, a first-order Gauss–Markov process per
//! horizontal axis (a Dryden-like spectrum with one time constant).

use rand::Rng;

use super::sensors::normal;

/// Gravity, m/s².
pub const G_M_S2: f64 = 9.80665;

/// Vehicle parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleParams {
    /// Largest thrust acceleration, horizontal norm and vertical, m/s².
    pub max_accel_m_s2: f64,
    /// Largest ground speed, m/s.
    pub max_speed_m_s: f64,
    /// Linear drag coefficient, 1/s (a_drag = k·(wind − v)).
    pub drag_1_s: f64,
    /// Time constant of the thrust response, s.
    pub thrust_lag_s: f64,
    /// Largest yaw rate, deg/s.
    pub max_yaw_rate_deg_s: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        VehicleParams {
            max_accel_m_s2: 3.0,
            max_speed_m_s: 15.0,
            drag_1_s: 0.1,
            thrust_lag_s: 0.1,
            max_yaw_rate_deg_s: 45.0,
        }
    }
}

/// Wind: mean plus Gauss–Markov gusts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wind {
    /// Mean wind (towards), east and north, m/s.
    pub mean_m_s: [f64; 2],
    /// Stationary 1σ of the gusts per axis, m/s.
    pub gust_sigma_m_s: f64,
    /// Correlation time of the gusts, s.
    pub gust_tau_s: f64,
    gust: [f64; 2],
}

impl Wind {
    /// Wind with zero initial gust.
    pub fn new(mean_m_s: [f64; 2], gust_sigma_m_s: f64, gust_tau_s: f64) -> Self {
        Wind {
            mean_m_s,
            gust_sigma_m_s,
            gust_tau_s,
            gust: [0.0; 2],
        }
    }

    /// Advances the gusts by `dt_s` (exact discretisation) and returns the
    /// wind velocity (x, y, 0).
    pub fn step(&mut self, dt_s: f64, rng: &mut impl Rng) -> [f64; 3] {
        if self.gust_sigma_m_s > 0.0 && self.gust_tau_s > 0.0 {
            let phi = (-dt_s / self.gust_tau_s).exp();
            let q = self.gust_sigma_m_s * (1.0 - phi * phi).sqrt();
            for g in &mut self.gust {
                *g = phi * *g + q * normal(rng);
            }
        }
        [
            self.mean_m_s[0] + self.gust[0],
            self.mean_m_s[1] + self.gust[1],
            0.0,
        ]
    }
}

/// True state of the vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vehicle {
    /// Parameters.
    pub params: VehicleParams,
    /// Position, metres (z above ground).
    pub position_m: [f64; 3],
    /// Velocity, m/s.
    pub velocity_m_s: [f64; 3],
    /// Total acceleration of the last step, m/s².
    pub accel_m_s2: [f64; 3],
    /// Thrust acceleration (after the lag), m/s².
    pub thrust_m_s2: [f64; 3],
    /// Heading, degrees clockwise from north.
    pub heading_deg: f64,
    /// Yaw rate of the last step, deg/s.
    pub yaw_rate_deg_s: f64,
}

impl Vehicle {
    /// At rest at `position_m` with `heading_deg`.
    pub fn new(params: VehicleParams, position_m: [f64; 3], heading_deg: f64) -> Self {
        Vehicle {
            params,
            position_m,
            velocity_m_s: [0.0; 3],
            accel_m_s2: [0.0; 3],
            thrust_m_s2: [0.0; 3],
            heading_deg,
            yaw_rate_deg_s: 0.0,
        }
    }

    /// One step of `dt_s` with the acceleration command `accel_cmd_m_s2`,
    /// heading command and the wind velocity.
    pub fn step(
        &mut self,
        dt_s: f64,
        accel_cmd_m_s2: [f64; 3],
        heading_cmd_deg: f64,
        wind_m_s: [f64; 3],
    ) {
        let p = self.params;
        let cmd = crate::control::limit_accel(accel_cmd_m_s2, p.max_accel_m_s2);
        let alpha = if p.thrust_lag_s > 0.0 {
            (dt_s / p.thrust_lag_s).min(1.0)
        } else {
            1.0
        };
        let mut a = [0.0; 3];
        for i in 0..3 {
            self.thrust_m_s2[i] += alpha * (cmd[i] - self.thrust_m_s2[i]);
            a[i] = self.thrust_m_s2[i] + p.drag_1_s * (wind_m_s[i] - self.velocity_m_s[i]);
        }
        let mut v = [0.0; 3];
        for i in 0..3 {
            v[i] = self.velocity_m_s[i] + a[i] * dt_s;
        }
        let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if speed > p.max_speed_m_s {
            for vi in &mut v {
                *vi *= p.max_speed_m_s / speed;
            }
        }
        for i in 0..3 {
            // The acceleration actually realised (after the speed limit).
            a[i] = (v[i] - self.velocity_m_s[i]) / dt_s;
            self.position_m[i] += 0.5 * (self.velocity_m_s[i] + v[i]) * dt_s;
        }
        self.velocity_m_s = v;
        if self.position_m[2] < 0.0 {
            self.position_m[2] = 0.0;
            self.velocity_m_s[2] = self.velocity_m_s[2].max(0.0);
            a[2] = 0.0;
        }
        self.accel_m_s2 = a;
        let err = crate::nav::estimator::wrap_deg(heading_cmd_deg - self.heading_deg);
        let max = p.max_yaw_rate_deg_s * dt_s;
        let turn = err.clamp(-max, max);
        self.heading_deg = (self.heading_deg + turn).rem_euclid(360.0);
        self.yaw_rate_deg_s = turn / dt_s;
    }

    /// Roll and pitch (degrees; right side down and nose up positive) that
    /// tilt the thrust to its horizontal component.
    pub fn roll_pitch_deg(&self) -> (f64, f64) {
        let (s, c) = self.heading_deg.to_radians().sin_cos();
        let (ax, ay) = (self.thrust_m_s2[0], self.thrust_m_s2[1]);
        let forward = ax * s + ay * c;
        let right = ax * c - ay * s;
        let up = G_M_S2 + self.thrust_m_s2[2];
        (
            right.atan2(up).to_degrees(),
            (-forward).atan2(up).to_degrees(),
        )
    }
}
