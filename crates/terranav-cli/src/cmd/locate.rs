//! `terranav locate`: frames against a reference base — one frame with its
//! report (table or JSON), or a batch (several frames, a folder or a glob)
//! with one row per frame.

mod batch;
mod inputs;

use std::path::PathBuf;

use crate::out::outln;
use anyhow::bail;
use serde::Serialize;
use terranav::ViewGeometry;
use terranav::io::base::ReferenceBase;
use terranav::localization::{Recognizer, SearchOptions};

/// Localise frames: the recognised checkpoint P* (eq. 7) by the integral
/// metric D_A (eq. 5), its reliability κ and the metric fix (the frame's
/// offset inside P*'s footprint). A fix with κ below --min-reliability
/// (or, on a base with the invariant member AM-O, with AM-O's own κ below
/// it), or whose members disagree, is reported as rejected.
///
/// One FRAME: the fix, the top candidates (and --ncc), as a table or --json.
/// Several FRAMEs, --frames, --poses, --csv or --sequential: the base is
/// opened once and each frame gets one row (image, seq, reliability,
/// accepted, x_m, y_m, heading_correction_deg, scale_correction, error_m,
/// time_ms, status) — JSON lines on stdout, or a CSV file with --csv; a
/// frame that cannot be read or localised is reported in its row and the
/// batch goes on.
#[derive(clap::Args)]
pub struct Args {
    /// The base file.
    #[arg(value_name = "BASE")]
    pub base: PathBuf,
    /// Camera frames (PNG, JPEG, TIFF); rows in the order given.
    #[arg(value_name = "FRAME")]
    pub frame: Vec<PathBuf>,
    /// A folder of frames (its .png/.jpg/.jpeg/.tif/.tiff files, sorted by
    /// name) or a glob with * and ? in the last component (sorted).
    #[arg(long, value_name = "DIR|GLOB")]
    pub frames: Option<String>,
    /// Per-frame view: CSV `image,heading_deg,altitude_m[,x_m,y_m]` with a
    /// header; images relative to the CSV's folder, matched to the frames by
    /// file name; x_m,y_m (the true position) give error_m. Alone, it lists
    /// the frames.
    #[arg(long, value_name = "CSV", conflicts_with_all = ["heading_deg", "altitude_m"])]
    pub poses: Option<PathBuf>,
    /// Heading of the camera's up axis, degrees clockwise from north (every
    /// frame).
    #[arg(
        long,
        value_name = "D",
        allow_hyphen_values = true,
        required_unless_present = "poses"
    )]
    pub heading_deg: Option<f64>,
    /// Altitude above ground, metres (every frame).
    #[arg(long, value_name = "H", required_unless_present = "poses")]
    pub altitude_m: Option<f64>,
    /// Predicted position x,y (local metres) to gate candidates (every
    /// frame; not with --sequential).
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true)]
    pub near: Option<String>,
    /// Uncertainty of --near, metres (candidates within 3σ + the search range).
    #[arg(long, value_name = "S", default_value_t = 50.0)]
    pub sigma_m: f64,
    /// Reliability threshold.
    /// Default: the base's threshold calibrated on decoys (`base info`),
    /// else 0.15.
    #[arg(long, value_name = "K")]
    pub min_reliability: Option<f64>,
    /// Number of candidates listed.
    #[arg(long, value_name = "K", default_value_t = 5)]
    pub top_k: usize,
    #[command(flatten)]
    pub pose: super::pose::PoseArgs,
    /// Weights of eq. (5): the base's global adequacy profile or each
    /// checkpoint's own.
    #[arg(long, value_enum, default_value_t = super::eval::WeightingArg::Global)]
    pub weighting: super::eval::WeightingArg,
    /// Shortlist size S of the two-stage search (0 = one stage).
    #[arg(long, value_name = "S", default_value_t = terranav::localization::DEFAULT_SHORTLIST)]
    pub shortlist: usize,
    /// Also run the NCC baseline (one frame).
    #[arg(long)]
    pub ncc: bool,
    /// Print JSON (one frame: the report; a batch: JSON lines, also with
    /// --csv).
    #[arg(long)]
    pub json: bool,
    /// Batch: write the rows to this CSV file (atomically, at the end)
    /// instead of JSON lines on stdout.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Batch: sequential localisation along the input order (paper §3.6):
    /// each frame's candidates are gated by route order and the position
    /// predicted from the last fixes; the first frame searches every
    /// checkpoint.
    #[arg(long, conflicts_with = "near")]
    pub sequential: bool,
    /// Search on one thread (no rayon), as the benchmarks measure.
    #[arg(long)]
    pub single_thread: bool,
    /// The frames' band (frames of more than 8 bits also go through the
    /// base's stretch).
    #[command(flatten)]
    pub band: super::BandArg,
}

/// How frames are read for `base`: the band asked for, and the stretch
/// the base's references were read with.
pub fn frame_options(
    band: &super::BandArg,
    base: &ReferenceBase,
) -> terranav::io::frame::FrameOptions {
    terranav::io::frame::FrameOptions {
        band: band.band.clone(),
        stretch: base.params.source.stretch,
    }
}

impl Args {
    /// A batch: anything but exactly one FRAME without batch flags.
    fn is_batch(&self) -> bool {
        self.frame.len() != 1
            || self.frames.is_some()
            || self.poses.is_some()
            || self.csv.is_some()
            || self.sequential
    }
}

