//! The frame → fix → autopilot loop of `terranav run`.
//!
//! The main thread ticks at the configured rate: it drains the link's
//! messages into the [`Vehicle`] state, sends HEARTBEAT at 1 Hz, hands each
//! frame whose time has come to the localisation thread together with the
//! attitude and altitude of that moment, takes the fixes back, and streams
//! the estimate of the [`EstimateSource`] (dead-reckoned between fixes) in
//! the messages chosen by [`Emit`].
//!
//! # Time base
//! Frames are named by their capture time in µs (`<time_us>.png`). Playback
//! starts when the vehicle is ready (fresh attitude and altitude); from then
//! terranav's clock runs in the frames' time base, t = t₀ + (now − start),
//! and every `time_usec` it sends is in that base. So a recorded sequence
//! replays at its own pace and an estimate can be compared with the ground
//! truth of the recording at its `time_usec`.
//!
//! # Trust
//! The link's receiver believes only the autopilot pinned by
//! [`BridgeConfig::autopilot`] (else the first one heard, with a warning)
//! and, with [`BridgeConfig::signing`], verifies every signed message and
//! signs everything sent ([`crate::signing`], [`crate::source`]). What it
//! refuses never reaches the [`Vehicle`]: it is counted in
//! [`crate::RxStats`] and the first of each kind is logged.
//!
//! # Quality and covariance (DESIGN.md §9)
//! An accepted fix with reliability κ (eq. 7's margin) has
//! `quality = clamp(round(100 κ), 1, 100)` and σ = `fix_sigma_px` base
//! pixels / max(κ, 0.01); σ then grows with the extrapolation (see
//! [`crate::ConstantVelocity`]). A rejected fix (κ below the threshold, or
//! no candidate in the gate) changes nothing: the estimate keeps being
//! dead-reckoned. A failed frame (unreadable, flat terrain, no attitude)
//! sets `quality = −1` until the next accepted fix, as does an estimate
//! older than `max_age_s`: ODOMETRY then carries −1, GPS_INPUT reports no
//! fix and VISION_POSITION_ESTIMATE (which has no quality field) is not
//! sent. `reset_counter` is incremented when an accepted fix lies farther
//! than max(`jump_m`, 3σ) from the prediction.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use terranav::io::base::ReferenceBase;
use terranav::io::map::Map;
use terranav::localization::{Localizer, LocalizerOptions, Recognizer, SearchOptions};
use terranav::{Error, Result, ViewGeometry};

use crate::address::Address;
pub use crate::emit::Emit;
use crate::estimate::{EstimateSource, FixSample};
pub use crate::frames::{FrameFile, list_frames};
use crate::link::Link;
use crate::messages::{self, Encoder, ExternalFix, GpsInput, Pose};
use crate::rx::{Notice, Receiver, SigningCheck, Trust};
use crate::signing::{SecretKey, Signer, Timeline, Verifier};
use crate::source::{Event, Pin, SourcePolicy};
pub use crate::summary::{FrameCounts, SentCounts, Summary, TrustSummary};
use crate::summary::{describe, trust_summary};
use crate::vehicle::Vehicle;

/// The configuration of the loop.
#[derive(Clone, Debug)]
pub struct BridgeConfig {
    /// Stream rate of ODOMETRY / VISION_POSITION_ESTIMATE, Hz.
    pub rate_hz: f64,
    /// GPS_INPUT rate, Hz (at most the stream rate).
    pub gps_rate_hz: f64,
    /// Messages sent; `None` = the default of the autopilot heard.
    pub emit: Option<Emit>,
    /// terranav's system id (the vehicle's, as for any onboard component).
    pub system_id: u8,
    /// terranav's component id.
    pub component_id: u8,
    /// Reliability threshold κ of an accepted fix.
    pub min_reliability: f64,
    /// Uncertainty of the autopilot's heading and altitude that the
    /// recognition searches over (docs/design.md §10).
    pub pose: terranav::localization::PoseUncertainty,
    /// σ of an accepted fix with κ = 1, in base pixels.
    pub fix_sigma_px: f64,
    /// An estimate older than this has quality −1, seconds.
    pub max_age_s: f64,
    /// Smallest jump that increments `reset_counter`, metres.
    pub jump_m: f64,
    /// Satellites reported in GPS_INPUT.
    pub satellites: u8,
    /// How long to keep streaming after the last frame's fix, seconds.
    pub linger_s: f64,
    /// Silence of the autopilot after which it is reported lost, seconds.
    pub silence_s: f64,
    /// MAVLink 2 signing (`--signing-key`); `None` = nothing signed or
    /// verified.
    pub signing: Option<SigningOptions>,
    /// The autopilot believed (`--autopilot-sysid`); `None` = the first
    /// autopilot heard, with a warning.
    pub autopilot: Option<Pin>,
}

