//! Route following over T = {P_1..P_N} (paper §3.6): take-off at home,
//! outbound along T, return along T⁻¹ = {P_N..P_1} (or straight home),
//! landing at home. Each step gives the target waypoint (x_r, y_r, z_r), the
//! position errors Δx = x_r − x, Δy = y_r − y, Δz = z_r − z, and a setpoint
//! on the current leg for the controller.
//!
//! A waypoint is reached when the estimate is within the acceptance radius
//! (horizontal). The setpoint is the point `lookahead_m` ahead, along the
//! leg, of the estimate's projection onto it (never beyond the waypoint), so
//! the vehicle converges to the leg rather than cutting towards the
//! waypoint; the speed limit falls before each waypoint (braking at
//! [`BRAKING_M_S2`] down to [`CORNER_SPEED_M_S`]). On GNSS loss the nearest point of the route is searched and the
//! route continues from the leg it lies on ([`Guidance::on_gnss_loss`]).

use serde::{Deserialize, Serialize};

/// Speed at which a waypoint is reached, m/s.
pub const CORNER_SPEED_M_S: f64 = 0.5;

/// Deceleration planned before a waypoint, m/s².
pub const BRAKING_M_S2: f64 = 1.0;

/// Flight phase.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    /// Climbing above home to the route altitude.
    TakeOff,
    /// Along T.
    Outbound,
    /// Along T⁻¹ (or straight home, [`ReturnMode::Direct`]).
    Return,
    /// Descending over home.
    Landing,
    /// On the ground at home.
    Landed,
}

impl Phase {
    /// Short name (as in the trace CSV).
    pub fn name(self) -> &'static str {
        match self {
            Phase::TakeOff => "take-off",
            Phase::Outbound => "outbound",
            Phase::Return => "return",
            Phase::Landing => "landing",
            Phase::Landed => "landed",
        }
    }
}

/// How to come home after P_N.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReturnMode {
    /// Along the reversed route T⁻¹ (the paper's return mode): every
    /// checkpoint is seen again, in reverse order.
    #[default]
    Reverse,
    /// Straight from P_N to home (no checkpoints on the way).
    Direct,
}

/// What guidance asks for now.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Target {
    /// Phase.
    pub phase: Phase,
    /// Target waypoint (x_r, y_r, z_r), metres.
    pub waypoint_m: [f64; 3],
    /// Δx, Δy, Δz = target waypoint − estimate, metres (paper §3.6).
    pub delta_m: [f64; 3],
    /// Position setpoint on the current leg for the controller, metres.
    pub setpoint_m: [f64; 3],
    /// Speed limit along the leg, m/s.
    pub speed_m_s: f64,
}

/// Route-following state machine.
#[derive(Clone, Debug)]
pub struct Guidance {
    /// Outbound waypoints P_1..P_N (P_1 above home).
    route: Vec<[f64; 3]>,
    home: [f64; 3],
    return_mode: ReturnMode,
    acceptance_radius_m: f64,
    lookahead_m: f64,
    speed_m_s: f64,
    phase: Phase,
    /// The leg being flown: from `legs[i]` to `legs[i + 1]`.
    legs: Vec<[f64; 3]>,
    next: usize,
}

impl Guidance {
    /// Guidance over `route` (waypoints in local metres, z above ground;
    /// at least one), from and back to `home` (on the ground), with
    /// `acceptance_radius_m`, look-ahead and cruise speed.
    ///
    /// # Errors
    /// [`crate::Error::InvalidParameter`] for an empty route or a radius,
    /// look-ahead or speed that is not positive and finite.
    pub fn new(
        route: Vec<[f64; 3]>,
        home: [f64; 3],
        return_mode: ReturnMode,
        acceptance_radius_m: f64,
        lookahead_m: f64,
        speed_m_s: f64,
    ) -> crate::Result<Self> {
        if route.is_empty() {
            return Err(crate::Error::invalid("route", "[]", "needs a waypoint"));
        }
        for (name, v) in [
            ("acceptance_radius_m", acceptance_radius_m),
            ("lookahead_m", lookahead_m),
            ("speed_m_s", speed_m_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(crate::Error::invalid(
                    name,
                    v,
                    "must be positive and finite",
                ));
            }
        }
        let above_home = [home[0], home[1], route[0][2]];
        let legs = vec![home, above_home];
        Ok(Guidance {
            route,
            home,
            return_mode,
            acceptance_radius_m,
            lookahead_m,
            speed_m_s,
            phase: Phase::TakeOff,
            legs,
            next: 1,
        })
    }

