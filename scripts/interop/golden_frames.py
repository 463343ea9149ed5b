#!/usr/bin/env python3
"""Golden MAVLink 2 frames of every message terranav emits, encoded by
pymavlink (an implementation independent of the Rust `mavlink` crate).

Writes crates/terranav-link/tests/data/mavlink_golden.json: for each message
its name, the sequence number, the fields (with what each means in
terranav's terms) and the frame as hex; then, under "signing", the same
messages signed by pymavlink's own MAVLink 2 signing (MAVLink.signing:
a fixed 32-byte key, link id 3, first timestamp 2024-01-01T00:00:00Z in
10 µs units since 2015-01-01, +1 per frame), each checked back by
pymavlink's parser with the key (and refused by one with another key).
crates/terranav-link/tests/golden.rs builds the same messages from
terranav's quantities and compares the bytes.

    .venv/bin/python scripts/interop/golden_frames.py
"""
import hashlib
import json
import math
import os
import sys

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mav  # noqa: E402

NAN = float("nan")
SYSTEM, COMPONENT = 1, 197
OUT = os.path.join(
    os.path.dirname(os.path.abspath(__file__)),
    "..", "..", "crates", "terranav-link", "tests", "data", "mavlink_golden.json",
)


def covariance(diagonal):
    """Row-major upper triangle of a 6x6 matrix with this diagonal."""
    c = [0.0] * 21
    for i, v in enumerate(diagonal):
        c[i * 6 - i * (i - 1) // 2 if i else 0] = v
    return c


def jsonable(v):
    if isinstance(v, float) and math.isnan(v):
        return "NaN"
    if isinstance(v, list):
        return [jsonable(x) for x in v]
    return v


CASES = [
    (
        "HEARTBEAT",
        mav.MAVLink_heartbeat_message,
        [
            ("type", mav.MAV_TYPE_ONBOARD_CONTROLLER, "an onboard controller, not an autopilot"),
            ("autopilot", mav.MAV_AUTOPILOT_INVALID, "no autopilot of its own"),
            ("base_mode", 0, ""),
            ("custom_mode", 0, ""),
            ("system_status", mav.MAV_STATE_ACTIVE, ""),
            ("mavlink_version", 3, ""),
        ],
    ),
    (
        "ODOMETRY",
        mav.MAVLink_odometry_message,
        [
            ("time_usec", 1_000_000, "t = 1 s in the frames' time base"),
            ("frame_id", mav.MAV_FRAME_LOCAL_FRD, "north-aligned local frame"),
            ("child_frame_id", mav.MAV_FRAME_BODY_FRD, "velocity in the body frame"),
            ("x", -1.25, "north = local y_m = -1.25"),
            ("y", 2.5, "east = local x_m = 2.5"),
            ("z", -50.0, "down = -(altitude 50 m)"),
            ("q", [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)],
             "roll = pitch = 0 (the autopilot's), yaw = pi/2: heading east, as measured "
             "by a terrain fix (the autopilot's yaw + the fix's heading correction)"),
            ("vx", 3.0, "forward = east velocity 3 m/s at yaw pi/2"),
            ("vy", -4.0, "right = -(north velocity 4 m/s) at yaw pi/2"),
            ("vz", 0.0, "down velocity"),
            ("rollspeed", NAN, "unknown"),
            ("pitchspeed", NAN, "unknown"),
            ("yawspeed", NAN, "unknown"),
            ("pose_covariance", covariance([4.0, 4.0, 100.0, 1.0, 1.0, 0.01 * 0.01]),
             "σ_xy = 2 m, σ_z = 10 m, roll and pitch 1 rad² (not a measurement), "
             "yaw σ = 0.01 rad (the fix's heading correction)"),
            ("velocity_covariance", covariance([0.25, 0.25, 100.0, NAN, NAN, NAN]),
             "σ_v = 0.5 m/s, σ_vz = 10 m/s, rates unknown"),
            ("reset_counter", 2, "two jumps so far"),
            ("estimator_type", mav.MAV_ESTIMATOR_TYPE_VISION, "extension field"),
            ("quality", 50, "κ = 0.5 (extension field)"),
        ],
    ),
    (
        "VISION_POSITION_ESTIMATE",
        mav.MAVLink_vision_position_estimate_message,
        [
            ("usec", 2_500_000, "t = 2.5 s"),
            ("x", 10.0, "north = local y_m"),
            ("y", -20.0, "east = local x_m"),
            ("z", -30.0, "down = -(altitude 30 m)"),
            ("roll", 0.125, "the autopilot's roll, rad"),
            ("pitch", -0.0625, "the autopilot's pitch, rad"),
            ("yaw", 1.5, "the autopilot's yaw = heading, rad"),
            ("covariance", covariance([0.25, 0.25, 100.0, 1.0, 1.0, 1.0]),
             "σ_xy = 0.5 m, σ_z = 10 m, attitude 1 rad²: the autopilot's, no heading "
             "measured (extension field)"),
            ("reset_counter", 1, "extension field"),
        ],
    ),
    (
        "GPS_INPUT",
        mav.MAVLink_gps_input_message,
        [
            ("time_usec", 3_000_000, "t = 3 s"),
            ("gps_id", 0, ""),
            ("ignore_flags",
             mav.GPS_INPUT_IGNORE_FLAG_ALT | mav.GPS_INPUT_IGNORE_FLAG_VDOP
             | mav.GPS_INPUT_IGNORE_FLAG_VEL_VERT | mav.GPS_INPUT_IGNORE_FLAG_VERTICAL_ACCURACY,
             "no MSL altitude known; no vertical terms"),
            ("time_week_ms", 86_418_000, "2024-01-01T00:00:00Z = GPS week 2295 + 86418 s"),
            ("time_week", 2295, ""),
            ("fix_type", mav.GPS_FIX_TYPE_3D_FIX, "quality > 0"),
            ("lat", 337_500_000, "33.75°"),
            ("lon", -843_900_000, "-84.39°"),
            ("alt", 0.0, "ignored"),
            ("hdop", 1.0, "nominal; the accuracies carry the uncertainty"),
            ("vdop", 0.0, "ignored"),
            ("vn", 4.0, "north velocity, m/s"),
            ("ve", 3.0, "east velocity, m/s"),
            ("vd", 0.0, "ignored"),
            ("speed_accuracy", 0.5, "σ_v"),
            ("horiz_accuracy", 2.0, "σ_xy"),
            ("vert_accuracy", 0.0, "ignored"),
            ("satellites_visible", 10, "what ArduPilot's EKF checks want"),
            ("yaw", 0, "not available (extension field)"),
        ],
    ),
    (
        "COMMAND_INT",
        mav.MAVLink_command_int_message,
        [
            ("target_system", 1, "the autopilot"),
            ("target_component", 1, ""),
            ("frame", mav.MAV_FRAME_GLOBAL, "WGS-84, altitude MSL"),
            ("command", mav.MAV_CMD_EXTERNAL_POSITION_ESTIMATE, "43003"),
            ("current", 0, ""),
            ("autocontinue", 0, ""),
            ("param1", 12.5, "transmission time, s"),
            ("param2", 0.25, "processing time (capture to send), s"),
            ("param3", 2.0, "accuracy σ_xy, m"),
            ("param4", NAN, "unused"),
            ("x", 337_500_000, "latitude 33.75°"),
            ("y", -843_900_000, "longitude -84.39°"),
            ("z", NAN, "altitude not estimated"),
        ],
    ),
    (
        "SET_GPS_GLOBAL_ORIGIN",
        mav.MAVLink_set_gps_global_origin_message,
        [
            ("target_system", 1, ""),
            ("latitude", 337_500_000, "the local origin (map centre): 33.75°"),
            ("longitude", -843_900_000, "-84.39°"),
            ("altitude", 300_500, "home 300.5 m MSL, mm"),
            ("time_usec", 0, "extension field"),
        ],
    ),
]


