//! [`Kalman`]: an [`EstimateSource`] backed by the navigation filter
//! `terranav::nav::Estimator` (paper §3.6: "each newly recognised
//! checkpoint is used to refine the multicopter's current position").
//!
//! Between fixes the filter predicts with no measured acceleration, i.e. a
//! constant-velocity model whose white acceleration noise
//! ([`Kalman::accel_noise_m_s2_rthz`]) stands for the unmeasured
//! manoeuvres: per axis, with state (p, v),
//!
//! F = [[1, dt], [0, 1]], Q = q·[[dt³/3, dt²/2], [dt²/2, dt]],
//!
//! and each accepted fix is an update H = [1, 0] with R = σ², σ from κ as
//! the bridge computes it. The accelerometer bias states are pinned at zero
//! (no accelerometer here), so the two horizontal axes are two independent
//! 1-D constant-velocity filters. A fix that fails the filter's χ² gate
//! (a jump, which the bridge counts as a reset) restarts the filter at the
//! fix.

use terranav::nav::{Estimator, EstimatorConfig};

use crate::estimate::{Estimate, EstimateSource, FixSample};

/// The Kalman estimate source (see the module documentation).
#[derive(Clone, Debug)]
pub struct Kalman {
    filter: Option<Estimator>,
    last_fix_s: f64,
    state_s: f64,
    /// White acceleration noise of the constant-velocity model, m/s²/√Hz.
    pub accel_noise_m_s2_rthz: f64,
    /// 1σ of the velocity when the filter (re)starts at a fix, m/s.
    pub initial_sigma_v_mps: f64,
    /// Restarts at the fix when the χ² gate rejects it.
    pub gating: bool,
}

impl Default for Kalman {
    fn default() -> Self {
        Kalman {
            filter: None,
            last_fix_s: 0.0,
            state_s: 0.0,
            accel_noise_m_s2_rthz: 0.5,
            initial_sigma_v_mps: 5.0,
            gating: true,
        }
    }
}

impl Kalman {
    /// A filter with the default noise.
    pub fn new() -> Self {
        Self::default()
    }

    fn config(&self) -> EstimatorConfig {
        EstimatorConfig {
            accel_noise_m_s2_rthz: self.accel_noise_m_s2_rthz,
            bias_walk_m_s3_rthz: 0.0,
            initial_bias_sigma_m_s2: 0.0,
            gyro_noise_deg_s_rthz: 0.0,
            gating: self.gating,
            ..EstimatorConfig::default()
        }
    }

    fn start(&mut self, fix: &FixSample) {
        self.filter = Some(Estimator::new(
            self.config(),
            [fix.x_m, fix.y_m, 0.0],
            fix.sigma_m,
            self.initial_sigma_v_mps,
            0.0,
            0.0,
        ));
        self.state_s = fix.t_s;
    }
}

impl EstimateSource for Kalman {
    fn fix(&mut self, fix: &FixSample) {
        let Some(f) = self.filter.as_mut() else {
            self.start(fix);
            self.last_fix_s = fix.t_s;
            return;
        };
        f.predict(fix.t_s - self.state_s, [0.0; 3]);
        self.state_s = self.state_s.max(fix.t_s);
        if !f.update_fix(fix.x_m, fix.y_m, fix.sigma_m).applied {
            self.start(fix);
        }
        self.last_fix_s = fix.t_s;
    }

