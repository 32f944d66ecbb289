"""`granopack render`: print the engine input that `granopack run` would run."""
from __future__ import annotations

import argparse
import sys

from ..engines import ENGINES, GrowthParameters, render
from ._common import number

#: Defaults of `granopack render` (the issue's acceptance run); `granopack run` requires them.
RENDER_DEFAULTS = {"n": 10_000, "phi": 0.742, "mu": 0.5, "seed": 0}


def _numbers(text: str) -> tuple[float, ...]:
    """An argparse `type=` for comma-separated numbers, e.g. ``43,29``."""
    parse = number(float)
    items = [t.strip() for t in text.split(",")]
    if not text.strip() or any(not t for t in items):
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}")
    return tuple(parse(t) for t in items)


def add_parameter_arguments(p: argparse.ArgumentParser, *, required: bool) -> None:
    """The growth parameters, shared by `render` and `run`; ranges are checked by GrowthParameters."""
    p.add_argument("--engine", choices=ENGINES, required=True, help="the engine: lammps or yade")
    for flag, kind, what in (
        ("--n", int, "number of disks"),
        ("--phi", float, "target global area fraction, in (0, 0.9)"),
        ("--mu", float, "friction coefficient, in [0, 10]"),
        ("--seed", int, "seed of the random insertion, >= 0"),
    ):
        name = flag.lstrip("-")
        p.add_argument(flag, type=number(kind), required=required,
                       default=None if required else RENDER_DEFAULTS[name],
                       help=what + ("" if required else f" (default {RENDER_DEFAULTS[name]})"))
    p.add_argument("--eta", type=number(float), default=0.3,
                   help="global viscous damping rate in 1/tau, in (0, 10] (default 0.3)")
    p.add_argument("--radii", type=_numbers, default=None, metavar="R1,R2,...",
                   help="radii of the discrete size distribution (default 43,29)")
    p.add_argument("--weights", type=_numbers, default=None, metavar="W1,W2,...",
                   help="relative number weights of the radii (default 1,2 with the default radii, "
                   "equal weights with --radii)")
    p.add_argument("--growth-steps", type=number(int), default=20_000, metavar="S",
                   help="duration of the growth, in time steps (default 20000)")
    p.add_argument("--timestep", type=number(float), default=0.1, metavar="DT",
                   help="time step in units of tau = sqrt(m_S/k_n), in (0, 0.5] (default 0.1)")
    p.add_argument("--tolerance", type=number(float), default=1e-3, metavar="TOL",
                   help="largest overlap allowed at the end, in units of r_S (default 1e-3)")
    p.add_argument("--relax-steps", type=number(int), default=100_000, metavar="S",
                   help="most relaxation steps before the run fails (default 100000)")
    p.add_argument("--check-every", type=number(int), default=100, metavar="S",
                   help="steps between overlap checks during relaxation (default 100)")
    p.add_argument("--dump-every", type=number(int), default=None, metavar="S",
                   help="write the growth trajectory traj.dump every S steps (default: none)")
    p.add_argument("--thermo-every", type=number(int), default=1000, metavar="S",
                   help="steps between progress lines in the engine log (default 1000)")
    p.add_argument("--template-dir", metavar="DIR", default=None,
                   help="a folder of your own templates (lammps/in.ls.j2, yade/script.py.j2), searched "
                   "before granopack's; granopack's stay reachable as granopack/<name>")


def parameters_from(args: argparse.Namespace) -> GrowthParameters:
    """The validated parameter object from parsed arguments (InputError if out of range)."""
    extra = {}
    if args.radii is not None:
        extra["radii"] = args.radii
    if args.weights is not None:
        extra["weights"] = args.weights
    elif args.radii is not None:  # the paper's 1 : 2 goes with the paper's radii only
        extra["weights"] = (1.0,) * len(args.radii)
    return GrowthParameters(
        n=args.n, phi=args.phi, mu=args.mu, eta=args.eta, seed=args.seed,
        growth_steps=args.growth_steps, timestep=args.timestep, tolerance=args.tolerance,
        relax_steps=args.relax_steps, check_every=args.check_every, dump_every=args.dump_every,
        thermo_every=args.thermo_every, **extra,
    )


def add_parser(sub) -> None:
    p = sub.add_parser(
        "render",
        help="print the LAMMPS or YADE input of a Lubachevsky-Stillinger packing run",
        description="Render the engine input (LAMMPS in.ls or YADE script.py) for the given "
        "parameters and print it, exactly as `granopack run` would write it into its run folder.",
    )
    add_parameter_arguments(p, required=False)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    text = render(parameters_from(args), args.engine, template_dir=args.template_dir)
    sys.stdout.write(text)
    return 0
