//! A linear Kalman filter for position, velocity and accelerometer bias in
//! the local frame (x east, y north, z up), with a separate heading filter
//! ([`super::heading`]: heading, magnetometer bias and gyro bias; the gyro
//! yaw rate predicts, the magnetometer and the heading observations of
//! terrain fixes correct).
//!
//! State x = (p_x, p_y, p_z, v_x, v_y, v_z, b_f, b_r, b_u): position (m),
//! velocity (m/s) and the accelerometer bias in the body-level frame
//! (forward, right, up; m/s²), which turns with the vehicle. Prediction
//! integrates the measured acceleration (rotated to the local frame with
//! the heading estimate ψ̂) minus the rotated bias R(ψ̂)·b,
//!
//! p ← p + v·dt + ½(a − R b)·dt², v ← v + (a − R b)·dt, b ← b,
//!
//! with process noise from the accelerometer's white noise (velocity random
//! walk, m/s²/√Hz) and the bias random walk. Measurements are linear in the
//! position: a checkpoint fix (x, y) (paper §3.6: "each newly recognised
//! checkpoint is used to refine the multicopter's current position"), GNSS
//! (x, y, z) and the barometer (z). Each update can be gated by the
//! normalised innovation squared (NIS) against the χ² quantile at 99.9 %:
//! an outlier is reported and not applied.

use super::heading::{HeadingFilter, HeadingNoise};

/// χ² quantiles at 99.9 % for 1, 2 and 3 degrees of freedom.
pub const CHI2_999: [f64; 3] = [10.828, 13.816, 16.266];

/// Noise parameters of the estimator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorConfig {
    /// Accelerometer white noise, m/s²/√Hz (velocity random walk).
    pub accel_noise_m_s2_rthz: f64,
    /// Accelerometer bias random walk, m/s³/√Hz.
    pub bias_walk_m_s3_rthz: f64,
    /// Initial 1σ of the accelerometer bias, m/s².
    pub initial_bias_sigma_m_s2: f64,
    /// Gyro white noise on the yaw rate, deg/s/√Hz.
    pub gyro_noise_deg_s_rthz: f64,
    /// Initial 1σ of the gyro's yaw-rate bias, deg/s (0: not estimated).
    pub gyro_bias_sigma_deg_s: f64,
    /// Random walk of the gyro's yaw-rate bias, deg/s/√s.
    pub gyro_bias_walk_deg_s_rts: f64,
    /// Initial 1σ of the magnetometer's heading bias b_m, degrees (0: not
    /// estimated, the magnetometer then measures the heading itself).
    pub mag_bias_sigma_deg: f64,
    /// Random walk of the magnetometer's bias, deg/√s.
    pub mag_bias_walk_deg_rts: f64,
    /// Whether updates are gated by the χ² test ([`CHI2_999`]).
    pub gating: bool,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            accel_noise_m_s2_rthz: 0.01,
            bias_walk_m_s3_rthz: 1e-4,
            initial_bias_sigma_m_s2: 0.05,
            gyro_noise_deg_s_rthz: 0.05,
            gyro_bias_sigma_deg_s: 0.0,
            gyro_bias_walk_deg_s_rts: 0.0,
            mag_bias_sigma_deg: 0.0,
            mag_bias_walk_deg_rts: 0.0,
            gating: true,
        }
    }
}

/// Outcome of one measurement update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Update {
    /// Normalised innovation squared, νᵀS⁻¹ν.
    pub nis: f64,
    /// `true` when the measurement was applied (passed the gate).
    pub applied: bool,
}

/// Measurement noise (1σ, metres) of a checkpoint fix from its reliability
/// κ (paper §3.5, κ = (D_(2) − D_(1)) / D_(2)) and the offset accuracy
/// `offset_sigma_m` of the metric refinement: σ = offset_sigma_m / √κ, with
/// κ floored at 0.01 (σ ≤ 10·offset_sigma_m). A clear winner (κ → 1) is
/// trusted at the refinement's own accuracy; an ambiguous one much less.
pub fn fix_sigma_m(reliability: f64, offset_sigma_m: f64) -> f64 {
    let k = if reliability.is_finite() {
        reliability.clamp(0.01, 1.0)
    } else {
        0.01
    };
    offset_sigma_m / k.sqrt()
}

