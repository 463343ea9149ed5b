//! `terranav run`: the onboard process between the camera and the
//! autopilot (DESIGN.md §9; issue 6).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, bail};
use terranav::io::base::{BaseParams, ReferenceBase};
use terranav::io::map::Map;
use terranav::sim::Mission;
use terranav_link::bridge::{self, BridgeConfig, Emit, SigningOptions};
use terranav_link::simlink::{self, AutopilotLog, Playback};
use terranav_link::{Address, ConstantVelocity, EstimateSource, Kalman, Pin, SecretKey};

use crate::out::outln;

/// The estimator streamed between fixes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum EstimatorKind {
    /// `terranav::nav::Estimator`, a constant-velocity Kalman filter.
    Kalman,
    /// Extrapolation from the last two fixes.
    ConstantVelocity,
}

/// Run onboard: listen to the autopilot over MAVLink 2 (HEARTBEAT, ATTITUDE,
/// DISTANCE_SENSOR / GLOBAL_POSITION_INT, GPS_RAW_INT / SYS_STATUS),
/// localise each camera frame against the reference base (eq. 5, 7, §3.6),
/// and send the position in the forms PX4 and ArduPilot fuse (ODOMETRY,
/// VISION_POSITION_ESTIMATE, GPS_INPUT, MAV_CMD_EXTERNAL_POSITION_ESTIMATE),
/// dead-reckoned between fixes. Ctrl-C stops cleanly with a summary.
#[derive(clap::Args)]
pub struct Args {
    /// The reference base file (with --frames-from-sim, default: built
    /// from the scenario's map and route).
    #[arg(long, value_name = "BASE")]
    pub base: Option<PathBuf>,
    /// The link: udpin:HOST:PORT, udpout:HOST:PORT, tcpout:HOST:PORT,
    /// tcpin:HOST:PORT or serial:DEVICE:BAUD.
    #[arg(long, value_name = "ADDRESS")]
    pub mavlink: String,
    /// Directory of frames named <time_us>.png, played at their own times
    /// from the moment attitude and altitude arrive.
    #[arg(long, value_name = "DIR", required_unless_present = "frames_from_sim")]
    pub frames: Option<PathBuf>,
    /// Run the scenario in the simulator and play it: frames rendered for
    /// its true trajectory, and the autopilot's sensor side (HEARTBEAT,
    /// ATTITUDE, GLOBAL_POSITION_INT, GPS_RAW_INT) sent over the link in
    /// real time (UDP links only).
    #[arg(long, value_name = "SCENARIO", conflicts_with = "frames")]
    pub frames_from_sim: Option<PathBuf>,
    /// With --frames-from-sim: seconds of flight played, from the moment
    /// the cruise height is reached (default: all).
    #[arg(long, value_name = "S")]
    pub sim_duration_s: Option<f64>,
    /// With --frames-from-sim: write frames/, truth.csv (the replayed true
    /// trajectory) and odometry.csv (the ODOMETRY the simulated autopilot
    /// received) into this directory (a frames/ already there is replaced).
    #[arg(long, value_name = "DIR")]
    pub sim_out: Option<PathBuf>,
    /// The estimate streamed between fixes.
    #[arg(long, value_enum, default_value_t = EstimatorKind::Kalman)]
    pub estimator: EstimatorKind,
    /// The georeferenced map the base was built from (GeoTIFF): lat/lon for
    /// GPS_INPUT, the external fixes and SET_GPS_GLOBAL_ORIGIN.
    #[arg(long, value_name = "MAP")]
    pub map: Option<PathBuf>,
    /// Stream rate of ODOMETRY / VISION_POSITION_ESTIMATE, Hz (PX4 wants
    /// 30–50, ArduPilot ≥ 4).
    #[arg(long, value_name = "HZ", default_value_t = 30.0)]
    pub rate_hz: f64,
    /// GPS_INPUT rate, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 5.0)]
    pub gps_rate_hz: f64,
    /// Messages to send: odometry, vision, gps-input, external-fix
    /// (comma-separated). Default: odometry, for PX4 and ArduPilot alike.
    #[arg(long, value_name = "LIST")]
    pub emit: Option<String>,
    /// Reliability threshold κ for an accepted fix.
    /// Default: the base's threshold calibrated on decoys (`base info`),
    /// else 0.15.
    #[arg(long, value_name = "K")]
    pub min_reliability: Option<f64>,
    #[command(flatten)]
    pub pose: super::pose::PoseArgs,
    /// terranav's MAVLink system id (normally the vehicle's).
    #[arg(long, value_name = "ID", default_value_t = 1)]
    pub system_id: u8,
    /// terranav's MAVLink component id (197 = VISUAL_INERTIAL_ODOMETRY).
    #[arg(long, value_name = "ID", default_value_t = 197)]
    pub component_id: u8,
    /// Seconds to keep streaming after the last frame's fix.
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub linger_s: f64,
    /// An estimate older than this is sent with quality −1, seconds.
    #[arg(long, value_name = "S", default_value_t = 5.0)]
    pub max_age_s: f64,
    /// Write the summary of counts as JSON to this file (atomically).
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
    /// MAVLink 2 signing key: a file of 64 hex digits or 32 raw bytes,
    /// readable by its owner only (chmod 600; else refused). Everything
    /// sent is signed; signed messages received are verified, and wrongly
    /// signed, replayed or more than 1 min old ones are ignored (counted).
    #[arg(long, value_name = "FILE")]
    pub signing_key: Option<PathBuf>,
    /// Ignore unsigned messages too (MAVLink 1 included; counted).
    #[arg(long, requires = "signing_key")]
    pub require_signing: bool,
    /// Link id in the signatures terranav sends.
    #[arg(long, value_name = "ID", default_value_t = 0, requires = "signing_key")]
    pub signing_link_id: u8,
    /// The autopilot's system id: messages of other systems are ignored
    /// (counted). Default: the first autopilot heard is followed, with a
    /// warning (whoever speaks first is believed).
    #[arg(long, value_name = "ID")]
    pub autopilot_sysid: Option<u8>,
    /// With --autopilot-sysid: the autopilot's component id too (messages
    /// of the system's other components are ignored).
    #[arg(long, value_name = "ID", requires = "autopilot_sysid")]
    pub autopilot_compid: Option<u8>,
}

