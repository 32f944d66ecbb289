"""Measured P(φ) against the granocentric model's (the paper's section "Comparison").

Plain arrays in, small result objects and figures (PNG, PDF or SVG) out:

- :func:`compare`: differences in φ̄ and σ² and two distances between the distributions, the
  two-sample Kolmogorov–Smirnov statistic (with its p-value) and the 1-Wasserstein distance;
- :func:`predict_families`: the P(s) families of :mod:`granopack.families` built from one
  measured run (default the paper's four: P^exp, P^exp,cut, P^λ and P^δ with λ = s̄ of the
  measured gaps; also P^exp_ij, the measured gaps by species pair, and laws of numbers in r_S);
- :func:`compare_runs`: every run of an analysis file against those families (``granopack compare``);
- :func:`plot_pdf`, :func:`plot_variance_plane`, :func:`plot_neighbours`: overlay of measured and
  predicted P(φ), the σ²(φ̄) plane with measured points and model curves (Fig. 5a) and n̄(φ̄)
  (Fig. 5b). Matplotlib is used through its Agg canvas only; no window is ever opened.
"""
from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass
from typing import Mapping

import numpy as np
from scipy import stats

from . import _checks, _figures
from .errors import InputError
from .families import (GAP_FAMILIES, Empirical, default_families, needs_species, pair_radii, parse_spec, predict_laws,
                       sweep_families)
from .granocentric import (DIMENSIONS, PHI_BINS, PHI_TOP, ModelResult, Sweep, dim_key, moments, phi_edges, simulate,
                           size_distribution, sweep)
from .stats import Run, radius_distribution

__all__ = ["FRACTION", "PLANE_FIGURES", "Comparison", "compare", "compare_runs", "family_style", "figure_stems",
           "model_name", "plot_neighbours", "plot_pdf", "plot_variance_plane", "predict_families", "run_figure",
           "same_dimension", "sweep_range"]

#: What φ is called in each dimension (axis labels).
FRACTION = {2: "local area fraction", 3: "local volume fraction"}


def model_name(dim: int) -> str:
    """The model's name in figure titles: the paper's 2D one, or the 3D one."""
    return "granocentric model" if dim == 2 else "3D granocentric model"


def same_dimension(measured, dim: int, where: str) -> None:
    """Refuse a measurement (``stats.Measured``, or the dimension of a run) of another dimension
    than the model's `dim`, in one line naming `where` and the flag that fits."""
    got = measured if isinstance(measured, int) else measured.dim
    if got != dim:
        raise InputError(f"{where} is a {got}D analysis and the model is {dim}D; use --dim {got}", key="dim")


def _dimension(dim) -> int:
    """The checked dimension of the model (one of :data:`granopack.granocentric.DIMENSIONS`)."""
    return _checks.integer(dim, "dim", min(DIMENSIONS), max(DIMENSIONS))


def _checked_loader(load, dim: int):
    """`load` (path -> stats.Measured) that refuses a file of another dimension than `dim`."""
    if load is None:
        return None

    def checked(path):
        measured = load(path)
        same_dimension(measured, dim, str(path))
        return measured
    return checked


def _phi_array(name: str, values) -> np.ndarray:
    if isinstance(values, ModelResult):
        if values.phi is None:
            raise InputError(f"{name}: the model result kept no samples; simulate(..., keep_samples=True) keeps them")
        return values.phi
    try:
        a = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(f"{name} must be an array of local area fractions, got {type(values).__name__}") from None
    if a.size == 0:
        raise InputError(f"{name}: got an empty array, expected at least one φ value")
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        bad = int(np.sum(~np.isfinite(a) | (a <= 0)))
        raise InputError(f"{name} must be finite and > 0: {bad} of {a.size} values are not")
    return a


@dataclass(frozen=True)
class Comparison:
    """Measured vs predicted P(φ).

    Attributes
    ----------
    n_measured, n_model : int
        Sample sizes.
    phi_mean_measured, phi_mean_model, phi_var_measured, phi_var_model : float
        φ̄ and σ² (population variance) of each.
    d_phi_mean, d_phi_var : float
        Model minus measured.
    ks, ks_pvalue : float
        Two-sample Kolmogorov–Smirnov statistic sup|F_model − F_measured| and its p-value.
    wasserstein : float
        1-Wasserstein (earth mover's) distance between the two empirical distributions, in
        units of φ.
    """

    n_measured: int
    n_model: int
    phi_mean_measured: float
    phi_mean_model: float
    phi_var_measured: float
    phi_var_model: float
    d_phi_mean: float
    d_phi_var: float
    ks: float
    ks_pvalue: float
    wasserstein: float

    def to_dict(self) -> dict:
        """The fields as a dict (for JSON)."""
        return asdict(self)


