//! What is streamed between terrain fixes: an [`EstimateSource`] takes the
//! accepted fixes and answers with a dead-reckoned position at any time.
//! [`ConstantVelocity`] is this crate's own simple implementation; a Kalman
//! estimator (`terranav::nav`) plugs in through the same trait.

/// An accepted terrain fix as the estimator sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FixSample {
    /// Time of the frame's capture, seconds (the bridge's time base).
    pub t_s: f64,
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// 1σ per axis, metres.
    pub sigma_m: f64,
}

/// A horizontal estimate at some time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// East velocity, m/s.
    pub vx_mps: f64,
    /// North velocity, m/s.
    pub vy_mps: f64,
    /// 1σ of the position per axis, metres.
    pub sigma_m: f64,
    /// 1σ of the velocity per axis, m/s.
    pub sigma_v_mps: f64,
    /// Time since the last accepted fix, seconds.
    pub age_s: f64,
}

/// A source of dead-reckoned estimates between terrain fixes.
pub trait EstimateSource: Send {
    /// Takes an accepted fix (fixes arrive in time order).
    fn fix(&mut self, fix: &FixSample);
    /// The estimate at `t_s`, or `None` before the first fix.
    fn estimate(&self, t_s: f64) -> Option<Estimate>;
}

/// Constant-velocity extrapolation from the last two accepted fixes:
/// p(t) = p₁ + v (t − t₁), v = (p₁ − p₀)/(t₁ − t₀), with
/// σ_v² = (σ₀² + σ₁²)/(t₁ − t₀)² + σ_a², and σ(t)² = σ₁² + σ_v² (t − t₁)².
/// With one fix the velocity is zero with σ_v = [`ConstantVelocity::initial_sigma_v_mps`].
/// Fixes further apart than `max_gap_s` do not make a velocity (the
/// vehicle may have turned).
#[derive(Clone, Debug)]
pub struct ConstantVelocity {
    last: Option<FixSample>,
    previous: Option<FixSample>,
    /// σ of the velocity with a single fix, m/s.
    pub initial_sigma_v_mps: f64,
    /// Unmodelled velocity change (manoeuvres) added to σ_v, m/s.
    pub sigma_a_mps: f64,
    /// Largest gap between two fixes that still makes a velocity, seconds.
    pub max_gap_s: f64,
}

impl Default for ConstantVelocity {
    fn default() -> Self {
        ConstantVelocity {
            last: None,
            previous: None,
            initial_sigma_v_mps: 5.0,
            sigma_a_mps: 0.5,
            max_gap_s: 5.0,
        }
    }
}

impl ConstantVelocity {
    /// An extrapolator with the default σ's.
    pub fn new() -> Self {
        Self::default()
    }

    fn velocity(&self) -> ((f64, f64), f64) {
        match (self.previous, self.last) {
            (Some(a), Some(b)) if b.t_s > a.t_s && b.t_s - a.t_s <= self.max_gap_s => {
                let dt = b.t_s - a.t_s;
                let sigma = ((a.sigma_m.powi(2) + b.sigma_m.powi(2)) / (dt * dt)
                    + self.sigma_a_mps.powi(2))
                .sqrt();
                (((b.x_m - a.x_m) / dt, (b.y_m - a.y_m) / dt), sigma)
            }
            _ => ((0.0, 0.0), self.initial_sigma_v_mps),
        }
    }
}

impl EstimateSource for ConstantVelocity {
    fn fix(&mut self, fix: &FixSample) {
        self.previous = self.last.take();
        self.last = Some(*fix);
    }

    fn estimate(&self, t_s: f64) -> Option<Estimate> {
        let last = self.last?;
        let ((vx, vy), sigma_v) = self.velocity();
        // Before the fix's own time (a late frame) hold the fix.
        let dt = (t_s - last.t_s).max(0.0);
        Some(Estimate {
            x_m: last.x_m + vx * dt,
            y_m: last.y_m + vy * dt,
            vx_mps: vx,
            vy_mps: vy,
            sigma_m: (last.sigma_m.powi(2) + (sigma_v * dt).powi(2)).sqrt(),
            sigma_v_mps: sigma_v,
            age_s: dt,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fix(t_s: f64, x_m: f64, y_m: f64) -> FixSample {
        FixSample {
            t_s,
            x_m,
            y_m,
            sigma_m: 1.0,
        }
    }

    #[test]
    fn nothing_before_the_first_fix_and_a_hold_after_it() {
        let mut cv = ConstantVelocity::new();
        assert!(cv.estimate(0.0).is_none());
        cv.fix(&fix(1.0, 10.0, 20.0));
        let e = cv.estimate(3.0).unwrap();
        assert_eq!((e.x_m, e.y_m, e.vx_mps), (10.0, 20.0, 0.0));
        // σ² = 1 + (5 · 2)²
        assert!((e.sigma_m - 101f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn a_straight_line_is_extrapolated_exactly() {
        let mut cv = ConstantVelocity::new();
        cv.fix(&fix(0.0, 0.0, 0.0));
        cv.fix(&fix(2.0, 10.0, -4.0));
        let e = cv.estimate(3.5).unwrap();
        assert!((e.x_m - 17.5).abs() < 1e-12 && (e.y_m + 7.0).abs() < 1e-12);
        assert_eq!((e.vx_mps, e.vy_mps), (5.0, -2.0));
        // σ_v² = 2/4 + 0.25; σ² = 1 + σ_v² · 1.5²
        let sv2 = 0.5 + 0.25;
        assert!((e.sigma_m - (1.0 + sv2 * 2.25f64).sqrt()).abs() < 1e-12);
        assert!((e.age_s - 1.5).abs() < 1e-12);
    }

    #[test]
    fn fixes_far_apart_make_no_velocity() {
        let mut cv = ConstantVelocity::new();
        cv.fix(&fix(0.0, 0.0, 0.0));
        cv.fix(&fix(10.0, 100.0, 0.0));
        assert_eq!(cv.estimate(11.0).unwrap().vx_mps, 0.0);
    }
}
