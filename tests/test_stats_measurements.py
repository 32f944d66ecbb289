"""The paper's measurements against independent oracles: hand-built configurations whose s_max,
p_z, Θ range, ψ6 and Q6 are known in closed form, brute-force spherical harmonics, samples of
known densities, and packings built isotropic or anisotropic on purpose."""
import math

import numpy as np
import pytest
from scipy.special import sph_harm_y

from factories import hexagonal_lattice, square_lattice
from granopack import Box, InputError
from granopack.stats import (PAIRS, SUMMARY_KEYS, gap_knee, gap_peak, isotropy_p, measure, pool, q6_planar)
from granopack.synthetic import bidisperse_disks
from test_stats_local import packing

HEX_Q6 = math.sqrt(281 / 512)  # 25/256 + 2 · 231/1024: the m = 0 and m = ±6 terms
SQUARE_Q6 = math.sqrt(11 / 32)  # 25/256 + 2 · 63/512: m = 0 and ±4
R_L, R_S = 43.0, 29.0


def rock_salt(n=6):
    """A periodic checkerboard of large (43) and small (29) disks, every large one touching four
    small ones along the axes: Θ seen from a large centre is 2 arcsin(29/72), from a small one
    2 arcsin(43/72); the diagonal large–large neighbours (if the cells touch) lie in between."""
    a = R_L + R_S
    j, i = np.meshgrid(np.arange(2 * n), np.arange(2 * n), indexing="ij")
    large = ((i + j) % 2 == 0).ravel()
    pos = np.column_stack((((i + 0.5) * a).ravel(), ((j + 0.5) * a).ravel()))
    rad = np.where(large, R_L, R_S)
    return pos, rad, Box((0.0, 0.0), (2 * n * a, 2 * n * a), (True, True)), np.where(large, 1, 2)


def stripes(rows=2):
    """Rows of large disks (r = 1.5, 0.1 apart) alternating with rows of small ones (r = 1, 1/15
    apart), 3 apart: large–large gaps are all 0.1 r_S, small–small ones all 1/15 r_S."""
    big, small, length = 1.5, 1.0, 31.0
    pos, rad = [], []
    for k in range(2 * rows):
        r, count = (big, 10) if k % 2 == 0 else (small, 15)
        x = (np.arange(count) + 0.25 * k) * length / count
        pos.append(np.column_stack((x, np.full(count, 3.0 * k + 1.5))))
        rad.append(np.full(count, r))
    return np.concatenate(pos), np.concatenate(rad), Box((0.0, 0.0), (length, 6.0 * rows), (True, True))


def test_touching_hexagonal_lattice_psi6_is_one_q6_its_closed_form_theta_a_third():
    f = measure(packing(*hexagonal_lattice(6, 8, radius=1.5)))
    m = f.measurements()
    assert m["psi6"] == pytest.approx(1.0, abs=1e-12) and m["psi6_local"] == pytest.approx(1.0, abs=1e-12)
    assert m["q6"] == pytest.approx(HEX_Q6, abs=1e-12)
    assert m["theta_min_pi"] == pytest.approx(1 / 3, abs=1e-12)  # 2 arcsin(1/2) = π/3: six fill 2π
    assert m["theta_max_pi"] == pytest.approx(1 / 3, abs=1e-12)
    assert m["p_z"] == 1.0
    assert m["s_max_rs"] == pytest.approx(0.0, abs=1e-3)  # the grid step: 0.1 × the bandwidth 0.01


def test_square_lattice_has_no_hexatic_order_and_its_own_q6():
    f = measure(packing(*square_lattice(6, 6, radius=1.0, gap=0.2)))
    assert f.psi6_global == pytest.approx(0.0, abs=1e-12)
    assert f.psi6_local == pytest.approx(0.0, abs=1e-12)
    assert f.q6 == pytest.approx(SQUARE_Q6, abs=1e-12)
    assert f.thetas() / math.pi == pytest.approx(2 * math.asin(1 / 2.2) / math.pi, abs=1e-12)
    assert f.s_max_rs() == pytest.approx(0.2, abs=1e-3)