def compare(measured_phi, model) -> Comparison:
    """Compare measured local area fractions with model samples.

    Parameters
    ----------
    measured_phi : (N,) array_like of float
        Measured φ_i = π r_i² / V_i (pooled over frames).
    model : ModelResult or (M,) array_like of float
        Granocentric samples (or any other φ samples).

    Returns
    -------
    Comparison
    """
    a = _phi_array("measured phi", measured_phi)
    b = _phi_array("model phi", model)
    ks = stats.ks_2samp(b, a)
    return Comparison(
        n_measured=int(a.size), n_model=int(b.size),
        phi_mean_measured=float(a.mean()), phi_mean_model=float(b.mean()),
        phi_var_measured=float(a.var()), phi_var_model=float(b.var()),
        d_phi_mean=float(b.mean() - a.mean()), d_phi_var=float(b.var() - a.var()),
        ks=float(ks.statistic), ks_pvalue=float(ks.pvalue),
        wasserstein=float(stats.wasserstein_distance(a, b)),
    )


def predict_families(gaps, r_small: float, radii=None, weights=None, *, specs=None, samples: int = 10_000,
                     seed: int | None = 0, negative: str = "error", unit: str = "rs", load=None,
                     **options) -> dict[str, ModelResult]:
    """The model for one measured run with the P(s) families built from its gaps.

    Parameters
    ----------
    gaps : (K,) array_like of float, or Empirical
        Measured edge-to-edge gaps s >= 0 (pooled), in the length unit of the radii (an
        `Empirical` is used as it is: its negative gaps are already handled; it carries
        ``pair_radii`` for ``empirical-by-species``).
    r_small : float
        r_S, the smallest radius: P^exp,cut keeps s < r_S.
    radii, weights : optional
        P(r), as for `granocentric.simulate` (default the paper's bidisperse mixture).
    specs : sequence of str or families.Spec, optional
        Gap specs (:func:`granopack.families.predict_laws`): names of families built from the
        measured gaps (default :func:`granopack.families.default_families`, the paper's four:
        ``empirical``, ``empirical-cut``, ``exponential`` and ``delta``, the last two with
        λ = s̄ of `gaps`), specs of numbers such as ``"delta:0.3"`` (in `unit`), and, with
        `load`, ``NAME:FILE.h5``.
    samples, seed : int
        Per family; every family uses the same seed.
    negative : {"error", "clip", "drop"}
        Negative measured gaps (overlaps), as for `granocentric.Empirical`.
    unit : {"rs", "length"}
        Lengths of specs of numbers: in r_S of `radii` (default), or in the radii's unit.
    load : callable, optional
        ``load(path) -> stats.Measured``, for specs naming a file.
    **options
        ``redistribute``, ``construction``, ``block``, ``jobs``, ``dim`` for
        `granocentric.simulate`.

    Returns
    -------
    dict
        Spec -> ModelResult, in the order of `specs`.
    """
    measured = gaps if isinstance(gaps, Empirical) else Empirical(gaps, negative=negative)
    rs = float(size_distribution(radii, weights)[0].min())
    laws = predict_laws(measured, r_small, specs, rs=rs, unit=unit, load=load, negative=negative)
    return {k: simulate(g, radii, weights, samples=samples, seed=seed, **options) for k, g in laws.items()}


