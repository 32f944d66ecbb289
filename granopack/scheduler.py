"""Batch schedulers: validated ``[executor]`` settings, SLURM / PBS array scripts, submission.

A campaign of ``n_points`` points runs as one job array: array task ``INDEX`` runs
``<python> -m granopack campaign-task <campaign_dir> <INDEX> --points-per-task <K>``, i.e. points
``[INDEX*K, min((INDEX+1)*K, n_points))``. The contract is written down in ``docs/cluster.md``.

Everything that reaches a script is validated first, in one place (`BatchSettings`, and the
keyword checks of `render_batch_script`): names come from a small safe alphabet, paths are
absolute and free of shell metacharacters, and the templates are rendered by Jinja2 with
``StrictUndefined`` (a misspelt variable is an error, not an empty string) and a ``shquote``
filter (`shlex.quote`) for every value outside a scheduler directive.

Scheduler commands (``sbatch``, ``squeue``, ``scancel``; ``qsub``, ``qstat``, ``qdel``) run
with argument lists, never through a shell.
"""
from __future__ import annotations

import datetime
import math
import os
import re
import shlex
import shutil
import subprocess
from dataclasses import dataclass, fields
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping, Sequence

import jinja2

from .errors import InputError

__all__ = [
    "KINDS",
    "QUEUED_STATES",
    "RUNNING_STATES",
    "BatchSettings",
    "SchedulerError",
    "array_size",
    "cancel",
    "queue_state",
    "render_batch_script",
    "submit",
    "task_log",
]

#: The batch systems a script can be rendered for.
KINDS = ("slurm", "pbs")

#: `queue_state` values meaning "waiting to start" (SLURM names; PBS states are mapped to them).
QUEUED_STATES = frozenset({"PENDING", "REQUEUED", "REQUEUE_HOLD", "REQUEUE_FED", "RESV_DEL_HOLD",
                           "HELD", "CONFIGURING", "SUSPENDED", "STOPPED"})
#: `queue_state` values meaning "running now".
RUNNING_STATES = frozenset({"RUNNING", "COMPLETING", "SIGNALING", "STAGE_OUT", "RESIZING"})

_SUBMIT = {"slurm": "sbatch", "pbs": "qsub"}
_QUERY = {"slurm": "squeue", "pbs": "qstat"}
_CANCEL = {"slurm": "scancel", "pbs": "qdel"}
_INSTALL_HINT = {
    "slurm": "install the SLURM client (Debian: apt-get install slurm-client; ./bootstrap does) "
             "or run on the cluster's login node",
    "pbs": "run on a PBS Pro / OpenPBS login node (Debian does not package a PBS client)",
}

# Safe alphabets: (description, allowed characters as a regex class body, first-character
# class). Every one excludes whitespace, quotes and the shell metacharacters
# $ ` ; & | < > ( ) \ * ? [ ] { } ~ ! # and the SLURM filename pattern character %.
_ALPHABETS = {
    "name": ("letters, digits and _ . + -", r"A-Za-z0-9_.+\-", r"A-Za-z0-9"),
    "partition": ("letters, digits and _ . , + -", r"A-Za-z0-9_.,+\-", r"A-Za-z0-9"),
    "module": ("letters, digits and _ . + / @ : = -", r"A-Za-z0-9_.+/@:=\-", r"A-Za-z0-9"),
    "job": ("letters, digits and _ . - (at most 64, starting with a letter or digit)",
            r"A-Za-z0-9_.\-", r"A-Za-z0-9"),
    "path": ("letters, digits and _ . + @ = / -", r"A-Za-z0-9_.+@=/\-", r"/"),
    "relpath": ("letters, digits and _ . + @ = / -", r"A-Za-z0-9_.+@=/\-", r"A-Za-z0-9_.+@=/\-"),
    "word": ("letters, digits and _ . , + = / : @ -", r"A-Za-z0-9_.,+=/:@\-", r"A-Za-z0-9_.,+=/:@\-"),
}
_PATTERNS = {
    key: re.compile(f"[{first}][{rest}]{{0,{63 if key == 'job' else 4095}}}")
    for key, (_, rest, first) in _ALPHABETS.items()
}
_TIME = re.compile(r"(\d{1,4}):([0-5]\d):([0-5]\d)")
_MEM = re.compile(r"(\d+(?:\.\d+)?)([KMGT])(?:i?B)?", re.IGNORECASE)
_MEM_MIB = {"K": 1 / 1024, "M": 1, "G": 1024, "T": 1024 * 1024}
_DEFAULT_LAUNCHER = {"slurm": "srun", "pbs": "mpirun"}
# In a setup line (deliberately shell): command substitution, command chaining, pipes,
# here-documents and process substitution are refused; one simple command per line.
_SETUP_REFUSED = ("`", "$(", ";", "&", "|", "<<", "<(", ">(")

