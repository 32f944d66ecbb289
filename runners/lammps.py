"""Run LAMMPS (Debian's ``lmp``, 20220106) on a rendered Lubachevsky–Stillinger input.

``lmp -in in.ls -log log.lammps -nocite`` in the run folder, or under ``mpirun -np K``; the
screen output (with MPI's own messages) goes to ``lammps.out``.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

from granopack.engines import GrowthParameters
from granopack.errors import InputError

from .base import (
    DUMP_NAME, RunResult, check_outcome, find_binary, prepare_run_dir, run_process, verify_packing,
)

__all__ = ["lammps_command", "run_lammps"]

LOG_NAME = "log.lammps"
SCREEN_NAME = "lammps.out"

# an ERROR line (LAMMPS prints 'ERROR: ...' or 'ERROR on proc N: ...'), lost atoms, MPI aborts
_FAILURE = re.compile(r"^(ERROR\b.*|.*Lost atoms.*|.*MPI_ABORT was invoked.*)$", re.MULTILINE)


def lammps_command(input_file: str, *, np: int = 1, lmp: str = "lmp", mpirun: str = "mpirun") -> list[str]:
    """The argument list that runs LAMMPS on `input_file` (a name inside the run folder).

    Parameters
    ----------
    input_file : str
    np : int
        MPI ranks; 1 runs ``lmp`` directly (no mpirun), which is deterministic.
    lmp, mpirun : str
        Names or paths of the binaries.

    Raises
    ------
    EngineNotFoundError
        When a binary is missing (naming Debian's ``lammps`` / ``openmpi-bin``).
    """
    exe = find_binary(lmp, "lammps")
    cmd = [exe, "-in", input_file, "-log", LOG_NAME, "-nocite"]
    if np == 1:
        return cmd
    launcher = [find_binary(mpirun, "lammps"), "-np", str(np), "--bind-to", "none",
                "--mca", "mpi_yield_when_idle", "1"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        launcher.append("--allow-run-as-root")
    return launcher + cmd


def run_lammps(
    params: GrowthParameters,
    run_dir,
    *,
    np: int = 1,
    timeout: float = 600.0,
    template_dir=None,
    verify: bool = True,
    lmp: str = "lmp",
    mpirun: str = "mpirun",
) -> RunResult:
    """Render the LAMMPS input into `run_dir` and run it there.

    Parameters
    ----------
    params : GrowthParameters
    run_dir : path-like
        The run folder, created if missing; the only place written (``in.ls``, ``log.lammps``,
        ``lammps.out``, ``final.dump``, ``parameters.json``, and ``traj.dump`` if asked for).
    np : int
        MPI ranks, 1 ... 256 (default 1).
    timeout : float
        Wall-clock limit in seconds; the process group is killed when it is reached.
    template_dir : path-like, optional
        The user's template folder, searched before granopack's.
    verify : bool
        Read ``final.dump`` back and check Φ and the largest overlap with granopack's own
        KD-tree (default True).
    lmp, mpirun : str
        Names or paths of the binaries.

    Returns
    -------
    RunResult

    Raises
    ------
    InputError
        Bad arguments (before anything runs).
    EngineNotFoundError, EngineTimeoutError, EngineFailedError, RelaxationError
        Subclasses of ``EngineError``, whose message ends with the tail of the log.
    """
    np = _check_np(np)
    timeout = _check_timeout(timeout)
    command = lammps_command("in.ls", np=np, lmp=lmp, mpirun=mpirun)
    folder, input_path = prepare_run_dir(run_dir, "lammps", params, template_dir=template_dir)
    screen = folder / SCREEN_NAME
    env = dict(os.environ, OMP_NUM_THREADS="1")
    rc, wall = run_process(command, cwd=folder, log_path=screen, timeout=timeout, engine="lammps", env=env)
    text = screen.read_text(encoding="utf-8", errors="replace")
    report = check_outcome(engine="lammps", params=params, run_dir=folder, log_path=screen, rc=rc, text=text,
                           error_lines=_FAILURE.findall(text))
    result = RunResult("lammps", params, folder, input_path, folder / LOG_NAME, folder / DUMP_NAME,
                       tuple(command), rc, wall, report)
    return verify_packing(result) if verify else result


def _check_np(np) -> int:
    if isinstance(np, bool) or not isinstance(np, int) or not 1 <= np <= 256:
        raise InputError(f"np (MPI ranks) must be an integer in [1, 256], got {np!r}")
    return np


def _check_timeout(timeout) -> float:
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not 0 < timeout <= 7 * 86400:
        raise InputError(f"timeout must be a number of seconds in (0, 604800], got {timeout!r}")
    return float(timeout)
