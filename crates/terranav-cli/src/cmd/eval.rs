//! `terranav eval`: recognition rates on perturbed frames cut from the map.

use std::path::PathBuf;

use crate::out::outln;
use anyhow::Context;
use terranav::eval::{EvalConfig, Perturbation, evaluate};
use terranav::io::base::ReferenceBase;
use terranav::io::geotiff::{RasterOptions, StretchRule};
use terranav::io::map::Map;
use terranav::localization::{Recognizer, SearchOptions, Weighting};

/// Evaluate a base: cut perturbed query frames from the map near
/// checkpoints (shift, heading error, scale error, brightness, sensor noise;
/// a frame counts as its checkpoint's only where it is nearer to it than to
/// any other) and from off-route places (negatives), and print per single
/// method, the adaptive ensemble and the NCC baseline: top-1 rate, false-fix
/// rate at the threshold, median position error of fixes, mean time per
/// frame.
#[derive(clap::Args)]
pub struct Args {
    /// The base file.
    #[arg(long, value_name = "BASE")]
    pub base: PathBuf,
    /// The map the base was built from.
    #[arg(long, value_name = "MAP")]
    pub map: PathBuf,
    /// Ground sampling distance of a map without georeference, m/px.
    #[arg(long, value_name = "M")]
    pub gsd_m: Option<f64>,
    /// Cut the query frames from this image instead of the map: another
    /// band, date or sensor over the same ground, co-registered with the
    /// map through their georeferences (or, without georeference, pixel
    /// for pixel at --query-gsd-m). Measures recognition under a change of
    /// appearance.
    #[arg(long, value_name = "IMAGE")]
    pub query_map: Option<PathBuf>,
    /// Ground sampling distance of a query map without georeference, m/px
    /// (default: --gsd-m).
    #[arg(long, value_name = "M", requires = "query_map")]
    pub query_gsd_m: Option<f64>,
    /// Band of the query map (a 1-based index, or r, g, b, nir, grey by its
    /// colour interpretation; default: its gray band, or the luma of a
    /// colour image).
    #[arg(long, value_name = "N|r|g|b|nir|grey", requires = "query_map")]
    pub query_band: Option<terranav::io::tiff::Band>,
    /// Number of query frames.
    #[arg(long, value_name = "N", default_value_t = 500)]
    pub trials: usize,
    /// Seed.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Shift of the frame centre from its checkpoint, ± this fraction of
    /// the footprint's shorter side in each axis (0.2 = ±20 %).
    #[arg(long, value_name = "F", default_value_t = 0.2)]
    pub shift_frac: f64,
    /// Heading error, ± degrees.
    #[arg(long, value_name = "D", default_value_t = 3.0)]
    pub heading_err_deg: f64,
    /// Scale (altitude) error, ± relative.
    #[arg(long, value_name = "F", default_value_t = 0.05)]
    pub scale_err: f64,
    /// Brightness gain and offset, ± relative.
    #[arg(long, value_name = "F", default_value_t = 0.2)]
    pub brightness: f64,
    /// Sensor noise σ, relative to the frame's σ.
    #[arg(long, value_name = "F", default_value_t = 0.05)]
    pub noise: f64,
    /// Share of negative trials: frames from places 1.5 footprints or more
    /// from every checkpoint; where the route covers the map, from
    /// anywhere, each searched with the checkpoints within 1.5 footprints
    /// of it held out (as the base's decoys).
    #[arg(long, value_name = "F", default_value_t = 0.1)]
    pub negatives: f64,
    /// Reliability threshold.
    /// Default: the base's threshold calibrated on decoys (`base info`),
    /// else 0.15.
    #[arg(long, value_name = "K")]
    pub min_reliability: Option<f64>,
    #[command(flatten)]
    pub pose: super::pose::PoseArgs,
    /// Weights of eq. (5) for the ensemble: the base's global adequacy
    /// profile or each checkpoint's own.
    #[arg(long, value_enum, default_value_t = WeightingArg::Global)]
    pub weighting: WeightingArg,
    /// Shortlist size S of the two-stage search (0 = one stage).
    #[arg(long, value_name = "S", default_value_t = terranav::localization::DEFAULT_SHORTLIST)]
    pub shortlist: usize,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Draw κ's calibration curve as a PNG: for the ensemble and NCC, the
    /// share of accepted fixes that are wrong against the share of
    /// positives accepted, as the threshold goes from 0 to 0.6 (the
    /// operating point marked).
    #[arg(long, value_name = "PNG")]
    pub curve: Option<PathBuf>,
    /// Write every trial as a CSV row: where its frame was cut (the true
    /// checkpoint's seq, empty for a negative; centre, heading, reported
    /// heading, altitude) and the ensemble's and NCC's fix (seq, κ, the
    /// consistency check, accepted, right, error in m); empty fix columns
    /// where the frame gave no query. Written at the end, atomically.
    #[arg(long, value_name = "CSV")]
    pub trials_csv: Option<PathBuf>,
    /// The map's band (default: the band the base was built from).
    #[command(flatten)]
    pub band: super::BandArg,
}