/// Runs `terranav run`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let address = Address::parse(&args.mavlink)?;
    let emit = args.emit.as_deref().map(Emit::parse).transpose()?;
    let signing = match &args.signing_key {
        None => None,
        Some(path) => Some(SigningOptions {
            key: SecretKey::from_file(path)?,
            link_id: args.signing_link_id,
            require: args.require_signing,
        }),
    };
    let mut config = BridgeConfig {
        rate_hz: args.rate_hz,
        gps_rate_hz: args.gps_rate_hz,
        emit,
        system_id: args.system_id,
        component_id: args.component_id,
        min_reliability: args
            .min_reliability
            .unwrap_or(terranav::localization::DEFAULT_MIN_RELIABILITY),
        pose: args.pose.uncertainty()?,
        linger_s: args.linger_s,
        max_age_s: args.max_age_s,
        signing,
        autopilot: args.autopilot_sysid.map(|system_id| Pin {
            system_id,
            component_id: args.autopilot_compid,
        }),
        ..BridgeConfig::default()
    };
    config.validate()?;
    let mut sim = match &args.frames_from_sim {
        None => None,
        Some(path) => {
            // A link the simulated autopilot cannot mirror fails before the mission runs.
            simlink::mirror(&address)?;
            Some(prepare_sim(&args, path)?)
        }
    };
    let base = match (&args.base, sim.as_mut().and_then(|s| s.base.take())) {
        (Some(p), _) => ReferenceBase::open(p, None)?,
        (None, Some(base)) => base,
        (None, None) => bail!("--base is required with --frames"),
    };
    config.min_reliability = super::min_reliability(args.min_reliability, &base);
    let frames_dir = match (&args.frames, &sim) {
        (Some(dir), _) => dir.clone(),
        (None, Some(sim)) => sim.playback.frames_dir.clone(),
        (None, None) => bail!("one of --frames and --frames-from-sim is required"),
    };
    let map = match &args.map {
        None => None,
        Some(p) => {
            let m = Map::open(p, None)?;
            if let Err(e) = m.lat_lon_from_local(0.0, 0.0) {
                bail!("--map {}: {e}", p.display());
            }
            Some(m)
        }
    };
    let needs_map = config.emit.is_some_and(|e| e.gps_input || e.external_fix);
    if needs_map && map.is_none() {
        bail!("--emit gps-input and external-fix need --map (a georeferenced GeoTIFF)");
    }
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst))
            .context("installing the SIGINT handler")?;
    }
    let mut estimator: Box<dyn EstimateSource> = match args.estimator {
        EstimatorKind::Kalman => Box::new(Kalman::new()),
        EstimatorKind::ConstantVelocity => Box::new(ConstantVelocity::new()),
    };
    let sim_stop = Arc::new(AtomicBool::new(false));
    let autopilot = match &sim {
        None => None,
        Some(sim) => Some(simlink::spawn_autopilot(
            &address,
            sim.playback.samples.clone(),
            Some(sim.map.clone()),
            config.signing.as_ref().map(|o| o.key.clone()),
            Arc::clone(&sim_stop),
        )?),
    };
    let result = bridge::run(
        &config,
        &address,
        base,
        map,
        &frames_dir,
        estimator.as_mut(),
        stop,
    );
    sim_stop.store(true, Ordering::SeqCst);
    let log = autopilot.map(|h| h.join().unwrap_or_default());
    if let Some(sim) = &sim {
        finish_sim(&args, sim, log.as_ref().unwrap_or(&AutopilotLog::default()))?;
    }
    let s = result?;
    // The summary file first: a closed stdout must not lose it.
    if let Some(path) = &args.summary {
        let json = serde_json::to_string_pretty(&s)?;
        terranav::io::write_atomic(path, json.as_bytes())?;
    }
    outln!(
        "terranav run {}: {:.1} s{}",
        s.address,
        s.duration_s,
        if s.interrupted {
            ", interrupted (SIGINT)"
        } else {
            ""
        }
    )?;
    outln!(
        "autopilot   {}, emitting {}",
        s.autopilot.as_deref().unwrap_or("never heard"),
        if s.emit.is_empty() {
            "nothing"
        } else {
            &s.emit
        }
    )?;
    let f = &s.frames;
    outln!(
        "frames      {} total, {} processed: {} accepted, {} rejected, {} failed, {} without attitude; {} resets; latency {:.1} ms mean, {:.1} ms max",
        f.total,
        f.processed,
        f.accepted,
        f.rejected,
        f.failed,
        f.without_attitude,
        f.resets,
        f.latency_ms_mean,
        f.latency_ms_max
    )?;
    let t = &s.sent;
    outln!(
        "sent        {} frames: {} HEARTBEAT, {} ODOMETRY, {} VISION_POSITION_ESTIMATE, {} GPS_INPUT, {} EXTERNAL_POSITION_ESTIMATE, {} SET_GPS_GLOBAL_ORIGIN; {} dropped",
        t.frames,
        t.heartbeat,
        t.odometry,
        t.vision_position_estimate,
        t.gps_input,
        t.external_position_estimate,
        t.set_gps_global_origin,
        s.link.frames_dropped
    )?;
    let r = &s.link.rx;
    outln!(
        "received    {} bytes, {} messages ({} MAVLink 1), {} CRC errors, {} unknown, {} undecodable, {} truncated, {} garbage bytes, {} lost and {} repeated sequence numbers",
        r.bytes,
        r.messages,
        r.v1_messages,
        r.crc_errors,
        r.unknown_messages,
        r.decode_errors,
        r.truncated,
        r.garbage_bytes,
        r.sequence_lost,
        r.sequence_repeated
    )?;
    outln!(
        "trust       signing {}: {} signed, {} verified; ignored: {} bad signatures, {} replayed, {} too old, {} unsigned of {}; autopilot {}{}: ignored {} from other systems, {} from other components, {} other autopilot heartbeats",
        s.trust.signing,
        r.signed,
        r.good_signatures,
        r.bad_signatures,
        r.replayed,
        r.too_old,
        r.unsigned_refused,
        r.unsigned,
        s.trust.autopilot,
        s.trust
            .followed
            .as_deref()
            .map_or(String::new(), |f| format!(" ({f})")),
        r.other_system,
        r.other_component,
        r.other_autopilots
    )?;
    outln!(
        "link        {} I/O errors, {} reconnects, {} failed connection attempts; autopilot silent {} times, GNSS lost {} times",
        s.link.io_errors,
        s.link.reconnects,
        s.link.connect_failures,
        s.silences,
        s.vehicle.gnss_lost_events
    )?;
    Ok(())
}

