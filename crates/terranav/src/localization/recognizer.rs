//! The recognizer and the ensemble decision: [`Recognizer::new`] (weights
//! w_k normalised globally or per checkpoint), the nine windows around the
//! guide's offset, every method's D_k, D_A (eq. 5), the top-k with
//! P* = argmin D_A (eq. 7) and κ, and the fix of P* (paper §3.5).

use std::sync::OnceLock;

use rayon::prelude::*;

use super::coarse::CoarseLevel;
use super::pose::Hyp;
use super::{
    Candidate, CheckpointDistances, Fix, Guided, INVARIANT_MEMBER, Invariant, Query, Recognition,
    Recognizer, SearchOptions, SearchStats, Weighting,
};
use crate::error::{Error, Result};
use crate::imagery::{GrayImage, PoseHypothesis, Representation, Windows};
use crate::io::base::{Profile, ReferenceBase};
use crate::method::{Features, Member, Method, Methods, PerMember};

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
        // Only a base with more than STAGE0_MIN_CHECKPOINTS checkpoints ever
        // runs stage 0 (a search is among its checkpoints).
        let tiny = if base.checkpoints.len() > super::STAGE0_MIN_CHECKPOINTS {
            CoarseLevel::tiny(&base, guide)
        } else {
            None
        };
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
    /// member, each with whether it is the window at `offset` (a window is
    /// skipped where one of its representations is flat; a member
    /// [`Recognizer::compared_at`] excludes has empty features there).
    pub(super) fn neighbourhood(&self, index: usize, offset: (i32, i32)) -> Vec<Neighbour> {
        self.window_images(index, offset, |_, _| true)
            .filter_map(|(at, off, b, o)| {
                self.features_of(b.as_ref(), o.as_ref(), |mi| self.reads_window(mi, at))
                    .map(|f| (at, off, f))
            })
            .collect()
    }

    /// Whether member `mi` is the guide representation's AM, whose D_k the
    /// guide's full-resolution level gives from the raw window
    /// ([`super::coarse::CoarseLevel::am_exact`]: Σ q·w and the window's
    /// mean and σ; the same value as AM of the z-scored window's signal up
    /// to rounding) without the window being z-scored or linearised.
    pub(super) fn by_guide(&self, mi: usize) -> bool {
        let m = self.members[mi];
        m.method == Method::Amplitude && m.representation == self.guide
    }

    /// [`Recognizer::by_guide`]'s AM of `hyp` at checkpoint `index`'s window
    /// at `offset`.
    pub(super) fn guide_am(&self, hyp: &Hyp, index: usize, offset: (i32, i32)) -> f64 {
        let image = self
            .base
            .checkpoints
            .get(index)
            .and_then(|c| match self.guide {
                Representation::Brightness => Some(&c.structural),
                Representation::Orientation => c.orientation.as_ref(),
            });
        match image {
            Some(image) => self.full.am_exact(
                (index, image.pixels()),
                offset,
                hyp.structural.pixels(),
                hyp.sums.0,
                hyp.sums.1,
            ),
            None => f64::INFINITY,
        }
    }

    /// Whether member `mi` reads a window of the nine (its features are
    /// made there): compared there ([`Recognizer::compared_at`]) and not
    /// [`Recognizer::by_guide`].
    pub(super) fn reads_window(&self, mi: usize, at_guide: bool) -> bool {
        self.compared_at(mi, at_guide) && !self.by_guide(mi)
    }

    /// Whether member `mi` is compared at a window of the nine: FT
    /// members only at the guide's offset itself (`at_guide`). Their
    /// magnitude spectra are blind to a circular shift of the signal
    /// (method/fourier.rs), so a one-pixel shift moves them little, and
    /// each window costs an FFT of the whole signal (3N² samples on
    /// orientation); every other member at all nine.
    pub(super) fn compared_at(&self, mi: usize, at_guide: bool) -> bool {
        at_guide || self.members[mi].method != Method::Fourier
    }

    /// Member `mi`'s D_k over `windows` (those of
    /// [`Recognizer::neighbourhood`]): the minimum of its distances at the
    /// windows it is compared at, ∞ if none.
    pub(super) fn member_distance(
        &self,
        mi: usize,
        (index, hyp): (usize, &Hyp),
        query: &[Features],
        windows: &[Neighbour],
    ) -> f64 {
        windows
            .iter()
            .filter(|(at, _, _)| self.compared_at(mi, *at))
            .map(|(_, off, w)| {
                if self.by_guide(mi) {
                    self.guide_am(hyp, index, *off)
                } else {
                    self.distance(mi, query, w)
                }
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Member `mi`'s distance between the query's features and one
    /// window's.
    pub(super) fn distance(&self, mi: usize, query: &[Features], window: &[Features]) -> f64 {
        self.methods
            .get(self.members[mi].method)
            .distance(&query[mi], &window[mi])
    }

    /// The z-scored structural windows (brightness, orientation) of the
    /// nine offsets around `offset` (clamped to the search), in row order,
    /// each with whether it is the window at `offset` and its offset, made
    /// one at a time, keeping those where every member's representation is
    /// not flat: exactly the windows [`Recognizer::features_of`] prepares.
    /// A representation `made(representation, at the offset)` rejects is
    /// only checked for flatness (its image `None`).
    pub(super) fn window_images<'a>(
        &'a self,
        index: usize,
        offset: (i32, i32),
        made: impl Fn(Representation, bool) -> bool + Copy + 'static,
    ) -> impl Iterator<Item = WindowImages> + 'a {
        let p = &self.base.params;
        let r = p.search_radius_px() as i32;
        let n = p.window_px();
        let c = &self.base.checkpoints[index];
        let needed = |rep: Representation| self.members.iter().any(|m| m.representation == rep);
        let (need_b, need_o) = (
            needed(Representation::Brightness),
            needed(Representation::Orientation),
        );
        // The offsets of the nine inside the search, a block from (x0, y0).
        let span = |o: i32| ((o - 1).max(-r), (o + 1).min(r));
        let ((x0, x1), (y0, y1)) = (span(offset.0), span(offset.1));
        // The guide's representation has every window's statistics in its
        // full-resolution level already; the other's from tables of the block.
        let block = |image: Option<&'a GrayImage>, rep: Representation| {
            image.and_then(|img| {
                let corner = ((x0 + r) as usize, (y0 + r) as usize);
                let dims = ((x1 - x0 + 1).max(0) as usize, (y1 - y0 + 1).max(0) as usize);
                if rep == self.guide {
                    let stats = (y0..=y1)
                        .flat_map(|y| (x0..=x1).map(move |x| (x, y)))
                        .map(|o| self.full.window_z(index, o))
                        .collect();
                    Windows::with_stats(img, rep.channels(), corner, dims, n, stats)
                } else {
                    Windows::new(img, rep.channels(), corner, dims, n)
                }
            })
        };
        let (wb, wo) = (
            block(Some(&c.structural), Representation::Brightness),
            block(c.orientation.as_ref(), Representation::Orientation),
        );
        (y0..=y1)
            .flat_map(move |y| (x0..=x1).map(move |x| (x, y)))
            .filter_map(move |(x, y)| {
                let at = ((x - x0) as usize, (y - y0) as usize);
                let here = (x, y) == offset;
                let b = representation_window(
                    wb.as_ref(),
                    at,
                    need_b,
                    made(Representation::Brightness, here),
                )?;
                let o = representation_window(
                    wo.as_ref(),
                    at,
                    need_o,
                    made(Representation::Orientation, here),
                )?;
                Some((here, (x, y), b, o))
            })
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
    /// around the guide's `offset` ([`Recognizer::member_distance`]), under
    /// hypothesis `h`.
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
                *distances.get_mut(m) = self.member_distance(mi, (index, hyp), features, &windows);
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
                        row.distances.clone(),
                    )
                })
                .collect();
            let mut invariant = InvariantRanking::default();
            if self.invariant_counts() {
                let scale = *self.base.scales.get(INVARIANT_MEMBER);
                for c in &cands {
                    invariant.offer(
                        *c.distances.get(INVARIANT_MEMBER) / scale,
                        || c.clone(),
                        c.index,
                    );
                }
            }
            finish(
                &mut cands,
                self.options.top_k,
                SearchStats {
                    checkpoints: among.len(),
                    shortlisted: table.len(),
                    ..SearchStats::default()
                },
                invariant.finish(),
            )
        }
    }

    /// Whether the appearance-invariant member is one of the base's and
    /// counts in every checkpoint's D_A (the pruned search compares only
    /// the members that do).
    pub(super) fn invariant_counts(&self) -> bool {
        self.members.contains(&INVARIANT_MEMBER)
            && self.weights.iter().all(|w| *w.get(INVARIANT_MEMBER) > 0.0)
    }

    pub(super) fn candidate(
        &self,
        index: usize,
        d_a: f64,
        offset_px: (i32, i32),
        pose: PoseHypothesis,
        distances: PerMember<f64>,
    ) -> Candidate {
        Candidate {
            index,
            seq: self.base.checkpoints[index].checkpoint.seq,
            d_a,
            offset_px,
            pose,
            distances,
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
    /// in place of the options' (0: every consistent fix accepted, as the
    /// threshold calibration needs).
    ///
    /// # Errors
    /// As [`Recognizer::locate`].
    pub fn locate_at(&self, q: &Query, threshold: f64) -> Result<(Fix, Recognition)> {
        let all: Vec<usize> = (0..self.base.checkpoints.len()).collect();
        self.locate_among_at(q, &all, threshold)
    }

    /// [`Recognizer::locate_among`] with the reliability threshold
    /// `threshold` (as [`Recognizer::locate_at`]).
    ///
    /// # Errors
    /// As [`Recognizer::locate_among`].
    pub fn locate_among_at(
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
        let mut fix = match self.consistency(q, &rec) {
            Consistency::Agree {
                orientation_reliability,
            } => Fix {
                orientation_reliability,
                ..self.fix(
                    q,
                    best.index,
                    best.offset_px,
                    best.pose,
                    rec.reliability,
                    best.d_a,
                )?
            },
            Consistency::Disagree {
                first,
                reliability,
                score,
            } => Fix {
                consistent: false,
                ..self.fix(
                    q,
                    first.index,
                    first.offset_px,
                    first.pose,
                    reliability,
                    score,
                )?
            },
        };
        fix.invariant_reliability = rec.invariant.as_ref().map(|i| i.reliability);
        fix.accepted = fix.acceptance_reliability().is_some_and(|k| k >= threshold);
        Ok((fix, rec))
    }

    /// Whether the consistency check passes ([`Recognizer::consistency`]).
    pub fn members_agree(&self, q: &Query, rec: &Recognition) -> bool {
        matches!(self.consistency(q, rec), Consistency::Agree { .. })
    }

    /// The consistency check of the members (issue 11): P* must be
    ///
    /// - first among the top-k for each representation's members alone
    ///   (the mean of their scaled distances D_k / s_k, equal weights: the
    ///   adequacy weights come from families of the map's own appearance;
    ///   a representation with no finite distance at P* abstains), and
    /// - the appearance-invariant member's first over the whole shortlist
    ///   ([`Invariant`], AM on orientation: blind to the sign of the
    ///   contrast, compressed in its strength, comparing where the edges
    ///   run), where the base has it.
    ///
    /// A change of band, season or light is what makes them disagree, and
    /// under it that member is the one that holds (docs/recognition.md,
    /// "Pose error and appearance change"), so its first becomes the fix's
    /// P*, with its own κ; the fix is not accepted either way. Without it,
    /// the orientation members' first among the top-k. One representation
    /// or one candidate: nothing to check.
    pub fn consistency(&self, q: &Query, rec: &Recognition) -> Consistency {
        let candidates = &rec.candidates;
        let mut reps: Vec<Representation> = self.members.iter().map(|m| m.representation).collect();
        reps.sort();
        reps.dedup();
        if reps.len() < 2 || candidates.len() < 2 {
            return Consistency::Agree {
                orientation_reliability: None,
            };
        }
        // The search's own distances where it compared every member (the
        // same windows, hypothesis and methods: the same values); computed
        // afresh where it skipped one of zero weight.
        let rows: Vec<PerMember<f64>> = candidates
            .iter()
            .map(|c| {
                if self.members.iter().all(|&m| !c.distances.get(m).is_nan()) {
                    c.distances.clone()
                } else {
                    self.distances_at(q, q.lattice.nearest(c.pose), c.index, c.offset_px)
                        .distances
                }
            })
            .collect();
        let score = |r: Representation, row: &PerMember<f64>| {
            let group: Vec<f64> = self
                .members
                .iter()
                .filter(|m| m.representation == r)
                .map(|&m| row.get(m) / self.base.scales.get(m))
                .collect();
            group.iter().sum::<f64>() / group.len() as f64
        };
        let first_of = |r: Representation| {
            let first = score(r, &rows[0]);
            !first.is_finite()
                || rows[1..]
                    .iter()
                    .all(|row| score(r, row).total_cmp(&first).is_ge())
        };
        let invariant = rec.invariant.as_ref();
        let agree = reps.iter().all(|&r| match (r, invariant) {
            (Representation::Orientation, Some(inv)) => inv.candidate.index == candidates[0].index,
            _ => first_of(r),
        });
        if agree {
            let mut orientation: Vec<f64> = rows
                .iter()
                .map(|row| score(Representation::Orientation, row))
                .filter(|d| d.is_finite())
                .collect();
            orientation.sort_by(f64::total_cmp);
            return Consistency::Agree {
                orientation_reliability: Some(reliability(&orientation)),
            };
        }
        if let Some(inv) = invariant {
            return Consistency::Disagree {
                first: inv.candidate.clone(),
                reliability: inv.reliability,
                score: inv.distance,
            };
        }
        let mut order: Vec<(f64, usize)> = rows
            .iter()
            .enumerate()
            .map(|(k, row)| (score(Representation::Orientation, row), k))
            .filter(|(d, _)| d.is_finite())
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let sorted: Vec<f64> = order.iter().map(|o| o.0).collect();
        let (score, k) = order.first().copied().unwrap_or((candidates[0].d_a, 0));
        Consistency::Disagree {
            first: candidates[k].clone(),
            reliability: reliability(&sorted),
            score,
        }
    }
}

/// One window of the nine: whether it is at the guide's offset, its
/// offset, and its structural images, brightness (N×N) and orientation
/// (N × 3N), each where the base has it.
pub(super) type WindowImages = (bool, (i32, i32), Option<GrayImage>, Option<GrayImage>);

/// One window of [`Recognizer::neighbourhood`]: whether it is at the
/// guide's offset, its offset, and every member's features there (empty
/// for a member not compared there or [`Recognizer::by_guide`]).
pub(super) type Neighbour = (bool, (i32, i32), Vec<Features>);

/// One representation's window of [`Recognizer::window_images`], at
/// `at` in the block `windows` (`None`: the base has no such image, or the
/// block leaves it, never for the search's offsets): `None` when a member
/// `need`s it and it is missing or flat (the window is skipped); else the
/// z-scored window if `made` (`None` inside where it is flat), or only the
/// flatness checked.
fn representation_window(
    windows: Option<&Windows>,
    (i, j): (usize, usize),
    need: bool,
    made: bool,
) -> Option<Option<GrayImage>> {
    let Some(ws) = windows else {
        return (!need).then_some(None);
    };
    if made {
        let w = ws.window(i, j);
        (w.is_some() || !need).then_some(w)
    } else {
        (!(need && ws.is_flat(i, j))).then_some(None)
    }
}

/// The outcome of the consistency check ([`Recognizer::consistency`]).
#[derive(Clone, Debug, PartialEq)]
pub enum Consistency {
    /// P* passes (or there is nothing to check).
    Agree {
        /// κ of the orientation members' ranking of the top candidates
        /// ([`Fix::orientation_reliability`]); `None` when there was
        /// nothing to check.
        orientation_reliability: Option<f64>,
    },
    /// It does not: the candidate the appearance-invariant member (or, on a
    /// base without it, the orientation members) ranks first.
    Disagree {
        /// That candidate.
        first: Candidate,
        /// κ of that ranking.
        reliability: f64,
        /// Its scaled distance there.
        score: f64,
    },
}

pub(super) fn cmp_candidates(a: &Candidate, b: &Candidate) -> std::cmp::Ordering {
    a.d_a.total_cmp(&b.d_a).then(a.index.cmp(&b.index))
}

pub(super) fn finish(
    cands: &mut Vec<Candidate>,
    top_k: usize,
    stats: SearchStats,
    invariant: Option<Invariant>,
) -> Recognition {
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
        invariant,
    }
}

