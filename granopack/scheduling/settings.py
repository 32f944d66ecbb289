"""Validated ``[executor]`` settings of a cluster campaign, and the batch script they render.

Everything that reaches a script is validated first, here: names come from a small safe
alphabet (`granopack._checks.token`), paths are absolute and free of shell metacharacters, and
the templates are rendered by `granopack._templating` (``StrictUndefined``, a ``shquote``
filter for every value outside a scheduler directive).
"""
from __future__ import annotations

import datetime
import math
import os
import re
import shlex
from dataclasses import MISSING, dataclass, field, fields
from functools import partial
from pathlib import Path
from typing import Any, Mapping

from .. import _checks
from .._checks import Alphabet
from ..errors import InputError
from .base import BATCH_SYSTEMS, batch_system

__all__ = ["BatchSettings", "array_size", "render_batch_script"]

# Safe alphabets. Every one excludes whitespace, quotes and the shell metacharacters
# $ ` ; & | < > ( ) \ * ? [ ] { } ~ ! # and the SLURM filename pattern character %.
NAME = Alphabet("letters, digits and _ . + -", r"A-Za-z0-9_.+\-", r"A-Za-z0-9")
PARTITION = Alphabet("letters, digits and _ . , + -", r"A-Za-z0-9_.,+\-", r"A-Za-z0-9")
MODULE = Alphabet("letters, digits and _ . + / @ : = -", r"A-Za-z0-9_.+/@:=\-", r"A-Za-z0-9")
JOB = Alphabet("letters, digits and _ . - (at most 64, starting with a letter or digit)",
               r"A-Za-z0-9_.\-", r"A-Za-z0-9", 64)
PATH = Alphabet("letters, digits and _ . + @ = / -", r"A-Za-z0-9_.+@=/\-", r"/")
RELPATH = Alphabet("letters, digits and _ . + @ = / -", r"A-Za-z0-9_.+@=/\-", r"A-Za-z0-9_.+@=/\-")
WORD = Alphabet("letters, digits and _ . , + = / : @ -", r"A-Za-z0-9_.,+=/:@\-", r"A-Za-z0-9_.,+=/:@\-")

_TIME = re.compile(r"(\d{1,4}):([0-5]\d):([0-5]\d)")
_MEM = re.compile(r"(\d+(?:\.\d+)?)([KMGT])(?:i?B)?", re.IGNORECASE)
_MEM_MIB = {"K": 1 / 1024, "M": 1, "G": 1024, "T": 1024 * 1024}
# In a setup line (deliberately shell): command substitution, command chaining, pipes,
# here-documents and process substitution are refused; one simple command per line.
_SETUP_REFUSED = ("`", "$(", ";", "&", "|", "<<", "<(", ">(")


def _time(value: Any, key: str) -> str:
    """Wall time: ``"HH:MM:SS"`` (hours may exceed 24) or a TOML time; re-emitted zero-padded."""
    if isinstance(value, datetime.time):
        h, m, s = value.hour, value.minute, value.second
    else:
        match = _TIME.fullmatch(_checks.string(value, key))
        if not match:
            raise InputError(f'{key}: expected a wall time "HH:MM:SS" (minutes and seconds < 60), '
                             f"got {value!r}", key=key)
        h, m, s = (int(g) for g in match.groups())
    if h == m == s == 0:
        raise InputError(f'{key}: expected a wall time > 0 "HH:MM:SS", got {value!r}', key=key)
    return f"{h:02d}:{m:02d}:{s:02d}"


def _mem(value: Any, key: str) -> str:
    """Memory per job, ``"4G"``, ``"500M"``, ``"1.5GB"`` (binary units); re-emitted in MiB."""
    expected = 'a memory size like "4G" or "500M" (units K, M, G, T)'
    match = _MEM.fullmatch(_checks.string(value, key))
    if not match:
        raise InputError(f"{key}: expected {expected}, got {value!r}", key=key)
    mib = math.ceil(float(match.group(1)) * _MEM_MIB[match.group(2).upper()])
    if mib < 1:
        raise InputError(f"{key}: expected a memory size > 0, got {value!r}", key=key)
    return f"{mib}M"


