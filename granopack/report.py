"""Figures and the campaign report: σ²(φ̄) with its linear fit, P(φ), P(s), the model families.

All figures are PNG, drawn with matplotlib's Agg canvas (no display needed).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import _figures
from ._constants import PAPER_INTERCEPT
from .errors import InputError
from .families import GAP_FAMILIES
from .fitting import LineFit, fit_variance_line

#: Report figure files, written into the campaign folder.
FIGURES = ("variance_plane.png", "model_plane.png", "p_phi.png", "p_s.png", "gap_moments.png")
REPORT_NAME = "report.md"


def plot_p_phi(pooled, path, *, bins: int = 50, title: str | None = None) -> str:
    """P(φ) with P_L and P_S (they add up to P), from a `stats.PooledStats`."""
    h = pooled.p_phi(bins=bins)
    fig, ax = _figures.figure()
    ax.plot(h.centres, h.density, "k-", label="P(φ)")
    if pooled.large.any():
        ax.plot(h.centres, h.parts["large"], "--", label="P_L(φ)")
        ax.plot(h.centres, h.parts["small"], ":", label="P_S(φ)")
    ax.set_xlabel("φ")
    ax.set_ylabel("P(φ)")
    ax.set_title(title or f"φ̄ = {pooled.phi_mean:.4f}, σ² = {pooled.phi_var:.3g}  ({pooled.n_particles} cells)",
                 fontsize=9)
    ax.legend(frameon=False)
    return _figures.save(fig, path)


def plot_p_s(curves: dict, path, *, bins: int = 50, by_species: bool = False) -> str:
    """P(s / r_S) on a log scale: one line per labelled `stats.PooledStats` in `curves`
    (with `by_species`, also one per species pair of each)."""
    fig, ax = _figures.figure()
    for label, pooled in curves.items():
        h = pooled.p_s(bins=bins)
        ax.plot(h.centres, h.density, "-", label=label)
        if by_species and len(h.parts) > 1:
            prefix = f"{label}: " if len(curves) > 1 else ""
            for name, part in h.parts.items():
                ax.plot(h.centres, part, "--", lw=0.8, label=f"{prefix}types {name} (part of P)")
    ax.set_yscale("log")
    ax.set_xlabel("s / r_S")
    ax.set_ylabel("P(s / r_S)")
    ax.legend(frameon=False, fontsize=8)
    return _figures.save(fig, path)


def campaign_report(folder) -> dict:
    """Write the report of a campaign folder: the PNG figures and ``report.md``.

    Reads ``<folder>/campaign.h5``. Returns the summary (the ``granopack report --json``
    object): ``points``, ``intercept``, ``intercept_err``, ``slope``, ``slope_err``,
    ``failed``, ``figures``, ``report``, ``by_mu`` (the same fit for each friction with at
    least three points) and ``runs`` (per point ``phi_target``, ``mu``,
    ``seed``, ``phi_mean``, ``phi_var``, ``s_mean_rs``, ``s_std_rs``, ``n_mean``, ``key``,
    ``replica``, and the model's ``phi_mean``/``phi_var`` per gap family).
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
    runs = []
    for p in points:
        pooled = p.analysis.pooled
        runs.append({
            "key": p.key, "phi_target": float(p.meta["phi_target"]), "mu": float(p.meta["mu"]),
            "seed": int(p.meta["seed"]), "replica": int(p.meta["replica"]),
            "phi_global": float(p.meta["phi_global"]), "max_overlap_rs": float(p.meta["max_overlap_rs"]),
            "phi_mean": pooled.phi_mean, "phi_var": pooled.phi_var, "s_mean_rs": pooled.s_mean_rs,
            "s_std_rs": pooled.s_std_rs, "n_mean": pooled.n_mean, "n_particles": pooled.n_particles,
            "model": {f: {"phi_mean": float(m["phi_mean"]), "phi_var": float(m["phi_var"]),
                          "n_mean": float(m["n_mean"])} for f, m in p.models.items()},
        })
    x = np.array([r["phi_mean"] for r in runs])
    y = np.array([r["phi_var"] for r in runs])
    fit = fit_variance_line(x, y) if len(runs) >= 2 and np.ptp(x) > 0 else None
    figures = [_variance_figure(runs, fit, folder / FIGURES[0])]
    families = sorted({f for r in runs for f in r["model"]})
    figures.append(plot_variance_plane(
        folder / FIGURES[1], measured=(x, y),
        points={_family_label(f): (np.array([r["model"][f]["phi_mean"] for r in runs if f in r["model"]]),
                                   np.array([r["model"][f]["phi_var"] for r in runs if f in r["model"]]))
                for f in families},
        title="granocentric model, four P(s) families"))
    order = np.argsort(x)
    median = points[order[len(order) // 2]]
    pooled = median.analysis.pooled
    bins = median.analysis.parameters.get("analysis", {})
    figures.append(plot_p_phi(pooled, folder / FIGURES[2], bins=bins.get("phi_bins", 50),
                              title=f"median point: {_describe(median)}\n"
                                    f"φ̄ = {pooled.phi_mean:.4f}, σ² = {pooled.phi_var:.3g}"))
    lo, hi = points[order[0]], points[order[-1]]
    figures.append(plot_p_s({f"φ̄ = {p.analysis.pooled.phi_mean:.3f} ({_describe(p)})": p.analysis.pooled
                             for p in (lo, hi)}, folder / FIGURES[3], bins=bins.get("gap_bins", 50)))
    figures.append(_gap_figure(runs, folder / FIGURES[4]))
    by_mu = {}
    for mu in sorted({r["mu"] for r in runs}):
        sel = [r for r in runs if r["mu"] == mu]
        xs = np.array([r["phi_mean"] for r in sel])
        if len(sel) >= 3 and np.ptp(xs) > 0:
            f = fit_variance_line(xs, [r["phi_var"] for r in sel])
            by_mu[f"{mu:g}"] = {"points": f.points, "intercept": f.intercept, "intercept_err": f.intercept_err,
                                "slope": f.slope, "slope_err": f.slope_err}
    summary = {
        "campaign": str(attrs.get("campaign_name", "")), "points": len(runs), "failed": len(failures),
        "planned": int(attrs.get("n_points", len(runs))),
        "intercept": fit.intercept if fit else None, "intercept_err": fit.intercept_err if fit else None,
        "slope": fit.slope if fit else None, "slope_err": fit.slope_err if fit else None, "by_mu": by_mu,
        "figures": [str(f) for f in figures], "report": str(folder / REPORT_NAME), "runs": runs,
    }
    _write_markdown(folder / REPORT_NAME, summary, fit, families)
    return summary


def _describe(point) -> str:
    m = point.meta
    return f"Φ = {float(m['phi_target']):g}, μ = {float(m['mu']):g}, seed {int(m['seed'])}"


def _family_label(family: str) -> str:
    """The paper's symbol, with the campaign's name of the family."""
    known = GAP_FAMILIES.get(family)
    return f"{known.label} {family}" if known else family


def _variance_figure(runs, fit: LineFit | None, path) -> str:
    fig, ax = _figures.figure()
    for marker, mu in zip("os^Dv<>", sorted({r["mu"] for r in runs})):
        sel = [r for r in runs if r["mu"] == mu]
        ax.plot([r["phi_mean"] for r in sel], [r["phi_var"] for r in sel], marker, ls="", ms=6, mfc="none",
                label=f"μ = {mu:g}")
    if fit is not None:
        xs = np.linspace(min(r["phi_mean"] for r in runs), fit.intercept, 50)
        ax.plot(xs, fit.slope * xs + fit.offset, "k-", lw=1,
                label=f"fit: φ(σ² = 0) = {fit.intercept:.3f} ± {fit.intercept_err:.3f}")
        ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xlabel("φ̄")
    ax.set_ylabel("σ²")
    ax.legend(frameon=False, fontsize=8)
    return _figures.save(fig, path)


def _gap_figure(runs, path) -> str:
    fig, ax = _figures.figure()
    for marker, mu in zip("os^Dv<>", sorted({r["mu"] for r in runs})):
        sel = [r for r in runs if r["mu"] == mu]
        x = [r["phi_mean"] for r in sel]
        line, = ax.plot(x, [r["s_mean_rs"] for r in sel], marker, mfc="none", label=f"s̄ / r_S, μ = {mu:g}")
        ax.plot(x, [r["s_std_rs"] for r in sel], marker, color=line.get_color(), label=f"std(s) / r_S, μ = {mu:g}")
    ax.set_xlabel("φ̄")
    ax.set_ylabel("gap / r_S")
    ax.legend(frameon=False)
    return _figures.save(fig, path)


def _write_markdown(path: Path, summary: dict, fit: LineFit | None, families: list[str]) -> None:
    lines = [f"# Campaign {summary['campaign']}", ""]
    lines.append(f"{summary['points']} of {summary['planned']} points finished, {summary['failed']} failed.")
    lines.append("")
    if fit is not None:
        lines += [
            "## σ²(φ̄) and its linear fit", "",
            f"σ² = {fit.slope:.4g} (± {fit.slope_err:.2g}) · φ̄ + {fit.offset:.4g} (± {fit.offset_err:.2g});",
            f"φ(σ² = 0) = **{fit.intercept:.4f} ± {fit.intercept_err:.4f}** "
            f"(Puckett, Lechenault & Daniels 2011: {PAPER_INTERCEPT[0]} ± {PAPER_INTERCEPT[1]}).", "",
        ]
    if summary["by_mu"]:
        lines += ["Fitted for each friction alone:", "", "| μ | points | φ(σ² = 0) | slope |", "|---|---|---|---|"]
        lines += [f"| {mu} | {f['points']} | {f['intercept']:.4f} ± {f['intercept_err']:.4f} | "
                  f"{f['slope']:.4g} ± {f['slope_err']:.2g} |" for mu, f in summary["by_mu"].items()]
        lines.append("")
    lines += [f"![{name}]({name})" for name in FIGURES] + [""]
    head = ["Φ target", "μ", "seed", "φ̄", "σ²", "s̄/r_S", "std(s)/r_S"] + [f"σ² model, {f}" for f in families]
    lines += ["## Points", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in summary["runs"]:
        cells = [f"{r['phi_target']:g}", f"{r['mu']:g}", str(r["seed"]), f"{r['phi_mean']:.4f}",
                 f"{r['phi_var']:.3e}", f"{r['s_mean_rs']:.3f}", f"{r['s_std_rs']:.3f}"]
        cells += [f"{r['model'][f]['phi_var']:.3e}" if f in r["model"] else "–" for f in families]
        lines.append("| " + " | ".join(cells) + " |")
    from ._files import atomic_text

    atomic_text(path, "\n".join(lines) + "\n")  # never half-written, never through a link