#[derive(Serialize)]
struct Report {
    fix: terranav::localization::Fix,
    candidates: Vec<CandidateOut>,
    note: Option<String>,
    ncc: Option<terranav::localization::Fix>,
}

#[derive(Serialize)]
struct CandidateOut {
    seq: usize,
    d_a: f64,
    x_m: f64,
    y_m: f64,
}

/// Runs `terranav locate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.is_batch() {
        return batch::run(&args);
    }
    let (Some(heading_deg), Some(altitude_m)) = (args.heading_deg, args.altitude_m) else {
        bail!("--heading-deg and --altitude-m are required with one FRAME (or give --poses)");
    };
    let base = ReferenceBase::open(&args.base, None)?;
    let frame =
        terranav::io::frame::read_gray_with(&args.frame[0], &frame_options(&args.band, &base))?;
    let p = base.params.clone();
    let view = ViewGeometry::level(heading_deg, altitude_m, p.hfov_deg);
    let among = near_gate(&args, &base)?;
    let options = search_options(&args, &base)?;
    let rec = Recognizer::new(base, options)?;
    let q = rec.query(&frame, &view)?;
    let note = q.resampled_from.map(|(w, h)| {
        format!(
            "frame is {w}×{h} px, the base expects {}×{}: resampled",
            p.frame_width_px, p.frame_height_px
        )
    });
    if let Some(n) = &note {
        eprintln!("terranav: note: {n}");
    }
    let (fix, recognition) = rec.locate_among(&q, &among)?;
    let ncc = if args.ncc {
        Some(rec.locate_ncc(&q)?)
    } else {
        None
    };
    let candidates = recognition
        .candidates
        .iter()
        .map(|c| {
            let cp = &rec.base().checkpoints[c.index].checkpoint;
            CandidateOut {
                seq: c.seq,
                d_a: c.d_a,
                x_m: cp.x_m,
                y_m: cp.y_m,
            }
        })
        .collect();
    let report = Report {
        fix,
        candidates,
        note,
        ncc,
    };
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?)?;
        return Ok(());
    }
    let f = &report.fix;
    outln!(
        "fix {} : checkpoint #{} , position ({:.2}, {:.2}) m, offset ({:.2}, {:.2}) m, reliability κ = {:.3}, {} = {:.4}",
        if f.accepted {
            "accepted"
        } else if !f.consistent {
            "REJECTED (the representations disagree: checkpoint and κ are AM-O's)"
        } else {
            "REJECTED (κ below threshold)"
        },
        f.seq,
        f.x_m,
        f.y_m,
        f.offset_m.0,
        f.offset_m.1,
        f.reliability,
        if f.consistent { "D_A" } else { "AM-O D/s" },
        f.score
    )?;
    outln!("rank  checkpoint  D_A       at (x, y) m")?;
    for (i, c) in report.candidates.iter().enumerate() {
        outln!(
            "{:>4}  #{:<9}  {:.5}  ({:.1}, {:.1})",
            i + 1,
            c.seq,
            c.d_a,
            c.x_m,
            c.y_m
        )?;
    }
    if let Some(n) = &report.ncc {
        outln!(
            "NCC baseline: checkpoint #{}, position ({:.2}, {:.2}) m, κ = {:.3}, 1 − ρ = {:.4}",
            n.seq,
            n.x_m,
            n.y_m,
            n.reliability,
            n.score
        )?;
    }
    Ok(())
}

/// The search options of the flags.
fn search_options(args: &Args, base: &ReferenceBase) -> anyhow::Result<SearchOptions> {
    Ok(SearchOptions {
        min_reliability: super::min_reliability(args.min_reliability, base),
        top_k: args.top_k.max(2),
        parallel: !args.single_thread,
        weighting: args.weighting.into(),
        shortlist: args.shortlist,
        pose: args.pose.uncertainty()?,
        ..SearchOptions::default()
    })
}

/// The candidates allowed by --near: every checkpoint without it, else those
/// within 3σ plus the offset search range of the predicted position.
fn near_gate(args: &Args, base: &ReferenceBase) -> anyhow::Result<Vec<usize>> {
    let Some(text) = &args.near else {
        return Ok((0..base.checkpoints.len()).collect());
    };
    let (x, y) = text
        .split_once(',')
        .and_then(|(a, b)| Some((a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?)))
        .ok_or_else(|| anyhow::anyhow!("--near {text:?}: expected X,Y in metres"))?;
    if !(args.sigma_m.is_finite() && args.sigma_m > 0.0) {
        bail!("--sigma-m {} must be positive", args.sigma_m);
    }
    let p = &base.params;
    let reach = 3.0 * args.sigma_m
        + p.search_fraction * p.frame_width_px.min(p.frame_height_px) as f64 * p.gsd_m();
    let among: Vec<usize> = base
        .checkpoints
        .iter()
        .enumerate()
        .filter(|(_, c)| (c.checkpoint.x_m - x).hypot(c.checkpoint.y_m - y) <= reach)
        .map(|(i, _)| i)
        .collect();
    if among.is_empty() {
        bail!("no checkpoint within {reach:.1} m of --near ({x}, {y})");
    }
    Ok(among)
}
