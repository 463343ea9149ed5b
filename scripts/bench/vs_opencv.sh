#!/usr/bin/env bash
# Side-by-side benchmark of `terranav locate --frames` against OpenCV's
# matchTemplate (TM_CCOEFF_NORMED, one thread) on the same frames and the
# same checkpoints, in one run: per map a base of K = 50 checkpoints, frames
# cut north-up near them, both timed per frame; prints a markdown table per
# map (times, ratio terranav/OpenCV against its target, top-1 of each,
# terranav's accepted share), terranav with its pose search and without. Not part of scripts/test.sh (minutes).
#
# Maps: Atlanta (0.5 m/px, 116 px frames), Las Vegas (0.24 m/px, 304 px)
# and the coarse Landsat 7 scene (23.7 m/px, 73 px).
#
# Usage: scripts/bench/vs_opencv.sh [--quick] [--maps atlanta,vegas,landsat]
#                                   [--frames-per-checkpoint N] [--seed S]
#                                   [--rounds R] [--chunk C]
#   --quick   5 frames on one map (Atlanta): a smoke test of the script
#   --rounds  R rounds (default 3), each chunk by chunk: OpenCV then
#             terranav on C frames (default 10) in turn; the table gives the
#             median of every chunk's ratio and the range of the rounds'
# The work files (route, base, frames, references, CSVs) stay in
# target/bench/vs_opencv/. $TERRANAV overrides the binary (default: a
# release build of this tree).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cd "$ROOT"
if [ ! -x .venv/bin/python ]; then python3 -m venv .venv; fi
.venv/bin/pip install --quiet --disable-pip-version-check -r scripts/bench/requirements.txt
if [ -z "${TERRANAV:-}" ]; then
    cargo build --quiet --release --locked -p terranav-cli >&2
    TERRANAV="$ROOT/target/release/terranav"
fi
exec .venv/bin/python scripts/bench/vs_opencv.py --bin "$TERRANAV" \
    --out target/bench/vs_opencv "$@"
