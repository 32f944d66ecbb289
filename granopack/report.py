"""Figures and the campaign report: σ²(φ̄) with its linear fit, P(φ), P(s), the model families,
and what the paper says about the same kind of system.

Figures are PNG (or PDF / SVG: ``granopack report --plot-format``), drawn with matplotlib's
Agg canvas (no display needed).

Like with like. The paper's φ(σ² = 0) = 0.842 ± 0.002 is the fit of its *driven* air-table
experiments (constant pressure CP and constant volume CV); its Lubachevsky–Stillinger (LS)
packings get statements of their own (Fig. 4c,d at φ̄ = 0.742; the loose packings, φ̄ < 0.6).
Each point's protocol (the ``/point`` attribute ``protocol``; points without one were grown by
LS inflation, as every engine does today) picks, in :data:`PAPER_SYSTEMS`, which of the
paper's statements its results are set beside. A driven protocol (a later engine) records
``protocol = "driven"`` and is compared with the experiment.

A campaign of 3D packings (spheres; φ a local volume fraction) is compared with nothing from
the paper, whose measurements are all of 2D disks (:data:`NO_3D_SYSTEM`): its report has the
σ²(φ̄) fit and the figures, no paper statements and no section "as the paper's Fig. 4".
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from . import _figures
from ._constants import (PAPER_DENSE_PHI, PAPER_FIG4_PHI_MEAN, PAPER_INTERCEPT, PAPER_LOOSE_PHI,
                         PAPER_LOOSE_VAR_PEAK)
from .errors import InputError
from .families import pair_radii, parse_spec
from .fitting import LineFit, fit_variance_line
from .granocentric import moments
from .stats import FRACTION_NAME, PARTICLE_NAME

#: Report figures (file names without the format's suffix), written into the campaign folder
#: (the Fig. 4 pair: see `FIG4_FIGURES`).
FIGURES = ("variance_plane", "model_plane", "p_phi", "p_s", "gap_moments")
#: The paper's Fig. 4 for the campaign's setting nearest φ̄ = 0.742: P^sim(φ) against P^g(φ), P^sim(s).
FIG4_FIGURES = ("fig4_p_phi", "fig4_p_s")
#: Legend names of the species pairs of P(s), by the number of large disks in the pair
#: (:meth:`granopack.stats.PooledStats.pair_kinds`).
PAIR_NAMES = {2: "large–large", 1: "large–small", 0: "small–small"}
REPORT_NAME = "report.md"
#: The protocol of points that record none: Lubachevsky–Stillinger growth (both engines).
DEFAULT_PROTOCOL = "ls"
#: Gaps below this (in r_S) count as contacts, s ≈ 0, for the Fig. 4d statement.
CONTACT_RS = 0.01


def plot_p_phi(pooled, path, *, bins: int = 50, title: str | None = None) -> str:
    """P(φ) with P_L and P_S (they add up to P), from a `stats.PooledStats`; `path` any of
    :data:`granopack._figures.FORMATS`."""
    h = pooled.p_phi(bins=bins)
    fig, ax = _figures.figure()
    ax.plot(h.centres, h.density, "k-", label="P(φ), all cells")
    things = PARTICLE_NAME[pooled.dim]
    if pooled.large.any():
        ax.plot(h.centres, h.parts["large"], "--", color="C0", label=f"P_L(φ), large {things} (part of P)")
        ax.plot(h.centres, h.parts["small"], ":", color="C3", label=f"P_S(φ), small {things} (part of P)")
    ax.set_xlabel(_fraction_label(pooled.dim))
    ax.set_ylabel("P(φ) (probability density, 1)")
    ax.set_title(title or f"P(φ) of {pooled.n_particles} cells: φ̄ = {pooled.phi_mean:.4f}, "
                 f"σ² = {pooled.phi_var:.3g}")
    ax.legend(loc="best")
    return _figures.save(fig, path)


def _fraction_label(dim: int, mean: bool = False) -> str:
    """The axis label of φ (or φ̄): its name in `dim` dimensions, in 3D with its definition."""
    name = f"mean {FRACTION_NAME[dim]} φ̄" if mean else f"{FRACTION_NAME[dim]} φ"
    return f"{name} (1)" if dim == 2 else f"{name} = (4/3)π r³ / V_i, V_i in length³ (1)"


def _log_density(ax, edges, values, total: int, style: str, **kw) -> None:
    """P(s) of `values` on `edges`, normalised by `total` samples, drawn without its empty bins
    (a log axis would show them as spikes to −∞)."""
    counts, _ = np.histogram(values, bins=edges)
    density = counts / (total * np.diff(edges))
    centres = 0.5 * (edges[1:] + edges[:-1])
    ax.plot(centres[counts > 0], density[counts > 0], style, **kw)


def plot_p_s(curves: dict, path, *, bins: int = 50, by_species: bool = False, title: str | None = None) -> str:
    """P(s / r_S) on a log scale, empty bins left out: one line per labelled `stats.PooledStats`
    in `curves` (with `by_species`, also its parts by species pair: large–large, large–small,
    small–small, :data:`PAIR_NAMES`); `path` any of :data:`granopack._figures.FORMATS`."""
    fig, ax = _figures.figure()
    for k, (label, pooled) in enumerate(curves.items()):
        s = pooled.gaps / pooled.r_small
        edges = pooled.p_s(bins=bins).edges  # its bins (a lattice's single gap value included)
        colour = "k" if len(curves) == 1 else f"C{k}"
        _log_density(ax, edges, s, s.size, "-", color=colour, lw=1.4, label=f"{label}: all pairs ({s.size} gaps)")
        kinds = pooled.pair_kinds()
        if by_species and np.unique(kinds[kinds >= 0]).size > 1:
            prefix = f"{label}: " if len(curves) > 1 else ""
            for dash, kind in zip(("--", "-.", ":"), (2, 1, 0)):
                if np.any(kinds == kind):
                    _log_density(ax, edges, s[kinds == kind], s.size, dash, lw=0.9,
                                 **({"color": colour} if len(curves) > 1 else {}),
                                 label=f"{prefix}{PAIR_NAMES[kind]} (part of P)")
    ax.set_yscale("log")
    ax.set_xlabel("edge-to-edge gap s / r_S (1)")
    ax.set_ylabel("P(s / r_S) (probability density, 1)")
    if title:
        ax.set_title(title)
    ax.legend(loc="best")
    return _figures.save(fig, path)


def campaign_report(folder, *, plot_format: str = _figures.FORMATS[0]) -> dict:
    """Write the report of a campaign folder: the figures (in `plot_format`, one of
    :data:`granopack._figures.FORMATS`) and ``report.md``.

    Reads ``<folder>/campaign.h5``. Returns the summary (the ``granopack report --json``
    object): ``dim`` (2 or 3: the points', all one), ``points``, ``intercept``,
    ``intercept_err``, ``slope``, ``slope_err`` (the errors NaN, JSON null, for a line through
    two points, which has none),
    ``failed``, ``figures``, ``report``, ``by_mu`` (the same fit for each friction with at
    least three points), ``runs`` (per point ``source`` (:data:`SOURCES`: ``engine`` or
    ``inputs``), ``phi_target``, ``mu`` (None for an analysis campaign's point, which has
    ``input``, its file or folder, and ``files``, their number, instead), ``seed``, ``protocol``,
    ``phi_mean``, ``phi_var`` (with ``phi_mean_se``, ``phi_var_se``: standard errors of
    independent cells, a lower bound), ``s_mean_rs``, ``s_std_rs``, ``n_mean``, ``key``,
    ``replica``, and the model's ``phi_mean``/``phi_var`` (with their ``_se``)/``n_mean``/
    ``s_mean_rs`` per gap spec),
    ``protocols`` (those of the points), ``paper`` (per protocol: the paper's system,
    whether its 0.842 ± 0.002 is a reference for this fit, and its statements set beside
    these results, :func:`paper_statements`; :data:`NO_3D_SYSTEM` for each in 3D; existing
    files: `PointSource.paper`, none) and ``fig4``
    (:func:`fig4_section`; None in 3D).
    """
    from .compare import plot_variance_plane
    from .store import read_campaign

    folder = Path(folder)
    attrs, points, failures = read_campaign(folder / "campaign.h5")
    from .report_driven import campaign_report as driven_report, is_driven  # the driven protocol's report
    if is_driven(points):
        return driven_report(folder)
    if not points:
        raise InputError(f"{folder}: no finished points yet; nothing to report")
    dims = {p.analysis.pooled.dim for p in points}
    if len(dims) > 1:
        raise InputError(f"{folder}: the campaign holds 2D and 3D points; expected one dimension")
    dim = dims.pop()
    names = [_figures.file_name(stem, plot_format) for stem in FIGURES]
    runs = []
    for p in points:
        pooled = p.analysis.pooled
        se = moments(pooled.phi, pooled.neighbours)
        source = source_of(p)
        runs.append({
            "key": p.key, "source": source, **SOURCES[source].settings(p.meta),
            "seed": int(p.meta["seed"]), "replica": int(p.meta["replica"]), "protocol": protocol_of(p),
            "phi_global": float(p.meta["phi_global"]), "max_overlap_rs": float(p.meta["max_overlap_rs"]),
            "phi_mean": pooled.phi_mean, "phi_var": pooled.phi_var, "phi_mean_se": se["phi_mean_se"],
            "phi_var_se": se["phi_var_se"], "s_mean_rs": pooled.s_mean_rs,
            "s_std_rs": pooled.s_std_rs, "n_mean": pooled.n_mean, "n_particles": pooled.n_particles,
            "model": {f: {**{k: float(m[k]) for k in ("phi_mean", "phi_var", "phi_mean_se", "phi_var_se")},
                          "n_mean": float(m["n_mean"]), "s_mean_rs": float(m["gap_mean"]) / pooled.r_small}
                      for f, m in p.models.items()},
        })
    x = np.array([r["phi_mean"] for r in runs])
    y = np.array([r["phi_var"] for r in runs])
    fit = fit_variance_line(x, y) if len(runs) >= 2 and np.ptp(x) > 0 else None
    protocols = sorted({r["protocol"] for r in runs})
    figures = [_variance_figure(runs, fit, folder / names[0], protocols, dim)]
    families = list(dict.fromkeys(f for r in runs for f in r["model"]))
    figures.append(plot_variance_plane(
        folder / names[1], measured=tuple(np.array([r[k] for r in runs]) for k in _PLANE_KEYS),
        points={_family_label(f): tuple(np.array([r["model"][f][k] if f in r["model"] else math.nan for r in runs])
                                        for k in _PLANE_KEYS) for f in families},
        title=f"σ²(φ̄) of {len(runs)} packings and the granocentric model's predictions for each\n"
              f"(as the paper's Fig. 5a; thin lines join a packing to its predictions)", dim=dim))
    order = np.argsort(x)
    median = points[order[len(order) // 2]]
    pooled = median.analysis.pooled
    bins = median.analysis.parameters.get("analysis", {})
    figures.append(plot_p_phi(pooled, folder / names[2], bins=bins.get("phi_bins", 50),
                              title=f"P(φ) of the median packing ({_describe(median)})\n"
                                    f"{pooled.n_particles} cells: φ̄ = {pooled.phi_mean:.4f}, σ² = {pooled.phi_var:.3g}"))
    lo, hi = points[order[0]], points[order[-1]]
    figures.append(plot_p_s({f"φ̄ = {p.analysis.pooled.phi_mean:.3f}": p.analysis.pooled for p in (lo, hi)},
                            folder / names[3], bins=bins.get("gap_bins", 50),
                            title=f"P(s) of the loosest and densest packings\n({_describe(lo)}; {_describe(hi)})"))
    figures.append(_gap_figure(runs, folder / names[4], dim))
    fig4 = {"figures": []} if dim == 3 else fig4_section(  # the paper's Fig. 4 is of 2D packings
        points, folder, phi_bins=bins.get("phi_bins", 50), gap_bins=bins.get("gap_bins", 50), plot_format=plot_format)
    figures += fig4["figures"]
    by_mu = {}
    for mu, sel in _by_mu(runs):
        xs = np.array([r["phi_mean"] for r in sel])
        if mu is not None and len(sel) >= 3 and np.ptp(xs) > 0:
            f = fit_variance_line(xs, [r["phi_var"] for r in sel])
            by_mu[f"{mu:g}"] = {"points": f.points, "intercept": f.intercept, "intercept_err": f.intercept_err,
                                "slope": f.slope, "slope_err": f.slope_err}
    paper = {}
    for proto in protocols:
        sel = [(r, p) for r, p in zip(runs, points) if r["protocol"] == proto]
        sub_x = np.array([r["phi_mean"] for r, _ in sel])
        sub_fit = (fit if len(protocols) == 1 else
                   fit_variance_line(sub_x, [r["phi_var"] for r, _ in sel]) if len(sel) >= 2 and np.ptp(sub_x) > 0
                   else None)
        source = SOURCES[sel[0][0]["source"]]
        paper[proto] = NO_3D_SYSTEM if dim == 3 else source.paper if source.paper is not None else paper_statements(
            proto, [r for r, _ in sel], [p for _, p in sel], sub_fit, fig4 if proto == fig4.get("protocol") else None)
    summary = {
        "campaign": str(attrs.get("campaign_name", "")), "dim": dim, "points": len(runs), "failed": len(failures),
        "planned": int(attrs.get("n_points", len(runs))),
        "intercept": fit.intercept if fit else None, "intercept_err": fit.intercept_err if fit else None,
        "slope": fit.slope if fit else None, "slope_err": fit.slope_err if fit else None,
        "offset": fit.offset if fit else None, "offset_err": fit.offset_err if fit else None, "by_mu": by_mu,
        "protocols": protocols, "paper": paper,
        "fig4": None if dim == 3 else {k: v for k, v in fig4.items() if k != "figures"},
        "figures": [str(f) for f in figures], "report": str(folder / REPORT_NAME), "runs": runs,
    }
    _write_markdown(folder / REPORT_NAME, summary, fit, families, summary["fig4"], [Path(f).name for f in figures])
    return summary


def estimate(value: float, err: float | None, digits: int = 4, pm: str = "±") -> str:
    """``value ± err`` with `digits` decimals, or `value` alone when it has no standard error
    (None or NaN: a line through two points)."""
    if err is None or not math.isfinite(err):
        return f"{value:.{digits}f}"
    return f"{value:.{digits}f} {pm} {err:.{digits}f}"


def no_error_note(points: int) -> str:
    """What the report says of a fit without standard errors."""
    return f"a line through {points} points has no standard error (it needs 3 or more)"


#: The keys of a point (measured or predicted) in the variance plane: φ̄, σ² and their standard errors.
_PLANE_KEYS = ("phi_mean", "phi_var", "phi_mean_se", "phi_var_se")


def protocol_of(point) -> str:
    """The protocol a point's packing was made with (``/point`` attribute ``protocol``, default
    :data:`DEFAULT_PROTOCOL`, LS growth); a key of :data:`PAPER_SYSTEMS`."""
    return str(point.meta.get("protocol", DEFAULT_PROTOCOL))


def _describe(point) -> str:
    """A point as a person names it: its setting (target Φ, friction) and replica (not the
    seed), or the file or folder an analysis campaign's point read."""
    return SOURCES[source_of(point)].describe(point.meta)


