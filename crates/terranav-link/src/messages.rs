//! The messages terranav sends, built from its own quantities, and the
//! encoder that frames them as MAVLink 2 with a running sequence number.
//!
//! Local frame conversion: terranav's local frame is x east, y north, z up
//! (DESIGN.md §8); MAVLink's local frames are north-east-down, so
//! `x_ned = y`, `y_ned = x`, `z_ned = −z`. Heading (degrees clockwise from
//! north) is the NED yaw. The `LOCAL_FRD` frame of ODOMETRY is the NED
//! frame here, since the terrain fix is north-aligned (its forward axis is
//! north).

#[allow(deprecated)]
use mavlink::dialects::common::{
    COMMAND_INT_DATA, GPS_INPUT_DATA, GpsFixType, GpsInputIgnoreFlags, HEARTBEAT_DATA,
    MavAutopilot, MavCmd, MavEstimatorType, MavFrame, MavMessage, MavModeFlag, MavState, MavType,
    ODOMETRY_DATA, SET_GPS_GLOBAL_ORIGIN_DATA, VISION_POSITION_ESTIMATE_DATA,
};
use mavlink::{MavHeader, Message};

use crate::signing::{IFLAG_SIGNED, Signer};

/// Component id terranav uses by default: MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY.
pub const DEFAULT_COMPONENT_ID: u8 = 197;

/// Variance given to the attitude terms of the pose covariance that
/// terranav does not measure, rad²: roll and pitch always, yaw when no
/// terrain fix has measured it ([`Pose::yaw_sigma_rad`]). Those angles are
/// the autopilot's own, so they must not be fused as a measurement.
pub const ATTITUDE_VARIANCE_RAD2: f32 = 1.0;

/// Frames messages as MAVLink 2 from one system/component with a sequence
/// number that increases by one per frame (wrapping at 256), signed when it
/// has a [`Signer`].
#[derive(Clone, Debug)]
pub struct Encoder {
    system_id: u8,
    component_id: u8,
    sequence: u8,
    frames: u64,
    signer: Option<Signer>,
}

impl Encoder {
    /// An encoder for system `system_id`, component `component_id`, whose
    /// first frame has sequence number 0.
    pub fn new(system_id: u8, component_id: u8) -> Self {
        Encoder {
            system_id,
            component_id,
            sequence: 0,
            frames: 0,
            signer: None,
        }
    }

    /// The same encoder signing every frame with `signer`: incompatibility
    /// flag 0x01, the CRC over the flagged header, and the 13-byte
    /// signature block (see [`crate::signing`]).
    pub fn with_signer(mut self, signer: Signer) -> Self {
        self.signer = Some(signer);
        self
    }

    /// `true` when frames are signed.
    pub fn signs(&self) -> bool {
        self.signer.is_some()
    }

    /// The MAVLink 2 frame of `message` (trailing zero bytes of the payload
    /// truncated, as the spec asks), with the next sequence number, signed
    /// with the next timestamp when the encoder has a signer.
    pub fn encode(&mut self, message: &MavMessage) -> Vec<u8> {
        let header = MavHeader {
            system_id: u32::from(self.system_id),
            component_id: self.component_id,
            sequence: self.sequence,
        };
        let mut out = Vec::with_capacity(280);
        // Writing into a Vec cannot fail.
        let _ = mavlink::write_v2_msg(&mut out, header, message);
        if let Some(signer) = &self.signer {
            out[2] |= IFLAG_SIGNED;
            let crc_at = out.len() - 2;
            let extra = MavMessage::extra_crc(message.message_id());
            let crc = mavlink::calculate_crc(&out[1..crc_at], extra);
            out[crc_at..].copy_from_slice(&crc.to_le_bytes());
            signer.sign(&mut out);
        }
        self.sequence = self.sequence.wrapping_add(1);
        self.frames += 1;
        out
    }

    /// Frames encoded so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The sequence number of the next frame.
    pub fn next_sequence(&self) -> u8 {
        self.sequence
    }
}

/// Name of a message as the MAVLink XML spells it (`ODOMETRY`, …).
pub fn message_name(message: &MavMessage) -> &'static str {
    message.message_name()
}

