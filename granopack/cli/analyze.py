"""`granopack analyze`: local area fractions and gaps of packings read from dumps, pooled over frames."""
from __future__ import annotations

import argparse
import contextlib
import os
import sys
import warnings

from ..errors import InputError
from ..io import count_frames, format_names, formats, options, read_packings
from ..io.export import write_lammps_dump
from ..io.frames import frames_text, selection_note
from ..io.registry import options_json
from ..io.series import ORDERS, input_files
from ..fitting import check_label
from ..perframe import export_frames, frame_rows, pooling_warnings
from ..stats import CONTACT_THRESHOLD_RS, NOT_APPLICABLE, PEAK_BANDWIDTH_RS, analyze_into, parse_region
from ..stats_figures import FIGURES
from ..store import sha256_file, stream_analysis
from ._common import add_force_flag, add_json_flag, add_plot_format_flag, number, plot_paths, print_json, print_table

#: Table labels of the summary keys, in order.
LABELS = {
    "phi_mean": "phi_mean (φ̄)",
    "phi_var": "phi_var (σ²)",
    "phi_global": "phi_global (Φ)",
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
    "q6_local": "q6 (mean local)",
    "isotropy_p": "isotropy of P(s), p-value",
    "n_mean": "n_mean (n̄)",
    "n_particles": "particles",
    "n_empty": "empty cells",
    "n_frames": "frames",
    "dim": "dimension",
}
#: Labels of the table that differ for spheres: the granocentric angles are solid angles there.
LABELS_3D = {
    "theta_min_pi": "Ω_j min / π (solid angle, sr)",
    "theta_max_pi": "Ω_j max / π (solid angle, sr)",
}


def add_parser(sub) -> None:
    kinds = [f.description for f in formats()]
    listed = " or ".join(filter(None, (", ".join(kinds[:-1]), kinds[-1])))
    p = sub.add_parser(
        "analyze",
        help=f"measure local area (3D: volume) fractions and gaps of packings in {listed}",
        description=f"Read packings frame by frame ({'; '.join(kinds)}; plain or compressed with gzip, bzip2, xz or zstd), build their "
        "Laguerre tessellations (2D disks or 3D spheres, detected from the input; --dim forces it) and pool "
        "phi_i = pi r_i^2 / V_i (3D: (4/3) pi r_i^3 / V_i), the edge-to-edge gaps s and the neighbour counts "
        "over all frames of all files. Prints phi_mean, phi_var (population variance), phi_global (the global "
        "area fraction sum(pi r^2) / box area, or volume fraction in 3D, mean over the frames), s_mean/r_S, s_std/r_S "
        "(r_S the smallest radius), the paper's measurements (s_max, the peak of P(s), pooled and per species "
        "pair LL/LS/SS; the knee of P(s); p_z, the fraction of gaps below --contact-threshold; the range of the "
        "granocentric angles Theta_j / pi; psi6 global and mean local (2D); Q6 of the bonds (in-plane in 2D) and q6_local (3D); isotropy_p, a "
        "chi-square test of P(s) across four sectors of bond direction, which takes the pooled gaps as independent: "
        "frames of one slowly changing packing repeat the same gaps and make it far too small), n_mean, the particles counted, the empty "
        "cells (disks hidden by overlapping neighbours, never counted) and the frames (definitions: docs/hdf5.md). "
        "A packing whose global area fraction exceeds 1, or with more than 10% of its cells empty, is refused "
        "(exit 2) unless --allow-overlaps; any phi_i > 1 gives one warning line with the count. Every frame is "
        "pooled; a warning line says when a pooled frame is a perfect lattice or its phi_mean is far from the "
        "other frames' (--per-frame shows the series). --frames selecting none of a file's frames is an error "
        "naming how many it has; selecting fewer than it asks for is a warning.",
    )
    p.add_argument("inputs", nargs="+", metavar="DUMP",
                   help="input files or quoted glob patterns ('dump.*.lammpstrj': matches in natural name order)")
    p.add_argument("--order", choices=ORDERS, default="timestep",
                   help="order of the inputs: LAMMPS dumps by the timestep of their first frame, so that one file "
                   "per timestep comes in time order whatever the shell did (default; other formats as given), or "
                   "as given")
    p.add_argument("-o", "--output", metavar="OUT.h5", help="write every sample to an HDF5 analysis file (docs/hdf5.md)")
    p.add_argument("--per-frame", action="store_true",
                   help="also show each frame's phi_mean, phi_var, phi_global and particles (--json: a list 'frames' "
                   "of {file, frame, timestep, phi_mean, phi_var, phi_global, n_particles}; frame = its index in its "
                   "file; the table names the file when several were given)")
    p.add_argument("--export", metavar="OUT.dump",
                   help="write a LAMMPS dump for OVITO: every analysed frame, its particles' id type x y z radius, the "
                   "input dump's other numeric columns, and phi, cell_area, n_neighbours, psi6 (|psi6_i|) in 2D or phi, "
                   "cell_volume, n_neighbours, q6 in 3D (nan where a "
                   "particle was not counted); OUT.dump.gz is gzip-compressed (docs/hdf5.md)")
    p.add_argument("--region", metavar="inner=FRACTION|centres=FRACTION", type=_typed(parse_region),
                   help="count only particles whose whole cell (inner=) or whose centre (centres=) lies in the "
                   "central FRACTION of the box area (3D: volume) (the paper keeps the disks of its inner 20%%, centres=0.2; "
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
                   "(s_max and the knee marked) and P(s) by bond direction into DIR (p_phi.png, p_s.png, p_s_pairs.png, "
                   "p_s_sectors.png; --json lists them as plots); an existing file is refused unless --force")
    add_plot_format_flag(p)
    add_force_flag(p)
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


