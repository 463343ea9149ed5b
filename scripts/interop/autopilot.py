#!/usr/bin/env python3
"""pymavlink playing the autopilot for `terranav run` over UDP on 127.0.0.1.

It sends what an autopilot sends (HEARTBEAT, ATTITUDE, DISTANCE_SENSOR,
GLOBAL_POSITION_INT, GPS_RAW_INT with GNSS lost, SYS_STATUS) plus a burst of
bad input (noise, a bad CRC, an unknown message id, a truncated frame),
receives terranav's messages with pymavlink's own parser, and checks them
against the expected fixes that the Rust test computed with the library:

- message types, CRC validity (no bad data, no receive errors), sequence
  numbers without gaps or repeats;
- rates within ±20 %: HEARTBEAT 1 Hz, ODOMETRY and VISION_POSITION_ESTIMATE
  at --rate-hz, GPS_INPUT at --gps-rate-hz;
- fields: positions against the ground truth at each message's time_usec,
  quality and covariance against the fixes, the external fixes one by one,
  the global origin;
- attitude: roll and pitch the autopilot's with variance 1 rad²; the yaw
  the autopilot's with variance 1 rad², except in the messages that carry a
  terrain fix's heading (once per accepted fix whose pose search measured
  it): yaw = the autopilot's + that fix's heading correction, variance = the
  correction's σ² (ODOMETRY's quaternion and pose covariance,
  VISION_POSITION_ESTIMATE's yaw and covariance).

Trust (issue 15):
- --signing-key FILE: pymavlink's own MAVLink 2 signing (MAVLink.signing)
  signs everything this autopilot sends (link id --link-id) and verifies
  everything it receives, unsigned refused; the checks then want every
  message of terranav signed, verified by pymavlink (which also refuses a
  timestamp not newer than the last of its stream), with terranav's link id
  and timestamps strictly increasing within 5 s of this clock.
  --inject-signing-attacks adds, once each and in separate datagrams: a
  replay of an earlier genuine signed ATTITUDE, an ATTITUDE signed with
  another key, an unsigned ATTITUDE, and one signed with the key on a new
  link id but 2 minutes old (all with a wrong yaw).
- --spoof-sysid N: a second pymavlink node (its own socket, system N)
  plays an autopilot too, with ATTITUDE.yaw = --spoof-yaw-rad, from the
  start; the real autopilot only starts --spoof-lead-s later. What each
  node receives is reported separately.
- --checks none: no checks, run for --duration-s and report (for runs in
  which terranav is expected to refuse this autopilot).

Usage: autopilot.py --port P --expect expected.json --report report.json
       [--signing-key FILE [--link-id N] [--inject-signing-attacks]]
       [--spoof-sysid N --spoof-yaw-rad Y --spoof-lead-s S]
       [--checks full|none] [--duration-s S]
Exit status 0 when every check passes; the failed checks are printed.
"""
import argparse
import hashlib
import json
import math
import os
import socket
import struct
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mav  # noqa: E402


MAVLINK_EPOCH_UNIX_S = 1_420_070_400


def read_key(path):
    """64 hex digits (whitespace ignored) or 32 raw bytes."""
    raw = open(path, "rb").read()
    text = b"".join(raw.split())
    if len(text) == 64:
        return bytes.fromhex(text.decode())
    assert len(raw) == 32, f"{path}: not a key"
    return raw


def signing_timestamp(msg):
    buf = msg.get_msgbuf()
    return int.from_bytes(buf[-12:-6], "little")