/// The pose terranav streams: position, velocity and their uncertainty in
/// the local frame (x east, y north, z up; metres, m/s), the autopilot's own
/// roll and pitch, its yaw (corrected by a terrain fix's heading correction
/// when [`Pose::yaw_sigma_rad`] is set), and the quality of the terrain fix
/// behind it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Time of the estimate, µs (see [`crate::bridge`] for the time base).
    pub time_usec: u64,
    /// East, metres.
    pub x_m: f64,
    /// North, metres.
    pub y_m: f64,
    /// Up, metres (the altitude above ground the autopilot reported).
    pub z_m: f64,
    /// East velocity, m/s.
    pub vx_mps: f64,
    /// North velocity, m/s.
    pub vy_mps: f64,
    /// Up velocity, m/s.
    pub vz_mps: f64,
    /// Roll, rad (the autopilot's).
    pub roll_rad: f64,
    /// Pitch, rad (the autopilot's).
    pub pitch_rad: f64,
    /// Yaw = heading, rad clockwise from north: the autopilot's, or with
    /// [`Pose::yaw_sigma_rad`] the autopilot's plus a terrain fix's heading
    /// correction (docs/design.md §10).
    pub yaw_rad: f64,
    /// 1σ of a yaw measured by a terrain fix, rad; `None`: the yaw is the
    /// autopilot's own and gets [`ATTITUDE_VARIANCE_RAD2`].
    pub yaw_sigma_rad: Option<f64>,
    /// 1σ of the horizontal position, metres (per axis).
    pub sigma_xy_m: f64,
    /// 1σ of the vertical position, metres.
    pub sigma_z_m: f64,
    /// 1σ of the horizontal velocity, m/s (per axis).
    pub sigma_v_mps: f64,
    /// 1σ of the vertical velocity, m/s.
    pub sigma_vz_mps: f64,
    /// ODOMETRY quality: −1 failed, 1 (worst) … 100 (best).
    pub quality: i8,
    /// Incremented when the estimate jumps.
    pub reset_counter: u8,
}

/// Index of a diagonal element (i, i) in a row-major upper triangle of a
/// 6×6 matrix (the MAVLink covariance layout, 21 elements).
pub const fn upper_triangle_diagonal(i: usize) -> usize {
    // Row r starts at r·6 − r(r−1)/2.
    i * 6 - i * (i.saturating_sub(1)) / 2
}

fn covariance(diagonal: [f32; 6]) -> [f32; 21] {
    let mut c = [0.0f32; 21];
    for (i, v) in diagonal.iter().enumerate() {
        c[upper_triangle_diagonal(i)] = *v;
    }
    c
}

/// Pose covariance (x, y, z, roll, pitch, yaw), NED order: roll and pitch
/// [`ATTITUDE_VARIANCE_RAD2`], yaw σ² when measured.
fn pose_covariance(p: &Pose) -> [f32; 21] {
    let xy = (p.sigma_xy_m * p.sigma_xy_m) as f32;
    let z = (p.sigma_z_m * p.sigma_z_m) as f32;
    let a = ATTITUDE_VARIANCE_RAD2;
    let yaw = p.yaw_sigma_rad.map_or(a, |s| (s * s) as f32);
    covariance([xy, xy, z, a, a, yaw])
}

/// Index of the yaw variance in the pose covariance.
pub const YAW_VARIANCE_INDEX: usize = upper_triangle_diagonal(5);

/// Quaternion (w, x, y, z) of roll, pitch, yaw (ZYX, NED to body FRD).
pub fn quaternion(roll: f64, pitch: f64, yaw: f64) -> [f32; 4] {
    let (sr, cr) = (roll / 2.0).sin_cos();
    let (sp, cp) = (pitch / 2.0).sin_cos();
    let (sy, cy) = (yaw / 2.0).sin_cos();
    [
        (cr * cp * cy + sr * sp * sy) as f32,
        (sr * cp * cy - cr * sp * sy) as f32,
        (cr * sp * cy + sr * cp * sy) as f32,
        (cr * cp * sy - sr * sp * cy) as f32,
    ]
}

