"""`granopack model` (the granocentric model for one gap law, or a sweep of the mean gap) and
`granopack compare` (measured P(φ) of an analysis file against the model's four P(s) families).

Both subcommands are registered from this module: `compare` is the model's other half and
shares its options.
"""
from __future__ import annotations

import argparse
import os
import re
import sys
import warnings

import numpy as np

from ..errors import InputError
from .._constants import PAPER_RADII, PAPER_UNIT  # PAPER_UNIT: printed with every length of the paper's P(r)
from ..families import GAP_FAMILIES, GAP_UNITS, NEGATIVE_GAPS, default_families, from_spec, scale_of, sweep_families, usage
from ..granocentric import CONSTRUCTIONS, DIMENSIONS, REDISTRIBUTIONS, simulate, size_distribution, sweep
from ._common import (add_force_flag, add_json_flag, add_plot_format_flag, number, numbers,
                      plot_paths, print_json, print_table)

GAPS_HELP = ("gap law P(s); its lengths in units of r_S, the smaller of the radii in use (delta:0.3 is a gap of "
             "0.3 r_S), or with --gap-unit length in the radii's unit; FILE.h5 is a `granopack analyze -o` file "
             "(its gaps keep their own length unit): " + usage().replace("%", "%%"))
#: `model --samples` at most: its memory does not grow with the count, its time does (~10^5 s).
MODEL_MAX_SAMPLES = 10**12
#: `compare --samples` at most: compare keeps every sample (32 bytes each, 3.2 GB at the cap).
COMPARE_MAX_SAMPLES = 10**8


def add_parser(sub) -> None:
    p = sub.add_parser(
        "model",
        help="granocentric model: P(phi), phi mean/variance and neighbour count from P(r) and P(s)",
        description="Monte Carlo of the granocentric model (Puckett, Lechenault & Daniels 2011): "
        "neighbours of random radius at random gap s are placed around a central disk until the "
        "angle 2 pi is used up (with --dim 3 around a central sphere until the solid angle 4 pi is). "
        "Prints phi mean, variance and mean neighbour count with standard "
        "errors, or, with --sweep, those quantities as the mean gap varies. Gaps are given and "
        "printed in units of r_S (the smaller radius in use) and in the length unit of the radii "
        "(mm for the default radii 43,29 mm).",
    )
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--gaps", metavar="SPEC", help=GAPS_HELP)
    what.add_argument("--sweep", choices=sweep_families(),
                      help="sweep the mean gap of a P(s) family (needs --from, --to, --steps)")
    p.add_argument("--from", dest="s_from", type=number(float, 0.0), metavar="S0",
                   help="first mean gap of --sweep (in r_S, or the radii's unit with --gap-unit length)")
    p.add_argument("--to", dest="s_to", type=number(float, 0.0), metavar="S1",
                   help="last mean gap of --sweep (same unit as --from)")
    p.add_argument("--steps", type=number(int, 1, 10_000), metavar="K", help="number of mean gaps of --sweep")
    p.add_argument("--radii", type=numbers, default=None, metavar="R1,R2,...",
                   help="radii of P(r), in any length unit (default: with --gaps NAME:FILE.h5 the file's measured "
                   "radii and their frequencies, as compare uses them; else 43,29 mm, the paper's)")
    p.add_argument("--weights", type=numbers, default=None, metavar="W1,W2,...",
                   help="relative number of each radius (default 1,2 with the paper's radii, the measured "
                   "frequencies with a file's, else equal)")
    _model_options(p, samples="Monte Carlo cells (per sweep step); default 10000 as the paper; up to 10^12: memory "
                   "does not grow with the count (moments and P(phi) are summed chunk by chunk)", max_samples=MODEL_MAX_SAMPLES)
    p.add_argument("--plot", metavar="DIR",
                   help="write figures: P(phi) for --gaps (model_<gap spec>.png, e.g. model_delta_0.3.png); "
                   "sigma^2(phi) and n(phi) for --sweep (sweep_<family>_variance.png, sweep_<family>_neighbours.png); "
                   "an existing file is refused unless --force")
    add_plot_format_flag(p)
    add_force_flag(p)
    add_json_flag(p)
    p.set_defaults(run=run)
    _add_compare(sub)


