"""The interface of a batch system, and the one registry of them.

A batch system is declared once, as a subclass of `BatchSystem` registered with `register`
(see `slurm.py` and `pbs.py`): its commands, how it is told which array indices to run, how its
job ids and queue states read. Everything else (settings, rendering, submission, the campaign
file's ``executor.kind``, the CLI's ``--backend``) reads `BATCH_SYSTEMS`.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path
from typing import ClassVar, Mapping, Sequence

from .. import _checks
from .._registry import Registry
from ..errors import InputError

__all__ = ["BATCH_SYSTEMS", "QUEUED_STATES", "RUNNING_STATES", "BatchSystem", "SchedulerError",
           "batch_system", "index_ranges", "register"]

#: `BatchSystem.query` values meaning "waiting to start" (SLURM names; others are mapped to them).
QUEUED_STATES = frozenset({"PENDING", "REQUEUED", "REQUEUE_HOLD", "REQUEUE_FED", "RESV_DEL_HOLD",
                           "HELD", "CONFIGURING", "SUSPENDED", "STOPPED"})
#: `BatchSystem.query` values meaning "running now".
RUNNING_STATES = frozenset({"RUNNING", "COMPLETING", "SIGNALING", "STAGE_OUT", "RESIZING"})


class SchedulerError(InputError):
    """A batch system is missing, refused a submission or could not be queried.

    Subclasses `InputError`, so the command line reports it as one line with exit code 2.
    """


class BatchSystem:
    """One batch system: its commands and how their input and output read.

    A subclass sets the class attributes and implements `array_option`, `parse_query`
    (and `query_argv` / `parse_job_id` where the defaults do not fit); `submit`, `query` and
    `cancel` are the same for every system. Instances hold no state.

    Attributes
    ----------
    name : str
        ``executor.kind`` of a campaign file, e.g. ``"slurm"``.
    submit_command, cancel_command : str
        ``"sbatch"`` / ``"scancel"``; every command runs with an argument list, never a shell.
    submit_options : tuple of str
        Options of `submit_command` before the script (``("--parsable",)``).
    install_hint : str
        What to do when a command is not on PATH.
    default_launcher : str
        MPI launcher when ``ntasks > 1`` and ``executor.launcher`` is unset.
    limits_running : bool
        Whether `array_option` (and the template) honour a limit of array tasks running at
        once (``executor.jobs``); where false, ``executor.jobs`` is refused.
    job_id : re.Pattern
        What a job id looks like (checked before it reaches a command).
    finished : tuple of str
        Fragments of a query's or cancel's error meaning "this job is gone" (not an error).
    """

    name: ClassVar[str]
    submit_command: ClassVar[str]
    cancel_command: ClassVar[str]
    submit_options: ClassVar[tuple[str, ...]] = ()
    install_hint: ClassVar[str] = "run on the cluster's login node"
    default_launcher: ClassVar[str] = "mpirun"
    limits_running: ClassVar[bool] = False
    job_id: ClassVar[re.Pattern] = re.compile(r"\d+")
    finished: ClassVar[tuple[str, ...]] = ()

    @property
    def template(self) -> str:
        """The batch template of this system, ``<name>.sh.j2`` (in ``templates/batch/``)."""
        return f"{self.name}.sh.j2"

    # -- the parts a subclass declares -------------------------------------------------------

    def array_option(self, indices: Sequence[int], max_running: int | None = None) -> list[str]:
        """Options of `submit_command` that restrict a submission to these array indices
        (sorted, distinct, >= 0, not every task of the script), at most `max_running` of them
        running at once (passed only where `limits_running`: others may declare
        ``array_option(self, indices)``)."""
        raise NotImplementedError

    def parse_job_id(self, stdout: str) -> str:
        """The job id in the submit command's output (its last line, by default)."""
        return _last_line(stdout)

    def query_argv(self, job_id: str) -> list[str]:
        """The command listing a job's array tasks and their states."""
        raise NotImplementedError

    def parse_query(self, stdout: str) -> dict[int, str]:
        """The query's output -> array index -> state, mapped to SLURM's state names."""
        raise NotImplementedError

    # -- the same for every system -----------------------------------------------------------

    def check_job_id(self, job_id: object) -> str:
        """`job_id` if it looks like one of this system's, else an InputError."""
        if not isinstance(job_id, str) or not self.job_id.fullmatch(job_id):
            raise InputError(f"job_id: not a {self.name} job id: {job_id!r}", key="job_id")
        return job_id

    def submit_argv(self, script_path: str | os.PathLike, *, indices: Sequence[int] | None = None,
                    max_running: int | None = None) -> list[str]:
        """The command line `submit` runs (``--dry-run`` prints it): see `submit`."""
        if indices is None:
            array = []
        elif max_running is None:  # a system without limits_running declares array_option(indices)
            array = self.array_option(_indices(indices))
        else:
            array = self.array_option(_indices(indices), max_running)
        return [self.submit_command, *self.submit_options, *array, str(script_path)]

    def submit(self, script_path: str | os.PathLike, *, indices: Sequence[int] | None = None,
               max_running: int | None = None, env: Mapping[str, str] | None = None) -> str:
        """Submit a batch script from its own folder; return the job id.

        Parameters
        ----------
        script_path : str or path
            The rendered script.
        indices : sequence of int, optional
            Run only these array indices (e.g. the tasks that still have work on a rerun);
            default every task of the script. How they are passed is `array_option`.
        max_running : int, optional
            With `indices`: at most this many of them run at once (``executor.jobs``; the
            script's own directive holds it for a submission of every task).
        env : mapping, optional
            Environment for the command (e.g. with ``SLURM_CONF``); default the current one.

        Raises
        ------
        SchedulerError
            The command is missing (the message says what to install) or refused the script
            (the scheduler's own message), or printed no job id.
        """
        path = Path(script_path)
        if not path.is_file():
            raise InputError(f"script_path: no such file: {path}", key="script_path")
        argv = self.submit_argv(path, indices=indices, max_running=max_running)
        proc = self._run(argv, env, cwd=str(path.parent.absolute()))
        if proc.returncode != 0:
            raise SchedulerError(f"{argv[0]} refused {path}: {_last_line(proc.stderr or proc.stdout)}")
        try:
            return self.check_job_id(self.parse_job_id(proc.stdout))
        except InputError:
            raise SchedulerError(f"{argv[0]} printed no job id for {path}: {proc.stdout.strip()!r}") from None

    def query(self, job_id: str, *, env: Mapping[str, str] | None = None) -> dict[int, str]:
        """States of a job array's tasks as the scheduler knows them now: index -> state
        (SLURM's names; `QUEUED_STATES`, `RUNNING_STATES`); ``{}`` for a job it has forgotten.
        A job that is not an array appears as index 0."""
        argv = self.query_argv(self.check_job_id(job_id))
        proc = self._run(argv, env)
        if proc.returncode != 0:
            if any(f in proc.stderr for f in self.finished):
                return {}
            raise SchedulerError(f"{argv[0]} {job_id}: {_last_line(proc.stderr)}")
        return self.parse_query(proc.stdout)

    def cancel(self, job_id: str, *, env: Mapping[str, str] | None = None) -> None:
        """Cancel a job (every task of an array). A job already finished or forgotten is not
        an error."""
        argv = [self.cancel_command, self.check_job_id(job_id)]
        proc = self._run(argv, env)
        message = proc.stderr + proc.stdout
        if proc.returncode != 0 and not any(f in message for f in self.finished):
            raise SchedulerError(f"{argv[0]} {job_id}: {_last_line(message)}")

    def _run(self, argv: list[str], env: Mapping[str, str] | None, cwd: str | None = None,
             timeout: float = 60) -> subprocess.CompletedProcess:
        path = (env or os.environ).get("PATH", os.defpath)
        if shutil.which(argv[0], path=path) is None:
            raise SchedulerError(f"{argv[0]} not found on PATH: {self.install_hint}")
        try:
            return subprocess.run(argv, capture_output=True, text=True, timeout=timeout,
                                  env=None if env is None else dict(env), cwd=cwd)
        except subprocess.TimeoutExpired:
            raise SchedulerError(f"{' '.join(argv)}: no answer within {timeout:g} s") from None