    /// Current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Index of the target waypoint in the current phase's sequence: in
    /// [`Phase::Outbound`] the index in T (0-based), in [`Phase::Return`]
    /// with [`ReturnMode::Reverse`] the index in T⁻¹.
    pub fn target_index(&self) -> usize {
        self.next.saturating_sub(1)
    }

    /// The outbound route T.
    pub fn route(&self) -> &[[f64; 3]] {
        &self.route
    }

    /// Home (on the ground).
    pub fn home(&self) -> [f64; 3] {
        self.home
    }

    fn enter(&mut self, phase: Phase, from: [f64; 3]) {
        self.phase = phase;
        self.next = 1;
        self.legs = match phase {
            Phase::TakeOff => vec![self.home, [self.home[0], self.home[1], self.route[0][2]]],
            Phase::Outbound => {
                let mut l = vec![from];
                l.extend_from_slice(&self.route);
                l
            }
            Phase::Return => {
                let cruise = self.route.last().map_or(self.home[2], |p| p[2]);
                let above_home = [self.home[0], self.home[1], cruise];
                match self.return_mode {
                    ReturnMode::Reverse => {
                        let mut l = vec![from];
                        l.extend(self.route.iter().rev().copied());
                        l.push(above_home);
                        l
                    }
                    ReturnMode::Direct => vec![from, above_home],
                }
            }
            Phase::Landing => vec![from, self.home],
            Phase::Landed => vec![self.home, self.home],
        };
    }

    /// GNSS was lost at the estimate `position_m`: the nearest point of the
    /// current phase's remaining legs is searched, and the route continues
    /// from the leg it lies on (paper §3.6: "the system searches for the
    /// nearest control point on the route and determines the direction of
    /// further movement").
    pub fn on_gnss_loss(&mut self, position_m: [f64; 3]) {
        if !matches!(self.phase, Phase::Outbound | Phase::Return) {
            return;
        }
        let mut best = (f64::INFINITY, self.next);
        for i in self.next.max(1)..self.legs.len() {
            let (a, b) = (self.legs[i - 1], self.legs[i]);
            let (_, d) = project(position_m, a, b);
            if d < best.0 {
                best = (d, i);
            }
        }
        self.next = best.1;
    }

    /// Advances the state machine with the estimate `position_m` and
    /// returns the target.
    pub fn update(&mut self, position_m: [f64; 3]) -> Target {
        loop {
            let wp = self.legs[self.next.min(self.legs.len() - 1)];
            let reached = match self.phase {
                Phase::TakeOff => position_m[2] >= wp[2] - 1.0,
                Phase::Landing => position_m[2] <= 0.2 + self.home[2],
                Phase::Landed => false,
                _ => dist_h(position_m, wp) <= self.acceptance_radius_m,
            };
            if !reached {
                break;
            }
            if self.next + 1 < self.legs.len() {
                self.next += 1;
                continue;
            }
            let next_phase = match self.phase {
                Phase::TakeOff => Phase::Outbound,
                Phase::Outbound => Phase::Return,
                Phase::Return => Phase::Landing,
                Phase::Landing | Phase::Landed => Phase::Landed,
            };
            if next_phase == self.phase {
                break;
            }
            self.enter(next_phase, wp);
        }
        let (a, b) = (
            self.legs[self.next.saturating_sub(1)],
            self.legs[self.next.min(self.legs.len() - 1)],
        );
        let setpoint = match self.phase {
            Phase::TakeOff | Phase::Landing | Phase::Landed => b,
            _ => {
                let (t, _) = project(position_m, a, b);
                let len = dist_h(a, b);
                let s = if len > 0.0 {
                    (t * len + self.lookahead_m).min(len) / len
                } else {
                    1.0
                };
                [
                    a[0] + s * (b[0] - a[0]),
                    a[1] + s * (b[1] - a[1]),
                    a[2] + s * (b[2] - a[2]),
                ]
            }
        };
        // Braking before the waypoint: the speed limit falls as
        // √(v_c² + 2·a_b·(d − R)) so that the turn starts slowly.
        let speed_m_s = match self.phase {
            Phase::Outbound | Phase::Return => {
                let d = (dist_h(position_m, b) - self.acceptance_radius_m).max(0.0);
                self.speed_m_s
                    .min((CORNER_SPEED_M_S.powi(2) + 2.0 * BRAKING_M_S2 * d).sqrt())
            }
            _ => self.speed_m_s,
        };
        Target {
            phase: self.phase,
            waypoint_m: b,
            delta_m: [
                b[0] - position_m[0],
                b[1] - position_m[1],
                b[2] - position_m[2],
            ],
            setpoint_m: setpoint,
            speed_m_s,
        }
    }
}

