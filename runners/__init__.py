"""Engine runners: launch `lmp` and `yade` in a run folder (`granopack.runners` once installed).

>>> from granopack.engines import GrowthParameters
>>> from granopack.runners import run
>>> result = run("lammps", GrowthParameters(n=1000, phi=0.742, seed=1), "results/ls-1000")
>>> result.phi, result.max_overlap_rs            # granopack's own check of final.dump
"""
from __future__ import annotations

from granopack.engines import ENGINES, GrowthParameters
from granopack.errors import InputError

from .base import (
    DUMP_NAME,
    EngineError,
    EngineFailedError,
    EngineNotFoundError,
    EngineTimeoutError,
    RelaxationError,
    RunResult,
    verify_packing,
)
from .lammps import run_lammps
from .yade import run_yade

__all__ = [
    "DUMP_NAME",
    "EngineError",
    "EngineFailedError",
    "EngineNotFoundError",
    "EngineTimeoutError",
    "RelaxationError",
    "RunResult",
    "run",
    "run_lammps",
    "run_yade",
    "verify_packing",
]


def run(engine: str, params: GrowthParameters, run_dir, *, np: int = 1, timeout: float = 600.0,
        template_dir=None, verify: bool = True) -> RunResult:
    """Run one packing with `engine` in `run_dir`: :func:`run_lammps` or :func:`run_yade`.

    `np` (MPI ranks) applies to LAMMPS only; YADE always runs one thread.
    """
    if engine == "lammps":
        return run_lammps(params, run_dir, np=np, timeout=timeout, template_dir=template_dir, verify=verify)
    if engine == "yade":
        if np != 1:
            raise InputError(f"np = {np!r}: YADE runs one thread only (its multi-thread runs are not reproducible)")
        return run_yade(params, run_dir, timeout=timeout, template_dir=template_dir, verify=verify)
    raise InputError(f"engine {engine!r} is not a valid option. Please choose one of {', '.join(ENGINES)}")
