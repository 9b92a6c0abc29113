#!/usr/bin/env bash
# Fleet throughput on this machine: the Ray job with 1 and 2 actors, and the command
# line on the same inputs, in one run (frames/s), plus the row-count check.
#   crates/monorange-py/bench/fleet.sh [COPIES]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)"
cd "$root"
copies="${1:-8}"
py=.monorange/venv/bin/python
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
for i in $(seq "$copies"); do cp fixtures/udacity/test_video.mp4 "$work/clip-$i.mp4"; done
frames=$((copies * 38))
cargo build --release --quiet --bin monorange
now() { $py -c 'import time; print(time.time())'; }
calc() { $py -c "print(round($1, 1))"; }
t0=$(now)
target/release/monorange run "$work"/clip-*.mp4 --json "$work/cli.jsonl" -q
t1=$(now)
echo "cli: $frames frames in $(calc "$t1 - $t0") s: $(calc "$frames / ($t1 - $t0)") frames/s"
for workers in 1 2; do
  t0=$(now)
  $py -m monorange.fleet "$work"/clip-*.mp4 --out "$work/fleet-$workers" --workers "$workers" 2>/dev/null
  t1=$(now)
  echo "fleet, $workers actor(s): $frames frames in $(calc "$t1 - $t0") s (Ray start included): $(calc "$frames / ($t1 - $t0)") frames/s"
done
$py - "$work" <<'PY'
import json, sys, pyarrow.parquet as pq
work = sys.argv[1]
json_objects = sum(len(json.loads(l)["objects"]) for l in open(f"{work}/cli.jsonl"))
for w in (1, 2):
    rows = pq.read_table(f"{work}/fleet-{w}/objects.parquet").num_rows
    print(f"fleet, {w} actor(s): {rows} object rows; run --json: {json_objects} objects: {'equal' if rows == json_objects else 'DIFFERENT'}")
PY