class Node:
    """One pymavlink system on its own UDP socket, and what it received."""

    def __init__(self, port, system_id, key=None, link_id=1):
        self.conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=system_id, source_component=1,
            dialect="common")
        self.m = self.conn.mav
        if key is not None:
            # Sign everything sent; verify everything received, unsigned
            # refused (no allow_unsigned_callback).
            self.conn.setup_signing(key, sign_outgoing=True, link_id=link_id)
        self.got = []        # (arrival monotonic s, arrival wall s, msg)
        self.bad = 0
        self.bad_reasons = {}
        self.last_rx = None

    def poll(self):
        while True:
            msg = self.conn.recv_match(blocking=False)
            if msg is None:
                return
            self.last_rx = time.monotonic()
            if msg.get_type() == "BAD_DATA":
                self.bad += 1
                reason = str(getattr(msg, "reason", "?"))
                self.bad_reasons[reason] = self.bad_reasons.get(reason, 0) + 1
                continue
            self.got.append((self.last_rx, time.time(), msg))

    def external_fixes(self):
        return [[c.x, c.y, c.param3] for _, _, c in self.got
                if c.get_type() == "COMMAND_INT"
                and c.command == mav.MAV_CMD_EXTERNAL_POSITION_ESTIMATE]

    def report(self):
        sg = self.m.signing
        return {
            "received": len(self.got),
            "bad_data": self.bad,
            "bad_reasons": self.bad_reasons,
            "receive_errors": self.m.total_receive_errors,
            "by_type": count_types([(t, m) for t, _, m in self.got]),
            "signed_received": sum(1 for _, _, m in self.got if m.get_signed()),
            "signing": {"sig_count": sg.sig_count, "goodsig_count": sg.goodsig_count,
                        "badsig_count": sg.badsig_count, "unsigned_count": sg.unsigned_count,
                        "reject_count": sg.reject_count},
            "external_fixes": self.external_fixes(),
            # ODOMETRY whose yaw is a terrain fix's measured heading.
            "measured_headings": sum(1 for _, _, m in self.got if m.get_type() == "ODOMETRY"
                                     and m.pose_covariance[YAW_VARIANCE] != 1.0),
        }