def compare_runs(pooled, source: str, *, specs=None, unit: str = "rs", load=None, radii=None, weights=None,
                 samples: int = 10_000, seed: int | None = 0, negative: str = "error", plot_dir=None,
                 plot_format: str = _figures.FORMATS[0], dim: int = 2, pooled_runs: bool = False,
                 **options) -> dict:
    """Every run of an analysis against the model's families (``granopack compare``).

    A run is the consecutive frames of one source file (with `pooled_runs`, every frame of the
    file, as one run: :func:`_as_one_run`). For each, the model is run with the
    gap laws of `specs` built from the run's gaps (:func:`predict_families`) and with the
    run's measured P(r) (its distinct radii, weighted by how often each occurs), unless
    `radii` is given.

    Parameters
    ----------
    pooled : granopack.stats.PooledStats
        The analysis (``read_analysis(path).pooled``).
    source : str
        The analysis file's name, for messages and the output.
    specs : sequence of str, optional
        Gap specs, as for :func:`predict_families` (default the paper's four families).
        ``empirical-by-species`` draws each run's gaps by the species (particle types, one
        radius each) of both disks.
    unit : {"rs", "length"}
        Lengths of specs of numbers: r_S of the radii in use (default) or their own unit.
    load : callable, optional
        ``load(path) -> stats.Measured`` for specs naming a file (the same law for every run).
    radii, weights : sequence of float, optional
        One P(r) for every run instead of the measured ones (`weights` default equal).
    samples, seed, negative, **options
        As for :func:`predict_families`.
    plot_dir : path-like, optional
        Write ``compare_run<k>_pdf`` per run and the σ²(φ̄) and n̄(φ̄) planes
        (``compare_variance``, ``compare_neighbours``) there.
    plot_format : str
        Their file format, one of :data:`granopack._figures.FORMATS` (default PNG).
    dim : {2, 3}
        The model's dimension; every run (the dimension of its frames' box) and every file of
        `specs` must have it, else InputError.
    pooled_runs : bool
        Compare every frame of the analysis as one run (a per-timestep series, one file per
        timestep, is otherwise one run per file, and a model per frame); its ``source`` is the
        first file and the count of files.

    Returns
    -------
    dict
        ``{"file", "samples", "length_unit", "gap_unit", ["dim" (3D only)], "runs": [{"source", "n_frames",
        "measured": {phi_mean, phi_var, s_mean, s_mean_rs, r_small, n_mean, n_particles, n_gaps, negative_gaps,
        min_gap_rs (the smallest measured gap, in r_S: the deepest overlap when negative)},
        "radii", "weights", "models": {spec: label, summary and comparison}, ["plot"]}], ["plots"]}``
        (``plots``: every figure written, the runs' first);
        lengths in ``length_unit``, the unit of the radii (``s_mean_rs``: in r_S).
    """
    if weights is not None and radii is None:
        raise InputError("--weights needs --radii")
    parsed = [parse_spec(s, "--gaps", own=True, files=load is not None)
              for s in (default_families() if specs is None else specs)]
    by_species = needs_species(parsed)
    dim = _dimension(dim)
    load = _checked_loader(load, dim)
    labels = {p.text: p.label for p in parsed}
    runs, per_family = [], {}
    measured_points = {k: [] for k in ("phi_mean", "phi_var", "n_mean", "phi_mean_se", "phi_var_se", "n_mean_se")}
    for r, run in enumerate([_as_one_run(pooled)] if pooled_runs else pooled.runs()):
        src, n_frames, r_small = _run_source(pooled, run), len(run.frames), run.r_small
        (k0, k1), (p0, p1) = run.particles, run.pairs
        where = f"{source}: run {r} ({src})"
        same_dimension(pooled.frames[run.frames[0]].box.dim, dim, where)
        phi = pooled.phi[k0:k1]
        gaps = pooled.gaps[p0:p1]
        if phi.size == 0 or gaps.size == 0:
            raise InputError(f"{where} has {phi.size} phi and {gaps.size} gap samples; expected some of each")
        if radii is None:
            run_radii, run_weights = radius_distribution(pooled.phi_radii[k0:k1])
        else:
            run_radii, run_weights = radii, weights
        try:
            pairs = (pair_radii(pooled.gap_types[p0:p1], pooled.phi_types[k0:k1], pooled.phi_radii[k0:k1])
                     if by_species else None)
            measured_gaps = Empirical(gaps, negative=negative, pairs=pairs)
            models = predict_families(measured_gaps, r_small, run_radii, run_weights, specs=parsed, samples=samples,
                                      seed=seed, unit=unit, load=load, negative=negative, dim=dim, **options)
        except InputError as exc:
            hint = " (see --negative-gaps)" if exc.key == "negative" else ""
            raise InputError(f"{where}: {exc}{hint}") from None
        first = next(iter(models.values()))
        measured = {"phi_mean": float(phi.mean()), "phi_var": float(phi.var()),
                    "s_mean": float(measured_gaps.mean), "s_mean_rs": float(measured_gaps.mean) / float(r_small),
                    "r_small": float(r_small), "n_mean": float(pooled.neighbours[k0:k1].mean()),
                    "n_particles": int(phi.size), "n_gaps": int(gaps.size),
                    "negative_gaps": int(np.count_nonzero(gaps < 0)), "min_gap_rs": float(gaps.min()) / float(r_small)}
        for k, v in moments(phi, pooled.neighbours[k0:k1]).items():
            measured_points[k].append(v)
        row = {"source": src, "n_frames": n_frames, "measured": measured,
               "radii": np.asarray(first.radii).tolist(), "weights": np.asarray(first.weights).tolist(),
               "models": {}}
        for key, res in models.items():
            per_family.setdefault(key, []).append(res)
            row["models"][key] = {"label": labels[key], **res.summary(), **compare(phi, res).to_dict()}
        if plot_dir is not None:
            title = (f"Measured P(φ) and the {model_name(dim)}'s, run {r} ({os.path.basename(str(src))})\n"
                     f"φ̄ = {measured['phi_mean']:.3f}, s̄ = {measured['s_mean_rs']:.3g} r_S, "
                     f"{measured['n_particles']} cells")
            row["plot"] = plot_pdf(phi, {labels[k]: v for k, v in models.items()},
                                   os.path.join(plot_dir, _figures.file_name(run_figure(r), plot_format)),
                                   title=title, dim=dim)
        runs.append(row)
    out = {"file": source, "samples": samples, "length_unit": pooled.length_unit, "gap_unit": unit, **dim_key(dim),
           "runs": runs}
    if plot_dir is not None:
        s_bar = [row["measured"]["s_mean"] for row in runs]
        grid = np.unique(np.concatenate([sweep_range(min(s_bar)), sweep_range(max(s_bar))]))
        sweep_options = {k: v for k, v in options.items() if k in ("redistribute", "construction", "jobs")}
        curves = {GAP_FAMILIES[name].label + " sweep": sweep(name, grid, runs[0]["radii"], runs[0]["weights"],
                                                             samples=samples, seed=seed, dim=dim, **sweep_options)
                  for name in sweep_families()}
        points = {labels[k]: v for k, v in per_family.items()}
        m = measured_points
        out["plots"] = [row["plot"] for row in runs] + [
            plot_variance_plane(os.path.join(plot_dir, _figures.file_name(PLANE_FIGURES[0], plot_format)),
                                measured=(m["phi_mean"], m["phi_var"], m["phi_mean_se"], m["phi_var_se"]),
                                curves=curves, points=points, title=f"σ²(φ̄) of {len(runs)} run(s) of "
                                f"{os.path.basename(source)} and the {model_name(dim)}\n(as the paper's Fig. 5a)",
                                dim=dim),
            plot_neighbours(os.path.join(plot_dir, _figures.file_name(PLANE_FIGURES[1], plot_format)),
                            measured=(m["phi_mean"], m["n_mean"], m["phi_mean_se"], m["n_mean_se"]),
                            curves=curves, points=points, title=f"n̄(φ̄) of {len(runs)} run(s) of "
                            f"{os.path.basename(source)} and the {model_name(dim)}\n(as the paper's Fig. 5b)",
                            dim=dim),
        ]
    return out


