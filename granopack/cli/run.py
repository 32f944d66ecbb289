"""`granopack run`: generate a packing with an engine (LAMMPS, YADE), check it, analyse it and store it."""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .. import runners
from ..engines import DEFAULT_TIMEOUT_S, ENGINES, engine_command
from ..parameters import PHI_LOCAL_TOLERANCE
from ..runners.base import ANALYSIS_NAME, MAX_RANKS, MAX_TIMEOUT_S
from ._common import add_json_flag, number, print_json, print_table
from .render import add_parameter_arguments, parameters_from

#: The keys of `granopack run --json` required by the issue, then extras. The achieved fractions
#: are ``phi_global`` (Φ, from final.dump) and ``phi_mean`` (φ̄, granopack's tessellation of it);
#: the targets are ``phi_target`` and ``phi_local_target`` (one of them None).
JSON_KEYS = ("phi_global", "max_overlap_rs", "phi_mean", "phi_var", "s_mean_rs", "n_particles", "engine", "wall_s",
             "phi_target", "phi_local_target", "damping", "eta")


def add_parser(sub) -> None:
    p = sub.add_parser(
        "run",
        help="grow a packing with an engine (" + ", ".join(ENGINES) + "), check and analyse it, store it in a run "
        "folder",
        description="Render the Lubachevsky-Stillinger input, run the engine in the run folder (input, "
        "log, final.dump), check final.dump with granopack's own KD-tree (global phi, largest overlap), "
        "tessellate it and write packing.h5. Prints phi, the largest overlap / r_S, phi_mean, phi_var "
        "and s_mean / r_S. The growth stops at the global fraction (--phi) or when the mean local "
        f"fraction of the Laguerre cells reaches its target (--phi-local, within {PHI_LOCAL_TOLERANCE:g}). "
        "An engine failure (exit code, ERROR line, lost atoms, timeout, relaxation "
        "short of the tolerance) exits 1 with the tail of the engine's log.",
    )
    add_parameter_arguments(p, required=True)
    p.add_argument("--timeout", type=number(float, 0.0, MAX_TIMEOUT_S, lo_open=True), default=DEFAULT_TIMEOUT_S,
                   metavar="SEC",
                   help=f"wall-clock limit of the engine run, in seconds (default {DEFAULT_TIMEOUT_S:g})")
    mpi = [name for name, record in ENGINES.items() if record.supports_mpi]
    p.add_argument("--np", type=number(int, 1, MAX_RANKS), default=1, metavar="K",
                   help=f"MPI ranks, for {', '.join(mpi)} (default 1, the reproducible choice)")
    p.add_argument("--engine-command", metavar="WORDS", default=None,
                   help="the words that start the engine instead of the bare binary, e.g. 'mpirun -np 4 lmp_mpi' "
                   "or 'srun lmp' (split into words, never run by a shell; letters, digits and _ - . / = : , + @ %% "
                   "only); the engine's own arguments follow (default: the engine's binary on PATH)")
    p.add_argument("-o", "--output", metavar="DIR", default=None,
                   help="run folder (default results/<engine>-n<N>-phi<PHI>-mu<MU>-seed<K>, "
                   "philocal<PHI> with --phi-local)")
    add_json_flag(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..store import write_analysis

    start = time.perf_counter()
    params = parameters_from(args)
    command = None if args.engine_command is None else engine_command(args.engine_command, "--engine-command")
    target, value = params.target
    folder = Path(args.output) if args.output else Path(
        "results", f"{args.engine}-n{params.n}-{target.replace('_', '')}{value:g}-mu{params.mu:g}-seed{params.seed}"
    )
    try:
        result = runners.run(args.engine, params, folder, np=args.np, timeout=args.timeout,
                             template_dir=args.template_dir, command=command)
    except runners.EngineNotFoundError as exc:
        print(f"granopack run: error: {exc.reason}", file=sys.stderr)
        return 2
    except runners.EngineError as exc:
        print(f"granopack run: error: {exc}", file=sys.stderr)
        return 1
    analysis_start = time.perf_counter()
    pooled = result.stats()
    write_analysis(result.run_dir / ANALYSIS_NAME, pooled, parameters={
        "generator": "granopack run", "engine": result.engine, "growth": result.params.to_dict(),
        "max_overlap_rs": result.max_overlap_rs, "phi_global": result.phi,
    })
    summary = pooled.summary()
    end = time.perf_counter()
    out = {
        "phi_global": result.phi,
        "max_overlap_rs": result.max_overlap_rs,
        "phi_mean": summary["phi_mean"],
        "phi_var": summary["phi_var"],
        "s_mean_rs": summary["s_mean_rs"],
        "n_particles": params.n,
        "engine": result.engine,
        "wall_s": end - start,
        "phi_target": result.params.phi,
        "phi_local_target": result.params.phi_local,
        "damping": result.params.damping,
        "eta": result.params.eta,
        "engine_s": result.wall_s,
        "analysis_s": end - analysis_start,
        "run_dir": str(result.run_dir),
    }
    if args.json:
        print_json(out)
    else:
        print_table([
            ("engine", out["engine"]), ("particles", out["n_particles"]),
            ("target", f"{target} = {value:g}"), ("damping", f"{out['damping']}, eta = {out['eta']:g}"),
            ("phi (global)", out["phi_global"]), ("largest overlap / r_S", out["max_overlap_rs"]),
            ("phi_mean (φ̄)", out["phi_mean"]), ("phi_var (σ²)", out["phi_var"]),
            ("s_mean / r_S", out["s_mean_rs"]), ("wall time / s", out["wall_s"]),
            ("engine time / s", out["engine_s"]), ("run folder", out["run_dir"]),
        ])
    return 0