/// `--weighting` of `locate` and `eval`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum WeightingArg {
    /// The base's global adequacy profile.
    Global,
    /// Each checkpoint's own adequacy profile.
    PerCheckpoint,
}

impl From<WeightingArg> for Weighting {
    fn from(w: WeightingArg) -> Weighting {
        match w {
            WeightingArg::Global => Weighting::Global,
            WeightingArg::PerCheckpoint => Weighting::PerCheckpoint,
        }
    }
}

/// Runs `terranav eval`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let base = ReferenceBase::open(&args.base, None)?;
    // The map is read as the base's references were: its band and stretch.
    let source = &base.params.source;
    let band = match (&args.band.band, &source.band) {
        (Some(b), _) => Some(b.clone()),
        (None, Some(b)) => Some(
            b.parse()
                .with_context(|| format!("the base's band {b:?}"))?,
        ),
        (None, None) => None,
    };
    let options = RasterOptions {
        band,
        stretch: source.stretch,
        rule: StretchRule::default(),
    };
    let map = Map::open_with(&args.map, args.gsd_m, &options)?;
    // Queries from a second, co-registered image: its own band (default:
    // its gray band or luma) and its own stretch.
    let query_map = match &args.query_map {
        Some(path) => {
            let options = RasterOptions {
                band: args.query_band.clone(),
                stretch: None,
                rule: StretchRule::default(),
            };
            Some(Map::open_with(
                path,
                args.query_gsd_m.or(args.gsd_m),
                &options,
            )?)
        }
        None => None,
    };
    let min_reliability = super::min_reliability(args.min_reliability, &base);
    let rec = Recognizer::new(
        base,
        SearchOptions {
            min_reliability,
            weighting: args.weighting.into(),
            shortlist: args.shortlist,
            pose: args.pose.uncertainty()?,
            ..SearchOptions::default()
        },
    )?;
    let config = EvalConfig {
        trials: args.trials,
        seed: args.seed,
        negative_fraction: args.negatives,
        perturbation: Perturbation {
            shift_fraction: args.shift_frac,
            heading_err_deg: args.heading_err_deg,
            scale_err: args.scale_err,
            brightness: args.brightness,
            noise: args.noise,
        },
    };
    let bar = indicatif::ProgressBar::new(args.trials as u64);
    let report = evaluate(
        &map,
        query_map.as_ref().unwrap_or(&map),
        &rec,
        &config,
        |d, _| bar.set_position(d as u64),
    )?;
    bar.finish_and_clear();
    if let Some(path) = &args.curve {
        curve_png(path, &report)?;
    }
    if let Some(path) = &args.trials_csv {
        let text = trials_csv(&report.trials, rec.base());
        terranav::io::write_atomic(path, text.as_bytes())
            .with_context(|| format!("--trials-csv {}", path.display()))?;
    }
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?)?;
        return Ok(());
    }
    let held_out = match report.negative_places {
        terranav::eval::DecoyPlaces::HeldOut if report.negatives > 0 => {
            " (the route covers the map: each with the checkpoints near it held out)"
        }
        _ => "",
    };
    outln!(
        "{} positives, {} negatives{held_out} ({} without a usable frame), {} checkpoints, κ threshold {}",
        report.positives,
        report.negatives,
        report.no_query,
        rec.base().checkpoints.len(),
        report.min_reliability
    )?;
    outln!(
        "| estimator | top-1 | false fixes | accepted | wrong of accepted | median error (m) | heading error (°) | scale error (%) | time/frame (ms) |"
    )?;
    outln!("|---|---|---|---|---|---|---|---|---|")?;
    let or_dash = |v: f64, text: String| if v.is_finite() { text } else { "–".into() };
    for r in &report.rows {
        outln!(
            "| {} | {:.1} % | {:.1} % | {:.1} % | {} | {:.2} | {} | {} | {:.2} |",
            r.name,
            100.0 * r.top1,
            100.0 * r.false_fix,
            100.0 * r.accepted,
            or_dash(
                r.wrong_of_accepted,
                format!("{:.2} %", 100.0 * r.wrong_of_accepted)
            ),
            r.median_error_m,
            or_dash(
                r.median_heading_error_deg,
                format!("{:.2}", r.median_heading_error_deg)
            ),
            or_dash(
                r.median_scale_error,
                format!("{:.2}", 100.0 * r.median_scale_error)
            ),
            r.mean_time_ms
        )?;
    }
    outln!(
        "ensemble search: stage 1 kept {:.1} % of the checkpoints (shortlist {}), the lower bounds pruned {:.1} % of those before DTW (single-method times are the shared brute-force table)",
        100.0 * report.shortlisted_fraction,
        args.shortlist,
        100.0 * report.pruned_fraction
    )?;
    for name in ["ensemble", "NCC"] {
        let points: Vec<String> = report
            .curve
            .iter()
            .filter(|c| c.estimator == name && CURVE_PRINTED.contains(&c.threshold))
            .map(|c| {
                format!(
                    "κ ≥ {:.2}: {:.1} % accepted, {:.2} % wrong",
                    c.threshold,
                    100.0 * c.accepted,
                    100.0 * c.wrong_of_accepted
                )
            })
            .collect();
        outln!("calibration {name}: {}", points.join("; "))?;
    }
    Ok(())
}

