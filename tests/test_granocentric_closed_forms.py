"""The granocentric model against closed forms and exact enumeration (independent oracles).

- Monodisperse disks with δ gaps are deterministic: n = ⌊2π/Θ⌋ and φ by hand.
- Bidisperse disks with δ gaps: the distribution of (n, φ) is discrete and is enumerated exactly
  by walking every radius sequence with its probability (pure Python, no NumPy sampler).
"""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from granopack.granocentric import (
    ANGLE_TOL, PAPER_RADII, PAPER_WEIGHTS, THETA_C, Delta, Exponential, simulate, sweep,
)
from granopack.synthetic import PAPER_RADII as SYN_RADII, PAPER_WEIGHTS as SYN_WEIGHTS

TWO_PI = 2.0 * math.pi


def test_paper_constants_match_synthetic():
    assert PAPER_RADII == SYN_RADII and PAPER_WEIGHTS == SYN_WEIGHTS


# ------------------------------------------------------------------ monodisperse closed forms

@pytest.mark.parametrize("redistribute", ["paper", "exact", "none"])
@pytest.mark.parametrize("construction", ["half", "radical"])
def test_touching_equal_disks_are_hexagonal(redistribute, construction):
    res = simulate(Delta(0.0), radii=[1.0], weights=[1.0], samples=2000, seed=3,
                   redistribute=redistribute, construction=construction)
    assert np.all(res.n == 6)
    assert res.phi_mean == pytest.approx(math.pi / math.sqrt(12), abs=1e-12)
    np.testing.assert_allclose(res.phi, math.pi / math.sqrt(12), rtol=0, atol=1e-12)
    assert res.phi_var < 1e-24
    assert res.n_mean == 6 and res.n_mean_se == 0


def test_float64_sum_of_six_hex_angles_needs_the_tolerance():
    # The reason for ANGLE_TOL: the float64 sum may exceed fl(2π), but by far less than it.
    theta = 2 * math.asin(0.5)
    total = float(np.cumsum(np.full(6, theta))[-1])
    assert abs(total - TWO_PI) < 1e-14 < ANGLE_TOL


def mono_closed_form(r, s, redistribute):
    theta = 2 * math.asin(r / (2 * r + s))
    n = math.floor((TWO_PI + ANGLE_TOL) / theta)
    ex = TWO_PI - n * theta
    tilde = {"paper": theta * (1 + ex / TWO_PI), "exact": TWO_PI / n, "none": theta}[redistribute]
    area = n * (r + s / 2) ** 2 * math.tan(tilde / 2)
    return n, math.pi * r * r / area


@pytest.mark.parametrize("redistribute", ["paper", "exact", "none"])
@pytest.mark.parametrize("s", [0.01, 0.17, 0.5, 1.0, 2.5, 7.0])
def test_monodisperse_delta_gap_closed_form(s, redistribute):
    r = 2.0
    n, phi = mono_closed_form(r, s, redistribute)
    for construction in ("half", "radical"):  # for equal disks the radical distance is r + s/2
        res = simulate(Delta(s), radii=[r], weights=None, samples=500, seed=1,
                       redistribute=redistribute, construction=construction)
        assert np.all(res.n == n)
        np.testing.assert_allclose(res.phi, phi, rtol=1e-13)
        assert res.phi_var < 1e-24
        np.testing.assert_allclose(res.theta_ex, TWO_PI - n * 2 * math.asin(r / (2 * r + s)), atol=1e-12)


@pytest.mark.parametrize("k", [7, 8, 9, 12])
def test_ring_of_k_neighbours_at_the_exact_fitting_gap(k):
    # Gap at which k equal neighbours fill 2π exactly: r/(2r+s) = sin(π/k). Then every Θ_ex = 0
    # and φ = (2π/k) sin(2π/k) / 2 · 2 = 2π sin(2π/k) / k for every redistribution.
    r = 1.0
    s = r / math.sin(math.pi / k) - 2 * r
    for redistribute in ("paper", "exact", "none"):
        res = simulate(Delta(s), radii=[r], samples=100, seed=0, redistribute=redistribute)
        assert np.all(res.n == k), (k, redistribute, np.unique(res.n))
        np.testing.assert_allclose(res.phi, 2 * math.pi * math.sin(2 * math.pi / k) / k, rtol=1e-12)


