#!/usr/bin/env bash
# Regenerates the figures and metrics shown in docs/controller.md (tools/figures/).
set -euo pipefail
cd "$(dirname "$0")/.."
tmp="$(mktemp -d)"
cargo run --release --quiet -- experiment all --out "$tmp" --csv-every 1000
mkdir -p tools/figures
for sc in step fault; do
  for f in "$tmp/$sc"/*.svg; do cp "$f" "tools/figures/${sc}_$(basename "$f")"; done
  cp "$tmp/$sc/metrics.json" "tools/figures/${sc}_metrics.json"
done
rm -rf "$tmp"
echo "wrote tools/figures/"
