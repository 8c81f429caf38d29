# Multi-stage build of fuzzy-lqr-sitl. Build from the repository root:
#   docker build -f docker/Dockerfile -t fuzzy-lqr-sitl .
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY Cargo.toml Cargo.lock ./
COPY src ./src
COPY config ./config
COPY benches ./benches
COPY tests ./tests
RUN cargo build --release --locked --bin fuzzy-lqr-sitl

FROM debian:bookworm-slim
RUN useradd --system --uid 10001 sitl
COPY --from=build /src/target/release/fuzzy-lqr-sitl /usr/local/bin/fuzzy-lqr-sitl
COPY config /etc/fuzzy-lqr-sitl
USER sitl
# ground-station link and API link (PX4 SITL conventions)
EXPOSE 18570/udp 14580/udp
ENTRYPOINT ["fuzzy-lqr-sitl"]
CMD ["serve"]