def _setup_line(value: Any, key: str) -> str:
    """One shell line of ``setup``: see the policy in docs/cluster.md."""
    line = _checks.string(value, key, allow_empty=True)
    for c in line:
        if c == "\n" or c == "\r":
            raise InputError(f"{key}: a setup line cannot contain a newline (give one line per "
                             f"list item), got {line!r}", key=key)
        if (ord(c) < 32 and c != "\t") or ord(c) == 127:
            raise InputError(f"{key}: control character {c!r} is not allowed, got {line!r}", key=key)
    for bad in _SETUP_REFUSED:
        if bad in line:
            raise InputError(
                f"{key}: {bad!r} is not allowed in a setup line (one simple command per line: "
                f"no command substitution, ';', '&', '|', here-documents or process substitution), "
                f"got {line!r}", key=key)
    try:
        shlex.split(line, comments=True)
    except ValueError as exc:  # unbalanced quote, trailing backslash (a line continuation)
        raise InputError(f"{key}: not a complete shell line ({exc}), got {line!r}", key=key) from None
    return line


def _launcher(value: Any, key: str) -> str:
    text = _checks.string(value, key, allow_empty=True)
    words = text.split(" ")
    if not text.strip() or any(w == "" for w in words):
        raise InputError(f"{key}: expected words separated by single spaces, got {text!r}", key=key)
    for word in words:
        _checks.token(word, key, WORD)
    return text


def _strings(value: Any, key: str) -> tuple:
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise InputError(f"{key} must be a list of strings, got {value!r} ({type(value).__name__})", key=key)
    return tuple(value)


def _fspath(value: Any, key: str) -> str:
    return os.fspath(value) if isinstance(value, os.PathLike) else _checks.string(value, key)


def _abs_path(value: Any, key: str) -> str:
    text = _fspath(value, key)
    if not text.startswith("/"):
        raise InputError(f"{key}: expected an absolute path, got {text!r}", key=key)
    return _checks.token(text, key, PATH)


def _template_dir(value: Any, key: str) -> Path:
    path = Path(_checks.token(_fspath(value, key), key, RELPATH)).absolute()
    if not path.is_dir():
        raise InputError(f"{key}: no such folder: {path}", key=key)
    return path


def _python(value: Any, key: str) -> str:
    """The tasks' interpreter: an absolute path, or a bare command name found on the node's PATH."""
    text = _fspath(value, key)
    return _abs_path(text, key) if "/" in text else _checks.token(text, key, NAME)


def _optional(check, *args):
    """``check(value, key, *args)``, with None meaning "not set"."""
    return lambda value, key: None if value is None else check(value, key, *args)


def _setting(help: str, check, default: Any = None, *, range: str) -> Any:
    """A field of `BatchSettings` with its declaration: ``check(value, key) -> value``, the
    accepted values in words (``range``) and one line of meaning (``help``), which
    docs/campaign.md is generated from (`granopack.campaign.schema`)."""
    return field(default=default, metadata={"help": help, "check": check, "range": range})


def _word_list(alphabet: Alphabet):
    return lambda value, key: tuple(_checks.token(m, f"{key}[{i}]", alphabet) for i, m in enumerate(_strings(value, key)))


def _setup_lines(value: Any, key: str) -> tuple:
    return tuple(_setup_line(line, f"{key}[{i}]") for i, line in enumerate(_strings(value, key)))