/// MAVLink 2 signing of a run (see [`crate::signing`]).
#[derive(Clone, Debug)]
pub struct SigningOptions {
    /// The secret key.
    pub key: SecretKey,
    /// The link id stamped on what terranav sends.
    pub link_id: u8,
    /// Ignore unsigned messages (`--require-signing`); wrongly signed,
    /// replayed and too old ones are ignored in any case.
    pub require: bool,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        BridgeConfig {
            rate_hz: 30.0,
            gps_rate_hz: 5.0,
            emit: None,
            system_id: 1,
            component_id: messages::DEFAULT_COMPONENT_ID,
            min_reliability: terranav::localization::DEFAULT_MIN_RELIABILITY,
            pose: terranav::localization::PoseUncertainty::default(),
            fix_sigma_px: 1.0,
            max_age_s: 5.0,
            jump_m: 5.0,
            satellites: 10,
            linger_s: 1.0,
            silence_s: 3.0,
            signing: None,
            autopilot: None,
        }
    }
}

impl BridgeConfig {
    /// Checks the numbers.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(name, v, "must be positive and finite"))
            }
        };
        positive("rate-hz", self.rate_hz)?;
        if self.rate_hz > 1000.0 {
            return Err(Error::invalid("rate-hz", self.rate_hz, "at most 1000 Hz"));
        }
        positive("gps-rate-hz", self.gps_rate_hz)?;
        positive("fix-sigma-px", self.fix_sigma_px)?;
        positive("max-age-s", self.max_age_s)?;
        positive("jump-m", self.jump_m)?;
        positive("silence-s", self.silence_s)?;
        if !(self.linger_s.is_finite() && self.linger_s >= 0.0) {
            return Err(Error::invalid("linger-s", self.linger_s, "must be ≥ 0"));
        }
        if let Some(p) = self.autopilot {
            if p.system_id == 0 {
                return Err(Error::invalid(
                    "autopilot-sysid",
                    0,
                    "0 is the broadcast id, not a system",
                ));
            }
            if p.component_id == Some(0) {
                return Err(Error::invalid(
                    "autopilot-compid",
                    0,
                    "0 is the broadcast id, not a component",
                ));
            }
        }
        if !(self.min_reliability.is_finite() && (0.0..1.0).contains(&self.min_reliability)) {
            return Err(Error::invalid(
                "min-reliability",
                self.min_reliability,
                "must be within 0..1",
            ));
        }
        Ok(())
    }
}

/// ODOMETRY quality of an accepted fix of reliability κ.
pub fn quality_from_reliability(kappa: f64) -> i8 {
    (100.0 * kappa).round().clamp(1.0, 100.0) as i8
}

/// σ (metres, per axis) of an accepted fix of reliability κ on a base of
/// `gsd_m` metres per pixel.
pub fn sigma_from_reliability(kappa: f64, gsd_m: f64, fix_sigma_px: f64) -> f64 {
    fix_sigma_px * gsd_m / kappa.max(0.01)
}

/// One frame for the localisation thread.
struct Job {
    index: usize,
    time_s: f64,
    path: PathBuf,
    view: Option<ViewGeometry>,
    dispatched: Instant,
}

enum Outcome {
    Accepted { x_m: f64, y_m: f64, kappa: f64 },
    Rejected,
    Failed(String),
}

struct Done {
    index: usize,
    time_s: f64,
    dispatched: Instant,
    outcome: Outcome,
}

