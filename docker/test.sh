#!/usr/bin/env bash
# The image, tested as shipped (run by tools/test.sh, and so by .ci/run,
# whenever a Docker engine answers): builds it offline (build-offline.sh),
# then tests/docker flies a container with pymavlink, stops it, runs the
# experiments in a container and flies a three-vehicle compose fleet with a
# network cut. Needs docker-compose (or the compose plugin) for the fleet.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! docker info >/dev/null 2>&1; then
  echo "docker/test.sh: no Docker engine answers here; the image tests are skipped"
  exit 0
fi
VENV="${FLQR_VENV:-.venv}"
docker/build-offline.sh
"$VENV/bin/python" -m pytest -q tests/docker