def _model_options(p, *, samples: str, max_samples: int) -> None:
    """The options `model` and `compare` share: the gap unit, sample count (at most
    `max_samples`), seed, the model's variants, what to do with overlaps in measured gaps,
    worker processes."""
    p.add_argument("--gap-unit", choices=GAP_UNITS, default="rs",
                   help="unit of the lengths in gap specs: rs = multiples of r_S, the smaller of the radii in use "
                   "(default, as analyze reports s / r_S), length = the radii's own unit")
    p.add_argument("--samples", type=number(int, 1, max_samples), default=10_000, help=samples)
    p.add_argument("--seed", type=number(int, 0), default=0, help="random seed (default 0)")
    p.add_argument("--redistribute", choices=REDISTRIBUTIONS, default="paper",
                   help="share of the leftover angle: paper = Eq. 3 as printed (default), exact = "
                   "rescale to 2 pi, none")
    p.add_argument("--construction", choices=CONSTRUCTIONS, default="half",
                   help="cell boundary at the half gap (default) or the radical (Voronoi-like) distance")
    p.add_argument("--negative-gaps", choices=NEGATIVE_GAPS, default="clip",
                   help="negative measured gaps (overlaps): clip to 0, i.e. count them as contacts "
                   "(default, as campaigns do), drop them, or refuse the file (error); s_mean is that of the "
                   "gaps the model draws from (clipped or dropped), and a warning says how many were negative")
    p.add_argument("--jobs", type=number(int, 1, 256), default=1, help="worker processes (default 1)")
    p.add_argument("--dim", type=int, choices=DIMENSIONS, default=None,
                   help="2: disks, neighbours fill the angle 2 pi (the paper's model); 3: spheres, neighbours "
                   "fill the solid angle 4 pi, each cell part a cone (docs/model.md); default: the dimension of "
                   "the analysis file given (its root attribute dim), else 2; a --dim that contradicts the file "
                   "is refused")


def parse_gaps(spec: str, negative: str = "error", *, unit: str = "rs", radii=None):
    """The gap law (and a file's measurement) of a ``--gaps`` spec (see :func:`granopack.families.from_spec`);
    numbers in `unit`, r_S the smallest of `radii` (default the paper's)."""
    from ..store import read_gaps  # the model stage never reads files; the CLI hands it the reader

    return from_spec(spec, load=read_gaps, negative=negative, unit=unit, rs=None if radii is None else min(radii))


def _length_unit(radii, measured) -> str:
    """The unit of the lengths printed: the file's, the paper's mm, or that of --radii."""
    if measured is not None:
        return measured.length_unit or "(unknown unit)"
    return PAPER_UNIT if radii is None else "(unit of --radii)"


def spec_stem(spec) -> str:
    """``model_<family>[_<numbers>][_<file stem>][_length]`` of a parsed gap spec: one file name
    per gap law, only the characters ``A-Za-z0-9._-``."""
    parts = [spec.family.name, *(format(x, "g") for x in spec.numbers or ())]
    if spec.file is not None:
        parts.append(os.path.splitext(os.path.basename(spec.file))[0])
    return re.sub(r"[^A-Za-z0-9._-]+", "-", "_".join(["model", *parts]))


def model_dimension(given: int | None, measured, where: str | None) -> int:
    """The model's dimension: `given` (``--dim``), refused in one line if it contradicts the
    analysis file's (`measured`: a ``stats.Measured`` or ``PooledStats``, read from `where`);
    without ``--dim`` the file's own (its root attribute ``dim``), and 2 without a file."""
    if measured is None:
        return 2 if given is None else given
    if given is None:
        return measured.dim
    from ..compare import same_dimension

    same_dimension(measured, given, where)
    return given