fn dist_h(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Horizontal projection of `p` onto the segment a→b: (t ∈ [0, 1], distance).
fn project(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> (f64, f64) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [a[0] + t * dx, a[1] + t * dy];
    (t, (p[0] - q[0]).hypot(p[1] - q[1]))
}

/// Horizontal distance from `p` to the polyline `route` (metres).
pub fn distance_to_polyline(p: [f64; 3], route: &[[f64; 3]]) -> f64 {
    match route {
        [] => f64::INFINITY,
        [only] => dist_h(p, *only),
        _ => route
            .windows(2)
            .map(|w| project(p, w[0], w[1]).1)
            .fold(f64::INFINITY, f64::min),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Vec<[f64; 3]> {
        vec![[0.0, 0.0, 50.0], [100.0, 0.0, 50.0], [100.0, 100.0, 50.0]]
    }

    #[test]
    fn a_perfect_vehicle_visits_t_then_t_inverse_and_lands_home() {
        let mut g = Guidance::new(
            square(),
            [-20.0, 0.0, 0.0],
            ReturnMode::Reverse,
            1.0,
            5.0,
            10.0,
        )
        .unwrap();
        let mut p = [-20.0, 0.0, 0.0];
        let mut visited = Vec::new();
        for _ in 0..10_000 {
            let t = g.update(p);
            if t.phase == Phase::Landed {
                break;
            }
            if visited.last() != Some(&(t.phase, t.waypoint_m)) {
                visited.push((t.phase, t.waypoint_m));
            }
            // Move 0.5 m towards the setpoint (a kinematic vehicle).
            let d = [
                t.setpoint_m[0] - p[0],
                t.setpoint_m[1] - p[1],
                t.setpoint_m[2] - p[2],
            ];
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            let k = if n > 0.5 { 0.5 / n } else { 1.0 };
            for i in 0..3 {
                p[i] += k * d[i];
            }
        }
        assert_eq!(g.phase(), Phase::Landed);
        let outbound: Vec<_> = visited
            .iter()
            .filter(|v| v.0 == Phase::Outbound)
            .map(|v| v.1)
            .collect();
        assert_eq!(outbound, square());
        let back: Vec<_> = visited
            .iter()
            .filter(|v| v.0 == Phase::Return)
            .map(|v| v.1)
            .collect();
        let mut rev = square();
        rev.reverse();
        // T⁻¹ starts at P_N, where the outbound leg ended.
        rev.remove(0);
        rev.push([-20.0, 0.0, 50.0]);
        assert_eq!(back, rev);
        assert!(p[2] < 0.3 && (p[0] + 20.0).hypot(p[1]) <= 1.0, "{p:?}");
    }

    #[test]
    fn delta_is_waypoint_minus_position() {
        let mut g = Guidance::new(
            square(),
            [0.0, 0.0, 0.0],
            ReturnMode::Reverse,
            1.0,
            5.0,
            10.0,
        )
        .unwrap();
        let t = g.update([1.0, 2.0, 3.0]);
        assert_eq!(t.waypoint_m, [0.0, 0.0, 50.0]);
        assert_eq!(t.delta_m, [-1.0, -2.0, 47.0]);
    }

    #[test]
    fn gnss_loss_continues_from_the_nearest_leg() {
        let mut g = Guidance::new(
            square(),
            [0.0, 0.0, 0.0],
            ReturnMode::Reverse,
            1.0,
            5.0,
            10.0,
        )
        .unwrap();
        g.update([0.0, 0.0, 50.0]);
        g.update([0.0, 0.0, 50.0]);
        assert_eq!(g.phase(), Phase::Outbound);
        // Off to the side of the second leg.
        g.on_gnss_loss([103.0, 40.0, 50.0]);
        let t = g.update([103.0, 40.0, 50.0]);
        assert_eq!(t.waypoint_m, [100.0, 100.0, 50.0]);
    }

    #[test]
    fn bad_parameters_are_refused() {
        assert!(Guidance::new(vec![], [0.0; 3], ReturnMode::Reverse, 1.0, 5.0, 10.0).is_err());
        assert!(Guidance::new(square(), [0.0; 3], ReturnMode::Reverse, 1.0, 5.0, -1.0).is_err());
    }

    #[test]
    fn polyline_distance_is_the_nearest_leg() {
        assert!((distance_to_polyline([50.0, 3.0, 0.0], &square()) - 3.0).abs() < 1e-12);
        assert!((distance_to_polyline([104.0, 50.0, 0.0], &square()) - 4.0).abs() < 1e-12);
    }
}
