//! `terranav base build` and `terranav base info`: the reference base of
//! route checkpoints (DESIGN.md §7), cut from a map along a route or at
//! listed checkpoints, or made from a preliminary flight's frames.

use std::path::PathBuf;

use anyhow::{Context, bail};
use terranav::imagery::Representation;
use terranav::io::base::{BaseParams, ReferenceBase};
use terranav::io::geotiff::{RasterOptions, StretchRule};
use terranav::io::map::Map;

use crate::config::PipelineConfig;
use crate::out::outln;

mod info;
mod sources;

/// Build, inspect or verify a reference base.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Subcommand)]
enum Command {
    Build(Box<BuildArgs>),
    Info(InfoArgs),
    Verify(VerifyArgs),
}

/// Check a whole base: what opening it checks (tables, schema, parameters,
/// the calibrated threshold, the structural and orientation images), then
/// SQLite's quick_check of the whole file and every fine image read and
/// checked (opening reads those lazily, on first use). Exit 0 when sound;
/// otherwise the first problem, naming the file, and a non-zero exit.
#[derive(clap::Args)]
pub struct VerifyArgs {
    /// The base file.
    #[arg(value_name = "BASE")]
    pub base: PathBuf,
}

/// Build a reference base, in one SQLite file written atomically. Its
/// references come from one of three sources:
///
/// --route: checkpoints every --spacing-m along the route (none closer than
/// --min-separation-m to another), each cut north-up from the map;
/// --checkpoints: the checkpoints of a CSV (x_m,y_m[,z_m][,name] or
/// lat,lon[,alt_m][,name]), in route order, cut from the map;
/// --flight: the preliminary flight's own frames (image,x_m,y_m,z_m,heading_deg
/// or lat/lon, optionally roll_deg,pitch_deg), each geometrically corrected
/// as a live frame is — no map needed; frames that cannot cover a
/// reference, flat or blurred frames and frames too close to a kept one are
/// listed and skipped.
///
/// A checkpoint whose reference footprint holds nodata is refused by name.
#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["route", "checkpoints", "flight"])))]
pub struct BuildArgs {
    /// The map (GeoTIFF, or PNG/JPEG with --gsd-m); with --flight it only
    /// converts lat/lon.
    #[arg(long, value_name = "MAP", required_unless_present = "flight")]
    pub map: Option<PathBuf>,
    /// Ground sampling distance of a map without georeference, m/px.
    #[arg(long, value_name = "M")]
    pub gsd_m: Option<f64>,
    /// Route CSV (x_m,y_m,z_m or lat,lon,alt_m): checkpoints along it.
    #[arg(long, value_name = "CSV")]
    pub route: Option<PathBuf>,
    /// Checkpoints CSV (x_m,y_m[,z_m][,name] or lat,lon[,alt_m][,name]),
    /// in route order.
    #[arg(long, value_name = "CSV")]
    pub checkpoints: Option<PathBuf>,
    /// The preliminary flight's CSV: its frames are the references.
    #[arg(long, value_name = "CSV")]
    pub flight: Option<PathBuf>,
    /// Checkpoint spacing along the route, metres (--route).
    #[arg(
        long,
        value_name = "M",
        allow_hyphen_values = true,
        required_unless_present_any = ["checkpoints", "flight"]
    )]
    pub spacing_m: Option<f64>,
    /// Skip a checkpoint closer than this (straight line, metres) to one
    /// already placed — after a turn, where the route passes itself, in a
    /// short last gap. Two such references overlap within the offset
    /// search, so a frame between them is recognised as either (its fix is
    /// right either way). Flight gains fixes from every checkpoint, so 0
    /// (keep all) is the default for --route and --checkpoints; for
    /// recognition statistics (`eval`) use about 0.9 × the spacing. With
    /// --flight the default is the offset search range (2R structural
    /// pixels).
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub min_separation_m: Option<f64>,
    /// --flight: skip a frame whose sharpness is below this fraction of the
    /// flight's median sharpness.
    #[arg(long, value_name = "F", default_value_t = terranav::io::base::DEFAULT_BLUR_RATIO)]
    pub blur_ratio: f64,
    /// Flight altitude above ground of the live flights, metres (the base
    /// GSD is the camera's at this altitude).
    #[arg(long, value_name = "H")]
    pub altitude_m: f64,
    /// Camera horizontal field of view, degrees.
    #[arg(long, value_name = "F", default_value_t = 60.0)]
    pub hfov_deg: f64,
    /// Camera frame size WIDTHxHEIGHT in pixels (default: square, at the
    /// map's ground sampling distance; with --flight, the first frame's
    /// size).
    #[arg(long, value_name = "WxH")]
    pub frame_px: Option<String>,
    /// Methods: all, or a comma-separated list.
    #[arg(long, value_name = "LIST", default_value = "all")]
    pub methods: String,
    /// Representations of the structural image each method runs on:
    /// brightness (the paper's grey level), orientation (gradient
    /// structure, which survives a change of band, season or light), or
    /// both; each (method, representation) pair is a member of the
    /// ensemble.
    #[arg(long, value_name = "LIST", default_value = "brightness,orientation")]
    pub representations: String,
    /// The methods that also run on orientation (all, or a comma-separated
    /// list; those not in --methods are left out).
    #[arg(long, value_name = "LIST", default_value = "am,dm,ft")]
    pub orientation_methods: String,
    /// Offset search range, ± fraction of the footprint.
    #[arg(long, value_name = "F", default_value_t = 0.2)]
    pub search_fraction: f64,
    /// Output base file.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Pipeline configuration (TOML); its gsd_m is replaced by the camera's.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// The band of the map (or of the flight's frames).
    #[command(flatten)]
    pub band: super::BandArg,
    /// Another image of the same ground as --map (another band of it, or
    /// another sensor or date; co-registered: georeferenced, or at --map's
    /// --gsd-m with the same extent), read in its gray band or luma.
    /// Repeatable. Each checkpoint's footprint cut from it enters the
    /// checkpoint's adequacy families as a band swap (one more C5 member):
    /// a member that cannot tell its place from the decoys across the change
    /// of band loses weight. The references come from --map alone.
    #[arg(long, value_name = "FILE")]
    pub appearance_map: Vec<PathBuf>,
    /// How a map (or frames) of more than 8 bits per sample becomes grey
    /// levels: percentile (its 0.5 % and 99.5 % percentiles, nodata
    /// excluded, become 0 and 1, clipped) or max (divided by the type's
    /// range or the largest value). Stored in the base: eval reads the map,
    /// locate the frames of more than 8 bits through the same stretch.
    #[arg(long, value_name = "RULE", default_value = "percentile")]
    pub stretch: StretchRule,
    /// Decoys for the reliability threshold: frames cut from off-route
    /// places of the map (1.5 footprints or more from every checkpoint;
    /// half of them with a texture class folded, like a change of band),
    /// localised against the new base. Where the route covers the map (no
    /// off-route place), anywhere, each searched with the checkpoints
    /// within 1.5 footprints of it held out. The threshold stored in the base is
    /// the smallest κ accepting at most --false-fix-rate of them, never
    /// below 0.15; locate, eval and run use it unless --min-reliability is
    /// given. 0: no calibration (the default 0.15). Not with --flight.
    #[arg(long, value_name = "N", default_value_t = terranav::io::base::DEFAULT_DECOYS)]
    pub decoys: usize,
    /// The false-fix rate the threshold is set for: the share of decoys it
    /// may accept.
    #[arg(long, value_name = "F", default_value_t = terranav::io::base::DEFAULT_FALSE_FIX_RATE)]
    pub false_fix_rate: f64,
    /// Seed of the decoy draw.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub decoy_seed: u64,
}

