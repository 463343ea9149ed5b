//! The recognizer and the ensemble decision: [`Recognizer::new`] (weights
//! w_k normalised globally or per checkpoint), the nine windows around the
//! guide's offset, every method's D_k, D_A (eq. 5), the top-k with
//! P* = argmin D_A (eq. 7) and κ, and the fix of P* (paper §3.5).

use std::sync::OnceLock;

use rayon::prelude::*;

use super::coarse::CoarseLevel;
use super::{
    Candidate, CheckpointDistances, Fix, Guided, Query, Recognition, Recognizer, SearchOptions,
    SearchStats, Weighting,
};
use crate::error::{Error, Result};
use crate::imagery::{PoseHypothesis, Representation, window_channels};
use crate::io::base::{Profile, ReferenceBase};
use crate::method::{Features, Member, Methods, PerMember};

impl Recognizer {
    /// A recognizer over `base`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for options out of range or weights that
    /// are all zero on the base's methods.
    pub fn new(base: ReferenceBase, options: SearchOptions) -> Result<Self> {
        if options.coarse_steps < 2 {
            return Err(Error::invalid(
                "coarse_steps",
                options.coarse_steps,
                "must be ≥ 2",
            ));
        }
        if options.top_k < 2 {
            return Err(Error::invalid("top_k", options.top_k, "must be ≥ 2"));
        }
        let methods = Methods::new(&base.params.method_config)?;
        let global = match &options.weights {
            Some(w) => w.clone(),
            None => base.global()?.weights,
        };
        let members = base.params.members();
        let norm = |w: &PerMember<f64>| -> Result<PerMember<f64>> {
            let sum: f64 = members.iter().map(|&m| w.get(m).max(0.0)).sum();
            if !(sum > 0.0 && sum.is_finite()) {
                return Err(Error::invalid(
                    "weights",
                    format!("{w:?}"),
                    "must be positive on the base's members",
                ));
            }
            Ok(PerMember::from_fn(|m| {
                if members.contains(&m) {
                    w.get(m).max(0.0) / sum
                } else {
                    0.0
                }
            }))
        };
        let weights = match (options.weighting, options.weights.is_some()) {
            (Weighting::PerCheckpoint, false) => base
                .checkpoints
                .iter()
                .map(|c| norm(&Profile::from_json(&c.profile)?.weights))
                .collect::<Result<Vec<_>>>()?,
            _ => vec![norm(&global)?; base.checkpoints.len()],
        };
        let g = norm(&global)?;
        let share = |r: Representation| -> f64 {
            members
                .iter()
                .filter(|m| m.representation == r)
                .map(|&m| *g.get(m))
                .sum()
        };
        let guide = if base.params.uses_orientation()
            && share(Representation::Orientation) > share(Representation::Brightness)
        {
            Representation::Orientation
        } else {
            Representation::Brightness
        };
        let coarse = CoarseLevel::new(&base, guide);
        let full = CoarseLevel::full(&base, guide);
        let tiny = CoarseLevel::tiny(&base, guide);
        Ok(Recognizer {
            base,
            methods,
            members,
            weights,
            guide,
            options,
            ncc_spectra: OnceLock::new(),
            coarse,
            full,
            tiny,
        })
    }

    /// The base.
    pub fn base(&self) -> &ReferenceBase {
        &self.base
    }

    /// The options.
    pub fn options(&self) -> &SearchOptions {
        &self.options
    }

    /// Replaces the weights of eq. (5) (normalised over the base's methods).
    ///
    /// # Errors
    /// As [`Recognizer::new`].
    pub fn with_weights(self, weights: PerMember<f64>) -> Result<Self> {
        let options = SearchOptions {
            weights: Some(weights),
            ..self.options.clone()
        };
        Recognizer::new(self.base, options)
    }

    /// The nine windows' features around `offset` (clamped), per base
    /// member (a window is skipped where one of its representations is
    /// flat).
    pub(super) fn neighbourhood(&self, index: usize, offset: (i32, i32)) -> Vec<Vec<Features>> {
        self.neighbourhood_of(index, offset, |_| true)
    }

    /// [`Recognizer::neighbourhood`] with the features of the members
    /// `used(member index)` selects only (the others empty): the same
    /// windows, the same values where used.
    pub(super) fn neighbourhood_of(
        &self,
        index: usize,
        offset: (i32, i32),
        used: impl Fn(usize) -> bool + Copy,
    ) -> Vec<Vec<Features>> {
        let p = &self.base.params;
        let r = p.search_radius_px() as i32;
        let n = p.window_px();
        let c = &self.base.checkpoints[index];
        let mut out = Vec::with_capacity(9);
        for dy in -1..=1 {
            for dx in -1..=1 {
                let (x, y) = (offset.0 + dx, offset.1 + dy);
                if x.abs() > r || y.abs() > r {
                    continue;
                }
                let (u, v) = ((x + r) as usize, (y + r) as usize);
                let b = window_channels(&c.structural, 1, u, v, n);
                let o = c
                    .orientation
                    .as_ref()
                    .and_then(|o| window_channels(o, 3, u, v, n));
                if let Some(f) = self.features_of(b.as_ref(), o.as_ref(), used) {
                    out.push(f);
                }
            }
        }
        out
    }

