//! The evaluation harness behind `terranav eval`: perturbed query frames cut
//! from the map near checkpoints (and negatives from off-route places),
//! localised by each single method, the adaptive ensemble D_A (eq. 5, 7) and
//! the NCC baseline.
//!
//! A positive trial is cut near checkpoint i: its centre within ±the shift
//! of c_i in each axis and nearer to c_i than to any other checkpoint
//! (drawn again otherwise). It is correct when the recognised checkpoint is
//! i; a **false fix** is an accepted fix (κ ≥ threshold)
//! that is wrong: a negative, another checkpoint, or a position more than a
//! quarter of the footprint off.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Error, Result};
use crate::imagery::{GrayImage, ViewGeometry};
use crate::io::footprint::Camera;
use crate::io::map::Map;
use crate::localization::{Recognizer, reliability};

/// Perturbations of a query frame, each drawn uniformly in ±the value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Perturbation {
    /// Horizontal shift from the checkpoint, fraction of the footprint.
    pub shift_fraction: f64,
    /// Error of the reported heading, degrees.
    pub heading_err_deg: f64,
    /// Relative error of the altitude (scale), e.g. 0.05.
    pub scale_err: f64,
    /// Gain and offset of the brightness, relative (0.2 = ±20 %).
    pub brightness: f64,
    /// Gaussian sensor noise, σ relative to the frame's σ.
    pub noise: f64,
}

impl Default for Perturbation {
    fn default() -> Self {
        Perturbation {
            shift_fraction: 0.2,
            heading_err_deg: 3.0,
            scale_err: 0.05,
            brightness: 0.2,
            noise: 0.05,
        }
    }
}

/// The evaluation's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalConfig {
    /// Number of query frames.
    pub trials: usize,
    /// Seed of every random draw.
    pub seed: u64,
    /// Share of trials that are off-route negatives.
    pub negative_fraction: f64,
    /// Perturbations.
    pub perturbation: Perturbation,
}

/// Figures of one estimator.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct EstimatorStats {
    /// `AM` … `WT`, `ensemble`, `NCC`.
    pub name: String,
    /// Share of positives whose recognised checkpoint is right.
    pub top1: f64,
    /// Share of all trials that gave a false fix.
    pub false_fix: f64,
    /// Share of positives accepted.
    pub accepted: f64,
    /// Share of the accepted fixes (positives and negatives) that are
    /// false: the figure a navigator pays for (NaN when none accepted).
    pub wrong_of_accepted: f64,
    /// Median position error of accepted correct fixes, metres.
    pub median_error_m: f64,
    /// Median error of the heading correction of accepted correct fixes,
    /// degrees (the correction minus the true one; NaN when the search
    /// did not estimate the heading).
    pub median_heading_error_deg: f64,
    /// Median error of the scale correction of accepted correct fixes
    /// (relative; NaN when not estimated).
    pub median_scale_error: f64,
    /// Mean time per frame, milliseconds (signals made; for single methods
    /// the full brute-force table, shared).
    pub mean_time_ms: f64,
}

/// The result of an evaluation.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct EvalReport {
    /// Positive trials run.
    pub positives: usize,
    /// Negative trials run.
    pub negatives: usize,
    /// Trials whose frame gave no query (flat terrain etc.; no fix).
    pub no_query: usize,
    /// Rows: single methods, ensemble, NCC.
    pub rows: Vec<EstimatorStats>,
    /// Share of the shortlisted checkpoints pruned by a lower bound before
    /// any DTW, over all ensemble searches.
    pub pruned_fraction: f64,
    /// Share of the checkpoints that stage 1 kept for the full search
    /// (the shortlist), over all ensemble searches.
    pub shortlisted_fraction: f64,
    /// Reliability threshold used.
    pub min_reliability: f64,
}

#[derive(Default)]
struct Acc {
    correct: usize,
    accepted: usize,
    accepted_all: usize,
    false_fix: usize,
    errors: Vec<f64>,
    heading_errors: Vec<f64>,
    scale_errors: Vec<f64>,
    time_s: f64,
}