/// Show a base's source, checkpoints, configuration, size, methods and
/// weights.
#[derive(clap::Args)]
pub struct InfoArgs {
    /// The base file.
    #[arg(value_name = "BASE")]
    pub base: PathBuf,
    /// Print JSON: the parameters, the source, the scales, the global
    /// profile and every checkpoint.
    #[arg(long)]
    pub json: bool,
}

/// Runs `terranav base`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Command::Build(a) => build(*a),
        Command::Info(a) => info::info(a),
        Command::Verify(a) => verify(&a),
    }
}

/// `terranav base verify`.
fn verify(args: &VerifyArgs) -> anyhow::Result<()> {
    let base = ReferenceBase::open(&args.base, None)?;
    base.verify()?;
    outln!(
        "{}: ok ({} checkpoints: tables, schema {}, parameters, every image's checksum, SQLite quick_check)",
        args.base.display(),
        base.checkpoints.len(),
        terranav::io::base::SCHEMA_VERSION
    )?;
    Ok(())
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

/// The base parameters of the arguments for frames of `frame_px`.
fn params_of(args: &BuildArgs, frame_px: (usize, usize)) -> anyhow::Result<BaseParams> {
    let mut params = BaseParams::new(args.hfov_deg, frame_px, args.altitude_m)?;
    if let Some(path) = &args.config {
        let config = PipelineConfig::load(Some(path))?;
        let gsd = params.signal.gsd_m;
        params.signal = config.signal;
        params.signal.gsd_m = gsd;
        params.method_config = config.methods;
    }
    params.methods = terranav::method::parse_methods(&args.methods)?;
    params.representations = args
        .representations
        .split(',')
        .map(str::parse)
        .collect::<Result<_, _>>()
        .context("--representations")?;
    params.orientation_methods = terranav::method::parse_methods(&args.orientation_methods)
        .context("--orientation-methods")?;
    params.search_fraction = args.search_fraction;
    params.spacing_m = args.spacing_m.unwrap_or(0.0);
    params.source.band = args.band.band.as_ref().map(ToString::to_string);
    params.validate()?;
    Ok(params)
}

fn file_name(path: &std::path::Path) -> String {
    path.file_name()
        .map_or(String::new(), |n| n.to_string_lossy().into_owned())
}

fn progress_bar(len: usize, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{{msg}} [{{bar:40}}] {{pos}}/{{len}} {what} ({{eta}})"
        ))
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_message("building");
    bar
}

