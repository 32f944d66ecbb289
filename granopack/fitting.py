"""The σ²(φ̄) line: its least-squares fit and φ-intercept, pooled and per group, and its figure.

One point per analysed packing: the φ̄ and σ² of an analysis file's summary (every frame of
every input of that ``granopack analyze`` pooled), of a campaign point, or of each point of a
collected ``campaign.h5`` (`granopack.store.read_summaries`). `fit_variance_line` is the fit the
campaign report uses (``granopack report``); `fit_summaries` fits any set of files, optionally
grouped by a key (``granopack fit --group-by``).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np

from . import _figures
from ._checks import Alphabet, token
from .errors import InputError
from .stats import FRACTION_NAME

__all__ = ["LineFit", "fit_variance_line", "fit_summaries", "group_value", "plot_fit", "check_label", "LABEL"]

#: What a label (``granopack analyze --label``) may hold: it reaches figure legends.
LABEL = Alphabet("letters, digits, spaces and _ . , + = : / - (at most 64, starting with a letter or digit)",
                 r"A-Za-z0-9_.,+=:/ \-", r"A-Za-z0-9", 64)


def check_label(text: str) -> str:
    """A label for ``analyze --label``: :data:`LABEL`'s characters only."""
    return token(text, "--label", LABEL)


@dataclass(frozen=True)
class LineFit:
    """Least-squares line σ² = slope · φ̄ + offset, and its φ-intercept at σ² = 0.

    Attributes
    ----------
    slope, slope_err : float
    offset, offset_err : float
    intercept, intercept_err : float
        φ̄ where the line reaches σ² = 0 (the paper: 0.842 ± 0.002), with its standard error by
        propagation of the fit's covariance (NaN with fewer than three points).
    points : int
    """

    slope: float
    slope_err: float
    offset: float
    offset_err: float
    intercept: float
    intercept_err: float
    points: int

    def to_dict(self) -> dict:
        """The fields as a dict (the JSON of ``granopack fit``)."""
        return asdict(self)


def fit_variance_line(phi_mean, phi_var) -> LineFit:
    """Ordinary least squares of σ² against φ̄; errors from the residual variance.

    The covariance of (slope, offset) is (XᵀX)⁻¹ · Σ residual² / (K − 2), as
    ``numpy.polyfit(phi_mean, phi_var, 1, cov=True)``; the intercept −offset / slope has the
    error (∇ᵀ C ∇)^½ with ∇ = (offset / slope², −1 / slope).

    Parameters
    ----------
    phi_mean, phi_var : (K,) array_like
        φ̄ and σ² of each point (K >= 2, not all φ̄ equal).
    """
    x = np.asarray(phi_mean, float)
    y = np.asarray(phi_var, float)
    if x.shape != y.shape or x.ndim != 1 or x.size < 2 or np.ptp(x) == 0:
        raise InputError(f"a line needs at least two points with different phi_mean; got {x.size}")
    k = x.size
    design = np.column_stack((x, np.ones(k)))
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    slope, offset = coef
    if k > 2:
        resid = y - design @ coef
        cov = np.linalg.inv(design.T @ design) * (resid @ resid) / (k - 2)
    else:
        cov = np.full((2, 2), np.nan)
    intercept = -offset / slope
    grad = np.array([offset / slope**2, -1.0 / slope])  # d(intercept)/d(slope, offset)
    var = grad @ cov @ grad
    return LineFit(float(slope), float(math.sqrt(cov[0, 0])), float(offset), float(math.sqrt(cov[1, 1])),
                   float(intercept), float(math.sqrt(var)) if var >= 0 else float("nan"), k)


