//! Flight control (paper §3.6: "the resulting errors are used to generate
//! control actions"): a cascaded position → velocity → acceleration
//! controller. The position loop turns the error to the setpoint into a
//! velocity command (P, limited to the speed limit horizontally and
//! `max_climb_m_s` vertically); the velocity loop turns the velocity error
//! into an acceleration command (PID with anti-windup, limited to
//! `max_accel_m_s2` horizontally and vertically).

/// One PID channel with output and integrator limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pid {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain, 1/s.
    pub ki: f64,
    /// Derivative gain, s (on the error).
    pub kd: f64,
    /// |integral term| limit (output units).
    pub integral_limit: f64,
    integral: f64,
    last_error: Option<f64>,
}

impl Pid {
    /// A channel with gains and integral-term limit.
    pub fn new(kp: f64, ki: f64, kd: f64, integral_limit: f64) -> Self {
        Pid {
            kp,
            ki,
            kd,
            integral_limit,
            integral: 0.0,
            last_error: None,
        }
    }

    /// Output for `error` after `dt_s`; the integral is clamped so that its
    /// term stays within ±`integral_limit`.
    pub fn step(&mut self, error: f64, dt_s: f64) -> f64 {
        if !(error.is_finite() && dt_s.is_finite() && dt_s > 0.0) {
            return 0.0;
        }
        if self.ki > 0.0 {
            let lim = self.integral_limit / self.ki;
            self.integral = (self.integral + error * dt_s).clamp(-lim, lim);
        }
        let derivative = self.last_error.map_or(0.0, |e| (error - e) / dt_s);
        self.last_error = Some(error);
        self.kp * error + self.ki * self.integral + self.kd * derivative
    }
}

/// Limits and gains of the cascade.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig {
    /// Position loop gain, 1/s.
    pub position_gain_1_s: f64,
    /// Velocity loop gain, 1/s.
    pub velocity_gain_1_s: f64,
    /// Velocity loop integral gain, 1/s².
    pub velocity_integral_1_s2: f64,
    /// Largest horizontal and vertical acceleration command, m/s².
    pub max_accel_m_s2: f64,
    /// Largest climb or descent rate, m/s.
    pub max_climb_m_s: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            position_gain_1_s: 0.8,
            velocity_gain_1_s: 2.0,
            velocity_integral_1_s2: 0.3,
            max_accel_m_s2: 2.5,
            max_climb_m_s: 3.0,
        }
    }
}

/// Cascaded position → velocity → acceleration controller.
#[derive(Clone, Debug)]
pub struct Controller {
    config: ControllerConfig,
    velocity: [Pid; 3],
}

impl Controller {
    /// A controller.
    pub fn new(config: ControllerConfig) -> Self {
        let pid = Pid::new(
            config.velocity_gain_1_s,
            config.velocity_integral_1_s2,
            0.0,
            0.5 * config.max_accel_m_s2,
        );
        Controller {
            config,
            velocity: [pid; 3],
        }
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// Velocity command for the position error `delta_m` (setpoint −
    /// estimate) with horizontal speed limit `speed_m_s`.
    pub fn velocity_command(&self, delta_m: [f64; 3], speed_m_s: f64) -> [f64; 3] {
        let k = self.config.position_gain_1_s;
        let mut v = [k * delta_m[0], k * delta_m[1], k * delta_m[2]];
        let h = v[0].hypot(v[1]);
        if h > speed_m_s && h > 0.0 {
            v[0] *= speed_m_s / h;
            v[1] *= speed_m_s / h;
        }
        v[2] = v[2].clamp(-self.config.max_climb_m_s, self.config.max_climb_m_s);
        v
    }

    /// Acceleration command (local frame, m/s²) for the position error
    /// `delta_m` to the setpoint and the velocity estimate `velocity_m_s`.
    pub fn step(
        &mut self,
        delta_m: [f64; 3],
        velocity_m_s: [f64; 3],
        speed_m_s: f64,
        dt_s: f64,
    ) -> [f64; 3] {
        let v_cmd = self.velocity_command(delta_m, speed_m_s);
        let mut a = [0.0; 3];
        for i in 0..3 {
            a[i] = self.velocity[i].step(v_cmd[i] - velocity_m_s[i], dt_s);
        }
        limit_accel(a, self.config.max_accel_m_s2)
    }
}

/// Clamps the horizontal norm and the vertical component to `max_m_s2`.
pub fn limit_accel(mut a: [f64; 3], max_m_s2: f64) -> [f64; 3] {
    let h = a[0].hypot(a[1]);
    if h > max_m_s2 && h > 0.0 {
        a[0] *= max_m_s2 / h;
        a[1] *= max_m_s2 / h;
    }
    a[2] = a[2].clamp(-max_m_s2, max_m_s2);
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pid_integrates_and_clamps() {
        let mut p = Pid::new(1.0, 1.0, 0.0, 0.5);
        let mut out = 0.0;
        for _ in 0..100 {
            out = p.step(1.0, 0.1);
        }
        // 1·1 + integral term clamped at 0.5.
        assert!((out - 1.5).abs() < 1e-12, "{out}");
    }

    #[test]
    fn a_double_integrator_settles_on_the_setpoint() {
        let mut c = Controller::new(ControllerConfig::default());
        let (mut p, mut v) = ([0.0f64; 3], [0.0f64; 3]);
        let target = [30.0, -20.0, 10.0];
        let dt = 0.01;
        for _ in 0..6000 {
            let d = [target[0] - p[0], target[1] - p[1], target[2] - p[2]];
            let a = c.step(d, v, 10.0, dt);
            assert!(a[0].hypot(a[1]) <= 2.5 + 1e-9);
            for i in 0..3 {
                v[i] += a[i] * dt;
                p[i] += v[i] * dt;
            }
        }
        for i in 0..3 {
            assert!((p[i] - target[i]).abs() < 0.05, "{p:?}");
        }
    }

    #[test]
    fn velocity_command_respects_the_limits() {
        let c = Controller::new(ControllerConfig::default());
        let v = c.velocity_command([1000.0, 1000.0, 1000.0], 7.0);
        assert!((v[0].hypot(v[1]) - 7.0).abs() < 1e-9);
        assert_eq!(v[2], 3.0);
    }
}
