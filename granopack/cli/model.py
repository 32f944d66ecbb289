"""`granopack model` (the granocentric model for one gap law, or a sweep of the mean gap) and
`granopack compare` (measured P(φ) of an analysis file against the model's four P(s) families).

Both subcommands are registered from this module: `compare` is the model's other half and
shares its options.
"""
from __future__ import annotations

import argparse
import os
import sys

from ..errors import InputError
from ..families import GAP_FAMILIES, NEGATIVE_GAPS, from_spec, sweep_families, usage
from ..granocentric import CONSTRUCTIONS, REDISTRIBUTIONS, simulate, sweep
from ._common import add_json_flag, number, numbers, print_json, print_table

GAPS_HELP = ("gap law P(s), lengths in the unit of the radii; FILE.h5 is a `granopack analyze -o` file: "
             + usage().replace("%", "%%"))


def add_parser(sub) -> None:
    p = sub.add_parser(
        "model",
        help="granocentric model: P(phi), phi mean/variance and neighbour count from P(r) and P(s)",
        description="Monte Carlo of the granocentric model (Puckett, Lechenault & Daniels 2011): "
        "neighbours of random radius at random gap s are placed around a central disk until the "
        "angle 2 pi is used up. Prints phi mean, variance and mean neighbour count with standard "
        "errors, or, with --sweep, those quantities as the mean gap varies.",
    )
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--gaps", metavar="SPEC", help=GAPS_HELP)
    what.add_argument("--sweep", choices=sweep_families(),
                      help="sweep the mean gap of a P(s) family (needs --from, --to, --steps)")
    p.add_argument("--from", dest="s_from", type=number(float, 0.0), metavar="S0", help="first mean gap of --sweep")
    p.add_argument("--to", dest="s_to", type=number(float, 0.0), metavar="S1", help="last mean gap of --sweep")
    p.add_argument("--steps", type=number(int, 1, 10_000), metavar="K", help="number of mean gaps of --sweep")
    p.add_argument("--radii", type=numbers, default=None, metavar="R1,R2,...",
                   help="radii of P(r) (default: with --gaps NAME:FILE.h5 the file's measured radii and their "
                   "frequencies, as compare uses them; else 43,29, the paper's)")
    p.add_argument("--weights", type=numbers, default=None, metavar="W1,W2,...",
                   help="relative number of each radius (default 1,2 with the paper's radii, the measured "
                   "frequencies with a file's, else equal)")
    _model_options(p, samples="Monte Carlo cells (per sweep step); default 10000 as the paper")
    p.add_argument("--plot", metavar="DIR", help="write PNGs: P(phi) for --gaps; sigma^2(phi) and n(phi) for --sweep")
    add_json_flag(p)
    p.set_defaults(run=run)
    _add_compare(sub)


def _model_options(p, *, samples: str) -> None:
    """The options `model` and `compare` share: sample count, seed, the model's variants, what
    to do with overlaps in measured gaps, worker processes."""
    p.add_argument("--samples", type=number(int, 1, 10**8), default=10_000, help=samples)
    p.add_argument("--seed", type=number(int, 0), default=0, help="random seed (default 0)")
    p.add_argument("--redistribute", choices=REDISTRIBUTIONS, default="paper",
                   help="share of the leftover angle: paper = Eq. 3 as printed (default), exact = "
                   "rescale to 2 pi, none")
    p.add_argument("--construction", choices=CONSTRUCTIONS, default="half",
                   help="cell boundary at the half gap (default) or the radical (Voronoi-like) distance")
    p.add_argument("--negative-gaps", choices=NEGATIVE_GAPS, default="clip",
                   help="negative measured gaps (overlaps): clip to 0, i.e. count them as contacts "
                   "(default, as campaigns do), drop them, or refuse the file (error)")
    p.add_argument("--jobs", type=number(int, 1, 256), default=1, help="worker processes (default 1)")


def parse_gaps(spec: str, negative: str = "error"):
    """The gap law (and a file's measurement) of a ``--gaps`` spec (see :func:`granopack.families.from_spec`)."""
    from ..store import read_gaps  # the model stage never reads files; the CLI hands it the reader

    return from_spec(spec, load=read_gaps, negative=negative)


def run(args: argparse.Namespace) -> int:
    common = dict(samples=args.samples, seed=args.seed, redistribute=args.redistribute,
                  construction=args.construction, jobs=args.jobs)
    radii, weights = args.radii, args.weights
    if weights is not None and radii is None:
        raise InputError("--weights needs --radii (the default radii 43,29 come with weights 1,2)")
    if args.sweep is None:
        for flag in ("s_from", "s_to", "steps"):
            if getattr(args, flag) is not None:
                raise InputError(f"--{flag.removeprefix('s_')} belongs to --sweep, not to --gaps")
        return _single(args, radii, weights, common)
    missing = [f"--{f.removeprefix('s_')}" for f in ("s_from", "s_to", "steps") if getattr(args, f) is None]
    if missing:
        raise InputError(f"--sweep {args.sweep} needs {', '.join(missing)}")
    return _sweep(args, radii, weights, common)