@dataclass(frozen=True)
class PointSource:
    """What the report knows of the points of one source (`source_of`), and how it names them.

    Attributes
    ----------
    settings : callable
        ``settings(meta) -> dict``: ``phi_target`` and ``mu`` (None where the source has none)
        and the source's own entries of a run (an analysis point's ``input`` and ``files``).
    setting : callable
        ``setting(meta) -> tuple``: what points of one setting share (replicas pooled).
    describe : callable
        ``describe(meta) -> str``: a point, for figure titles.
    where : callable
        ``where(meta) -> str``: a setting, for the Fig. 4 section.
    columns : tuple of str
        The first columns of report.md's table of points; ``cells(run) -> list of str`` fills them.
    cells : callable
    paper : dict or None
        What is set beside the paper for points of this source, instead of the statements of
        their protocol (:func:`paper_statements`); None: those.
    """

    settings: Callable[[dict], dict]
    setting: Callable[[dict], tuple]
    describe: Callable[[dict], str]
    where: Callable[[dict], str]
    columns: tuple[str, ...]
    cells: Callable[[dict], list]
    paper: dict | None = None


def _grown_where(m) -> str:
    return f"{_target_symbol(m)} = {float(m['phi_target']):g}, μ = {float(m['mu']):g}"


def _input_count(m) -> int:
    """The number of files an analysis point read (``/point`` attribute ``inputs``, JSON text)."""
    return len(json.loads(m["inputs"]))