const N: usize = 9;
type Mat = [[f64; N]; N];

/// The navigation filter: position/velocity/bias Kalman filter plus heading.
#[derive(Clone, Debug)]
pub struct Estimator {
    config: EstimatorConfig,
    x: [f64; N],
    p: Mat,
    heading: HeadingFilter,
}

impl Estimator {
    /// A filter at `position_m` with 1σ `position_sigma_m` (each axis), at
    /// rest with 1σ `velocity_sigma_m_s`, heading `heading_deg` with 1σ
    /// `heading_sigma_deg`, the magnetometer and gyro biases at 0 with the
    /// configured σ (uncorrelated; see
    /// [`Estimator::align_heading_to_magnetometer`]).
    pub fn new(
        config: EstimatorConfig,
        position_m: [f64; 3],
        position_sigma_m: f64,
        velocity_sigma_m_s: f64,
        heading_deg: f64,
        heading_sigma_deg: f64,
    ) -> Self {
        let mut x = [0.0; N];
        x[..3].copy_from_slice(&position_m);
        let mut p = [[0.0; N]; N];
        for i in 0..3 {
            p[i][i] = position_sigma_m.powi(2);
            p[i + 3][i + 3] = velocity_sigma_m_s.powi(2);
            p[i + 6][i + 6] = config.initial_bias_sigma_m_s2.powi(2);
        }
        Estimator {
            config,
            x,
            p,
            heading: HeadingFilter::new(
                heading_deg,
                heading_sigma_deg,
                config.mag_bias_sigma_deg,
                config.gyro_bias_sigma_deg_s,
            ),
        }
    }

    /// Position estimate (x east, y north, z up), metres.
    pub fn position(&self) -> [f64; 3] {
        [self.x[0], self.x[1], self.x[2]]
    }

    /// Velocity estimate, m/s.
    pub fn velocity(&self) -> [f64; 3] {
        [self.x[3], self.x[4], self.x[5]]
    }

    /// Accelerometer bias estimate (forward, right, up), m/s².
    pub fn accel_bias(&self) -> [f64; 3] {
        [self.x[6], self.x[7], self.x[8]]
    }

    /// The state covariance (order p, v, b; units m, m/s, m/s²).
    pub fn covariance(&self) -> [[f64; N]; N] {
        self.p
    }

    /// 1σ of the position per axis, metres.
    pub fn position_sigma_m(&self) -> [f64; 3] {
        [
            self.p[0][0].max(0.0).sqrt(),
            self.p[1][1].max(0.0).sqrt(),
            self.p[2][2].max(0.0).sqrt(),
        ]
    }

    /// 1σ of the horizontal position, metres: √(σ_x² + σ_y²).
    pub fn horizontal_sigma_m(&self) -> f64 {
        (self.p[0][0] + self.p[1][1]).max(0.0).sqrt()
    }

    /// Heading estimate, degrees clockwise from north in [0, 360).
    pub fn heading_deg(&self) -> f64 {
        self.heading.heading_deg()
    }

    /// 1σ of the heading, degrees (it includes the uncertainty of the
    /// magnetometer bias: between heading observations the heading is the
    /// magnetometer's minus the estimated bias).
    pub fn heading_sigma_deg(&self) -> f64 {
        self.heading.sigma(0)
    }

    /// Estimate of the magnetometer's heading bias b_m, degrees (the
    /// magnetometer reads ψ + b_m).
    pub fn mag_bias_deg(&self) -> f64 {
        self.heading.mag_bias_deg()
    }

    /// 1σ of [`Estimator::mag_bias_deg`], degrees.
    pub fn mag_bias_sigma_deg(&self) -> f64 {
        self.heading.sigma(1)
    }

    /// Estimate of the gyro's yaw-rate bias, deg/s.
    pub fn gyro_bias_deg_s(&self) -> f64 {
        self.heading.gyro_bias_deg_s()
    }