def _single(args, radii, weights, common) -> int:
    spec = parse_gaps(args.gaps, args.negative_gaps)
    gaps = spec.law
    if radii is None and spec.measured is not None:  # the file's own P(r), as compare uses it
        radii, weights = spec.measured.radii, spec.measured.weights
    res = simulate(gaps, radii, weights, **common)
    out = {**res.summary(), "gaps": repr(gaps), "redistribute": res.redistribute,
           "construction": res.construction, "radii": res.radii.tolist(), "weights": res.weights.tolist()}
    if args.plot:
        from ..compare import plot_pdf

        out["plots"] = [plot_pdf(None, {gaps.label: res}, os.path.join(args.plot, "model_pdf.png"),
                                 title=repr(gaps))]
    if args.json:
        print_json(out)
    else:
        print_table([
            ("gaps", out["gaps"]), ("samples", res.samples), ("s_mean", res.gaps.mean),
            ("phi_mean", f"{res.phi_mean:.6f} ± {res.phi_mean_se:.2g}"),
            ("phi_var", f"{res.phi_var:.6g} ± {res.phi_var_se:.2g}"),
            ("n_mean", f"{res.n_mean:.4f} ± {res.n_mean_se:.2g}"),
        ] + [("plot", p) for p in out.get("plots", [])], file=sys.stdout)  # the stdout of now
    return 0


def _sweep(args, radii, weights, common) -> int:
    import numpy as np

    if args.s_to < args.s_from:
        raise InputError(f"--to {args.s_to} is below --from {args.s_from}; expected S0 <= S1")
    s = np.linspace(args.s_from, args.s_to, args.steps)
    sw = sweep(args.sweep, s, radii, weights, **common)
    out = sw.to_dict()
    if args.plot:
        from ..compare import plot_neighbours, plot_variance_plane

        label = GAP_FAMILIES[args.sweep].label
        out["plots"] = [
            plot_variance_plane(os.path.join(args.plot, f"sweep_{args.sweep}_variance.png"), curves={label: sw}),
            plot_neighbours(os.path.join(args.plot, f"sweep_{args.sweep}_neighbours.png"), curves={label: sw}),
        ]
    if args.json:
        print_json(out)
        return 0
    print(f"{'s_mean':>10} {'phi_mean':>10} {'phi_var':>11} {'n_mean':>8}")
    for row in zip(sw.s_mean, sw.phi_mean, sw.phi_var, sw.n_mean):
        print(f"{row[0]:10.5g} {row[1]:10.6f} {row[2]:11.5g} {row[3]:8.4f}")
    for path in out.get("plots", []):
        print(f"plot {path}")
    return 0


# ------------------------------------------------------------------------------ compare

def _add_compare(sub) -> None:
    p = sub.add_parser(
        "compare",
        help="measured P(phi) of an analysis file against the granocentric model's four P(s)",
        description="For each run of a `granopack analyze -o` file, run the granocentric model with "
        "the paper's four gap laws (the run's measured gaps P^exp, those below r_S P^exp,cut, an "
        "exponential and a delta law with the measured mean gap) and the run's measured P(r); print "
        "the differences in phi mean and variance, the KS statistic and the Wasserstein distance.",
    )
    p.add_argument("results", metavar="RESULTS.h5", help="analysis file written by granopack analyze -o")
    p.add_argument("--radii", type=numbers, default=None, metavar="R1,R2,...",
                   help="P(r) of the model (default: the measured radii of each run and their frequencies)")
    p.add_argument("--weights", type=numbers, default=None, metavar="W1,W2,...",
                   help="relative number of each of --radii (default equal)")
    _model_options(p, samples="Monte Carlo cells per family and run (default 10000)")
    p.add_argument("--plot", metavar="DIR", help="write PNGs: P(phi) overlay per run, sigma^2(phi) and n(phi) planes")
    add_json_flag(p)
    p.set_defaults(run=run_compare)


def run_compare(args: argparse.Namespace) -> int:
    from ..compare import compare_runs
    from ..store import read_analysis

    out = compare_runs(read_analysis(args.results).pooled, args.results, radii=args.radii, weights=args.weights,
                       samples=args.samples, seed=args.seed, negative=args.negative_gaps,
                       redistribute=args.redistribute, construction=args.construction, jobs=args.jobs,
                       plot_dir=args.plot)
    if args.json:
        print_json(out)
        return 0
    for r, row in enumerate(out["runs"]):
        m = row["measured"]
        print(f"run {r}: {row['source']} ({row['n_frames']} frames, {m['n_particles']} cells): measured "
              f"phi_mean {m['phi_mean']:.6f}, phi_var {m['phi_var']:.6g}, s_mean {m['s_mean']:.6g}")
        print(f"  {'P(s)':<13} {'phi_mean':>9} {'d_mean':>9} {'phi_var':>10} {'d_var':>10} {'KS':>7} {'W1':>9}")
        for key, v in row["models"].items():
            print(f"  {GAP_FAMILIES[key].label:<13} {v['phi_mean']:9.6f} {v['d_phi_mean']:+9.5f} {v['phi_var']:10.5g} "
                  f"{v['d_phi_var']:+10.3g} {v['ks']:7.4f} {v['wasserstein']:9.3g}")
        if "plot" in row:
            print(f"  plot {row['plot']}")
    for path in out.get("plots", []):
        print(f"plot {path}")
    return 0
