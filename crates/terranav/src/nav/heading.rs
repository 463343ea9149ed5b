//! The heading filter of the [`super::Estimator`]: a linear Kalman filter
//! on h = (ψ, b_m, b_g), the heading ψ (degrees clockwise from north), the
//! magnetometer's bias b_m (degrees) and the gyro's yaw-rate bias b_g
//! (deg/s).
//!
//! - **Prediction** with the gyro's measured yaw rate r: ψ ← ψ + (r − b_g)·dt,
//!   b_m and b_g random walks; F = [[1, 0, −dt], [0, 1, 0], [0, 0, 1]],
//!   Q from the gyro's white noise q_r (ψ: q_r·dt) and the walks q_m, q_g
//!   (b_m: q_m·dt; b_g: q_g·dt, with its integrated ψ terms q_g·dt³/3 and
//!   −q_g·dt²/2).
//! - **Magnetometer**: z = ψ + b_m + noise, H = [1, 1, 0]. On its own it
//!   cannot tell ψ from b_m: the bias stays at its prior.
//! - **Heading observation** of a terrain fix (the pose search's heading
//!   correction added to the heading the query used, docs/design.md §10):
//!   z = ψ + noise, H = [1, 0, 0]. With the magnetometer it makes b_m
//!   observable, so the bias is learned and the heading between fixes is
//!   the magnetometer's minus the learned bias.
//!
//! A state whose prior σ is 0 and whose walk is 0 stays at 0 with no
//! uncertainty: with b_g's σ = 0 this is the 2-state filter (ψ, b_m), with
//! both biases' σ = 0 the gyro-predicted, magnetometer-corrected heading of
//! earlier versions. Innovations are wrapped to (−180°, 180°]; covariance
//! updates in Joseph form; updates gated by χ² (1 degree of freedom, 99.9 %).

use super::estimator::{CHI2_999, Update, wrap_deg};

/// Number of heading states.
const H: usize = 3;
type Mat3 = [[f64; H]; H];

/// Observation row of the magnetometer: ψ + b_m.
const MAGNETOMETER: [f64; H] = [1.0, 1.0, 0.0];
/// Observation row of a heading fix: ψ.
const HEADING: [f64; H] = [1.0, 0.0, 0.0];

/// Noise of the heading filter's model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct HeadingNoise {
    /// Gyro white noise on the yaw rate, deg/s/√Hz.
    pub gyro_deg_s_rthz: f64,
    /// Random walk of the magnetometer bias, deg/√s.
    pub mag_bias_walk_deg_rts: f64,
    /// Random walk of the gyro bias, deg/s/√s.
    pub gyro_bias_walk_deg_s_rts: f64,
}

/// State (ψ, b_m, b_g) and covariance of the heading filter.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct HeadingFilter {
    x: [f64; H],
    p: Mat3,
}

impl HeadingFilter {
    /// ψ = `heading_deg` ± `heading_sigma_deg`, both biases 0 with their
    /// σ, uncorrelated.
    pub fn new(
        heading_deg: f64,
        heading_sigma_deg: f64,
        mag_bias_sigma_deg: f64,
        gyro_bias_sigma_deg_s: f64,
    ) -> Self {
        let mut p = [[0.0; H]; H];
        p[0][0] = heading_sigma_deg.powi(2);
        p[1][1] = mag_bias_sigma_deg.powi(2);
        p[2][2] = gyro_bias_sigma_deg_s.powi(2);
        HeadingFilter {
            x: [heading_deg.rem_euclid(360.0), 0.0, 0.0],
            p,
        }
    }

    pub fn heading_deg(&self) -> f64 {
        self.x[0]
    }

    pub fn mag_bias_deg(&self) -> f64 {
        self.x[1]
    }

    pub fn gyro_bias_deg_s(&self) -> f64 {
        self.x[2]
    }

    pub fn covariance(&self) -> Mat3 {
        self.p
    }

    pub fn sigma(&self, i: usize) -> f64 {
        self.p[i][i].max(0.0).sqrt()
    }

    /// ψ from one magnetometer reading `z_deg` (noise σ `sigma_deg`) and
    /// the current bias estimate: ψ = z − b̂_m. Its error −(b_m − b̂_m) − n
    /// is correlated with the biases' errors, which the covariance keeps.
    pub fn align_to_magnetometer(&mut self, z_deg: f64, sigma_deg: f64) {
        if !(z_deg.is_finite() && sigma_deg.is_finite()) {
            return;
        }
        self.x[0] = (z_deg - self.x[1]).rem_euclid(360.0);
        let p = self.p;
        self.p[0][0] = p[1][1] + sigma_deg * sigma_deg;
        self.p[0][1] = -p[1][1];
        self.p[1][0] = -p[1][1];
        self.p[0][2] = -p[1][2];
        self.p[2][0] = -p[1][2];
    }

