//! `terranav base info`: what a base holds — its source, camera, search,
//! adequacy, and every checkpoint (as a table, or JSON with --json).

use anyhow::Context;
use serde::Serialize;
use terranav::io::base::ReferenceBase;

use super::InfoArgs;
use crate::out::outln;

/// One checkpoint of `base info`.
#[derive(Serialize)]
struct CheckpointOut<'a> {
    seq: usize,
    name: &'a str,
    x_m: f64,
    y_m: f64,
    z_m: f64,
    heading_deg: f64,
    distance_m: f64,
}

/// `base info --json`.
#[derive(Serialize)]
struct InfoOut<'a> {
    base: &'a std::path::Path,
    size_bytes: u64,
    params: &'a terranav::io::base::BaseParams,
    scales: &'a terranav::method::PerMember<f64>,
    global_profile: serde_json::Value,
    /// The decoy calibration (null when built without decoys).
    calibration: Option<&'a terranav::io::base::Calibration>,
    /// The threshold the commands use by default.
    min_reliability: f64,
    checkpoints: Vec<CheckpointOut<'a>>,
}

fn checkpoints(base: &ReferenceBase) -> Vec<CheckpointOut<'_>> {
    let names = &base.params.source.names;
    base.checkpoints
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let c0 = &c.checkpoint;
            CheckpointOut {
                seq: c0.seq,
                name: names.get(i).map_or("", String::as_str),
                x_m: c0.x_m,
                y_m: c0.y_m,
                z_m: c0.z_m,
                heading_deg: c0.heading_deg,
                distance_m: c0.distance_m,
            }
        })
        .collect()
}

/// The source line: what the references were made from, the band and the
/// stretch.
fn source_line(p: &terranav::io::base::BaseParams) -> String {
    use terranav::io::base::SourceKind;
    let s = &p.source;
    let kind = match s.kind {
        SourceKind::Route => "cut from the map along a route",
        SourceKind::Checkpoints => "cut from the map at listed checkpoints",
        SourceKind::Flight => "the preliminary flight's frames",
    };
    let file = if s.file.is_empty() {
        String::new()
    } else {
        format!(" {}", s.file)
    };
    let band = s.band.as_deref().unwrap_or("gray/luma");
    let stretch = s.stretch.map_or("none (8-bit / 255)".to_string(), |t| {
        format!(
            "{}..{} → 0..1{}",
            t.low,
            t.high,
            if t.clip { ", clipped" } else { "" }
        )
    });
    let origin = s.origin_lat_lon.map_or(String::new(), |[a, b]| {
        format!(", local origin at {a:.7}, {b:.7}")
    });
    let swaps = if s.appearance.is_empty() {
        String::new()
    } else {
        format!(
            "; band swaps in the families from {}",
            s.appearance.join(", ")
        )
    };
    format!("source      {kind}{file}; band {band}; stretch {stretch}{origin}{swaps}")
}

