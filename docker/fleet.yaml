# A fleet of three vehicles on a private network, each with its own address
# and system id, all sending their ground-station link to one address on the
# host (the network's gateway), where a ground station or MAVProxy sees them:
#
#   docker/build-offline.sh          # or: docker build -f docker/Dockerfile -t fuzzy-lqr-sitl:latest .
#   docker-compose -f docker/fleet.yaml up -d
#   mavproxy.py --master udpin:0.0.0.0:14550        # sees systems 1, 2, 3
#
# Vehicle i (system id i) listens on 172.28.5.1i:18570 (ground station) and
# 14580 (API). Add a vehicle by copying a service with the next address and
# system id. FLQR_FLEET_NET (default 172.28.5) and FLQR_GCS_PORT (default
# 14550) move the network and the ground-station port.
version: "3.8"

x-vehicle: &vehicle
  image: fuzzy-lqr-sitl:latest
  stop_signal: SIGTERM
  stop_grace_period: 10s
  restart: "no"

services:
  vehicle1:
    <<: *vehicle
    command: ["serve", "--set", "service.system_id=1",
              "--set", "service.gcs_target=${FLQR_FLEET_NET:-172.28.5}.1:${FLQR_GCS_PORT:-14550}",
              "--set", "service.api_target="]
    networks:
      fleet:
        ipv4_address: ${FLQR_FLEET_NET:-172.28.5}.11
  vehicle2:
    <<: *vehicle
    command: ["serve", "--set", "service.system_id=2",
              "--set", "service.gcs_target=${FLQR_FLEET_NET:-172.28.5}.1:${FLQR_GCS_PORT:-14550}",
              "--set", "service.api_target="]
    networks:
      fleet:
        ipv4_address: ${FLQR_FLEET_NET:-172.28.5}.12
  vehicle3:
    <<: *vehicle
    command: ["serve", "--set", "service.system_id=3",
              "--set", "service.gcs_target=${FLQR_FLEET_NET:-172.28.5}.1:${FLQR_GCS_PORT:-14550}",
              "--set", "service.api_target="]
    networks:
      fleet:
        ipv4_address: ${FLQR_FLEET_NET:-172.28.5}.13

networks:
  fleet:
    driver: bridge
    ipam:
      config:
        - subnet: ${FLQR_FLEET_NET:-172.28.5}.0/24
          gateway: ${FLQR_FLEET_NET:-172.28.5}.1