def test_paper_rescaling_does_not_close_the_angle():
    # Eq. 3 as printed: Σ Θ̃ = (2π − Θ_ex)(1 + Θ_ex/2π) = 2π − Θ_ex²/2π. Visible through φ:
    # the cell of Eq. 3 is the cell whose angles sum to 2π − Θ_ex²/2π, not 2π.
    r, s = 1.0, 0.6
    theta = 2 * math.asin(r / (2 * r + s))
    n = math.floor(TWO_PI / theta)
    ex = TWO_PI - n * theta
    paper_sum = n * theta * (1 + ex / TWO_PI)
    assert paper_sum == pytest.approx(TWO_PI - ex**2 / TWO_PI, rel=1e-14)
    res = simulate(Delta(s), radii=[r], samples=10, seed=0, redistribute="paper")
    area = math.pi * r * r / res.phi[0]
    assert area == pytest.approx(n * (r + s / 2) ** 2 * math.tan(paper_sum / n / 2), rel=1e-13)
    exact = simulate(Delta(s), radii=[r], samples=10, seed=0, redistribute="exact")
    assert exact.phi[0] < res.phi[0]  # the full 2π gives a larger cell


# ------------------------------------------------------------------ bidisperse exact enumeration

def enumerate_delta(radii, weights, s, redistribute="paper", construction="half"):
    """Every (probability, n, φ) of the δ-gap model, by walking all radius sequences."""
    w = [x / sum(weights) for x in weights]
    leaves = []
    for rc, wc in zip(radii, w):
        def angle(rj):
            return 2 * math.asin(rj / (rj + rc + s))

        def dist2(rj):
            if construction == "half":
                return (rc + s / 2) ** 2
            d = rc + rj + s
            return ((d * d + rc * rc - rj * rj) / (2 * d)) ** 2

        def walk(thetas, a2s, total, prob):
            for rj, wj in zip(radii, w):
                th = angle(rj)
                if total + th > TWO_PI + ANGLE_TOL:
                    ex = TWO_PI - total
                    f = {"paper": 1 + ex / TWO_PI, "exact": TWO_PI / total, "none": 1.0}[redistribute]
                    area = sum(a2 * math.tan(f * t / 2) for t, a2 in zip(thetas, a2s))
                    leaves.append((prob * wj, len(thetas), math.pi * rc * rc / area))
                else:
                    walk(thetas + [th], a2s + [dist2(rj)], total + th, prob * wj)

        walk([], [], 0.0, wc)
    p, n, phi = (np.array(x) for x in zip(*leaves))
    assert p.sum() == pytest.approx(1.0, abs=1e-12)
    mean = float(np.sum(p * phi))
    return {"phi_mean": mean, "phi_var": float(np.sum(p * (phi - mean) ** 2)), "n_mean": float(np.sum(p * n))}


@pytest.mark.parametrize("s, redistribute, construction", [
    (0.0, "paper", "half"), (4.5, "paper", "half"), (9.8, "exact", "half"),
    (9.8, "none", "half"), (6.0, "paper", "radical"), (15.0, "exact", "radical"),
])
def test_bidisperse_delta_against_exact_enumeration(s, redistribute, construction):
    exact = enumerate_delta(PAPER_RADII, PAPER_WEIGHTS, s, redistribute, construction)
    res = simulate(Delta(s), samples=200_000, seed=11, redistribute=redistribute, construction=construction)
    for key in ("phi_mean", "phi_var", "n_mean"):
        se = getattr(res, key + "_se")
        assert abs(getattr(res, key) - exact[key]) < 4.5 * se, (key, getattr(res, key), exact[key], se)


