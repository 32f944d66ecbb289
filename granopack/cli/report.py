"""`granopack report`: figures and a Markdown summary of a campaign, with the σ²(φ̄) fit."""
from __future__ import annotations

import argparse
import math

from .._constants import PAPER_INTERCEPT
from ._common import add_json_flag, add_plot_format_flag, print_json


def add_parser(sub) -> None:
    p = sub.add_parser(
        "report",
        help="write a campaign's figures and report.md; print the fit of sigma^2(phi_mean)",
        description="Read DIR/campaign.h5 and write into DIR (figures as PNG, or PDF / SVG with --plot-format): "
        "variance_plane.png (sigma^2 against "
        "phi_mean, markers by mu, least-squares line and its phi-intercept at sigma^2 = 0), "
        "model_plane.png (the granocentric predictions of each P(s) family), p_phi.png (P, P_L, P_S "
        "of the median point), p_s.png (P(s) at the lowest and highest phi_mean), gap_moments.png "
        "(mean and std of s / r_S against phi_mean), fig4_p_phi.png and fig4_p_s.png (as the paper's "
        "Fig. 4: measured P(phi) against the model's, and P(s) by species pair, for the setting "
        "nearest phi_mean = 0.742) and report.md. Results are set beside the paper's statements about "
        "the same kind of system: LS packings beside its LS simulation, driven ones beside its "
        "experiment (whose phi(sigma^2 = 0) = 0.842 is not a reference for LS packings).",
    )
    p.add_argument("folder", metavar="DIR", help="the campaign folder (holding campaign.h5)")
    add_plot_format_flag(p)
    add_json_flag(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..report import campaign_report, estimate, no_error_note

    summary = campaign_report(args.folder, plot_format=args.plot_format)
    if args.json:
        print_json(summary)
        return 0
    print(f"campaign {summary['campaign']}: {summary['points']} points ({summary['failed']} failed)")
    if summary["intercept"] is None:
        print("fewer than two distinct phi_mean: no line fitted")
    else:
        reference = any(summary["paper"][p]["intercept_reference"] for p in summary["protocols"])
        paper = (f"(paper, driven air-table experiments: {PAPER_INTERCEPT[0]} +- {PAPER_INTERCEPT[1]})" if reference
                 else "(3D: compared with nothing from the 2D paper)" if summary["dim"] == 3
                 else f"(no counterpart in the paper: its {PAPER_INTERCEPT[0]} is from driven experiments)")
        print(f"sigma^2 = {summary['slope']:.4g} phi_mean + {summary['offset']:.4g};  phi(sigma^2 = 0) = "
              f"{estimate(summary['intercept'], summary['intercept_err'], pm='+-')}   {paper}")
        if summary["intercept_err"] is None or math.isnan(summary["intercept_err"]):
            print(f"  {no_error_note(summary['points'])}")
        for mu, fit in summary["by_mu"].items():
            print(f"  mu = {mu} alone ({fit['points']} points): phi(sigma^2 = 0) = "
                  f"{fit['intercept']:.4f} +- {fit['intercept_err']:.4f}")
    for verdict in ("collapse_mu", "collapse_boundary"):  # a driven campaign: do the groups collapse?
        if verdict in summary:
            print(summary[verdict][1])
    for proto in summary["protocols"]:
        part = summary["paper"][proto]
        for st in part["statements"]:
            verdict = {True: "agrees", False: "differs", None: "see report"}[st["agrees"]]
            print(f"paper {st['source']} ({part['system']}): {st['here']} [{verdict}]")
    for path in summary["figures"]:
        print(f"plot {path}")
    print(f"report: {summary['report']}")
    return 0
