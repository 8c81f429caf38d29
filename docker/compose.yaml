# docker compose -f docker/compose.yaml up --build
# Host networking (Linux) keeps PX4's loopback conventions: the service sends
# to 127.0.0.1:14550 (QGroundControl, MAVProxy) and 127.0.0.1:14540 (MAVSDK)
# on the host, and answers any client at its own address.
services:
  sitl:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: fuzzy-lqr-sitl
    network_mode: host
    command: ["serve", "--speed", "1.0"]
    stop_signal: SIGTERM
    restart: unless-stopped
  # the paper's experiments, written to ./out on the host
  experiments:
    image: fuzzy-lqr-sitl
    profiles: ["batch"]
    command: ["experiment", "all", "--out", "/out"]
    volumes:
      - ../out:/out
    user: "0"
