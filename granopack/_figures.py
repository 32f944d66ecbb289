"""Figures: one size, resolution and set of file formats for every plot, written atomically.

Figures are drawn on matplotlib's Agg canvas directly (no pyplot state, no display needed)
and saved through :func:`granopack._files.atomic_file`: never half-written (a full disk),
never through a planted link. Every command that plots takes ``--plot-format`` with the
choices of :data:`FORMATS` (PNG at :data:`DPI`, or vector PDF / SVG).
"""
from __future__ import annotations

import os

from ._files import atomic_file
from .errors import InputError

__all__ = ["DPI", "FORMATS", "SIZE", "WIDE", "figure", "file_name", "legend_outside", "refuse_existing", "save",
           "tex"]

#: The file formats every ``--plot-format`` flag offers; the first is the default.
FORMATS = ("png", "pdf", "svg")
#: Width × height of a one-panel figure (inches) and the resolution of PNGs: 960 × 720 pixels.
SIZE = (6.4, 4.8)
DPI = 150
#: A one-panel figure with its legend to the right of the axes (:func:`legend_outside`): the
#: axes keep about the size of :data:`SIZE`'s.
WIDE = (9.6, 4.8)
#: Text stays text in vector files (editable, searchable): SVG <text>, TrueType fonts in PDF.
_VECTOR_TEXT = {"svg.fonttype": "none", "pdf.fonttype": 42}


def figure(width: float = SIZE[0], height: float = SIZE[1]):
    """A new figure and its one axes, ``width × height`` inches (PNG at :data:`DPI` dpi)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot(111)


def legend_outside(ax) -> None:
    """The legend of `ax` to the right of the axes, never on the data (draw on a :data:`WIDE` figure)."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, frameon=False)


def file_name(stem: str, fmt: str = FORMATS[0]) -> str:
    """``stem.fmt`` for one of :data:`FORMATS` (an `InputError` naming the choices otherwise)."""
    if fmt not in FORMATS:
        raise InputError(f"--plot-format {fmt} is not a valid option. Please choose one of {', '.join(FORMATS)}",
                         key="--plot-format")
    return f"{stem}.{fmt}"


def refuse_existing(paths, flag: str = "--force") -> None:
    """An `InputError` naming the first of `paths` that exists (a figure about to be overwritten)."""
    for path in paths:
        if os.path.lexists(path):
            raise InputError(f"{path} already exists; give {flag} to overwrite it or choose another folder")


def save(fig, path) -> str:
    """Lay `fig` out and write it to `path` (format from the suffix, one of :data:`FORMATS`);
    makes the folder if needed. Returns `path` as a str."""
    path = os.fspath(path)
    fmt = os.path.splitext(path)[1][1:].lower()
    if fmt not in FORMATS:
        raise ValueError(f"figure {path}: the suffix must be one of {', '.join(FORMATS)}")
    folder = os.path.dirname(path)
    if folder:
        os.makedirs(folder, exist_ok=True)
    from matplotlib import rc_context

    fig.tight_layout()
    with atomic_file(path) as tmp, rc_context(_VECTOR_TEXT):
        fig.savefig(tmp, format=fmt, dpi=DPI)
    return path


def tex(label: str) -> str:
    """'P^δ(s) sweep' -> mathtext '$P^{\\delta}(s)$ sweep' for legends; other labels unchanged."""
    if not label.startswith("P^"):
        return label
    word, space, rest = label.partition(" ")
    head, paren, tail = word[2:].partition("(")
    head = head.replace("δ", r"\delta").replace("λ", r"\lambda")
    return f"$P^{{{head}}}" + (f"({tail}" if paren else "") + "$" + space + rest
