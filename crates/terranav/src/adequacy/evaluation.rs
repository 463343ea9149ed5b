//! Does adequacy predict accuracy? Top-1 identification rates of each single
//! method and of the adaptive ensemble (eq. 5) over several landscapes
//! (DESIGN.md §6).
//!
//! The candidates are the base images of several landscapes (their centre
//! windows, as in [`super::assess`]); the queries are perturbed members of
//! each base, made with transformations and seeds **different** from those
//! the adequacy assessment itself used (so C5 is not measured on the test
//! queries): shifts of 3–8 pixels along x, y and the diagonals, rotation,
//! scale, gamma, noise, blur, elastic distortion and two combinations. A
//! query is identified when its own base has the smallest distance (ties
//! count against it). There is no offset search here (that belongs to the
//! reference base, DESIGN.md §6): the shifts are what the methods must
//! tolerate by themselves.
//!
//! C5 here is measured as in a reference base: each landscape's own
//! discrimination members ([`super::discrimination_queries`], the
//! assessment's seed) identified among **all** the landscapes, instead of
//! among decoy windows of the same image. Nothing of the test queries enters
//! the weights.

use serde::{Deserialize, Serialize};

use super::{
    AdequacyConfig, AdequacyProfile, Alpha, discrimination, discrimination_queries,
    discrimination_steps, pooled_scales, select, weights,
};
use crate::error::{Error, Result};
use crate::family::{Perturbation, Windows};
use crate::imagery::GrayImage;
use crate::method::{Member, Methods, PerMember};
use crate::pipeline::SignalConfig;
use crate::recognition::{DistanceScales, integral_distance, prepare_image};

/// The test queries of one base: (label, image), every image a window of the
/// geometry `windows`.
///
/// # Errors
/// Those of [`Perturbation::apply`] and [`Windows::cut`].
pub fn evaluation_queries(
    base: &GrayImage,
    windows: &Windows,
    seed: u64,
) -> Result<Vec<(String, GrayImage)>> {
    let m = windows.margin_px as i64;
    let c = |v: i64| v.clamp(-m, m);
    let mut out = Vec::new();
    for (dx, dy) in [
        (3, 0),
        (-3, 0),
        (0, 3),
        (0, -3),
        (5, 5),
        (-5, 5),
        (8, 0),
        (0, -8),
    ] {
        out.push((
            format!("shift ({}, {})", c(dx), c(dy)),
            windows.cut(base, c(dx), c(dy))?,
        ));
    }
    let s = seed.wrapping_mul(7919).wrapping_add(13);
    let single = [
        Perturbation::Rotation { angle_deg: 3.0 },
        Perturbation::Rotation { angle_deg: -7.0 },
        Perturbation::Scale { factor: 1.08 },
        Perturbation::Scale { factor: 0.92 },
        Perturbation::Brightness {
            gain: 1.1,
            bias: -0.05,
            gamma: 0.7,
        },
        Perturbation::Noise {
            sigma: 0.05,
            seed: s,
        },
        Perturbation::Blur { sigma_px: 1.5 },
        Perturbation::Elastic {
            amplitude_px: 2.0,
            smoothness_px: 5.0,
            seed: s + 1,
        },
    ];
    for p in single {
        out.push((format!("{p:?}"), windows.centre(&p.apply(base)?)?));
    }
    let combos: [(i64, i64, [Perturbation; 2]); 2] = [
        (
            4,
            -2,
            [
                Perturbation::Rotation { angle_deg: 2.0 },
                Perturbation::Noise {
                    sigma: 0.02,
                    seed: s + 2,
                },
            ],
        ),
        (
            -5,
            3,
            [
                Perturbation::Scale { factor: 1.04 },
                Perturbation::Blur { sigma_px: 0.8 },
            ],
        ),
    ];
    for (dx, dy, ps) in combos {
        let mut img = base.clone();
        for p in ps {
            img = p.apply(&img)?;
        }
        out.push((
            format!("shift ({}, {}) + {:?} + {:?}", c(dx), c(dy), ps[0], ps[1]),
            windows.cut(&img, c(dx), c(dy))?,
        ));
    }
    Ok(out)
}