    /// Prediction over `dt_s` with the measured yaw rate (deg/s, clockwise
    /// positive). Non-positive or non-finite input is ignored.
    pub fn predict(&mut self, dt_s: f64, yaw_rate_deg_s: f64, noise: &HeadingNoise) {
        if !(dt_s.is_finite() && dt_s > 0.0 && yaw_rate_deg_s.is_finite()) {
            return;
        }
        let dt = dt_s;
        self.x[0] = (self.x[0] + (yaw_rate_deg_s - self.x[2]) * dt).rem_euclid(360.0);
        // P ← F P Fᵀ with F = I − dt·e₀e₂ᵀ: row 0 ← row 0 − dt·row 2, then
        // the same for column 0.
        let mut p = self.p;
        let row2 = p[2];
        for (v, r2) in p[0].iter_mut().zip(row2) {
            *v -= dt * r2;
        }
        for row in p.iter_mut() {
            row[0] -= dt * row[2];
        }
        let qr = noise.gyro_deg_s_rthz.powi(2);
        let qm = noise.mag_bias_walk_deg_rts.powi(2);
        let qg = noise.gyro_bias_walk_deg_s_rts.powi(2);
        p[0][0] += qr * dt + qg * dt.powi(3) / 3.0;
        p[0][2] -= qg * dt * dt / 2.0;
        p[2][0] -= qg * dt * dt / 2.0;
        p[1][1] += qm * dt;
        p[2][2] += qg * dt;
        self.p = symmetrize(p);
    }

    /// Magnetometer reading: z = ψ + b_m + noise (σ `sigma_deg`).
    pub fn update_magnetometer(&mut self, z_deg: f64, sigma_deg: f64, gate: bool) -> Update {
        self.update(&MAGNETOMETER, z_deg, sigma_deg, gate)
    }

    /// Heading observation: z = ψ + noise (σ `sigma_deg`).
    pub fn update_heading(&mut self, z_deg: f64, sigma_deg: f64, gate: bool) -> Update {
        self.update(&HEADING, z_deg, sigma_deg, gate)
    }

    /// Scalar update with observation row `h`, the innovation wrapped.
    fn update(&mut self, h: &[f64; H], z_deg: f64, sigma_deg: f64, gate: bool) -> Update {
        let rejected = Update {
            nis: f64::NAN,
            applied: false,
        };
        let r = sigma_deg * sigma_deg;
        if !(z_deg.is_finite() && r.is_finite()) {
            return rejected;
        }
        let hx: f64 = (0..H).map(|i| h[i] * self.x[i]).sum();
        let nu = wrap_deg(z_deg - hx);
        // P Hᵀ and S = H P Hᵀ + R.
        let ph: [f64; H] = std::array::from_fn(|i| (0..H).map(|j| self.p[i][j] * h[j]).sum());
        let s = (0..H).map(|i| h[i] * ph[i]).sum::<f64>() + r;
        if !(nu.is_finite() && s > 0.0) {
            return rejected;
        }
        let nis = nu * nu / s;
        if gate && nis > CHI2_999[0] {
            return Update {
                nis,
                applied: false,
            };
        }
        let k: [f64; H] = std::array::from_fn(|i| ph[i] / s);
        for (x, ki) in self.x.iter_mut().zip(k) {
            *x += ki * nu;
        }
        self.x[0] = self.x[0].rem_euclid(360.0);
        // Joseph form: P = (I − K H) P (I − K H)ᵀ + K R Kᵀ.
        let mut a = [[0.0; H]; H];
        for i in 0..H {
            for j in 0..H {
                a[i][j] = f64::from(u8::from(i == j)) - k[i] * h[j];
            }
        }
        let mut p = [[0.0; H]; H];
        for i in 0..H {
            for j in 0..H {
                let mut v = k[i] * r * k[j];
                for m in 0..H {
                    for n in 0..H {
                        v += a[i][m] * self.p[m][n] * a[j][n];
                    }
                }
                p[i][j] = v;
            }
        }
        self.p = symmetrize(p);
        Update { nis, applied: true }
    }
}

