//! The exact pruned search (module docs of [`crate::localization`],
//! "Pruning"), in two passes over the shortlist:
//!
//! 1. at every shortlisted checkpoint, the *leading* members exactly: the
//!    appearance-invariant member and the cheap members (AM, DM, FT, WT) of
//!    weight w_k ≥ [`LEAD_WEIGHT`]. Their weighted sum is a lower bound of
//!    D_A (eq. 5: every term is ≥ 0);
//! 2. the checkpoints by increasing bound: the other cheap members exactly,
//!    DTW and DDTW bounded below by max(LB_Kim, LB_Keogh) and evaluated
//!    with early abandoning against the k-th best D_A so far. A checkpoint
//!    whose bound exceeds it is not compared further.
//!
//! The top-k does not depend on the order the checkpoints are completed in,
//! so it equals brute force's; the order only decides how soon the k-th
//! best is tight. Where one or two members carry the weight (the adequacy
//! profile of eq. 6 often gives the rest ~1e-8), most checkpoints stop
//! after pass 1.

use super::recognizer::{InvariantRanking, Neighbour, cmp_candidates, finish};
use super::{Candidate, Guided, INVARIANT_MEMBER, Query, Recognition, Recognizer, SearchStats};
use crate::imagery::Representation;
use crate::method::dtw::{DtwScratch, lb_keogh, lb_kim};
use crate::method::{Member, PerMember};

/// A cheap member of normalised weight w_k at least this is compared at
/// every shortlisted checkpoint in the first pass (the others only where
/// that pass's bound does not already rule the checkpoint out). A speed
/// setting only: the answer is brute force's for any value.
pub const LEAD_WEIGHT: f64 = 0.05;

/// A shortlisted checkpoint after the first pass.
struct Pending<'q> {
    /// Its place in the guide's order (ties of the bound keep it).
    slot: usize,
    index: usize,
    hypothesis: usize,
    offset: (i32, i32),
    /// The query under its hypothesis, and its features and DTW envelopes.
    hyp: &'q super::pose::Hyp,
    prepared: &'q super::pose::Prepared,
    /// Σ coef_k · D_k over the members compared so far.
    partial: f64,
    row: PerMember<f64>,
}