/// One way of combining the methods and its measured rate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnsembleResult {
    /// What it is: `adaptive (global)`, `adaptive (per checkpoint)`,
    /// `M* only`, `equal weights`.
    pub name: String,
    /// α used (equal weights: none).
    pub alpha: Option<Alpha>,
    /// Queries identified.
    pub correct: usize,
    /// The weights used (global ones; per-checkpoint: their mean).
    pub weights: Vec<(Member, f64)>,
}

/// The methods' Φ under one α, averaged over the landscapes, and the ranking
/// it gives.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhiRanking {
    /// α.
    pub alpha: Alpha,
    /// (method, mean Φ over the landscapes), in the order compared.
    pub mean_phi: Vec<(Member, f64)>,
    /// Methods from the lowest mean Φ to the highest.
    pub ranking: Vec<Member>,
    /// How often each method was M* of a landscape.
    pub selected_count: Vec<(Member, usize)>,
    /// Spearman's rank correlation between −Φ and the identification rate
    /// over the methods, in [−1, 1]: 1 when Φ orders the methods exactly as
    /// their rates do (ties get their mean rank).
    pub spearman_with_rate: f64,
}

/// Ranks (1 = first) of `v` sorted descending; ties get their mean rank.
fn ranks_desc(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|a, b| v[*b].total_cmp(&v[*a]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let mean = (i + j) as f64 / 2.0 + 1.0;
        for &k in &idx[i..=j] {
            r[k] = mean;
        }
        i = j + 1;
    }
    r
}

/// Spearman's ρ of two samples (Pearson correlation of their ranks).
fn spearman(a: &[f64], b: &[f64]) -> f64 {
    let (ra, rb) = (ranks_desc(a), ranks_desc(b));
    let n = ra.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let cov: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = ra.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = rb.iter().map(|y| (y - mb).powi(2)).sum();
    if va == 0.0 || vb == 0.0 {
        0.0
    } else {
        cov / (va * vb).sqrt()
    }
}

/// The identification experiment's results.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Landscape names (the candidates), in order.
    pub landscapes: Vec<String>,
    /// Landscapes left out and why (e.g. flat terrain).
    pub skipped: Vec<(String, String)>,
    /// Number of queries.
    pub queries: usize,
    /// (method, queries identified) for each single method.
    pub single: Vec<(Member, usize)>,
    /// Per-landscape rates of each single method, `per_landscape[c][k]`.
    pub per_landscape: Vec<Vec<usize>>,
    /// Queries per landscape.
    pub queries_per_landscape: usize,
    /// Ensembles (per α) and baselines.
    pub ensembles: Vec<EnsembleResult>,
    /// Φ rankings, one per α.
    pub phi_rankings: Vec<PhiRanking>,
    /// The single methods from the highest identification rate to the lowest.
    pub rate_ranking: Vec<Member>,
    /// The adequacy profile of each landscape (under the first α).
    pub profiles: Vec<AdequacyProfile>,
}

impl Evaluation {
    /// Rate of `correct` among all queries.
    pub fn rate(&self, correct: usize) -> f64 {
        correct as f64 / self.queries.max(1) as f64
    }
}

fn argmin(v: impl Iterator<Item = f64>) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    let mut tie = false;
    for (i, x) in v.enumerate() {
        match best {
            None => best = Some((i, x)),
            Some((_, b)) if x < b => {
                best = Some((i, x));
                tie = false;
            }
            Some((_, b)) if x == b => tie = true,
            _ => {}
        }
    }
    // A tie for the minimum is not an identification.
    if tie { None } else { best.map(|b| b.0) }
}