#: The figures of :func:`compare_runs` beside the runs' own (:func:`run_figure`): the σ²(φ̄) and n̄(φ̄) planes.
PLANE_FIGURES = ("compare_variance", "compare_neighbours")


def run_figure(r: int) -> str:
    """The file stem of run `r`'s P(φ) figure."""
    return f"compare_run{r:04d}_pdf"


def figure_stems(pooled, pooled_runs: bool = False) -> list[str]:
    """The file stems of every figure :func:`compare_runs` writes for `pooled` (a ``PooledStats``)."""
    runs = 1 if pooled_runs else len(pooled.runs())
    return [run_figure(r) for r in range(runs)] + list(PLANE_FIGURES)


def _as_one_run(pooled) -> Run:
    """Every frame of `pooled` as one :class:`~granopack.stats.Run` (r_S the smallest radius of all)."""
    frames = tuple(range(len(pooled.frames)))
    return Run(frames, (0, pooled.n_particles), (0, pooled.n_pairs), min(f.r_small for f in pooled.frames))


def _run_source(pooled, run: Run) -> str:
    """The file of a run's frames: its one file, or the first of its files and their count."""
    files = list(dict.fromkeys(pooled.frames[k].source.file for k in run.frames))
    return files[0] if len(files) == 1 else f"{files[0]} and {len(files) - 1} more files"


# ------------------------------------------------------------------------------ plots

#: Marker of each P(s) family, in the order of :data:`~granopack.families.GAP_FAMILIES`.
_MARKERS = "os^Dv<>ph*"


