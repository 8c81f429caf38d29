#!/usr/bin/env bash
# Coverage-guided fuzzing (cargo fuzz / libFuzzer) of every decoder: frames
# and signing, commands, setpoints, mission items, parameters, config; and
# random flights (explore: a broken promise of sim::invariants is a crash).
#   tools/fuzz.sh [SECONDS_PER_TARGET] [TARGET ...]     (default: 60 s, all)
# Seeds are in fuzz/corpus/<target>/ (kept in the repo); a crash is written
# to fuzz/artifacts/<target>/ and fails the run. New inputs found during a
# run go to a scratch corpus, so the committed seeds stay as they are.
set -euo pipefail
cd "$(dirname "$0")/.."
SECS="${1:-60}"
shift || true
TARGETS=("$@")
[ ${#TARGETS[@]} -gt 0 ] || TARGETS=(frame command setpoint mission params config explore ftp)
if ! command -v cargo-fuzz >/dev/null 2>&1; then
  echo "installing cargo-fuzz from crates.io"
  cargo install --locked cargo-fuzz
fi
# cargo fuzz needs nightly flags: use a nightly toolchain when there is one,
# else the stable compiler with RUSTC_BOOTSTRAP=1
if rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
  FUZZ=(cargo +nightly fuzz)
else
  export RUSTC_BOOTSTRAP=1
  FUZZ=(cargo fuzz)
fi
"${FUZZ[@]}" build -s none
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
for t in "${TARGETS[@]}"; do
  mkdir -p "$scratch/$t" "fuzz/artifacts/$t"
  echo "fuzz $t: ${SECS} s"
  "${FUZZ[@]}" run -s none "$t" "$scratch/$t" "fuzz/corpus/$t" -- \
    -max_total_time="$SECS" -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 2>&1 \
    | grep -E '^(stat::number_of_executed_units|stat::peak_rss_mb|Done|==|SUMMARY|.*panicked)' || true
  if [ -n "$(find "fuzz/artifacts/$t" \( -name 'crash-*' -o -name 'oom-*' \) -print -quit)" ]; then
    echo "fuzz $t: crash found, see fuzz/artifacts/$t/" >&2
    exit 1
  fi
done
echo "fuzz: ${#TARGETS[@]} targets, ${SECS} s each, no crash"