#: The sources of points: packings grown by an engine, or existing files (an analysis campaign,
#: ``[inputs]``: no target, no friction, only the files).
SOURCES: dict[str, PointSource] = {
    "engine": PointSource(
        settings=lambda m: {"phi_target": float(m["phi_target"]), "mu": float(m["mu"])},
        setting=lambda m: ("engine", float(m["phi_target"]), float(m["mu"])),
        describe=lambda m: f"{_grown_where(m)}, replica {int(m['replica'])}",
        where=_grown_where,
        columns=("Φ target", "μ", "seed"),
        cells=lambda r: [f"{r['phi_target']:g}", f"{r['mu']:g}", str(r["seed"])]),
    "inputs": PointSource(
        settings=lambda m: {"phi_target": None, "mu": None, "input": str(m["input"]), "files": _input_count(m)},
        setting=lambda m: ("inputs", str(m["input"])),
        describe=lambda m: str(m["input"]),
        where=lambda m: f"input {m['input']}",
        columns=("input", "files", "model seed"),
        cells=lambda r: [r["input"], str(r["files"]), str(r["seed"])],
        paper={"system": None, "intercept_reference": False, "statements": [],
               "description": "existing files, analysed as they were found: how their packings were made is not "
                              "recorded, so none of the paper's statements is set beside them (its φ(σ² = 0) = "
                              f"{PAPER_INTERCEPT[0]} ± {PAPER_INTERCEPT[1]} is the fit of its driven air-table "
                              "experiments)"}),
}