/// ODOMETRY (#331): position in `LOCAL_FRD` (north-aligned, so NED
/// numbers), velocity in `BODY_FRD` (the NED velocity rotated by the yaw),
/// angular rates unknown (NaN), covariances from the σ's, `quality` and
/// `reset_counter` (MAVLink 2 extension fields), estimator type VISION.
pub fn odometry(p: &Pose) -> MavMessage {
    // `0.0 − v`, not `−v`: a zero stays +0.0 on the wire.
    let (vn, ve, vd) = (p.vy_mps, p.vx_mps, 0.0 - p.vz_mps);
    let (s, c) = p.yaw_rad.sin_cos();
    let v_forward = vn * c + ve * s;
    let v_right = -vn * s + ve * c;
    let v = (p.sigma_v_mps * p.sigma_v_mps) as f32;
    let vz = (p.sigma_vz_mps * p.sigma_vz_mps) as f32;
    MavMessage::ODOMETRY(ODOMETRY_DATA {
        time_usec: p.time_usec,
        x: p.y_m as f32,
        y: p.x_m as f32,
        z: (0.0 - p.z_m) as f32,
        q: quaternion(p.roll_rad, p.pitch_rad, p.yaw_rad),
        vx: v_forward as f32,
        vy: v_right as f32,
        vz: vd as f32,
        rollspeed: f32::NAN,
        pitchspeed: f32::NAN,
        yawspeed: f32::NAN,
        pose_covariance: pose_covariance(p),
        velocity_covariance: covariance([v, v, vz, f32::NAN, f32::NAN, f32::NAN]),
        frame_id: MavFrame::MAV_FRAME_LOCAL_FRD,
        child_frame_id: MavFrame::MAV_FRAME_BODY_FRD,
        reset_counter: p.reset_counter,
        estimator_type: MavEstimatorType::MAV_ESTIMATOR_TYPE_VISION,
        quality: p.quality,
    })
}

/// VISION_POSITION_ESTIMATE (#102): NED position, the autopilot's roll and
/// pitch, the yaw of the [`Pose`], the pose covariance and `reset_counter`
/// (extension fields). It has no quality field, so it is not sent while the
/// quality is −1.
pub fn vision_position_estimate(p: &Pose) -> MavMessage {
    MavMessage::VISION_POSITION_ESTIMATE(VISION_POSITION_ESTIMATE_DATA {
        usec: p.time_usec,
        x: p.y_m as f32,
        y: p.x_m as f32,
        z: (0.0 - p.z_m) as f32,
        roll: p.roll_rad as f32,
        pitch: p.pitch_rad as f32,
        yaw: p.yaw_rad as f32,
        covariance: pose_covariance(p),
        reset_counter: p.reset_counter,
    })
}

/// Seconds from the UNIX epoch to the GPS epoch (1980-01-06).
const GPS_EPOCH_UNIX_S: u64 = 315_964_800;
/// GPS − UTC, seconds (leap seconds since 1980, unchanged since 2017).
pub const GPS_LEAP_SECONDS: u64 = 18;

/// GPS week and milliseconds into the week of a UNIX time in µs.
pub fn gps_week(unix_usec: u64) -> (u16, u32) {
    let gps_ms =
        (unix_usec / 1000).saturating_sub(GPS_EPOCH_UNIX_S * 1000) + GPS_LEAP_SECONDS * 1000;
    let week_ms = 7 * 24 * 3600 * 1000;
    ((gps_ms / week_ms) as u16, (gps_ms % week_ms) as u32)
}

/// What GPS_INPUT needs beyond the pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GpsInput {
    /// Latitude, degrees (WGS-84).
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Altitude above mean sea level, metres, if the autopilot reported one.
    pub alt_msl_m: Option<f64>,
    /// UNIX time of the estimate, µs (for the GPS week and time of week).
    pub unix_usec: u64,
    /// Satellites reported (ArduPilot's EKF wants ≥ 6 before it uses a GPS).
    pub satellites_visible: u8,
}

