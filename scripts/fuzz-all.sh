#!/usr/bin/env bash
# Fuzzes every target in fuzz/ for SECONDS each (default 30), from the seed corpus that
# scripts/fuzz-corpus.sh makes. Prints each target's executions; a crash, a failed assertion or
# an input that runs over TIMEOUT seconds (default 20) stops it with libFuzzer's report and
# the input's path under fuzz/artifacts/TARGET/ (replay it: cargo +nightly fuzz run TARGET
# PATH).
#
#   bash scripts/fuzz-all.sh [SECONDS] [TARGET...]
#
# Needs the nightly toolchain (rustup toolchain install nightly) and cargo-fuzz, which it
# installs when missing.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-30}
shift || true
timeout=${TIMEOUT:-20}
if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "cargo-fuzz is missing: cargo install cargo-fuzz --locked"
  cargo install cargo-fuzz --locked
fi
bash scripts/fuzz-corpus.sh
cd fuzz
cargo +nightly fuzz build
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  mapfile -t targets < <(cargo +nightly fuzz list)
fi
mkdir -p artifacts
for t in "${targets[@]}"; do
  log="artifacts/$t.log"
  if cargo +nightly fuzz run "$t" -- -max_total_time="$seconds" -timeout="$timeout" \
    -print_final_stats=1 >"$log" 2>&1; then
    runs=$(grep -oE '^Done [0-9]+ runs in [0-9]+ second' "$log" | tail -1)
    cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -1)
    echo "fuzz $t: ${runs:-?}(s), $cov, corpus $(find "corpus/$t" -type f | wc -l) inputs"
  else
    echo "fuzz $t FAILED: the end of its log ($log):"
    tail -n 60 "$log"
    exit 1
  fi
done
