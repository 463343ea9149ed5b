#!/usr/bin/env bash
# The project's test command: formatting, lints, all tests, doc tests.
# Needs only cargo (crates are fetched by cargo itself).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked
RUSTDOCFLAGS="-D warnings" cargo doc -p terranav --no-deps --locked