impl Recognizer {
    pub(super) fn recognize_pruned(
        &self,
        q: &Query,
        list: &[Guided],
        considered: usize,
    ) -> Recognition {
        let mut order: Vec<usize> = (0..list.len()).collect();
        order.sort_by(|&a, &b| {
            list[a]
                .1
                .1
                .total_cmp(&list[b].1.1)
                .then(list[a].0.cmp(&list[b].0))
        });
        let band = self.base.params.method_config.dtw_band_fraction;
        let dtw = crate::method::Dtw::new(band);
        let mut scratch = DtwScratch::new();
        let mut stats = SearchStats {
            checkpoints: considered,
            shortlisted: list.len(),
            ..SearchStats::default()
        };
        let top_k = self.options.top_k;
        // The appearance-invariant member is a cheap one: compared exactly
        // at every shortlisted candidate before any pruning.
        let mut invariant = InvariantRanking::default();
        let invariant_scale = self
            .invariant_counts()
            .then(|| *self.base.scales.get(INVARIANT_MEMBER));
        let patch = q.source.as_ref().map(|s| &s.patch);

        // Pass 1: the leading members everywhere.
        let mut pending: Vec<Pending> = Vec::with_capacity(order.len());
        for (slot, &k) in order.iter().enumerate() {
            let (index, (offset, _), hypothesis) = list[k];
            let Some((hyp, prepared)) = self
                .hyp(q, hypothesis)
                .and_then(|x| self.prepared(patch, x).map(|p| (x, p)))
            else {
                continue;
            };
            // One window at a time: D_k of the leading members is their
            // minimum over the windows.
            let lead: Vec<usize> = (0..self.members.len())
                .filter(|&mi| self.coefficient(index, mi) > 0.0 && self.leads(index, mi))
                .collect();
            let mut d = vec![f64::INFINITY; lead.len()];
            // A window of a representation no leading member reads there
            // (the guide's AM reads none: Recognizer::by_guide) is only
            // checked for flatness (the window is skipped where it is flat,
            // as in pass 2).
            let made = self.made_for(|mi| lead.contains(&mi));
            for (at, off, b, o) in self.window_images(index, offset, made) {
                let compared = |mi: usize| lead.contains(&mi) && self.compared_at(mi, at);
                let featured = |mi: usize| lead.contains(&mi) && self.reads_window(mi, at);
                let Some(win) = self.features_of(b.as_ref(), o.as_ref(), featured) else {
                    continue;
                };
                for (d, &mi) in d.iter_mut().zip(&lead) {
                    if compared(mi) {
                        let here = if self.by_guide(mi) {
                            self.guide_am(hyp, index, off)
                        } else {
                            self.distance(mi, &prepared.0, &win)
                        };
                        *d = d.min(here);
                    }
                }
            }
            let mut c = Pending {
                slot,
                index,
                hypothesis,
                offset,
                hyp,
                prepared,
                partial: 0.0,
                row: PerMember::from_fn(|_| f64::NAN),
            };
            for (d, &mi) in d.into_iter().zip(&lead) {
                c.add(self, mi, d);
            }
            if let Some(scale) = invariant_scale {
                invariant.offer(
                    *c.row.get(INVARIANT_MEMBER) / scale,
                    || {
                        self.candidate(
                            index,
                            f64::INFINITY,
                            offset,
                            q.lattice.hypothesis(hypothesis),
                            c.row.clone(),
                        )
                    },
                    index,
                );
            }
            pending.push(c);
        }
        pending.sort_by(|a, b| a.partial.total_cmp(&b.partial).then(a.slot.cmp(&b.slot)));

        // Pass 2: by increasing bound, the rest.
        let mut best: Vec<Candidate> = Vec::with_capacity(top_k + 1);
        for mut c in pending {
            let i = c.index;
            // Widened by a relative 1e-12: the partial sums run in another
            // order than D_A's, so rounding must not prune a tie.
            let tau = if best.len() >= top_k {
                best[top_k - 1].d_a * (1.0 + 1e-12)
            } else {
                f64::INFINITY
            };
            if c.partial > tau {
                stats.pruned += 1;
                continue;
            }
            // The members that count in D_A and are not compared yet (a
            // member of zero weight is never compared here).
            let rest = |mi: usize| self.coefficient(i, mi) > 0.0 && !self.leads(i, mi);
            let made = self.made_for(rest);
            let windows: Vec<Neighbour> = self
                .window_images(i, c.offset, made)
                .filter_map(|(at, off, b, o)| {
                    self.features_of(b.as_ref(), o.as_ref(), |mi| {
                        rest(mi) && self.reads_window(mi, at)
                    })
                    .map(|f| (at, off, f))
                })
                .collect();
            // Cheap members exactly; DTW-type bounded.
            let envelopes = &c.prepared.1;
            let mut costly: Vec<(usize, Member, f64, f64)> = Vec::new(); // (mi, m, coef, lb)
            for mi in (0..self.members.len()).filter(|&mi| rest(mi)) {
                match &envelopes[mi] {
                    Some(env) => {
                        let qf = c.prepared.0[mi].as_slice();
                        let lb = windows
                            .iter()
                            .map(|(_, _, win)| {
                                lb_kim(qf, win[mi].as_slice())
                                    .max(lb_keogh(win[mi].as_slice(), env))
                            })
                            .fold(f64::INFINITY, f64::min);
                        costly.push((mi, self.members[mi], self.coefficient(i, mi), lb));
                    }
                    None => {
                        let d = self.member_distance(mi, (i, c.hyp), &c.prepared.0, &windows);
                        c.add(self, mi, d);
                    }
                }
            }
            let lb_rest: f64 = costly.iter().map(|c| c.2 * c.3).sum();
            if c.partial + lb_rest > tau {
                stats.pruned += 1;
                continue;
            }
            let mut rest = lb_rest;
            let mut pruned = false;
            for &(mi, m, coef, lb) in &costly {
                rest -= coef * lb;
                let budget = ((tau - c.partial - rest) / coef) * (1.0 + 1e-9) + 1e-12;
                let mut d_min = f64::INFINITY;
                for (_, _, win) in &windows {
                    let cutoff = d_min.min(budget);
                    stats.dtw_evaluations += 1;
                    let d = dtw.distance_with_cutoff(
                        c.prepared.0[mi].as_slice(),
                        win[mi].as_slice(),
                        cutoff,
                        &mut scratch,
                    );
                    if d.is_infinite() {
                        stats.abandoned += 1;
                    }
                    d_min = d_min.min(d);
                }
                c.partial += coef * d_min;
                *c.row.get_mut(m) = d_min;
                if c.partial + rest > tau {
                    pruned = true;
                    break;
                }
            }
            if pruned {
                continue;
            }
            // The same summation as brute force, so equal rows give equal D_A.
            let d_a = self.integral_metric(i, &c.row);
            invariant.complete(i, d_a, &c.row);
            best.push(self.candidate(i, d_a, c.offset, q.lattice.hypothesis(c.hypothesis), c.row));
            best.sort_by(cmp_candidates);
            best.truncate(top_k);
        }
        finish(&mut best, top_k, stats, invariant.finish())
    }

    /// `made` of [`Recognizer::window_images`] for the members `of`
    /// selects: a representation's window is made where one of them that
    /// reads it reads that window ([`Recognizer::reads_window`]).
    fn made_for(
        &self,
        of: impl Fn(usize) -> bool,
    ) -> impl Fn(Representation, bool) -> bool + Copy + 'static {
        let reads = |r: Representation, at: bool| {
            (0..self.members.len()).any(|mi| {
                of(mi) && self.members[mi].representation == r && self.reads_window(mi, at)
            })
        };
        let flags = [
            reads(Representation::Brightness, false),
            reads(Representation::Brightness, true),
            reads(Representation::Orientation, false),
            reads(Representation::Orientation, true),
        ];
        move |r, at| {
            let k = match r {
                Representation::Brightness => 0,
                Representation::Orientation => 2,
            };
            flags[k + usize::from(at)]
        }
    }

    /// coef_k = w_k / scale_k of member `mi` at checkpoint `index`: its
    /// factor in D_A (eq. 5).
    fn coefficient(&self, index: usize, mi: usize) -> f64 {
        let m = self.members[mi];
        self.weights[index].get(m) / self.base.scales.get(m)
    }

    /// Whether member `mi` is compared in the first pass at checkpoint
    /// `index`: a cheap member (no DTW envelope) that is the
    /// appearance-invariant one or weighs at least [`LEAD_WEIGHT`].
    fn leads(&self, index: usize, mi: usize) -> bool {
        let m = self.members[mi];
        !matches!(
            m.method,
            crate::method::Method::Dtw | crate::method::Method::Ddtw
        ) && (m == INVARIANT_MEMBER || *self.weights[index].get(m) >= LEAD_WEIGHT)
    }
}

impl Pending<'_> {
    /// Member `mi`'s D_k, added to the partial sum and the row.
    fn add(&mut self, r: &Recognizer, mi: usize, d: f64) {
        self.partial += r.coefficient(self.index, mi) * d;
        *self.row.get_mut(r.members[mi]) = d;
    }
}
