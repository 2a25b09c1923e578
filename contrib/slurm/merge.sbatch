#!/usr/bin/env bash
# After every shard: merges the shards' caches into data/cache, runs the stages once more
# without a shard (every packing is cached, so this only measures, tabulates and draws), and
# writes the report. Submitted by submit.sh with a dependency on the whole array.
#SBATCH --job-name=superjam-merge
#SBATCH --output=slurm-%j-merge.out
set -euo pipefail
: "${SUPERJAM:?the superjam binary}" "${ROOT:?the project folder}"
: "${SCALE:=paper}" "${STAGES:=all}"
shopt -s nullglob
shards=("$ROOT"/data/cache-shard-*)
if (( ${#shards[@]} > 0 )); then
    "$SUPERJAM" cache-merge "${shards[@]}" --into "$ROOT/data/cache"
fi
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-$(nproc)}
"$SUPERJAM" fig "$STAGES" --scale "$SCALE" --root "$ROOT"
"$SUPERJAM" report --root "$ROOT"
