"""Run YADE (Debian's ``yade``, 2023.02a) on a rendered Lubachevsky–Stillinger script.

``yade -j 1 -n -x script.py`` in the run folder: headless, one thread (byte-identical output
for a seed), exit at the end of the script; stdout and stderr go to ``yade.log``. YADE runs on
Debian's own python3, so the environment is cleaned of anything that would point it at a
virtual environment, and its home (IPython history, matplotlib cache) is a scratch folder inside
the run folder, removed afterwards. A numerical explosion makes YADE hang without an error: the
script watches the kinetic energy, and the wall-clock timeout catches the rest.
"""
from __future__ import annotations

import os
import re
import shutil

from granopack.engines import GrowthParameters

from .base import (
    DUMP_NAME, RunResult, check_outcome, find_binary, prepare_run_dir, run_process, verify_packing,
)
from .lammps import _check_timeout

__all__ = ["run_yade", "yade_command"]

LOG_NAME = "yade.log"
SCRATCH_NAME = ".yade-home"

# our script's 'ERROR: ...', the last line of a Python traceback, a C++ assertion
_FAILURE = re.compile(
    r"^(ERROR\b.*|(?:[\w.]+(?:Error|Exception)|KeyboardInterrupt)(?::.*)?|.*Assertion `.*)$", re.MULTILINE
)

# variables that would make Debian's python3 import a virtual environment's packages
_FOREIGN = ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "VIRTUAL_ENV", "PYTHONUSERBASE")


def yade_command(script: str, *, yade: str = "yade") -> list[str]:
    """The argument list that runs `script` (a name inside the run folder) with YADE.

    Raises
    ------
    EngineNotFoundError
        When ``yade`` is missing (naming Debian's ``yade`` package).
    """
    return [find_binary(yade, "yade"), "-j", "1", "-n", "-x", script]


def run_yade(
    params: GrowthParameters,
    run_dir,
    *,
    timeout: float = 600.0,
    template_dir=None,
    verify: bool = True,
    yade: str = "yade",
) -> RunResult:
    """Render the YADE script into `run_dir` and run it there.

    Parameters
    ----------
    params : GrowthParameters
    run_dir : path-like
        The run folder, created if missing; the only place written (``script.py``,
        ``yade.log``, ``final.dump``, ``parameters.json``, and ``traj.dump`` if asked for).
    timeout : float
        Wall-clock limit in seconds; the process group is killed when it is reached.
    template_dir : path-like, optional
        The user's template folder, searched before granopack's.
    verify : bool
        Read ``final.dump`` back and check Φ and the largest overlap with granopack's own
        KD-tree (default True).
    yade : str
        Name or path of the binary.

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
    timeout = _check_timeout(timeout)
    command = yade_command("script.py", yade=yade)
    folder, input_path = prepare_run_dir(run_dir, "yade", params, template_dir=template_dir)
    log = folder / LOG_NAME
    scratch = folder / SCRATCH_NAME
    shutil.rmtree(scratch, ignore_errors=True)
    scratch.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in _FOREIGN}
    env |= {
        "OMP_NUM_THREADS": "1",
        "PYTHONUNBUFFERED": "1",
        "PYTHONDONTWRITEBYTECODE": "1",
        "HOME": str(scratch),
        "IPYTHONDIR": str(scratch / "ipython"),
        "MPLCONFIGDIR": str(scratch / "matplotlib"),
        "XDG_CACHE_HOME": str(scratch / "cache"),
        "XDG_CONFIG_HOME": str(scratch / "config"),
    }
    env.pop("DISPLAY", None)
    try:
        rc, wall = run_process(command, cwd=folder, log_path=log, timeout=timeout, engine="yade", env=env)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    text = log.read_text(encoding="utf-8", errors="replace")
    report = check_outcome(engine="yade", params=params, run_dir=folder, log_path=log, rc=rc, text=text,
                           error_lines=_FAILURE.findall(text))
    result = RunResult("yade", params, folder, input_path, log, folder / DUMP_NAME, tuple(command), rc, wall, report)
    return verify_packing(result) if verify else result
