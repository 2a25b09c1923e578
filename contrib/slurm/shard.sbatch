#!/usr/bin/env bash
# One task of the job array: shard K of N (K = the array index, N = NSHARDS, the size of the
# array submit.sh made, so that resubmitting a few failed tasks keeps the split) of the
# stages STAGES at SCALE, into its own cache data/cache-shard-K of the project folder ROOT, and
# the survey's rows into its own ledger file (data/ledger/survey-SCALE.shard-K-of-N.jsonl).
# Submitted by submit.sh, which sets the variables below.
#SBATCH --job-name=superjam-shard
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
: "${SUPERJAM:?the superjam binary}" "${ROOT:?the project folder}"
: "${SCALE:=paper}" "${STAGES:=all}"
k=$SLURM_ARRAY_TASK_ID
n=${NSHARDS:?the number of shards of the whole run}
echo "superjam shard $k/$n of fig $STAGES at $SCALE on $(hostname), $SLURM_CPUS_PER_TASK core(s)"
export RAYON_NUM_THREADS=$SLURM_CPUS_PER_TASK
exec "$SUPERJAM" fig "$STAGES" --scale "$SCALE" --root "$ROOT" --shard "$k/$n" \
    --cache "$ROOT/data/cache-shard-$k"
