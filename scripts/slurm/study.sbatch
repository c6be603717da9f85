#!/usr/bin/env bash
# One shard of the paper's study per task of a Slurm job array; `tandem study merge` joins them.
#
#   sbatch --array=0-7 scripts/slurm/study.sbatch OUT [study options...]
#   # when every task has ended:
#   tandem study merge OUT/shard-* --out OUT/merged
#
# Each task runs part K of N (`--shard K/N`): K is its array index (so arrays start at 0) and
# N the array's size, or TANDEM_SHARDS when set (to re-run one part: TANDEM_SHARDS=8
# sbatch --array=5 ...; it skips the episodes that part already wrote). Same options, same seeds: the merged episodes.csv is the one a single
# machine writes, apart from the timing columns (solve_ms_p50, solve_ms_max, wall_ms).
# TANDEM names the binary (default: `tandem` on PATH). Give each task a copy that a rebuild
# cannot replace while the array runs.
#SBATCH --job-name=tandem-study
#SBATCH --cpus-per-task=2
#SBATCH --output=tandem-study-%A_%a.out
set -euo pipefail
out=${1:?usage: sbatch --array=0-N scripts/slurm/study.sbatch OUT [study options...]}
shift
k=$SLURM_ARRAY_TASK_ID
n=${TANDEM_SHARDS:-$SLURM_ARRAY_TASK_COUNT}
# A cluster may bind no CPUs to the task (task/none): ask for as many threads as it was given.
exec "${TANDEM:-tandem}" study --shard "$k/$n" --threads "${SLURM_CPUS_PER_TASK:-1}" \
    --out "$out/shard-$k" --quiet "$@"