/// GPS_INPUT (#232) for ArduPilot's MAVLink GPS driver (GPS_TYPE = 14):
/// position, NED velocity, accuracies from the σ's, HDOP 1 (the accuracy
/// fields carry the real uncertainty); VDOP, vertical velocity and vertical
/// accuracy ignored, altitude ignored when unknown; fix type 3D, or NO_FIX
/// while the quality is −1.
pub fn gps_input(p: &Pose, g: &GpsInput) -> MavMessage {
    let mut ignore = GpsInputIgnoreFlags::GPS_INPUT_IGNORE_FLAG_VDOP
        | GpsInputIgnoreFlags::GPS_INPUT_IGNORE_FLAG_VEL_VERT
        | GpsInputIgnoreFlags::GPS_INPUT_IGNORE_FLAG_VERTICAL_ACCURACY;
    if g.alt_msl_m.is_none() {
        ignore |= GpsInputIgnoreFlags::GPS_INPUT_IGNORE_FLAG_ALT;
    }
    let (week, week_ms) = gps_week(g.unix_usec);
    MavMessage::GPS_INPUT(GPS_INPUT_DATA {
        time_usec: p.time_usec,
        time_week_ms: week_ms,
        lat: deg_e7(g.lat_deg),
        lon: deg_e7(g.lon_deg),
        alt: g.alt_msl_m.unwrap_or(0.0) as f32,
        hdop: 1.0,
        vdop: 0.0,
        vn: p.vy_mps as f32,
        ve: p.vx_mps as f32,
        vd: 0.0,
        speed_accuracy: p.sigma_v_mps as f32,
        horiz_accuracy: p.sigma_xy_m as f32,
        vert_accuracy: 0.0,
        ignore_flags: ignore,
        time_week: week,
        gps_id: 0,
        fix_type: if p.quality > 0 {
            GpsFixType::GPS_FIX_TYPE_3D_FIX
        } else {
            GpsFixType::GPS_FIX_TYPE_NO_FIX
        },
        satellites_visible: if p.quality > 0 {
            g.satellites_visible
        } else {
            0
        },
        yaw: 0,
    })
}

/// Degrees → degrees × 10⁷, rounded.
pub fn deg_e7(deg: f64) -> i32 {
    (deg * 1e7).round() as i32
}

/// One sparse terrain fix for MAV_CMD_EXTERNAL_POSITION_ESTIMATE.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExternalFix {
    /// System and component the command is for.
    pub target: (u8, u8),
    /// Time the command is sent, seconds in terranav's time base (wrapped
    /// at 10 h so an f32 keeps ~1 ms).
    pub transmission_time_s: f64,
    /// Time from the frame's capture to sending, seconds.
    pub processing_time_s: f64,
    /// 1σ horizontal accuracy, metres.
    pub accuracy_m: f64,
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
}

/// Wrap period of the transmission time, seconds (10 h, as the command's
/// definition suggests).
pub const TRANSMISSION_WRAP_S: f64 = 36_000.0;

/// MAV_CMD_EXTERNAL_POSITION_ESTIMATE (43003) as COMMAND_INT, frame GLOBAL:
/// param1 transmission time (s), param2 processing time (s), param3
/// accuracy (m), param4 unused (NaN), x/y latitude/longitude (degE7), z
/// altitude NaN (not estimated; the autopilot keeps its own).
pub fn external_position_estimate(f: &ExternalFix) -> MavMessage {
    MavMessage::COMMAND_INT(COMMAND_INT_DATA {
        param1: f.transmission_time_s.rem_euclid(TRANSMISSION_WRAP_S) as f32,
        param2: f.processing_time_s as f32,
        param3: f.accuracy_m as f32,
        param4: f32::NAN,
        x: deg_e7(f.lat_deg),
        y: deg_e7(f.lon_deg),
        z: f32::NAN,
        command: MavCmd::MAV_CMD_EXTERNAL_POSITION_ESTIMATE,
        target_system: f.target.0,
        target_component: f.target.1,
        frame: MavFrame::MAV_FRAME_GLOBAL,
        current: 0,
        autocontinue: 0,
    })
}

/// SET_GPS_GLOBAL_ORIGIN (#48): the WGS-84 position of the local origin
/// (latitude, longitude in degrees, altitude MSL in metres) for
/// `target_system`. Deprecated in the MAVLink spec since 2025-04 in favour
/// of MAV_CMD_DO_SET_GLOBAL_ORIGIN, but it is what PX4 and ArduPilot
/// releases in the field handle.
#[allow(deprecated)]
pub fn set_gps_global_origin(
    target_system: u8,
    lat_deg: f64,
    lon_deg: f64,
    alt_msl_m: f64,
    time_usec: u64,
) -> MavMessage {
    MavMessage::SET_GPS_GLOBAL_ORIGIN(SET_GPS_GLOBAL_ORIGIN_DATA {
        latitude: deg_e7(lat_deg),
        longitude: deg_e7(lon_deg),
        altitude: (alt_msl_m * 1000.0).round() as i32,
        target_system,
        time_usec,
    })
}

