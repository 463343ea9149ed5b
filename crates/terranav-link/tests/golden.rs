//! Byte-exact MAVLink 2 frames of every message terranav emits, against
//! frames encoded by pymavlink 2.4.50 (an independent implementation):
//! `scripts/interop/golden_frames.py` wrote `tests/data/mavlink_golden.json`
//! with the fields (and what each means); here the same messages are built
//! from terranav's own quantities (local east/north/up metres, σ's, κ) by
//! the functions `terranav run` uses, and encoded by the `mavlink` crate.
//!
//! The same messages signed (MAVLink 2 signing: key, link id 3, timestamps
//! from 2024-01-01T00:00:00Z, +1 per frame) are compared with pymavlink's
//! own signing, and pymavlink's signed frames go through terranav's
//! verifying receive path: accepted with the key, refused as replays the
//! second time and as bad signatures with another key.
//!
//! To regenerate: `REGENERATE=1 TERRANAV_INTEROP_PYTHON=.venv/bin/python
//! cargo test -p terranav-link --test golden`.

use terranav_link::messages::{self, Encoder, ExternalFix, GpsInput, Pose};
use terranav_link::rx::{Receiver, SigningCheck, Trust};
use terranav_link::signing::{Clock, SecretKey, Signer, Timeline, Verifier};

const GOLDEN: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/data/mavlink_golden.json"
);

fn zero_pose() -> Pose {
    Pose {
        time_usec: 0,
        x_m: 0.0,
        y_m: 0.0,
        z_m: 0.0,
        vx_mps: 0.0,
        vy_mps: 0.0,
        vz_mps: 0.0,
        roll_rad: 0.0,
        pitch_rad: 0.0,
        yaw_rad: 0.0,
        yaw_sigma_rad: None,
        sigma_xy_m: 0.0,
        sigma_z_m: 0.0,
        sigma_v_mps: 0.0,
        sigma_vz_mps: 0.0,
        quality: 0,
        reset_counter: 0,
    }
}