/// A prepared simulator playback.
struct Sim {
    playback: Playback,
    /// Built from the scenario when --base is not given.
    base: Option<ReferenceBase>,
    map: Map,
    /// The frames directory is a temporary one (removed at the end).
    temporary: bool,
}

/// Runs the scenario's mission, renders its frames and builds the base
/// (unless --base is given), as the mission itself builds it.
fn prepare_sim(args: &Args, path: &Path) -> anyhow::Result<Sim> {
    if let Some(d) = args.sim_duration_s
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--sim-duration-s {d}: must be positive");
    }
    let mission = Mission::load(path)?;
    let seed = mission.scenario.sim.seed;
    eprintln!("terranav run: simulating {} (seed {seed})", path.display());
    let run = mission.run(seed)?;
    let (frames_dir, temporary) = match &args.sim_out {
        Some(dir) => (dir.join("frames"), false),
        None => (
            std::env::temp_dir().join(format!("terranav-run-sim-{}", std::process::id())),
            true,
        ),
    };
    if frames_dir.exists() {
        std::fs::remove_dir_all(&frames_dir)
            .with_context(|| format!("clearing {}", frames_dir.display()))?;
    }
    let playback = simlink::prepare(&mission, &run, args.sim_duration_s, &frames_dir, seed)?;
    eprintln!(
        "terranav run: {} frames rendered ({} off the map), {:.1} s of flight from t = {:.1} s",
        playback.frames,
        playback.frames_off_map,
        playback.samples.last().map_or(0.0, |s| s.t_s)
            - playback.samples.first().map_or(0.0, |s| s.t_s),
        playback.samples.first().map_or(0.0, |s| s.t_s)
    );
    let base = if args.base.is_some() {
        None
    } else {
        let c = &mission.scenario.camera;
        let cruise = mission.route().waypoints()[0].z_m;
        let mut params = BaseParams::new(c.hfov_deg, (c.resolution_px, c.resolution_px), cruise)?;
        params.spacing_m = mission.scenario.route.spacing_m;
        Some(ReferenceBase::build(
            mission.map(),
            mission.checkpoints(),
            &params,
            |_, _| {},
        )?)
    };
    Ok(Sim {
        playback,
        base,
        map: mission.map().clone(),
        temporary,
    })
}

