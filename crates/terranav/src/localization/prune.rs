//! The exact pruned search (module docs of [`crate::localization`],
//! "Pruning"): checkpoints by increasing guide distance, the cheap methods
//! exactly, DTW and DDTW bounded below by max(LB_Kim, LB_Keogh) and
//! evaluated with early abandoning against the k-th best D_A (eq. 5) so far.

use super::recognizer::{InvariantRanking, cmp_candidates, finish};
use super::{Candidate, Guided, INVARIANT_MEMBER, Query, Recognition, Recognizer, SearchStats};
use crate::method::dtw::{DtwScratch, lb_keogh, lb_kim};
use crate::method::{Member, PerMember};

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
        let mut best: Vec<Candidate> = Vec::with_capacity(top_k + 1);
        // The appearance-invariant member is a cheap one: compared exactly
        // at every shortlisted candidate before any pruning.
        let mut invariant = InvariantRanking::default();
        let invariant_scale = self
            .invariant_counts()
            .then(|| *self.base.scales.get(INVARIANT_MEMBER));
        for &slot in &order {
            let (i, _, h) = list[slot];
            let patch = q.source.as_ref().map(|s| &s.patch);
            let Some((features, envelopes)) = self.hyp(q, h).and_then(|x| self.prepared(patch, x))
            else {
                continue;
            };
            // Widened by a relative 1e-12: the partial sums run in another
            // order than D_A's, so rounding must not prune a tie.
            let tau = if best.len() >= top_k {
                best[top_k - 1].d_a * (1.0 + 1e-12)
            } else {
                f64::INFINITY
            };
            let offset = list[slot].1.0;
            let w = &self.weights[i];
            // Features of the members that count in D_A only (a member of
            // zero weight is never compared here).
            let windows = self.neighbourhood_of(i, offset, |mi| {
                let m = self.members[mi];
                w.get(m) / self.base.scales.get(m) > 0.0
            });
            let mut partial = 0.0;
            let mut row = PerMember::from_fn(|_| f64::NAN);
            // Cheap members exactly; DTW-type bounded.
            let mut costly: Vec<(usize, Member, f64, f64)> = Vec::new(); // (mi, m, coef, lb)
            for (mi, &m) in self.members.iter().enumerate() {
                let coef = w.get(m) / self.base.scales.get(m);
                if coef <= 0.0 {
                    continue;
                }
                match &envelopes[mi] {
                    Some(env) => {
                        let lb = windows
                            .iter()
                            .map(|win| {
                                lb_kim(features[mi].as_slice(), win[mi].as_slice())
                                    .max(lb_keogh(win[mi].as_slice(), env))
                            })
                            .fold(f64::INFINITY, f64::min);
                        costly.push((mi, m, coef, lb));
                    }
                    None => {
                        let method = self.methods.get(m.method);
                        let d = windows
                            .iter()
                            .map(|win| method.distance(&features[mi], &win[mi]))
                            .fold(f64::INFINITY, f64::min);
                        partial += coef * d;
                        *row.get_mut(m) = d;
                    }
                }
            }
            if let Some(scale) = invariant_scale {
                invariant.offer(
                    *row.get(INVARIANT_MEMBER) / scale,
                    || {
                        self.candidate(
                            i,
                            f64::INFINITY,
                            offset,
                            q.lattice.hypothesis(h),
                            row.clone(),
                        )
                    },
                    i,
                );
            }
            let lb_rest: f64 = costly.iter().map(|c| c.2 * c.3).sum();
            if partial + lb_rest > tau {
                stats.pruned += 1;
                continue;
            }
            let mut rest = lb_rest;
            let mut pruned = false;
            for &(mi, m, coef, lb) in &costly {
                rest -= coef * lb;
                let budget = ((tau - partial - rest) / coef) * (1.0 + 1e-9) + 1e-12;
                let mut d_min = f64::INFINITY;
                for win in &windows {
                    let cutoff = d_min.min(budget);
                    stats.dtw_evaluations += 1;
                    let d = dtw.distance_with_cutoff(
                        features[mi].as_slice(),
                        win[mi].as_slice(),
                        cutoff,
                        &mut scratch,
                    );
                    if d.is_infinite() {
                        stats.abandoned += 1;
                    }
                    d_min = d_min.min(d);
                }
                partial += coef * d_min;
                *row.get_mut(m) = d_min;
                if partial + rest > tau {
                    pruned = true;
                    break;
                }
            }
            if pruned {
                continue;
            }
            // The same summation as brute force, so equal rows give equal D_A.
            let d_a = self.integral_metric(i, &row);
            invariant.complete(i, d_a, &row);
            best.push(self.candidate(i, d_a, offset, q.lattice.hypothesis(h), row));
            best.sort_by(cmp_candidates);
            best.truncate(top_k);
        }
        finish(&mut best, top_k, stats, invariant.finish())
    }
}