    /// 1σ of [`Estimator::gyro_bias_deg_s`], deg/s.
    pub fn gyro_bias_sigma_deg_s(&self) -> f64 {
        self.heading.sigma(2)
    }

    /// Covariance of the heading filter's state (ψ in degrees, b_m in
    /// degrees, b_g in deg/s).
    pub fn heading_covariance(&self) -> [[f64; 3]; 3] {
        self.heading.covariance()
    }

    /// Dead reckoning over `dt_s` seconds with the measured acceleration
    /// `accel_m_s2` in the local frame (gravity removed), rotated from the
    /// body with this filter's heading ([`Estimator::heading_deg`]); the
    /// body-frame bias is rotated the same way. A non-positive or
    /// non-finite `dt_s` is ignored.
    pub fn predict(&mut self, dt_s: f64, accel_m_s2: [f64; 3]) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        let dt = dt_s;
        // R(ψ̂): body (forward, right, up) → local (east, north, up).
        let (sn, cs) = self.heading_deg().to_radians().sin_cos();
        let r = [[sn, cs, 0.0], [cs, -sn, 0.0], [0.0, 0.0, 1.0]];
        let b = [self.x[6], self.x[7], self.x[8]];
        for i in 0..3 {
            let rb: f64 = (0..3).map(|j| r[i][j] * b[j]).sum();
            let a = accel_m_s2[i] - rb;
            self.x[i] += self.x[3 + i] * dt + 0.5 * a * dt * dt;
            self.x[3 + i] += a * dt;
        }
        // F = I + blocks: dp/dv = dt, dp/db = −R dt²/2, dv/db = −R dt.
        let mut f = identity();
        for i in 0..3 {
            f[i][3 + i] = dt;
            for j in 0..3 {
                f[i][6 + j] = -0.5 * dt * dt * r[i][j];
                f[3 + i][6 + j] = -dt * r[i][j];
            }
        }
        let mut p = mul(&mul(&f, &self.p), &transpose(&f));
        // Q: white acceleration q_a (velocity random walk) and bias walk q_b,
        // the continuous-time forms integrated over dt.
        let qa = self.config.accel_noise_m_s2_rthz.powi(2);
        let qb = self.config.bias_walk_m_s3_rthz.powi(2);
        for i in 0..3 {
            p[i][i] += qa * dt.powi(3) / 3.0;
            p[i][3 + i] += qa * dt.powi(2) / 2.0;
            p[3 + i][i] += qa * dt.powi(2) / 2.0;
            p[3 + i][3 + i] += qa * dt;
            p[6 + i][6 + i] += qb * dt;
        }
        self.p = symmetrize(p);
    }

    /// Heading prediction over `dt_s` with the gyro's yaw rate (deg/s,
    /// clockwise positive), less the estimated gyro bias.
    pub fn predict_heading(&mut self, dt_s: f64, yaw_rate_deg_s: f64) {
        let c = &self.config;
        let noise = HeadingNoise {
            gyro_deg_s_rthz: c.gyro_noise_deg_s_rthz,
            mag_bias_walk_deg_rts: c.mag_bias_walk_deg_rts,
            gyro_bias_walk_deg_s_rts: c.gyro_bias_walk_deg_s_rts,
        };
        self.heading.predict(dt_s, yaw_rate_deg_s, &noise);
    }

    /// The heading from one magnetometer reading `heading_deg` (white noise
    /// 1σ `sigma_deg`) less the estimated bias, with the covariance that
    /// couples it to the bias (for the start: the reading's bias is the
    /// heading's error).
    pub fn align_heading_to_magnetometer(&mut self, heading_deg: f64, sigma_deg: f64) {
        self.heading.align_to_magnetometer(heading_deg, sigma_deg);
    }

    /// Magnetometer update: the reading `heading_deg` is ψ + b_m plus white
    /// noise of 1σ `sigma_deg` (with no bias state, `sigma_deg` must cover
    /// the bias too); the innovation wrapped to (−180°, 180°]; gated.
    pub fn update_heading(&mut self, heading_deg: f64, sigma_deg: f64) -> Update {
        self.heading
            .update_magnetometer(heading_deg, sigma_deg, self.config.gating)
    }

    /// A heading observation of a terrain fix (degrees, 1σ `sigma_deg`):
    /// the heading the query's geometric correction used plus the fix's
    /// heading correction ([`crate::localization::Fix::heading_correction_deg`],
    /// docs/design.md §10). It observes ψ alone, so together with the
    /// magnetometer it makes the magnetometer bias observable. Gated.
    pub fn update_heading_fix(&mut self, heading_deg: f64, sigma_deg: f64) -> Update {
        self.heading
            .update_heading(heading_deg, sigma_deg, self.config.gating)
    }

    /// A checkpoint fix at (`x_m`, `y_m`) with 1σ `sigma_m` per axis (see
    /// [`fix_sigma_m`]); gated.
    pub fn update_fix(&mut self, x_m: f64, y_m: f64, sigma_m: f64) -> Update {
        self.update_position(&[0, 1], &[x_m, y_m], &[sigma_m, sigma_m], true)
    }

    /// A GNSS position with horizontal and vertical 1σ; gated.
    pub fn update_gnss(&mut self, position_m: [f64; 3], sigma_h_m: f64, sigma_v_m: f64) -> Update {
        self.update_position(
            &[0, 1, 2],
            &position_m,
            &[sigma_h_m, sigma_h_m, sigma_v_m],
            true,
        )
    }

    /// A barometric height (metres above the ground of the local frame)
    /// with 1σ `sigma_m`; gated.
    pub fn update_baro(&mut self, z_m: f64, sigma_m: f64) -> Update {
        self.update_position(&[2], &[z_m], &[sigma_m], true)
    }

    /// Measurement of the position components `axes` (0 = x, 1 = y, 2 = z)
    /// with independent noise `sigma`. Joseph-form covariance update.
    fn update_position(&mut self, axes: &[usize], z: &[f64], sigma: &[f64], gate: bool) -> Update {
        let m = axes.len();
        let rejected = Update {
            nis: f64::NAN,
            applied: false,
        };
        if m == 0 || m > 3 || z.len() != m || sigma.len() != m {
            return rejected;
        }
        if z.iter().chain(sigma).any(|v| !v.is_finite()) || sigma.iter().any(|&s| s <= 0.0) {
            return rejected;
        }
        let mut nu = [0.0; 3];
        let mut s = [[0.0; 3]; 3];
        for a in 0..m {
            nu[a] = z[a] - self.x[axes[a]];
            for b in 0..m {
                s[a][b] = self.p[axes[a]][axes[b]];
            }
            s[a][a] += sigma[a] * sigma[a];
        }
        let Some(s_inv) = invert(&s, m) else {
            return rejected;
        };
        let mut nis = 0.0;
        for a in 0..m {
            for b in 0..m {
                nis += nu[a] * s_inv[a][b] * nu[b];
            }
        }
        if gate && self.config.gating && nis > CHI2_999[m - 1] {
            return Update {
                nis,
                applied: false,
            };
        }
        // K = P Hᵀ S⁻¹ (N×m); P Hᵀ is the columns `axes` of P.
        let mut k = [[0.0; 3]; N];
        for (i, row) in k.iter_mut().enumerate() {
            for (b, kb) in row.iter_mut().enumerate().take(m) {
                *kb = (0..m).map(|a| self.p[i][axes[a]] * s_inv[a][b]).sum();
            }
        }
        for (i, row) in k.iter().enumerate() {
            self.x[i] += (0..m).map(|a| row[a] * nu[a]).sum::<f64>();
        }
        // Joseph form: P = (I − KH) P (I − KH)ᵀ + K R Kᵀ.
        let mut ikh = identity();
        for (i, row) in k.iter().enumerate() {
            for a in 0..m {
                ikh[i][axes[a]] -= row[a];
            }
        }
        let mut p = mul(&mul(&ikh, &self.p), &transpose(&ikh));
        for (i, pi) in p.iter_mut().enumerate() {
            for (j, pij) in pi.iter_mut().enumerate() {
                *pij += (0..m)
                    .map(|a| k[i][a] * sigma[a] * sigma[a] * k[j][a])
                    .sum::<f64>();
            }
        }
        self.p = symmetrize(p);
        Update { nis, applied: true }
    }
}

