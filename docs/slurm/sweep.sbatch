#!/bin/bash
# A celltwin sweep as a Slurm job array: 4 array tasks, each running one shard of the same grid.
# Slurm sets SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_MIN and SLURM_ARRAY_TASK_COUNT; `--shard-from-env`
# turns them into shard K/N (any --array range works, e.g. 1-4). Submit, then merge when all are done:
#
#   jid=$(sbatch --parsable docs/slurm/sweep.sbatch)
#   sbatch --dependency=afterok:$jid --wrap \
#     'celltwin merge results/shard-* --out results/merged --junit results/junit.xml; c=$?; celltwin report results/merged; exit $c'
#
#SBATCH --job-name=celltwin-sweep
#SBATCH --array=0-3
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=01:00:00
#SBATCH --output=results/slurm-%A_%a.out

set -euo pipefail
mkdir -p results
# --resume: a requeued task continues from what it had flushed.
exec celltwin sweep scenarios/default.toml \
  --seeds 10 --set placement.angle_deg=2,5,10 \
  --jobs "${SLURM_CPUS_PER_TASK:-2}" --shard-from-env --resume \
  --out "results/shard-${SLURM_ARRAY_TASK_ID}"