@dataclass(frozen=True)
class BatchSettings:
    """Validated batch settings: the ``[executor]`` table of a campaign for a cluster.

    Build it with `BatchSettings.from_table` from the parsed TOML table, or directly with
    keywords (same validation). Values are normalised: ``time`` becomes ``"HH:MM:SS"``,
    ``mem`` becomes MiB (``"4G"`` -> ``"4096M"``), lists become tuples. Each field declares
    its check, its accepted values and its meaning (the table of docs/campaign.md).

    Parameters
    ----------
    kind : str
        The batch system, a name registered in `granopack.scheduling.BATCH_SYSTEMS`
        (``"slurm"``, ``"pbs"``).
    partition : str, optional
        SLURM partition (a comma-separated list is allowed) or PBS queue.
    account : str, optional
        Account / project charged for the jobs.
    time : str or datetime.time, optional
        Wall time per array task, ``"HH:MM:SS"``, hours may exceed 24.
    mem : str, optional
        Memory per array task, ``"4G"``, ``"500M"``, ``"1.5GB"``; K, M, G, T are binary units.
    ntasks : int, default 1
        MPI ranks per array task (>= 1), ``GRANOPACK_NTASKS``: above 1 the LAMMPS runner
        starts them with ``mpirun -np N`` (docs/cluster.md).
    points_per_task : int, default 1
        Campaign points run one after the other by each array task (>= 1).
    jobs : int, optional
        At most this many array tasks run at once (SLURM ``--array=0-9%N``); only for a
        batch system whose `BatchSystem.limits_running` is true (PBS: refused).
    modules : list of str, default ()
        Environment modules, ``module load``-ed in order before the task.
    setup : list of str, default ()
        Shell lines run after the modules, verbatim (one simple command each: no newline,
        command substitution, ``;``, ``&``, ``|``, here-document or unbalanced quote).
    launcher : str, optional
        MPI launcher command, default the system's (``"srun"`` for SLURM, ``"mpirun"`` for PBS);
        ``-n <ntasks>`` is appended and the result exported as ``GRANOPACK_LAUNCHER`` for site
        templates (the LAMMPS runner does not read it). Words of letters, digits and
        ``_ . , + = / : @ -``.
    python : str, optional
        The interpreter the tasks run granopack with: an absolute path, or a command name
        looked up on the compute node's PATH after `modules` and `setup` (``"python3"``).
        Default the interpreter that submits (`render_batch_script`'s ``python``).
    template_dir : str or path, optional
        A folder searched before the packaged templates (``slurm.sh.j2``, ``pbs.sh.j2``,
        ``base.sh.j2``); must exist.
    """

    kind: str = _setting("the batch system that runs the array", lambda v, k: batch_system(v, k).name, MISSING,
                         range="a registered batch system")
    partition: str | None = _setting("SLURM partition (a comma list) or PBS queue; unset: the scheduler's default",
                                     _optional(_checks.token, PARTITION), range=PARTITION.description)
    account: str | None = _setting("account / project charged; unset: the scheduler's default",
                                   _optional(_checks.token, NAME), range=NAME.description)
    time: str | None = _setting("wall time per array task, hours may exceed 24; unset: the scheduler's default",
                                _optional(_time), range='"HH:MM:SS" or a TOML time, > 0, MM and SS < 60')
    mem: str | None = _setting("memory per array task; unset: the scheduler's default", _optional(_mem),
                               range='"4G", "500M", "1.5GB" (K, M, G, T binary), > 0')
    ntasks: int = _setting("MPI ranks of the engine per array task (above 1: mpirun -np N, docs/cluster.md)",
                           partial(_checks.integer, lo=1), 1, range=">= 1")
    points_per_task: int = _setting("campaign points run one after the other by each array task",
                                    partial(_checks.integer, lo=1), 1, range=">= 1")
    jobs: int | None = _setting("at most this many array tasks run at once (SLURM --array=...%N; refused for PBS); "
                                "unset: as many as the scheduler allows",
                                _optional(_checks.integer, 1, 1024), range="in [1, 1024]")
    modules: tuple[str, ...] = _setting("environment modules, module load-ed in order before the task",
                                        _word_list(MODULE), (), range=MODULE.description)
    setup: tuple[str, ...] = _setting("shell lines run after the modules, verbatim (docs/cluster.md)",
                                      _setup_lines, (), range="one simple shell command per line")
    launcher: str | None = _setting('MPI launcher when ntasks > 1, "-n NTASKS" appended, exported as GRANOPACK_LAUNCHER '
                                    "(the LAMMPS runner does not read it yet: docs/cluster.md); unset: the system's "
                                    "(srun / mpirun)", _optional(_launcher), range=WORD.description + ", single spaces")
    python: str | None = _setting("the interpreter the tasks run granopack with (a path the compute nodes see, or "
                                  "a command on their PATH after modules and setup); unset: the one that submits",
                                  _optional(_python), range="an absolute path, or a command name")
    template_dir: Path | None = _setting("a folder of batch templates searched first (relative to the campaign file)",
                                         _optional(_template_dir), range="an existing folder")

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, f.metadata["check"](getattr(self, f.name), "executor." + f.name))
        if self.jobs is not None and not batch_system(self.kind).limits_running:
            raise InputError(f"executor.jobs: {self.kind} arrays take no limit of running tasks here; remove "
                             f"executor.jobs (or add the directive in a site template, docs/cluster.md)",
                             key="executor.jobs")

    @classmethod
    def from_table(cls, table: Mapping[str, Any], *, base_dir: str | os.PathLike | None = None) -> BatchSettings:
        """Validate a campaign's ``[executor]`` table (a dict as parsed by `tomllib`).

        Parameters
        ----------
        table : mapping
            The ``[executor]`` table. Unknown keys are errors.
        base_dir : str or path, optional
            Folder a relative ``template_dir`` is relative to (the campaign file's folder);
            default the current directory.

        Returns
        -------
        BatchSettings

        Raises
        ------
        InputError
            Naming the key path (``executor.time``, also as ``exc.key``) and what was expected.
        """
        if not isinstance(table, Mapping):
            raise InputError(f"executor must be a table, got {table!r} ({type(table).__name__})", key="executor")
        known = [f.name for f in fields(cls)]
        unknown = [k for k in table if k not in known]
        if unknown:
            raise InputError(f"executor.{unknown[0]}: unknown key; valid keys are {', '.join(known)}",
                             key=f"executor.{unknown[0]}")
        if "kind" not in table:
            raise InputError(f"executor.kind: missing; please choose one of {', '.join(BATCH_SYSTEMS)}",
                             key="executor.kind")
        values = dict(table)
        if values.get("template_dir") is not None:
            key = "executor.template_dir"
            values["template_dir"] = Path(base_dir or ".") / _checks.token(_fspath(values["template_dir"], key),
                                                                         key, RELPATH)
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
    def scheduler_defaults(self) -> tuple[str, ...]:
        """The resource keys left unset (of partition, account, time, mem): for them the
        scheduler's (or the site's) defaults apply."""
        return tuple(k for k in ("partition", "account", "time", "mem") if getattr(self, k) is None)

    @property
    def launcher_prefix(self) -> str:
        """What ``GRANOPACK_LAUNCHER`` is set to: empty for one rank, else ``"<launcher> -n N"``."""
        if self.ntasks == 1:
            return ""
        return f"{self.launcher or batch_system(self.kind).default_launcher} -n {self.ntasks}"


