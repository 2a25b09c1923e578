#!/usr/bin/env bash
# End-to-end check of the Slurm scripts on a real (single-node) Slurm: every stage at SCALE
# (default smoke) once in one process and once as an array of N shards (default 3) plus the
# merge job, in two fresh project folders; every table of the two must agree in every column
# but the wall times. Start Slurm first (start-local.sh); build the binary first.
#
#   contrib/slurm/test-local.sh [N] [SCALE]
#
# Prints the folders it used and "identical" for each table, or the first difference.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
n=${1:-3}
scale=${2:-smoke}
export SUPERJAM=${SUPERJAM:-$repo/target/release/superjam}
one=$(mktemp -d /tmp/superjam-one.XXXX)
array=$(mktemp -d /tmp/superjam-array.XXXX)
echo "one process: $one; job array: $array"

"$SUPERJAM" fig all --scale "$scale" --root "$one" > "$one/run.log" 2>&1

ids=$(ROOT=$array "$here/submit.sh" "$n" "$scale" all)
echo "$ids"
read -r _ array_id _ _ _ merge_id <<<"$ids"   # "array ID (N shards), merge ID"
t0=$(date +%s)
limit=${TIMEOUT_S:-3600}
while true; do
    queued=$(squeue -h -j "$array_id,$merge_id" -o %i) || { echo "error: squeue failed" >&2; exit 1; }
    [[ -z "$queued" ]] && break
    if (( $(date +%s) - t0 > limit )); then
        echo "error: jobs still queued after $limit s: $queued" >&2
        exit 1
    fi
    sleep 5
done
echo "the jobs left the queue after $(( $(date +%s) - t0 )) s"
out="$array/slurm-$merge_id-merge.out"
[[ -s "$array/data/fig5.csv" ]] || { echo "error: the merge wrote no tables; see $out" >&2; exit 1; }

# the tables, every column but the wall times
python3 - "$one/data" "$array/data" <<'PY'
import csv, pathlib, sys
one, arr = map(pathlib.Path, sys.argv[1:])
bad = 0
for a in sorted(one.glob("*.csv")):
    b = arr / a.name
    def rows(p):
        with open(p, newline="") as f:
            r = list(csv.DictReader(f))
        return [{k: v for k, v in x.items() if k != "wall_s"} for x in r]
    if not b.exists():
        print(f"{a.name}: missing from the array's run"); bad += 1; continue
    ra, rb = rows(a), rows(b)
    if ra == rb:
        print(f"{a.name}: identical ({len(ra)} rows)")
    else:
        bad += 1
        diff = next((i for i, (x, y) in enumerate(zip(ra, rb)) if x != y), min(len(ra), len(rb)))
        print(f"{a.name}: DIFFERS at row {diff}")
sys.exit(1 if bad else 0)
PY