def run(args: argparse.Namespace) -> int:
    if args.label is not None:
        check_label(args.label)
    args.inputs = input_files(args.inputs, order=args.order, format=args.format)
    _check_output("-o", args.output, "out.h5", args.inputs)
    _check_output("--export", args.export, "out.dump", args.inputs)
    if args.export is not None and args.output is not None and os.path.abspath(args.export) == os.path.abspath(args.output):
        raise InputError(f"--export {args.export} is also the -o file; expected two different files")
    if args.plot is not None:
        plot_paths(args, *PLOT_STEMS)
    hashes = {} if args.output is None else {name: sha256_file(name) for name in args.inputs}

    def packings(**more):
        for name in args.inputs:
            yield from read_packings(name, format=args.format, **_reader_options(args), **more)

    parameters = {"inputs": list(args.inputs), "format": args.format,
                  "region": None if args.region is None else str(args.region),
                  "allow_overlaps": args.allow_overlaps, "label": args.label,
                  "contact_threshold_rs": args.contact_threshold, "peak_bandwidth_rs": args.peak_bandwidth,
                  **options_json(_reader_options(args))}
    # the samples go to the HDF5 file frame by frame (without -o: a temporary one), read back for the summary
    with _caught_warnings() as caught, stream_analysis(args.output, parameters=parameters, hashes=hashes) as writer:
        if args.frames != slice(None):  # say what a selection past the end of a file selects, before any work
            for name in args.inputs:
                n = count_frames(name, format=args.format, **_reader_options(args))
                note = selection_note(args.frames, n, name, flag="--frames")
                if note is not None:
                    caught.append(note)
        try:
            # with workers, each reads its own frames: this process only finds where they start
            analyze_into(writer.add, packings(deferred=args.jobs > 1), region=args.region, jobs=args.jobs,
                         progress=sys.stderr.isatty(), allow_overlaps=args.allow_overlaps, spool=writer.spool)
            pooled = writer.stats()
        except InputError as exc:
            if "no frames to pool" in str(exc):
                selected = "" if args.frames == slice(None) else f" (--frames {frames_text(args.frames)})"
                why = f": {'; '.join(caught)}" if caught else ""  # a truncated only frame: say so, on the one line
                raise InputError(f"no complete frames selected{selected} in {', '.join(args.inputs)}{why}") from None
            raise
        if pooled.n_particles == 0:
            raise InputError("no particle was counted: every cell lies outside the --region (or is empty)")
        if args.export is not None:  # a second reading, keeping the inputs' other columns (its warnings: once)
            write_lammps_dump(args.export, export_frames(packings(keep_columns=True), pooled))
        for message in dict.fromkeys(caught + pooling_warnings(pooled)):
            print(f"granopack analyze: warning: {message}", file=sys.stderr)
        summary = pooled.summary(contact_threshold_rs=args.contact_threshold, peak_bandwidth_rs=args.peak_bandwidth)
        writer.finish(summary)
        plots = None if args.plot is None else write_plots(pooled.pooled(), args.plot, bins=args.bins,
                                                             summary=summary, plot_format=args.plot_format)
        rows = frame_rows(pooled) if args.per_frame else None
    if args.json:
        extra = ({} if rows is None else {"frames": rows}) | ({} if plots is None else {"plots": plots})
        print_json({**summary, **extra})
    else:
        labels = LABELS | (LABELS_3D if pooled.dim == 3 else {})
        print_table([(f"{labels[k]} ({sub})" if sub else labels[k], v) for k, value in summary.items()
                     if k not in NOT_APPLICABLE[pooled.dim] and (k != "dim" or value != 2)  # 2D goes without saying
                     for sub, v in (value.items() if isinstance(value, dict) else [(None, value)])], file=sys.stdout)
        if rows is not None:
            _print_series(rows, several=len(args.inputs) > 1)
        for path in plots or []:
            print(f"plot {path}")
    return 0


