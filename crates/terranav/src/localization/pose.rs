//! The pose search (docs/design.md §10): the heading and altitude that the
//! geometric correction uses are estimates, so recognition searches over
//! hypotheses of their error.
//!
//! A [`PoseUncertainty`] (σ of the heading in degrees, σ of the altitude as
//! a fraction) spans a **lattice** of hypotheses covering ±3σ: rotations
//! [`HEADING_STEP_DEG`] or less apart, scales [`SCALE_STEP`] or less apart.
//! The query's structural image of each hypothesis is sampled from its
//! patch ([`crate::imagery::QueryPatch`]) on first use.
//!
//! - **Stage 1** compares every candidate on the coarse level under every
//!   [`COARSE_EVERY`]-th rotation of the lattice through the reported one
//!   (and an end more than half that from them; scale as reported: the
//!   coarse level tolerates a few percent) and keeps, per candidate, the
//!   best (rotation, offset). On a base large enough for stage 0, stage 0
//!   does that on the f = 4 level and stage 1 compares each candidate it
//!   keeps under its stage-0 rotation alone.
//! - **Stage 2**, for each shortlisted candidate, climbs the lattice from
//!   there (rotation and scale neighbours, each with the full-resolution
//!   offset hill climb) to the best (hypothesis, offset); the methods then
//!   compare that hypothesis's signals with the windows around that offset.
//! - **The fix** refines the winner's hypothesis by parabolas through the
//!   guide's AM at its lattice neighbours, corrects the view by it, and
//!   reports the correction (an observation of the heading and altitude).
//!
//! With σ = 0 the lattice is the reported pose alone and the search is the
//! one of the module docs of [`crate::localization`].

use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use super::coarse::LevelQuery;
use crate::error::{Error, Result};
use crate::imagery::{GrayImage, PoseHypothesis};
use crate::method::Features;
use crate::method::dtw::Envelope;

/// Default σ of the heading, degrees: a magnetometer near motors.
pub const DEFAULT_HEADING_SIGMA_DEG: f64 = 5.0;
/// Default σ of the altitude above ground, relative (baro at low height).
pub const DEFAULT_ALTITUDE_SIGMA: f64 = 0.05;
/// Largest σ of the heading accepted, degrees.
pub const MAX_HEADING_SIGMA_DEG: f64 = 45.0;
/// Largest σ of the altitude accepted, relative.
pub const MAX_ALTITUDE_SIGMA: f64 = 0.25;
/// Largest distance between neighbouring rotation hypotheses, degrees.
pub const HEADING_STEP_DEG: f64 = 4.0;
/// Largest distance between neighbouring scale hypotheses, relative.
pub const SCALE_STEP: f64 = 0.04;
/// Stage 1 tries every this-many-th rotation of the lattice (3: no
/// rotation more than one step, 3.75° at the default σ, from one it tries;
/// the pose climb takes it from there. Measured against every second, with
/// both ends: 5 → 3 coarse rotations, about −7 % a frame with the pose
/// search, the same top-1 in the pose conditions and Landsat near-infrared
/// 72.0 → 72.6 %, docs/speed.md).
pub const COARSE_EVERY: usize = 3;

/// Uncertainty of the reported pose (1σ).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseUncertainty {
    /// σ of the heading, degrees (0..=45).
    pub heading_sigma_deg: f64,
    /// σ of the altitude above ground, as a fraction (0..=0.25).
    pub altitude_sigma: f64,
}

impl Default for PoseUncertainty {
    fn default() -> Self {
        PoseUncertainty {
            heading_sigma_deg: DEFAULT_HEADING_SIGMA_DEG,
            altitude_sigma: DEFAULT_ALTITUDE_SIGMA,
        }
    }
}

impl PoseUncertainty {
    /// The reported pose is exact: no pose search.
    pub const NONE: PoseUncertainty = PoseUncertainty {
        heading_sigma_deg: 0.0,
        altitude_sigma: 0.0,
    };

    /// Checks both σ.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `heading_sigma_deg` or
    /// `altitude_sigma` for a negative, non-finite or too large value.
    pub fn validate(&self) -> Result<()> {
        let h = self.heading_sigma_deg;
        if !(h.is_finite() && (0.0..=MAX_HEADING_SIGMA_DEG).contains(&h)) {
            return Err(Error::invalid(
                "heading_sigma_deg",
                h,
                format!("must be a finite σ in 0..={MAX_HEADING_SIGMA_DEG} degrees"),
            ));
        }
        let a = self.altitude_sigma;
        if !(a.is_finite() && (0.0..=MAX_ALTITUDE_SIGMA).contains(&a)) {
            return Err(Error::invalid(
                "altitude_sigma",
                a,
                format!(
                    "must be a finite σ in 0..={MAX_ALTITUDE_SIGMA} (a fraction of the altitude)"
                ),
            ));
        }
        Ok(())
    }
}

