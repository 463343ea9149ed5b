//! `terranav run`: the onboard process between the camera and the
//! autopilot (DESIGN.md §9; issue 6).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, bail};
use terranav::io::base::ReferenceBase;
use terranav::io::map::Map;
use terranav_link::bridge::{self, BridgeConfig, Emit};
use terranav_link::{Address, ConstantVelocity};

/// Run onboard: listen to the autopilot over MAVLink 2 (HEARTBEAT, ATTITUDE,
/// DISTANCE_SENSOR / GLOBAL_POSITION_INT, GPS_RAW_INT / SYS_STATUS),
/// localise each camera frame against the reference base (eq. 5, 7, §3.6),
/// and send the position in the forms PX4 and ArduPilot fuse (ODOMETRY,
/// VISION_POSITION_ESTIMATE, GPS_INPUT, MAV_CMD_EXTERNAL_POSITION_ESTIMATE),
/// dead-reckoned between fixes. Ctrl-C stops cleanly with a summary.
#[derive(clap::Args)]
pub struct Args {
    /// The reference base file.
    #[arg(long, value_name = "BASE")]
    pub base: PathBuf,
    /// The link: udpin:HOST:PORT, udpout:HOST:PORT, tcpout:HOST:PORT,
    /// tcpin:HOST:PORT or serial:DEVICE:BAUD.
    #[arg(long, value_name = "ADDRESS")]
    pub mavlink: String,
    /// Directory of frames named <time_us>.png, played at their own times
    /// from the moment attitude and altitude arrive.
    #[arg(long, value_name = "DIR")]
    pub frames: PathBuf,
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
    #[arg(long, value_name = "K", default_value_t = 0.1)]
    pub min_reliability: f64,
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
}

/// Runs `terranav run`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let address = Address::parse(&args.mavlink)?;
    let emit = args.emit.as_deref().map(Emit::parse).transpose()?;
    let config = BridgeConfig {
        rate_hz: args.rate_hz,
        gps_rate_hz: args.gps_rate_hz,
        emit,
        system_id: args.system_id,
        component_id: args.component_id,
        min_reliability: args.min_reliability,
        linger_s: args.linger_s,
        max_age_s: args.max_age_s,
        ..BridgeConfig::default()
    };
    config.validate()?;
    let base = ReferenceBase::open(&args.base, None)?;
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
    let mut estimator = ConstantVelocity::new();
    let s = bridge::run(
        &config,
        &address,
        base,
        map,
        &args.frames,
        &mut estimator,
        stop,
    )?;
    println!(
        "terranav run {}: {:.1} s{}",
        s.address,
        s.duration_s,
        if s.interrupted {
            ", interrupted (SIGINT)"
        } else {
            ""
        }
    );
    println!(
        "autopilot   {}, emitting {}",
        s.autopilot.as_deref().unwrap_or("never heard"),
        if s.emit.is_empty() {
            "nothing"
        } else {
            &s.emit
        }
    );
    let f = &s.frames;
    println!(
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
    );
    let t = &s.sent;
    println!(
        "sent        {} frames: {} HEARTBEAT, {} ODOMETRY, {} VISION_POSITION_ESTIMATE, {} GPS_INPUT, {} EXTERNAL_POSITION_ESTIMATE, {} SET_GPS_GLOBAL_ORIGIN; {} dropped",
        t.frames,
        t.heartbeat,
        t.odometry,
        t.vision_position_estimate,
        t.gps_input,
        t.external_position_estimate,
        t.set_gps_global_origin,
        s.link.frames_dropped
    );
    let r = &s.link.rx;
    println!(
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
    );
    println!(
        "link        {} I/O errors, {} reconnects, {} failed connection attempts; autopilot silent {} times, GNSS lost {} times",
        s.link.io_errors,
        s.link.reconnects,
        s.link.connect_failures,
        s.silences,
        s.vehicle.gnss_lost_events
    );
    if let Some(path) = &args.summary {
        let json = serde_json::to_string_pretty(&s)?;
        terranav::io::write_atomic(path, json.as_bytes())?;
    }
    Ok(())
}
