//! The evaluation harness behind `terranav eval`: perturbed query frames cut
//! from the map near checkpoints (and negatives from off-route places),
//! localised by each single method, the adaptive ensemble D_A (eq. 5, 7) and
//! the NCC baseline; κ's calibration curve over the trials; and the
//! calibration of a base's reliability threshold on decoys of its map
//! ([`calibrate`], stored as [`crate::io::base::Calibration`]).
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
use crate::io::base::{Calibration, ReferenceBase};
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
    /// Where the negatives were cut ([`DecoyPlaces`]).
    pub negative_places: DecoyPlaces,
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
    /// κ's calibration curve of the ensemble and of NCC: at each threshold,
    /// the share of positives accepted against the share of accepted
    /// fixes that are wrong.
    pub curve: Vec<CurvePoint>,
    /// Every trial, in order (not in the JSON report: `eval --trials-csv`
    /// writes them).
    #[serde(skip)]
    pub trials: Vec<Trial>,
}

/// One trial of an evaluation: where its frame was cut, and what the
/// ensemble and NCC made of it (`eval --trials-csv`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Trial {
    /// Its number, from 0.
    pub trial: usize,
    /// The checkpoint (base index) the frame was cut near; `None` for a
    /// negative (an off-route place).
    pub truth: Option<usize>,
    /// The frame's true centre, local metres.
    pub x_m: f64,
    /// The frame's true centre, local metres.
    pub y_m: f64,
    /// The camera's true heading, degrees.
    pub heading_deg: f64,
    /// The heading reported with the frame (true heading plus the drawn
    /// error), degrees.
    pub reported_heading_deg: f64,
    /// The camera's true altitude, m (the base's altitude is reported).
    pub altitude_m: f64,
    /// The ensemble's fix; `None` when the frame gave no query (flat).
    pub ensemble: Option<TrialFix>,
    /// NCC's fix; `None` when the frame gave no query.
    pub ncc: Option<TrialFix>,
}

/// One estimator's fix in a [`Trial`].
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TrialFix {
    /// The recognised checkpoint (base index).
    pub index: usize,
    /// κ.
    pub reliability: f64,
    /// Whether the consistency check passed.
    pub consistent: bool,
    /// Whether the fix was accepted.
    pub accepted: bool,
    /// The trial's checkpoint and within a quarter footprint of the truth.
    pub right: bool,
    /// Distance of the fix from the frame's true centre, m.
    pub error_m: f64,
    /// κ of the appearance-invariant member's ranking
    /// ([`crate::localization::Fix::invariant_reliability`]).
    pub invariant_reliability: Option<f64>,
    /// κ of the orientation members' ranking
    /// ([`crate::localization::Fix::orientation_reliability`]).
    pub orientation_reliability: Option<f64>,
    /// The pose search's heading correction, degrees.
    pub heading_correction_deg: f64,
    /// The pose search's altitude (scale) correction.
    pub scale_correction: f64,
}

/// One point of the calibration curve: the figures at κ ≥ `threshold`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CurvePoint {
    /// `ensemble` or `NCC`.
    pub estimator: String,
    /// The threshold.
    pub threshold: f64,
    /// Share of positives accepted.
    pub accepted: f64,
    /// Share of the accepted fixes that are wrong (NaN when none).
    pub wrong_of_accepted: f64,
    /// Share of all trials that gave a false fix.
    pub false_fix: f64,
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

/// Where the decoys of a calibration and the negatives of an evaluation
/// are cut: a place whose frame no checkpoint it is searched among can
/// claim, so that every fix of it is wrong.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DecoyPlaces {
    /// Off-route places, 1.5 footprints or more from every checkpoint,
    /// searched among all of them.
    #[default]
    OffRoute,
    /// Anywhere on the map, searched with the checkpoints within 1.5
    /// footprints of the place held out: where the route covers the map
    /// and leaves no off-route place (a survey lawnmower).
    HeldOut,
}