/// Wraps an angle difference to (−180°, 180°].
pub fn wrap_deg(d: f64) -> f64 {
    let w = (d + 180.0).rem_euclid(360.0) - 180.0;
    if w == -180.0 { 180.0 } else { w }
}

fn identity() -> Mat {
    let mut m = [[0.0; N]; N];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

fn mul(a: &Mat, b: &Mat) -> Mat {
    let mut c = [[0.0; N]; N];
    for i in 0..N {
        for k in 0..N {
            let aik = a[i][k];
            if aik == 0.0 {
                continue;
            }
            for j in 0..N {
                c[i][j] += aik * b[k][j];
            }
        }
    }
    c
}

fn transpose(a: &Mat) -> Mat {
    let mut t = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..N {
            t[i][j] = a[j][i];
        }
    }
    t
}

fn symmetrize(p: Mat) -> Mat {
    let mut s = p;
    for (i, row) in s.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = 0.5 * (p[i][j] + p[j][i]);
        }
    }
    s
}

/// Inverse of the leading m×m block (m ≤ 3) by Gauss–Jordan with partial
/// pivoting; `None` when singular.
fn invert(s: &[[f64; 3]; 3], m: usize) -> Option<[[f64; 3]; 3]> {
    let mut a = *s;
    let mut inv = [[0.0; 3]; 3];
    for (i, row) in inv.iter_mut().enumerate().take(m) {
        row[i] = 1.0;
    }
    for c in 0..m {
        let piv = (c..m).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[piv][c].abs() < 1e-300 {
            return None;
        }
        a.swap(c, piv);
        inv.swap(c, piv);
        let d = a[c][c];
        for j in 0..m {
            a[c][j] /= d;
            inv[c][j] /= d;
        }
        for r in 0..m {
            if r != c {
                let f = a[r][c];
                for j in 0..m {
                    a[r][j] -= f * a[c][j];
                    inv[r][j] -= f * inv[c][j];
                }
            }
        }
    }
    Some(inv)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Box–Muller standard normal (the filter does not depend on the
    /// simulator's sensors module).
    fn normal(rng: &mut impl Rng) -> f64 {
        let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    #[test]
    fn scalar_update_matches_the_closed_form() {
        // One axis, P = σ_p², R = σ_r²: x⁺ = x + P/(P+R)·ν, P⁺ = PR/(P+R).
        let mut e = Estimator::new(EstimatorConfig::default(), [0.0; 3], 2.0, 0.1, 0.0, 1.0);
        let u = e.update_baro(3.0, 1.0);
        assert!(u.applied);
        let (p, r) = (4.0, 1.0);
        assert!((e.position()[2] - 3.0 * p / (p + r)).abs() < 1e-12);
        assert!((e.covariance()[2][2] - p * r / (p + r)).abs() < 1e-12);
        assert!((u.nis - 9.0 / 5.0).abs() < 1e-12);
    }

    #[test]
    fn constant_acceleration_is_integrated_exactly() {
        let config = EstimatorConfig {
            initial_bias_sigma_m_s2: 0.0,
            ..EstimatorConfig::default()
        };
        let mut e = Estimator::new(config, [1.0, 2.0, 3.0], 1.0, 0.0, 0.0, 1.0);
        for _ in 0..100 {
            e.predict(0.01, [2.0, -1.0, 0.0]);
        }
        let p = e.position();
        // p = p0 + ½ a t², t = 1 s.
        assert!((p[0] - 2.0).abs() < 1e-9, "{p:?}");
        assert!((p[1] - 1.5).abs() < 1e-9, "{p:?}");
        assert!((e.velocity()[0] - 2.0).abs() < 1e-9);
    }

    #[test]
    fn an_outlier_fix_is_gated_and_leaves_the_state() {
        let mut e = Estimator::new(EstimatorConfig::default(), [0.0; 3], 1.0, 0.1, 0.0, 1.0);
        let before = e.position();
        let u = e.update_fix(50.0, 0.0, 1.0);
        assert!(!u.applied);
        assert!(u.nis > CHI2_999[1]);
        assert_eq!(e.position(), before);
    }

    #[test]
    fn heading_innovation_wraps_around_north() {
        let mut e = Estimator::new(EstimatorConfig::default(), [0.0; 3], 1.0, 0.1, 359.0, 2.0);
        e.update_heading(1.0, 2.0);
        // Halfway between 359 and 1 across north is 0, not 180.
        let h = e.heading_deg();
        assert!(!(1.0..=359.0).contains(&h), "{h}");
        assert_eq!(wrap_deg(190.0), -170.0);
        assert_eq!(wrap_deg(-180.0), 180.0);
    }

    #[test]
    fn fix_sigma_grows_as_reliability_falls() {
        assert!((fix_sigma_m(1.0, 0.5) - 0.5).abs() < 1e-12);
        assert!((fix_sigma_m(0.25, 0.5) - 1.0).abs() < 1e-12);
        assert!((fix_sigma_m(0.0, 0.5) - 5.0).abs() < 1e-12);
        assert!((fix_sigma_m(f64::NAN, 0.5) - 5.0).abs() < 1e-12);
    }

    /// Consistency: over seeded runs of a random-acceleration truth, IMU
    /// white noise and a constant bias, with fixes every 3 s, the error of
    /// each horizontal axis lies within the filter's own 3σ in ≥ 95 % of the
    /// steps.
    #[test]
    fn error_stays_within_its_own_three_sigma() {
        let config = EstimatorConfig {
            accel_noise_m_s2_rthz: 0.02,
            bias_walk_m_s3_rthz: 1e-4,
            initial_bias_sigma_m_s2: 0.05,
            ..EstimatorConfig::default()
        };
        let dt = 0.01;
        let (mut inside, mut total) = (0usize, 0usize);
        for seed in 0..10u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let bias = [
                0.05 * normal(&mut rng),
                0.05 * normal(&mut rng),
                0.05 * normal(&mut rng),
            ];
            let mut p = [0.0f64; 3];
            let mut v = [0.0f64; 3];
            let mut e = Estimator::new(config, [0.0; 3], 1.0, 0.1, 0.0, 1.0);
            // The truth starts within the prior.
            p[0] = normal(&mut rng);
            p[1] = normal(&mut rng);
            v[0] = 0.1 * normal(&mut rng);
            v[1] = 0.1 * normal(&mut rng);
            for step in 0..6000 {
                let a_true = [0.5 * (step as f64 * 0.01).sin(), 0.3, 0.0];
                for i in 0..3 {
                    p[i] += v[i] * dt + 0.5 * a_true[i] * dt * dt;
                    v[i] += a_true[i] * dt;
                }
                let sd = config.accel_noise_m_s2_rthz / dt.sqrt();
                let meas = [
                    a_true[0] + bias[0] + sd * normal(&mut rng),
                    a_true[1] + bias[1] + sd * normal(&mut rng),
                    a_true[2] + bias[2] + sd * normal(&mut rng),
                ];
                e.predict(dt, meas);
                if step % 300 == 299 {
                    let s = 1.0;
                    e.update_fix(p[0] + s * normal(&mut rng), p[1] + s * normal(&mut rng), s);
                }
                if step % 10 == 0 {
                    e.update_baro(p[2] + 0.5 * normal(&mut rng), 0.5);
                }
                let est = e.position();
                let sig = e.position_sigma_m();
                for i in 0..2 {
                    total += 1;
                    if (est[i] - p[i]).abs() <= 3.0 * sig[i] {
                        inside += 1;
                    }
                }
            }
        }
        let share = inside as f64 / total as f64;
        assert!(share >= 0.95, "{share}");
    }
}