/// Runs the identification experiment: assess every base (`config`), then
/// identify every test query of every base among all bases, by each single
/// method and by the ensembles of each α in `alphas`.
///
/// # Errors
/// [`Error::InvalidParameter`] for fewer than two usable bases or no α,
/// and the errors of [`super::assess`] other than [`Error::FlatTerrain`]
/// (a flat base is skipped and reported).
pub fn evaluate(
    bases: &[(String, GrayImage)],
    signal: &SignalConfig,
    methods: &Methods,
    config: &AdequacyConfig,
    alphas: &[Alpha],
) -> Result<Evaluation> {
    config.validate()?;
    if alphas.is_empty() {
        return Err(Error::invalid("alpha", "", "give at least one α"));
    }
    let which = &config.members();
    let mut names = Vec::new();
    let mut skipped = Vec::new();
    let mut profiles = Vec::new();
    let mut candidates = Vec::new();
    let mut queries: Vec<(usize, Vec<crate::method::Features>)> = Vec::new();
    let mut query_sets = Vec::new();
    let mut c5_sets = Vec::new();
    for (name, base) in bases {
        // C5 comes from the other landscapes below, not from decoys.
        let cfg = AdequacyConfig {
            alpha: Alpha::PAPER,
            discrimination: false,
            ..config.clone()
        };
        let profile = match super::assess(base, signal, methods, &cfg) {
            Ok(p) => p,
            Err(e @ Error::FlatTerrain { .. }) => {
                skipped.push((name.clone(), e.to_string()));
                continue;
            }
            Err(e) => return Err(e),
        };
        let Some(windows) = profile.windows else {
            continue;
        };
        let centre = prepare_image(&windows.centre(base)?, signal, methods, which)?;
        let mut qs = Vec::new();
        for (_, img) in evaluation_queries(base, &windows, config.seed)? {
            qs.push(prepare_image(&img, signal, methods, which)?);
        }
        let steps = discrimination_steps(config);
        let mut c5q = Vec::new();
        for img in discrimination_queries(base, &[], &windows, &steps, config.seed)? {
            c5q.push(prepare_image(&img, signal, methods, which)?);
        }
        c5_sets.push(c5q);
        names.push(name.clone());
        profiles.push(profile);
        candidates.push(centre);
        query_sets.push(qs);
    }
    if candidates.len() < 2 {
        return Err(Error::invalid(
            "images",
            candidates.len(),
            "identification needs at least two landscapes with contrast",
        ));
    }
    for (c, c5q) in c5_sets.into_iter().enumerate() {
        let own: Vec<_> = c5q.into_iter().map(|q| (c, q)).collect();
        let c5 = discrimination(which, methods, &candidates, &own)?;
        profiles[c].set_discrimination(&c5)?;
    }
    let per = query_sets[0].len();
    for (c, qs) in query_sets.into_iter().enumerate() {
        queries.extend(qs.into_iter().map(|q| (c, q)));
    }
    // dist[q][c][k]
    let dist: Vec<Vec<Vec<f64>>> = queries
        .iter()
        .map(|(_, q)| {
            candidates
                .iter()
                .map(|f| {
                    which
                        .iter()
                        .enumerate()
                        .map(|(k, &m)| methods.get(m.method).distance(&f[k], &q[k]))
                        .collect()
                })
                .collect()
        })
        .collect();
    let ncand = candidates.len();
    let mut per_landscape = vec![vec![0usize; which.len()]; ncand];
    let single: Vec<(Member, usize)> = which
        .iter()
        .enumerate()
        .map(|(k, &m)| {
            let mut correct = 0;
            for (qi, (truth, _)) in queries.iter().enumerate() {
                if argmin(dist[qi].iter().map(|d| d[k])) == Some(*truth) {
                    correct += 1;
                    per_landscape[*truth][k] += 1;
                }
            }
            (m, correct)
        })
        .collect();
    let to_pm = |d: &[f64]| {
        let mut pm = PerMember::from_fn(|_| None);
        for (k, &m) in which.iter().enumerate() {
            *pm.get_mut(m) = Some(d[k]);
        }
        pm
    };
    let count = |w_of: &dyn Fn(usize) -> (Vec<(Member, f64)>, DistanceScales)| -> Result<usize> {
        let mut correct = 0;
        for (qi, (truth, _)) in queries.iter().enumerate() {
            let mut da = Vec::with_capacity(ncand);
            for (c, d) in dist[qi].iter().enumerate() {
                let (w, s) = w_of(c);
                da.push(integral_distance(&to_pm(d), &w, &s)?);
            }
            if argmin(da.into_iter()) == Some(*truth) {
                correct += 1;
            }
        }
        Ok(correct)
    };
    let mut ensembles = Vec::new();
    let mut phi_rankings = Vec::new();
    let scales = pooled_scales(&profiles);
    for alpha in alphas {
        let mut rescored = profiles.clone();
        for p in &mut rescored {
            p.rescore(*alpha, config.normalization, config.epsilon)?;
        }
        let mean_phi: Vec<f64> = (0..which.len())
            .map(|k| rescored.iter().map(|p| p.rows[k].phi).sum::<f64>() / rescored.len() as f64)
            .collect();
        let w = weights(&mean_phi, config.epsilon)?;
        let global: Vec<(Member, f64)> = which.iter().copied().zip(w.iter().copied()).collect();
        let correct = count(&|_| (global.clone(), scales.clone()))?;
        ensembles.push(EnsembleResult {
            name: "adaptive (global)".into(),
            alpha: Some(*alpha),
            correct,
            weights: global.clone(),
        });
        let correct = count(&|c| {
            let e = rescored[c].ensemble();
            (e.weights, e.scales)
        })?;
        let mean_w: Vec<(Member, f64)> = which
            .iter()
            .enumerate()
            .map(|(k, &m)| {
                (
                    m,
                    rescored.iter().map(|p| p.rows[k].weight).sum::<f64>() / rescored.len() as f64,
                )
            })
            .collect();
        ensembles.push(EnsembleResult {
            name: "adaptive (per checkpoint)".into(),
            alpha: Some(*alpha),
            correct,
            weights: mean_w,
        });
        let best = select(&mean_phi).unwrap_or(0);
        ensembles.push(EnsembleResult {
            name: format!("M* only ({})", which[best].label()),
            alpha: Some(*alpha),
            correct: single[best].1,
            weights: vec![(which[best], 1.0)],
        });
        let mut ranking: Vec<usize> = (0..which.len()).collect();
        ranking.sort_by(|a, b| mean_phi[*a].total_cmp(&mean_phi[*b]));
        phi_rankings.push(PhiRanking {
            alpha: *alpha,
            mean_phi: which
                .iter()
                .copied()
                .zip(mean_phi.iter().copied())
                .collect(),
            ranking: ranking.iter().map(|&k| which[k]).collect(),
            selected_count: which
                .iter()
                .map(|&m| (m, rescored.iter().filter(|p| p.selected == m).count()))
                .collect(),
            spearman_with_rate: spearman(
                &mean_phi.iter().map(|p| -p).collect::<Vec<_>>(),
                &single.iter().map(|s| s.1 as f64).collect::<Vec<_>>(),
            ),
        });
    }
    let eq = 1.0 / which.len() as f64;
    let equal: Vec<(Member, f64)> = which.iter().map(|&m| (m, eq)).collect();
    let correct = count(&|_| (equal.clone(), scales.clone()))?;
    ensembles.push(EnsembleResult {
        name: "equal weights".into(),
        alpha: None,
        correct,
        weights: equal,
    });
    for p in &mut profiles {
        p.rescore(alphas[0], config.normalization, config.epsilon)?;
    }
    let mut rate_ranking: Vec<(Member, usize)> = single.clone();
    rate_ranking.sort_by_key(|r| std::cmp::Reverse(r.1));
    Ok(Evaluation {
        landscapes: names,
        skipped,
        queries: queries.len(),
        single,
        per_landscape,
        queries_per_landscape: per,
        ensembles,
        phi_rankings,
        rate_ranking: rate_ranking.into_iter().map(|r| r.0).collect(),
        profiles,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tie_for_the_minimum_is_not_an_identification() {
        assert_eq!(argmin([3.0, 1.0, 2.0].into_iter()), Some(1));
        assert_eq!(argmin([1.0, 1.0, 2.0].into_iter()), None);
        assert_eq!(argmin([2.0, 1.0, 1.0, 0.5].into_iter()), Some(3));
    }

    #[test]
    fn spearman_is_one_for_the_same_order_and_minus_one_for_the_reverse() {
        assert!((spearman(&[3.0, 2.0, 1.0], &[30.0, 20.0, 10.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&[3.0, 2.0, 1.0], &[10.0, 20.0, 30.0]) + 1.0).abs() < 1e-12);
        assert_eq!(ranks_desc(&[1.0, 2.0, 2.0]), vec![3.0, 1.5, 1.5]);
    }
}