def group_value(record, key: str) -> str:
    """The value of `key` for one `store.Summarised`, as text (numbers as ``%g``).

    Looked up in a campaign point's attributes (``mu``, ``phi_target``, ``seed``, ``engine``,
    ...), then its engine parameters, then the analysis parameters (``label`` from
    ``granopack analyze --label``, ``region``, ...).

    Raises
    ------
    InputError
        If the record has no such key (the message lists the keys it has).
    """
    places = (record.point, record.point.get("parameters") or {}, record.parameters)
    for place in places:
        if isinstance(place, dict) and _present(place.get(key)):
            value = place[key]
            if isinstance(value, float):
                return f"{value:g}"
            return str(value)
    known = sorted({k for place in places if isinstance(place, dict) for k, v in place.items()
                    if _present(v) and not isinstance(v, (dict, list))})
    raise InputError(f"--group-by {key}: {record.source} has no {key!r} (it has: {', '.join(known) or 'nothing'}); "
                     "give analysis files a label with 'granopack analyze --label TEXT -o FILE'", key="group_by")


def _present(value) -> bool:
    """Whether a stored value is set: not None, and not the NaN an analysis-campaign point
    stores for the μ and Φ it was never grown with."""
    return value is not None and not (isinstance(value, float) and math.isnan(value))


def _line(x, y) -> dict:
    """The fit's fields, or None for each with fewer than two distinct φ̄."""
    if len(x) >= 2 and np.ptp(x) > 0:
        return fit_variance_line(x, y).to_dict()
    return {**{k: None for k in LineFit.__dataclass_fields__}, "points": len(x)}


def fit_summaries(records: Sequence, group_by: str | None = None) -> dict:
    """σ²(φ̄) fitted over every record, and over each group when `group_by` is given.

    Parameters
    ----------
    records : sequence of granopack.store.Summarised
    group_by : str, optional
        A key of :func:`group_value`.

    Returns
    -------
    dict
        ``intercept``, ``intercept_err``, ``slope``, ``slope_err``, ``offset``, ``offset_err``,
        ``points`` (the pooled fit, over distinct points), ``dim`` (2 or 3: the records', all one),
        ``runs`` (per record ``source``, ``phi_mean``, ``phi_var``, ``group`` and ``duplicate_of``:
        the source of an earlier record with bit for bit the same φ̄ and σ², which is left out of
        the fits with a warning, else None), ``duplicates`` (how many were left out), and with `group_by` ``group_by`` and ``groups``: group value -> the same
        fit fields (None where a group has fewer than two distinct φ̄).

    Raises
    ------
    InputError
        With fewer than two distinct φ̄ over all records, a record without a finite φ̄ or σ², or
        records of 2D and 3D packings together (their φ are different quantities).
    """
    dims = {int(r.summary.get("dim", 2)) for r in records}
    if len(dims) > 1:
        raise InputError("the files hold 2D and 3D analyses; a line through local area and volume fractions "
                         "together means nothing: fit each dimension alone")
    runs = []
    for r in records:
        phi, var = r.summary.get("phi_mean"), r.summary.get("phi_var")
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (phi, var)):
            raise InputError(f"{r.source} has no finite phi_mean and phi_var (phi_mean {phi!r}, phi_var {var!r}); "
                             "nothing was counted in it")
        runs.append({"source": r.source, "phi_mean": float(phi), "phi_var": float(var),
                     "group": None if group_by is None else group_value(r, group_by), "duplicate_of": None})
    _mark_duplicates(runs)
    fitted = [r for r in runs if r["duplicate_of"] is None]
    x = np.array([r["phi_mean"] for r in fitted])
    y = np.array([r["phi_var"] for r in fitted])
    if len(fitted) < 2 or np.ptp(x) == 0:
        raise InputError(f"a line needs at least two points with different phi_mean; got {len(fitted)} distinct point"
                         f"{'s' if len(fitted) != 1 else ''}" + (" with the same phi_mean" if len(fitted) > 1 else ""))
    out = {**fit_variance_line(x, y).to_dict(), "dim": dims.pop(), "runs": runs,
           "duplicates": len(runs) - len(fitted)}
    _warn_rising(out, "the line")
    if group_by is not None:
        out["group_by"] = group_by
        out["groups"] = {}
        for value in sorted({r["group"] for r in fitted}, key=_natural):
            sel = [r for r in fitted if r["group"] == value]
            out["groups"][value] = _line(np.array([r["phi_mean"] for r in sel]),
                                         np.array([r["phi_var"] for r in sel]))
            _warn_rising(out["groups"][value], f"the line of {group_by} = {value}")
    return out