fn localize(localizer: &mut Localizer, job: &Job) -> Outcome {
    let Some(view) = job.view else {
        return Outcome::Failed("no fresh attitude and altitude".into());
    };
    let frame = match terranav::io::frame::read_gray(&job.path) {
        Ok(f) => f,
        Err(e) => return Outcome::Failed(e.to_string()),
    };
    let q = match localizer.recognizer().query(&frame, &view) {
        Ok(q) => q,
        Err(e) => return Outcome::Failed(e.to_string()),
    };
    match localizer.step(&q) {
        Ok((fix, _)) if fix.accepted => Outcome::Accepted {
            x_m: fix.x_m,
            y_m: fix.y_m,
            kappa: fix.reliability,
        },
        Ok(_) | Err(_) => Outcome::Rejected,
    }
}

/// Prints a line on stderr (the library's one place that does; the bridge is
/// a long-running process whose log is its progress).
fn log(text: &str) {
    eprintln!("terranav run: {text}");
}

/// Runs the bridge over a directory of frames until the last frame's fix
/// has been streamed for `linger_s`, or `stop` is set (SIGINT).
///
/// `map`, when georeferenced, gives the lat/lon of GPS_INPUT, of the
/// external fixes and of SET_GPS_GLOBAL_ORIGIN (the local origin); without
/// one those messages are not sent.
///
/// # Errors
/// Those of [`Link::open_with`], [`list_frames`], [`Recognizer::new`] and
/// [`BridgeConfig::validate`]. Nothing that arrives over the link or from a
/// frame is an error: it is counted in the [`Summary`].
pub fn run(
    config: &BridgeConfig,
    address: &Address,
    base: ReferenceBase,
    map: Option<Map>,
    frames_dir: &Path,
    estimator: &mut dyn EstimateSource,
    stop: Arc<AtomicBool>,
) -> Result<Summary> {
    config.validate()?;
    let frames = list_frames(frames_dir)?;
    let map = map.filter(|m| m.lat_lon_from_local(0.0, 0.0).is_ok());
    let gsd_m = base.params.gsd_m();
    let hfov_deg = base.params.hfov_deg;
    let recognizer = Recognizer::new(
        base,
        SearchOptions {
            min_reliability: config.min_reliability,
            pose: config.pose,
            ..SearchOptions::default()
        },
    )?;
    let mut localizer = Localizer::new(recognizer, LocalizerOptions::default());
    let timeline = Timeline::new();
    let trust = Trust {
        signing: config.signing.as_ref().map(|o| SigningCheck {
            verifier: Verifier::new(o.key.clone(), Arc::clone(&timeline)),
            require: o.require,
        }),
        source: config
            .autopilot
            .map_or(SourcePolicy::FirstAutopilot, SourcePolicy::Pinned),
    };
    let link = Link::open_with(address, Receiver::with_trust(trust))?;
    log(&format!(
        "{} frames from {}, link {address}",
        frames.len(),
        frames_dir.display()
    ));
    let trust = trust_summary(config);
    log(&format!(
        "signing {}{}; autopilot believed: {}",
        trust.signing,
        trust
            .link_id
            .map_or(String::new(), |l| format!(" (link id {l})")),
        trust.autopilot
    ));

    let (job_tx, job_rx) = mpsc::channel::<Job>();
    let (done_tx, done_rx) = mpsc::channel::<Done>();
    let worker = std::thread::Builder::new()
        .name("localisation".into())
        .spawn(move || {
            for job in job_rx {
                let outcome = localize(&mut localizer, &job);
                let done = Done {
                    index: job.index,
                    time_s: job.time_s,
                    dispatched: job.dispatched,
                    outcome,
                };
                if done_tx.send(done).is_err() {
                    break;
                }
            }
        })
        .map_err(|source| Error::Io {
            path: frames_dir.to_path_buf(),
            source,
        })?;

    let started = Instant::now();
    let mut s = Summary {
        address: address.to_string(),
        trust,
        ..Summary::default()
    };
    s.frames.total = frames.len() as u64;
    let mut enc = Encoder::new(config.system_id, config.component_id);
    if let Some(o) = &config.signing {
        enc = enc.with_signer(Signer::new(o.key.clone(), o.link_id, timeline));
    }
    let mut vehicle = Vehicle::default();
    let mut emit = config.emit;
    let period = Duration::from_secs_f64(1.0 / config.rate_hz);
    let gps_period = Duration::from_secs_f64(1.0 / config.gps_rate_hz.min(config.rate_hz));
    let t0_s = frames[0].time_us as f64 * 1e-6;
    let mut playback: Option<Instant> = None;
    let mut next_frame = 0usize;
    let mut in_flight = 0usize;
    let mut last_done: Option<Instant> = None;
    let mut next_heartbeat = started;
    let mut next_gps = started;
    let mut origin_sent = false;
    let mut failed = false;
    let mut last_quality: i8 = -1;
    let mut reset_counter: u8 = 0;
    let mut silent = false;
    let mut waiting_note = started + Duration::from_secs(5);
    let mut tick: u32 = 0;
    let mut latency_sum_ms = 0.0;

    let mut send = |msg: &mavlink::dialects::common::MavMessage, link: &Link| {
        link.send(enc.encode(msg));
    };

    loop {
        let now = Instant::now();
        if stop.load(Ordering::SeqCst) {
            s.interrupted = true;
            break;
        }
        let gnss_before = vehicle.gnss_ok;
        for m in link.drain() {
            vehicle.update(&m, now);
        }
        for n in link.notices() {
            if let Notice::Source(Event::Following(from, _)) = n {
                s.trust.followed = Some(from.to_string());
            }
            log(&describe(n, config.autopilot));
        }
        if vehicle.gnss_ok != gnss_before {
            match vehicle.gnss_ok {
                Some(false) => log("the autopilot reports GNSS lost"),
                Some(true) if gnss_before.is_some() => log("the autopilot reports GNSS back"),
                _ => {}
            }
        }
        let heard = vehicle.last_heard;
        if let Some(t) = heard {
            let quiet = now.duration_since(t).as_secs_f64() > config.silence_s;
            if quiet && !silent {
                silent = true;
                s.silences += 1;
                log(&format!(
                    "the autopilot has been silent for {:.1} s",
                    config.silence_s
                ));
            } else if !quiet && silent {
                silent = false;
                log("the autopilot is heard again");
            }
        }
        if now >= next_heartbeat {
            send(&messages::heartbeat(), &link);
            s.sent.heartbeat += 1;
            next_heartbeat += Duration::from_secs(1);
        }
        if let Some(ap) = vehicle.autopilot {
            if s.autopilot.is_none() {
                s.autopilot = Some(format!("{:?}", ap.kind));
                log(&format!(
                    "autopilot {:?}, system {} component {}",
                    ap.kind, ap.system_id, ap.component_id
                ));
            }
            if emit.is_none() {
                let e = Emit::for_autopilot(ap.kind);
                log(&format!(
                    "emitting {} (the default for {:?})",
                    e.names(),
                    ap.kind
                ));
                emit = Some(e);
            }
            // The origin's altitude is home's (GLOBAL_POSITION_INT alt −
            // relative_alt); without it after 3 s, 0 m.
            let home_known =
                vehicle.home_alt_msl_m.is_some() || now.duration_since(started).as_secs_f64() > 3.0;
            if !origin_sent
                && home_known
                && let Some(m) = &map
            {
                if let Ok((lat, lon)) = m.lat_lon_from_local(0.0, 0.0) {
                    let alt = vehicle.home_alt_msl_m.unwrap_or(0.0);
                    let msg = messages::set_gps_global_origin(ap.system_id, lat, lon, alt, 0);
                    send(&msg, &link);
                    s.sent.set_gps_global_origin += 1;
                }
                origin_sent = true;
            }
        }
        if playback.is_none() {
            if vehicle.ready(now) {
                playback = Some(now);
                log("attitude and altitude received: playing the frames");
            } else if now >= waiting_note {
                log("waiting for ATTITUDE and altitude (DISTANCE_SENSOR or GLOBAL_POSITION_INT)");
                waiting_note = now + Duration::from_secs(5);
            }
        }
        let t_now_s = playback.map(|p| t0_s + now.duration_since(p).as_secs_f64());
        if let Some(t) = t_now_s {
            while next_frame < frames.len() && frames[next_frame].time_us as f64 * 1e-6 <= t {
                let f = &frames[next_frame];
                let view = match (vehicle.attitude_rad(now), vehicle.altitude_m(now)) {
                    (Some((roll, pitch, yaw)), Some((alt, _))) => Some(ViewGeometry {
                        heading_deg: yaw.to_degrees().rem_euclid(360.0),
                        altitude_m: alt,
                        hfov_deg,
                        roll_deg: roll.to_degrees(),
                        pitch_deg: pitch.to_degrees(),
                    }),
                    _ => None,
                };
                if view.is_none() {
                    s.frames.without_attitude += 1;
                }
                let job = Job {
                    index: next_frame,
                    time_s: f.time_us as f64 * 1e-6,
                    path: f.path.clone(),
                    view,
                    dispatched: now,
                };
                if job_tx.send(job).is_ok() {
                    in_flight += 1;
                }
                next_frame += 1;
            }
        }
        for d in done_rx.try_iter() {
            in_flight = in_flight.saturating_sub(1);
            s.frames.processed += 1;
            let latency_ms = now.duration_since(d.dispatched).as_secs_f64() * 1e3;
            latency_sum_ms += latency_ms;
            s.frames.latency_ms_max = s.frames.latency_ms_max.max(latency_ms);
            last_done = Some(now);
            match d.outcome {
                Outcome::Accepted { x_m, y_m, kappa } => {
                    s.frames.accepted += 1;
                    let sigma_m = sigma_from_reliability(kappa, gsd_m, config.fix_sigma_px);
                    if let Some(prior) = estimator.estimate(d.time_s) {
                        let jump = (x_m - prior.x_m).hypot(y_m - prior.y_m);
                        if jump > config.jump_m.max(3.0 * prior.sigma_m) {
                            reset_counter = reset_counter.wrapping_add(1);
                            s.frames.resets += 1;
                            log(&format!(
                                "frame {}: fix {jump:.1} m from the prediction: reset {reset_counter}",
                                d.index
                            ));
                        }
                    }
                    estimator.fix(&FixSample {
                        t_s: d.time_s,
                        x_m,
                        y_m,
                        sigma_m,
                    });
                    failed = false;
                    last_quality = quality_from_reliability(kappa);
                    if emit.is_some_and(|e| e.external_fix)
                        && let (Some(m), Some(ap)) = (&map, vehicle.autopilot)
                        && let Ok((lat, lon)) = m.lat_lon_from_local(x_m, y_m)
                    {
                        let msg = messages::external_position_estimate(&ExternalFix {
                            target: (ap.system_id, ap.component_id),
                            transmission_time_s: t_now_s.unwrap_or(d.time_s),
                            processing_time_s: now.duration_since(d.dispatched).as_secs_f64(),
                            accuracy_m: sigma_m,
                            lat_deg: lat,
                            lon_deg: lon,
                        });
                        send(&msg, &link);
                        s.sent.external_position_estimate += 1;
                    }
                }
                Outcome::Rejected => s.frames.rejected += 1,
                Outcome::Failed(why) => {
                    s.frames.failed += 1;
                    failed = true;
                    log(&format!(
                        "frame {} ({}): {why}",
                        d.index,
                        frames[d.index].path.display()
                    ));
                }
            }
        }
        if let (Some(e), Some(t)) = (emit, t_now_s)
            && let Some(est) = estimator.estimate(t)
        {
            let (roll, pitch, yaw) = vehicle.attitude_rad(now).unwrap_or((0.0, 0.0, 0.0));
            let quality = if failed || est.age_s > config.max_age_s {
                -1
            } else {
                last_quality
            };
            let pose = Pose {
                time_usec: (t * 1e6).round() as u64,
                x_m: est.x_m,
                y_m: est.y_m,
                z_m: vehicle.altitude_m(now).map_or(0.0, |(h, _)| h),
                vx_mps: est.vx_mps,
                vy_mps: est.vy_mps,
                vz_mps: 0.0,
                roll_rad: roll,
                pitch_rad: pitch,
                yaw_rad: yaw,
                sigma_xy_m: est.sigma_m,
                sigma_z_m: 10.0,
                sigma_v_mps: est.sigma_v_mps,
                sigma_vz_mps: 10.0,
                quality,
                reset_counter,
            };
            if e.odometry {
                send(&messages::odometry(&pose), &link);
                s.sent.odometry += 1;
            }
            if e.vision && quality > 0 {
                send(&messages::vision_position_estimate(&pose), &link);
                s.sent.vision_position_estimate += 1;
            }
            if e.gps_input
                && now >= next_gps
                && let Some(m) = &map
                && let Ok((lat, lon)) = m.lat_lon_from_local(est.x_m, est.y_m)
            {
                let unix_usec = SystemTime::now()
                    .duration_since(UNIX_EPOCH)
                    .map_or(0, |d| d.as_micros() as u64);
                let g = GpsInput {
                    lat_deg: lat,
                    lon_deg: lon,
                    alt_msl_m: vehicle.alt_msl_m,
                    unix_usec,
                    satellites_visible: config.satellites,
                };
                send(&messages::gps_input(&pose, &g), &link);
                s.sent.gps_input += 1;
                next_gps = now.max(next_gps) + gps_period;
                if next_gps < now {
                    next_gps = now + gps_period;
                }
            }
        }
        let finished = next_frame == frames.len()
            && in_flight == 0
            && last_done.is_some_and(|t| now.duration_since(t).as_secs_f64() >= config.linger_s);
        if finished {
            break;
        }
        tick = tick.wrapping_add(1);
        let next = started + period * tick;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else if now - next > period * 10 {
            // Far behind (a stalled machine): restart the schedule.
            tick = (now.duration_since(started).as_secs_f64() / period.as_secs_f64()) as u32;
        }
    }
    drop(job_tx);
    if s.frames.processed > 0 {
        s.frames.latency_ms_mean = latency_sum_ms / s.frames.processed as f64;
    }
    s.sent.frames = enc.frames();
    s.emit = emit.map(|e| e.names()).unwrap_or_default();
    s.vehicle = vehicle.counts;
    s.link = link.close();
    let _ = worker.join();
    s.duration_s = started.elapsed().as_secs_f64();
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quality_and_sigma_follow_the_reliability() {
        assert_eq!(quality_from_reliability(0.0), 1);
        assert_eq!(quality_from_reliability(0.104), 10);
        assert_eq!(quality_from_reliability(0.5), 50);
        assert_eq!(quality_from_reliability(1.7), 100);
        assert!((sigma_from_reliability(0.5, 0.5, 1.0) - 1.0).abs() < 1e-12);
        assert!((sigma_from_reliability(0.0, 0.5, 1.0) - 50.0).abs() < 1e-9);
    }

    #[test]
    fn configurations_are_validated_by_name() {
        assert!(BridgeConfig::default().validate().is_ok());
        for (c, field) in [
            (
                BridgeConfig {
                    rate_hz: 0.0,
                    ..BridgeConfig::default()
                },
                "rate-hz",
            ),
            (
                BridgeConfig {
                    rate_hz: f64::NAN,
                    ..BridgeConfig::default()
                },
                "rate-hz",
            ),
            (
                BridgeConfig {
                    linger_s: -1.0,
                    ..BridgeConfig::default()
                },
                "linger-s",
            ),
            (
                BridgeConfig {
                    min_reliability: 1.0,
                    ..BridgeConfig::default()
                },
                "min-reliability",
            ),
            (
                BridgeConfig {
                    autopilot: Some(Pin {
                        system_id: 0,
                        component_id: None,
                    }),
                    ..BridgeConfig::default()
                },
                "autopilot-sysid",
            ),
            (
                BridgeConfig {
                    autopilot: Some(Pin {
                        system_id: 1,
                        component_id: Some(0),
                    }),
                    ..BridgeConfig::default()
                },
                "autopilot-compid",
            ),
        ] {
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(field), "{e}");
        }
    }
}
