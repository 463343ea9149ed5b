#!/usr/bin/env bash
# Soak test of `terranav run` (not part of CI): DURATION_S (default 600 s)
# of simulated flight over loopback UDP at RATE_HZ (default 50 Hz), frames
# every 0.5 s cut from the Atlanta orthophoto along the lawnmower route at
# 5 m/s; pymavlink plays the autopilot. Checks: no lost and no duplicated
# sequence numbers on terranav's side, every frame CRC-valid, the ODOMETRY
# rate of every full minute within ±20 %. Reports terranav's resident memory
# (VmRSS) and peak (VmHWM) 30 s after the start and at the end.
#
#   scripts/soak_mavlink.sh            # ~10 min after the release build
#   DURATION_S=60 scripts/soak_mavlink.sh
set -euo pipefail
cd "$(dirname "$0")/.."
DURATION_S=${DURATION_S:-600}
RATE_HZ=${RATE_HZ:-50}
WORK=${WORK:-$(mktemp -d /tmp/terranav-soak-XXXXXX)}
MAP=data/aerial/spacenet_atlanta_pan_0.5m.tif
ROUTE=data/routes/atlanta_lawnmower.csv

if [ ! -x .venv/bin/python ]; then python3 -m venv .venv; fi
.venv/bin/pip install --quiet --disable-pip-version-check -r scripts/interop/requirements.txt
cargo build --release --locked -p terranav-cli
cargo build --release --locked -p terranav-link --example cut_frames
BIN=target/release/terranav

"$BIN" base build --map "$MAP" --route "$ROUTE" --spacing-m 30 --altitude-m 50 \
  --frame-px 116x116 --out "$WORK/atl.tnav" >/dev/null
target/release/examples/cut_frames "$MAP" "$ROUTE" "$WORK/frames" 5 0.5 "$DURATION_S" 50 60 116 116

PORT=$(python3 -c 'import socket; s=socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
"$BIN" run --base "$WORK/atl.tnav" --mavlink "udpin:127.0.0.1:$PORT" --frames "$WORK/frames" \
  --map "$MAP" --emit odometry,vision,gps-input,external-fix --rate-hz "$RATE_HZ" \
  --summary "$WORK/summary.json" >"$WORK/run.out" 2>"$WORK/run.err" &
RUN=$!
.venv/bin/python scripts/interop/soak_autopilot.py --port "$PORT" --truth "$WORK/frames/truth.csv" \
  --rate-hz "$RATE_HZ" --report "$WORK/report.json" >"$WORK/autopilot.out" 2>&1 &
AP=$!

mem() { grep -E 'VmRSS|VmHWM' "/proc/$RUN/status" | tr -s ' \t' ' ' | tr '\n' ' '; }
sleep 30
START_MEM=$(mem)
LAST_MEM=$START_MEM
while kill -0 "$RUN" 2>/dev/null; do
  LAST_MEM=$(mem 2>/dev/null || echo "$LAST_MEM")
  sleep 5
done
wait "$RUN"; RUN_RC=$?
AP_RC=0; wait "$AP" || AP_RC=$?
echo "memory 30 s after start: $START_MEM"
echo "memory at the end:       $LAST_MEM"
cat "$WORK/run.out"
echo "autopilot side: $(cat "$WORK/autopilot.out")"
echo "work files in $WORK"
[ "$RUN_RC" = 0 ] && [ "$AP_RC" = 0 ]
