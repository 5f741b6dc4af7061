#!/bin/bash
# One shard of a csa experiment per array task. Submit with docs/cluster.md:
#   sbatch --array=1-8 scripts/slurm/experiment.sbatch
# Settings (environment, with these defaults): SUITE=bench19 TRIALS=1000
# SEED=0 MODE=plan OUT=results CSA=csa (the binary), EXTRA="" (more flags).
#SBATCH --job-name=csa-experiment
#SBATCH --cpus-per-task=4
#SBATCH --mem=4G
#SBATCH --time=04:00:00
#SBATCH --output=csa-%A_%a.log
set -euo pipefail
: "${SUITE:=bench19}" "${TRIALS:=1000}" "${SEED:=0}" "${MODE:=plan}" "${OUT:=results}" "${CSA:=csa}"
: "${SLURM_ARRAY_TASK_ID:?run as an array job: sbatch --array=1-N}"
# Slurm sets the count for --array=1-N; MIN/MAX guard against 0-based arrays.
count=${SLURM_ARRAY_TASK_COUNT:?}
index=$((SLURM_ARRAY_TASK_ID - ${SLURM_ARRAY_TASK_MIN:-1} + 1))
mkdir -p "$OUT"
# A requeued or resubmitted task resumes: the results file keeps what it has.
# shellcheck disable=SC2086
exec "$CSA" experiment "$SUITE" --trials "$TRIALS" --seed "$SEED" --mode "$MODE" \
    --threads "${SLURM_CPUS_PER_TASK:-0}" --shard "$index/$count" \
    --out "$OUT/$SUITE-$index-of-$count.jsonl" ${EXTRA:-}
