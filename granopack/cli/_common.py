"""Small helpers shared by the subcommands: JSON output, tables, typed argument parsers."""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import unicodedata
from typing import Any, Callable

from ..errors import InputError


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout instead of a table")


def check_plot_folder(folder: str) -> None:
    """--plot DIR must be a folder or creatable as one; checked before any work is done."""
    if os.path.exists(folder):
        if not os.path.isdir(folder):
            raise InputError(f"--plot {folder} is a file; expected a folder for the figures")
        return
    parent = os.path.dirname(os.path.abspath(folder))
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise InputError(f"--plot {folder}: cannot create the folder: {parent} is not a folder")


def add_force_flag(parser: argparse.ArgumentParser) -> None:
    """``--force``: overwrite figures of the same name in the ``--plot`` folder (refused otherwise)."""
    parser.add_argument("--force", action="store_true", help="overwrite figures of the same name in the --plot folder")


def plot_paths(args: argparse.Namespace, *stems: str) -> list[str]:
    """The figures ``--plot DIR`` is about to write (``DIR/<stem>.<--plot-format>``), checked
    before any work: the folder is usable, and an existing figure is refused unless ``--force``."""
    from .._figures import file_name, refuse_existing

    check_plot_folder(args.plot)
    paths = [os.path.join(args.plot, file_name(stem, args.plot_format)) for stem in stems]
    if not args.force:
        refuse_existing(paths)
    return paths


def add_plot_format_flag(parser: argparse.ArgumentParser) -> None:
    """``--plot-format``: the file format of every figure the command writes (granopack._figures.FORMATS)."""
    from .._figures import FORMATS

    parser.add_argument("--plot-format", choices=FORMATS, default=FORMATS[0],
                        help=f"file format of the figures: {', '.join(FORMATS)} (default {FORMATS[0]}: "
                        "960 x 720 pixels; pdf and svg are vector files for a paper)")


def print_json(obj: Any) -> None:
    """One JSON object on one line of stdout (NaN/inf become null)."""
    print(json.dumps(_finite(obj), sort_keys=True))


def print_table(rows: list[tuple[str, Any]], file=None) -> None:
    """A two-column table on `file` (default stdout): label, value (floats to 6 digits)."""
    file = sys.stdout if file is None else file
    width = max(_columns(label) for label, _ in rows)
    for label, value in rows:
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        print(f"{label}{' ' * (width - _columns(label))}  {text}", file=file)


def _columns(text: str) -> int:
    """The columns `text` takes on a terminal: combining marks (the bar of φ̄) take none."""
    return sum(not unicodedata.combining(c) for c in text)


def number(kind: Callable[[str], Any], lo: float | None = None, hi: float | None = None,
           lo_open: bool = False) -> Callable[[str], Any]:
    """An argparse `type=` for an int or float in a range, with a message naming the range."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {'an integer' if kind is int else 'a number'}, got {text!r}") from None
        if isinstance(value, float) and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
        if lo is not None and (value < lo or (lo_open and value == lo)):
            raise argparse.ArgumentTypeError(f"expected {'>' if lo_open else '>='} {lo}, got {text}")
        if hi is not None and value > hi:
            raise argparse.ArgumentTypeError(f"expected <= {hi}, got {text}")
        return value

    return parse


def numbers(text: str) -> tuple[float, ...]:
    """An argparse `type=` for comma-separated finite numbers, e.g. ``43,29``."""
    parse = number(float)
    items = [t.strip() for t in text.split(",")]
    if not text.strip() or any(not t for t in items):
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers like 43,29, got {text!r}")
    return tuple(parse(t) for t in items)


def _finite(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if hasattr(obj, "item"):  # numpy scalar
        return _finite(obj.item())
    return obj
