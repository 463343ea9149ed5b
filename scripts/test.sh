#!/usr/bin/env bash
# The project's test command: formatting, lints, all tests, doc tests.
# Needs cargo and python3 (crates are fetched by cargo itself; pymavlink,
# the independent MAVLink implementation of the interop test, is installed
# from PyPI into .venv at the version pinned in scripts/interop/).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then python3 -m venv .venv; fi
.venv/bin/pip install --quiet --disable-pip-version-check -r scripts/interop/requirements.txt
# The interop test fails (does not skip) when this interpreter or its
# pymavlink is missing.
export TERRANAV_INTEROP_PYTHON="$PWD/.venv/bin/python"
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked
RUSTDOCFLAGS="-D warnings" cargo doc -p terranav -p terranav-link --no-deps --locked