/// Writes truth.csv and odometry.csv (with --sim-out), prints how far the
/// received ODOMETRY was from the truth, and removes temporary frames.
fn finish_sim(args: &Args, sim: &Sim, log: &AutopilotLog) -> anyhow::Result<()> {
    let samples = &sim.playback.samples;
    let mut errors: Vec<f64> = log
        .odometry
        .iter()
        .filter(|o| o.quality > 0)
        .filter_map(|o| {
            // Only within the replayed trace (after it, the truth is not known).
            let t_s = o.time_usec as f64 * 1e-6;
            if t_s > samples.last()?.t_s {
                return None;
            }
            let t = simlink::interpolate(samples, t_s)?;
            Some((o.x_m - t.x_m).hypot(o.y_m - t.y_m))
        })
        .collect();
    errors.sort_by(f64::total_cmp);
    let median = errors.get(errors.len() / 2).copied().unwrap_or(f64::NAN);
    let max = errors.last().copied().unwrap_or(f64::NAN);
    outln!(
        "simulator   {} rows sent; the autopilot side received {} ODOMETRY ({} with quality > 0 within the trace; error to the truth {median:.2} m median, {max:.2} m max)",
        log.samples_sent,
        log.odometry.len(),
        errors.len()
    )?;
    if let Some(dir) = &args.sim_out {
        let mut truth = String::from("t_s,x_m,y_m,z_m,heading_deg,gnss\n");
        for s in samples {
            let _ = writeln!(
                truth,
                "{:.3},{:.3},{:.3},{:.3},{:.2},{}",
                s.t_s,
                s.x_m,
                s.y_m,
                s.z_m,
                s.heading_deg,
                u8::from(s.gnss)
            );
        }
        terranav::io::write_atomic(&dir.join("truth.csv"), truth.as_bytes())?;
        let mut odo = String::from("time_usec,x_m,y_m,quality\n");
        for o in &log.odometry {
            let _ = writeln!(
                odo,
                "{},{:.3},{:.3},{}",
                o.time_usec, o.x_m, o.y_m, o.quality
            );
        }
        terranav::io::write_atomic(&dir.join("odometry.csv"), odo.as_bytes())?;
    }
    if sim.temporary {
        let _ = std::fs::remove_dir_all(&sim.playback.frames_dir);
    }
    Ok(())
}