def test_q6_is_steinhardts_with_the_bonds_in_the_plane():
    # brute force: Y_6m of every 3D bond vector (z = 0) of a random packing, averaged, summed
    pos, rad, box = bidisperse_disks(400, 0.7, seed=3)
    f = measure(packing(pos, rad, box))
    polar, azimuth = np.full(f.gap_angles.size, math.pi / 2), f.gap_angles
    total = sum(abs(np.mean(sph_harm_y(6, m, polar, azimuth))) ** 2 for m in range(-6, 7))
    assert f.q6 == pytest.approx(math.sqrt(4 * math.pi / 13 * total), rel=1e-10)
    assert q6_planar(f.gap_angles + 0.7) == pytest.approx(f.q6, rel=1e-10)  # rotation invariant
    assert q6_planar(f.gap_angles + math.pi) == pytest.approx(f.q6, rel=1e-12)  # a bond has no sign
    assert 5 / 16 <= f.q6 < 0.35  # isotropic bonds: only the m = 0 term, 5/16, remains


def test_rock_salt_theta_range_and_pairs():
    pos, rad, box, types = rock_salt()
    f = measure(packing(pos, rad, box, types=types))
    m = f.measurements()
    assert m["theta_min_pi"] == pytest.approx(2 * math.asin(R_S / (R_L + R_S)) / math.pi, abs=1e-12)
    assert m["theta_max_pi"] == pytest.approx(2 * math.asin(R_L / (R_L + R_S)) / math.pi, abs=1e-12)
    by_pair = m["s_max_rs_by_pair"]
    assert by_pair["LS"] == pytest.approx(0.0, abs=1e-3)  # every large–small pair touches
    assert math.isnan(by_pair["SS"])  # no small–small neighbours at all
    kinds = f.pair_kinds()
    np.testing.assert_array_equal(np.isin(kinds, (1, 2)), True)
    if (kinds == 2).any():  # diagonal large–large neighbours: s = 72√2 − 86
        assert by_pair["LL"] == pytest.approx((72 * math.sqrt(2) - 86) / R_S, abs=1e-3)


def test_s_max_by_species_pair_on_stripes():
    f = measure(packing(*stripes()))
    by_pair = f.s_max_rs_by_pair()
    assert set(by_pair) == set(PAIRS)
    assert by_pair["LL"] == pytest.approx(0.1, abs=1e-3)
    assert by_pair["SS"] == pytest.approx(1 / 15, abs=1e-3)
    assert by_pair["LS"] > 0.3  # rows 3 apart: large–small gaps are wide
    assert f.s_max_rs_by_pair(bandwidth_rs=0.002)["SS"] == pytest.approx(1 / 15, abs=2e-4)  # finer grid


def test_p_z_counts_gaps_below_the_threshold():
    frames = [measure(packing(*hexagonal_lattice(6, 6, radius=1.0, gap=g))) for g in (0.0, 0.05, 0.3)]
    p = pool(frames)  # 108 pairs in each: s = 0, 0.05 and 0.3 r_S
    assert p.p_z() == pytest.approx(1 / 3)
    assert p.p_z(0.1) == pytest.approx(2 / 3)
    assert p.p_z(0.049) == pytest.approx(1 / 3)
    assert p.p_z(0.31) == 1.0
    assert p.summary(contact_threshold_rs=0.1)["contact_threshold_rs"] == 0.1
    with pytest.raises(InputError, match="contact threshold must be"):
        p.p_z(0.0)


