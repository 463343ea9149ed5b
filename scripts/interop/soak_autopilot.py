#!/usr/bin/env python3
"""Soak autopilot (not in CI): plays the autopilot for `terranav run` over
UDP on 127.0.0.1 for a long flight and checks terranav's side of the link:
no lost and no duplicated sequence numbers, CRC-valid frames, the ODOMETRY
rate per minute. The attitude follows truth.csv (the poses the frames were
cut at).

Usage: soak_autopilot.py --port P --truth truth.csv --rate-hz 50 --report R
"""
import argparse
import bisect
import csv
import json
import math
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mav  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--truth", required=True)
    ap.add_argument("--rate-hz", type=float, required=True)
    ap.add_argument("--report", required=True)
    ap.add_argument("--altitude-m", type=float, default=50.0)
    ap.add_argument("--quiet-s", type=float, default=5.0)
    args = ap.parse_args()
    rows = list(csv.DictReader(open(args.truth)))
    t_us = [int(r["t_us"]) for r in rows]
    heading = [float(r["heading_deg"]) for r in rows]

    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{args.port}", source_system=1, source_component=1, dialect="common")
    m = conn.mav
    start = time.monotonic()
    nxt = {"hb": start, "att": start, "dist": start}
    per = {"hb": 1.0, "att": 0.02, "dist": 0.05}
    last_seq = None
    lost = dup = received = bad = 0
    per_minute = {}
    last_rx = None
    while True:
        now = time.monotonic()
        if last_rx is not None and now - last_rx > args.quiet_s:
            break
        if last_rx is None and now - start > 60:
            print("FAIL: nothing from terranav in 60 s")
            sys.exit(1)
        t_flight = t_us[0] + (now - start) * 1e6
        i = min(max(bisect.bisect_right(t_us, t_flight) - 1, 0), len(rows) - 1)
        yaw = math.radians(heading[i])
        if yaw > math.pi:
            yaw -= 2 * math.pi
        boot_ms = int((now - start) * 1000) & 0xFFFFFFFF
        if now >= nxt["hb"]:
            m.heartbeat_send(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0,
                             mav.MAV_STATE_ACTIVE)
        if now >= nxt["att"]:
            m.attitude_send(boot_ms, 0.0, 0.0, yaw, 0.0, 0.0, 0.0)
        if now >= nxt["dist"]:
            m.distance_sensor_send(boot_ms, 20, 10000, int(args.altitude_m * 100),
                                   mav.MAV_DISTANCE_SENSOR_LASER, 0,
                                   mav.MAV_SENSOR_ROTATION_PITCH_270, 0)
        for k, p in per.items():
            if now >= nxt[k]:
                nxt[k] += p
        while True:
            msg = conn.recv_match(blocking=False)
            if msg is None:
                break
            last_rx = time.monotonic()
            if msg.get_type() == "BAD_DATA":
                bad += 1
                continue
            received += 1
            s = msg.get_seq()
            if last_seq is not None:
                gap = (s - last_seq) % 256
                if gap == 0:
                    dup += 1
                else:
                    lost += gap - 1
            last_seq = s
            if msg.get_type() == "ODOMETRY":
                minute = int((last_rx - start) // 60)
                per_minute[minute] = per_minute.get(minute, 0) + 1
        time.sleep(0.001)
    rates = {k: v / 60.0 for k, v in sorted(per_minute.items())}
    full = [r for k, r in rates.items() if 0 < k < max(rates)] if rates else []
    report = {"received": received, "lost": lost, "duplicated": dup, "bad_data": bad,
              "receive_errors": m.total_receive_errors,
              "odometry_hz_per_minute": rates}
    json.dump(report, open(args.report, "w"), indent=1)
    print(json.dumps(report))
    fail = lost or dup or bad or m.total_receive_errors or any(
        abs(r - args.rate_hz) > 0.2 * args.rate_hz for r in full)
    sys.exit(1 if fail else 0)


if __name__ == "__main__":
    main()