#: The registered batch systems, by ``executor.kind``, in registration order.
BATCH_SYSTEMS: Registry[BatchSystem] = Registry("batch system")


def register(system: type[BatchSystem]) -> type[BatchSystem]:
    """Register a `BatchSystem` subclass under its ``name`` (usable as a class decorator)."""
    _checks.token(system.name, "name", _checks.Alphabet("lower-case letters and digits", "a-z0-9", "a-z", 32))
    BATCH_SYSTEMS.add(system.name, system())
    return system


def batch_system(kind: object, key: str = "kind") -> BatchSystem:
    """The registered batch system named `kind`, or an InputError listing them."""
    return BATCH_SYSTEMS.lookup(kind, key)


def _indices(indices: Sequence[int]) -> list[int]:
    if isinstance(indices, (str, bytes)) or not isinstance(indices, Sequence) or not indices:
        raise InputError(f"indices must be a non-empty list of array indices, got {indices!r}", key="indices")
    return sorted({_checks.integer(i, "indices", lo=0) for i in indices})


def index_ranges(indices: Sequence[int]) -> list[tuple[int, int]]:
    """Runs of consecutive indices: ``[0, 1, 2, 5, 7, 8]`` -> ``[(0, 2), (5, 5), (7, 8)]``
    (sorted, duplicates dropped)."""
    values = _indices(indices)
    runs = [[values[0], values[0]]]
    for value in values[1:]:
        if value == runs[-1][1] + 1:
            runs[-1][1] = value
        else:
            runs.append([value, value])
    return [(a, b) for a, b in runs]


def _last_line(text: str) -> str:
    """The last non-empty line of a command's output, without its ``sbatch: error:`` prefix."""
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    if not lines:
        return "(no message)"
    return re.sub(r"^[a-z]+: error: ", "", lines[-1])