def source_of(point) -> str:
    """Where a point's packings came from, a key of :data:`SOURCES`: ``"inputs"`` for a point of
    an analysis campaign (its ``/point`` attribute ``input``), else ``"engine"``."""
    return "inputs" if "input" in point.meta else "engine"


def _target_symbol(meta) -> str:
    """φ̄ for a point grown to a mean local fraction (``target`` phi_local), else Φ."""
    return "φ̄" if str(meta.get("target", "phi")) == "phi_local" else "Φ"


def _family_label(family: str) -> str:
    """The paper's symbol, with the campaign's spelling of the gap spec."""
    try:
        return f"{parse_spec(family, own=True, files=False).label} ({family})"
    except InputError:  # a family this installation does not declare (a file from elsewhere)
        return family


# ------------------------------------------------------------------------------ the paper's Fig. 4

def _settings(points) -> list[list]:
    """The points grouped by setting (grown: Φ target, μ and protocol, replicas together; an
    analysis campaign's: each input alone), plan order."""
    groups: dict = {}
    for p in points:
        groups.setdefault((SOURCES[source_of(p)].setting(p.meta), protocol_of(p)), []).append(p)
    return list(groups.values())


def _pooled_phi(points) -> np.ndarray:
    return np.concatenate([p.analysis.pooled.phi for p in points])


def _pooled_gaps_rs(points) -> tuple[np.ndarray, dict]:
    """s / r_S of every gap of `points` (each point's own r_S) and the masks of the species pairs
    (``large–large``, ``large–small``, ``small–small``; none if particle types do not name the radii)."""
    gaps, pairs = [], []
    for p in points:
        pooled = p.analysis.pooled
        gaps.append(pooled.gaps / pooled.r_small)
        try:
            pr = pair_radii(pooled.gap_types, pooled.phi_types, pooled.phi_radii)
        except InputError:
            pr = None
        pairs.append(None if pr is None else (pr > 0.5 * (pooled.phi_radii.min() + pooled.phi_radii.max())))
    s = np.concatenate(gaps)
    if any(pr is None for pr in pairs) or not np.concatenate(pairs).any():
        return s, {}
    large = np.concatenate(pairs)
    n_large = large.sum(axis=1)
    return s, {"large–large": n_large == 2, "large–small": n_large == 1, "small–small": n_large == 0}