    /// Brute force: every method's distance to every checkpoint (within the
    /// fixed search), one row per checkpoint in base order, for per-method
    /// rankings. Checkpoints outside the shortlist get D_k = ∞ and their
    /// stage-1 offset.
    pub fn table(&self, q: &Query) -> Vec<CheckpointDistances> {
        let all: Vec<usize> = (0..self.base.checkpoints.len()).collect();
        let mut rows: Vec<CheckpointDistances> = if self.options.shortlist == 0 {
            Vec::new()
        } else {
            self.stage1(q, &all)
                .into_iter()
                .enumerate()
                .map(|(index, (offset_px, _, h))| CheckpointDistances {
                    index,
                    pose: q.lattice.hypothesis(h),
                    distances: PerMember::from_fn(|m| {
                        if self.members.contains(&m) {
                            f64::INFINITY
                        } else {
                            f64::NAN
                        }
                    }),
                    offset_px,
                })
                .collect()
        };
        let run = |&(i, (offset, _), h): &Guided| self.distances_at(q, h, i, offset);
        let list = self.shortlisted(q, &all);
        let full: Vec<CheckpointDistances> = if self.options.parallel {
            list.par_iter().map(run).collect()
        } else {
            list.iter().map(run).collect()
        };
        if rows.is_empty() {
            return full;
        }
        for row in full {
            let i = row.index;
            rows[i] = row;
        }
        rows
    }

    /// Brute-force distances of one checkpoint (its own guide, as if it
    /// were on the shortlist).
    pub fn checkpoint_distances(&self, q: &Query, index: usize) -> CheckpointDistances {
        let (offset, _, h) = self.guide_of(q, index);
        self.distances_at(q, h, index, offset)
    }

    /// Every method's distance to checkpoint `index` over the nine windows
    /// around the guide's `offset`, under hypothesis `h`.
    fn distances_at(
        &self,
        q: &Query,
        h: usize,
        index: usize,
        offset: (i32, i32),
    ) -> CheckpointDistances {
        let mut distances = PerMember::from_fn(|_| f64::NAN);
        if let Some(hyp) = self.hyp(q, h)
            && let Some((features, _)) = self.prepared(q.source.as_ref().map(|s| &s.patch), hyp)
        {
            let windows = self.neighbourhood(index, offset);
            for (mi, &m) in self.members.iter().enumerate() {
                let method = self.methods.get(m.method);
                let d = windows
                    .iter()
                    .map(|w| method.distance(&features[mi], &w[mi]))
                    .fold(f64::INFINITY, f64::min);
                *distances.get_mut(m) = d;
            }
        }
        CheckpointDistances {
            index,
            distances,
            offset_px: offset,
            pose: q.lattice.hypothesis(h),
        }
    }

    /// D_A (eq. 5, [`crate::recognition::integral_distance`]) of a row of
    /// distances with checkpoint `index`'s weights.
    pub fn integral_metric(&self, index: usize, distances: &PerMember<f64>) -> f64 {
        let w = &self.weights[index];
        let weights: Vec<(Member, f64)> = self.members.iter().map(|&m| (m, *w.get(m))).collect();
        let given = PerMember::from_fn(|m| Some(*distances.get(m)));
        // issue 3's eq. (5); a window set with no finite distance (flat
        // windows only) is infinitely far.
        crate::recognition::integral_distance(
            &given,
            &weights,
            &crate::recognition::DistanceScales(self.base.scales.clone()),
        )
        .unwrap_or(f64::INFINITY)
    }

    /// Recognises `q`: the top-k by D_A (eq. 5), P* (eq. 7) first, and κ.
    pub fn recognize(&self, q: &Query) -> Recognition {
        let all: Vec<usize> = (0..self.base.checkpoints.len()).collect();
        self.recognize_among(q, &all)
    }

    /// [`Recognizer::recognize`] over the checkpoints `among` (indices; the
    /// gate of sequential localisation). An empty gate gives no candidates.
    pub fn recognize_among(&self, q: &Query, among: &[usize]) -> Recognition {
        let list = self.shortlisted(q, among);
        if self.options.pruning {
            self.recognize_pruned(q, &list, among.len())
        } else {
            let run = |&(i, (offset, _), h): &Guided| self.distances_at(q, h, i, offset);
            let table: Vec<CheckpointDistances> = if self.options.parallel {
                list.par_iter().map(run).collect()
            } else {
                list.iter().map(run).collect()
            };
            let mut cands: Vec<Candidate> = table
                .iter()
                .map(|row| {
                    self.candidate(
                        row.index,
                        self.integral_metric(row.index, &row.distances),
                        row.offset_px,
                        row.pose,
                    )
                })
                .collect();
            finish(
                &mut cands,
                self.options.top_k,
                SearchStats {
                    checkpoints: among.len(),
                    shortlisted: table.len(),
                    ..SearchStats::default()
                },
            )
        }
    }