_LOG = re.compile(r"(?P<job>.+)_(?P<id>\d+)_(?P<index>\d+)\.log")


class SchedulerError(InputError):
    """A batch system is missing, refused a submission or could not be queried.

    Subclasses `InputError`, so the command line reports it as one line with exit code 2.
    """


# --------------------------------------------------------------------------------------------
# Validation helpers: each names the key path and says what was expected.


def _describe(value: Any) -> str:
    return f"{type(value).__name__} {value!r}"


def _string(value: Any, where: str, what: str) -> str:
    if not isinstance(value, str):
        raise InputError(f"{where}: expected {what} (a string), got {_describe(value)}")
    return value


def _token(value: Any, where: str, alphabet: str) -> str:
    """A string made only of one safe alphabet; the message names the first bad character."""
    what, rest, first = _ALPHABETS[alphabet]
    text = _string(value, where, what)
    if _PATTERNS[alphabet].fullmatch(text):
        return text
    if not text:
        raise InputError(f"{where}: expected {what}, got an empty string")
    bad = next((c for c in text if c in "\n\r\0"), None)
    if bad is None:
        bad = next((c for c in text if not re.fullmatch(f"[{rest}]", c)), None)
    if bad is None and not re.fullmatch(f"[{first}]", text[0]):
        raise InputError(f"{where}: cannot start with {text[0]!r} (expected {what}), got {text!r}")
    if bad is None:
        raise InputError(f"{where}: too long (expected {what}), got {text!r}")
    raise InputError(f"{where}: {bad!r} is not allowed (expected {what}), got {text!r}")


