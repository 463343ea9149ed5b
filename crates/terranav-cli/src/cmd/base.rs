//! `terranav base build` and `terranav base info`: the reference base of
//! route checkpoints (DESIGN.md §7).

use std::path::PathBuf;

use anyhow::{Context, bail};
use terranav::io::base::{BaseParams, Profile, ReferenceBase};
use terranav::io::map::Map;
use terranav::io::route::Route;

use crate::config::PipelineConfig;
use crate::out::outln;

/// Build or inspect a reference base.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Subcommand)]
enum Command {
    Build(BuildArgs),
    Info(InfoArgs),
}

/// Build a reference base: checkpoints every --spacing-m along the route
/// (none closer than --min-separation-m to another), each with its north-up
/// reference image cut from the map, structural image and prepared
/// features, in one SQLite file written atomically.
#[derive(clap::Args)]
pub struct BuildArgs {
    /// The map (GeoTIFF, or PNG/JPEG with --gsd-m).
    #[arg(long, value_name = "MAP")]
    pub map: PathBuf,
    /// Ground sampling distance of a map without georeference, m/px.
    #[arg(long, value_name = "M")]
    pub gsd_m: Option<f64>,
    /// Route CSV (x_m,y_m,z_m or lat,lon,alt_m).
    #[arg(long, value_name = "CSV")]
    pub route: PathBuf,
    /// Checkpoint spacing along the route, metres.
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub spacing_m: f64,
    /// Skip a checkpoint closer than this (straight line, metres) to one
    /// already placed — after a turn, where the route passes itself, in a
    /// short last gap. Two such references overlap within the offset
    /// search, so a frame between them is recognised as either (its fix is
    /// right either way). Flight gains fixes from every checkpoint, so 0
    /// (keep all) is the default; for recognition statistics (`eval`) use
    /// about 0.9 × the spacing.
    #[arg(
        long,
        value_name = "M",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    pub min_separation_m: f64,
    /// Flight altitude above ground, metres.
    #[arg(long, value_name = "H")]
    pub altitude_m: f64,
    /// Camera horizontal field of view, degrees.
    #[arg(long, value_name = "F", default_value_t = 60.0)]
    pub hfov_deg: f64,
    /// Camera frame size WIDTHxHEIGHT in pixels (default: square, at the
    /// map's ground sampling distance).
    #[arg(long, value_name = "WxH")]
    pub frame_px: Option<String>,
    /// Methods: all, or a comma-separated list.
    #[arg(long, value_name = "LIST", default_value = "all")]
    pub methods: String,
    /// Offset search range, ± fraction of the footprint.
    #[arg(long, value_name = "F", default_value_t = 0.2)]
    pub search_fraction: f64,
    /// Output base file.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Pipeline configuration (TOML); its gsd_m is replaced by the camera's.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

/// Show a base's checkpoints, configuration, size, methods and weights.
#[derive(clap::Args)]
pub struct InfoArgs {
    /// The base file.
    #[arg(value_name = "BASE")]
    pub base: PathBuf,
}

/// Runs `terranav base`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Command::Build(a) => build(a),
        Command::Info(a) => info(a),
    }
}

fn parse_px(text: &str) -> anyhow::Result<(usize, usize)> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .with_context(|| format!("--frame-px {text:?}: expected WIDTHxHEIGHT"))?;
    Ok((
        w.trim()
            .parse()
            .with_context(|| format!("--frame-px {text:?}"))?,
        h.trim()
            .parse()
            .with_context(|| format!("--frame-px {text:?}"))?,
    ))
}

fn build(args: BuildArgs) -> anyhow::Result<()> {
    if !(args.spacing_m.is_finite() && args.spacing_m > 0.0) {
        bail!(
            "--spacing-m {} must be a positive distance in metres",
            args.spacing_m
        );
    }
    let map = Map::open(&args.map, args.gsd_m)?;
    let route = Route::read_csv(&args.route, Some(&map))?;
    route.check_inside(&map)?;
    let min_separation = args.min_separation_m;
    if !(min_separation.is_finite() && min_separation >= 0.0) {
        bail!("--min-separation-m {min_separation} must be ≥ 0 metres");
    }
    let every = route.checkpoints_separated(args.spacing_m, 0.0)?.len();
    let checkpoints = route.checkpoints_separated(args.spacing_m, min_separation)?;
    let frame_px = match &args.frame_px {
        Some(t) => parse_px(t)?,
        None => {
            let footprint = 2.0 * args.altitude_m * (args.hfov_deg.to_radians() / 2.0).tan();
            let side = (footprint / map.gsd_x_m()).round().max(8.0) as usize;
            (side, side)
        }
    };
    let mut params = BaseParams::new(args.hfov_deg, frame_px, args.altitude_m)?;
    if let Some(path) = &args.config {
        let config = PipelineConfig::load(Some(path))?;
        let gsd = params.signal.gsd_m;
        params.signal = config.signal;
        params.signal.gsd_m = gsd;
        params.method_config = config.methods;
    }
    params.methods = terranav::method::parse_methods(&args.methods)?;
    params.search_fraction = args.search_fraction;
    params.spacing_m = args.spacing_m;
    params.validate()?;
    let bar = indicatif::ProgressBar::new(checkpoints.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} checkpoints ({eta})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_message("building");
    let base = ReferenceBase::build(&map, &checkpoints, &params, |done, _| {
        bar.set_position(done as u64)
    })
    .with_context(|| format!("building the base from {}", args.route.display()))?;
    bar.finish_and_clear();
    base.write(&args.out)?;
    let skipped = match every - checkpoints.len() {
        0 => String::new(),
        n => format!(" ({n} skipped: closer than {min_separation} m to another)"),
    };
    outln!(
        "{}: {} checkpoints every {} m{skipped} at {} m, frame {}×{} px, GSD {:.3} m/px, methods {}",
        args.out.display(),
        base.checkpoints.len(),
        args.spacing_m,
        args.altitude_m,
        frame_px.0,
        frame_px.1,
        params.gsd_m(),
        params
            .methods
            .iter()
            .map(|m| m.code())
            .collect::<Vec<_>>()
            .join(",")
    )?;
    Ok(())
}

fn info(args: InfoArgs) -> anyhow::Result<()> {
    let base = ReferenceBase::open(&args.base, None)?;
    let size = std::fs::metadata(&args.base)?.len();
    let p = &base.params;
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
    let global = base.global()?;
    let profiles: Vec<Profile> = base
        .checkpoints
        .iter()
        .map(|c| Profile::from_json(&c.profile))
        .collect::<Result<_, _>>()?;
    let assessed = profiles.iter().filter(|p| p.assessed).count();
    outln!(
        "adequacy    global weights from the mean Φ of {assessed} of {} checkpoint profiles (project α, C5); per checkpoint: min / median / max weight, times selected M*",
        profiles.len()
    )?;
    outln!("method  global  Φ       min     median  max     M*     scale")?;
    for m in &p.methods {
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
