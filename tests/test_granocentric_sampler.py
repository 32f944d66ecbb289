"""The vectorised sampler against a plain one-neighbour-at-a-time loop (the oracle).

The oracle is written here from the paper's description with Python's own `random` module (an
independent random stream), so the comparison is distributional: two-sample KS on φ, a χ² test
on P(n), and the moments within their standard errors. Small blocks force many extensions, the
case where a wrong implementation (redrawing rows that accept a whole block) is biased; a test
checks that these comparisons do catch such a bias.
"""
import math
import random

import numpy as np
import pytest
from scipy import stats

from granopack.granocentric import (
    ANGLE_TOL, Contact, Delta, Empirical, Exponential, simulate,
)

TWO_PI = 2.0 * math.pi
RADII, WEIGHTS = (43.0, 29.0), (1.0, 2.0)


def oracle(samples, gap_draw, *, seed, radii=RADII, weights=WEIGHTS, redistribute="paper", construction="half"):
    """Plain per-sample loop: φ and n of `samples` cells."""
    rnd = random.Random(seed)
    phi = np.empty(samples)
    count = np.empty(samples, int)
    for i in range(samples):
        rc = rnd.choices(radii, weights)[0]
        thetas, dists, total = [], [], 0.0
        while True:
            rj = rnd.choices(radii, weights)[0]
            s = gap_draw(rnd)
            theta = 2 * math.asin(rj / (rj + rc + s))
            if total + theta > TWO_PI + ANGLE_TOL:
                break  # rejected: no room for this one
            total += theta
            thetas.append(theta)
            if construction == "half":
                dists.append(rc + s / 2)
            else:
                d = rc + rj + s
                dists.append((d * d + rc * rc - rj * rj) / (2 * d))
        ex = TWO_PI - total
        f = {"paper": 1 + ex / TWO_PI, "exact": TWO_PI / total, "none": 1.0}[redistribute]
        area = sum(a * a * math.tan(f * t / 2) for t, a in zip(thetas, dists))
        phi[i] = math.pi * rc * rc / area
        count[i] = len(thetas)
    return phi, count


def assert_same_distribution(phi_a, n_a, phi_b, n_b):
    # φ has atoms for discrete gaps; the two codes sum the same terms in different orders, so
    # round off the last bits or KS sees a step between 0.70328324335002|77 and |78
    assert stats.ks_2samp(np.round(phi_a, 9), np.round(phi_b, 9)).pvalue > 1e-3
    values = np.union1d(n_a, n_b)
    table = np.array([[np.sum(n_a == v) for v in values], [np.sum(n_b == v) for v in values]])
    table = table[:, table.sum(0) >= 10]
    assert stats.chi2_contingency(table).pvalue > 1e-3
    for a, b in ((phi_a, phi_b), (n_a.astype(float), n_b.astype(float))):
        se = math.hypot(a.std() / math.sqrt(a.size), b.std() / math.sqrt(b.size))
        assert abs(a.mean() - b.mean()) < 4.5 * se


EMP = np.random.default_rng(7).gamma(0.7, 12.0, size=3000)
CASES = {
    "exponential": (Exponential(9.0), lambda rnd: rnd.expovariate(1 / 9.0)),
    "empirical": (Empirical(EMP), lambda rnd: EMP[rnd.randrange(EMP.size)]),
    "empirical-cut": (Empirical(EMP, cut=29.0), lambda rnd, c=EMP[EMP < 29.0]: c[rnd.randrange(c.size)]),
    "contact": (Contact(0.4, 12.0), lambda rnd: 0.0 if rnd.random() < 0.4 else 12.0),
}


@pytest.mark.parametrize("block", [1, 3, None])
@pytest.mark.parametrize("case", sorted(CASES))
def test_vectorised_matches_the_plain_loop(case, block):
    gaps, draw = CASES[case]
    phi_o, n_o = oracle(15_000, draw, seed=sorted(CASES).index(case))
    res = simulate(gaps, samples=60_000, seed=1, block=block)
    assert_same_distribution(res.phi, res.n, phi_o, n_o)


@pytest.mark.parametrize("redistribute, construction", [("exact", "radical"), ("none", "half"), ("paper", "radical")])
def test_options_match_the_plain_loop(redistribute, construction):
    radii, weights = (1.0, 1.7, 0.6), (2.0, 1.0, 1.0)  # three sizes: general P(r)
    draw = lambda rnd: rnd.expovariate(1 / 0.2)  # noqa: E731
    phi_o, n_o = oracle(15_000, draw, seed=3, radii=radii, weights=weights,
                        redistribute=redistribute, construction=construction)
    res = simulate(Exponential(0.2), radii, weights, samples=60_000, seed=4, block=2,
                   redistribute=redistribute, construction=construction)
    assert_same_distribution(res.phi, res.n, phi_o, n_o)