def family_style(label: str) -> dict:
    """The colour and marker of the P(s) family a legend label names, the same in every figure.

    The family is the label's symbol (``"P^λ(s) sweep"``, ``"P^exp(s) (empirical)"`` and
    ``"P^exp(s) of run.h5"`` are P^λ and P^exp); its place in
    :data:`~granopack.families.GAP_FAMILIES` picks matplotlib colour ``C1``... and a marker
    (``C0`` and black are left to measurements). Returns ``{"color", "marker"}``.
    """
    heads = [f.label.partition("(")[0] for f in GAP_FAMILIES.values()]
    head = label.partition("(")[0].partition(" ")[0]
    k = heads.index(head) if head in heads else len(heads)
    return {"color": f"C{1 + k % 9}", "marker": _MARKERS[k % len(_MARKERS)]}


def plot_pdf(measured_phi, models: Mapping[str, object], path, *, bins: int = 60, title: str | None = None,
             dim: int = 2) -> str:
    """Overlay of the measured P(φ) (line) and model P^g(φ) (markers), as the paper's Fig. 4.

    Parameters
    ----------
    measured_phi : (N,) array_like of float, or None
    models : mapping of str to ModelResult or (M,) array_like
        Legend label -> predicted φ samples (a ModelResult is drawn from its fixed bins, with
        or without kept samples).
    path : str or os.PathLike
        Figure to write (format from the suffix, :data:`granopack._figures.FORMATS`; folders
        are created).
    bins : int
        Common bins over the range of all samples, on the model's fixed grid
        (:func:`granopack.granocentric.phi_edges`).
    dim : {2, 3}
        Names φ on the axis: local area fraction (2D) or local volume fraction (3D).

    Returns
    -------
    str
        The path written.

    With a measurement, the y axis stops at 1.5 × its highest density, so that a spiky
    prediction (a δ law) cannot flatten it; such curves say "off scale" in the legend.
    """
    curves = {k: v if isinstance(v, ModelResult) else _phi_array(f"model {k!r} phi", v) for k, v in models.items()}
    meas = None if measured_phi is None else _phi_array("measured phi", measured_phi)
    ranges = [v.phi_range if isinstance(v, ModelResult) else (v.min(), v.max()) for v in curves.values()]
    if meas is not None:
        ranges.append((meas.min(), meas.max()))
    lo, hi = min(r[0] for r in ranges), max(r[1] for r in ranges)
    # the model's fixed grid, on which its counts are exact (a measured φ beyond it is left out)
    edges = phi_edges(lo, min(hi, PHI_TOP - 1.0 / PHI_BINS), bins)
    centres = 0.5 * (edges[1:] + edges[:-1])
    fig, ax = _figures.figure()
    top = None
    if meas is not None:
        dens, _ = np.histogram(meas, bins=edges, density=True)
        ax.plot(centres, dens, "k-", lw=1.4, label=f"measured ({meas.size} cells)")
        top = 1.5 * float(dens.max())
    for label, a in curves.items():
        if isinstance(a, ModelResult):
            dens, size = a.histogram(edges)[0], a.samples
        else:
            dens, size = np.histogram(a, bins=edges, density=True)[0], a.size
        off = top is not None and float(dens.max()) > top
        ax.plot(centres, dens, ms=4, mfc="none", ls="", **family_style(label),
                label=f"model {_figures.tex(label)} ({size} cells)"
                + (f", off scale: up to {dens.max():.3g}" if off else ""))
    if top is not None:
        ax.set_ylim(0.0, top)
    ax.set_xlabel(f"{FRACTION[_dimension(dim)]} φ (1)")
    ax.set_ylabel("P(φ) (probability density, 1)")
    if title:
        ax.set_title(title)
    ax.legend(loc="best")
    return _figures.save(fig, path)


def _xy(obj, y: str) -> tuple[np.ndarray, ...]:
    """(φ̄, y, se of φ̄, se of y) of a curve or point set; NaN errors where none are known."""
    if isinstance(obj, (Sweep, ModelResult)):
        return tuple(np.atleast_1d(getattr(obj, k)).astype(float) for k in ("phi_mean", y, "phi_mean_se", y + "_se"))
    if isinstance(obj, (list, tuple)) and obj and all(isinstance(o, ModelResult) for o in obj):
        return tuple(np.array([getattr(o, k) for o in obj], float) for k in ("phi_mean", y, "phi_mean_se", y + "_se"))
    try:
        arrays = [np.asarray(a, float).ravel() for a in obj]
        if len(arrays) not in (2, 4) or any(a.shape != arrays[0].shape for a in arrays):
            raise ValueError
    except (TypeError, ValueError):
        raise InputError(f"a curve must be a Sweep, ModelResult(s), a pair (phi_mean, {y}) or a 4-tuple with their "
                         f"standard errors, got {type(obj).__name__}") from None
    nan = np.full_like(arrays[0], np.nan)
    return tuple(arrays) if len(arrays) == 4 else (arrays[0], arrays[1], nan, nan)