/// The running first and second of the appearance-invariant member over
/// the candidates a search visits.
pub(super) struct InvariantRanking {
    first: Option<(f64, Candidate)>,
    second: f64,
}

impl Default for InvariantRanking {
    /// No candidate yet: no first, the second at infinity (a derived
    /// default put it at 0, which made every κ of this ranking 0).
    fn default() -> Self {
        Self {
            first: None,
            second: f64::INFINITY,
        }
    }
}

impl InvariantRanking {
    /// Offers a visited candidate with its D_k / s_k (ties keep the
    /// smaller base index, as the ensemble's ranking does).
    pub(super) fn offer(
        &mut self,
        distance: f64,
        candidate: impl FnOnce() -> Candidate,
        index: usize,
    ) {
        if !distance.is_finite() {
            return;
        }
        match &self.first {
            Some((d, c)) if distance > *d || (distance == *d && index > c.index) => {
                self.second = self.second.min(distance);
            }
            _ => {
                let old = self.first.replace((distance, candidate()));
                self.second = old.map_or(f64::INFINITY, |(d, _)| d).min(self.second);
            }
        }
    }

    /// The candidate `index` finished with D_A = `d_a` and `distances`.
    pub(super) fn complete(&mut self, index: usize, d_a: f64, distances: &PerMember<f64>) {
        if let Some((_, c)) = &mut self.first
            && c.index == index
        {
            c.d_a = d_a;
            c.distances = distances.clone();
        }
    }