/// Symmetric points covering ±`half` at most `step` apart (0 included).
fn axis(half: f64, step: f64) -> Vec<f64> {
    if half <= 0.0 {
        return vec![0.0];
    }
    let n = (half / step).ceil() as i64;
    let d = half / n as f64;
    (-n..=n).map(|k| k as f64 * d).collect()
}

/// The lattice of hypotheses: rotations × scales, row-major by scale.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Lattice {
    rotations: Vec<f64>,
    scales: Vec<f64>,
}

impl Lattice {
    pub(super) fn new(u: &PoseUncertainty) -> Self {
        Lattice {
            rotations: axis(3.0 * u.heading_sigma_deg, HEADING_STEP_DEG),
            scales: axis(3.0 * u.altitude_sigma, SCALE_STEP),
        }
    }

    /// The reported pose only.
    pub(super) fn identity_only() -> Self {
        Lattice::new(&PoseUncertainty::NONE)
    }

    pub(super) fn len(&self) -> usize {
        self.rotations.len() * self.scales.len()
    }

    fn coords(&self, h: usize) -> (usize, usize) {
        (h % self.rotations.len(), h / self.rotations.len())
    }

    fn index(&self, i: usize, j: usize) -> usize {
        j * self.rotations.len() + i
    }

    /// The reported pose's index.
    pub(super) fn identity(&self) -> usize {
        self.index(self.rotations.len() / 2, self.scales.len() / 2)
    }

    /// The hypothesis at index `h`.
    pub(super) fn hypothesis(&self, h: usize) -> PoseHypothesis {
        let (i, j) = self.coords(h);
        PoseHypothesis {
            rotation_deg: self.rotations[i],
            scale: 1.0 + self.scales[j],
        }
    }

    /// The index of the lattice point nearest to `p`.
    pub(super) fn nearest(&self, p: PoseHypothesis) -> usize {
        let near = |v: &[f64], x: f64| {
            (0..v.len())
                .min_by(|&a, &b| (v[a] - x).abs().total_cmp(&(v[b] - x).abs()))
                .unwrap_or(0)
        };
        self.index(
            near(&self.rotations, p.rotation_deg),
            near(&self.scales, p.scale - 1.0),
        )
    }

    /// Stage 1's hypotheses: every [`COARSE_EVERY`]-th rotation through the
    /// centre, and an end of the lattice more than ⌊COARSE_EVERY/2⌋ steps
    /// from the nearest of them (so that no rotation is further than that
    /// from one stage 1 tries: at the default σ, −11.25°, 0 and 11.25° for
    /// ±15° in 3.75° steps), reported scale.
    pub(super) fn coarse(&self) -> Vec<usize> {
        let n = self.rotations.len();
        let c = n / 2;
        let j = self.scales.len() / 2;
        let e = COARSE_EVERY;
        let mut out: Vec<usize> = (0..n)
            .filter(|&i| {
                i.abs_diff(c) % e == 0 || ((i == 0 || i + 1 == n) && i.abs_diff(c) % e > e / 2)
            })
            .map(|i| self.index(i, j))
            .collect();
        out.dedup();
        out
    }

    /// The (up to four) rotation and scale neighbours of `h`.
    pub(super) fn neighbours(&self, h: usize) -> Vec<usize> {
        let (i, j) = self.coords(h);
        let mut out = Vec::with_capacity(4);
        if i > 0 {
            out.push(self.index(i - 1, j));
        }
        if i + 1 < self.rotations.len() {
            out.push(self.index(i + 1, j));
        }
        if j > 0 {
            out.push(self.index(i, j - 1));
        }
        if j + 1 < self.scales.len() {
            out.push(self.index(i, j + 1));
        }
        out
    }

    /// The neighbour of `h` one step up (`up`) or down along `axis` (0:
    /// rotation, 1: scale), `None` past the lattice's end.
    pub(super) fn step(&self, h: usize, axis: usize, up: bool) -> Option<usize> {
        let (i, j) = self.coords(h);
        let (at, len) = if axis == 0 {
            (i, self.rotations.len())
        } else {
            (j, self.scales.len())
        };
        let to = if up { at + 1 } else { at.checked_sub(1)? };
        (to < len).then(|| {
            if axis == 0 {
                self.index(to, j)
            } else {
                self.index(i, to)
            }
        })
    }

