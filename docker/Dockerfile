# Multi-stage build of fuzzy-lqr-sitl, for machines that can pull images.
# From the repository root:
#   docker build -f docker/Dockerfile -t fuzzy-lqr-sitl:latest .
# Without a registry, docker/build-offline.sh builds the same runtime stage
# (everything below "runtime") on a Debian base it makes with debootstrap.
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY Cargo.toml Cargo.lock ./
COPY src ./src
COPY config ./config
COPY benches ./benches
COPY tests ./tests
RUN cargo build --release --locked --bin fuzzy-lqr-sitl \
 && cp target/release/fuzzy-lqr-sitl /fuzzy-lqr-sitl

# runtime
FROM debian:bookworm-slim
COPY --from=build /fuzzy-lqr-sitl /usr/local/bin/fuzzy-lqr-sitl
# a non-root user; the default configuration is embedded in the binary, the
# presets are here to read or to copy into a mounted config file
RUN useradd --system --uid 10001 --home-dir /var/lib/sitl --create-home sitl \
 && mkdir -p /etc/fuzzy-lqr-sitl /out /state \
 && chown sitl /out /state
COPY config /etc/fuzzy-lqr-sitl
USER sitl
WORKDIR /var/lib/sitl
# serve writes its bound links here, the health check reads them
ENV FLQR_LINKS_FILE=/tmp/fuzzy-lqr-sitl.links
# PX4 SITL instance 0: ground-station link 18570, API link 14580, onboard
# payload link 14280 (they send to 14550, 14540 and 14030 on the host; give
# --network host, or set the targets)
EXPOSE 18570/udp 14580/udp 14280/udp
# the live web view, on loopback by default: with --network host it is the
# host's http://127.0.0.1:8080/; on a bridge network publish it with
# -p 127.0.0.1:8080:8080 and serve --dashboard 0.0.0.0:8080
EXPOSE 8080/tcp
HEALTHCHECK --interval=5s --timeout=4s --start-period=2s --retries=3 \
  CMD ["fuzzy-lqr-sitl", "health", "--timeout", "3"]
# the binary is PID 1 and ends cleanly (exit 0) on SIGTERM and SIGINT
STOPSIGNAL SIGTERM
# the vehicle's state across restarts (parameters, mission, fence, rally,
# the signing key, the SD card with the ULog flight logs): mount a volume
# here and run `serve --state /state`
VOLUME ["/state"]
ENTRYPOINT ["fuzzy-lqr-sitl"]
CMD ["serve"]