def _warn_rising(fit: dict, what: str) -> None:
    """Warn when σ² does not fall with φ̄ (slope >= 0): its φ-intercept, below the points or
    nowhere, is no jamming point (too few points, or too narrow a range of φ̄)."""
    if fit["slope"] is not None and fit["slope"] >= 0:
        warnings.warn(f"{what} rises with phi_mean (slope {fit['slope']:.3g} >= 0): its intercept "
                      f"phi(sigma^2 = 0) = {fit['intercept']:.4g} lies below the points, not where sigma^2 falls to 0; "
                      "more points over a wider range of phi_mean are needed", stacklevel=3)


def _mark_duplicates(runs: list[dict]) -> None:
    """Set ``duplicate_of`` of each run whose (φ̄, σ²) is bit for bit an earlier run's (the same
    file given twice, or the same packing analysed into two files), with one warning each.

    Such a point is not an independent measurement: fitted twice it would pull the line through
    itself and shrink the residuals, so that three points of which two coincide give a line
    through two points with a meaningless error of ~1e-12. It is left out of the fit (and kept in
    ``runs`` with the source it repeats)."""
    first: dict[tuple[float, float], str] = {}
    for run in runs:
        key = (run["phi_mean"], run["phi_var"])
        if key in first:
            run["duplicate_of"] = first[key]
            warnings.warn(f"{run['source']} has the phi_mean and sigma^2 of {first[key]} to the last bit (the same "
                          "packing twice?): fitted once, as one point", stacklevel=3)
        else:
            first[key] = run["source"]


def _natural(text: str):
    """Numbers in numeric order, then other text."""
    try:
        return (0, float(text), "")
    except ValueError:
        return (1, 0.0, text)


def plot_fit(result: dict, path, *, title: str | None = None) -> str:
    """σ² against φ̄: the points (markers by group), each group's line and the pooled line, each
    line drawn to its intercept and labelled with it. `result` as :func:`fit_summaries`."""
    fig, ax = _figures.figure()
    groups = result.get("groups") or {None: None}
    key = result.get("group_by")
    x_lo = min(r["phi_mean"] for r in result["runs"])
    for marker, (value, fit) in zip("os^Dv<>ph*", groups.items()):
        sel = [r for r in result["runs"] if r["group"] == value]
        name = "points" if value is None else f"{key} = {value}".replace("$", r"\$")
        points, = ax.plot([r["phi_mean"] for r in sel], [r["phi_var"] for r in sel], marker, ls="", ms=6,
                          mfc="none", label=name)
        if fit is not None and fit["slope"] is not None:
            _draw_line(ax, fit, min(r["phi_mean"] for r in sel), points.get_color(), "--", name)
    _draw_line(ax, result, x_lo, "k", "-", "all points" if key else "fit")
    ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xlabel(f"mean {FRACTION_NAME[result.get('dim', 2)]} φ̄ (1)")
    ax.set_ylabel("variance σ² of φ (1)")
    if title:
        ax.set_title(title)
    ax.legend(loc="best")
    return _figures.save(fig, path)


def _draw_line(ax, fit: dict, x_lo: float, color, style: str, name: str) -> None:
    err = fit["intercept_err"]
    x_hi = fit["intercept"] if math.isfinite(fit["intercept"]) and fit["intercept"] > x_lo else x_lo + 0.05
    xs = np.linspace(x_lo, x_hi, 50)
    spread = "" if err is None or not math.isfinite(err) else f" ± {err:.3f}"
    ax.plot(xs, fit["slope"] * xs + fit["offset"], style, color=color, lw=1,
            label=f"{name}: φ(σ² = 0) = {fit['intercept']:.3f}{spread}")
