#!/usr/bin/env bash
# Builds fuzzy-lqr-sitl:latest on a machine without an image registry:
#  1. the Debian base image (bookworm, minbase), made with debootstrap from
#     Debian's packages and `docker import`ed, unless it exists already;
#  2. the binary, built on this host (cargo build --release --locked);
#  3. the runtime stage of docker/Dockerfile (everything after "# runtime"),
#     on that base, with the host's binary in place of the build stage's.
# Environment: FLQR_BASE_IMAGE (default fuzzy-lqr-sitl-base:bookworm),
# DEBIAN_MIRROR (default http://deb.debian.org/debian), FLQR_IMAGE (default
# fuzzy-lqr-sitl:latest).
set -euo pipefail
cd "$(dirname "$0")/.."
BASE="${FLQR_BASE_IMAGE:-fuzzy-lqr-sitl-base:bookworm}"
IMAGE="${FLQR_IMAGE:-fuzzy-lqr-sitl:latest}"
MIRROR="${DEBIAN_MIRROR:-http://deb.debian.org/debian}"

if ! docker image inspect "$BASE" >/dev/null 2>&1; then
  if ! command -v debootstrap >/dev/null; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
      echo "installing debootstrap (Debian's package)"
      apt-get install -y -qq debootstrap >/dev/null 2>&1 \
        || { apt-get update -qq >/dev/null && apt-get install -y -qq debootstrap >/dev/null; }
    else
      echo "debootstrap is needed to build $BASE (apt-get install debootstrap)" >&2
      exit 1
    fi
  fi
  root="$(mktemp -d)"
  trap 'rm -rf "$root"' EXIT
  echo "debootstrap bookworm (minbase) from $MIRROR"
  debootstrap --variant=minbase bookworm "$root/rootfs" "$MIRROR" >"$root/debootstrap.log" 2>&1 \
    || { tail -20 "$root/debootstrap.log" >&2; exit 1; }
  # slim it the way debian:bookworm-slim is: no docs, man pages, locales or apt lists
  rm -rf "$root/rootfs"/usr/share/{doc,man,info,locale}/* "$root/rootfs"/var/lib/apt/lists/* \
    "$root/rootfs"/var/cache/apt/*.bin
  tar -C "$root/rootfs" -c . | docker import \
    --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
    --change 'CMD ["bash"]' - "$BASE" >/dev/null
  rm -rf "$root"
  trap - EXIT
  echo "built base image $BASE"
fi

cargo build --release --locked --bin fuzzy-lqr-sitl
ctx="$(mktemp -d)"
trap 'rm -rf "$ctx"' EXIT
cp target/release/fuzzy-lqr-sitl "$ctx/fuzzy-lqr-sitl"
cp -r config "$ctx/config"
{
  echo "ARG BASE"
  echo 'FROM ${BASE}'
  echo 'COPY fuzzy-lqr-sitl /usr/local/bin/fuzzy-lqr-sitl'
  # the runtime stage, without its FROM and the copy from the build stage
  sed -n '/^# runtime$/,$p' docker/Dockerfile | sed '1,2d' | grep -v '^COPY --from=build'
} >"$ctx/Dockerfile"
# the legacy builder needs no buildx plugin (Debian's engine may have none)
DOCKER_BUILDKIT=0 docker build --quiet --build-arg BASE="$BASE" -t "$IMAGE" "$ctx" >"$ctx/build.log" 2>&1 \
  || { cat "$ctx/build.log" >&2; exit 1; }
echo "built $IMAGE"