def _check_output(flag: str, path: str | None, example: str, inputs) -> None:
    """An output file: not a folder, its folder exists, not one of the inputs."""
    if path is None:
        return
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise InputError(f"{flag} {path} is a directory; expected an output file name like {example}")
    if not os.path.isdir(folder):
        raise InputError(f"{flag} {path}: folder {folder} does not exist")
    for name in inputs:
        if os.path.exists(path) and os.path.samefile(path, name):
            raise InputError(f"{flag} {path} is the input {name}; expected a new file name like {example}")


#: Columns of the --per-frame table: (header, row key).
_SERIES = (("frame", "frame"), ("timestep", "timestep"), ("phi_mean", "phi_mean"), ("phi_var", "phi_var"),
           ("phi_global", "phi_global"), ("particles", "n_particles"))


def _print_series(rows: list[dict], *, several: bool) -> None:
    """The per-frame table (with the file of each frame when several were given)."""
    def cell(v):
        return "-" if v is None else f"{v:.6g}" if isinstance(v, float) else str(v)

    header = [h for h, _ in _SERIES] + (["file"] if several else [])
    table = [[cell(r[k]) for _, k in _SERIES] + ([str(r["file"])] if several else []) for r in rows]
    widths = [max(len(c) for c in col) for col in zip(header, *table)]
    print()
    for line in [header, *table]:
        print("  ".join(c.rjust(w) if i < len(_SERIES) else c for i, (c, w) in enumerate(zip(line, widths))).rstrip())


#: The figures `--plot` may write (:func:`write_plots`; the last ones only where there are gaps).
PLOT_STEMS = ("p_phi", "p_s", *FIGURES)


def write_plots(pooled, folder: str, *, bins: int = 50, summary: dict | None = None,
                plot_format: str = "png") -> list[str]:
    """Write ``p_phi`` (P(φ), P_L, P_S), ``p_s`` (P(s/r_S), all and per species pair) and the
    figures of :func:`granopack.stats_figures.write_figures` (`summary`: the measurements to
    mark), in `plot_format` (png, pdf or svg). Returns every path written."""
    from .._figures import file_name
    from ..report import plot_p_phi, plot_p_s
    from ..stats_figures import write_figures

    created = not os.path.isdir(folder)
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--plot {folder}: cannot create the folder: {exc.strerror or exc}") from None
    try:
        paths = [plot_p_phi(pooled, os.path.join(folder, file_name("p_phi", plot_format)), bins=bins)]
        if pooled.n_pairs:
            label = f"s̄ = {pooled.s_mean_rs:.3g} r_S, std = {pooled.s_std_rs:.3g} r_S"
            paths.append(plot_p_s({label: pooled}, os.path.join(folder, file_name("p_s", plot_format)), bins=bins,
                                  by_species=True, title=f"P(s) of {pooled.n_pairs} gaps between neighbours"))
            paths += write_figures(pooled, folder, pooled.summary() if summary is None else summary, bins=bins,
                                   plot_format=plot_format)
    except BaseException:
        if created and not os.listdir(folder):  # a full disk: leave no empty folder of ours behind
            os.rmdir(folder)
        raise
    return paths
