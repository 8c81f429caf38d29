# One vehicle, host networking (Linux), PX4's loopback conventions: the
# service sends to 127.0.0.1:14550 (QGroundControl, MAVProxy) and
# 127.0.0.1:14540 (MAVSDK) on the host, and answers any client at its own
# address. Build the image first (docker/build-offline.sh without a
# registry, or let compose build docker/Dockerfile where images can be
# pulled):
#   docker-compose -f docker/compose.yaml up                  # the service
#   docker-compose -f docker/compose.yaml run --rm experiments   # experiments into ./out
# (`docker compose` works the same where the compose plugin is installed.)
version: "3.8"
services:
  sitl:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: fuzzy-lqr-sitl:latest
    network_mode: host
    command: ["serve", "--speed", "1.0"]
    stop_signal: SIGTERM
    stop_grace_period: 10s
    restart: unless-stopped
  # the paper's experiments, written to ./out on the host (as your user:
  # FLQR_UID=$(id -u) FLQR_GID=$(id -g) docker-compose ... run experiments)
  experiments:
    image: fuzzy-lqr-sitl:latest
    profiles: ["batch"]
    command: ["experiment", "all", "--out", "/out"]
    user: "${FLQR_UID:-10001}:${FLQR_GID:-10001}"
    volumes:
      - ../out:/out