impl DecoyPlaces {
    /// Off-route places when the map has one whose frame fits at any
    /// heading (a grid probe every quarter footprint, 0.75 footprints in
    /// from the edges), else places with their neighbours held out.
    pub fn for_map(map: &Map, base: &ReferenceBase, footprint: f64) -> DecoyPlaces {
        let [x0, y0, x1, y1] = map.bounds_m();
        let (margin, step) = (0.75 * footprint, (0.25 * footprint).max(1e-6));
        let (nx, ny) = (
            ((x1 - x0 - 2.0 * margin) / step).floor(),
            ((y1 - y0 - 2.0 * margin) / step).floor(),
        );
        if !(nx >= 0.0 && ny >= 0.0) {
            return DecoyPlaces::HeldOut;
        }
        let off_route = (0..=ny as usize).any(|j| {
            (0..=nx as usize).any(|i| {
                let (x, y) = (x0 + margin + i as f64 * step, y0 + margin + j as f64 * step);
                far_from_all(base, footprint, x, y)
            })
        });
        if off_route {
            DecoyPlaces::OffRoute
        } else {
            DecoyPlaces::HeldOut
        }
    }
}

/// Whether checkpoint `c` is 1.5 footprints or more from (x, y): too far
/// for a frame there to be its.
fn far(c: &crate::io::route::Checkpoint, footprint: f64, x: f64, y: f64) -> bool {
    (c.x_m - x).hypot(c.y_m - y) >= 1.5 * footprint
}

fn far_from_all(base: &ReferenceBase, footprint: f64, x: f64, y: f64) -> bool {
    base.checkpoints
        .iter()
        .all(|c| far(&c.checkpoint, footprint, x, y))
}

/// Fewest checkpoints a held-out decoy is searched among (κ needs a
/// runner-up).
const MIN_HELD_OUT_GATE: usize = 2;