/// The messages of the golden file, in its order, from terranav's terms.
fn ours() -> Vec<(&'static str, terranav_link::dialect::MavMessage)> {
    // ODOMETRY: 2.5 m east, 1.25 m south, 50 m up; moving 3 m/s east and
    // 4 m/s north; heading east (yaw π/2) measured by a terrain fix with
    // σ 0.01 rad; σ_xy 2 m, σ_z 10 m, σ_v 0.5 m/s, σ_vz 10 m/s; quality 50
    // (κ = 0.5), two resets.
    let odometry = Pose {
        time_usec: 1_000_000,
        x_m: 2.5,
        y_m: -1.25,
        z_m: 50.0,
        vx_mps: 3.0,
        vy_mps: 4.0,
        yaw_rad: std::f64::consts::FRAC_PI_2,
        yaw_sigma_rad: Some(0.01),
        sigma_xy_m: 2.0,
        sigma_z_m: 10.0,
        sigma_v_mps: 0.5,
        sigma_vz_mps: 10.0,
        quality: 50,
        reset_counter: 2,
        ..zero_pose()
    };
    // VISION_POSITION_ESTIMATE: 20 m west, 10 m north, 30 m up, the
    // autopilot's attitude (0.125, −0.0625, 1.5) rad (no heading measured),
    // σ_xy 0.5 m.
    let vision = Pose {
        time_usec: 2_500_000,
        x_m: -20.0,
        y_m: 10.0,
        z_m: 30.0,
        roll_rad: 0.125,
        pitch_rad: -0.0625,
        yaw_rad: 1.5,
        sigma_xy_m: 0.5,
        sigma_z_m: 10.0,
        quality: 80,
        reset_counter: 1,
        ..zero_pose()
    };
    // GPS_INPUT at 33.75°, −84.39°, no MSL altitude, on 2024-01-01T00:00Z.
    let gps_pose = Pose {
        time_usec: 3_000_000,
        vx_mps: 3.0,
        vy_mps: 4.0,
        sigma_xy_m: 2.0,
        sigma_v_mps: 0.5,
        quality: 50,
        ..zero_pose()
    };
    let gps = GpsInput {
        lat_deg: 33.75,
        lon_deg: -84.39,
        alt_msl_m: None,
        unix_usec: 1_704_067_200_000_000,
        satellites_visible: 10,
    };
    let fix = ExternalFix {
        target: (1, 1),
        transmission_time_s: 12.5,
        processing_time_s: 0.25,
        accuracy_m: 2.0,
        lat_deg: 33.75,
        lon_deg: -84.39,
    };
    vec![
        ("HEARTBEAT", messages::heartbeat()),
        ("ODOMETRY", messages::odometry(&odometry)),
        (
            "VISION_POSITION_ESTIMATE",
            messages::vision_position_estimate(&vision),
        ),
        ("GPS_INPUT", messages::gps_input(&gps_pose, &gps)),
        ("COMMAND_INT", messages::external_position_estimate(&fix)),
        (
            "SET_GPS_GLOBAL_ORIGIN",
            messages::set_gps_global_origin(1, 33.75, -84.39, 300.5, 0),
        ),
    ]
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(text: &str) -> Vec<u8> {
    (0..text.len() / 2)
        .map(|i| u8::from_str_radix(&text[2 * i..2 * i + 2], 16).unwrap())
        .collect()
}

fn golden() -> serde_json::Value {
    let text = std::fs::read_to_string(GOLDEN).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn verifying(key: &SecretKey, clock: u64) -> Receiver {
    Receiver::with_trust(Trust {
        signing: Some(SigningCheck {
            verifier: Verifier::new(key.clone(), Timeline::new()).with_clock(Clock::Fixed(clock)),
            require: true,
        }),
        ..Trust::default()
    })
}

#[test]
fn every_emitted_message_signed_matches_pymavlink_signing_byte_for_byte() {
    let golden = golden();
    let g = &golden["signing"];
    let key_bytes: [u8; 32] = unhex(g["key_hex"].as_str().unwrap()).try_into().unwrap();
    let key = SecretKey::new(key_bytes);
    let link_id = g["link_id"].as_u64().unwrap() as u8;
    let t0 = g["first_timestamp"].as_u64().unwrap();
    // 2024-01-01T00:00:00Z, computed here from the definition.
    assert_eq!(t0, (1_704_067_200 - 1_420_070_400) * 100_000);
    let frames = g["frames"].as_array().unwrap();
    let ours = ours();
    assert_eq!(frames.len(), ours.len());
    // terranav's clock stands still at t0: its timestamps still go +1.
    let signer = Signer::new(key.clone(), link_id, Timeline::new()).with_clock(Clock::Fixed(t0));
    let mut enc = Encoder::new(1, messages::DEFAULT_COMPONENT_ID).with_signer(signer);
    let mut unsigned = Encoder::new(1, messages::DEFAULT_COMPONENT_ID);
    let mut all_theirs = Vec::new();
    for (g, (name, msg)) in frames.iter().zip(&ours) {
        assert_eq!(g["name"], *name);
        let bytes = enc.encode(msg);
        let plain = unsigned.encode(msg);
        let theirs = unhex(g["hex"].as_str().unwrap());
        assert_eq!(
            hex(&bytes),
            hex(&theirs),
            "{name}: ours (left) vs pymavlink (right)"
        );
        // 13 bytes longer than the unsigned frame, flag 0x01 set.
        assert_eq!(bytes.len(), plain.len() + 13, "{name}");
        assert_eq!((bytes[2], plain[2]), (0x01, 0x00), "{name}");
        let ts = u64::from_le_bytes([
            bytes[bytes.len() - 12],
            bytes[bytes.len() - 11],
            bytes[bytes.len() - 10],
            bytes[bytes.len() - 9],
            bytes[bytes.len() - 8],
            bytes[bytes.len() - 7],
            0,
            0,
        ]);
        assert_eq!(ts, g["timestamp"].as_u64().unwrap(), "{name}");
        all_theirs.extend(theirs);
    }
    // pymavlink's signed frames through the verifying receive path.
    let mut rx = verifying(&key, t0);
    let mut out = Vec::new();
    rx.push_stream(&all_theirs, &mut out);
    let s = *rx.stats();
    assert_eq!(out.len(), ours.len(), "{s:?}");
    assert_eq!((s.good_signatures, s.bad_signatures), (6, 0));
    for (m, (name, msg)) in out.iter().zip(&ours) {
        assert_eq!(
            again_plain(&m.message, m.sequence),
            again_plain(msg, m.sequence),
            "{name}"
        );
    }
    // Replayed: the same frames again.
    rx.push_stream(&all_theirs, &mut out);
    assert_eq!((rx.stats().replayed, out.len()), (6, ours.len()));
    // Another key: all refused.
    let mut other = verifying(&SecretKey::new([0x5A; 32]), t0);
    other.push_stream(&all_theirs, &mut out);
    assert_eq!(other.stats().bad_signatures, 6);
    assert_eq!(out.len(), ours.len());
    // A clock more than a minute ahead of their timestamps: too old.
    let mut late = verifying(&key, t0 + 6_000_006);
    late.push_stream(&all_theirs, &mut out);
    assert_eq!(late.stats().too_old, 6);
    assert_eq!(out.len(), ours.len());
}

/// The unsigned frame of `msg` with sequence number `seq`.
fn again_plain(msg: &terranav_link::dialect::MavMessage, seq: u8) -> Vec<u8> {
    let mut e = Encoder::new(1, messages::DEFAULT_COMPONENT_ID);
    for _ in 0..seq {
        e.encode(&messages::heartbeat());
    }
    e.encode(msg)
}

#[test]
fn every_emitted_message_matches_pymavlink_byte_for_byte() {
    if std::env::var_os("REGENERATE").is_some() {
        let python = std::env::var("TERRANAV_INTEROP_PYTHON")
            .expect("REGENERATE=1 needs TERRANAV_INTEROP_PYTHON (a python with pymavlink)");
        let script = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scripts/interop/golden_frames.py"
        );
        let status = std::process::Command::new(python)
            .arg(script)
            .status()
            .expect("run the golden script");
        assert!(status.success());
    }
    let golden = golden();
    let frames = golden["frames"].as_array().unwrap();
    let ours = ours();
    assert_eq!(frames.len(), ours.len());
    let mut enc = Encoder::new(1, messages::DEFAULT_COMPONENT_ID);
    for (g, (name, msg)) in frames.iter().zip(&ours) {
        assert_eq!(g["name"], *name);
        assert_eq!(messages::message_name(msg), *name);
        let bytes = enc.encode(msg);
        assert_eq!(
            hex(&bytes),
            g["hex"].as_str().unwrap(),
            "{name}: ours (left) vs pymavlink (right)"
        );
        // And our receive path decodes pymavlink's frame back to the same
        // message (NaN fields compared through their bits via the bytes).
        let theirs: Vec<u8> = (0..g["hex"].as_str().unwrap().len() / 2)
            .map(|i| u8::from_str_radix(&g["hex"].as_str().unwrap()[2 * i..2 * i + 2], 16).unwrap())
            .collect();
        let mut rx = Receiver::new();
        let mut out = Vec::new();
        rx.push_datagram(&theirs, &mut out);
        assert_eq!(out.len(), 1, "{name}");
        assert_eq!(rx.stats().crc_errors, 0);
        let mut again = Encoder::new(1, messages::DEFAULT_COMPONENT_ID);
        for _ in 0..out[0].sequence {
            again.encode(&messages::heartbeat());
        }
        assert_eq!(again.encode(&out[0].message), bytes, "{name} round trip");
    }
}
