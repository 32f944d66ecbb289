#!/bin/bash
#SBATCH --job-name=ls_sweep
#SBATCH --array=0-3
#SBATCH --output=/scratch/alice/results/ls_sweep/logs/ls_sweep_%A_%a.log
#SBATCH --ntasks=1
# Written by granopack for the campaign in /scratch/alice/results/ls_sweep:
# 4 point(s), 1 per array task, 4 array task(s) (0-3).
# Array task INDEX runs points [INDEX*1, min((INDEX+1)*1, 4)).

set -eo pipefail
task_index="${SLURM_ARRAY_TASK_ID:?not a SLURM array task}"

# MPI ranks per task: the task prefixes the engine command with $GRANOPACK_LAUNCHER (empty for 1).
export GRANOPACK_NTASKS=1
export GRANOPACK_LAUNCHER=''
cd /scratch/alice/results/ls_sweep

# The interpreter must exist on this node and import granopack (docs/cluster.md, "The interpreter").
python=/home/alice/granopack/.venv/bin/python
status=0
if ! command -v "$python" >/dev/null 2>&1; then
    echo "granopack: no interpreter $python on $(hostname): the installation that submitted must be on a file system the compute nodes see, or set [executor] python (docs/cluster.md)" >&2
    status=127
elif ! import_error=$("$python" -c 'import granopack' 2>&1); then
    echo "granopack: $python on $(hostname) cannot import granopack (${import_error##*$'\n'}): install granopack for it, or set [executor] python (docs/cluster.md)" >&2
    status=1
else
    "$python" -m granopack campaign-task /scratch/alice/results/ls_sweep "$task_index" --points-per-task 1 || status=$?
fi
exit "$status"