/// One draw of a decoy place, uniform in the map, with the checkpoints it
/// is searched among: with [`DecoyPlaces::OffRoute`] kept when 1.5
/// footprints or more from every checkpoint (searched among all); with
/// [`DecoyPlaces::HeldOut`] kept when at least two checkpoints are that
/// far (searched among those, the gate). `None` for the gate: all.
fn decoy_place(
    map: &Map,
    base: &ReferenceBase,
    footprint: f64,
    places: DecoyPlaces,
    rng: &mut ChaCha8Rng,
) -> Option<(f64, f64, Option<Vec<usize>>)> {
    let [x0, y0, x1, y1] = map.bounds_m();
    let x = rng.random_range(x0..x1);
    let y = rng.random_range(y0..y1);
    match places {
        DecoyPlaces::OffRoute => far_from_all(base, footprint, x, y).then_some((x, y, None)),
        DecoyPlaces::HeldOut => {
            let among: Vec<usize> = (0..base.checkpoints.len())
                .filter(|&i| far(&base.checkpoints[i].checkpoint, footprint, x, y))
                .collect();
            (among.len() >= MIN_HELD_OUT_GATE).then_some((x, y, Some(among)))
        }
    }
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
    let threshold = rec.options().min_reliability;
    let pert = config.perturbation;
    let (mut ensemble_outcomes, mut ncc_outcomes) = (Vec::new(), Vec::new());
    let mut records: Vec<Trial> = Vec::with_capacity(config.trials);
    let places = DecoyPlaces::for_map(map, base, footprint);
    for trial in 0..config.trials {
        // Draw a frame that fits the map.
        let mut drawn = None;
        let negative = rng.random_bool(config.negative_fraction.clamp(0.0, 1.0));
        for _ in 0..1000 {
            let (truth, x, y, gate) = if negative {
                let Some((x, y, gate)) = decoy_place(map, base, footprint, places, &mut rng) else {
                    continue;
                };
                (None, x, y, gate)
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
                (Some(i), x, y, None)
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
            drawn = Some((truth, x, y, gate, frame, reported, pose));
            records.push(Trial {
                trial,
                truth,
                x_m: x,
                y_m: y,
                heading_deg: heading,
                reported_heading_deg: reported,
                altitude_m: z,
                ensemble: None,
                ncc: None,
            });
            break;
        }
        let Some((truth, x, y, gate, frame, reported, pose)) = drawn else {
            let why = if negative {
                "no place for a negative: none of 1000 draws was inside the map and 1.5 \
                 footprints from every checkpoint (or, where the route covers the map, from \
                 all but one) with its frame inside the map (set the negative share to 0: \
                 --negatives 0)"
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
        // Right: the trial's checkpoint, within a quarter footprint.
        let error_of = |fix: &crate::localization::Fix| (fix.x_m - x).hypot(fix.y_m - y);
        let right_of = |fix: &crate::localization::Fix| {
            truth == Some(fix.index) && error_of(fix) <= 0.25 * footprint
        };
        let score = |acc: &mut Acc, fix: &crate::localization::Fix| {
            let err = error_of(fix);
            let right = right_of(fix);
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
        // The gate as a mask over the table's rows (all when none).
        let mut in_gate = vec![gate.is_none(); table.len()];
        for &i in gate.iter().flatten() {
            if let Some(g) = in_gate.get_mut(i) {
                *g = true;
            }
        }
        for (mi, &m) in methods.iter().enumerate() {
            let mut order: Vec<(f64, usize)> = table
                .iter()
                .filter(|r| in_gate.get(r.index).copied().unwrap_or(false))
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
        let (fix, r) = match &gate {
            None => rec.locate(&q)?,
            Some(g) => rec.locate_among(&q, g)?,
        };
        accs[methods.len()].time_s += t0.elapsed().as_secs_f64();
        pruned += r.stats.pruned;
        searched += r.stats.checkpoints;
        shortlisted += r.stats.shortlisted;
        score(&mut accs[methods.len()], &fix);
        let t0 = Instant::now();
        let ncc = match &gate {
            None => rec.locate_ncc(&q)?,
            Some(g) => rec.locate_ncc_among(&q, g)?,
        };
        accs[methods.len() + 1].time_s += t0.elapsed().as_secs_f64();
        score(&mut accs[methods.len() + 1], &ncc);
        let record = |f: &crate::localization::Fix| TrialFix {
            index: f.index,
            reliability: f.reliability,
            consistent: f.consistent,
            accepted: f.accepted,
            right: right_of(f),
            error_m: error_of(f),
            invariant_reliability: f.invariant_reliability,
            orientation_reliability: f.orientation_reliability,
            heading_correction_deg: f.heading_correction_deg,
            scale_correction: f.scale_correction,
        };
        if let Some(t) = records.last_mut() {
            t.ensemble = Some(record(&fix));
            t.ncc = Some(record(&ncc));
        }
        for (outcomes, f) in [(&mut ensemble_outcomes, &fix), (&mut ncc_outcomes, &ncc)] {
            outcomes.push(Outcome {
                positive: truth.is_some(),
                right: right_of(f),
                kappa: f.acceptance_reliability(),
            });
        }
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
        negative_places: places,
        no_query,
        rows,
        pruned_fraction: pruned as f64 / shortlisted.max(1) as f64,
        shortlisted_fraction: shortlisted as f64 / searched.max(1) as f64,
        min_reliability: threshold,
        curve: [("ensemble", &ensemble_outcomes), ("NCC", &ncc_outcomes)]
            .into_iter()
            .flat_map(|(name, o)| calibration_curve(name, o))
            .collect(),
        trials: records,
    })
}

/// One trial's fix, for the calibration curve.
struct Outcome {
    positive: bool,
    right: bool,
    /// κ, or `None` when the consistency check rejected the fix.
    kappa: Option<f64>,
}

/// The thresholds of the calibration curve: κ = 0, 0.01, …, 0.6.
const CURVE_THRESHOLDS: usize = 61;

fn calibration_curve(name: &str, outcomes: &[Outcome]) -> Vec<CurvePoint> {
    let positives = outcomes.iter().filter(|o| o.positive).count().max(1) as f64;
    (0..CURVE_THRESHOLDS)
        .map(|i| {
            let t = i as f64 / 100.0;
            let accepted: Vec<&Outcome> = outcomes
                .iter()
                .filter(|o| o.kappa.is_some_and(|k| k >= t))
                .collect();
            let wrong = accepted.iter().filter(|o| !o.right).count();
            CurvePoint {
                estimator: name.to_string(),
                threshold: t,
                accepted: accepted.iter().filter(|o| o.positive).count() as f64 / positives,
                wrong_of_accepted: if accepted.is_empty() {
                    f64::NAN
                } else {
                    wrong as f64 / accepted.len() as f64
                },
                false_fix: wrong as f64 / outcomes.len().max(1) as f64,
            }
        })
        .collect()
}

/// Settings of the decoy calibration of a base's reliability threshold
/// ([`Calibration`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationConfig {
    /// Decoys drawn.
    pub decoys: usize,
    /// Stated false-fix rate (share of decoys accepted), in (0, 1).
    pub false_fix_rate: f64,
    /// The threshold never goes below this.
    pub floor: f64,
    /// Seed of the draw.
    pub seed: u64,
}

/// Calibrates `rec`'s reliability threshold on decoys cut from `map` (the
/// map the base was built from): `decoys` frames at off-route places (1.5
/// footprints or more from every checkpoint), or, where the route covers
/// the map, anywhere with the checkpoints within 1.5 footprints held out of
/// the decoy's search ([`DecoyPlaces`]), at a random heading and the
/// nominal altitude ±5 %, with eval's default brightness and noise
/// perturbations, every second one with its darkest 30 % or 50 % of
/// values folded (an appearance change, [`crate::family::Perturbation::Fold`]),
/// each localised by the ensemble with the consistency check run at any κ.
/// `Ok(None)` when no decoy place exists (a map hardly larger than a
/// frame, or a base of one or two checkpoints).
/// `progress(done, total)` after each decoy.
///
/// # Errors
/// [`Error::InvalidParameter`] for zero or more than
/// [`crate::io::base::MAX_DECOYS`] decoys, or a rate or floor out of
/// range; errors of the recogniser.
pub fn calibrate(
    map: &Map,
    rec: &Recognizer,
    config: &CalibrationConfig,
    mut progress: impl FnMut(usize, usize),
) -> Result<Option<Calibration>> {
    let n = config.decoys;
    if n == 0 || n > crate::io::base::MAX_DECOYS {
        return Err(Error::invalid(
            "decoys",
            n,
            format!("must be 1..={}", crate::io::base::MAX_DECOYS),
        ));
    }
    if !(config.false_fix_rate > 0.0 && config.false_fix_rate < 1.0) {
        return Err(Error::invalid(
            "false-fix-rate",
            config.false_fix_rate,
            "must be in (0, 1)",
        ));
    }
    if !(0.0..=1.0).contains(&config.floor) {
        return Err(Error::invalid("floor", config.floor, "must be in [0, 1]"));
    }
    let base = rec.base();
    let p = &base.params;
    let camera = Camera::new(p.hfov_deg, p.frame_width_px, p.frame_height_px)?;
    let footprint = p.frame_width_px.min(p.frame_height_px) as f64 * p.gsd_m();
    let pert = Perturbation::default();
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut outcomes = Vec::with_capacity(n);
    let mut misses = 0;
    let places = DecoyPlaces::for_map(map, base, footprint);
    while outcomes.len() < n {
        if misses >= 1000 {
            if outcomes.is_empty() {
                return Ok(None);
            }
            break;
        }
        let Some((x, y, gate)) = decoy_place(map, base, footprint, places, &mut rng) else {
            misses += 1;
            continue;
        };
        let heading = rng.random_range(0.0..360.0);
        let z = p.altitude_m * (1.0 + rng.random_range(-1.0..=1.0) * pert.scale_err);
        let Ok(frame) = map.camera_view(&camera, x, y, z, heading) else {
            misses += 1;
            continue;
        };
        let frame = match outcomes.len() % 4 {
            1 => crate::family::Perturbation::Fold { quantile: 0.3 }.apply(&frame)?,
            3 => crate::family::Perturbation::Fold { quantile: 0.5 }.apply(&frame)?,
            _ => frame,
        };
        let frame = perturb(&frame, &pert, &mut rng)?;
        let reported = heading + rng.random_range(-1.0..=1.0) * pert.heading_err_deg;
        let view = ViewGeometry::level(reported, p.altitude_m, p.hfov_deg);
        // A frame without a usable query gives no fix: not a decoy.
        let Ok(q) = rec.query(&frame, &view) else {
            misses += 1;
            continue;
        };
        misses = 0;
        let (fix, _) = match &gate {
            None => rec.locate_at(&q, 0.0)?,
            Some(g) => rec.locate_among_at(&q, g, 0.0)?,
        };
        outcomes.push(fix.acceptance_reliability());
        progress(outcomes.len(), n);
    }
    let mut c =
        Calibration::from_decoys(&outcomes, config.false_fix_rate, config.floor, config.seed)?;
    c.places = places;
    Ok(Some(c))
}