# ------------------------------------------------------------------ the δ model's jumps

def crossing_gaps(radii, s_hi, max_count=20):
    """Every s in (0, s_hi) where some c_a Θ(rc, a, s) + c_b Θ(rc, b, s) equals 2π."""
    out = []
    for rc in radii:
        for ca in range(max_count):
            for cb in range(max_count):
                def f(s):
                    return sum(c * 2 * math.asin(r / (r + rc + s)) for c, r in zip((ca, cb), radii)) - TWO_PI
                if ca + cb and f(0.0) > 0 > f(s_hi):
                    out.append(brentq(f, 0.0, s_hi, xtol=1e-12))
    return np.sort(out)


def test_delta_sweep_jumps_of_variance_and_neighbours_coincide():
    s_hi = 0.6 * 29.0
    theta_min = 2 * math.asin(29.0 / (29.0 + 43.0 + s_hi))
    block = math.floor((TWO_PI + ANGLE_TOL) / theta_min) + 1  # no sample can need a second block
    grid = np.linspace(0.0, s_hi, 241)
    sw = sweep("delta", grid, samples=20_000, seed=5, block=block)
    assert sw.family == "delta" and np.array_equal(sw.s_mean, grid)
    thresholds = crossing_gaps(PAPER_RADII, s_hi + 1.0)
    d_n = np.diff(sw.n_mean)
    has_threshold = np.array([np.any((thresholds > a) & (thresholds <= b)) for a, b in zip(grid[:-1], grid[1:])])
    # constant n̄ between the jumps, exactly (common random numbers: the same radius draws)
    assert np.all(d_n[~has_threshold] == 0)
    jumps = d_n != 0
    assert jumps.sum() >= 5
    # σ² is smooth where n̄ is constant and jumps where n̄ jumps: compare each step's change of
    # σ² with the mean change over the neighbouring steps that have no n̄ jump
    d_var = np.diff(sw.phi_var)
    tol = 2e-7  # ~4x the largest second difference of σ² on this grid away from the jumps
    dev = np.full(d_var.size, np.nan)
    for i in range(1, d_var.size - 1):
        near = [d_var[j] for j in (i - 1, i + 1) if not jumps[j]]
        if near:
            dev[i] = abs(d_var[i] - np.mean(near))
    quiet = ~jumps[1:-1] & ~jumps[:-2] & ~jumps[2:]
    assert np.nanmax(dev[1:-1][quiet]) < tol
    loud = dev[jumps & ~np.isnan(dev)]
    assert np.mean(loud > tol) >= 0.8
    # as s̄ grows there is on average room for more neighbours
    assert sw.n_mean[-1] > sw.n_mean[0] + 1


# ------------------------------------------------------------------ exponential → δ as s̄ → 0

def test_exponential_and_delta_coincide_as_mean_gap_vanishes():
    exact = enumerate_delta(PAPER_RADII, PAPER_WEIGHTS, 0.0)
    assert exact["phi_var"] > 1e-4  # the same non-zero σ² in the limit, as the paper says
    for mean in (1e-9, 1e-6):
        e = simulate(Exponential(mean), samples=100_000, seed=2)
        d = simulate(Delta(mean), samples=100_000, seed=2)
        for key in ("phi_mean", "phi_var", "n_mean"):
            se = math.hypot(getattr(e, key + "_se"), getattr(d, key + "_se"))
            assert abs(getattr(e, key) - getattr(d, key)) < 4.5 * se
            assert abs(getattr(e, key) - exact[key]) < 4.5 * getattr(e, key + "_se")
    far = (simulate(Exponential(10.0), samples=50_000, seed=2), simulate(Delta(10.0), samples=50_000, seed=2))
    assert far[0].phi_var > 1.5 * far[1].phi_var  # and they differ once s̄ is not small