fn symmetrize(p: Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| 0.5 * (p[i][j] + p[j][i])))
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use crate::nav::{Estimator, EstimatorConfig};

    fn normal(rng: &mut impl Rng) -> f64 {
        let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    fn config(mag_bias_sigma_deg: f64, gyro_bias_sigma_deg_s: f64) -> EstimatorConfig {
        EstimatorConfig {
            gyro_noise_deg_s_rthz: 0.02,
            gyro_bias_sigma_deg_s,
            gyro_bias_walk_deg_s_rts: if gyro_bias_sigma_deg_s > 0.0 {
                1e-4
            } else {
                0.0
            },
            mag_bias_sigma_deg,
            mag_bias_walk_deg_rts: 0.01,
            gating: false,
            ..EstimatorConfig::default()
        }
    }

    /// The 2-state filter (ψ, b) written out by hand, in the textbook
    /// covariance form P⁺ = P − K S Kᵀ (the filter uses Joseph's).
    struct TwoState {
        psi: f64,
        b: f64,
        p00: f64,
        p01: f64,
        p11: f64,
    }

    impl TwoState {
        fn predict(&mut self, dt: f64, rate: f64, q_gyro: f64, q_bias: f64) {
            self.psi += rate * dt;
            self.p00 += q_gyro * dt;
            self.p11 += q_bias * dt;
        }

        /// z = ψ + b (magnetometer) when `with_bias`, else z = ψ.
        fn update(&mut self, z: f64, r: f64, with_bias: bool) {
            let (ph0, ph1) = if with_bias {
                (self.p00 + self.p01, self.p01 + self.p11)
            } else {
                (self.p00, self.p01)
            };
            let s = if with_bias { ph0 + ph1 } else { ph0 } + r;
            let nu = z - if with_bias {
                self.psi + self.b
            } else {
                self.psi
            };
            let (k0, k1) = (ph0 / s, ph1 / s);
            self.psi += k0 * nu;
            self.b += k1 * nu;
            self.p00 -= k0 * s * k0;
            self.p01 -= k0 * s * k1;
            self.p11 -= k1 * s * k1;
        }
    }

    #[test]
    fn the_two_state_filter_matches_a_hand_written_kalman_filter() {
        // No gyro bias state: (ψ, b_m) alone.
        let c = config(4.0, 0.0);
        let mut e = Estimator::new(c, [0.0; 3], 1.0, 0.1, 150.0, 3.0);
        let mut o = TwoState {
            psi: 150.0,
            b: 0.0,
            p00: 9.0,
            p01: 0.0,
            p11: 16.0,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let dt = 0.01;
        for step in 0..3000 {
            let rate = 3.0 * (step as f64 * 0.002).sin();
            e.predict_heading(dt, rate);
            o.predict(dt, rate, 0.02f64.powi(2), 0.01f64.powi(2));
            if step % 10 == 0 {
                let z = o.psi + o.b + 5.0 + 2.0 * normal(&mut rng);
                assert!(e.update_heading(z, 2.0).applied);
                o.update(z, 4.0, true);
            }
            if step % 250 == 125 {
                let z = o.psi + 0.5 * normal(&mut rng);
                assert!(e.update_heading_fix(z, 0.4).applied);
                o.update(z, 0.16, false);
            }
            let p = e.heading_covariance();
            assert!((e.heading_deg() - o.psi).abs() < 1e-9, "step {step}");
            assert!((e.mag_bias_deg() - o.b).abs() < 1e-9, "step {step}");
            for (got, want) in [(p[0][0], o.p00), (p[0][1], o.p01), (p[1][1], o.p11)] {
                assert!((got - want).abs() < 1e-9, "step {step}: {got} vs {want}");
            }
            assert_eq!(p[2][2], 0.0);
            assert_eq!(e.gyro_bias_deg_s(), 0.0);
        }
        // The headings stayed away from north, so no wrap was involved.
        assert!((100.0..200.0).contains(&o.psi), "{}", o.psi);
    }

    /// Matrix product of row-major n×n matrices (the oracle below).
    fn matmul(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let n = a.len();
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| (0..n).map(|k| a[i][k] * b[k][j]).sum())
                    .collect()
            })
            .collect()
    }

    fn transposed(a: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let n = a.len();
        (0..n).map(|i| (0..n).map(|j| a[j][i]).collect()).collect()
    }

    /// The oracle's update: K = P Hᵀ / S, x ← x + K ν, P ← (I − K H) P.
    fn oracle_update(x: &mut [f64], p: &mut Vec<Vec<f64>>, h: [f64; 3], z: f64, r: f64) {
        let ph: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| p[i][j] * h[j]).sum())
            .collect();
        let s: f64 = (0..3).map(|i| h[i] * ph[i]).sum::<f64>() + r;
        let nu = z - (0..3).map(|i| h[i] * x[i]).sum::<f64>();
        let k: Vec<f64> = ph.iter().map(|v| v / s).collect();
        for i in 0..3 {
            x[i] += k[i] * nu;
        }
        let ikh: Vec<Vec<f64>> = (0..3)
            .map(|i| {
                (0..3)
                    .map(|j| f64::from(u8::from(i == j)) - k[i] * h[j])
                    .collect()
            })
            .collect();
        *p = matmul(&ikh, p);
    }

    #[test]
    fn the_three_state_filter_matches_a_generic_kalman_filter() {
        // The textbook filter with explicit F, Q, H matrices: x ← F x + B u,
        // P ← F P Fᵀ + Q; K = P Hᵀ / S, P ← (I − K H) P.
        let c = config(4.0, 0.1);
        let (qr, qm, qg) = (0.02f64.powi(2), 0.01f64.powi(2), 1e-4f64.powi(2));
        let mut e = Estimator::new(c, [0.0; 3], 1.0, 0.1, 150.0, 3.0);
        let mut x = vec![150.0, 0.0, 0.0];
        let mut p = vec![
            vec![9.0, 0.0, 0.0],
            vec![0.0, 16.0, 0.0],
            vec![0.0, 0.0, 0.01],
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let dt = 0.01;
        for step in 0..3000 {
            let rate = 3.0 * (step as f64 * 0.002).sin();
            e.predict_heading(dt, rate);
            let f = vec![
                vec![1.0, 0.0, -dt],
                vec![0.0, 1.0, 0.0],
                vec![0.0, 0.0, 1.0],
            ];
            x = vec![x[0] + (rate - x[2]) * dt, x[1], x[2]];
            p = matmul(&matmul(&f, &p), &transposed(&f));
            let q = [
                [qr * dt + qg * dt.powi(3) / 3.0, 0.0, -qg * dt * dt / 2.0],
                [0.0, qm * dt, 0.0],
                [-qg * dt * dt / 2.0, 0.0, qg * dt],
            ];
            for i in 0..3 {
                for j in 0..3 {
                    p[i][j] += q[i][j];
                }
            }
            if step % 10 == 0 {
                let z = x[0] + x[1] + 5.0 + 2.0 * normal(&mut rng);
                assert!(e.update_heading(z, 2.0).applied);
                oracle_update(&mut x, &mut p, [1.0, 1.0, 0.0], z, 4.0);
            }
            if step % 250 == 125 {
                let z = x[0] + 0.5 * normal(&mut rng);
                assert!(e.update_heading_fix(z, 0.4).applied);
                oracle_update(&mut x, &mut p, [1.0, 0.0, 0.0], z, 0.16);
            }
            let got = e.heading_covariance();
            let state = [e.heading_deg(), e.mag_bias_deg(), e.gyro_bias_deg_s()];
            for i in 0..3 {
                assert!(
                    (state[i] - x[i]).abs() < 1e-9,
                    "step {step}: {state:?} {x:?}"
                );
                for j in 0..3 {
                    let d = (got[i][j] - p[i][j]).abs();
                    assert!(
                        d < 1e-9,
                        "step {step}: P[{i}][{j}] {} vs {}",
                        got[i][j],
                        p[i][j]
                    );
                }
            }
        }
        // The heading stayed away from north, so no wrap was involved.
        assert!((60.0..300.0).contains(&x[0]), "{}", x[0]);
    }

    /// A magnetometer bias `bias_deg` and a gyro bias `gyro_bias`; the true
    /// heading turns; the magnetometer at 10 Hz (σ 2°), heading
    /// observations (σ 0.4°) every `fix_every_s` (none when 0). Returns the
    /// filter, b̂_m's σ after 1.5 s (before the first observation) and at
    /// the end (200 s), and the heading error at the end.
    fn fly(
        c: EstimatorConfig,
        bias_deg: f64,
        gyro_bias: f64,
        fix_every_s: f64,
        seed: u64,
    ) -> (Estimator, f64, f64, f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let dt = 0.01;
        let mut psi = 30.0f64;
        let z0 = psi + bias_deg + 2.0 * normal(&mut rng);
        let mut e = Estimator::new(c, [0.0; 3], 1.0, 0.1, z0, 2.0);
        e.align_heading_to_magnetometer(z0, 2.0);
        let mut early = f64::NAN;
        let fix_every = (fix_every_s / dt).round() as u64;
        for step in 1..=20_000u64 {
            let rate = 10.0 * (step as f64 * dt * 0.05).sin();
            psi = (psi + rate * dt).rem_euclid(360.0);
            let measured = rate + gyro_bias + 0.02 / dt.sqrt() * normal(&mut rng);
            e.predict_heading(dt, measured);
            if step % 10 == 0 {
                e.update_heading(psi + bias_deg + 2.0 * normal(&mut rng), 2.0);
            }
            if fix_every > 0 && step % fix_every == 0 {
                e.update_heading_fix(psi + 0.4 * normal(&mut rng), 0.4);
            }
            if step == 150 {
                early = e.mag_bias_sigma_deg();
            }
        }
        let err = super::wrap_deg(e.heading_deg() - psi);
        let end = e.mag_bias_sigma_deg();
        (e, early, end, err)
    }

    #[test]
    fn the_magnetometer_bias_is_learned_from_heading_observations() {
        for (seed, bias) in [(1u64, 7.0), (2, -4.0), (3, 11.0), (4, 0.5)] {
            let (e, early, end, heading) = fly(config(5.0, 0.0), bias, 0.0, 2.0, seed);
            assert!(
                heading.abs() <= 3.0 * e.heading_sigma_deg(),
                "seed {seed}: {heading}"
            );
            let err = e.mag_bias_deg() - bias;
            assert!(
                err.abs() <= 2.0 * end,
                "seed {seed}: b̂ − b = {err}, σ {end}"
            );
            assert!(err.abs() < 0.3, "seed {seed}: b̂ − b = {err}");
            assert!(end < early / 5.0, "seed {seed}: σ {early} → {end}");
            assert!(end < 0.3, "seed {seed}: σ {end}");
        }
    }

    #[test]
    fn without_heading_observations_the_bias_stays_unknown() {
        // The test above can fail: the magnetometer alone does not tell the
        // heading from its bias.
        let (e, _, end, _) = fly(config(5.0, 0.0), 7.0, 0.0, 0.0, 1);
        assert!(end > 4.9, "σ {end}");
        assert!(e.mag_bias_deg().abs() < 0.5, "{}", e.mag_bias_deg());
    }

    #[test]
    fn a_gyro_bias_is_learned_and_does_not_leak_into_the_magnetometer_bias() {
        let (e, _, end, heading) = fly(config(5.0, 0.1), 7.0, 0.15, 2.0, 5);
        assert!(heading.abs() <= 3.0 * e.heading_sigma_deg(), "{heading}");
        let err = e.mag_bias_deg() - 7.0;
        assert!(err.abs() <= 2.0 * end, "b̂ − b = {err}, σ {end}");
        let g = e.gyro_bias_deg_s() - 0.15;
        assert!(
            g.abs() <= 3.0 * e.gyro_bias_sigma_deg_s(),
            "gyro bias error {g}"
        );
        assert!(e.gyro_bias_sigma_deg_s() < 0.02);
        // Without the gyro bias state the same flight biases b̂_m: the
        // heading lags the gyro bias between fixes.
        let (e, _, end, heading) = fly(config(5.0, 0.0), 7.0, 0.15, 2.0, 5);
        let err = e.mag_bias_deg() - 7.0;
        assert!(err.abs() > 2.0 * end, "b̂ − b = {err}, σ {end}");
        assert!(heading.abs() > 3.0 * e.heading_sigma_deg(), "{heading}");
    }

    #[test]
    fn aligning_to_the_magnetometer_couples_heading_and_bias() {
        let c = config(5.0, 0.0);
        let mut e = Estimator::new(c, [0.0; 3], 1.0, 0.1, 0.0, 0.0);
        e.align_heading_to_magnetometer(33.0, 2.0);
        let p = e.heading_covariance();
        assert_eq!(e.heading_deg(), 33.0);
        assert!((p[0][0] - 29.0).abs() < 1e-12 && (p[0][1] + 25.0).abs() < 1e-12);
        // So the predicted magnetometer reading ψ + b has the noise's σ only.
        let s = p[0][0] + 2.0 * p[0][1] + p[1][1];
        assert!((s - 4.0).abs() < 1e-12, "{s}");
    }
}
