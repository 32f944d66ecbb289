"""Engine runners: run any engine of `granopack.engines.ENGINES` in a run folder (`granopack.runners`
once installed; the folder stays `runners/` at the top of the repository).

>>> from granopack.engines import GrowthParameters
>>> from granopack.runners import run
>>> result = run("lammps", GrowthParameters(n=1000, phi=0.742, seed=1), "results/ls-1000")
>>> result.phi, result.max_overlap_rs            # granopack's own check of final.dump

``run_lammps(params, run_dir, ...)`` and ``run_yade(...)`` are ``run`` with the engine given.
The skeleton is ``runners/base.py``; what differs between engines is their record in
``granopack/engines.py``. Arrows: ``runners`` imports ``granopack``; ``granopack`` imports
``runners`` only where a run is started (``granopack.execute``, ``granopack.cli.run``).
"""
from __future__ import annotations

from functools import partial

from .base import (
    DUMP_NAME,
    EngineError,
    EngineFailedError,
    EngineNotFoundError,
    EngineTimeoutError,
    RelaxationError,
    RunResult,
    earlier_outputs,
    run,
    verify_packing,
)

__all__ = [
    "DUMP_NAME",
    "EngineError",
    "EngineFailedError",
    "EngineNotFoundError",
    "EngineTimeoutError",
    "RelaxationError",
    "RunResult",
    "earlier_outputs",
    "run",
    "run_lammps",
    "run_yade",
    "verify_packing",
]

run_lammps = partial(run, "lammps")
run_yade = partial(run, "yade")