def run(args: argparse.Namespace) -> int:
    common = dict(samples=args.samples, seed=args.seed, redistribute=args.redistribute,
                  construction=args.construction, jobs=args.jobs)
    radii, weights = args.radii, args.weights
    if weights is not None and radii is None:
        raise InputError("--weights needs --radii (the default radii 43,29 mm come with weights 1,2)")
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
    if radii is not None:
        radii, weights = size_distribution(radii, weights)  # checked before r_S is taken from them
    spec = parse_gaps(args.gaps, args.negative_gaps, unit=args.gap_unit, radii=radii)
    args.dim = common["dim"] = model_dimension(args.dim, spec.measured, spec.spec.file)
    negative = _negative_gaps(spec.measured, args.negative_gaps, spec.spec.file)
    gaps = spec.law
    stem = spec_stem(spec.spec) + ("_length" if args.gap_unit == "length" and spec.spec.numbers else "")
    plots = plot_paths(args, stem) if args.plot else None
    unit = _length_unit(radii, spec.measured)
    if radii is None and spec.measured is not None:  # the file's own P(r), as compare uses it
        radii, weights = spec.measured.radii, spec.measured.weights
    res = simulate(gaps, radii, weights, keep_samples=False, **common)
    st = res.summary()
    out = {**st, "gaps": args.gaps, "gap_law": repr(gaps), "gap_unit": args.gap_unit, "length_unit": unit,
           "redistribute": res.redistribute, "construction": res.construction, "radii": res.radii.tolist(),
           "weights": res.weights.tolist()}
    if negative:
        out["negative_gaps"] = {"rule": args.negative_gaps, "count": negative}
    if plots:
        from ..compare import plot_pdf

        source = "" if spec.spec.file is None else f" of {os.path.basename(spec.spec.file)}"
        title = (f"{_model_name(args.dim)}, {spec.spec.family.name} P(s){source}, s̄ = {st['s_mean_rs']:.3g} r_S "
                 f"= {st['s_mean']:.3g} {unit}\nφ̄ = {res.phi_mean:.4f} ± {res.phi_mean_se:.1g}, "
                 f"σ² = {res.phi_var:.3g} ± {res.phi_var_se:.1g}")
        out["plots"] = [plot_pdf(None, {spec.spec.label: res}, plots[0], title=title, dim=args.dim)]
    if args.json:
        print_json(out)
    else:
        print_table([
            ("gaps", args.gaps if spec.spec.numbers is None else
             f"{args.gaps} (lengths in {'r_S' if args.gap_unit == 'rs' else unit})"),
            ("samples", res.samples),
            ("r_S", f"{res.r_small:.6g} {unit}"),
            ("s_mean", f"{st['s_mean_rs']:.6g} r_S = {st['s_mean']:.6g} {unit}"),
            ("phi_mean", f"{res.phi_mean:.6f} ± {res.phi_mean_se:.2g}"),
            ("phi_var", f"{res.phi_var:.6g} ± {res.phi_var_se:.2g}"),
            ("n_mean", f"{res.n_mean:.4f} ± {res.n_mean_se:.2g}"),
        ] + _dim_rows(args.dim) + [("plot", p) for p in out.get("plots", [])], file=sys.stdout)  # the stdout of now
    return 0


def _negative_gaps(measured, rule: str, where: str | None) -> int:
    """The number of negative gaps (overlaps) of a measured file, said in one warning line with
    what `rule` (``--negative-gaps``: clip or drop; error has refused them) did to them: the
    model's s_mean is over the gaps it draws from, not the file's raw mean."""
    if measured is None:
        return 0
    gaps = np.asarray(measured.gaps)
    count = int(np.count_nonzero(gaps < 0))
    _warn_negative_gaps(count, gaps.size, float(gaps.min(initial=0.0)) / measured.r_small, rule, where)
    return count


