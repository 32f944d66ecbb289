"""`granopack analyze`: local area fractions and gaps of packings read from dumps, pooled over frames."""
from __future__ import annotations

import argparse
import contextlib
import os
import sys
import warnings

from ..errors import InputError
from ..io import format_names, formats, options, read_packings
from ..io.frames import frames_text
from ..io.registry import options_json
from ..fitting import check_label
from ..stats import CONTACT_THRESHOLD_RS, PEAK_BANDWIDTH_RS, analyze, parse_region
from ._common import add_json_flag, number, print_json, print_table

#: Table labels of the summary keys, in order.
LABELS = {
    "phi_mean": "phi_mean (φ̄)",
    "phi_var": "phi_var (σ²)",
    "s_mean_rs": "s_mean / r_S",
    "s_std_rs": "s_std / r_S",
    "s_max_rs": "s_max / r_S (peak of P(s))",
    "s_max_rs_by_pair": "s_max / r_S",
    "s_knee_rs": "knee of P(s) / r_S",
    "p_z": "p_z (contacts)",
    "contact_threshold_rs": "contact threshold / r_S",
    "theta_min_pi": "Θ_j min / π",
    "theta_max_pi": "Θ_j max / π",
    "psi6": "psi6 (global)",
    "psi6_local": "psi6 (mean local)",
    "q6": "Q6",
    "isotropy_p": "isotropy of P(s), p-value",
    "n_mean": "n_mean (n̄)",
    "n_particles": "particles",
    "n_empty": "empty cells",
    "n_frames": "frames",
}


def add_parser(sub) -> None:
    kinds = [f.description for f in formats()]
    listed = " or ".join(filter(None, (", ".join(kinds[:-1]), kinds[-1])))
    p = sub.add_parser(
        "analyze",
        help=f"measure local area fractions and gaps of packings in {listed}",
        description=f"Read packings frame by frame ({'; '.join(kinds)}; optionally gzip-compressed), build their "
        "Laguerre tessellations and pool phi_i = pi r_i^2 / V_i, the edge-to-edge gaps s and the neighbour counts "
        "over all frames of all files. Prints phi_mean, phi_var (population variance), s_mean/r_S, s_std/r_S "
        "(r_S the smallest radius), the paper's measurements (s_max, the peak of P(s), pooled and per species "
        "pair LL/LS/SS; the knee of P(s); p_z, the fraction of gaps below --contact-threshold; the range of the "
        "granocentric angles Theta_j / pi; psi6 global and mean local; Q6 of the in-plane bonds; isotropy_p, a "
        "chi-square test of P(s) across four sectors of bond direction), n_mean, the particles counted, the empty "
        "cells (disks hidden by overlapping neighbours, never counted) and the frames (definitions: docs/hdf5.md). "
        "A packing whose global area fraction exceeds 1, or with more than 10%% of its cells empty, is refused "
        "(exit 2) unless --allow-overlaps; any phi_i > 1 gives one warning line with the count.",
    )
    p.add_argument("inputs", nargs="+", metavar="DUMP", help="input files, analysed in the order given")
    p.add_argument("-o", "--output", metavar="OUT.h5", help="write every sample to an HDF5 analysis file (docs/hdf5.md)")
    p.add_argument("--region", metavar="inner=FRACTION|centres=FRACTION", type=_typed(parse_region),
                   help="count only particles whose whole cell (inner=) or whose centre (centres=) lies in the "
                   "central FRACTION of the box area (the paper keeps the disks of its inner 20%%, centres=0.2; "
                   "default: every particle)")
    p.add_argument("--allow-overlaps", action="store_true",
                   help="analyse a packing whose global area fraction exceeds 1 or with more than 10%% of its "
                   "cells empty (refused by default: usually radii typed as diameters or the wrong radius column)")
    p.add_argument("--format", choices=format_names(), default="auto", help="input format (default: from the first line)")
    _add_reader_options(p)
    p.add_argument("--contact-threshold", type=number(float, 0, lo_open=True), default=CONTACT_THRESHOLD_RS,
                   metavar="S", help="gap below which a neighbour counts as a contact for p_z, in units of r_S "
                   f"(default {CONTACT_THRESHOLD_RS:g})")
    p.add_argument("--peak-bandwidth", type=number(float, 0, lo_open=True), default=PEAK_BANDWIDTH_RS,
                   metavar="S", help="bandwidth of the kernel density estimate that locates the peak s_max of "
                   f"P(s), in units of r_S (default {PEAK_BANDWIDTH_RS:g}: s_max to 0.001 r_S)")
    p.add_argument("--label",
                   help="a label stored with -o (parameters 'label'); 'granopack fit --group-by label' groups by it")
    p.add_argument("--plot", metavar="DIR", help="write P(phi) (with P_L and P_S), P(s), P(s) by species pair "
                   "(s_max and the knee marked) and P(s) by bond direction as PNGs into DIR")
    p.add_argument("--bins", type=number(int, 1, 10_000), default=50, help="histogram bins of the plots (default 50)")
    p.add_argument("--jobs", type=number(int, 1, 1024), default=1, metavar="N",
                   help="worker processes for the tessellations (default 1)")
    add_json_flag(p)
    p.set_defaults(run=run)


def _typed(parse):
    def wrapped(text):
        try:
            return parse(text)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return wrapped