def send_autopilot(node, now, start, next_at, exp, yaw):
    m = node.m
    boot_ms = int((now - start) * 1000)
    alt_cm = int(round(exp["altitude_m"] * 100))
    home_msl_mm = int(round(exp["home_alt_msl_m"] * 1000))
    sent_attitude = None
    if now >= next_at["hb"]:
        m.heartbeat_send(mav.MAV_TYPE_QUADROTOR, exp["autopilot"], 0, 0,
                         mav.MAV_STATE_ACTIVE)
        m.sys_status_send(mav.MAV_SYS_STATUS_SENSOR_GPS, mav.MAV_SYS_STATUS_SENSOR_GPS,
                          0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    if now >= next_at["att"]:
        msg = m.attitude_encode(boot_ms, 0.0, 0.0, yaw, 0.0, 0.0, 0.0)
        m.send(msg)
        sent_attitude = bytes(msg.get_msgbuf())
    if now >= next_at["dist"]:
        m.distance_sensor_send(boot_ms, 20, 10000, alt_cm,
                               mav.MAV_DISTANCE_SENSOR_LASER, 0,
                               mav.MAV_SENSOR_ROTATION_PITCH_270, 0)
    if now >= next_at["gpi"]:
        m.global_position_int_send(boot_ms, 0, 0, home_msl_mm + alt_cm * 10,
                                   alt_cm * 10, 0, 0, 0, 65535)
    if now >= next_at["gps"]:
        m.gps_raw_int_send(int(now * 1e6), 0, 0, 0, 0, 65535, 65535, 65535, 65535, 0)
    for k, p in PERIODS.items():
        if now >= next_at[k]:
            next_at[k] += p
    return sent_attitude


PERIODS = {"hb": 1.0, "att": 0.02, "dist": 0.05, "gpi": 0.1, "gps": 1.0}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--expect", required=True)
    ap.add_argument("--report", required=True)
    ap.add_argument("--max-s", type=float, default=90.0)
    ap.add_argument("--quiet-s", type=float, default=2.5,
                    help="stop this long after terranav's last message")
    ap.add_argument("--signing-key")
    ap.add_argument("--link-id", type=int, default=1)
    ap.add_argument("--inject-signing-attacks", action="store_true")
    ap.add_argument("--spoof-sysid", type=int)
    ap.add_argument("--spoof-yaw-rad", type=float, default=0.0)
    ap.add_argument("--spoof-lead-s", type=float, default=1.5)
    ap.add_argument("--checks", choices=["full", "none"], default="full")
    ap.add_argument("--duration-s", type=float,
                    help="run this long whatever is received (with --checks none)")
    args = ap.parse_args()
    exp = json.load(open(args.expect))
    key = read_key(args.signing_key) if args.signing_key else None

    node = Node(args.port, 1, key, args.link_id)
    spoofer = Node(args.port, args.spoof_sysid) if args.spoof_sysid else None
    lead = args.spoof_lead_s if spoofer else 0.0
    start = time.monotonic()
    next_at = {k: start + lead for k in PERIODS}
    spoof_next = {k: start for k in PERIODS}
    injected = False
    attacks = {}
    first_attitude = None
    while True:
        now = time.monotonic()
        if now - start > args.max_s:
            break
        if args.duration_s is not None:
            if now - start > args.duration_s:
                break
        else:
            heard = [n.last_rx for n in (node, spoofer) if n is not None and n.last_rx]
            if heard and now - max(heard) > args.quiet_s:
                break
        if spoofer:
            send_autopilot(spoofer, now, start, spoof_next, exp, args.spoof_yaw_rad)
        if now - start >= lead:
            sent = send_autopilot(node, now, start, next_at, exp, exp["heading_rad"])
            if first_attitude is None:
                first_attitude = sent
        if not injected and now - start > lead + 0.3:
            injected = True
            inject(node.conn)
            if args.inject_signing_attacks:
                attacks = signing_attacks(node, key, first_attitude)
        for n in (node, spoofer):
            if n is not None:
                n.poll()
        time.sleep(0.002)

    got = [(t, msg) for t, _, msg in node.got]
    failures = []
    if args.checks == "full":
        failures = check(exp, got, node.bad, node.m)
        if key is not None:
            failures += check_signed(node, exp)
    report = node.report()
    report["failures"] = failures
    report["injected"] = attacks
    if spoofer:
        report["spoofer"] = spoofer.report()
    json.dump(report, open(args.report, "w"), indent=1)
    for f in failures:
        print("FAIL:", f)
    print(f"autopilot.py: {len(got)} messages from terranav, {len(failures)} failed checks")
    sys.exit(1 if failures else 0)


def signing_attacks(node, key, genuine):
    """What a node without the key (or with an old recording) can send, once
    each, in separate datagrams; all ATTITUDE with a wrong yaw (0)."""
    sock, addr = node.conn.port, node.conn.destination_addr
    sg = node.m.signing

    def attitude(mavlink):
        return mavlink.attitude_encode(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0).pack(mavlink)

    def signer(secret, link_id, timestamp):
        s = mav.MAVLink(None, srcSystem=1, srcComponent=1)
        s.signing.secret_key = secret
        s.signing.link_id = link_id
        s.signing.timestamp = timestamp
        s.signing.sign_outgoing = True
        return s

    sock.sendto(genuine, addr)                                           # replay
    wrong = signer(hashlib.sha256(b"not the key").digest(), sg.link_id, sg.timestamp + 100)
    sock.sendto(attitude(wrong), addr)                                   # wrong key
    sock.sendto(attitude(mav.MAVLink(None, srcSystem=1, srcComponent=1)), addr)  # unsigned
    old = signer(key, (sg.link_id + 100) % 256, sg.timestamp - 120 * 100_000)
    sock.sendto(attitude(old), addr)                                     # 2 min old
    return {"replayed": 1, "bad_signature": 1, "unsigned": 1, "too_old": 1}


def check_signed(node, exp):
    """terranav's frames: all signed and verified by pymavlink, its link id,
    timestamps strictly increasing and within 5 s of this clock."""
    failures = []
    want_link = exp["signing_link_id"]
    last = None
    for _, wall, msg in node.got:
        if not msg.get_signed():
            failures.append(f"unsigned {msg.get_type()} from terranav")
            break
        if msg.get_link_id() != want_link:
            failures.append(f"link id {msg.get_link_id()}, expected {want_link}")
            break
        ts = signing_timestamp(msg)
        if last is not None and ts <= last:
            failures.append(f"timestamp {ts} after {last}")
            break
        last = ts
        lag = (wall - MAVLINK_EPOCH_UNIX_S) - ts * 1e-5
        if abs(lag) > 5.0:
            failures.append(f"timestamp {ts} is {lag:.1f} s off this clock")
            break
    sg = node.m.signing
    if sg.goodsig_count < len(node.got) or sg.badsig_count or node.bad:
        failures.append(f"signatures: {sg.goodsig_count} good, {sg.badsig_count} bad, "
                        f"{node.bad} bad frames for {len(node.got)} messages")
    return failures


def inject(conn):
    """Bad input, in separate datagrams: noise, a bad CRC, an unknown id,
    a truncated frame."""
    sock = conn.port
    addr = conn.destination_addr
    sock.sendto(bytes(range(0x20, 0x80)), addr)                  # noise
    good = mav.MAVLink_heartbeat_message(6, 3, 0, 0, 4, 3).pack(mav.MAVLink(None, 1, 1))
    corrupt = bytearray(good)
    corrupt[-1] ^= 0xFF
    sock.sendto(bytes(corrupt), addr)                            # bad CRC
    unknown = bytes([0xFD, 3, 0, 0, 0, 1, 1, 0xEF, 0xCD, 0xAB, 1, 2, 3, 0x55, 0xAA])
    sock.sendto(unknown, addr)                                   # unknown id
    sock.sendto(bytes(good[:-4]), addr)                          # truncated


def count_types(got):
    out = {}
    for _, msg in got:
        out[msg.get_type()] = out.get(msg.get_type(), 0) + 1
    return out


def rate_ok(name, times, want_hz, failures, tol=0.2):
    if len(times) < 3:
        failures.append(f"{name}: only {len(times)} messages")
        return
    hz = (len(times) - 1) / (times[-1] - times[0])
    if abs(hz - want_hz) > tol * want_hz:
        failures.append(f"{name}: {hz:.2f} Hz, expected {want_hz} Hz ± {tol:.0%}")


YAW_VARIANCE = 20  # index of the yaw variance in the 21-element upper triangle
ROLL_VARIANCE, PITCH_VARIANCE = 15, 18


def quaternion_yaw(q):
    """Yaw of a (w, x, y, z) quaternion (ZYX, NED to body FRD), rad."""
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def wrap_pi(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def yaw_ok(yaw, cov, exp, fixes):
    """None when the yaw and its variance are the autopilot's (1 rad²) or
    a fix's measured heading; else what is wrong. Returns (error, measured)."""
    if cov[ROLL_VARIANCE] != 1.0 or cov[PITCH_VARIANCE] != 1.0:
        return f"roll/pitch variance {cov[ROLL_VARIANCE]}, {cov[PITCH_VARIANCE]} (want 1 rad²)", False
    v = cov[YAW_VARIANCE]
    if v == 1.0:
        if abs(wrap_pi(yaw - exp["heading_rad"])) > 1e-5:
            return f"yaw {yaw} with variance 1 rad² is not the autopilot's {exp['heading_rad']}", False
        return None, False
    for f in fixes:
        s = f["heading_sigma_rad"]
        if s is None:
            continue
        if (abs(v - s * s) <= 1e-5 * s * s
                and abs(wrap_pi(yaw - exp["heading_rad"] - f["heading_correction_rad"])) < 1e-5):
            return None, True
    return (f"yaw {yaw} with variance {v} is no fix's heading (autopilot's "
            f"{exp['heading_rad']} + correction)"), False


def check(exp, got, bad, m):
    failures = []
    types = count_types(got)
    for name in exp["expect_types"]:
        if types.get(name, 0) == 0:
            failures.append(f"no {name} received")
    if bad or m.total_receive_errors:
        failures.append(f"{bad} bad frames, {m.total_receive_errors} receive errors")
    # Sequence numbers of terranav's frames: consecutive modulo 256.
    seqs = [msg.get_seq() for _, msg in got]
    for a, b in zip(seqs, seqs[1:]):
        if (b - a) % 256 != 1:
            failures.append(f"sequence {a} followed by {b}")
            break
    src = {(msg.get_srcSystem(), msg.get_srcComponent()) for _, msg in got}
    if src != {(exp["system_id"], exp["component_id"])}:
        failures.append(f"senders {src}")

    by = lambda name: [(t, msg) for t, msg in got if msg.get_type() == name]  # noqa: E731
    rate_ok("HEARTBEAT", [t for t, _ in by("HEARTBEAT")], 1.0, failures)
    rate_ok("ODOMETRY", [t for t, _ in by("ODOMETRY")], exp["rate_hz"], failures)
    rate_ok("GPS_INPUT", [t for t, _ in by("GPS_INPUT")], exp["gps_rate_hz"], failures)
    vision = by("VISION_POSITION_ESTIMATE")
    if exp["expect_vision_rate"]:
        rate_ok("VISION_POSITION_ESTIMATE", [t for t, _ in vision], exp["rate_hz"], failures)

    fixes = exp["fixes"]
    qualities = {f["quality"] for f in fixes}
    min_var = min(f["sigma_m"] for f in fixes) ** 2
    tr = exp["truth"]

    def truth(t_usec):
        dt = (t_usec - tr["t0_us"]) * 1e-6
        return tr["x0_m"] + tr["vx_mps"] * dt, tr["y0_m"] + tr["vy_mps"] * dt

    tol = exp["position_tolerance_m"]
    last_reset = 0
    n_good = 0
    n_measured = 0
    for _, o in by("ODOMETRY"):
        if o.frame_id != mav.MAV_FRAME_LOCAL_FRD or o.child_frame_id != mav.MAV_FRAME_BODY_FRD:
            failures.append(f"ODOMETRY frames {o.frame_id}/{o.child_frame_id}")
            break
        if o.estimator_type != mav.MAV_ESTIMATOR_TYPE_VISION:
            failures.append(f"ODOMETRY estimator_type {o.estimator_type}")
            break
        if o.quality != -1 and o.quality not in qualities:
            failures.append(f"ODOMETRY quality {o.quality} is no fix's ({sorted(qualities)})")
            break
        if o.reset_counter < last_reset:
            failures.append("ODOMETRY reset_counter decreased")
        last_reset = o.reset_counter
        c = o.pose_covariance
        if not (c[0] == c[6] and c[0] >= min_var * (1 - 1e-6) and c[11] > 0):
            failures.append(f"ODOMETRY covariance {c[0]}, {c[6]}, {c[11]} (σ_min² = {min_var})")
            break
        why, measured = yaw_ok(quaternion_yaw(o.q), c, exp, fixes)
        if why:
            failures.append(f"ODOMETRY at t = {o.time_usec} µs: {why}")
            break
        n_measured += measured
        if o.quality > 0:
            n_good += 1
            east, north = truth(o.time_usec)
            err = math.hypot(o.x - north, o.y - east)
            # The error must lie within the reported 3σ (+ tol for the
            # fix's own error): the covariance is honest.
            bound = 3.0 * math.sqrt(c[0]) + tol
            if err > bound:
                failures.append(
                    f"ODOMETRY at t = {o.time_usec} µs: ({o.y:.2f} E, {o.x:.2f} N), "
                    f"truth ({east:.2f}, {north:.2f}): {err:.2f} m > 3σ + {tol} = {bound:.2f} m")
                break
            if abs(o.z + exp["altitude_m"]) > 1e-3:
                failures.append(f"ODOMETRY z {o.z}")
                break
    if n_good == 0:
        failures.append("no ODOMETRY with quality > 0")
    # Each measured heading once: at most one ODOMETRY per fix carrying it.
    n_headings = sum(1 for f in fixes if f["heading_sigma_rad"] is not None)
    if n_headings and not 1 <= n_measured <= n_headings:
        failures.append(f"{n_measured} ODOMETRY carry a measured heading for {n_headings} fixes")
    odo = by("ODOMETRY")
    if odo and odo[-1][1].quality != fixes[-1]["quality"]:
        failures.append(
            f"last ODOMETRY quality {odo[-1][1].quality}, last fix {fixes[-1]['quality']}")

    for _, v in vision:
        east, north = truth(v.usec)
        if math.hypot(v.x - north, v.y - east) > 3.0 * math.sqrt(v.covariance[0]) + tol:
            failures.append(f"VISION_POSITION_ESTIMATE at {v.usec}: ({v.y}, {v.x}) vs ({east}, {north})")
            break
        if not (v.covariance[0] >= min_var * (1 - 1e-6)):
            failures.append(f"VISION_POSITION_ESTIMATE covariance {v.covariance[0]}")
            break
        why, _ = yaw_ok(v.yaw, v.covariance, exp, fixes)
        if why:
            failures.append(f"VISION_POSITION_ESTIMATE at {v.usec}: {why}")
            break

    lat0, lon0 = exp["truth_lat_lon_t0"]
    lat1, lon1 = exp["truth_lat_lon_t1"]
    span = exp["truth_t1_us"] - tr["t0_us"]
    deg_per_m = 1.0 / 111_000.0 / math.cos(math.radians(lat0))
    for _, g in by("GPS_INPUT"):
        if g.fix_type != mav.GPS_FIX_TYPE_3D_FIX:
            continue
        w = (g.time_usec - tr["t0_us"]) / span
        lat, lon = lat0 + w * (lat1 - lat0), lon0 + w * (lon1 - lon0)
        deg_tol = (3.0 * g.horiz_accuracy + tol) * deg_per_m
        if abs(g.lat * 1e-7 - lat) > deg_tol or abs(g.lon * 1e-7 - lon) > deg_tol:
            failures.append(f"GPS_INPUT at {g.time_usec}: {g.lat}, {g.lon} vs {lat}, {lon}")
            break
        if g.satellites_visible != 10 or not (g.horiz_accuracy ** 2 >= min_var * (1 - 1e-5)):
            failures.append(f"GPS_INPUT satellites {g.satellites_visible}, accuracy {g.horiz_accuracy}")
            break
        vtol = 3.0 * g.speed_accuracy + 1.0
        if abs(g.ve - tr["vx_mps"]) > vtol or abs(g.vn - tr["vy_mps"]) > vtol:
            failures.append(f"GPS_INPUT velocity ({g.ve}, {g.vn})")
            break
        if g.ignore_flags & mav.GPS_INPUT_IGNORE_FLAG_ALT:
            failures.append("GPS_INPUT ignores the altitude although GLOBAL_POSITION_INT gave it")
            break

    ext = [c for _, c in by("COMMAND_INT") if c.command == mav.MAV_CMD_EXTERNAL_POSITION_ESTIMATE]
    if len(ext) != len(fixes):
        failures.append(f"{len(ext)} external position estimates for {len(fixes)} accepted fixes")
    for c, f in zip(ext, fixes):
        if abs(c.x - f["lat_e7"]) > 1 or abs(c.y - f["lon_e7"]) > 1:
            failures.append(f"external fix {c.x}, {c.y} vs {f['lat_e7']}, {f['lon_e7']}")
            break
        if abs(c.param3 - f["sigma_m"]) > 1e-4 * f["sigma_m"] or c.frame != mav.MAV_FRAME_GLOBAL:
            failures.append(f"external fix accuracy {c.param3} vs {f['sigma_m']}")
            break
        if not (0.0 <= c.param2 < 10.0) or not math.isnan(c.z):
            failures.append(f"external fix processing time {c.param2}, z {c.z}")
            break

    origin = by("SET_GPS_GLOBAL_ORIGIN")
    if origin:
        o = origin[0][1]
        if (abs(o.latitude - exp["origin_lat_e7"]) > 1 or abs(o.longitude - exp["origin_lon_e7"]) > 1
                or o.altitude != home_alt_mm(exp)):
            failures.append(f"origin {o.latitude}, {o.longitude}, {o.altitude}")
    return failures


def home_alt_mm(exp):
    return int(round(exp["home_alt_msl_m"] * 1000))


if __name__ == "__main__":
    main()