/// HEARTBEAT (#0) of an onboard controller that is not an autopilot, state
/// ACTIVE, MAVLink version 3.
pub fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_diagonal_indices_of_the_upper_triangle() {
        let got: Vec<usize> = (0..6).map(upper_triangle_diagonal).collect();
        assert_eq!(got, [0, 6, 11, 15, 18, 20]);
    }

    #[test]
    fn gps_week_of_a_known_date() {
        // 2024-01-01T00:00:00Z: GPS week 2295, 86418 s into the week
        // (Monday 00:00:18 GPS).
        let (week, ms) = gps_week(1_704_067_200 * 1_000_000);
        assert_eq!((week, ms), (2295, 86_418_000));
    }

    #[test]
    fn the_quaternion_of_a_pure_yaw() {
        let q = quaternion(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let h = std::f32::consts::FRAC_1_SQRT_2;
        for (a, b) in q.iter().zip([h, 0.0, 0.0, h]) {
            assert!((a - b).abs() < 1e-6);
        }
    }

    #[test]
    fn odometry_is_ned_with_the_velocity_in_the_body_frame() {
        let p = Pose {
            time_usec: 0,
            x_m: 3.0,
            y_m: 4.0,
            z_m: 50.0,
            vx_mps: 2.0,
            vy_mps: 0.0,
            vz_mps: 0.0,
            roll_rad: 0.0,
            pitch_rad: 0.0,
            yaw_rad: std::f64::consts::FRAC_PI_2,
            yaw_sigma_rad: None,
            sigma_xy_m: 1.0,
            sigma_z_m: 10.0,
            sigma_v_mps: 1.0,
            sigma_vz_mps: 10.0,
            quality: 50,
            reset_counter: 0,
        };
        let MavMessage::ODOMETRY(o) = odometry(&p) else {
            panic!("not ODOMETRY")
        };
        assert_eq!((o.x, o.y, o.z), (4.0, 3.0, -50.0));
        // Flying east at heading 90°: all of it is forward.
        assert!(
            (o.vx - 2.0).abs() < 1e-6 && o.vy.abs() < 1e-6,
            "{} {}",
            o.vx,
            o.vy
        );
        assert_eq!(o.pose_covariance[0], 1.0);
        assert_eq!(o.pose_covariance[11], 100.0);
        // The attitude is the autopilot's: not a measurement.
        for i in [15, 18, 20] {
            assert_eq!(o.pose_covariance[i], ATTITUDE_VARIANCE_RAD2);
        }
        // A yaw measured by a terrain fix carries its variance; roll and
        // pitch stay the autopilot's.
        let measured = Pose {
            yaw_sigma_rad: Some(0.01),
            ..p
        };
        let MavMessage::ODOMETRY(o) = odometry(&measured) else {
            panic!("not ODOMETRY")
        };
        assert_eq!(YAW_VARIANCE_INDEX, 20);
        assert!((o.pose_covariance[20] - 1e-4).abs() < 1e-9);
        assert_eq!(o.pose_covariance[15], ATTITUDE_VARIANCE_RAD2);
        assert_eq!(o.pose_covariance[18], ATTITUDE_VARIANCE_RAD2);
        let MavMessage::VISION_POSITION_ESTIMATE(v) = vision_position_estimate(&measured) else {
            panic!("not VISION_POSITION_ESTIMATE")
        };
        assert!((v.covariance[20] - 1e-4).abs() < 1e-9);
        assert_eq!(v.yaw, std::f32::consts::FRAC_PI_2);
    }

    #[test]
    fn the_encoder_numbers_its_frames() {
        let mut e = Encoder::new(1, DEFAULT_COMPONENT_ID);
        for i in 0..300u32 {
            let f = e.encode(&heartbeat());
            assert_eq!(f[4], (i % 256) as u8);
            assert_eq!(f[5], 1);
            assert_eq!(f[6], DEFAULT_COMPONENT_ID);
        }
        assert_eq!(e.frames(), 300);
    }
}