def fig4_section(points, folder, *, phi_bins: int = 50, gap_bins: int = 50,
                 plot_format: str = _figures.FORMATS[0]) -> dict:
    """The paper's Fig. 4 for this campaign: P^sim(φ) against the model's P^g(φ) (Fig. 4a–c)
    and P^sim(s) by species pair (Fig. 4d), for the setting whose φ̄ is nearest 0.742.

    A setting is the points of one Φ target, μ and protocol (its replicas pooled), or one input
    of an analysis campaign (a file, or a folder with ``group_by = "parent"``); a campaign of a
    single setting uses all its points, whatever its φ̄.

    Returns
    -------
    dict
        ``phi_target``, ``mu`` (None for existing files, with their ``input`` and ``files``),
        ``setting`` (as the report names it), ``protocol``, ``points`` (keys), ``phi_mean``, ``phi_var``,
        ``n_cells`` of the pooled measurement; ``models``: per gap spec ``phi_mean``,
        ``phi_var``, ``d_phi_mean`` (model − measured), ``var_ratio`` (model / measured),
        ``ks``, ``low_tail`` (the model's fraction below the measured 10th percentile of φ,
        0.10 for the measurement itself); ``s_peak_rs`` and ``s_peak_bin_rs`` (centre and edges
        of the highest bin of P^sim(s / r_S), ``gap_bins`` bins up to max(1, the 99.9th
        percentile)), ``peak_at_zero`` (that bin holds s = 0), ``contact_fraction`` (gaps s < ``CONTACT_RS`` r_S, negative ones
        included); ``figures`` (the two figures, :data:`FIG4_FIGURES` in `plot_format`).
    """
    from .compare import compare, plot_pdf

    settings = _settings(points)
    chosen = min(settings, key=lambda g: abs(float(np.mean([p.analysis.pooled.phi_mean for p in g]))
                                             - PAPER_FIG4_PHI_MEAN))
    phi = _pooled_phi(chosen)
    low = float(np.quantile(phi, 0.10))
    families = list(dict.fromkeys(f for p in chosen for f in p.models))
    models = {}
    for f in families:
        model_phi = np.concatenate([p.models[f]["phi"] for p in chosen if f in p.models])
        c = compare(phi, model_phi)
        models[f] = {"phi_mean": c.phi_mean_model, "phi_var": c.phi_var_model, "d_phi_mean": c.d_phi_mean,
                     "var_ratio": c.phi_var_model / c.phi_var_measured, "ks": c.ks,
                     "low_tail": float(np.mean(model_phi < low))}
    s, parts = _pooled_gaps_rs(chosen)
    head = chosen[0].meta
    source = SOURCES[source_of(chosen[0])]
    setting = source.where(head)
    where = f"{setting}, {len(chosen)} packing(s), {phi.size} cells: φ̄ = {phi.mean():.4f}"
    folder = Path(folder)
    fig_phi = plot_pdf(phi, {_family_label(f): np.concatenate([p.models[f]["phi"] for p in chosen if f in p.models])
                             for f in families}, folder / _figures.file_name(FIG4_FIGURES[0], plot_format),
                       bins=phi_bins,
                       title=f"Measured $P^{{sim}}(φ)$ and the model's $P^{{g}}(φ)$, as the paper's Fig. 4c\n{where}")
    fig_s, (peak_lo, peak_hi) = _fig4_gap_figure(s, parts, folder / _figures.file_name(FIG4_FIGURES[1], plot_format),
                                                 gap_bins,
                                                 title=f"$P^{{sim}}(s)$ by species pair, as the paper's Fig. 4d\n{where}")
    return {**source.settings(head), "setting": setting, "protocol": protocol_of(chosen[0]),
            "points": [p.key for p in chosen], "phi_mean": float(phi.mean()), "phi_var": float(phi.var()),
            "n_cells": int(phi.size), "models": models, "s_peak_rs": 0.5 * (peak_lo + peak_hi),
            "s_peak_bin_rs": [peak_lo, peak_hi], "peak_at_zero": bool(peak_lo <= 0.0 < peak_hi),
            "contact_fraction": float(np.mean(s < CONTACT_RS)), "figures": [fig_phi, fig_s]}


def _fig4_gap_figure(s, parts: dict, path, bins: int, *, title: str) -> tuple[str, tuple[float, float]]:
    """P(s / r_S) on a log scale (empty bins left out), with its species-pair parts; returns the
    path and the edges of the highest bin (s / r_S)."""
    top = max(float(np.quantile(s, 0.999)), 1.0)
    edges = np.linspace(min(float(s.min()), 0.0), top, bins + 1)
    counts, _ = np.histogram(s, bins=edges)
    fig, ax = _figures.figure()
    _log_density(ax, edges, s, s.size, "k-", lw=1.4, label=f"all pairs ({s.size} gaps)")
    for style, (name, mask) in zip(("--", "-.", ":"), parts.items()):
        _log_density(ax, edges, s[mask], s.size, style, lw=1, label=f"{name} (part of P)")
    ax.set_yscale("log")
    ax.set_xlabel("edge-to-edge gap s / r_S (1)")
    ax.set_ylabel("P(s / r_S) (probability density, 1)")
    ax.set_title(title)
    ax.legend(loc="best")
    k = int(np.argmax(counts))
    return _figures.save(fig, path), (float(edges[k]), float(edges[k + 1]))


# ------------------------------------------------------------------------------ the paper's statements

@dataclass(frozen=True)
class PaperSystem:
    """The system of the paper a protocol's packings are compared with.

    Attributes
    ----------
    name : str
        E.g. ``"Lubachevsky–Stillinger simulation"``.
    description : str
        What the paper did, one sentence for the report.
    intercept_reference : bool
        Whether the paper's φ(σ² = 0) = 0.842 ± 0.002 is a reference for these packings' fit.
    statements : callable
        ``statements(runs, points, fit, fig4) -> list of dict`` (:func:`paper_statements`).
    """

    name: str
    description: str
    intercept_reference: bool
    statements: Callable[..., list]


def _statement(source: str, paper: str, here: str, agrees, **values) -> dict:
    return {"source": source, "paper": paper, "here": here, "agrees": agrees, "values": values}