fn perturb(frame: &GrayImage, p: &Perturbation, rng: &mut ChaCha8Rng) -> Result<GrayImage> {
    let px = frame.pixels();
    let n = px.len() as f64;
    let mean = px.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
    let sd = (px
        .iter()
        .map(|&v| (f64::from(v) - mean).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let gain = 1.0 + rng.random_range(-1.0..=1.0) * p.brightness;
    let offset = rng.random_range(-1.0..=1.0) * p.brightness * mean;
    let out = px
        .iter()
        .map(|&v| {
            let (u1, u2): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random_range(0.0..1.0));
            let g = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            (f64::from(v) * gain + offset + g * p.noise * sd) as f32
        })
        .collect();
    GrayImage::new(frame.width(), frame.height(), out)
}

/// Runs the evaluation of `rec` (built on `map`) with `config`, the query
/// frames cut from `queries`: `map` itself, or a second image co-registered
/// with it (another band, date or sensor: the same places through the
/// georeference); `progress(done, total)` after each trial.
///
/// # Errors
/// [`Error::InvalidParameter`] for zero trials or when no query frame can be
/// cut inside both maps; [`Error::GeoTiff`] when a place of `map` cannot be
/// located in `queries`.
pub fn evaluate(
    map: &Map,
    queries: &Map,
    rec: &Recognizer,
    config: &EvalConfig,
    mut progress: impl FnMut(usize, usize),
) -> Result<EvalReport> {
    if config.trials == 0 {
        return Err(Error::invalid("trials", 0, "must be ≥ 1"));
    }
    let base = rec.base();
    let p = &base.params;
    let camera = Camera::new(p.hfov_deg, p.frame_width_px, p.frame_height_px)?;
    let footprint = p.frame_width_px.min(p.frame_height_px) as f64 * p.gsd_m();
    let methods = p.members();
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut accs: Vec<Acc> = (0..methods.len() + 2).map(|_| Acc::default()).collect();
    let (mut positives, mut negatives, mut no_query) = (0, 0, 0);
    let (mut pruned, mut searched, mut shortlisted) = (0usize, 0usize, 0usize);
    let [bx0, by0, bx1, by1] = map.bounds_m();
    let threshold = rec.options().min_reliability;
    let pert = config.perturbation;
    for trial in 0..config.trials {
        // Draw a frame that fits the map.
        let mut drawn = None;
        let negative = rng.random_bool(config.negative_fraction.clamp(0.0, 1.0));
        for _ in 0..1000 {
            let (truth, x, y) = if negative {
                let x = rng.random_range(bx0..bx1);
                let y = rng.random_range(by0..by1);
                let far = base
                    .checkpoints
                    .iter()
                    .all(|c| (c.checkpoint.x_m - x).hypot(c.checkpoint.y_m - y) > 1.5 * footprint);
                if !far {
                    continue;
                }
                (None, x, y)
            } else {
                let i = rng.random_range(0..base.checkpoints.len());
                let c = &base.checkpoints[i].checkpoint;
                let s = pert.shift_fraction * footprint;
                let x = c.x_m + rng.random_range(-1.0..=1.0) * s;
                let y = c.y_m + rng.random_range(-1.0..=1.0) * s;
                // "Near checkpoint i" also means nearer to it than to any
                // other: a frame drawn past the midpoint towards a
                // neighbour is that neighbour's, whatever it was drawn near.
                let own = (c.x_m - x).hypot(c.y_m - y);
                let nearest = base
                    .checkpoints
                    .iter()
                    .all(|o| (o.checkpoint.x_m - x).hypot(o.checkpoint.y_m - y) >= own);
                if !nearest {
                    continue;
                }
                (Some(i), x, y)
            };
            let heading = rng.random_range(0.0..360.0);
            let z = p.altitude_m * (1.0 + rng.random_range(-1.0..=1.0) * pert.scale_err);
            let Ok((qx, qy)) = crate::io::map::co_registered(map, queries, x, y) else {
                continue;
            };
            let Ok(frame) = queries.camera_view(&camera, qx, qy, z, heading) else {
                continue;
            };
            let reported = heading + rng.random_range(-1.0..=1.0) * pert.heading_err_deg;
            let frame = perturb(&frame, &pert, &mut rng)?;
            // The corrections a perfect pose search would report.
            let pose = (heading - reported, z / p.altitude_m);
            drawn = Some((truth, x, y, frame, reported, pose));
            break;
        }
        let Some((truth, x, y, frame, reported, pose)) = drawn else {
            let why = if negative {
                "no off-route place for a negative: none of 1000 draws was inside the map and \
                 1.5 footprints from every checkpoint (the route covers the map? set the \
                 negative share to 0: --negatives 0)"
            } else {
                "no query frame near a checkpoint fits inside the map in 1000 draws \
                 (footprint too large?)"
            };
            return Err(Error::invalid("eval", "frames", why));
        };
        match truth {
            Some(_) => positives += 1,
            None => negatives += 1,
        }
        let view = ViewGeometry::level(reported, p.altitude_m, p.hfov_deg);
        let Ok(q) = rec.query(&frame, &view) else {
            no_query += 1;
            progress(trial + 1, config.trials);
            continue;
        };
        let score = |acc: &mut Acc, fix: &crate::localization::Fix| {
            let err = (fix.x_m - x).hypot(fix.y_m - y);
            let right = truth == Some(fix.index) && err <= 0.25 * footprint;
            if truth == Some(fix.index) {
                acc.correct += 1;
            }
            if fix.accepted {
                acc.accepted_all += 1;
                if truth.is_some() {
                    acc.accepted += 1;
                }
                if right {
                    acc.errors.push(err);
                    if fix.heading_sigma_deg.is_some() {
                        acc.heading_errors
                            .push((fix.heading_correction_deg - pose.0).abs());
                    }
                    if fix.scale_sigma.is_some() {
                        acc.scale_errors.push((fix.scale_correction - pose.1).abs());
                    }
                } else {
                    acc.false_fix += 1;
                }
            }
        };
        // Single members, from the brute-force table.
        let t0 = Instant::now();
        let table = rec.table(&q);
        let table_s = t0.elapsed().as_secs_f64();
        for (mi, &m) in methods.iter().enumerate() {
            let mut order: Vec<(f64, usize)> = table
                .iter()
                .map(|r| (*r.distances.get(m), r.index))
                .collect();
            order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let d: Vec<f64> = order.iter().take(2).map(|o| o.0).collect();
            let kappa = reliability(&d);
            let best = order[0].1;
            let row = &table[best];
            let fix = rec.fix(&q, best, row.offset_px, row.pose, kappa, order[0].0)?;
            score(&mut accs[mi], &fix);
            accs[mi].time_s += table_s;
        }
        let t0 = Instant::now();
        let (fix, r) = rec.locate(&q)?;
        accs[methods.len()].time_s += t0.elapsed().as_secs_f64();
        pruned += r.stats.pruned;
        searched += r.stats.checkpoints;
        shortlisted += r.stats.shortlisted;
        score(&mut accs[methods.len()], &fix);
        let t0 = Instant::now();
        let ncc = rec.locate_ncc(&q)?;
        accs[methods.len() + 1].time_s += t0.elapsed().as_secs_f64();
        score(&mut accs[methods.len() + 1], &ncc);
        progress(trial + 1, config.trials);
    }
    let names: Vec<String> = methods
        .iter()
        .map(|m| m.label())
        .chain(["ensemble".to_string(), "NCC".to_string()])
        .collect();
    let trials = (positives + negatives).max(1) as f64;
    let rows = accs
        .into_iter()
        .zip(names)
        .map(|(mut a, name)| {
            let median = |v: &mut Vec<f64>| {
                v.sort_by(f64::total_cmp);
                v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
            };
            EstimatorStats {
                name,
                top1: a.correct as f64 / positives.max(1) as f64,
                false_fix: a.false_fix as f64 / trials,
                accepted: a.accepted as f64 / positives.max(1) as f64,
                wrong_of_accepted: if a.accepted_all == 0 {
                    f64::NAN
                } else {
                    a.false_fix as f64 / a.accepted_all as f64
                },
                median_error_m: median(&mut a.errors),
                median_heading_error_deg: median(&mut a.heading_errors),
                median_scale_error: median(&mut a.scale_errors),
                mean_time_ms: 1e3 * a.time_s / trials,
            }
        })
        .collect();
    Ok(EvalReport {
        positives,
        negatives,
        no_query,
        rows,
        pruned_fraction: pruned as f64 / shortlisted.max(1) as f64,
        shortlisted_fraction: shortlisted as f64 / searched.max(1) as f64,
        min_reliability: threshold,
    })
}