    pub(super) fn candidate(
        &self,
        index: usize,
        d_a: f64,
        offset_px: (i32, i32),
        pose: PoseHypothesis,
    ) -> Candidate {
        Candidate {
            index,
            seq: self.base.checkpoints[index].checkpoint.seq,
            d_a,
            offset_px,
            pose,
        }
    }

    /// Recognition and the metric offset: a fix in local metres.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a query without its fine working area.
    pub fn locate(&self, q: &Query) -> Result<(Fix, Recognition)> {
        let all: Vec<usize> = (0..self.base.checkpoints.len()).collect();
        self.locate_among(q, &all)
    }

    /// [`Recognizer::locate`] among the checkpoints `among`.
    ///
    /// # Errors
    /// As [`Recognizer::locate`]; [`Error::InvalidParameter`] for an empty
    /// gate.
    pub fn locate_among(&self, q: &Query, among: &[usize]) -> Result<(Fix, Recognition)> {
        self.locate_among_at(q, among, self.options.min_reliability)
    }

    /// [`Recognizer::locate`] with the reliability threshold `threshold`
    /// in place of the options' (the consistency check runs for every fix
    /// with κ ≥ it: with 0, for every fix, as the threshold calibration
    /// and the calibration curve of `eval` need).
    ///
    /// # Errors
    /// As [`Recognizer::locate`].
    pub fn locate_at(&self, q: &Query, threshold: f64) -> Result<(Fix, Recognition)> {
        let all: Vec<usize> = (0..self.base.checkpoints.len()).collect();
        self.locate_among_at(q, &all, threshold)
    }

    fn locate_among_at(
        &self,
        q: &Query,
        among: &[usize],
        threshold: f64,
    ) -> Result<(Fix, Recognition)> {
        let rec = self.recognize_among(q, among);
        let best = rec
            .candidates
            .first()
            .ok_or_else(|| Error::invalid("candidates", "none", "no checkpoint passes the gate"))?;
        let mut fix = self.fix(
            q,
            best.index,
            best.offset_px,
            best.pose,
            rec.reliability,
            best.d_a,
        )?;
        fix.accepted = fix.reliability >= threshold;
        if fix.accepted && !self.members_agree(q, &rec.candidates) {
            fix.consistent = false;
            fix.accepted = false;
        }
        Ok((fix, rec))
    }

    /// The consistency check of the members (issue 11): for each
    /// representation the members use, the mean of its members' scaled
    /// distances D_k / s_k (equal weights: the adequacy weights come from
    /// families of the map's own appearance) at each of `candidates`
    /// (their offsets and poses); true when every representation ranks the
    /// first candidate first (a representation with no finite distance at
    /// it abstains), or when there is one representation or one candidate.
    pub fn members_agree(&self, q: &Query, candidates: &[Candidate]) -> bool {
        let mut reps: Vec<Representation> = self.members.iter().map(|m| m.representation).collect();
        reps.dedup();
        if reps.len() < 2 || candidates.len() < 2 {
            return true;
        }
        let rows: Vec<CheckpointDistances> = candidates
            .iter()
            .map(|c| self.distances_at(q, q.lattice.nearest(c.pose), c.index, c.offset_px))
            .collect();
        reps.iter().all(|&r| {
            let score = |row: &CheckpointDistances| {
                let group: Vec<f64> = self
                    .members
                    .iter()
                    .filter(|m| m.representation == r)
                    .map(|&m| row.distances.get(m) / self.base.scales.get(m))
                    .collect();
                group.iter().sum::<f64>() / group.len() as f64
            };
            let first = score(&rows[0]);
            !first.is_finite()
                || rows[1..]
                    .iter()
                    .all(|row| score(row).total_cmp(&first).is_ge())
        })
    }
}

pub(super) fn cmp_candidates(a: &Candidate, b: &Candidate) -> std::cmp::Ordering {
    a.d_a.total_cmp(&b.d_a).then(a.index.cmp(&b.index))
}

pub(super) fn finish(cands: &mut Vec<Candidate>, top_k: usize, stats: SearchStats) -> Recognition {
    cands.sort_by(cmp_candidates);
    cands.truncate(top_k);
    let reliability = match (cands.first(), cands.get(1)) {
        (Some(a), Some(b)) if b.d_a > 0.0 && b.d_a.is_finite() => {
            ((b.d_a - a.d_a) / b.d_a).clamp(0.0, 1.0)
        }
        _ => 0.0,
    };
    Recognition {
        candidates: std::mem::take(cands),
        reliability,
        stats,
    }
}

/// κ of a ranking of distances: (D_(2) − D_(1)) / D_(2).
pub fn reliability(sorted: &[f64]) -> f64 {
    match sorted {
        [a, b, ..] if *b > 0.0 && b.is_finite() => ((b - a) / b).clamp(0.0, 1.0),
        _ => 0.0,
    }
}