def _ls_statements(runs, points, fit, fig4) -> list[dict]:
    out = []
    if fig4 is not None:
        near = abs(fig4["phi_mean"] - PAPER_FIG4_PHI_MEAN) <= 0.01
        at = (f"at φ̄ = {fig4['phi_mean']:.4f}" + ("" if near else
              f" (the paper's is {PAPER_FIG4_PHI_MEAN}: not the same packing density, compare with care)"))
        emp = fig4["models"].get("empirical")
        if emp is not None:
            out.append(_statement(
                "Fig. 4c", f"YADE LS packing, 10^4 disks, μ = 0.5, φ̄ = {PAPER_FIG4_PHI_MEAN}: the model with "
                "P^sim(s) agrees quantitatively with P^sim(φ) in peak and shape",
                f"{at}: P^exp model φ̄ {emp['d_phi_mean']:+.4f} from the measured, σ² × {emp['var_ratio']:.3f}, "
                f"KS = {emp['ks']:.3f}", None, d_phi_mean=emp["d_phi_mean"], var_ratio=emp["var_ratio"],
                ks=emp["ks"]))
        out.append(_statement(
            "Fig. 4d", "the peak of P^sim(s) is at s = 0 (slowly damped growth leaves most contacts at s = 0)",
            f"{at}: the highest bin of P(s / r_S) is [{fig4['s_peak_bin_rs'][0]:.3g}, {fig4['s_peak_bin_rs'][1]:.3g}) "
            f"r_S{', the one holding s = 0' if fig4['peak_at_zero'] else ''}; "
            f"{100 * fig4['contact_fraction']:.1f} % of the gaps are below {CONTACT_RS} r_S",
            fig4["peak_at_zero"], s_peak_rs=fig4["s_peak_rs"], contact_fraction=fig4["contact_fraction"]))
    loose = [r for r in runs if r["phi_mean"] < PAPER_LOOSE_PHI]
    groups: dict = {}
    for r in loose:  # replicas averaged: a maximum is a setting's, not one packing's noise
        groups.setdefault((r["phi_target"], r["mu"]), []).append(r)
    means = sorted((float(np.mean([r["phi_mean"] for r in g])), float(np.mean([r["phi_var"] for r in g])))
                   for g in groups.values())
    if len(means) >= 3:
        k = max(range(len(means)), key=lambda i: means[i][1])
        emp = [(r["model"]["empirical"], r) for r in loose if "empirical" in r["model"]]
        ratio = [m["phi_var"] / r["phi_var"] for m, r in emp]
        d_mean = [m["phi_mean"] - r["phi_mean"] for m, r in emp]
        interior = 0 < k < len(means) - 1
        here = (f"{len(means)} settings ({len(loose)} points) below φ̄ = {PAPER_LOOSE_PHI}, replicas averaged: the "
                f"largest σ² ({means[k][1]:.3g}) is at φ̄ = {means[k][0]:.3f}"
                + ("" if interior else " (an end of the range: no maximum inside it)"))
        if ratio:
            here += (f"; P^exp model σ² / measured from {min(ratio):.3f} to {max(ratio):.3f}, φ̄ off by "
                     f"{min(d_mean):+.4f} to {max(d_mean):+.4f}")
        out.append(_statement(
            "Fig. 5 text", f"loose LS packings (φ̄ < {PAPER_LOOSE_PHI}): σ²(φ̄) rises through a maximum near "
            f"φ̄ ≈ {PAPER_LOOSE_VAR_PEAK}; the model underestimates σ² while φ̄ agrees",
            here, bool(interior and ratio and max(ratio) < 1), phi_at_max_var=means[k][0],
            var_ratio_min=min(ratio, default=None), var_ratio_max=max(ratio, default=None)))
    dense = [p for p in points if p.analysis.pooled.phi_mean >= PAPER_DENSE_PHI and "empirical" in p.models]
    if dense:
        tails = []
        for p in dense:
            phi = p.analysis.pooled.phi
            tails.append(float(np.mean(p.models["empirical"]["phi"] < np.quantile(phi, 0.10))))
        out.append(_statement(
            "Fig. 4 text", f"denser packings (φ̄ ≳ {PAPER_DENSE_PHI}): the model is systematically high on the "
            "low-φ side of P(φ)",
            f"{len(dense)} points with φ̄ >= {PAPER_DENSE_PHI}: the P^exp model puts {min(tails):.3f} to "
            f"{max(tails):.3f} of its cells below the measured 10th percentile of φ (0.10 if it matched)",
            bool(min(tails) > 0.10), low_tail_min=min(tails), low_tail_max=max(tails)))
    if fit is not None:
        out.append(_statement(
            "Fig. 2b", f"the φ(σ² = 0) = {PAPER_INTERCEPT[0]} ± {PAPER_INTERCEPT[1]} of the paper is the fit of its "
            "driven experiments: the paper fits no line to its LS packings",
            f"this campaign's LS fit gives φ(σ² = 0) = {estimate(fit.intercept, fit.intercept_err)}"
            f"{'' if math.isfinite(fit.intercept_err) else ' (' + no_error_note(fit.points) + ')'}; it has no "
            "counterpart in the paper", None, intercept=fit.intercept, intercept_err=fit.intercept_err))
    return out


def _driven_statements(runs, points, fit, fig4) -> list[dict]:
    out = []
    if fit is not None:
        diff = fit.intercept - PAPER_INTERCEPT[0]
        sigma = math.hypot(fit.intercept_err, PAPER_INTERCEPT[1])
        out.append(_statement(
            "Fig. 2b", f"driven air-table experiments (CP and CV, three μ): σ²(φ̄) falls on one line with "
            f"φ(σ² = 0) = {PAPER_INTERCEPT[0]} ± {PAPER_INTERCEPT[1]}",
            f"φ(σ² = 0) = {fit.intercept:.4f} ± {fit.intercept_err:.4f}: {diff:+.4f} from the paper "
            f"({abs(diff) / sigma:.1f} combined standard errors)" if sigma > 0 else
            f"φ(σ² = 0) = {fit.intercept:.4f}", bool(sigma > 0 and abs(diff) <= 2 * sigma),
            intercept=fit.intercept, intercept_err=fit.intercept_err, difference=diff))
    errors = {}
    for r in runs:
        for f, m in r["model"].items():
            errors.setdefault(f, []).append(abs(m["phi_var"] - r["phi_var"]))
    if errors:
        best = min(errors, key=lambda f: float(np.mean(errors[f])))
        out.append(_statement(
            "Fig. 5a", "of the four P(s), the full P^exp(s) reproduces the measured σ²(φ̄) best",
            f"the smallest mean |σ²_model − σ²| over {len(runs)} points is that of {best} "
            f"({float(np.mean(errors[best])):.3g})", best == "empirical", best=best))
    return out