# Signing: a fixed key (SHA-256 of a phrase, as the MAVLink guide suggests
# for passphrases), a non-zero link id, and the first timestamp.
SIGNING_KEY = hashlib.sha256(b"terranav golden frames").digest()
SIGNING_LINK_ID = 3
# 2024-01-01T00:00:00Z in 10 us units since 2015-01-01T00:00:00Z.
SIGNING_T0 = (1_704_067_200 - 1_420_070_400) * 100_000


def frames(sign):
    link = mav.MAVLink(None, srcSystem=SYSTEM, srcComponent=COMPONENT)
    if sign:
        link.signing.secret_key = SIGNING_KEY
        link.signing.link_id = SIGNING_LINK_ID
        link.signing.timestamp = SIGNING_T0
        link.signing.sign_outgoing = True
    out = []
    for seq, (name, cls, fields) in enumerate(CASES):
        kwargs = {k: v for k, v, _ in fields}
        msg = cls(**kwargs)
        link.seq = seq
        frame = msg.pack(link)
        # Decode it back with pymavlink's own parser: CRC and fields (and
        # with signing, the signature, link id and timestamp).
        check = mav.MAVLink(None)
        if sign:
            check.signing.secret_key = SIGNING_KEY
            check.signing.timestamp = SIGNING_T0
        parsed = check.decode(bytearray(frame))
        assert parsed.get_type() == name, parsed
        entry = {
            "name": name,
            "id": msg.id,
            "sequence": seq,
            "system_id": SYSTEM,
            "component_id": COMPONENT,
            "fields": [{"name": k, "value": jsonable(v), "meaning": c} for k, v, c in fields],
            "hex": frame.hex(),
        }
        if sign:
            assert parsed.get_signed() and parsed.get_link_id() == SIGNING_LINK_ID
            assert frame[2] & 0x01 and frame[-13] == SIGNING_LINK_ID
            timestamp = int.from_bytes(frame[-12:-6], "little")
            assert timestamp == SIGNING_T0 + seq, timestamp
            other = mav.MAVLink(None)
            other.signing.secret_key = hashlib.sha256(b"another key").digest()
            try:
                other.decode(bytearray(frame))
                raise AssertionError("a wrong key verified")
            except mav.MAVError:
                pass
            entry = {"name": name, "sequence": seq, "timestamp": timestamp,
                     "hex": frame.hex()}
        out.append(entry)
    return out


def main():
    out = frames(sign=False)
    signed = frames(sign=True)
    with open(OUT, "w") as f:
        json.dump({"generator": "pymavlink " + __import__("pymavlink").__version__,
                   "frames": out,
                   "signing": {
                       "key_hex": SIGNING_KEY.hex(),
                       "link_id": SIGNING_LINK_ID,
                       "first_timestamp": SIGNING_T0,
                       "meaning": "the frames above, signed by pymavlink (MAVLink.signing) "
                                  "with this key and link id; timestamps +1 per frame",
                       "frames": signed,
                   }}, f, indent=1)
        f.write("\n")
    print(f"wrote {len(out)} frames and {len(signed)} signed frames to "
          f"{os.path.normpath(OUT)}", file=sys.stderr)


if __name__ == "__main__":
    main()
