//! The guide (stages 1–3 of the search, module docs of
//! [`crate::localization`]): stage 1 over the candidates on the coarse
//! level, the shortlist of the S best, and the full-resolution hill climb
//! on the AM of the z-scored windows; without a shortlist, the one-stage
//! guide (a coarse grid at full resolution and a hill climb with a halving
//! step).

use rayon::prelude::*;

use super::coarse::LevelQuery;
use super::pose::Hyp;
use super::{Guided, Query, Recognizer};

impl Recognizer {
    /// The guide's search for checkpoint `index`: best offset and its AM (2-D
    /// RMS of z-scored windows).
    fn guide(&self, q: &Hyp, index: usize) -> ((i32, i32), f64) {
        let p = &self.base.params;
        let r = p.search_radius_px() as i32;
        let side = (2 * r + 1) as usize;
        let mut memo = vec![f64::NAN; side * side];
        let qw = self.full_window(q);
        let mut eval = |ox: i32, oy: i32| -> f64 {
            let k = (oy + r) as usize * side + (ox + r) as usize;
            if memo[k].is_nan() {
                memo[k] = self.full.am(index, (ox, oy), qw);
            }
            memo[k]
        };
        let steps = self.options.coarse_steps;
        let mut best = ((0, 0), eval(0, 0));
        let grid: Vec<i32> = (0..steps)
            .map(|i| (-r as f64 + 2.0 * r as f64 * i as f64 / (steps - 1) as f64).round() as i32)
            .collect();
        for &oy in &grid {
            for &ox in &grid {
                let d = eval(ox, oy);
                if d < best.1 {
                    best = ((ox, oy), d);
                }
            }
        }
        let mut step = ((2 * r) as usize / (steps - 1)).div_ceil(2).max(1) as i32;
        loop {
            let mut moved = true;
            while moved {
                moved = false;
                let (bx, by) = best.0;
                for dy in [-step, 0, step] {
                    for dx in [-step, 0, step] {
                        let (x, y) = (bx + dx, by + dy);
                        if (dx, dy) == (0, 0) || x.abs() > r || y.abs() > r {
                            continue;
                        }
                        let d = eval(x, y);
                        if d < best.1 {
                            best = ((x, y), d);
                            moved = true;
                        }
                    }
                }
            }
            if step == 1 {
                break;
            }
            step = (step / 2).max(1);
        }
        best
    }

    /// The full-resolution guide from `start` (stage 2): a hill climb with
    /// step 1 on the AM of the z-scored windows, within ±R.
    pub(super) fn refine_guide(
        &self,
        q: &Hyp,
        index: usize,
        start: (i32, i32),
    ) -> ((i32, i32), f64) {
        let p = &self.base.params;
        let r = p.search_radius_px() as i32;
        let qw = self.full_window(q);
        let eval = |ox: i32, oy: i32| -> f64 { self.full.am(index, (ox, oy), qw) };
        let start = (start.0.clamp(-r, r), start.1.clamp(-r, r));
        let mut best = (start, eval(start.0, start.1));
        let mut seen: Vec<(i32, i32)> = vec![start];
        loop {
            let (bx, by) = best.0;
            let mut next = best;
            for dy in [-1, 0, 1] {
                for dx in [-1, 0, 1] {
                    let (x, y) = (bx + dx, by + dy);
                    if (dx, dy) == (0, 0) || x.abs() > r || y.abs() > r || seen.contains(&(x, y)) {
                        continue;
                    }
                    seen.push((x, y));
                    let d = eval(x, y);
                    if d < next.1 {
                        next = ((x, y), d);
                    }
                }
            }
            if next.0 == best.0 {
                return best;
            }
            best = next;
        }
    }

    /// Stage 1 over `among`: each candidate's best coarse offset (structural
    /// pixels), coarse AM and hypothesis, over stage 1's hypotheses
    /// ([`super::pose`]; the reported pose alone without pose search).
    pub(super) fn stage1(&self, q: &Query, among: &[usize]) -> Vec<((i32, i32), f64, usize)> {
        self.stage1_under(q, among, None)
    }

    /// [`Recognizer::stage1`], each candidate `among[k]` under hypothesis
    /// `only[k]` alone when given (the one stage 0 found best for it).
    fn stage1_under(
        &self,
        q: &Query,
        among: &[usize],
        only: Option<&[usize]>,
    ) -> Vec<((i32, i32), f64, usize)> {
        let hyps: Vec<(usize, &Hyp)> = q
            .lattice
            .coarse()
            .into_iter()
            .filter_map(|h| self.hyp(q, h).map(|x| (h, x)))
            .collect();
        let run = |k: usize| {
            let i = among[k];
            let mut best: Option<((i32, i32), f64, usize)> = None;
            for &(h, x) in &hyps {
                if only.is_some_and(|o| o[k] != h) {
                    continue;
                }
                let (o, am) = self.coarse.best(i, self.coarse_window(x));
                if best.is_none_or(|b| am < b.1) {
                    best = Some((o, am, h));
                }
            }
            best.unwrap_or(((0, 0), f64::INFINITY, q.lattice.identity()))
        };
        if self.options.parallel {
            (0..among.len()).into_par_iter().map(run).collect()
        } else {
            (0..among.len()).map(run).collect()
        }
    }