#: Protocol (``/point`` attribute ``protocol``) -> the paper's system its packings are set beside.
PAPER_SYSTEMS: dict[str, PaperSystem] = {
    "ls": PaperSystem(
        "Lubachevsky–Stillinger simulation",
        "the paper's LS packings: YADE, 10^4 disks of its bidispersity, μ = 0.5, grown to φ̄ = 0.742 (Fig. 4c,d), "
        "and loose packings below φ̄ = 0.6 (text of Fig. 5)", False, _ls_statements),
    "driven": PaperSystem(
        "driven air-table experiment",
        "the paper's experiments: about 40 bidisperse disks in the inner 20 % of a bumper-driven air table, "
        "constant pressure (CP) and constant volume (CV), three frictions; σ²(φ̄) of all runs on one line",
        True, _driven_statements),
}


#: What the report of a 3D campaign sets beside the paper, for every protocol: nothing.
NO_3D_SYSTEM = {
    "system": None, "intercept_reference": False, "statements": [],
    "description": "3D packings of spheres, φ a local volume fraction: compared with nothing from the paper, whose "
                   f"measurements and fit (φ(σ² = 0) = {PAPER_INTERCEPT[0]} ± {PAPER_INTERCEPT[1]}) are all of 2D "
                   "disks (local area fractions); "
                   "the paper only cites the σ²(φ̄) trend as observed in 3D jammed packings by others, with no "
                   "number to compare",
}


def paper_statements(protocol: str, runs, points, fit: LineFit | None, fig4: dict | None) -> dict:
    """What the paper says about packings of `protocol`, set beside these results.

    Returns
    -------
    dict
        ``system``, ``description``, ``intercept_reference`` (the paper's 0.842 is a reference
        for `fit`) and ``statements``: per statement ``source`` (the paper's figure), ``paper``,
        ``here``, ``agrees`` (True/False where the statement is a yes-or-no one, else None) and
        ``values``. A protocol the paper has no counterpart of gets no statements.
    """
    system = PAPER_SYSTEMS.get(protocol)
    if system is None:
        return {"system": None, "description": f"the paper has no packings made by the protocol {protocol!r}",
                "intercept_reference": False, "statements": []}
    return {"system": system.name, "description": system.description,
            "intercept_reference": system.intercept_reference,
            "statements": system.statements(runs, points, fit, fig4)}


def _variance_figure(runs, fit: LineFit | None, path, protocols, dim: int = 2) -> str:
    fig, ax = _figures.figure()
    for marker, (mu, sel) in zip("os^Dv<>", _by_mu(runs)):
        ax.errorbar([r["phi_mean"] for r in sel], [r["phi_var"] for r in sel], xerr=[r["phi_mean_se"] for r in sel],
                    yerr=[r["phi_var_se"] for r in sel], fmt=marker, ms=6, mfc="none", elinewidth=0.8, capsize=2,
                    label=_mu_label(mu))
    if fit is not None:
        xs = np.linspace(min(r["phi_mean"] for r in runs), fit.intercept, 50)
        ax.plot(xs, fit.slope * xs + fit.offset, "k-", lw=1,
                label=f"fit: φ(σ² = 0) = {estimate(fit.intercept, fit.intercept_err, 3)}"
                      + ("" if math.isfinite(fit.intercept_err) else f" ({fit.points} points: no standard error)"))
        ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xlabel(_fraction_label(dim, mean=True))
    ax.set_ylabel("variance σ² of φ (1)")
    names = ", ".join(PAPER_SYSTEMS[p].name if p in PAPER_SYSTEMS else p for p in protocols)
    ax.set_title(f"σ²(φ̄) of this campaign's packings\n({names}; error bars: standard errors)")
    ax.legend(loc="best")
    return _figures.save(fig, path)


def _by_mu(runs) -> list[tuple[float | None, list]]:
    """The runs by friction, as (μ, runs), μ ascending; runs without a μ (an analysis campaign's:
    existing files, ``mu`` None) are a group of their own, last."""
    groups: dict = {}
    for r in sorted(runs, key=lambda r: (r["mu"] is None, r["mu"] or 0.0)):
        groups.setdefault(r["mu"], []).append(r)
    return list(groups.items())


def _mu_label(mu: float | None) -> str:
    """A friction group's legend text."""
    return "existing files (no μ)" if mu is None else f"μ = {mu:g}"


def _gap_figure(runs, path, dim: int = 2) -> str:
    fig, ax = _figures.figure(*_figures.WIDE)
    for marker, (mu, sel) in zip("os^Dv<>", _by_mu(runs)):
        x = [r["phi_mean"] for r in sel]
        line, = ax.plot(x, [r["s_mean_rs"] for r in sel], marker, ls="", mfc="none", label=f"mean s̄, {_mu_label(mu)}")
        ax.plot(x, [r["s_std_rs"] for r in sel], marker, ls="", color=line.get_color(),
                label=f"standard deviation of s, {_mu_label(mu)}")
    ax.set_xlabel(_fraction_label(dim, mean=True))
    ax.set_ylabel("edge-to-edge gap / r_S (1)")
    ax.set_title("Mean and standard deviation of the gaps s of each packing")
    _figures.legend_outside(ax)
    return _figures.save(fig, path)


