"""The campaign report compares like with like: LS packings with the paper's LS statements, a
driven protocol with the experiment's 0.842 ± 0.002, and a Fig. 4 section for any campaign.

The campaign files are real HDF5 files written by `store.write_point` / `write_campaign` from
real tessellations of seeded packings (no engine needed); every number the report prints is
checked against a computation by hand from the stored arrays (numpy's polyfit, scipy's KS).
"""
import json
import re

import numpy as np
import pytest
from scipy import stats as sps

from granopack._constants import PAPER_RADII, PAPER_WEIGHTS
from granopack.cli import main
from granopack.compare import predict_families
from granopack.families import Empirical
from granopack.io import Packing
from granopack.report import PAPER_SYSTEMS, campaign_report
from granopack.stats import measure, pool
from granopack.store import read_campaign, write_campaign, write_point
from granopack.synthetic import bidisperse_disks


def _campaign(folder, settings, *, protocol=None, samples=3000):
    """campaign.h5 of one point per (Φ target, μ, seed) in `settings`."""
    files = []
    for index, (phi, mu, seed) in enumerate(settings):
        pos, rad, box = bidisperse_disks(400, phi, seed=seed)
        packing = Packing(pos, rad, np.where(rad == PAPER_RADII[0], 1, 2), np.arange(1, rad.size + 1), box)
        pooled = pool([measure(packing, allow_overlaps=True)])
        models = predict_families(Empirical.from_stats(pooled, negative="clip"), pooled.r_small, PAPER_RADII,
                                  PAPER_WEIGHTS, samples=samples, seed=seed)
        key = f"{index:016x}"
        meta = {"key": key, "index": index, "replica": 0, "engine": "lammps", "seed": seed, "phi_target": phi,
                "mu": mu, "phi_global": phi, "max_overlap_rs": 0.0}
        if protocol is not None:
            meta["protocol"] = protocol
        path = folder / f"{key}.h5"
        write_point(path, pooled, meta=meta, models=models)
        files.append((key, path))
    write_campaign(folder / "campaign.h5", meta={"campaign_name": "t", "n_points": len(files)}, point_files=files,
                   failures=[])
    return folder


SETTINGS = [(0.70, 0.5, 1), (0.74, 0.5, 2), (0.74, 0.5, 3), (0.78, 0.5, 4)]