def test_the_comparison_detects_a_redraw_bias():
    # A wrong sampler: draw B neighbours; if the row accepts all B, throw them away and redraw.
    # This conditions on n < B. The tests above must be able to see it.
    rng = np.random.default_rng(0)
    m, b = 60_000, 7
    rc = np.where(rng.random(m) < 1 / 3, 43.0, 29.0)
    phi = np.empty(m)
    n = np.empty(m, int)
    todo = np.arange(m)
    while todo.size:
        rj = np.where(rng.random((todo.size, b)) < 1 / 3, 43.0, 29.0)
        s = rng.exponential(9.0, (todo.size, b))
        th = 2 * np.arcsin(rj / (rj + rc[todo, None] + s))
        ok = np.cumsum(th, 1) <= TWO_PI + ANGLE_TOL
        full = ok.all(1)
        th = th * ok
        tot = th.sum(1)
        area = ((rc[todo, None] + s / 2) ** 2 * np.tan(th * (1 + (TWO_PI - tot) / TWO_PI)[:, None] / 2)).sum(1)
        keep = ~full
        phi[todo[keep]] = np.pi * rc[todo[keep]] ** 2 / area[keep]
        n[todo[keep]] = ok[keep].sum(1)
        todo = todo[full]
    phi_o, n_o = oracle(15_000, CASES["exponential"][1], seed=9)
    with pytest.raises(AssertionError):
        assert_same_distribution(phi, n, phi_o, n_o)


def test_block_size_changes_the_stream_not_the_distribution():
    a = simulate(Exponential(9.0), samples=60_000, seed=8, block=1)
    b = simulate(Exponential(9.0), samples=60_000, seed=8, block=40)
    assert not np.array_equal(a.phi, b.phi)
    assert_same_distribution(a.phi, a.n, b.phi, b.n)


def test_seed_reproduces_and_jobs_do_not_change_the_result():
    kw = dict(samples=40_000, seed=12)
    a = simulate(Exponential(5.0), **kw)
    b = simulate(Exponential(5.0), **kw)
    c = simulate(Exponential(5.0), jobs=2, **kw)
    for x in (b, c):
        assert np.array_equal(a.phi, x.phi) and np.array_equal(a.n, x.n) and np.array_equal(a.r_c, x.r_c)
    d = simulate(Exponential(5.0), samples=40_000, seed=13)
    assert not np.array_equal(a.phi, d.phi)
    assert a.samples == 40_000 and a.seed == 12


def test_results_are_read_only_and_consistent():
    res = simulate(Exponential(5.0), samples=30_000, seed=1)
    with pytest.raises(ValueError):
        res.phi[0] = 0.0
    assert res.phi_mean == pytest.approx(res.phi.mean())
    assert res.phi_var == pytest.approx(res.phi.var())
    assert res.n_mean == pytest.approx(res.n.mean())
    assert res.phi_mean_se == pytest.approx(res.phi.std() / math.sqrt(res.samples))
    assert np.all((res.phi > 0) & (res.phi < 1)) and res.n.min() >= 2
    assert res.theta_ex.min() >= -ANGLE_TOL
    assert set(np.unique(res.r_c)) == {29.0, 43.0}
    assert np.mean(res.r_c == 29.0) == pytest.approx(2 / 3, abs=0.01)
    dens, edges = res.histogram(bins=40)
    assert np.sum(dens * np.diff(edges)) == pytest.approx(1.0)
    split, edges2 = res.histogram_by_radius(bins=40)
    assert split.shape == (2, 40) and np.array_equal(edges, edges2)
    np.testing.assert_allclose(split.sum(0), dens, rtol=1e-12, atol=1e-12)
    values, freq = res.neighbour_distribution()
    assert freq.sum() == pytest.approx(1.0) and np.sum(values * freq) == pytest.approx(res.n_mean)
    summary = res.summary()
    for key in ("phi_mean", "phi_var", "n_mean", "phi_mean_se", "phi_var_se", "n_mean_se"):
        assert summary[key] == getattr(res, key)


def test_standard_errors_are_honest():
    # The spread of φ̄ and σ² over independent seeds matches the reported standard errors.
    runs = [simulate(Exponential(9.0), samples=4000, seed=k) for k in range(60)]
    for key in ("phi_mean", "phi_var", "n_mean"):
        values = np.array([getattr(r, key) for r in runs])
        se = np.mean([getattr(r, key + "_se") for r in runs])
        assert 0.7 < values.std(ddof=1) / se < 1.3, key


def test_delta_gap_consumes_only_radius_draws():
    # With δ gaps, n per sample depends only on the radius sequence: same seed and block, two gaps
    # that fit the same neighbours give the same n for every sample.
    a = simulate(Delta(1.0), samples=5000, seed=3, block=12)
    b = simulate(Delta(1.001), samples=5000, seed=3, block=12)
    assert np.array_equal(a.n, b.n) and np.array_equal(a.r_c, b.r_c)
