#!/bin/bash
# Merges the shards of scripts/slurm/experiment.sbatch once they are done:
#   sbatch --dependency=afterok:JOBID scripts/slurm/merge.sbatch
# Same settings as the shards (SUITE, OUT, CSA).
#SBATCH --job-name=csa-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=00:20:00
#SBATCH --output=csa-merge-%j.log
set -euo pipefail
: "${SUITE:=bench19}" "${OUT:=results}" "${CSA:=csa}"
shopt -s nullglob
shards=("$OUT/$SUITE"-*-of-*.jsonl)
[ ${#shards[@]} -gt 0 ] || { echo "no shards $OUT/$SUITE-*-of-*.jsonl" >&2; exit 2; }
exec "$CSA" merge "${shards[@]}" --out "$OUT/$SUITE.jsonl" --report "$OUT/$SUITE-report"
