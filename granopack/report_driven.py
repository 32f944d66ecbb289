"""The report of a driven campaign (``engine.protocol = "driven"``): the paper's figures for CP and CV.

``granopack report DIR`` comes here (from :func:`granopack.report.campaign_report`) when the
campaign's points are driven runs. Written into DIR, PNG on matplotlib's Agg canvas:

- ``eos.png``: the equation of state φ̄(P̃) of the CP runs, markers by friction (Fig. 1b), with
  a semilog inset;
- ``variance_plane.png``: σ²(φ̄), friction by marker shape, CP open and CV filled (Fig. 2b),
  with the pooled least-squares line and one per friction;
- ``p_s.png``: P(s / r_S) of the runs at the lowest, median and highest φ̄ (Fig. 3b), each run's
  s_max (the peak, :meth:`~granopack.stats.PooledStats.s_max_rs`) and knee
  (:meth:`~granopack.stats.PooledStats.s_knee_rs`) marked, and s = r_S, the paper's knee;
- ``gap_moments.png``: s̄ / r_S and std(s) / r_S against φ̄ (Fig. 3c);
- ``model_plane.png``: the granocentric predictions of each P(s) family against the measured
  σ²(φ̄) (Fig. 5a);
- ``report.md``: the pooled fit, one fit per friction and per boundary, and a plain statement
  of whether the groups collapse (their intercepts agree within twice their combined errors).

φ̄ and σ² are those of the disks whose centres lie in the central 20 % of the region, pooled
over a run's frames (the protocol's analysis region).
"""
from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np

from . import _figures
from ._constants import PAPER_INTERCEPT
from ._files import atomic_text
from .errors import InputError
from .families import GAP_FAMILIES
from .fitting import LineFit, fit_variance_line
from .granocentric import moments
from .report import REPORT_NAME, paper_statements

__all__ = ["FIGURES", "campaign_report", "collapse", "is_driven"]

FIGURES = ("eos.png", "variance_plane.png", "p_s.png", "gap_moments.png", "model_plane.png")
#: Marker of each friction, in the paper's order (μ₁, μ₂, μ₃, then any other).
_MARKERS = "ovs^D<>"
#: Groups collapse when every two intercepts differ by less than this many combined errors.
COLLAPSE_SIGMAS = 2.0
#: φ̄, σ² and their standard errors: the keys of the model plane's measured points and predictions.
_PLANE_KEYS = ("phi_mean", "phi_var", "phi_mean_se", "phi_var_se")


def is_driven(points) -> bool:
    """Whether a campaign's points are driven runs of this protocol (their run check stored:
    ``/point`` attributes ``protocol = "driven"`` and ``checked``)."""
    return bool(points) and all(p.meta.get("protocol") == "driven" and "checked" in p.meta for p in points)


def _runs(points) -> list[dict]:
    runs = []
    for p in points:
        pooled = p.analysis.pooled
        params = p.meta["parameters"]
        checked = json.loads(p.meta["checked"])
        se = moments(pooled.phi, pooled.neighbours)
        runs.append({
            "key": p.key, "boundary": params["boundary"], "pressure": params.get("pressure"), "n": params["n"],
            "mu": float(p.meta["mu"]), "seed": int(p.meta["seed"]), "n_frames": checked["n_frames"],
            "phi_global": checked["phi_global_mean"], "wall_force_ratio": checked["wall_force_ratio"],
            "max_overlap_rs": checked["max_overlap_rs"], "escaped": checked["escaped"],
            "phi_mean": pooled.phi_mean, "phi_var": pooled.phi_var, "phi_mean_se": se["phi_mean_se"],
            "phi_var_se": se["phi_var_se"], "s_mean_rs": pooled.s_mean_rs,
            "s_std_rs": pooled.s_std_rs, "s_max_rs": pooled.s_max_rs(), "s_knee_rs": pooled.s_knee_rs(),
            "n_samples": pooled.n_particles,
            "model": {f: {k: float(m[k]) for k in _PLANE_KEYS} for f, m in p.models.items()},
            "_pooled": pooled,
        })
    return runs