pub(super) fn info(args: InfoArgs) -> anyhow::Result<()> {
    let base = ReferenceBase::open(&args.base, None)?;
    let size = std::fs::metadata(&args.base)
        .with_context(|| format!("{}", args.base.display()))?
        .len();
    let p = &base.params;
    if args.json {
        let out = InfoOut {
            base: &args.base,
            size_bytes: size,
            params: p,
            scales: &base.scales,
            global_profile: serde_json::from_str(&base.global_profile)?,
            calibration: base.calibration.as_ref(),
            min_reliability: crate::cmd::min_reliability(None, &base),
            checkpoints: checkpoints(&base),
        };
        outln!("{}", serde_json::to_string_pretty(&out)?)?;
        return Ok(());
    }
    outln!("base        {}", args.base.display())?;
    outln!("size        {:.1} MiB", size as f64 / (1024.0 * 1024.0))?;
    outln!("checkpoints {}", base.checkpoints.len())?;
    if let (Some(a), Some(b)) = (base.checkpoints.first(), base.checkpoints.last()) {
        outln!(
            "  first     #{} at ({:.1}, {:.1}) m, last #{} at ({:.1}, {:.1}) m",
            a.checkpoint.seq,
            a.checkpoint.x_m,
            a.checkpoint.y_m,
            b.checkpoint.seq,
            b.checkpoint.x_m,
            b.checkpoint.y_m
        )?;
    }
    if let Some(line) = separation_line(&base) {
        outln!("{line}")?;
    }
    outln!("{}", source_line(p))?;
    outln!(
        "camera      {}×{} px, hfov {}°, altitude {} m, GSD {:.3} m/px",
        p.frame_width_px,
        p.frame_height_px,
        p.hfov_deg,
        p.altitude_m,
        p.gsd_m()
    )?;
    outln!(
        "search      N = {}, working area {:.1} m, ±{} structural px (±{:.1} m)",
        p.window_px(),
        p.working_m(),
        p.search_radius_px(),
        p.search_radius_px() as f64 * p.window_pixel_m()
    )?;
    match &base.calibration {
        Some(c) => outln!("{}", super::calibration_line(c))?,
        None => outln!(
            "reliability threshold: κ ≥ {} (the default: built without decoys)",
            terranav::localization::DEFAULT_MIN_RELIABILITY
        )?,
    }
    let global = base.global()?;
    let profiles = base.profiles()?;
    let assessed = profiles.iter().filter(|p| p.assessed).count();
    outln!(
        "adequacy    global weights from the mean Φ of {assessed} of {} checkpoint profiles (project α, C5); per checkpoint: min / median / max weight, times selected M*",
        profiles.len()
    )?;
    outln!("member  global  Φ       min     median  max     M*     scale")?;
    for m in &p.members() {
        let w: Vec<f64> = profiles.iter().map(|q| *q.weights.get(*m)).collect();
        let (lo, hi) = w
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let selected = profiles.iter().filter(|q| q.selected == Some(*m)).count();
        let phi = global
            .phi
            .as_ref()
            .and_then(|f| *f.get(*m))
            .map_or("-".to_string(), |v| format!("{v:.4}"));
        outln!(
            "{:<6}  {:.4}  {:<6}  {:.4}  {:.4}  {:.4}  {:<5}  {:.4}",
            m.label(),
            global.weights.get(*m),
            phi,
            lo,
            terranav::recognition::median(&w),
            hi,
            selected,
            base.scales.get(*m)
        )?;
    }
    outln!("config      {}", serde_json::to_string(p)?)?;
    outln!("checkpoints seq, name, x_m, y_m, z_m, heading_deg, distance_m:")?;
    for c in checkpoints(&base) {
        outln!(
            "  {} {} {:.2} {:.2} {:.2} {:.1} {:.1}",
            c.seq,
            if c.name.is_empty() { "-" } else { c.name },
            c.x_m,
            c.y_m,
            c.z_m,
            c.heading_deg,
            c.distance_m
        )?;
    }
    Ok(())
}

/// How far apart the checkpoints are, and how many pairs lie so close that
/// a frame can be inside both offset searches (each within the other's
/// ±2R box): frames between them are recognised as either.
fn separation_line(base: &ReferenceBase) -> Option<String> {
    let c: Vec<(f64, f64)> = base
        .checkpoints
        .iter()
        .map(|c| (c.checkpoint.x_m, c.checkpoint.y_m))
        .collect();
    if c.len() < 2 {
        return None;
    }
    let p = &base.params;
    let reach = 2.0 * p.search_radius_px() as f64 * p.window_pixel_m();
    let mut nearest = vec![f64::INFINITY; c.len()];
    let mut overlapping = 0usize;
    for i in 0..c.len() {
        for j in i + 1..c.len() {
            let (dx, dy) = ((c[i].0 - c[j].0).abs(), (c[i].1 - c[j].1).abs());
            let d = dx.hypot(dy);
            nearest[i] = nearest[i].min(d);
            nearest[j] = nearest[j].min(d);
            if dx.max(dy) <= reach {
                overlapping += 1;
            }
        }
    }
    nearest.sort_by(f64::total_cmp);
    let mut line = format!(
        "  spacing   nearest neighbour min {:.1} m, median {:.1} m",
        nearest[0],
        nearest[nearest.len() / 2]
    );
    if overlapping > 0 {
        line.push_str(&format!(
            "; {overlapping} pairs within ±{reach:.1} m of each other, so a frame between \
             them matches both (build with --min-separation-m to skip such checkpoints)"
        ));
    }
    Some(line)
}