def _integer(value: Any, where: str, lo: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(f"{where}: expected an integer >= {lo}, got {_describe(value)}")
    if value < lo:
        raise InputError(f"{where}: expected an integer >= {lo}, got {value}")
    return value


def _names(value: Any, where: str, alphabet: str) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise InputError(f"{where}: expected a list of strings, got {_describe(value)}")
    return tuple(_token(item, f"{where}[{i}]", alphabet) for i, item in enumerate(value))


def _time(value: Any, where: str) -> str:
    """Wall time: ``"HH:MM:SS"`` (hours may exceed 24) or a TOML time; re-emitted zero-padded."""
    if isinstance(value, datetime.time):
        h, m, s = value.hour, value.minute, value.second
    else:
        text = _string(value, where, 'a wall time "HH:MM:SS"')
        match = _TIME.fullmatch(text)
        if not match:
            raise InputError(f'{where}: expected a wall time "HH:MM:SS" (minutes and seconds < 60), '
                             f"got {text!r}")
        h, m, s = (int(g) for g in match.groups())
    if h == m == s == 0:
        raise InputError(f'{where}: expected a wall time > 0 "HH:MM:SS", got {value!r}')
    return f"{h:02d}:{m:02d}:{s:02d}"


def _mem(value: Any, where: str) -> str:
    """Memory per job, ``"4G"``, ``"500M"``, ``"1.5GB"`` (binary units); re-emitted in MiB."""
    expected = 'a memory size like "4G" or "500M" (units K, M, G, T)'
    text = _string(value, where, expected)
    match = _MEM.fullmatch(text)
    if not match:
        raise InputError(f"{where}: expected {expected}, got {text!r}")
    mib = math.ceil(float(match.group(1)) * _MEM_MIB[match.group(2).upper()])
    if mib < 1:
        raise InputError(f"{where}: expected a memory size > 0, got {text!r}")
    return f"{mib}M"


def _setup_line(value: Any, where: str) -> str:
    """One shell line of ``setup``: see the policy in docs/cluster.md."""
    line = _string(value, where, "a shell line")
    for c in line:
        if c == "\n" or c == "\r":
            raise InputError(f"{where}: a setup line cannot contain a newline (give one line per "
                             f"list item), got {line!r}")
        if (ord(c) < 32 and c != "\t") or ord(c) == 127:
            raise InputError(f"{where}: control character {c!r} is not allowed, got {line!r}")
    for bad in _SETUP_REFUSED:
        if bad in line:
            raise InputError(
                f"{where}: {bad!r} is not allowed in a setup line (one simple command per line: "
                f"no command substitution, ';', '&', '|', here-documents or process substitution), "
                f"got {line!r}")
    try:
        shlex.split(line, comments=True)
    except ValueError as exc:  # unbalanced quote, trailing backslash (a line continuation)
        raise InputError(f"{where}: not a complete shell line ({exc}), got {line!r}") from None
    return line


def _launcher(value: Any, where: str) -> str:
    text = _string(value, where, "a command prefix like 'srun' or 'mpirun'")
    words = text.split(" ")
    if not text.strip() or any(w == "" for w in words):
        raise InputError(f"{where}: expected words separated by single spaces, got {text!r}")
    for word in words:
        _token(word, where, "word")
    return text


def _abs_path(value: Any, where: str) -> str:
    text = os.fspath(value) if isinstance(value, os.PathLike) else value
    text = _string(text, where, "an absolute path")
    if not text.startswith("/"):
        raise InputError(f"{where}: expected an absolute path, got {text!r}")
    return _token(text, where, "path")


# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BatchSettings:
    """Validated batch settings: the ``[executor]`` table of a campaign for a cluster.

    Build it with `BatchSettings.from_table` from the parsed TOML table, or directly with
    keywords (same validation). Values are normalised: ``time`` becomes ``"HH:MM:SS"``,
    ``mem`` becomes MiB (``"4G"`` -> ``"4096M"``), lists become tuples.

    Parameters
    ----------
    kind : {"slurm", "pbs"}
        The batch system.
    partition : str, optional
        SLURM partition (a comma-separated list is allowed) or PBS queue.
    account : str, optional
        Account / project charged for the jobs.
    time : str or datetime.time, optional
        Wall time per array task, ``"HH:MM:SS"``, hours may exceed 24.
    mem : str, optional
        Memory per array task, ``"4G"``, ``"500M"``, ``"1.5GB"``; K, M, G, T are binary units.
    ntasks : int, default 1
        MPI ranks per array task (>= 1); above 1 the engine runs under `launcher`.
    points_per_task : int, default 1
        Campaign points run one after the other by each array task (>= 1).
    modules : list of str, default ()
        Environment modules, ``module load``-ed in order before the task.
    setup : list of str, default ()
        Shell lines run after the modules, verbatim (one simple command each: no newline,
        command substitution, ``;``, ``&``, ``|``, here-document or unbalanced quote).
    launcher : str, optional
        MPI launcher command, default ``"srun"`` (SLURM) or ``"mpirun"`` (PBS); ``-n <ntasks>``
        is appended. Words of letters, digits and ``_ . , + = / : @ -``.
    template_dir : str or path, optional
        A folder searched before the packaged templates (``slurm.sh.j2``, ``pbs.sh.j2``,
        ``base.sh.j2``); must exist.
    """

    kind: str
    partition: str | None = None
    account: str | None = None
    time: str | None = None
    mem: str | None = None
    ntasks: int = 1
    points_per_task: int = 1
    modules: tuple[str, ...] = ()
    setup: tuple[str, ...] = ()
    launcher: str | None = None
    template_dir: Path | None = None

    def __post_init__(self) -> None:
        w = "executor."
        if not isinstance(self.kind, str) or self.kind not in KINDS:
            raise InputError(f"{w}kind: {self.kind!r} is not a valid option for a cluster executor; "
                             f"please choose one of {', '.join(map(repr, KINDS))}")
        values = {
            "partition": None if self.partition is None else _token(self.partition, w + "partition", "partition"),
            "account": None if self.account is None else _token(self.account, w + "account", "name"),
            "time": None if self.time is None else _time(self.time, w + "time"),
            "mem": None if self.mem is None else _mem(self.mem, w + "mem"),
            "ntasks": _integer(self.ntasks, w + "ntasks"),
            "points_per_task": _integer(self.points_per_task, w + "points_per_task"),
            "modules": _names(self.modules, w + "modules", "module"),
            "setup": tuple(_setup_line(line, f"{w}setup[{i}]")
                           for i, line in enumerate(_list(self.setup, w + "setup"))),
            "launcher": None if self.launcher is None else _launcher(self.launcher, w + "launcher"),
            "template_dir": None if self.template_dir is None else _template_dir(self.template_dir),
        }
        for name, value in values.items():
            object.__setattr__(self, name, value)

    @classmethod
    def from_table(cls, table: Mapping[str, Any], *, base_dir: str | os.PathLike | None = None,
                   extra_keys: tuple[str, ...] = ()) -> BatchSettings:
        """Validate a campaign's ``[executor]`` table (a dict as parsed by `tomllib`).

        Parameters
        ----------
        table : mapping
            The ``[executor]`` table. Unknown keys are errors.
        base_dir : str or path, optional
            Folder a relative ``template_dir`` is relative to (the campaign file's folder);
            default the current directory.
        extra_keys : tuple of str
            Keys the caller handles itself (e.g. the local executor's ``jobs``): skipped here.

        Returns
        -------
        BatchSettings

        Raises
        ------
        InputError
            Naming the key path (``executor.time``) and the expected type or range.
        """
        if not isinstance(table, Mapping):
            raise InputError(f"executor: expected a table, got {_describe(table)}")
        known = [f.name for f in fields(cls)]
        unknown = [k for k in table if k not in known and k not in extra_keys]
        if unknown:
            raise InputError(f"executor.{unknown[0]}: unknown key; valid keys are {', '.join(known)}")
        if "kind" not in table:
            raise InputError(f"executor.kind: missing; please choose one of {', '.join(map(repr, KINDS))}")
        values = {k: v for k, v in table.items() if k in known}
        if values.get("template_dir") is not None:
            rel = _token(_fspath(values["template_dir"], "executor.template_dir"),
                         "executor.template_dir", "relpath")
            values["template_dir"] = Path(base_dir or ".") / rel
        return cls(**values)

    @property
    def time_seconds(self) -> int | None:
        """Wall time in seconds, or None when unset (the scheduler's default applies)."""
        if self.time is None:
            return None
        h, m, s = (int(x) for x in self.time.split(":"))
        return 3600 * h + 60 * m + s

    @property
    def mem_mib(self) -> int | None:
        """Memory per array task in MiB (SLURM's ``M``), or None when unset."""
        return None if self.mem is None else int(self.mem[:-1])

    @property
    def launcher_prefix(self) -> str:
        """What ``GRANOPACK_LAUNCHER`` is set to: empty for one rank, else ``"<launcher> -n N"``."""
        if self.ntasks == 1:
            return ""
        return f"{self.launcher or _DEFAULT_LAUNCHER[self.kind]} -n {self.ntasks}"


def _list(value: Any, where: str) -> tuple:
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise InputError(f"{where}: expected a list of strings, got {_describe(value)}")
    return tuple(value)


def _fspath(value: Any, where: str) -> str:
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    return _string(value, where, "a folder path")


def _template_dir(value: Any) -> Path:
    where = "executor.template_dir"
    text = _token(_fspath(value, where), where, "relpath")
    path = Path(text).absolute()
    if not path.is_dir():
        raise InputError(f"{where}: no such folder: {path}")
    return path


# --------------------------------------------------------------------------------------------
# Rendering


def array_size(n_points: int, points_per_task: int) -> int:
    """Number of array tasks for ``n_points`` points in chunks of ``points_per_task``."""
    return -(-_integer(n_points, "n_points") // _integer(points_per_task, "points_per_task"))


@lru_cache(maxsize=8)
def _environment(template_dir: Path | None) -> jinja2.Environment:
    packaged = jinja2.PackageLoader("granopack.templates", "batch")
    loaders: list[jinja2.BaseLoader] = []
    if template_dir is not None:
        loaders.append(jinja2.FileSystemLoader(str(template_dir)))
    # The packaged templates are also reachable as "granopack/<name>", so a user's slurm.sh.j2
    # can extend the packaged one and override a single block.
    loaders += [jinja2.PrefixLoader({"granopack": packaged}), packaged]
    env = jinja2.Environment(
        loader=jinja2.ChoiceLoader(loaders),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )
    env.filters["shquote"] = lambda value: shlex.quote(str(value))
    return env


def render_batch_script(settings: BatchSettings, *, job_name: str, campaign_dir: str | os.PathLike,
                        n_points: int, python: str | os.PathLike, log_dir: str | os.PathLike) -> str:
    """Render the job-array script that runs a campaign's points on a cluster.

    Parameters
    ----------
    settings : BatchSettings
        Validated ``[executor]`` settings; ``settings.kind`` picks ``<kind>.sh.j2``.
    job_name : str
        Scheduler job name, letters, digits and ``_ . -`` (at most 64), e.g. the campaign name.
    campaign_dir : str or path
        Absolute path of the campaign folder, passed to ``campaign-task``; the task's cwd.
    n_points : int
        Number of campaign points (>= 1); the array has ``ceil(n_points / points_per_task)``
        tasks, indices ``0 .. size-1``.
    python : str or path
        Absolute path of the interpreter the tasks run (normally `sys.executable` of the
        submitting installation; not resolved, so a venv's symlink stays a venv).
    log_dir : str or path
        Absolute path of the folder for the per-task logs
        ``<job_name>_<job id>_<array index>.log``. It must exist before submission (SLURM does
        not create it).

    Returns
    -------
    str
        The script text.

    Raises
    ------
    InputError
        A value outside its alphabet or range; the message names the keyword.
    """
    if not isinstance(settings, BatchSettings):
        raise InputError(f"settings: expected BatchSettings, got {_describe(settings)}")
    n_tasks = array_size(n_points, settings.points_per_task)
    context = {
        "kind": settings.kind,
        "job_name": _token(job_name, "job_name", "job"),
        "campaign_dir": _abs_path(campaign_dir, "campaign_dir"),
        "log_dir": _abs_path(log_dir, "log_dir").rstrip("/") or "/",
        "python": _abs_path(python, "python"),
        "n_points": n_points,
        "n_tasks": n_tasks,
        "last_index": n_tasks - 1,
        "points_per_task": settings.points_per_task,
        "ntasks": settings.ntasks,
        "launcher": settings.launcher_prefix,
        "partition": settings.partition,
        "account": settings.account,
        "time": settings.time,
        "mem": settings.mem,
        "mem_mib": settings.mem_mib,
        "modules": settings.modules,
        "setup": settings.setup,
    }
    env = _environment(settings.template_dir)
    try:
        template = env.get_template(f"{settings.kind}.sh.j2")
        return template.render(context)
    except jinja2.TemplateError as exc:
        where = f" ({exc.filename}:{exc.lineno})" if getattr(exc, "lineno", None) else ""
        raise InputError(f"batch template {settings.kind}.sh.j2{where}: {exc}") from None


# --------------------------------------------------------------------------------------------
# Scheduler commands


def _kind(kind: Any) -> str:
    if kind not in KINDS:
        raise InputError(f"kind: {kind!r} is not a valid option; please choose one of "
                         f"{', '.join(map(repr, KINDS))}")
    return kind


def _job_id(job_id: Any, kind: str) -> str:
    pattern = r"\d+(_\d+)?" if kind == "slurm" else r"\d+(\[\d*\])?(\.[A-Za-z0-9_.-]+)?"
    if not isinstance(job_id, str) or not re.fullmatch(pattern, job_id):
        raise InputError(f"job_id: not a {kind} job id: {job_id!r}")
    return job_id


def _run(argv: list[str], kind: str, env: Mapping[str, str] | None,
         cwd: str | None = None, timeout: float = 60) -> subprocess.CompletedProcess:
    path = (env or os.environ).get("PATH", os.defpath)
    if shutil.which(argv[0], path=path) is None:
        raise SchedulerError(f"{argv[0]} not found on PATH: {_INSTALL_HINT[kind]}")
    try:
        return subprocess.run(argv, capture_output=True, text=True, timeout=timeout,
                              env=None if env is None else dict(env), cwd=cwd)
    except subprocess.TimeoutExpired:
        raise SchedulerError(f"{' '.join(argv)}: no answer within {timeout:g} s") from None


def _last_line(text: str) -> str:
    """The last non-empty line of a command's output, without its ``sbatch: error:`` prefix."""
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    if not lines:
        return "(no message)"
    return re.sub(r"^[a-z]+: error: ", "", lines[-1])


def submit(script_path: str | os.PathLike, kind: str, *, indices: Sequence[int] | None = None,
           env: Mapping[str, str] | None = None) -> str:
    """Submit a batch script: ``sbatch --parsable SCRIPT`` or ``qsub SCRIPT``.

    Parameters
    ----------
    script_path : str or path
        The rendered script; submitted from its own folder.
    kind : {"slurm", "pbs"}
    indices : sequence of int, optional
        SLURM only: submit just these array indices (``sbatch --array=1,4-6``, which overrides
        the script's ``--array``), e.g. the failed and missing tasks on a resubmission. For PBS,
        resubmit the whole script (PBS Pro's ``-J`` takes no index list); tasks skip points
        already done.
    env : mapping, optional
        Environment for the command (e.g. with ``SLURM_CONF``); default the current one.

    Returns
    -------
    str
        The job id: ``"1234"`` for SLURM, ``"1234[].server"`` for a PBS array.

    Raises
    ------
    SchedulerError
        The command is missing (the message says what to install) or refused the script
        (the scheduler's own message).
    """
    kind = _kind(kind)
    path = Path(script_path)
    if not path.is_file():
        raise InputError(f"script_path: no such file: {path}")
    if kind == "slurm":
        argv = ["sbatch", "--parsable"]
        if indices is not None:
            argv.append(f"--array={_index_ranges(indices)}")
        argv.append(str(path))
    else:
        if indices is not None:
            raise InputError("indices: PBS Pro's -J takes a range, not a list of indices; "
                             "resubmit the whole script (tasks skip points already done)")
        argv = ["qsub", str(path)]
    proc = _run(argv, kind, env, cwd=str(path.parent.absolute()))
    if proc.returncode != 0:
        raise SchedulerError(f"{argv[0]} refused {path}: {_last_line(proc.stderr or proc.stdout)}")
    out = _last_line(proc.stdout)
    job_id = out.split(";")[0] if kind == "slurm" else out
    try:
        return _job_id(job_id, kind)
    except InputError:
        raise SchedulerError(f"{argv[0]} printed no job id for {path}: {proc.stdout.strip()!r}") from None


def _index_ranges(indices: Sequence[int]) -> str:
    """``[0, 1, 2, 5, 7, 8]`` -> ``"0-2,5,7-8"`` (sorted, duplicates dropped)."""
    if isinstance(indices, (str, bytes)) or not isinstance(indices, Sequence) or not indices:
        raise InputError(f"indices: expected a non-empty list of array indices, got {indices!r}")
    values = sorted({_integer(i, "indices", lo=0) for i in indices})
    parts: list[str] = []
    start = prev = values[0]
    for value in values[1:] + [None]:
        if value is not None and value == prev + 1:
            prev = value
            continue
        parts.append(str(start) if start == prev else f"{start}-{prev}")
        if value is not None:
            start = prev = value
    return ",".join(parts)


_PBS_STATES = {"Q": "PENDING", "W": "PENDING", "T": "PENDING", "H": "HELD", "S": "SUSPENDED",
               "U": "SUSPENDED", "R": "RUNNING", "B": "RUNNING", "E": "COMPLETING", "M": "PENDING"}


def queue_state(job_id: str, kind: str, *, env: Mapping[str, str] | None = None) -> dict[int, str]:
    """States of a job array's tasks, as the scheduler knows them now.

    SLURM: ``squeue -h -r -t all -j ID -o "%K %T"``. Finished tasks stay listed only for the
    controller's ``MinJobAge`` (300 s by default); after that the job is gone and the result
    is ``{}``. So read outcomes from the tasks' own results and logs; use this for the
    queued / running counts (`QUEUED_STATES`, `RUNNING_STATES`).
    PBS (untested here, no server): ``qstat -t -x -f ID``, states mapped to SLURM's names
    (Q -> PENDING, R -> RUNNING, F/X -> COMPLETED or FAILED from ``Exit_status``, ...).

    Parameters
    ----------
    job_id : str
        As returned by `submit`.
    kind : {"slurm", "pbs"}
    env : mapping, optional
        Environment for the command.

    Returns
    -------
    dict of int to str
        Array index -> state, e.g. ``{0: "COMPLETED", 1: "RUNNING", 2: "PENDING"}``.
        A job that is not an array appears as index 0.

    Raises
    ------
    SchedulerError
        The command is missing or the scheduler cannot be reached.
    """
    kind = _kind(kind)
    job_id = _job_id(job_id, kind)
    if kind == "slurm":
        proc = _run(["squeue", "-h", "-r", "-t", "all", "-j", job_id, "-o", "%K %T"], kind, env)
        if proc.returncode != 0:
            if "Invalid job id" in proc.stderr:
                return {}
            raise SchedulerError(f"squeue -j {job_id}: {_last_line(proc.stderr)}")
        states: dict[int, str] = {}
        for line in proc.stdout.splitlines():
            parts = line.split()
            if len(parts) != 2:
                continue
            index, state = parts
            states[int(index) if index.isdigit() else 0] = state
        return states
    proc = _run(["qstat", "-t", "-x", "-f", job_id], kind, env)
    if proc.returncode != 0:
        if "Unknown Job Id" in proc.stderr or "Job has finished" in proc.stderr:
            return {}
        raise SchedulerError(f"qstat {job_id}: {_last_line(proc.stderr)}")
    return _parse_qstat(proc.stdout)


def _parse_qstat(text: str) -> dict[int, str]:
    """``qstat -t -f`` blocks -> index -> state (the array parent ``123[]`` is skipped)."""
    states: dict[int, str] = {}
    for block in re.split(r"\n(?=Job Id:)", text.strip()):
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
            states[key] = _PBS_STATES.get(letter, letter)
    return states


def cancel(job_id: str, kind: str, *, env: Mapping[str, str] | None = None) -> None:
    """Cancel a job (every task of an array): ``scancel ID`` or ``qdel ID``.

    Cancelling a job that has already finished, or that the scheduler no longer knows, is not
    an error.

    Raises
    ------
    SchedulerError
        The command is missing or refused for another reason.
    """
    kind = _kind(kind)
    job_id = _job_id(job_id, kind)
    argv = ["scancel", job_id] if kind == "slurm" else ["qdel", job_id]
    proc = _run(argv, kind, env)
    message = proc.stderr + proc.stdout
    harmless = ("already completing or completed", "Invalid job id", "Unknown Job Id",
                "Job has finished")
    if proc.returncode != 0 and not any(h in message for h in harmless):
        raise SchedulerError(f"{argv[0]} {job_id}: {_last_line(message)}")


def task_log(log_dir: str | os.PathLike, index: int) -> Path | None:
    """The newest log of array task ``index`` in ``log_dir``, or None if it has none yet.

    Logs are named ``<job_name>_<job id>_<array index>.log``; a resubmission writes a new
    file (a higher job id), the newest is the one returned.
    """
    index = _integer(index, "index", lo=0)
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