def _add_reader_options(p: argparse.ArgumentParser) -> None:
    """One flag per reader option of the format registry (options of one group exclude each other)."""
    groups = {}
    for opt in options():
        if not opt.flag:
            continue
        if opt.group is not None and opt.group not in groups:
            groups[opt.group] = p.add_mutually_exclusive_group()
        target = p if opt.group is None else groups[opt.group]
        if isinstance(opt.default, bool):
            target.add_argument(opt.cli_flag, dest=opt.name, action="store_const", const=not opt.default,
                                default=opt.default, help=opt.help)
            continue
        extra = {"type": _typed(opt.parse)} if opt.parse is not None else {}
        target.add_argument(opt.cli_flag, dest=opt.name, metavar=opt.metavar, choices=opt.choices,
                            default=opt.default, help=opt.help, **extra)


def _reader_options(args: argparse.Namespace) -> dict:
    return {opt.name: getattr(args, opt.name) for opt in options() if opt.flag}


@contextlib.contextmanager
def _caught_warnings():
    """Collect the warnings (a truncated last frame) as text; the caller prints them as one
    'granopack analyze: warning: ...' line each once the analysis succeeded (an error is the
    only line printed)."""
    previous = warnings.showwarning
    caught: list[str] = []

    def show(message, category, filename, lineno, file=None, line=None):
        caught.append(str(message))

    warnings.showwarning = show
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.filterwarnings("ignore", module="MDAnalysis")
            yield caught
    finally:
        warnings.showwarning = previous


def _check_plot_folder(folder: str) -> None:
    """--plot DIR must be a folder or creatable as one; checked before any work is done."""
    if os.path.exists(folder):
        if not os.path.isdir(folder):
            raise InputError(f"--plot {folder} is a file; expected a folder for the PNGs")
        return
    parent = os.path.dirname(os.path.abspath(folder))
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise InputError(f"--plot {folder}: cannot create the folder: {parent} is not a folder")


def run(args: argparse.Namespace) -> int:
    if args.label is not None:
        check_label(args.label)
    for name in args.inputs:
        if not os.path.exists(name):
            raise InputError(f"{name}: no such file")
        if os.path.isdir(name):
            raise InputError(f"{name} is a directory; expected a dump file")
    if args.output is not None:
        folder = os.path.dirname(os.path.abspath(args.output))
        if os.path.isdir(args.output):
            raise InputError(f"-o {args.output} is a directory; expected an output file name like out.h5")
        if not os.path.isdir(folder):
            raise InputError(f"-o {args.output}: folder {folder} does not exist")
    if args.plot is not None:
        _check_plot_folder(args.plot)
    hashes = {}
    if args.output is not None:
        from ..store import sha256_file

        hashes = {name: sha256_file(name) for name in args.inputs}

    def packings():
        for name in args.inputs:
            yield from read_packings(name, format=args.format, **_reader_options(args))

    with _caught_warnings() as caught:
        try:
            pooled = analyze(packings(), region=args.region, jobs=args.jobs, progress=sys.stderr.isatty(),
                             allow_overlaps=args.allow_overlaps)
        except InputError as exc:
            if "no frames to pool" in str(exc):
                selected = "" if args.frames == slice(None) else f" (--frames {frames_text(args.frames)})"
                why = f": {'; '.join(caught)}" if caught else ""  # a truncated only frame: say so, on the one line
                raise InputError(f"no complete frames selected{selected} in {', '.join(args.inputs)}{why}") from None
            raise
    for message in caught:
        print(f"granopack analyze: warning: {message}", file=sys.stderr)
    if pooled.n_particles == 0:
        raise InputError("no particle was counted: every cell lies outside the --region (or is empty)")
    summary = pooled.summary(contact_threshold_rs=args.contact_threshold, peak_bandwidth_rs=args.peak_bandwidth)
    if args.output is not None:
        from ..store import write_analysis

        parameters = {"inputs": list(args.inputs), "format": args.format,
                      "region": None if args.region is None else str(args.region),
                      "allow_overlaps": args.allow_overlaps, "label": args.label,
                      "contact_threshold_rs": args.contact_threshold, "peak_bandwidth_rs": args.peak_bandwidth,
                      **options_json(_reader_options(args))}
        write_analysis(args.output, pooled, parameters=parameters, hashes=hashes, summary=summary)
    if args.plot is not None:
        write_plots(pooled, args.plot, bins=args.bins, summary=summary)
    if args.json:
        print_json(summary)
    else:
        print_table([(f"{LABELS[k]} ({sub})" if sub else LABELS[k], v) for k, value in summary.items()
                     for sub, v in (value.items() if isinstance(value, dict) else [(None, value)])], file=sys.stdout)
    return 0


def write_plots(pooled, folder: str, *, bins: int = 50, summary: dict | None = None) -> list[str]:
    """Write ``p_phi.png`` (P(φ), P_L, P_S), ``p_s.png`` (P(s/r_S), all and per species pair) and
    the figures of :func:`granopack.stats_figures.write_figures` (`summary`: the measurements to mark)."""
    from ..report import plot_p_phi, plot_p_s
    from ..stats_figures import write_figures

    created = not os.path.isdir(folder)
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--plot {folder}: cannot create the folder: {exc.strerror or exc}") from None
    try:
        paths = [plot_p_phi(pooled, os.path.join(folder, "p_phi.png"), bins=bins)]
        if pooled.n_pairs:
            label = f"s̄ = {pooled.s_mean_rs:.3g} r_S, std = {pooled.s_std_rs:.3g} r_S"
            paths.append(plot_p_s({label: pooled}, os.path.join(folder, "p_s.png"), bins=bins, by_species=True))
            paths += write_figures(pooled, folder, pooled.summary() if summary is None else summary, bins=bins)
    except BaseException:
        if created and not os.listdir(folder):  # a full disk: leave no empty folder of ours behind
            os.rmdir(folder)
        raise
    return paths