    /// Stage 0 for a large `among` (more than
    /// [`super::STAGE0_MIN_CHECKPOINTS`]): each candidate's best AM on the
    /// f = 4 level over stage 1's hypotheses, and the best
    /// max([`super::STAGE0_MIN_KEPT`], |among| / [`super::STAGE0_KEEP_DIVISOR`])
    /// of them (ties by index) in `among` order, each with the hypothesis of
    /// its best AM (stage 1 then compares it under that hypothesis alone);
    /// `None` when there is no stage 0.
    fn stage0(&self, q: &Query, among: &[usize]) -> Option<Vec<(usize, usize)>> {
        let tiny = self.tiny.as_ref()?;
        if among.len() <= super::STAGE0_MIN_CHECKPOINTS || self.options.shortlist == 0 {
            return None;
        }
        let keep = (among.len() / super::STAGE0_KEEP_DIVISOR).max(super::STAGE0_MIN_KEPT);
        let windows: Vec<(usize, &LevelQuery)> = q
            .lattice
            .coarse()
            .into_iter()
            .filter_map(|h| {
                self.hyp(q, h)
                    .and_then(|x| self.tiny_window(x).map(|t| (h, t)))
            })
            .collect();
        let run = |&i: &usize| {
            windows.iter().map(|(h, w)| (tiny.best(i, w).1, *h)).fold(
                (f64::INFINITY, q.lattice.identity()),
                |a, b| {
                    if b.0 < a.0 { b } else { a }
                },
            )
        };
        let score: Vec<(f64, usize)> = if self.options.parallel {
            among.par_iter().map(run).collect()
        } else {
            among.iter().map(run).collect()
        };
        let mut slots: Vec<usize> = (0..among.len()).collect();
        slots.select_nth_unstable_by(keep - 1, |&a, &b| {
            score[a]
                .0
                .total_cmp(&score[b].0)
                .then(among[a].cmp(&among[b]))
        });
        slots.truncate(keep);
        slots.sort_unstable();
        Some(slots.into_iter().map(|k| (among[k], score[k].1)).collect())
    }

    /// Stage 2 of one candidate: the full-resolution hill climb from
    /// `start` under hypothesis `h`, then a climb over the pose lattice
    /// (each neighbour with its own offset hill climb from the best offset
    /// so far) while the guide's AM improves.
    pub(super) fn refine_pose(
        &self,
        q: &Query,
        index: usize,
        h: usize,
        start: (i32, i32),
    ) -> (((i32, i32), f64), usize) {
        let Some(hyp) = self.hyp(q, h) else {
            return (((0, 0), f64::INFINITY), h);
        };
        let mut best = (self.refine_guide(hyp, index, start), h);
        if q.lattice.len() == 1 {
            return best;
        }
        let mut seen = vec![h];
        loop {
            let mut next = best;
            for nb in q.lattice.neighbours(best.1) {
                if seen.contains(&nb) {
                    continue;
                }
                seen.push(nb);
                let Some(x) = self.hyp(q, nb) else { continue };
                let g = self.refine_guide(x, index, best.0.0);
                if g.1 < next.0.1 {
                    next = (g, nb);
                }
            }
            if next.1 == best.1 {
                return best;
            }
            best = next;
        }
    }

    /// The candidates of the full search with their full-resolution guide
    /// (offset, AM) and hypothesis: with a shortlist, the S best of `among`
    /// by stage-1 AM (ties by index) refined at full resolution and over
    /// the pose lattice; without one, every candidate with the one-stage
    /// guide under the reported pose. In `among` order.
    pub(super) fn shortlisted(&self, q: &Query, among: &[usize]) -> Vec<Guided> {
        let s = self.options.shortlist;
        if s == 0 {
            let id = q.lattice.identity();
            let Some(hyp) = self.hyp(q, id) else {
                return Vec::new();
            };
            let run = |&i: &usize| (i, self.guide(hyp, i), id);
            return if self.options.parallel {
                among.par_iter().map(run).collect()
            } else {
                among.iter().map(run).collect()
            };
        }
        let kept = self.stage0(q, among);
        let (among, only): (Vec<usize>, Option<Vec<usize>>) = match kept {
            Some(k) => {
                let (a, h): (Vec<usize>, Vec<usize>) = k.into_iter().unzip();
                (a, Some(h))
            }
            None => (among.to_vec(), None),
        };
        let among = &among[..];
        let coarse = self.stage1_under(q, among, only.as_deref());
        let mut slots: Vec<usize> = (0..among.len()).collect();
        let by = |a: &usize, b: &usize| {
            coarse[*a]
                .1
                .total_cmp(&coarse[*b].1)
                .then(among[*a].cmp(&among[*b]))
        };
        if slots.len() > s {
            slots.select_nth_unstable_by(s - 1, by);
            slots.truncate(s);
        }
        slots.sort_unstable();
        let refine = |&k: &usize| {
            let (start, _, h) = coarse[k];
            let (g, h) = self.refine_pose(q, among[k], h, start);
            (among[k], g, h)
        };
        if self.options.parallel {
            slots.par_iter().map(refine).collect()
        } else {
            slots.iter().map(refine).collect()
        }
    }

    /// The guide of one checkpoint as the search computes it: stage 1 then
    /// the refinement (or the one-stage guide without a shortlist): offset,
    /// AM and hypothesis.
    pub(super) fn guide_of(&self, q: &Query, index: usize) -> ((i32, i32), f64, usize) {
        if self.options.shortlist == 0 {
            let id = q.lattice.identity();
            return match self.hyp(q, id) {
                Some(hyp) => {
                    let (o, am) = self.guide(hyp, index);
                    (o, am, id)
                }
                None => ((0, 0), f64::INFINITY, id),
            };
        }
        let (start, _, h) = self.stage1(q, &[index])[0];
        let ((o, am), h) = self.refine_pose(q, index, h, start);
        (o, am, h)
    }
}

impl Recognizer {
    /// The guide's AM (2-D RMS of the z-scored windows) of checkpoint
    /// `index` at `offset` (structural pixels, within ±R).
    pub(super) fn window_am(&self, q: &Hyp, index: usize, offset: (i32, i32)) -> f64 {
        self.full.am(index, offset, self.full_window(q))
    }
}