def array_size(n_points: int, points_per_task: int) -> int:
    """Number of array tasks for ``n_points`` points in chunks of ``points_per_task``."""
    return -(-_checks.integer(n_points, "n_points", lo=1) // _checks.integer(points_per_task, "points_per_task", lo=1))


def render_batch_script(settings: BatchSettings, *, job_name: str, campaign_dir: str | os.PathLike,
                        n_points: int, python: str | os.PathLike, log_dir: str | os.PathLike) -> str:
    """Render the job-array script that runs a campaign's points on a cluster.

    Parameters
    ----------
    settings : BatchSettings
        Validated ``[executor]`` settings; the batch system's template (``<kind>.sh.j2``).
    job_name : str
        Scheduler job name, letters, digits and ``_ . -`` (at most 64), e.g. the campaign name.
    campaign_dir : str or path
        Absolute path of the campaign folder, passed to ``campaign-task``; the task's cwd.
    n_points : int
        Number of campaign points (>= 1); the array has ``ceil(n_points / points_per_task)``
        tasks, indices ``0 .. size-1``.
    python : str or path
        Absolute path of the interpreter the tasks run unless ``settings.python`` says
        otherwise (normally `sys.executable` of the submitting installation; not resolved, so
        a venv's symlink stays a venv). The script checks on the node, before the task, that
        it exists and imports granopack, and says so in the task's log if not.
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
        A value outside its alphabet or range, or a template error; the message names the
        keyword or the template.
    """
    if not isinstance(settings, BatchSettings):
        raise InputError(f"settings must be a BatchSettings, got {type(settings).__name__}", key="settings")
    n_tasks = array_size(n_points, settings.points_per_task)
    context = {
        "kind": settings.kind,
        "job_name": _checks.token(job_name, "job_name", JOB),
        "campaign_dir": _abs_path(campaign_dir, "campaign_dir"),
        "log_dir": _abs_path(log_dir, "log_dir").rstrip("/") or "/",
        "python": settings.python or _abs_path(python, "python"),
        "n_points": n_points,
        "n_tasks": n_tasks,
        "last_index": n_tasks - 1,
        "points_per_task": settings.points_per_task,
        "jobs": settings.jobs,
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
    from .. import _templating  # jinja2 only when a script is rendered (CLI start-up)

    env = _templating.environment(settings.template_dir, folder="batch")
    return _templating.render(env, batch_system(settings.kind).template, context)
