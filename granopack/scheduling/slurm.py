"""SLURM: ``sbatch --parsable``, ``squeue``, ``scancel``; ``--array=`` takes a list of ranges."""
from __future__ import annotations

import re
from typing import Sequence

from .base import BatchSystem, _last_line, index_ranges, register


@register
class Slurm(BatchSystem):
    """SLURM (tested against a real single-node SLURM, tests/slurm_cluster.py)."""

    name = "slurm"
    submit_command = "sbatch"
    cancel_command = "scancel"
    submit_options = ("--parsable",)
    install_hint = ("install the SLURM client (Debian: apt-get install slurm-client; ./bootstrap does) "
                    "or run on the cluster's login node")
    default_launcher = "srun"
    limits_running = True
    job_id = re.compile(r"\d+(_\d+)?")
    finished = ("already completing or completed", "Invalid job id")

    def array_option(self, indices: Sequence[int], max_running: int | None = None) -> list[str]:
        """``--array=0-2,5,7-8`` (``%N`` appended: at most N running at once): it overrides the
        script's ``#SBATCH --array``."""
        spec = ",".join(str(a) if a == b else f"{a}-{b}" for a, b in index_ranges(indices))
        return [f"--array={spec}" + ("" if max_running is None else f"%{max_running}")]

    def parse_job_id(self, stdout: str) -> str:
        """``--parsable`` prints ``<id>`` or ``<id>;<cluster>``."""
        return _last_line(stdout).split(";")[0]

    def query_argv(self, job_id: str) -> list[str]:
        """``squeue -h -r -t all -j ID -o "%K %T"``: one line per array task. Finished tasks stay
        listed only for the controller's ``MinJobAge`` (300 s by default)."""
        return ["squeue", "-h", "-r", "-t", "all", "-j", job_id, "-o", "%K %T"]

    def parse_query(self, stdout: str) -> dict[int, str]:
        states: dict[int, str] = {}
        for line in stdout.splitlines():
            parts = line.split()
            if len(parts) == 2:
                index, state = parts
                states[int(index) if index.isdigit() else 0] = state
        return states