def _warn_negative_gaps(count: int, total: int, deepest_rs: float, rule: str, where: str | None) -> None:
    """One warning line: `count` of `total` measured gaps of `where` were negative (the deepest
    overlap `deepest_rs` in r_S, so that contacts of a relaxed packing, ~1e-3 r_S, read as such),
    and what `rule` did."""
    if count:
        done = {"clip": "clipped to 0", "drop": "dropped"}[rule]
        warnings.warn(f"{count} of {total} measured gaps of {where} are negative (overlaps, the deepest "
                      f"{-deepest_rs:.2g} r_S) and were {done} (--negative-gaps {rule}); s_mean is that of the gaps "
                      "the model draws from", NegativeGapsWarning, stacklevel=3)


class NegativeGapsWarning(UserWarning):
    """A measured file's negative gaps were clipped or dropped (``--negative-gaps``)."""


def _model_name(dim: int) -> str:
    """The figure title's first words: the model's name, capitalised."""
    from ..compare import model_name

    name = model_name(dim)
    return name[0].upper() + name[1:]


def _dim_rows(dim: int) -> list[tuple[str, str]]:
    """The table row that says a result is 3D (none in 2D: its table stays what it was)."""
    return [] if dim == 2 else [("dim", f"{dim} (spheres: solid angles fill 4π; phi = volume fraction)")]


def _sweep(args, radii, weights, common) -> int:
    args.dim = common["dim"] = model_dimension(args.dim, None, None)
    if args.s_to < args.s_from:
        raise InputError(f"--to {args.s_to} is below --from {args.s_from}; expected S0 <= S1")
    if radii is not None:
        radii, weights = size_distribution(radii, weights)
    scale = scale_of(args.gap_unit, min(PAPER_RADII) if radii is None else min(radii))
    unit = _length_unit(radii, None)
    s = np.linspace(args.s_from, args.s_to, args.steps) * scale
    plots = plot_paths(args, f"sweep_{args.sweep}_variance", f"sweep_{args.sweep}_neighbours") if args.plot else None
    sw = sweep(args.sweep, s, radii, weights, **common)
    out = {**sw.to_dict(), "gap_unit": args.gap_unit, "length_unit": unit}
    if plots:
        from ..compare import plot_neighbours, plot_variance_plane

        label = GAP_FAMILIES[args.sweep].label
        title = (f"{_model_name(args.dim)}, {args.sweep} P(s) with s̄ from {sw.s_mean[0] / sw.r_small:.3g} to "
                 f"{sw.s_mean[-1] / sw.r_small:.3g} r_S\n(r_S = {sw.r_small:g} {unit}; error bars: standard errors)")
        out["plots"] = [
            plot_variance_plane(plots[0], points={label: sw}, curves={label + " sweep": sw}, title=title, dim=args.dim),
            plot_neighbours(plots[1], points={label: sw}, curves={label + " sweep": sw}, title=title, dim=args.dim),
        ]
    if args.json:
        print_json(out)
        return 0
    for key, value in _dim_rows(args.dim):
        print(f"{key} {value}")
    print(f"{'s_mean/r_S':>10} {'s_mean/' + unit:>{max(10, len(unit) + 7)}} {'phi_mean':>10} {'phi_var':>11} "
          f"{'n_mean':>8}")
    for row in zip(sw.s_mean / sw.r_small, sw.s_mean, sw.phi_mean, sw.phi_var, sw.n_mean):
        print(f"{row[0]:10.5g} {row[1]:{max(10, len(unit) + 7)}.5g} {row[2]:10.6f} {row[3]:11.5g} {row[4]:8.4f}")
    for path in out.get("plots", []):
        print(f"plot {path}")
    return 0


# ------------------------------------------------------------------------------ compare