    fn estimate(&self, t_s: f64) -> Option<Estimate> {
        let mut f = self.filter.clone()?;
        f.predict(t_s - self.state_s, [0.0; 3]);
        let p = f.covariance();
        let [x, y, _] = f.position();
        let [vx, vy, _] = f.velocity();
        Some(Estimate {
            x_m: x,
            y_m: y,
            vx_mps: vx,
            vy_mps: vy,
            sigma_m: (0.5 * (p[0][0] + p[1][1])).max(0.0).sqrt(),
            sigma_v_mps: (0.5 * (p[3][3] + p[4][4])).max(0.0).sqrt(),
            age_s: (t_s - self.last_fix_s).max(0.0),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The oracle: a 1-D constant-velocity Kalman filter written out in
    /// closed form (2×2 matrices by hand).
    #[derive(Clone, Copy)]
    struct Oracle {
        p: f64,
        v: f64,
        // Covariance [[a, b], [b, d]].
        a: f64,
        b: f64,
        d: f64,
        q: f64,
    }

    impl Oracle {
        fn predict(&mut self, dt: f64) {
            self.p += self.v * dt;
            let (a, b, d) = (self.a, self.b, self.d);
            // F P Fᵀ + Q with F = [[1, dt], [0, 1]].
            self.a = a + 2.0 * dt * b + dt * dt * d + self.q * dt.powi(3) / 3.0;
            self.b = b + dt * d + self.q * dt * dt / 2.0;
            self.d = d + self.q * dt;
        }

        fn update(&mut self, z: f64, sigma: f64) {
            let s = self.a + sigma * sigma;
            let (k0, k1) = (self.a / s, self.b / s);
            let nu = z - self.p;
            self.p += k0 * nu;
            self.v += k1 * nu;
            let (a, b, d) = (self.a, self.b, self.d);
            self.a = (1.0 - k0) * a;
            self.b = (1.0 - k0) * b;
            self.d = d - k1 * b;
        }
    }

    #[test]
    fn it_matches_a_closed_form_one_dimensional_constant_velocity_filter() {
        let q_rthz = 0.7_f64;
        let mut k = Kalman {
            accel_noise_m_s2_rthz: q_rthz,
            initial_sigma_v_mps: 3.0,
            ..Kalman::new()
        };
        assert!(k.estimate(0.0).is_none());
        // Fixes along x at ~6 m/s with a wobble, y constant; varying σ and gaps.
        let fixes = [
            (0.0, 0.0, 2.0),
            (0.25, 1.7, 1.0),
            (0.5, 3.1, 1.5),
            (1.25, 7.4, 0.8),
            (1.5, 9.2, 1.2),
            (3.0, 18.3, 2.5),
            (3.25, 19.1, 0.9),
        ];
        let (x0, _, s0) = fixes[0];
        let mut o = Oracle {
            p: x0,
            v: 0.0,
            a: s0 * s0,
            b: 0.0,
            d: 9.0,
            q: q_rthz * q_rthz,
        };
        let mut t_prev = 0.0;
        for (i, &(t, x, s)) in fixes.iter().enumerate() {
            k.fix(&FixSample {
                t_s: t,
                x_m: x,
                y_m: -40.0,
                sigma_m: s,
            });
            if i > 0 {
                o.predict(t - t_prev);
                o.update(x, s);
            }
            t_prev = t;
            for dt in [0.0, 0.1, 0.9] {
                let e = k.estimate(t + dt).unwrap();
                let mut oo = o;
                if dt > 0.0 {
                    oo.predict(dt);
                }
                assert!(
                    (e.x_m - oo.p).abs() < 1e-9,
                    "fix {i} +{dt}: {} vs {}",
                    e.x_m,
                    oo.p
                );
                assert!(
                    (e.vx_mps - oo.v).abs() < 1e-9,
                    "fix {i}: {} vs {}",
                    e.vx_mps,
                    oo.v
                );
                assert!((e.y_m + 40.0).abs() < 1e-9 && e.vy_mps.abs() < 1e-9);
                // Both axes share σ's, so the mean variance is the x one.
                assert!((e.sigma_m - oo.a.sqrt()).abs() < 1e-9, "fix {i}");
                assert!((e.sigma_v_mps - oo.d.sqrt()).abs() < 1e-9, "fix {i}");
                assert!((e.age_s - dt).abs() < 1e-12);
            }
        }
        // The filter has learnt the speed.
        assert!((k.estimate(3.25).unwrap().vx_mps - 6.0).abs() < 1.0);
    }

    #[test]
    fn a_fix_far_outside_the_gate_restarts_the_filter_there() {
        let mut k = Kalman::new();
        for i in 0..5 {
            k.fix(&FixSample {
                t_s: f64::from(i) * 0.25,
                x_m: 2.0 * f64::from(i),
                y_m: 0.0,
                sigma_m: 0.5,
            });
        }
        k.fix(&FixSample {
            t_s: 1.5,
            x_m: 500.0,
            y_m: 0.0,
            sigma_m: 0.5,
        });
        let e = k.estimate(1.5).unwrap();
        assert_eq!((e.x_m, e.vx_mps), (500.0, 0.0));
        assert!((e.sigma_m - 0.5).abs() < 1e-12);
    }
}