    /// The distance between neighbouring rotations (degrees) and scales
    /// (0 for an axis with one point).
    pub(super) fn steps(&self) -> (f64, f64) {
        let step = |v: &[f64]| if v.len() > 1 { v[1] - v[0] } else { 0.0 };
        (step(&self.rotations), step(&self.scales))
    }
}

/// Every member's features of a query, with the DTW envelopes (`None`
/// for the other methods), in member order.
pub(super) type Prepared = (Vec<Features>, Vec<Option<Envelope>>);

/// The query under one hypothesis: the structural image of the guide's
/// representation with Σq, Σq², the coarse window of stage 1 (and of stage
/// 0), the structural image of each representation, and (on first use) the
/// members' features.
#[derive(Clone, Debug)]
pub(super) struct Hyp {
    pub structural: GrayImage,
    pub sums: (f64, f64),
    /// The structural image in the full-resolution level's fixed point (the
    /// guide's hill climb), made on first use
    /// ([`super::Recognizer::full_window`]).
    pub full: OnceLock<LevelQuery>,
    /// Stage 1's window (f = 2), made on first use
    /// ([`super::Recognizer::coarse_window`]): the hypotheses of the pose
    /// climb never need it.
    pub coarse: OnceLock<LevelQuery>,
    /// The stage-0 window (f = 4), when the recognizer has that level,
    /// likewise ([`super::Recognizer::tiny_window`]).
    pub tiny: OnceLock<Option<LevelQuery>>,
    /// The pose it is sampled under (its representations not made yet are
    /// sampled from the query's patch under it).
    pub pose: PoseHypothesis,
    /// Brightness C_s (N×N); made with the hypothesis when it is the
    /// guide's, else on the first use of the members (`None`: flat).
    pub brightness: OnceLock<Option<GrayImage>>,
    /// Orientation image (N × 3N), likewise, when the base uses it.
    pub orientation: OnceLock<Option<GrayImage>>,
    /// Features and DTW envelopes per member (`None`: a representation the
    /// members need is missing).
    pub prepared: OnceLock<Option<Prepared>>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coarse_rotations(heading_sigma_deg: f64) -> Vec<f64> {
        let l = Lattice::new(&PoseUncertainty {
            heading_sigma_deg,
            altitude_sigma: 0.05,
        });
        l.coarse()
            .into_iter()
            .map(|h| {
                assert_eq!(l.hypothesis(h).scale, 1.0);
                l.hypothesis(h).rotation_deg
            })
            .collect()
    }

    #[test]
    fn a_step_along_an_axis_is_the_neighbour_there_or_none_past_the_end() {
        let l = Lattice::new(&PoseUncertainty::default());
        let (dr, ds) = l.steps();
        for h in 0..l.len() {
            let p = l.hypothesis(h);
            for (axis, up) in [(0, false), (0, true), (1, false), (1, true)] {
                let sign = if up { 1.0 } else { -1.0 };
                let want = if axis == 0 {
                    (p.rotation_deg + sign * dr, p.scale)
                } else {
                    (p.rotation_deg, p.scale + sign * ds)
                };
                match l.step(h, axis, up) {
                    Some(k) => {
                        let got = l.hypothesis(k);
                        assert!(l.neighbours(h).contains(&k));
                        assert!((got.rotation_deg - want.0).abs() < 1e-9);
                        assert!((got.scale - want.1).abs() < 1e-9);
                    }
                    None => {
                        let nearest = l.hypothesis(l.nearest(PoseHypothesis {
                            rotation_deg: want.0,
                            scale: want.1,
                        }));
                        assert_eq!(nearest, p, "{h} axis {axis} up {up}: past the end");
                    }
                }
            }
        }
    }

    #[test]
    fn stage_one_tries_rotations_near_every_one_of_the_lattice() {
        // The default σ: ±15° in 3.75° steps, every third through 0.
        assert_eq!(coarse_rotations(5.0), vec![-11.25, 0.0, 11.25]);
        // ±6° in 3° steps: the ends, two steps out, too.
        assert_eq!(coarse_rotations(2.0), vec![-6.0, 0.0, 6.0]);
        assert_eq!(coarse_rotations(0.0), vec![0.0]);
        for sigma in [0.5, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0, 20.0, 45.0] {
            let l = Lattice::new(&PoseUncertainty {
                heading_sigma_deg: sigma,
                altitude_sigma: 0.0,
            });
            let (step, _) = l.steps();
            let tried = coarse_rotations(sigma);
            for i in 0..l.len() {
                let r = l.hypothesis(i).rotation_deg;
                let near = tried
                    .iter()
                    .map(|t| (t - r).abs())
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    near <= (COARSE_EVERY / 2) as f64 * step + 1e-9,
                    "σ {sigma}: {r}° is {near}° from stage 1's rotations"
                );
            }
        }
    }
}
