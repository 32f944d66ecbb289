"""`granopack fit`: the σ²(φ̄) line of any analysed packings, pooled and per group."""
from __future__ import annotations

import argparse

from .._constants import PAPER_INTERCEPT
from ._common import add_force_flag, add_json_flag, add_plot_format_flag, plot_paths, print_json, print_table

FIGURE = "fit"


def add_parser(sub) -> None:
    p = sub.add_parser(
        "fit",
        help="fit sigma^2 against phi_mean over analysis, point or campaign files; print the phi-intercept",
        description="One point (phi_mean, sigma^2) per analysis file (granopack analyze -o; all its frames "
        "pooled), per point file (runs/<key>/result.h5) and per finished point of a campaign.h5. Fits "
        "sigma^2 = slope phi_mean + offset by least squares and prints the intercept phi(sigma^2 = 0) with its "
        "standard error (propagated from the fit's covariance; none with two points), over all points and, "
        "with --group-by, per group. A point whose phi_mean and sigma^2 repeat an earlier one's to the last bit (the "
        "same packing given twice) is fitted once, with a warning line.",
    )
    p.add_argument("inputs", nargs="+", metavar="RESULTS.h5", help="analysis, point or campaign files")
    p.add_argument("--group-by", metavar="KEY",
                   help="also fit each group of points with the same KEY: a campaign point's attribute or engine "
                   "parameter (mu, phi_target, seed, engine, ...) or an analysis parameter (label, from "
                   "'granopack analyze --label', region, ...)")
    p.add_argument("--plot", metavar="DIR",
                   help=f"write {FIGURE}.png (or .pdf, .svg: --plot-format; sigma^2 against phi_mean, points and "
                   "lines) into DIR; an existing file is refused unless --force")
    add_plot_format_flag(p)
    add_force_flag(p)
    add_json_flag(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..fitting import fit_summaries, plot_fit
    from ..store import read_summaries

    figures = plot_paths(args, FIGURE) if args.plot is not None else None
    records = [r for name in args.inputs for r in read_summaries(name)]
    result = fit_summaries(records, args.group_by)
    if args.plot is not None:
        result["figure"] = plot_fit(result, figures[0],
                                    title=f"σ²(φ̄) of {result['points']} packings from {len(args.inputs)} file(s), "
                                    "least-squares line")
        result["plots"] = [result["figure"]]
    if args.json:
        print_json(result)
        return 0
    rows = [("points", result["points"]), ("slope", _pm(result["slope"], result["slope_err"])),
            ("phi(sigma^2 = 0)", _pm(result["intercept"], result["intercept_err"]))]
    for value, fit in result.get("groups", {}).items():
        line = "fewer than two distinct phi_mean" if fit["slope"] is None else \
            f"{_pm(fit['intercept'], fit['intercept_err'])}  (slope {_pm(fit['slope'], fit['slope_err'])})"
        rows.append((f"  {args.group_by} = {value} ({fit['points']} points)", line))
    if "figure" in result:
        rows.append(("figure", result["figure"]))
    print_table(rows)
    print(f"(Puckett, Lechenault & Daniels 2011 measured {PAPER_INTERCEPT[0]} +- {PAPER_INTERCEPT[1]} on driven "
          "experimental packings)")
    return 0


def _pm(value, err) -> str:
    if err is None or err != err:
        return f"{value:.6g}"
    return f"{value:.6g} +- {err:.2g}"