def _fit(runs) -> LineFit | None:
    x = np.array([r["phi_mean"] for r in runs])
    if len(runs) < 3 or np.ptp(x) == 0:
        return None
    return fit_variance_line(x, [r["phi_var"] for r in runs])


def _fit_dict(fit: LineFit) -> dict:
    return {"points": fit.points, "intercept": fit.intercept, "intercept_err": fit.intercept_err,
            "slope": fit.slope, "slope_err": fit.slope_err, "offset": fit.offset, "offset_err": fit.offset_err}


def collapse(groups: dict, what: str = "group") -> tuple[bool, str]:
    """Whether the per-group fits agree: every two intercepts within :data:`COLLAPSE_SIGMAS`
    combined standard errors. `groups` maps a group's name (as the sentence shows it) to its fit
    (``intercept``, ``intercept_err``); `what` names the grouping ("friction", "boundary").
    Returns (verdict, one plain sentence)."""
    fitted = {k: g for k, g in groups.items() if g is not None and math.isfinite(g["intercept_err"])}
    if len(fitted) < 2:
        return False, f"Fewer than two {what} groups have a fit (three points each): collapse cannot be judged."
    worst = max(((abs(a["intercept"] - b["intercept"]) / math.hypot(a["intercept_err"], b["intercept_err"]), ka, kb)
                 for (ka, a), (kb, b) in itertools.combinations(fitted.items(), 2)), key=lambda t: t[0])
    z, ka, kb = worst
    a, b = fitted[ka], fitted[kb]
    pair = (f"{ka}: {a['intercept']:.4f} ± {a['intercept_err']:.4f} against {kb}: {b['intercept']:.4f} ± "
            f"{b['intercept_err']:.4f}")
    errors = [g["intercept_err"] for g in fitted.values()]
    if z < COLLAPSE_SIGMAS:
        # how large a difference this test could have seen: two combined errors of the two best-known groups
        resolution = COLLAPSE_SIGMAS * math.hypot(*sorted(errors)[:2])
        return True, (f"The fits per {what} collapse: every two intercepts agree within {COLLAPSE_SIGMAS:g} "
                      f"combined errors (largest difference {z:.2f} errors, {pair}); with these errors a shift smaller than "
                      f"about {resolution:.3f} in φ(σ² = 0) would not show.")
    return False, (f"The fits per {what} do not collapse: the intercepts differ by {z:.2f} combined errors "
                   f"(more than {COLLAPSE_SIGMAS:g}; {pair}).")


def _marker(mu, mus) -> str:
    return _MARKERS[mus.index(mu) % len(_MARKERS)]


def _eos_figure(runs, path) -> str:
    fig, ax = _figures.figure()
    cp = [r for r in runs if r["boundary"] == "cp"]
    mus = sorted({r["mu"] for r in runs})
    inset = ax.inset_axes([0.6, 0.12, 0.36, 0.36])
    for mu in sorted({r["mu"] for r in cp}):
        sel = sorted((r for r in cp if r["mu"] == mu), key=lambda r: r["pressure"])
        for a in (ax, inset):
            a.plot([r["pressure"] for r in sel], [r["phi_mean"] for r in sel], _marker(mu, mus) + "-", mfc="none",
                   lw=0.6, label=f"μ = {mu:g}")
    from matplotlib.ticker import NullFormatter

    inset.set_xscale("log")
    inset.xaxis.set_minor_formatter(NullFormatter())
    inset.tick_params(labelsize=6)
    inset.set_xlabel("P̃ (log scale)", fontsize=6)
    ax.set_xlabel("P̃ = m / m_S (dimensionless)")
    ax.set_ylabel("φ̄, inner 20 % (dimensionless)")
    ax.set_title("equation of state, constant pressure")
    ax.legend(frameon=False, fontsize=8, loc="upper left")
    return _figures.save(fig, path)


