#!/usr/bin/env bash
# The project's test command (README quickstart, .ci/run): rustfmt and
# clippy with warnings as errors; Rust unit, integration, property, flood,
# soak and random-flight (explore) tests; the book's links and examples;
# the client tests that fly the
# real service binary with pymavlink and MAVSDK-Python over UDP, and the
# dashboard in headless Chromium (installed from Debian if missing); the Docker
# image built offline and flown (docker/test.sh, where an engine answers); then a
# bounded coverage-guided fuzz run of every decoder (FLQR_FUZZ_SECONDS per
# target, default 30; 0 leaves it out of a quick local run).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${FLQR_VENV:-.venv}"
# the dashboard's browser tests drive Debian's headless Chromium
# and MAVProxy's signing test drives MAVProxy in tmux
if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null || ! command -v tmux >/dev/null; then
  echo "installing chromium, chromium-driver and tmux (Debian) for the browser and MAVProxy tests"
  SUDO=""
  [ "$(id -u)" = 0 ] || SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get install -y --no-install-recommends chromium chromium-driver tmux >/dev/null \
    || { $SUDO apt-get update >/dev/null && $SUDO apt-get install -y --no-install-recommends chromium chromium-driver tmux >/dev/null; }
fi
if ! "$VENV/bin/python" -c "import pymavlink, mavsdk, pytest, selenium, ray, yaml, pyulog, MAVProxy" 2>/dev/null; then
  echo "setting up $VENV with the client libraries (tests/python/requirements.txt)"
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install --quiet --disable-pip-version-check -r tests/python/requirements.txt
fi
# the house: formatted, no compiler or clippy warning
cargo fmt --check
cargo clippy --release --locked --all-targets -- -D warnings
cargo test --release --locked
cargo build --release --locked --bin fuzzy-lqr-sitl
# the book: links and anchors resolve, its examples run (or name real flags)
FLQR_BIN="$PWD/target/release/fuzzy-lqr-sitl" tools/doc_check.sh
# MAVSDK-Python's own examples need the gRPC mavsdk 3 (a venv of their own)
EXAMPLES_VENV="${FLQR_EXAMPLES_VENV:-.venv-examples}"
if ! "$EXAMPLES_VENV/bin/python" -c "import mavsdk, grpc, anyio, tqdm" 2>/dev/null; then
  echo "setting up $EXAMPLES_VENV for MAVSDK-Python's examples (tests/python/mavsdk_examples/requirements.txt)"
  python3 -m venv "$EXAMPLES_VENV"
  "$EXAMPLES_VENV/bin/pip" install --quiet --disable-pip-version-check -r tests/python/mavsdk_examples/requirements.txt
fi
FLQR_EXAMPLES_PY="$PWD/$EXAMPLES_VENV/bin/python" \
FLQR_BIN="$PWD/target/release/fuzzy-lqr-sitl" "$VENV/bin/python" -m pytest -q tests/python
# the image as shipped, where a Docker engine answers (skipped, saying so, where not)
FLQR_VENV="$VENV" docker/test.sh
FUZZ_SECONDS="${FLQR_FUZZ_SECONDS:-30}"
if [ "$FUZZ_SECONDS" != 0 ]; then
  tools/fuzz.sh "$FUZZ_SECONDS"
fi