def test_pooled_global_psi6_is_per_frame_order_weighted_by_particles():
    a = measure(packing(*hexagonal_lattice(6, 6)))  # bonds at 0°, 60°, 120°: ψ6_i = 1
    pos, rad, box = hexagonal_lattice(6, 6)
    turned = measure(packing(pos[:, ::-1].copy(), rad, Box((0.0, 0.0), tuple(box.lengths[::-1]), (True, True))))
    # x and y swapped: bonds at 90°, 30°, 150°, ψ6_i = exp(6i · 90°) = −1 everywhere
    np.testing.assert_allclose(turned.psi6, -1.0, atol=1e-12)
    both = pool([a, turned])
    assert both.psi6_global == pytest.approx(1.0, abs=1e-12)  # each frame perfectly ordered
    assert abs(both.psi6.mean()) < 1e-12  # while the mean of ψ6_i over both frames is 0
    square = measure(packing(*square_lattice(4, 4, gap=0.5)))  # 16 particles, ψ6 = 0
    assert pool([a, square]).psi6_global == pytest.approx(36 / 52)


def test_gap_peak_finds_the_mode_of_a_known_density():
    rng = np.random.default_rng(5)
    s = rng.gamma(3.0, 0.0375, 400_000)  # mode (k − 1) θ = 0.075 r_S, the paper's large–large s_max
    assert gap_peak(s) == pytest.approx(0.075, abs=3e-3)
    assert gap_peak(np.full(10, 0.026)) == pytest.approx(0.026, abs=1e-3)
    assert math.isnan(gap_peak(np.array([])))


def test_gap_knee_of_a_flat_then_exponential_density():
    rng = np.random.default_rng(7)
    n = 200_000
    flat = rng.uniform(0.0, 1.0, n)
    tail = 1.0 + rng.exponential(0.5, n // 2)  # P flat to s = 1 r_S, then e^{-(s - 1)/0.5}, continuous
    s = np.concatenate([flat, tail])
    assert gap_knee(s) == pytest.approx(1.0, abs=0.05)
    assert math.isnan(gap_knee(rng.exponential(0.5, n)))  # one straight line of ln P: no knee
    assert math.isnan(gap_knee(rng.uniform(0, 3, 20)))  # too few gaps


def _isotropic(seed, n=2000, stretch=1.0):
    pos, rad, box = bidisperse_disks(n, 0.74, seed=seed)
    factor = np.array([stretch, 1.0])
    return measure(packing(pos * factor, rad, Box((0.0, 0.0), tuple(box.lengths * factor), (True, True))))


def test_isotropy_accepts_isotropic_packings():
    # On 300 seeded packings of 2000 disks at Φ = 0.74, p < 0.01 came out for 0.7% of them (200 at
    # Φ = 0.5: 1.5%), the nominal 1% within counting error. These seeds all give p > 0.01.
    for seed in range(4):
        assert _isotropic(seed).isotropy_p() > 0.01


def test_isotropy_rejects_a_packing_stretched_on_purpose():
    # the same packings stretched by 2% along x: horizontal contacts open, vertical ones stay
    for seed in range(2):
        assert _isotropic(seed, stretch=1.02).isotropy_p() < 1e-10


def test_isotropy_edge_cases():
    hexagonal = measure(packing(*hexagonal_lattice(6, 6, gap=0.1)))
    assert hexagonal.isotropy_p() == 1.0  # every gap the same
    assert math.isnan(isotropy_p(np.ones(5), np.zeros(5)))  # one sector occupied: nothing to compare
    assert math.isnan(isotropy_p(np.ones(5), np.full(5, np.nan)))
    with pytest.raises(InputError, match="isotropy sectors must be"):
        isotropy_p(np.ones(5), np.zeros(5), sectors=1)


def test_summary_has_every_key_once_and_json_types():
    f = measure(packing(*stripes()))
    summary = pool([f]).summary()
    assert tuple(summary) == SUMMARY_KEYS
    assert set(summary["s_max_rs_by_pair"]) == set(PAIRS)
    assert all(isinstance(v, (int, float)) for k, v in summary.items() if k != "s_max_rs_by_pair")