def _variance_figure(runs, fit: LineFit | None, path) -> str:
    fig, ax = _figures.figure()
    mus = sorted({r["mu"] for r in runs})
    for mu in mus:
        for boundary, fill in (("cp", "none"), ("cv", None)):
            sel = [r for r in runs if r["mu"] == mu and r["boundary"] == boundary]
            if sel:
                ax.plot([r["phi_mean"] for r in sel], [r["phi_var"] for r in sel], _marker(mu, mus), ls="", ms=6,
                        mfc=fill, color=f"C{mus.index(mu)}", label=f"μ = {mu:g}, {boundary.upper()}")
    lines = [(fit, "all runs", "k", "-", 1.0)]
    lines += [(_fit([r for r in runs if r["mu"] == mu]), f"μ = {mu:g}", f"C{mus.index(mu)}", "--", 0.8) for mu in mus]
    for line, name, color, style, width in lines:
        if line is not None:
            xs = np.linspace(min(r["phi_mean"] for r in runs), line.intercept, 50)
            ax.plot(xs, line.slope * xs + line.offset, color=color, ls=style, lw=width,
                    label=f"fit, {name}: φ(σ² = 0) = {line.intercept:.3f} ± {line.intercept_err:.3f}")
    ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xlabel("φ̄, inner 20 % (dimensionless)")
    ax.set_ylabel("σ² of φ (dimensionless)")
    ax.set_title("σ²(φ̄), friction by marker, CP open, CV filled (Fig. 2b)")
    ax.legend(frameon=False, fontsize=7)
    return _figures.save(fig, path)