    pub(super) fn finish(self) -> Option<Invariant> {
        let (distance, candidate) = self.first?;
        Some(Invariant {
            candidate,
            distance,
            reliability: reliability(&[distance, self.second]),
        })
    }
}

/// κ of a ranking of distances: (D_(2) − D_(1)) / D_(2).
pub fn reliability(sorted: &[f64]) -> f64 {
    match sorted {
        [a, b, ..] if *b > 0.0 && b.is_finite() => ((b - a) / b).clamp(0.0, 1.0),
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn candidate(index: usize) -> Candidate {
        Candidate {
            index,
            seq: index,
            d_a: f64::INFINITY,
            offset_px: (0, 0),
            pose: PoseHypothesis::IDENTITY,
            distances: PerMember::from_fn(|_| f64::NAN),
        }
    }

    #[test]
    fn a_fix_is_judged_on_the_weaker_of_its_two_margins() {
        let fix = |consistent: bool, reliability: f64, invariant: Option<f64>| Fix {
            consistent,
            index: 0,
            seq: 0,
            x_m: 0.0,
            y_m: 0.0,
            offset_m: (0.0, 0.0),
            reliability,
            invariant_reliability: invariant,
            orientation_reliability: None,
            accepted: false,
            score: 0.0,
            heading_correction_deg: 0.0,
            heading_sigma_deg: None,
            scale_correction: 1.0,
            scale_sigma: None,
        };
        // The ensemble sure, the invariant member not: its κ decides.
        assert_eq!(
            fix(true, 0.3, Some(0.1)).acceptance_reliability(),
            Some(0.1)
        );
        assert_eq!(
            fix(true, 0.3, Some(0.5)).acceptance_reliability(),
            Some(0.3)
        );
        // No invariant member (single methods, NCC, brightness-only bases).
        assert_eq!(fix(true, 0.3, None).acceptance_reliability(), Some(0.3));
        // An inconsistent fix has none, whatever its margins.
        assert_eq!(fix(false, 0.9, Some(0.9)).acceptance_reliability(), None);
    }

    #[test]
    fn invariant_ranking_keeps_first_and_second_in_any_order_of_offers() {
        // Distances 0.8, 0.5, 0.6 and ∞ (not ranked): first 0.5 at index
        // 1, second 0.6, κ = (0.6 − 0.5) / 0.6.
        let offers = [(0.8, 0), (0.5, 1), (0.6, 2), (f64::INFINITY, 3)];
        let mut r = InvariantRanking::default();
        for &(d, i) in &offers {
            r.offer(d, || candidate(i), i);
        }
        let inv = r.finish().unwrap();
        assert_eq!(inv.candidate.index, 1);
        assert_eq!(inv.distance, 0.5);
        assert!(
            (inv.reliability - 0.1 / 0.6).abs() < 1e-12,
            "{}",
            inv.reliability
        );
        // The same offers in reverse order: the same first and κ.
        let mut r = InvariantRanking::default();
        for &(d, i) in offers.iter().rev() {
            r.offer(d, || candidate(i), i);
        }
        let rev = r.finish().unwrap();
        assert_eq!((rev.candidate.index, rev.reliability), (1, inv.reliability));
        // A tie at the first: κ 0, the smaller index first.
        let mut r = InvariantRanking::default();
        for &(d, i) in &[(0.5, 4), (0.5, 1), (0.9, 2)] {
            r.offer(d, || candidate(i), i);
        }
        let tie = r.finish().unwrap();
        assert_eq!((tie.candidate.index, tie.reliability), (1, 0.0));
        // One finite candidate: no second, κ 0; none: no ranking.
        let mut r = InvariantRanking::default();
        r.offer(0.5, || candidate(0), 0);
        assert_eq!(r.finish().unwrap().reliability, 0.0);
        assert!(InvariantRanking::default().finish().is_none());
    }
}
