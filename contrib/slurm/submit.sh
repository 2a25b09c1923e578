#!/usr/bin/env bash
# Runs the paper (or STAGES) at SCALE as a Slurm job array of N shards, then a dependent merge
# job that writes the tables, figures and report:
#
#   contrib/slurm/submit.sh N [SCALE] [STAGES]     # e.g. submit.sh 40 paper all
#
# ROOT (default: this repository) is the project folder, shared by every node; SUPERJAM
# (default: ROOT/target/release/superjam, built first with `cargo build --release`) the
# binary. Prints the two job ids. Each shard appends finished packings' rows to its own ledger
# file as it goes: commit data/ledger/ while the array runs to keep them.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
n=${1:?usage: submit.sh N [SCALE] [STAGES]}
export SCALE=${2:-paper} STAGES=${3:-all} NSHARDS=$n
export ROOT=${ROOT:-$(cd "$here/../.." && pwd)}
export SUPERJAM=${SUPERJAM:-$ROOT/target/release/superjam}
[[ "$n" =~ ^[1-9][0-9]*$ ]] || { echo "error: N must be a positive integer, got $n" >&2; exit 2; }
[[ -x "$SUPERJAM" ]] || { echo "error: no binary at $SUPERJAM: cargo build --release" >&2; exit 1; }
cd "$ROOT"
array=$(sbatch --parsable --export=ALL --array="1-$n" "$here/shard.sbatch")
# a failed shard cancels the merge instead of leaving it pending for ever; rerun the failed
# tasks with the same NSHARDS (`NSHARDS=N sbatch --export=ALL --array=K,... shard.sbatch`),
# then submit merge.sbatch
merge=$(sbatch --parsable --export=ALL --kill-on-invalid-dep=yes \
    --dependency="afterok:$array" "$here/merge.sbatch")
echo "array $array ($n shards), merge $merge"
