"""Batch systems: validated ``[executor]`` settings, job-array scripts, submission.

A campaign of ``n_points`` points runs as one job array: array task ``INDEX`` runs
``<python> -m granopack campaign-task <campaign_dir> <INDEX> --points-per-task <K>``, i.e. points
``[INDEX*K, min((INDEX+1)*K, n_points))``. The contract is written down in ``docs/cluster.md``.

Each batch system is one `BatchSystem` subclass in its own module (`slurm`, `pbs`), registered
in `BATCH_SYSTEMS` (`base.register`); the functions below look the system up by name and never
branch on it. Adding one: a module with a registered subclass and a ``<name>.sh.j2`` template
in ``templates/batch/`` (docs/cluster.md).

Scheduler commands run with argument lists, never through a shell.
"""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Mapping, Sequence

from .. import _checks
from . import slurm, pbs  # noqa: F401,I001  (registers the packaged batch systems, in this order)
from .base import (BATCH_SYSTEMS, QUEUED_STATES, RUNNING_STATES, BatchSystem, SchedulerError,
                   batch_system, register)
from .settings import BatchSettings, array_size, render_batch_script

__all__ = [
    "BATCH_SYSTEMS",
    "LOCAL",
    "QUEUED_STATES",
    "RUNNING_STATES",
    "BatchSettings",
    "BatchSystem",
    "SchedulerError",
    "array_size",
    "batch_system",
    "cancel",
    "executor_kinds",
    "queue_state",
    "register",
    "render_batch_script",
    "submit",
    "task_log",
]

#: ``executor.kind`` of a campaign run by a local process pool instead of a batch system.
LOCAL = "local"

_LOG = re.compile(r"(?P<job>.+)_(?P<id>\d+)_(?P<index>\d+)\.log")


def executor_kinds() -> tuple[str, ...]:
    """Every valid ``executor.kind``: ``"local"``, then the registered batch systems."""
    return (LOCAL, *BATCH_SYSTEMS)


def submit(script_path: str | os.PathLike, kind: str, *, indices: Sequence[int] | None = None,
           max_running: int | None = None, env: Mapping[str, str] | None = None) -> str:
    """Submit a batch script to the batch system `kind`: `BatchSystem.submit`.

    `indices` restricts the submission to those array indices (SLURM: ``--array=1,4-6``;
    PBS: the smallest ``-J`` range covering them), `max_running` of them at most at once
    (SLURM: ``%N``). Returns the job id (``"1234"`` for SLURM, ``"1234[].server"`` for a PBS
    array).
    """
    return batch_system(kind).submit(script_path, indices=indices, max_running=max_running, env=env)


def queue_state(job_id: str, kind: str, *, env: Mapping[str, str] | None = None) -> dict[int, str]:
    """Array index -> state of a job's tasks, in SLURM's names (`BatchSystem.query`); ``{}`` once
    the scheduler has forgotten the job (SLURM: after ``MinJobAge``). Read outcomes from the
    tasks' result files and logs; use this for the queued / running counts."""
    return batch_system(kind).query(job_id, env=env)


def cancel(job_id: str, kind: str, *, env: Mapping[str, str] | None = None) -> None:
    """Cancel a job, every task of an array (`BatchSystem.cancel`); a finished one is no error."""
    batch_system(kind).cancel(job_id, env=env)


def task_log(log_dir: str | os.PathLike, index: int) -> Path | None:
    """The newest log of array task ``index`` in ``log_dir``, or None if it has none yet.

    Logs are named ``<job_name>_<job id>_<array index>.log``; a resubmission writes a new
    file (a higher job id), the newest is the one returned.
    """
    index = _checks.integer(index, "index", lo=0)
    best: tuple[int, Path] | None = None
    folder = Path(log_dir)
    if not folder.is_dir():
        return None
    for path in folder.iterdir():
        match = _LOG.fullmatch(path.name)
        if match and int(match["index"]) == index:
            key = int(match["id"])
            if best is None or key > best[0]:
                best = (key, path)
    return None if best is None else best[1]
