//! Where `base build` takes its checkpoints: along a route, from a list,
//! or from the preliminary flight's frames.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use terranav::io::base::{FlightRules, ReferenceBase, SourceKind};
use terranav::io::frame::{FrameOptions, frames_stretch, read_gray_with};
use terranav::io::geotiff::{RasterOptions, StretchRule};
use terranav::io::map::Map;
use terranav::io::route::{Checkpoint, Route, read_checkpoints, read_flight};

use super::{BuildArgs, file_name, method_codes, params_of, parse_px, progress_bar};
use crate::out::outln;

/// Checkpoints every --spacing-m along the route: (checkpoints, the file,
/// the note of the summary line).
pub(super) fn route(
    args: &BuildArgs,
    map: &Map,
    path: &Path,
) -> anyhow::Result<(Vec<Checkpoint>, PathBuf, String)> {
    let spacing = args.spacing_m.unwrap_or(f64::NAN);
    if !(spacing.is_finite() && spacing > 0.0) {
        bail!("--spacing-m {spacing} must be a positive distance in metres");
    }
    let route = Route::read_csv(path, Some(map))?;
    route.check_inside(map)?;
    let min_separation = args.min_separation_m.unwrap_or(0.0);
    let every = route.checkpoints_separated(spacing, 0.0)?.len();
    let checkpoints = route.checkpoints_separated(spacing, min_separation)?;
    let skipped = match every - checkpoints.len() {
        0 => String::new(),
        n => format!(" ({n} skipped: closer than {min_separation} m to another)"),
    };
    Ok((
        checkpoints,
        path.to_path_buf(),
        format!("every {spacing} m{skipped}"),
    ))
}

/// The checkpoints of a CSV, in its order (those closer than
/// --min-separation-m to one kept before skipped); their names go into
/// the base.
pub(super) fn listed(
    args: &BuildArgs,
    map: &Map,
    path: &Path,
    params: &mut terranav::io::base::BaseParams,
) -> anyhow::Result<(Vec<Checkpoint>, PathBuf, String)> {
    let listed = read_checkpoints(path, Some(map), args.altitude_m)?;
    let min = args.min_separation_m.unwrap_or(0.0);
    let mut kept: Vec<terranav::io::route::ListedCheckpoint> = Vec::new();
    let mut skipped = Vec::new();
    for c in listed {
        let near = kept.iter().find(|k| {
            (k.checkpoint.x_m - c.checkpoint.x_m).hypot(k.checkpoint.y_m - c.checkpoint.y_m) < min
        });
        match near {
            Some(k) => skipped.push(format!("line {} (near line {})", c.line, k.line)),
            None => kept.push(c),
        }
    }
    params.source.kind = SourceKind::Checkpoints;
    params.source.names = if kept.iter().any(|c| !c.name.is_empty()) {
        kept.iter().map(|c| c.name.clone()).collect()
    } else {
        Vec::new()
    };
    let checkpoints = kept
        .iter()
        .enumerate()
        .map(|(seq, c)| Checkpoint {
            seq,
            ..c.checkpoint
        })
        .collect();
    let note = match skipped.len() {
        0 => format!("from {}", path.display()),
        n => format!(
            "from {} ({n} skipped: closer than {min} m to another: {})",
            path.display(),
            skipped.join(", ")
        ),
    };
    Ok((checkpoints, path.to_path_buf(), note))
}

/// `base build --flight`: the base from the preliminary flight's frames.
pub(super) fn flight(args: &BuildArgs, csv: &Path) -> anyhow::Result<()> {
    let map = match &args.map {
        Some(p) => {
            let options = RasterOptions {
                band: args.band.band.clone(),
                stretch: None,
                rule: args.stretch,
            };
            Some(Map::open_with(p, args.gsd_m, &options)?)
        }
        None => None,
    };
    let flight = read_flight(csv, map.as_ref())?;
    let paths: Vec<&Path> = flight.frames.iter().map(|f| f.image.as_path()).collect();
    let stretch = match args.stretch {
        StretchRule::Percentile => frames_stretch(&paths, args.band.band.as_ref())
            .with_context(|| format!("the stretch of the frames of {}", csv.display()))?,
        StretchRule::Max => None,
    };
    let options = FrameOptions {
        band: args.band.band.clone(),
        stretch,
    };
    let frame_px = match &args.frame_px {
        Some(t) => parse_px(t)?,
        None => {
            let first = &flight.frames[0];
            let f = read_gray_with(&first.image, &options).with_context(|| {
                format!("frame {} (line {})", first.image.display(), first.line)
            })?;
            (f.width(), f.height())
        }
    };
    let mut params = params_of(args, frame_px)?;
    params.source.file = file_name(csv);
    params.source.stretch = stretch;
    params.source.origin_lat_lon = flight.origin_lat_lon.map(|(a, b)| [a, b]);
    let mut rules = FlightRules::for_params(&params);
    if let Some(d) = args.min_separation_m {
        rules.min_separation_m = d;
    }
    rules.blur_ratio = args.blur_ratio;
    let bar = progress_bar(flight.frames.len(), "frames");
    let made = ReferenceBase::from_frames(
        &flight.frames,
        |f| read_gray_with(&f.image, &options),
        &params,
        &rules,
        |done, _| bar.set_position(done as u64),
    )
    .with_context(|| format!("building the base from the flight {}", csv.display()))?;
    bar.finish_and_clear();
    made.base.write(&args.out)?;
    let p = &made.base.params;
    outln!(
        "{}: {} checkpoints from the {} frames of {} ({} skipped) at {} m, frame {}×{} px, GSD {:.3} m/px, methods {}",
        args.out.display(),
        made.base.checkpoints.len(),
        flight.frames.len(),
        csv.display(),
        made.skipped.len(),
        args.altitude_m,
        frame_px.0,
        frame_px.1,
        p.gsd_m(),
        method_codes(p)
    )?;
    for s in &made.skipped {
        let f = &flight.frames[s.index];
        let to = match &s.reason {
            terranav::io::base::SkipReason::TooClose { to, .. } => {
                let k = &flight.frames[*to];
                format!(" = {} (line {})", k.image.display(), k.line)
            }
            _ => String::new(),
        };
        outln!(
            "skipped frame {} (line {}): {}{to}",
            f.image.display(),
            f.line,
            s.reason
        )?;
    }
    Ok(())
}
