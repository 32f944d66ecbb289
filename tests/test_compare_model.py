"""`granopack.compare`: distances against hand-computable cases, the four families, the plots."""
import numpy as np
import pytest

from granopack.families import GAP_FAMILIES, default_families, measured_families
from granopack.compare import (
    compare, plot_neighbours, plot_pdf, plot_variance_plane, predict_families, sweep_range,
)
from granopack.errors import InputError
from granopack.granocentric import Delta, Empirical, Exponential, simulate, sweep


def test_distances_of_shifted_samples():
    # A copy shifted by c: KS = 1 when c exceeds the range, W1 = c exactly, σ² unchanged.
    a = np.linspace(0.6, 0.8, 201)
    c = compare(a, a + 0.25)
    assert c.ks == 1.0 and c.ks_pvalue < 1e-10
    assert c.wasserstein == pytest.approx(0.25, abs=1e-12)
    assert c.d_phi_mean == pytest.approx(0.25) and c.d_phi_var == pytest.approx(0.0, abs=1e-15)
    same = compare(a, a)
    assert same.ks == 0 and same.wasserstein == 0 and same.ks_pvalue == pytest.approx(1.0)
    # KS of a shift by half the range of a uniform grid: the CDFs differ by 1/2
    half = compare(a, a + 0.1)
    assert half.ks == pytest.approx(100 / 201, abs=1e-12)
    assert set(c.to_dict()) >= {"d_phi_mean", "d_phi_var", "ks", "ks_pvalue", "wasserstein"}


def test_model_against_itself_and_against_another_law():
    meas = simulate(Exponential(8.0), samples=20_000, seed=1)
    same = compare(meas.phi, simulate(Exponential(8.0), samples=20_000, seed=2))
    other = compare(meas.phi, simulate(Delta(8.0), samples=20_000, seed=2))
    assert same.ks_pvalue > 1e-3 and abs(same.d_phi_var) < 4 * meas.phi_var_se * 1.5
    assert other.ks_pvalue < 1e-10 and other.d_phi_var < 0 and other.wasserstein > 3 * same.wasserstein
    assert same.n_model == 20_000 and same.phi_var_measured == pytest.approx(meas.phi_var)


def test_predict_families_uses_the_measured_mean_and_cut():
    gaps = np.random.default_rng(3).gamma(0.8, 10.0, size=5000)
    res = predict_families(gaps, r_small=29.0, samples=4000, seed=0)
    assert list(res) == list(default_families()) == ["empirical", "empirical-cut", "exponential", "delta"]
    assert set(measured_families()) - set(default_families()) == {"empirical-by-species"}
    assert res["exponential"].gaps.mean == pytest.approx(gaps.mean())
    assert res["delta"].gaps.mean == pytest.approx(gaps.mean())
    assert res["empirical-cut"].gaps.upper < 29.0 and res["empirical"].gaps.upper == gaps.max()
    assert isinstance(res["empirical"].gaps, Empirical)
    # the cut removes the large gaps: denser cells
    assert res["empirical-cut"].phi_mean > res["empirical"].phi_mean
    assert res["delta"].phi_var < res["exponential"].phi_var


def test_plots_are_pngs(tmp_path):
    meas = simulate(Exponential(8.0), samples=3000, seed=1)
    fam = predict_families(np.random.default_rng(0).exponential(8.0, 2000), 29.0, samples=2000)
    p1 = plot_pdf(meas.phi, {GAP_FAMILIES[k].label: v for k, v in fam.items()}, tmp_path / "a" / "pdf.png", title="t")
    sw = sweep("delta", sweep_range(8.0, steps=4), samples=1000)
    p2 = plot_variance_plane(tmp_path / "var.png", measured=([0.74, 0.75], [0.004, 0.0038]),
                             curves={"P^δ(s)": sw}, points={GAP_FAMILIES[k].label: [v] for k, v in fam.items()})
    p3 = plot_neighbours(tmp_path / "n.png", curves={"P^δ(s)": sw}, points={"empirical": fam["empirical"]})
    for p in (p1, p2, p3):
        with open(p, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("bad, match", [
    ([], r"measured phi: got an empty array"),
    ([0.5, np.nan], r"measured phi must be finite and > 0: 1 of 2"),
    ([0.5, -0.1], r"measured phi must be finite and > 0"),
    ("abc", r"measured phi must be an array of local area fractions"),
])
def test_bad_measurements(bad, match):
    with pytest.raises(InputError, match=match):
        compare(bad, [0.7, 0.8])


def test_bad_curve_and_range(tmp_path):
    with pytest.raises(InputError, match=r"a curve must be a Sweep"):
        plot_variance_plane(tmp_path / "never.png", curves={"x": 3})
    with pytest.raises(InputError, match=r"mean gap must be finite and > 0"):
        sweep_range(0.0)
