//! `terranav locate`: one frame against a reference base.

use std::path::PathBuf;

use anyhow::bail;
use serde::Serialize;
use terranav::ViewGeometry;
use terranav::io::base::ReferenceBase;
use terranav::localization::{Recognizer, SearchOptions};

/// Localise a frame: the recognised checkpoint P* (eq. 7) by the integral
/// metric D_A (eq. 5), its reliability κ, the top candidates and the metric
/// fix (the frame's offset inside P*'s footprint). A fix with κ below
/// --min-reliability is reported as rejected.
#[derive(clap::Args)]
pub struct Args {
    /// The base file.
    #[arg(value_name = "BASE")]
    pub base: PathBuf,
    /// The camera frame.
    #[arg(value_name = "FRAME")]
    pub frame: PathBuf,
    /// Heading of the camera's up axis, degrees clockwise from north.
    #[arg(long, value_name = "D", allow_hyphen_values = true)]
    pub heading_deg: f64,
    /// Altitude above ground, metres.
    #[arg(long, value_name = "H")]
    pub altitude_m: f64,
    /// Predicted position x,y (local metres) to gate candidates.
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true)]
    pub near: Option<String>,
    /// Uncertainty of --near, metres (candidates within 3σ + the search range).
    #[arg(long, value_name = "S", default_value_t = 50.0)]
    pub sigma_m: f64,
    /// Reliability threshold.
    #[arg(long, value_name = "K", default_value_t = terranav::localization::DEFAULT_MIN_RELIABILITY)]
    pub min_reliability: f64,
    /// Number of candidates listed.
    #[arg(long, value_name = "K", default_value_t = 5)]
    pub top_k: usize,
    /// Weights of eq. (5): the base's global adequacy profile or each
    /// checkpoint's own.
    #[arg(long, value_enum, default_value_t = super::eval::WeightingArg::Global)]
    pub weighting: super::eval::WeightingArg,
    /// Shortlist size S of the two-stage search (0 = one stage).
    #[arg(long, value_name = "S", default_value_t = terranav::localization::DEFAULT_SHORTLIST)]
    pub shortlist: usize,
    /// Also run the NCC baseline.
    #[arg(long)]
    pub ncc: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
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
    let base = ReferenceBase::open(&args.base, None)?;
    let frame = terranav::io::frame::read_gray(&args.frame)?;
    let p = base.params.clone();
    let view = ViewGeometry::level(args.heading_deg, args.altitude_m, p.hfov_deg);
    let among: Vec<usize> = match &args.near {
        None => (0..base.checkpoints.len()).collect(),
        Some(text) => {
            let (x, y) = text
                .split_once(',')
                .and_then(|(a, b)| {
                    Some((a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?))
                })
                .ok_or_else(|| anyhow::anyhow!("--near {text:?}: expected X,Y in metres"))?;
            if !(args.sigma_m.is_finite() && args.sigma_m > 0.0) {
                bail!("--sigma-m {} must be positive", args.sigma_m);
            }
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
            among
        }
    };
    let rec = Recognizer::new(
        base,
        SearchOptions {
            min_reliability: args.min_reliability,
            top_k: args.top_k.max(2),
            parallel: true,
            weighting: args.weighting.into(),
            shortlist: args.shortlist,
            ..SearchOptions::default()
        },
    )?;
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
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    let f = &report.fix;
    println!(
        "fix {} : checkpoint #{} , position ({:.2}, {:.2}) m, offset ({:.2}, {:.2}) m, reliability κ = {:.3}, D_A = {:.4}",
        if f.accepted {
            "accepted"
        } else {
            "REJECTED (κ below threshold)"
        },
        f.seq,
        f.x_m,
        f.y_m,
        f.offset_m.0,
        f.offset_m.1,
        f.reliability,
        f.score
    );
    println!("rank  checkpoint  D_A       at (x, y) m");
    for (i, c) in report.candidates.iter().enumerate() {
        println!(
            "{:>4}  #{:<9}  {:.5}  ({:.1}, {:.1})",
            i + 1,
            c.seq,
            c.d_a,
            c.x_m,
            c.y_m
        );
    }
    if let Some(n) = &report.ncc {
        println!(
            "NCC baseline: checkpoint #{}, position ({:.2}, {:.2}) m, κ = {:.3}, 1 − ρ = {:.4}",
            n.seq, n.x_m, n.y_m, n.reliability, n.score
        );
    }
    Ok(())
}
