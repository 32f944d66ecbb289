"""`granopack example`: tessellate a generated packing and summarise its local area fractions."""
from __future__ import annotations

import argparse
import time

import numpy as np

from ._common import add_json_flag, number, print_json, print_table


def add_parser(sub) -> None:
    p = sub.add_parser(
        "example",
        help="tessellate a generated bidisperse packing and print its local-fraction summary",
        description="Generate a seeded random bidisperse packing (r_L/r_S = 43/29, 1 large : 2 "
        "small), build its Laguerre tessellation and print phi_i = pi r_i^2 / V_i statistics.",
    )
    p.add_argument("--n", type=number(int, 1, 10**7), default=10_000, help="number of disks (default 10000)")
    p.add_argument("--phi", type=number(float, 0.0, 0.85, lo_open=True), default=0.74,
                   help="global area fraction (default 0.74)")
    p.add_argument("--seed", type=number(int, 0), default=0, help="random seed (default 0)")
    p.add_argument("--bounded", action="store_true", help="walls instead of a periodic box")
    add_json_flag(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..synthetic import bidisperse_disks
    from ..tessellation import laguerre

    pos, rad, box = bidisperse_disks(args.n, args.phi, seed=args.seed, periodic=not args.bounded)
    start = time.perf_counter()
    tess = laguerre(pos, rad, box)
    elapsed = time.perf_counter() - start
    full = ~tess.empty
    phi = np.pi * rad[full] ** 2 / tess.areas[full]
    summary = {
        "n_particles": int(rad.size),
        "phi_global": float(np.pi * np.sum(rad**2) / box.area),
        "phi_mean": float(phi.mean()),
        "phi_var": float(phi.var()),
        "n_mean": float(tess.neighbour_counts.mean()),
        "n_empty": int(tess.empty.sum()),
        "area_sum_rel_err": float(tess.areas.sum() / box.area - 1.0),
        "tessellation_s": elapsed,
    }
    if args.json:
        print_json(summary)
    else:
        print_table(list(summary.items()))
    return 0
