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
from ..granocentric import (
    CONSTRUCTIONS, REDISTRIBUTIONS, Empirical, gaps_from_spec, simulate, sweep,
)
from ._common import add_json_flag, number, print_json, print_table

GAPS_HELP = ("gap law P(s), in the length unit of the radii: delta:S | exponential:S (mean S) | "
             "contact:PZ:S (s=0 with probability PZ, else S) | empirical:FILE.h5[:cut] (pooled gaps "
             "of a `granopack analyze` file; :cut keeps s < r_S)")


def _floats(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers like 43,29, got {text!r}") from None
    return values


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
    what.add_argument("--sweep", choices=("delta", "exponential"),
                      help="sweep the mean gap of a delta or exponential P(s) (needs --from, --to, --steps)")
    p.add_argument("--from", dest="s_from", type=number(float, 0.0), metavar="S0", help="first mean gap of --sweep")
    p.add_argument("--to", dest="s_to", type=number(float, 0.0), metavar="S1", help="last mean gap of --sweep")
    p.add_argument("--steps", type=number(int, 1, 10_000), metavar="K", help="number of mean gaps of --sweep")
    p.add_argument("--radii", type=_floats, default=None, metavar="R1,R2,...",
                   help="radii of P(r) (default 43,29, the paper's)")
    p.add_argument("--weights", type=_floats, default=None, metavar="W1,W2,...",
                   help="relative number of each radius (default 1,2 with the default radii, else equal)")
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
    p.add_argument("--negative-gaps", choices=("error", "clip", "drop"), default="clip",
                   help="negative measured gaps (overlaps): clip to 0, i.e. count them as contacts "
                   "(default, as campaigns do), drop them, or refuse the file (error)")
    p.add_argument("--jobs", type=number(int, 1, 256), default=1, help="worker processes (default 1)")


def parse_gaps(spec: str, negative: str = "error"):
    """A gap distribution from a ``--gaps`` spec (see `GAPS_HELP`); `negative` as `Empirical`'s."""
    family, _, rest = spec.partition(":")
    if family == "empirical":
        path, cut = rest, False
        if path.endswith(":cut"):
            path, cut = path[: -len(":cut")], True
        if not path:
            raise InputError(f"--gaps {spec!r}: expected empirical:FILE.h5 or empirical:FILE.h5:cut")
        from ..store import read_gaps  # model -> store is downstream of the model itself

        gaps, r_small = read_gaps(path)
        try:
            return Empirical(gaps, cut=r_small if cut else None, negative=negative)
        except InputError as exc:
            hint = " (see --negative-gaps)" if "negative" in str(exc) else ""
            raise InputError(f"{path}: {exc}{hint}") from None
    valid = "delta:S, exponential:S, contact:PZ:S or empirical:FILE.h5[:cut]"
    if family not in ("delta", "exponential", "contact"):
        raise InputError(f"--gaps {spec!r}: unknown gap family {family!r}; expected {valid}")
    try:
        params = [float(t) for t in rest.split(":")] if rest else []
    except ValueError:
        raise InputError(f"--gaps {spec!r}: parameters must be numbers; expected {valid}") from None
    try:
        return gaps_from_spec(family, *params)
    except InputError as exc:
        raise InputError(f"--gaps {spec!r}: {exc}") from None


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
    gaps = parse_gaps(args.gaps, args.negative_gaps)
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

        label = {"delta": "P^δ(s)", "exponential": "P^λ(s)"}[args.sweep]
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
    p.add_argument("--radii", type=_floats, default=None, metavar="R1,R2,...",
                   help="P(r) of the model (default: the measured radii of each run and their frequencies)")
    p.add_argument("--weights", type=_floats, default=None, metavar="W1,W2,...",
                   help="relative number of each of --radii (default equal)")
    _model_options(p, samples="Monte Carlo cells per family and run (default 10000)")
    p.add_argument("--plot", metavar="DIR", help="write PNGs: P(phi) overlay per run, sigma^2(phi) and n(phi) planes")
    add_json_flag(p)
    p.set_defaults(run=run_compare)


def _run_slices(pooled):
    """(source, frames, particle slice, pair slice, r_S) of each run: consecutive frames of one file."""
    runs = []
    for f in pooled.frames:
        key = f.source.get("file")
        if runs and runs[-1][0] == key:
            src, n, (k0, _), (p0, _), rs = runs[-1]
            runs[-1] = (src, n + 1, (k0, f.particles[1]), (p0, f.pairs[1]), min(rs, f.r_small))
        else:
            runs.append((key, 1, tuple(f.particles), tuple(f.pairs), f.r_small))
    return runs


def run_compare(args: argparse.Namespace) -> int:
    import numpy as np

    from ..compare import (
        FAMILIES, compare, plot_neighbours, plot_pdf, plot_variance_plane, predict_families, sweep_range,
    )
    from ..store import read_analysis

    if args.weights is not None and args.radii is None:
        raise InputError("--weights needs --radii")
    analysis = read_analysis(args.results)
    pooled = analysis.pooled
    options = dict(samples=args.samples, seed=args.seed, redistribute=args.redistribute,
                   construction=args.construction, jobs=args.jobs, negative=args.negative_gaps)
    runs, per_family = [], {k: [] for k in FAMILIES}
    measured_points = ([], [], [])
    for r, (src, n_frames, (k0, k1), (p0, p1), r_small) in enumerate(_run_slices(pooled)):
        where = f"{args.results}: run {r} ({src})"
        phi = pooled.phi[k0:k1]
        gaps = pooled.gaps[p0:p1]
        if phi.size == 0 or gaps.size == 0:
            raise InputError(f"{where} has {phi.size} phi and {gaps.size} gap samples; expected some of each")
        if args.radii is None:
            radii, counts = np.unique(pooled.phi_radii[k0:k1], return_counts=True)
            radii, weights = radii[::-1], counts[::-1]  # largest first, as the paper's 43, 29
        else:
            radii, weights = args.radii, args.weights
        try:
            models = predict_families(gaps, r_small, radii, weights, **options)
        except InputError as exc:
            hint = " (see --negative-gaps)" if "negative" in str(exc) else ""
            raise InputError(f"{where}: {exc}{hint}") from None
        measured = {"phi_mean": float(phi.mean()), "phi_var": float(phi.var()),
                    "s_mean": float(models["exp"].gaps.mean), "r_small": float(r_small),
                    "n_mean": float(pooled.neighbours[k0:k1].mean()), "n_particles": int(phi.size)}
        measured_points[0].append(measured["phi_mean"])
        measured_points[1].append(measured["phi_var"])
        measured_points[2].append(measured["n_mean"])
        row = {"source": src, "n_frames": n_frames, "measured": measured,
               "radii": np.asarray(models["exp"].radii).tolist(),
               "weights": np.asarray(models["exp"].weights).tolist(), "models": {}}
        for key, res in models.items():
            per_family[key].append(res)
            row["models"][key] = {**res.summary(), **compare(phi, res).to_dict()}
        if args.plot:
            row["plot"] = plot_pdf(phi, {FAMILIES[k]: v for k, v in models.items()},
                                   os.path.join(args.plot, f"compare_run{r:04d}_pdf.png"), title=str(src))
        runs.append(row)
    out = {"file": args.results, "samples": args.samples, "runs": runs}
    if args.plot:
        from ..granocentric import sweep

        s_bar = [row["measured"]["s_mean"] for row in runs]
        curves = {}
        for family, label in (("delta", FAMILIES["delta"]), ("exponential", FAMILIES["exponential"])):
            grid = np.unique(np.concatenate([sweep_range(min(s_bar)), sweep_range(max(s_bar))]))
            curves[label + " sweep"] = sweep(family, grid, runs[0]["radii"], runs[0]["weights"],
                                             samples=args.samples, seed=args.seed, redistribute=args.redistribute,
                                             construction=args.construction, jobs=args.jobs)
        points = {FAMILIES[k]: v for k, v in per_family.items()}
        out["plots"] = [
            plot_variance_plane(os.path.join(args.plot, "compare_variance.png"),
                                measured=measured_points[:2], curves=curves, points=points),
            plot_neighbours(os.path.join(args.plot, "compare_neighbours.png"),
                            measured=(measured_points[0], measured_points[2]), curves=curves, points=points),
        ]
    if args.json:
        print_json(out)
        return 0
    for r, row in enumerate(runs):
        m = row["measured"]
        print(f"run {r}: {row['source']} ({row['n_frames']} frames, {m['n_particles']} cells): measured "
              f"phi_mean {m['phi_mean']:.6f}, phi_var {m['phi_var']:.6g}, s_mean {m['s_mean']:.6g}")
        print(f"  {'P(s)':<13} {'phi_mean':>9} {'d_mean':>9} {'phi_var':>10} {'d_var':>10} {'KS':>7} {'W1':>9}")
        for key, v in row["models"].items():
            print(f"  {FAMILIES[key]:<13} {v['phi_mean']:9.6f} {v['d_phi_mean']:+9.5f} {v['phi_var']:10.5g} "
                  f"{v['d_phi_var']:+10.3g} {v['ks']:7.4f} {v['wasserstein']:9.3g}")
        if "plot" in row:
            print(f"  plot {row['plot']}")
    for path in out.get("plots", []):
        print(f"plot {path}")
    return 0
