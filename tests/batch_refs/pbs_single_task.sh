#!/bin/bash
#PBS -N ls_sweep
#PBS -j oe
#PBS -o /scratch/alice/results/ls_sweep/logs/ls_sweep_pbs.out
#PBS -l select=1:ncpus=1:mpiprocs=1
# Written by granopack for the campaign in /scratch/alice/results/ls_sweep:
# 5 point(s), 8 per array task, 1 array task(s) (0-0).
# Array task INDEX runs points [INDEX*8, min((INDEX+1)*8, 5)).

set -eo pipefail
task_index="${PBS_ARRAY_INDEX:-0}"

# Live log, named like SLURM's: <job name>_<job id>_<array index>.log
jobid=${PBS_JOBID%%.*}
jobid=${jobid%%\[*}
exec >/scratch/alice/results/ls_sweep/logs/ls_sweep_"${jobid}_${task_index}.log" 2>&1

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
    "$python" -m granopack campaign-task /scratch/alice/results/ls_sweep "$task_index" --points-per-task 8 || status=$?
fi
exit "$status"
