#!/usr/bin/env bash
# Seeds each fuzz target's corpus (fuzz/corpus/TARGET/) from the files Tandem ships, so the
# fuzzer starts from real inputs instead of from nothing. The corpus is not committed (the
# fuzzer adds to it as it runs; fuzz/.gitignore); this script makes it again.
#
#   bash scripts/fuzz-corpus.sh
#
# The journal seeds come from a `tandem run` of the wall: $TANDEM names the binary, by default
# the release build under $CARGO_TARGET_DIR (or target/), which is built if missing. Seeds are
# kept small (the first rows of a recording, the first updates of a journal): libFuzzer's
# inputs grow from them, and a 600 KB recording would make every run slow.
set -euo pipefail
cd "$(dirname "$0")/.."
out=fuzz/corpus
targets=(task_file journal hand tree cell_config press)
for t in "${targets[@]}"; do mkdir -p "$out/$t"; done

cp tasks/*.toml "$out/task_file/"
cp assets/cell.toml "$out/cell_config/"
printf '[tracking]\ntable_from_tracking = { xyz = [0.1, 0, 0], rpy = [1.5707963267948966, 0, 0] }\n[tracking.guard]\nmax_age_s = 0.2\n[live]\naddress = "0.0.0.0:9870"\n' \
  >"$out/cell_config/y-up.toml"
cp assets/bt/*.ron "$out/tree/"
for f in assets/bt/*.xml; do [ -e "$f" ] && cp "$f" "$out/tree/"; done

for r in assets/recordings/*.csv; do
  name=$(basename "$r" .csv)
  head -n 61 "$r" >"$out/hand/$name-head.csv"
  # The same rows as JSON lines, in both of the wire's pose forms.
  sed -n '2,61p' "$r" |
    awk -F, '{printf "{\"t\": %s, \"position\": [%s, %s, %s], \"quaternion\": [%s, %s, %s, %s]}\n", $1, $2, $3, $4, $5, $6, $7, $8}' \
      >"$out/hand/$name-head.jsonl"
done
printf '{"t": 1.0, "matrix": [[1, 0, 0, 0.5], [0, 1, 0, -0.2], [0, 0, 1, 0.3]], "valid": true}\n{"t": 1.1, "matrix": [[1, 0, 0, 0.51], [0, 1, 0, -0.2], [0, 0, 1, 0.3]]}\n{"t": 1.2, "valid": false}\n' \
  >"$out/hand/matrix.jsonl"

tandem=${TANDEM:-${CARGO_TARGET_DIR:-target}/release/tandem}
if [ ! -x "$tandem" ]; then
  cargo build --release --bin tandem
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$tandem" run --no-rrd --journal "$tmp/wall.jsonl" >/dev/null
"$tandem" run tasks/wall-robot.toml --robot-only --no-rrd --journal "$tmp/robot.jsonl" >/dev/null
# The header and the first updates: a replay is work per update.
head -n 41 "$tmp/wall.jsonl" >"$out/journal/wall-40.jsonl"
head -n 201 "$tmp/wall.jsonl" >"$out/journal/wall-200.jsonl"
head -n 41 "$tmp/robot.jsonl" >"$out/journal/robot-40.jsonl"

printf '{"task": "t01", "accept": true}' >"$out/press/answer-accept"
printf '{"task": "t03", "accept": false}' >"$out/press/answer-reject"
printf '{"task": "t02"}' >"$out/press/done"

for t in "${targets[@]}"; do
  echo "fuzz/corpus/$t: $(find "$out/$t" -type f | wc -l) files, $(du -sh "$out/$t" | cut -f1)"
done