fn build(args: BuildArgs) -> anyhow::Result<()> {
    if let Some(d) = args.min_separation_m
        && !(d.is_finite() && d >= 0.0)
    {
        bail!("--min-separation-m {d} must be ≥ 0 metres");
    }
    let rate = args.false_fix_rate;
    if !(rate > 0.0 && rate < 1.0) {
        bail!("--false-fix-rate {rate} must be in (0, 1)");
    }
    if args.decoys > terranav::io::base::MAX_DECOYS {
        bail!(
            "--decoys {} must be at most {}",
            args.decoys,
            terranav::io::base::MAX_DECOYS
        );
    }
    if let Some(csv) = &args.flight {
        if !args.appearance_map.is_empty() {
            bail!("--appearance-map is for a base cut from --map, not for --flight");
        }
        return sources::flight(&args, csv);
    }
    let Some(map_path) = &args.map else {
        bail!("--map is needed with --route and --checkpoints");
    };
    let options = RasterOptions {
        band: args.band.band.clone(),
        stretch: None,
        rule: args.stretch,
    };
    let map = Map::open_with(map_path, args.gsd_m, &options)?;
    let frame_px = match &args.frame_px {
        Some(t) => parse_px(t)?,
        None => {
            let footprint = 2.0 * args.altitude_m * (args.hfov_deg.to_radians() / 2.0).tan();
            let side = (footprint / map.gsd_x_m()).round().max(8.0) as usize;
            (side, side)
        }
    };
    let mut params = params_of(&args, frame_px)?;
    params.source.file = file_name(map_path);
    params.source.appearance = args.appearance_map.iter().map(|p| file_name(p)).collect();
    params.source.stretch = map.stretch();
    let (checkpoints, source, note) = match (&args.route, &args.checkpoints) {
        (Some(route), _) => sources::route(&args, &map, route)?,
        (None, Some(csv)) => sources::listed(&args, &map, csv, &mut params)?,
        (None, None) => bail!("one of --route, --checkpoints, --flight is needed"),
    };
    let bar = progress_bar(checkpoints.len(), "checkpoints");
    let appearance = args
        .appearance_map
        .iter()
        .map(|path| {
            Map::open_with(
                path,
                args.gsd_m,
                &RasterOptions {
                    band: None,
                    ..options.clone()
                },
            )
            .with_context(|| format!("--appearance-map {}", path.display()))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut base = ReferenceBase::build_with_appearance(
        &map,
        &appearance,
        &checkpoints,
        &params,
        |done, _| bar.set_position(done as u64),
    )
    .with_context(|| format!("building the base from {}", source.display()))?;
    bar.finish_and_clear();
    let calibration_note = calibrate(&args, &map, &mut base)?;
    base.write(&args.out)?;
    outln!(
        "{}: {} checkpoints {note} at {} m, frame {}×{} px, GSD {:.3} m/px, methods {}, orientation members {}",
        args.out.display(),
        base.checkpoints.len(),
        args.altitude_m,
        frame_px.0,
        frame_px.1,
        params.gsd_m(),
        method_codes(&params),
        params
            .members()
            .iter()
            .filter(|m| m.representation != Representation::Brightness)
            .map(|m| m.code())
            .collect::<Vec<_>>()
            .join(",")
    )?;
    outln!("{calibration_note}")?;
    let unassessed = base.profiles()?.iter().filter(|p| !p.assessed).count();
    if unassessed > 0 {
        eprintln!(
            "warning: adequacy not assessed at {unassessed} of {} checkpoints (a degenerate family, or a {} px reference too small for it): their members weigh equally (`terranav base info` lists the weights)",
            base.checkpoints.len(),
            params.reference_px()
        );
    }
    Ok(())
}

/// Calibrates the base's reliability threshold on --decoys decoys of the
/// map; what to print about it.
fn calibrate(args: &BuildArgs, map: &Map, base: &mut ReferenceBase) -> anyhow::Result<String> {
    if args.decoys == 0 {
        return Ok(format!(
            "reliability threshold: κ ≥ {} (the default; --decoys 0)",
            terranav::localization::DEFAULT_MIN_RELIABILITY
        ));
    }
    let rate = args.false_fix_rate;
    let rec = terranav::localization::Recognizer::new(
        base.clone(),
        terranav::localization::SearchOptions::default(),
    )?;
    let config = terranav::eval::CalibrationConfig {
        decoys: args.decoys,
        false_fix_rate: rate,
        floor: terranav::localization::DEFAULT_MIN_RELIABILITY,
        seed: args.decoy_seed,
    };
    let bar = progress_bar(args.decoys, "decoys");
    let calibration =
        terranav::eval::calibrate(map, &rec, &config, |done, _| bar.set_position(done as u64))
            .context("calibrating the reliability threshold on decoys")?;
    bar.finish_and_clear();
    let Some(c) = calibration else {
        return Ok(format!(
            "reliability threshold: κ ≥ {} (the default: no place for a decoy — none is 1.5 \
             footprints from two checkpoints with its frame inside the map)",
            terranav::localization::DEFAULT_MIN_RELIABILITY
        ));
    };
    let note = calibration_line(&c);
    base.calibration = Some(c);
    Ok(note)
}

/// One line on a calibration: the threshold, what the decoys say of it.
pub(crate) fn calibration_line(c: &terranav::io::base::Calibration) -> String {
    let (rate, lo, hi) = c.rate_interval();
    let places = match c.places {
        terranav::eval::DecoyPlaces::OffRoute => "",
        terranav::eval::DecoyPlaces::HeldOut => {
            " (the route covers the map: each searched with \
                                                 the checkpoints near it held out)"
        }
    };
    format!(
        "reliability threshold: κ ≥ {:.3} (calibrated on {} decoys{places} for a false-fix rate of {} %: \
         decoy threshold {:.3}, floor {}; {} decoys accepted = {:.2} %, 95 % CI {:.2}–{:.2} %; \
         {} rejected by the consistency check)",
        c.threshold,
        c.decoys(),
        100.0 * c.false_fix_rate,
        c.decoy_threshold,
        c.floor,
        c.accepted_at(c.threshold),
        100.0 * rate,
        100.0 * lo,
        100.0 * hi,
        c.inconsistent
    )
}

fn method_codes(params: &BaseParams) -> String {
    params
        .methods
        .iter()
        .map(|m| m.code())
        .collect::<Vec<_>>()
        .join(",")
}
