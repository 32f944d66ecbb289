"""PBS Pro / OpenPBS: ``qsub``, ``qstat``, ``qdel``; ``-J`` takes one range, not a list.

No PBS server runs here: the commands are exercised against fake ``qsub`` / ``qstat`` programs
(tests/test_campaign_pbs.py, tests/test_scheduler_settings.py), the scripts against reference output.
"""
from __future__ import annotations

import re
from typing import Sequence

from .base import BatchSystem, index_ranges, register

# qstat's one-letter states, mapped onto SLURM's names (F and X: see `Pbs.parse_query`).
_STATES = {"Q": "PENDING", "W": "PENDING", "T": "PENDING", "H": "HELD", "S": "SUSPENDED",
           "U": "SUSPENDED", "R": "RUNNING", "B": "RUNNING", "E": "COMPLETING", "M": "PENDING"}


@register
class Pbs(BatchSystem):
    """PBS Professional / OpenPBS."""

    name = "pbs"
    submit_command = "qsub"
    cancel_command = "qdel"
    install_hint = "run on a PBS Pro / OpenPBS login node (Debian does not package a PBS client)"
    default_launcher = "mpirun"
    job_id = re.compile(r"\d+(\[\d*\])?(\.[A-Za-z0-9_.-]+)?")
    finished = ("Unknown Job Id", "Job has finished")

    def array_option(self, indices: Sequence[int], max_running: int | None = None) -> list[str]:
        """``-J a-b``, the smallest range covering `indices` (it overrides the script's ``#PBS -J``).

        PBS Pro's ``-J`` takes one range and refuses a one-element array, so a single index
        ``i`` becomes ``i-1 .. i`` (``0-1`` for 0): the tasks in the range whose points are all
        stored find nothing to do and end at once (``campaign-task`` skips stored points and
        claims each point it runs). The callers pass indices only when not every task of the
        script is wanted, so the script has at least two tasks and the widened range exists.
        """
        runs = index_ranges(indices)
        lo, hi = runs[0][0], runs[-1][1]
        if lo == hi:
            lo, hi = (lo - 1, hi) if lo > 0 else (0, 1)
        return ["-J", f"{lo}-{hi}"]

    def query_argv(self, job_id: str) -> list[str]:
        """``qstat -t -x -f ID``: every subjob, finished ones included."""
        return ["qstat", "-t", "-x", "-f", job_id]

    def parse_query(self, stdout: str) -> dict[int, str]:
        """``qstat -t -f`` blocks -> index -> state (the array parent ``123[]`` is skipped);
        F/X become COMPLETED or FAILED from ``Exit_status``."""
        states: dict[int, str] = {}
        for block in re.split(r"\n(?=Job Id:)", stdout.strip()):
            head = re.match(r"Job Id:\s*(\S+)", block)
            code = re.search(r"^\s*job_state\s*=\s*(\S+)", block, re.MULTILINE)
            if not head or not code:
                continue
            index = re.search(r"\[(\d*)\]", head.group(1))
            if index is not None and index.group(1) == "":
                continue
            key = int(index.group(1)) if index is not None else 0
            letter = code.group(1)
            if letter in ("F", "X"):
                exit_status = re.search(r"^\s*Exit_status\s*=\s*(-?\d+)", block, re.MULTILINE)
                ok = exit_status is None or exit_status.group(1) == "0"
                states[key] = "COMPLETED" if ok else "FAILED"
            else:
                states[key] = _STATES.get(letter, letter)
        return states