def test_ls_report_does_not_set_its_intercept_beside_the_experiments(tmp_path, capsys):
    folder = _campaign(tmp_path, SETTINGS)
    assert main(["report", str(folder), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    x = [r["phi_mean"] for r in rep["runs"]]
    slope, offset = np.polyfit(x, [r["phi_var"] for r in rep["runs"]], 1)
    assert rep["intercept"] == pytest.approx(-offset / slope, rel=1e-9)
    assert rep["protocols"] == ["ls"] and rep["paper"]["ls"]["intercept_reference"] is False
    assert rep["paper"]["ls"]["system"] == PAPER_SYSTEMS["ls"].name
    text = (folder / "report.md").read_text()
    # the fit's line never carries the paper's number; the report says where 0.842 comes from
    fit_line = next(line for line in text.splitlines() if line.startswith("φ(σ² = 0) = **"))
    assert "0.842" not in fit_line
    assert "Not comparable with the paper's φ(σ² = 0) = 0.842 ± 0.002" in text and "driven air-table" in text
    assert main(["report", str(folder)]) == 0
    table = capsys.readouterr().out
    fit = next(line for line in table.splitlines() if line.startswith("sigma^2 ="))
    assert "no counterpart in the paper" in fit and "(paper: 0.842" not in fit
    sources = [st["source"] for st in rep["paper"]["ls"]["statements"]]
    assert sources[:2] == ["Fig. 4c", "Fig. 4d"] and "Fig. 2b" in sources


def test_fig4_section_is_the_setting_nearest_the_papers_phi(tmp_path, capsys):
    folder = _campaign(tmp_path, SETTINGS)
    rep = campaign_report(folder)
    fig4 = rep["fig4"]
    _, points, _ = read_campaign(folder / "campaign.h5")
    by_setting = {}
    for p in points:
        by_setting.setdefault(p.meta["phi_target"], []).append(p)
    nearest = min(by_setting.values(), key=lambda g: abs(np.mean([p.analysis.pooled.phi_mean for p in g]) - 0.742))
    assert fig4["points"] == [p.key for p in nearest] and len(fig4["points"]) == 2  # the two replicas pooled
    phi = np.concatenate([p.analysis.pooled.phi for p in nearest])
    assert fig4["phi_mean"] == pytest.approx(phi.mean(), rel=1e-12) and fig4["n_cells"] == phi.size
    s = np.concatenate([p.analysis.pooled.gaps / p.analysis.pooled.r_small for p in nearest])
    assert fig4["contact_fraction"] == pytest.approx(np.mean(s < 0.01), abs=1e-15)
    lo, hi = fig4["s_peak_bin_rs"]
    in_peak = np.sum((s >= lo) & (s < hi))
    width = hi - lo
    for k in range(1, 5):  # no other bin of that width holds more gaps
        assert in_peak >= np.sum((s >= lo + k * width) & (s < hi + k * width))
    assert fig4["peak_at_zero"] == (lo <= 0 < hi)
    for family, m in fig4["models"].items():
        model = np.concatenate([p.models[family]["phi"] for p in nearest])
        assert m["ks"] == pytest.approx(sps.ks_2samp(model, phi).statistic, abs=1e-12)
        assert m["var_ratio"] == pytest.approx(model.var() / phi.var(), rel=1e-9)
        assert m["low_tail"] == pytest.approx(np.mean(model < np.quantile(phi, 0.1)), abs=1e-15)
    for name in ("fig4_p_phi.png", "fig4_p_s.png"):
        assert (folder / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and str(folder / name) in rep["figures"]
    text = (folder / "report.md").read_text()
    assert "## As the paper's Fig. 4" in text and "![fig4_p_s.png](fig4_p_s.png)" in text


def test_a_single_setting_campaign_uses_all_its_points(tmp_path):
    rep = campaign_report(_campaign(tmp_path, [(0.80, 0.5, 1), (0.80, 0.5, 2)]))
    assert len(rep["fig4"]["points"]) == 2 and rep["intercept"] is not None or rep["points"] == 2
    fig4c = rep["paper"]["ls"]["statements"][0]
    assert fig4c["source"] == "Fig. 4c" and "not the same packing density" in fig4c["here"]


def test_loose_and_dense_statements_from_the_stored_points(tmp_path):
    settings = [(0.45, 0.5, 1), (0.50, 0.5, 2), (0.55, 0.5, 3), (0.80, 0.5, 4)]
    folder = _campaign(tmp_path, settings)
    rep = campaign_report(folder)
    st = {s["source"]: s for s in rep["paper"]["ls"]["statements"]}
    loose = [r for r in rep["runs"] if r["phi_mean"] < 0.6]
    assert len(loose) == 3  # one point per setting: the settings' means are the points
    peak = max(loose, key=lambda r: r["phi_var"])
    assert st["Fig. 5 text"]["values"]["phi_at_max_var"] == pytest.approx(peak["phi_mean"])
    lowest, highest = min(r["phi_mean"] for r in loose), max(r["phi_mean"] for r in loose)
    inside = lowest < peak["phi_mean"] < highest
    assert ("no maximum inside it" in st["Fig. 5 text"]["here"]) == (not inside)
    ratios = [r["model"]["empirical"]["phi_var"] / r["phi_var"] for r in loose]
    assert st["Fig. 5 text"]["values"]["var_ratio_max"] == pytest.approx(max(ratios))
    _, points, _ = read_campaign(folder / "campaign.h5")
    dense = [p for p in points if p.analysis.pooled.phi_mean >= 0.75]
    tails = [np.mean(p.models["empirical"]["phi"] < np.quantile(p.analysis.pooled.phi, 0.1)) for p in dense]
    assert st["Fig. 4 text"]["values"]["low_tail_min"] == pytest.approx(min(tails))
    assert st["Fig. 4 text"]["agrees"] == (min(tails) > 0.1)


def test_a_driven_protocol_is_compared_with_the_experiment(tmp_path, capsys):
    folder = _campaign(tmp_path, SETTINGS, protocol="driven")
    assert main(["report", str(folder), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    part = rep["paper"]["driven"]
    assert part["intercept_reference"] is True and part["system"] == "driven air-table experiment"
    (fit,) = [s for s in part["statements"] if s["source"] == "Fig. 2b"]
    assert fit["values"]["difference"] == pytest.approx(rep["intercept"] - 0.842, rel=1e-12)
    assert "Fig. 4c" not in {s["source"] for s in part["statements"]}  # LS statements stay with LS packings
    assert main(["report", str(folder)]) == 0
    line = next(l for l in capsys.readouterr().out.splitlines() if l.startswith("sigma^2 ="))
    assert re.search(r"\(paper, driven air-table experiments: 0\.842 \+- 0\.002\)$", line)
    assert "The paper's driven experiments give 0.842 ± 0.002" in (folder / "report.md").read_text()


def test_a_protocol_the_paper_never_used_gets_no_statements(tmp_path):
    rep = campaign_report(_campaign(tmp_path, SETTINGS[:2], protocol="shear"))
    assert rep["paper"]["shear"]["statements"] == [] and rep["paper"]["shear"]["intercept_reference"] is False
