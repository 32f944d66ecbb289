"""PNG figures: one size and resolution for every plot, written atomically.

Figures are drawn on matplotlib's Agg canvas directly (no pyplot state, no display needed)
and saved through :func:`granopack._files.atomic_file`: never half-written (a full disk),
never through a planted link.
"""
from __future__ import annotations

import os

from ._files import atomic_file

__all__ = ["figure", "save", "tex"]


def figure(width: float = 5.0, height: float = 3.8):
    """A new figure and its one axes, ``width × height`` inches at 120 dpi."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=120)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot(111)


def save(fig, path) -> str:
    """Lay `fig` out and write it to `path` (format from the suffix, PNG by default); makes the
    folder if needed. Returns `path` as a str."""
    path = os.fspath(path)
    folder = os.path.dirname(path)
    if folder:
        os.makedirs(folder, exist_ok=True)
    fig.tight_layout()
    with atomic_file(path) as tmp:
        fig.savefig(tmp, format=os.path.splitext(path)[1][1:] or "png")
    return path


def tex(label: str) -> str:
    """'P^δ(s) sweep' -> mathtext '$P^{\\delta}(s)$ sweep' for legends; other labels unchanged."""
    if not label.startswith("P^"):
        return label
    word, space, rest = label.partition(" ")
    head, paren, tail = word[2:].partition("(")
    head = head.replace("δ", r"\delta").replace("λ", r"\lambda")
    return f"$P^{{{head}}}" + (f"({tail}" if paren else "") + "$" + space + rest