def _errorbars(ax, x, v, xe, ve, **style):
    """Markers with error bars where a standard error is known (finite)."""
    known = np.isfinite(xe) | np.isfinite(ve)
    if known.any():
        return ax.errorbar(x, v, xerr=np.where(np.isfinite(xe), xe, 0), yerr=np.where(np.isfinite(ve), ve, 0),
                           ls="", elinewidth=0.8, capsize=2, **style)
    return ax.plot(x, v, ls="", **style)


def _plane(y: str, ylabel: str, measured, curves, points, path, title, dim) -> str:
    fig, ax = _figures.figure(*_figures.WIDE)
    mx = my = None
    if measured is not None:
        mx, my, mxe, mye = _xy(measured, y)
        _errorbars(ax, mx, my, mxe, mye, color="k", marker="s", ms=5, label="measured (± standard error)", zorder=3)
    for label, obj in (points or {}).items():
        x, v, xe, ve = _xy(obj, y)
        style = family_style(label)
        if mx is not None and x.shape == mx.shape:  # one prediction per measured point: link them
            for k in range(x.size):
                ax.plot([mx[k], x[k]], [my[k], v[k]], "-", color=style["color"], lw=0.5, alpha=0.6)
        _errorbars(ax, x, v, xe, ve, ms=6, mfc="none", label=f"model {_figures.tex(label)}", **style)
    for dash, (label, obj) in zip(("-", "--", "-.", ":"), (curves or {}).items()):
        x, v, _, _ = _xy(obj, y)
        ax.plot(x, v, dash, lw=1.2, color=family_style(label)["color"], label=f"model {_figures.tex(label)}")
    ax.set_xlabel(f"mean {FRACTION[_dimension(dim)]} φ̄ (1)")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    _figures.legend_outside(ax)
    return _figures.save(fig, path)


def plot_variance_plane(path, *, measured=None, curves: Mapping[str, object] | None = None,
                        points: Mapping[str, object] | None = None, title: str | None = None, dim: int = 2) -> str:
    """σ²(φ̄): measured points, model predictions per run and model sweep curves (Fig. 5a).

    Parameters
    ----------
    path : str or os.PathLike
        Figure to write (format from the suffix).
    measured : pair or 4-tuple of (K,) array_like, optional
        Measured (φ̄, σ²) of each run, optionally with their standard errors (black squares
        with error bars).
    curves : mapping of str to Sweep (or pair of arrays), optional
        Lines, e.g. the δ and exponential sweeps.
    points : mapping of str to ModelResult, list of ModelResult, pair or 4-tuple of arrays, optional
        Markers, e.g. each family's prediction for each measured run (with error bars from
        its standard errors); a family with K points is linked to the K measured ones by thin
        lines (NaN for a run without a prediction). Colours and markers: :func:`family_style`.
    dim : {2, 3}
        As for :func:`plot_pdf`.

    Returns
    -------
    str
    """
    return _plane("phi_var", "variance σ² of φ (1)", measured, curves, points, path, title, dim)


def plot_neighbours(path, *, measured=None, curves: Mapping[str, object] | None = None,
                    points: Mapping[str, object] | None = None, title: str | None = None, dim: int = 2) -> str:
    """n̄(φ̄), the mean number of neighbours against φ̄ (Fig. 5b); arguments as
    :func:`plot_variance_plane` with n̄ in place of σ²."""
    return _plane("n_mean", "mean number of neighbours n̄ (1)", measured, curves, points, path, title, dim)


def sweep_range(s_mean: float, *, low: float = 0.02, steps: int = 25) -> np.ndarray:
    """Mean gaps from `low` × s̄ to 1.5 × s̄ (the paper's open markers extend below s̄_exp).

    Returns
    -------
    (steps,) float64
    """
    if not (math.isfinite(s_mean) and s_mean > 0):
        raise InputError(f"mean gap must be finite and > 0, got {s_mean!r}")
    return np.linspace(low * s_mean, 1.5 * s_mean, steps)