def _p_s_figure(runs, path, bins: int) -> str:
    fig, ax = _figures.figure()
    order = sorted(runs, key=lambda r: r["phi_mean"])
    for i, r in enumerate(dict.fromkeys([order[0]["key"], order[len(order) // 2]["key"], order[-1]["key"]])):
        run = next(x for x in order if x["key"] == r)
        h = run["_pooled"].p_s(bins=bins)
        keep = h.density > 0
        ax.plot(h.centres[keep], h.density[keep], ".-", lw=1, color=f"C{i}",
                label=f"φ̄ = {run['phi_mean']:.3f} ({run['boundary'].upper()}, μ = {run['mu']:g}): "
                      f"s_max = {run['s_max_rs']:.3f} r_S, " + _knee_text(run["s_knee_rs"]))
        for value, style in ((run["s_max_rs"], ":"), (run["s_knee_rs"], "--")):
            if math.isfinite(value):
                ax.axvline(value, color=f"C{i}", lw=0.8, ls=style)
    ax.axvline(1.0, color="0.5", lw=0.6, ls="-.", label="s = r_S (the paper's knee)")
    ax.plot([], [], "k:", lw=0.8, label="s_max, the peak (dotted)")
    ax.plot([], [], "k--", lw=0.8, label="knee, two-line fit (dashed)")
    ax.set_yscale("log")
    ax.set_title("P(s), lowest, median and highest φ̄ (empty bins left out)")
    ax.set_xlabel("s / r_S (dimensionless)")
    ax.set_ylabel("P(s / r_S)")
    ax.legend(frameon=False, fontsize=7)
    return _figures.save(fig, path)


def _knee_text(knee: float) -> str:
    return f"knee at {knee:.2f} r_S" if math.isfinite(knee) else "no knee found"


def _gap_figure(runs, path) -> str:
    fig, ax = _figures.figure()
    mus = sorted({r["mu"] for r in runs})
    for mu in mus:
        for boundary, fill in (("cp", "none"), ("cv", None)):
            sel = [r for r in runs if r["mu"] == mu and r["boundary"] == boundary]
            if not sel:
                continue
            x = [r["phi_mean"] for r in sel]
            m = _marker(mu, mus)
            ax.plot(x, [r["s_mean_rs"] for r in sel], m, mfc=fill, color="C0")
            ax.plot(x, [r["s_std_rs"] for r in sel], m, mfc=fill, color="C3")
    # the legend by proxies: colour the quantity, marker the friction, fill the boundary
    ax.plot([], [], "-", color="C0", lw=4, label="s̄ / r_S")
    ax.plot([], [], "-", color="C3", lw=4, label="std(s) / r_S")
    for mu in mus:
        ax.plot([], [], _marker(mu, mus), color="0.3", mfc="none", label=f"μ = {mu:g}")
    ax.plot([], [], "o", color="0.3", mfc="none", label="CP (open)")
    ax.plot([], [], "o", color="0.3", label="CV (filled)")
    ax.set_xlabel("φ̄, inner 20 % (dimensionless)")
    ax.set_ylabel("gap / r_S (dimensionless)")
    ax.set_title("mean and standard deviation of the gaps s (Fig. 3c)")
    ax.legend(frameon=False, fontsize=7, ncol=2)
    return _figures.save(fig, path)


def _model_figure(runs, path) -> str:
    from .compare import plot_variance_plane

    families = sorted({f for r in runs for f in r["model"]})
    known = {f: (f"{GAP_FAMILIES[f].label} {f}" if f in GAP_FAMILIES else f) for f in families}
    return plot_variance_plane(
        path, measured=tuple(np.array([r[k] for r in runs]) for k in _PLANE_KEYS),
        points={known[f]: tuple(np.array([r["model"][f][k] if f in r["model"] else math.nan for r in runs])
                                for k in _PLANE_KEYS) for f in families},
        title="σ²(φ̄) of the driven runs and the granocentric model's predictions for each\n"
              "(as the paper's Fig. 5a; thin lines join a run to its predictions)")


def campaign_report(folder) -> dict:
    """Write the figures and ``report.md`` of a driven campaign folder; return the summary.

    Summary keys: ``campaign``, ``points``, ``failed``, ``planned``, ``protocol``, the pooled
    fit (``intercept``, ``intercept_err``, ``slope``, ``slope_err``), ``by_mu`` and
    ``by_boundary`` (fits of the groups with three points or more), ``collapse_mu`` and
    ``collapse_boundary`` (verdict and sentence), ``figures``, ``report`` and ``runs``.
    """
    from .store import read_campaign

    folder = Path(folder)
    attrs, points, failures = read_campaign(folder / "campaign.h5")
    if not points:
        raise InputError(f"{folder}: no finished points yet; nothing to report")
    runs = _runs(points)
    bins = points[0].analysis.parameters.get("analysis", {})
    fit = _fit(runs)
    by_mu = {f"{mu:g}": _fit([r for r in runs if r["mu"] == mu]) for mu in sorted({r["mu"] for r in runs})}
    by_boundary = {b: _fit([r for r in runs if r["boundary"] == b]) for b in ("cp", "cv")}
    figures = [_eos_figure(runs, folder / FIGURES[0]), _variance_figure(runs, fit, folder / FIGURES[1]),
               _p_s_figure(runs, folder / FIGURES[2], bins.get("gap_bins", 50)),
               _gap_figure(runs, folder / FIGURES[3]), _model_figure(runs, folder / FIGURES[4])]
    mu_fits = {k: _fit_dict(f) for k, f in by_mu.items() if f is not None}
    boundary_fits = {k: _fit_dict(f) for k, f in by_boundary.items() if f is not None}
    summary = {
        "campaign": str(attrs.get("campaign_name", "")), "protocol": "driven", "points": len(runs),
        "failed": len(failures), "planned": int(attrs.get("n_points", len(runs))),
        **({k: None for k in ("intercept", "intercept_err", "slope", "slope_err", "offset", "offset_err")} if fit is None
           else {k: v for k, v in _fit_dict(fit).items() if k != "points"}),
        "by_mu": mu_fits, "by_boundary": boundary_fits,
        "collapse_mu": collapse({f"μ = {k}": f for k, f in mu_fits.items()}, "friction"),
        "collapse_boundary": collapse({k.upper(): f for k, f in boundary_fits.items()}, "boundary"),
        "protocols": ["driven"], "paper": {"driven": paper_statements("driven", runs, points, fit, None)},
        "figures": [str(f) for f in figures], "report": str(folder / REPORT_NAME),
        "runs": [{k: v for k, v in r.items() if k != "_pooled"} for r in runs],
    }
    _write_markdown(folder / REPORT_NAME, summary)
    return summary


def _write_markdown(path: Path, s: dict) -> None:
    lines = [f"# Driven campaign {s['campaign']}", "",
             f"{s['points']} of {s['planned']} points finished, {s['failed']} failed. φ̄ and σ² are of the disks "
             "whose centres lie in the central 20 % of the region, pooled over each run's frames.", ""]
    if s["intercept"] is not None:
        lines += ["## σ²(φ̄), all runs pooled", "",
                  f"σ² = {s['slope']:.4g} (± {s['slope_err']:.2g}) · φ̄ + {s['offset']:.4g} (± {s['offset_err']:.2g}); φ(σ² = 0) = "
                  f"**{s['intercept']:.4f} ± {s['intercept_err']:.4f}** (Puckett, Lechenault & Daniels 2011: "
                  f"{PAPER_INTERCEPT[0]} ± {PAPER_INTERCEPT[1]}).", ""]
    for title, fits, (_, sentence) in (("friction", s["by_mu"], s["collapse_mu"]),
                                        ("boundary", s["by_boundary"], s["collapse_boundary"])):
        lines += [f"## One fit per {title}", "", "| group | points | φ(σ² = 0) | slope |", "|---|---|---|---|"]
        lines += [f"| {title} {k} | {f['points']} | {f['intercept']:.4f} ± {f['intercept_err']:.4f} | "
                  f"{f['slope']:.4g} ± {f['slope_err']:.2g} |" for k, f in fits.items()]
        lines += ["", sentence, ""]
    paper = s["paper"]["driven"]
    lines += [f"## Beside the paper ({paper['system']})", "", paper["description"] + ".", ""]
    lines += [f"- {st['source']}: the paper: {st['paper']}. Here: {st['here']} "
              f"[{ {True: 'agrees', False: 'differs', None: 'see above'}[st['agrees']] }]" for st in paper["statements"]]
    lines += [""] + [f"![{name}]({name})" for name in FIGURES] + [""]
    head = ["boundary", "P̃", "N", "μ", "frames", "Φ", "F/load", "φ̄", "σ²", "s̄/r_S", "std(s)/r_S", "s_max/r_S",
            "knee/r_S"]
    families = sorted({f for r in s["runs"] for f in r["model"]})
    head += [f"σ² model, {f}" for f in families]
    lines += ["## Runs", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in s["runs"]:
        ratio = "–" if r["wall_force_ratio"] is None else f"{r['wall_force_ratio']:.3f}"
        cells = [r["boundary"].upper(), "–" if r["pressure"] is None else f"{r['pressure']:g}", str(r["n"]),
                 f"{r['mu']:g}", str(r["n_frames"]), f"{r['phi_global']:.4f}", ratio, f"{r['phi_mean']:.4f}",
                 f"{r['phi_var']:.3e}", f"{r['s_mean_rs']:.3f}", f"{r['s_std_rs']:.3f}", f"{r['s_max_rs']:.3f}",
                 "–" if not math.isfinite(r["s_knee_rs"]) else f"{r['s_knee_rs']:.2f}"]
        cells += [f"{r['model'][f]['phi_var']:.3e}" if f in r["model"] else "–" for f in families]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Parameter choices that could move these numbers (docs/driven.md): the bumpers' stroke and "
              "speed (the driving's strength against the load), the restitution and the air drag (the "
              "dissipation), the contact stiffness (overlaps), the frame interval against the correlation time.", ""]
    atomic_text(path, "\n".join(lines) + "\n")