def _add_compare(sub) -> None:
    p = sub.add_parser(
        "compare",
        help="measured P(phi) of an analysis file against the granocentric model's P(s) families",
        description="For each run of a `granopack analyze -o` file, run the granocentric model with "
        "gap laws built from the run (by default the paper's four: the run's measured gaps P^exp, those "
        "below r_S P^exp,cut, an exponential and a delta law with the measured mean gap) and the run's "
        "measured P(r); print the differences in phi mean and variance, the KS statistic and the "
        "Wasserstein distance. Mean gaps are printed in r_S and in the file's length unit.",
    )
    p.add_argument("results", metavar="RESULTS.h5", help="analysis file written by granopack analyze -o")
    p.add_argument("--gaps", metavar="SPEC", action="append", default=None,
                   help="a gap law to compare with (repeatable; default "
                   f"{', '.join(default_families())}): a family name built from each run's gaps ("
                   "empirical-by-species: drawn by the species pair of centre and neighbour), NAME:NUMBERS in "
                   "r_S of the run's radii (or --gap-unit length), or NAME:FILE.h5[:cut|:by-species] (another "
                   "file's gaps for every run)")
    p.add_argument("--radii", type=numbers, default=None, metavar="R1,R2,...",
                   help="P(r) of the model, in the file's length unit (default: the measured radii of each run "
                   "and their frequencies)")
    p.add_argument("--weights", type=numbers, default=None, metavar="W1,W2,...",
                   help="relative number of each of --radii (default equal)")
    _model_options(p, samples="Monte Carlo cells per family and run (default 10000; at most 10^8: compare keeps every "
                   "sample for its KS and Wasserstein distances, 32 bytes each)", max_samples=COMPARE_MAX_SAMPLES)
    p.add_argument("--pooled", action="store_true",
                   help="compare every frame of the file as one run (a run is otherwise the frames of one input file: "
                   "for a series of one file per timestep, one model per frame)")
    p.add_argument("--plot", metavar="DIR", help="write figures: P(phi) overlay per run (compare_run<k>_pdf.png), "
                   "sigma^2(phi) and n(phi) planes (compare_variance.png, compare_neighbours.png); an existing file is "
                   "refused unless --force")
    add_plot_format_flag(p)
    add_force_flag(p)
    add_json_flag(p)
    p.set_defaults(run=run_compare)


def run_compare(args: argparse.Namespace) -> int:
    from ..compare import compare_runs, figure_stems
    from ..store import read_analysis, read_gaps

    pooled = read_analysis(args.results).pooled
    if args.plot is not None:
        plot_paths(args, *figure_stems(pooled, args.pooled))
    out = compare_runs(pooled, args.results, specs=args.gaps, unit=args.gap_unit,
                       load=read_gaps, radii=args.radii, weights=args.weights, samples=args.samples,
                       seed=args.seed, negative=args.negative_gaps, redistribute=args.redistribute,
                       construction=args.construction, jobs=args.jobs, plot_dir=args.plot,
                       plot_format=args.plot_format, dim=model_dimension(args.dim, pooled, args.results),
                       pooled_runs=args.pooled)
    for row in out["runs"]:
        _warn_negative_gaps(row["measured"]["negative_gaps"], row["measured"]["n_gaps"],
                            row["measured"]["min_gap_rs"], args.negative_gaps,
                            row["source"])
    if args.json:
        print_json(out)
        return 0
    unit = out["length_unit"] or "(unknown unit)"
    for r, row in enumerate(out["runs"]):
        m = row["measured"]
        print(f"run {r}: {row['source']} ({row['n_frames']} frame{'s' if row['n_frames'] != 1 else ''}, {m['n_particles']} cells): measured "
              f"phi_mean {m['phi_mean']:.6f}, phi_var {m['phi_var']:.6g}, s_mean {m['s_mean_rs']:.4g} r_S = "
              f"{m['s_mean']:.6g} {unit} (r_S = {m['r_small']:.6g} {unit})")
        width = max(13, *(len(v["label"]) for v in row["models"].values()))
        print(f"  {'P(s)':<{width}} {'s_mean/r_S':>10} {'phi_mean':>9} {'d_mean':>9} {'phi_var':>10} {'d_var':>10} "
              f"{'KS':>7} {'W1':>9}")
        for v in row["models"].values():
            print(f"  {v['label']:<{width}} {v['s_mean_rs']:10.4g} {v['phi_mean']:9.6f} {v['d_phi_mean']:+9.5f} "
                  f"{v['phi_var']:10.5g} {v['d_phi_var']:+10.3g} {v['ks']:7.4f} {v['wasserstein']:9.3g}")
    for path in out.get("plots", []):
        print(f"plot {path}")
    return 0