/// The header of `--trials-csv`.
const TRIALS_HEADER: &str = "trial,seq,x_m,y_m,heading_deg,reported_heading_deg,altitude_m,\
ensemble_seq,ensemble_reliability,ensemble_consistent,ensemble_accepted,ensemble_right,\
ensemble_error_m,ncc_seq,ncc_reliability,ncc_accepted,ncc_right,ncc_error_m,\
ensemble_invariant_reliability,ensemble_orientation_reliability,\
ensemble_heading_correction_deg,ensemble_scale_correction";

/// The trials as CSV ([`TRIALS_HEADER`]; checkpoints by their seq).
fn trials_csv(trials: &[terranav::eval::Trial], base: &ReferenceBase) -> String {
    use std::fmt::Write;
    let seq = |i: usize| base.checkpoints[i].checkpoint.seq;
    let mut s = String::from(TRIALS_HEADER);
    s.push('\n');
    for t in trials {
        let truth = t.truth.map(|i| seq(i).to_string()).unwrap_or_default();
        let _ = write!(
            s,
            "{},{truth},{:.3},{:.3},{:.3},{:.3},{:.3}",
            t.trial, t.x_m, t.y_m, t.heading_deg, t.reported_heading_deg, t.altitude_m
        );
        match &t.ensemble {
            Some(f) => {
                let _ = write!(
                    s,
                    ",{},{:.4},{},{},{},{:.3}",
                    seq(f.index),
                    f.reliability,
                    f.consistent,
                    f.accepted,
                    f.right,
                    f.error_m
                );
            }
            None => s.push_str(",,,,,,"),
        }
        match &t.ncc {
            Some(f) => {
                let _ = write!(
                    s,
                    ",{},{:.4},{},{},{:.3}",
                    seq(f.index),
                    f.reliability,
                    f.accepted,
                    f.right,
                    f.error_m
                );
            }
            None => s.push_str(",,,,,"),
        }
        // Appended, so the columns before keep their places.
        let opt = |v: Option<f64>| v.map(|v| format!("{v:.4}")).unwrap_or_default();
        match &t.ensemble {
            Some(f) => {
                let _ = write!(
                    s,
                    ",{},{},{:.3},{:.4}",
                    opt(f.invariant_reliability),
                    opt(f.orientation_reliability),
                    f.heading_correction_deg,
                    f.scale_correction
                );
            }
            None => s.push_str(",,,"),
        }
        s.push('\n');
    }
    s
}

/// The thresholds of the calibration curve printed in the table output.
const CURVE_PRINTED: [f64; 5] = [0.05, 0.1, 0.15, 0.2, 0.3];

/// κ's calibration curve of the ensemble and of NCC as a PNG.
fn curve_png(path: &std::path::Path, report: &terranav::eval::EvalReport) -> anyhow::Result<()> {
    use terranav::io::plot::{LineChart, Series, line_chart};
    let curve = |name: &str| Series {
        name: format!("{name}, κ from 0 to 0.6"),
        points: report
            .curve
            .iter()
            .filter(|c| c.estimator == name)
            .map(|c| (100.0 * c.accepted, 100.0 * c.wrong_of_accepted))
            .collect(),
    };
    let t = report.min_reliability;
    let operating = report
        .rows
        .iter()
        .find(|r| r.name == "ensemble")
        .map(|r| (100.0 * r.accepted, 100.0 * r.wrong_of_accepted));
    let mut series = vec![curve("ensemble"), curve("NCC")];
    series.extend(operating.map(|p| Series {
        name: format!("ensemble at κ ≥ {t:.2}"),
        points: vec![p],
    }));
    line_chart(
        path,
        &LineChart {
            title: format!(
                "Calibration of κ: {} positives, {} negatives",
                report.positives, report.negatives
            ),
            x_label: "positives accepted (%)".into(),
            y_label: "accepted fixes that are wrong (%)".into(),
            series,
        },
    )?;
    Ok(())
}