def _write_markdown(path: Path, summary: dict, fit: LineFit | None, families: list[str], fig4: dict | None,
                    figures: list[str]) -> None:
    three = summary["dim"] == 3
    lines = [f"# Campaign {summary['campaign']}", ""]
    lines.append(f"{summary['points']} of {summary['planned']} points finished, {summary['failed']} failed.")
    lines.append("")
    if three:
        lines += ["Packings of spheres in 3D: φ_i = (4/3)π r_i³ / V_i, the local volume fraction (V_i the "
                  "Laguerre cell volume, in length³).", ""]
    reference = any(summary["paper"][p]["intercept_reference"] for p in summary["protocols"])
    if fit is not None:
        lines += ["## σ²(φ̄) and its linear fit", ""]
        if math.isfinite(fit.intercept_err):
            lines += [f"σ² = {fit.slope:.4g} (± {fit.slope_err:.2g}) · φ̄ + {fit.offset:.4g} "
                      f"(± {fit.offset_err:.2g});", f"φ(σ² = 0) = **{estimate(fit.intercept, fit.intercept_err)}**.", ""]
        else:
            lines += [f"σ² = {fit.slope:.4g} · φ̄ + {fit.offset:.4g}; φ(σ² = 0) = **{fit.intercept:.4f}**: "
                      f"{no_error_note(fit.points)}.", ""]
        if reference:
            lines += [f"The paper's driven experiments give {PAPER_INTERCEPT[0]} ± {PAPER_INTERCEPT[1]} "
                      "(see below).", ""]
        elif three:
            lines += [f"Compared with nothing from the paper: its φ(σ² = 0) = {PAPER_INTERCEPT[0]} ± "
                      f"{PAPER_INTERCEPT[1]} and every other number it gives are of 2D disks (local area fractions); "
                      "these are local volume fractions of 3D spheres.", ""]
        elif all(r["source"] == "engine" for r in summary["runs"]):  # existing files: their paper section says why
            lines += [f"Not comparable with the paper's φ(σ² = 0) = {PAPER_INTERCEPT[0]} ± {PAPER_INTERCEPT[1]}: "
                      "that is the fit of its driven air-table experiments (constant pressure and constant volume), "
                      "a different system; the paper fits no line to its Lubachevsky–Stillinger packings.", ""]
    if summary["by_mu"]:
        lines += ["Fitted for each friction alone:", "", "| μ | points | φ(σ² = 0) | slope |", "|---|---|---|---|"]
        lines += [f"| {mu} | {f['points']} | {f['intercept']:.4f} ± {f['intercept_err']:.4f} | "
                  f"{f['slope']:.4g} ± {f['slope_err']:.2g} |" for mu, f in summary["by_mu"].items()]
        lines.append("")
    for proto in summary["protocols"]:
        part = summary["paper"][proto]
        heading = ("The paper (2D) and these 3D packings" if three
                   else f"The paper's {part['system'] or 'statements'}: like with like")
        lines += [f"## {heading}", "", part["description"] + ".", ""]
        if part["statements"]:
            lines += ["| paper | its statement | this campaign | agrees |", "|---|---|---|---|"]
            for st in part["statements"]:
                verdict = {True: "yes", False: "no", None: "–"}[st["agrees"]]
                lines.append(f"| {st['source']} | {st['paper']} | {st['here']} | {verdict} |")
            lines.append("")
    if fig4 is not None:  # the paper's Fig. 4 (2D)
        lines += [
            "## As the paper's Fig. 4", "",
            f"Setting {fig4['setting']} ({len(fig4['points'])} packing(s), "
            f"{fig4['n_cells']} cells): φ̄ = {fig4['phi_mean']:.4f}, σ² = {fig4['phi_var']:.3e}; of this campaign's "
            f"settings the one nearest the paper's φ̄ = {PAPER_FIG4_PHI_MEAN}.", "",
            "| P(s) | φ̄ model − measured | σ² model / measured | KS | model cells below the measured 10th percentile |",
            "|---|---|---|---|---|",
        ]
        lines += [f"| {_family_label(f)} | {m['d_phi_mean']:+.4f} | {m['var_ratio']:.3f} | {m['ks']:.3f} | "
                  f"{m['low_tail']:.3f} |" for f, m in fig4["models"].items()]
        lines += ["", f"The highest bin of P^sim(s / r_S) is [{fig4['s_peak_bin_rs'][0]:.3g}, {fig4['s_peak_bin_rs'][1]:.3g}); "
                  f"{100 * fig4['contact_fraction']:.1f} % of the gaps are below {CONTACT_RS} r_S.", ""]
    lines += [f"![{name}]({name})" for name in figures] + [""]
    source = SOURCES[summary["runs"][0]["source"]]  # one campaign, one source: [engine] or [inputs]
    head = [*source.columns, "φ̄", "σ²", "s̄/r_S", "std(s)/r_S"] + [f"σ² model, {f}" for f in families]
    lines += ["## Points", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in summary["runs"]:
        cells = [*source.cells(r), f"{r['phi_mean']:.4f}",
                 f"{r['phi_var']:.3e}", f"{r['s_mean_rs']:.3f}", f"{r['s_std_rs']:.3f}"]
        cells += [f"{r['model'][f]['phi_var']:.3e}" if f in r["model"] else "–" for f in families]
        lines.append("| " + " | ".join(cells) + " |")
    from ._files import atomic_text

    atomic_text(path, "\n".join(lines) + "\n")  # never half-written, never through a link
