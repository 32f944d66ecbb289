"""`granopack run`: generate a packing with an engine (LAMMPS, YADE), check it, analyse it and store it."""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .. import runners
from ..engines import DEFAULT_TIMEOUT_S, PROTOCOLS, engine_command
from ..errors import InputError
from ..parameters import PHI_LOCAL_TOLERANCE
from ..runners.base import ANALYSIS_NAME, MAX_RANKS, MAX_TIMEOUT_S
from ._common import add_json_flag, number, print_json, print_table
from .render import add_parameter_arguments, parameters_from

#: The keys of `granopack run --json` required by the issue, then extras. The achieved fractions
#: are ``phi_global`` (Φ, from final.dump) and ``phi_mean`` (φ̄, granopack's tessellation of it);
#: the targets are ``phi_target`` and ``phi_local_target`` (one of them None).
JSON_KEYS = ("phi_global", "max_overlap_rs", "phi_mean", "phi_var", "s_mean_rs", "n_particles", "engine", "wall_s",
             "phi_target", "phi_local_target", "damping", "eta")
#: What a run of several frames adds (``--protocol driven``, whose own keys replace the growth
#: targets and damping: ``Protocol.summary``): phi_mean and phi_var are then of the inner region
#: pooled over the frames.
FRAMES_KEYS = ("n_frames", "phi_global_mean", "wall_force_ratio", "wall_displacement", "escaped")


def add_parser(sub) -> None:
    p = sub.add_parser(
        "run",
        help="make a packing with an engine (--protocol " + " or ".join(PROTOCOLS) + "), check and analyse it, "
        "store it in a run folder",
        description="Render the engine input of the protocol (ls: Lubachevsky-Stillinger growth; driven: the "
        "paper's bumper-driven air table, cp or cv), run the engine in the run folder (input, log, final.dump; "
        "driven: every frame and walls.dat), check final.dump with granopack's own KD-tree (global phi, largest "
        "overlap; driven: escapes, the wall's force and position), tessellate it and write packing.h5. Prints phi, "
        "the largest overlap / r_S, phi_mean, phi_var and s_mean / r_S (driven: of the disks whose centres lie in "
        "the central 20% of the region, pooled over the frames). The growth stops at the global fraction (--phi) "
        f"or when the mean local fraction of the Laguerre cells reaches its target (--phi-local, within "
        f"{PHI_LOCAL_TOLERANCE:g}). An engine failure (exit code, ERROR line, lost atoms, timeout, relaxation "
        "short of the tolerance, a disk out of the region) exits 1 with the tail of the engine's log.",
    )
    add_parameter_arguments(p, required=True)
    p.add_argument("--timeout", type=number(float, 0.0, MAX_TIMEOUT_S, lo_open=True), default=DEFAULT_TIMEOUT_S,
                   metavar="SEC",
                   help=f"wall-clock limit of the engine run, in seconds (default {DEFAULT_TIMEOUT_S:g})")
    mpi = sorted({name for r in PROTOCOLS.values() for name, record in r.engines().items() if record.supports_mpi})
    p.add_argument("--np", type=number(int, 1, MAX_RANKS), default=1, metavar="K",
                   help=f"MPI ranks, for {', '.join(mpi)} (default 1, the reproducible choice)")
    p.add_argument("--engine-command", metavar="WORDS", default=None,
                   help="the words that start the engine instead of the bare binary, e.g. 'mpirun -np 4 lmp_mpi' "
                   "or 'srun lmp' (split into words, never run by a shell; letters, digits and _ - . / = : , + @ %% "
                   "only); the engine's own arguments follow (default: the engine's binary on PATH)")
    p.add_argument("-o", "--output", metavar="DIR", default=None,
                   help="run folder (default results/<engine>-n<N>-phi<PHI>-mu<MU>-seed<K>, "
                   "philocal<PHI> with --phi-local; driven: results/<engine>-driven-<cp|cv>-n<N>[-p<P>]-mu<MU>-seed<K>)")
    p.add_argument("--force", action="store_true",
                   help="replace the files of an earlier run in the run folder (refused otherwise)")
    add_json_flag(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..store import write_analysis

    start = time.perf_counter()
    params = parameters_from(args)
    command = None if args.engine_command is None else engine_command(args.engine_command, "--engine-command")
    protocol = PROTOCOLS[args.protocol]
    folder = Path(args.output) if args.output else Path("results", protocol.folder(params, args.engine))
    earlier = [] if args.force else runners.earlier_outputs(folder)
    if earlier:
        raise InputError(f"{folder} holds an earlier run ({', '.join(earlier)}); give --force to replace it or "
                         "choose another folder (-o)")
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
        "generator": "granopack run", "engine": result.engine, "protocol": protocol.name,
        protocol.parameters_key: result.params.to_dict(), "region": protocol.region,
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
        "protocol": protocol.name,
        "wall_s": end - start,
        **protocol.summary(result.params),
        "engine_s": result.wall_s,
        "analysis_s": end - analysis_start,
        "run_dir": str(result.run_dir),
    }
    rows = [("engine", out["engine"]), ("particles", out["n_particles"])]
    rows += protocol.rows(result.params)
    rows += [("phi (global)", out["phi_global"]), ("largest overlap / r_S", out["max_overlap_rs"]),
             ("phi_mean (φ̄)", out["phi_mean"]), ("phi_var (σ²)", out["phi_var"]), ("s_mean / r_S", out["s_mean_rs"])]
    if result.checked is not None:
        checked = {key: getattr(result.checked, key) for key in FRAMES_KEYS}
        out |= checked
        rows += [(key.replace("_", " "), value) for key, value in checked.items()]
    rows += [("wall time / s", out["wall_s"]), ("engine time / s", out["engine_s"]), ("run folder", out["run_dir"])]
    if args.json:
        print_json(out)
    else:
        print_table(rows)
    return 0
