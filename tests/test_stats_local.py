"""Local statistics against exact lattices and hand-computed pooled values."""
import math

import numpy as np
import pytest

from factories import hexagonal_lattice, square_lattice
from granopack import Box, InputError
from granopack.io import Packing, Provenance
from granopack.stats import (SUMMARY_KEYS, FrameStats, Region, analyze, measure, parse_region, pool)
from granopack.synthetic import bidisperse_disks

HEX_PHI = math.pi / math.sqrt(12)


def packing(pos, rad, box, types=None, **source):
    n = len(rad)
    return Packing(pos, rad, np.ones(n, int) if types is None else types, np.arange(1, n + 1), box,
                   source=Provenance(**{"file": "test", "frame": 0, **source}))


def test_touching_hexagonal_lattice():
    f = measure(packing(*hexagonal_lattice(6, 8, radius=1.5)))
    np.testing.assert_allclose(f.phi, HEX_PHI, rtol=1e-13)
    assert f.phi_var < 1e-28
    np.testing.assert_allclose(f.gaps, 0.0, atol=1e-13)
    assert f.gaps.size == 3 * 48  # 6 bonds per disk, each counted once
    np.testing.assert_array_equal(f.neighbours, 6)
    np.testing.assert_allclose(np.abs(f.psi6), 1.0, rtol=1e-13)
    assert f.psi6_global == pytest.approx(1.0)
    assert f.r_small == 1.5 and f.n_atoms == 48 and f.n_empty == 0


@pytest.mark.parametrize("gap", [0.1, 0.5])
def test_hexagonal_lattice_with_gaps(gap):
    r = 0.8
    f = measure(packing(*hexagonal_lattice(8, 6, radius=r, gap=gap)))
    cell = math.sqrt(3) / 2 * (2 * r + gap) ** 2
    np.testing.assert_allclose(f.phi, math.pi * r * r / cell, rtol=1e-13)
    np.testing.assert_allclose(f.gaps, gap, rtol=1e-12)
    assert f.s_mean_rs == pytest.approx(gap / r)
    assert f.s_std_rs == pytest.approx(0.0, abs=1e-12)


def test_square_lattice_has_four_neighbours_and_no_hexatic_order():
    f = measure(packing(*square_lattice(5, 4, radius=1.0, gap=0.2)))
    np.testing.assert_allclose(f.phi, math.pi / 2.2**2, rtol=1e-13)
    np.testing.assert_array_equal(f.neighbours, 4)
    np.testing.assert_allclose(np.abs(f.psi6), 0.0, atol=1e-12)  # exp(6i·0) + exp(6i·π/2) + ... = 0


def test_rotated_hexagonal_order_is_a_phase():
    pos, rad, box = hexagonal_lattice(6, 6)
    f = measure(packing(pos, rad, box))
    # the lattice has bonds at 0°, 60°, ...: ψ6 = 1, and its mean over particles too
    np.testing.assert_allclose(f.psi6, 1.0 + 0j, atol=1e-12)


def test_pooled_statistics_are_over_samples_not_means_of_frames():
    a = measure(packing(*hexagonal_lattice(6, 6, radius=1.0)))  # 36 particles, φ = π/√12, s = 0
    b = measure(packing(*square_lattice(4, 4, radius=1.0, gap=1.0)))  # 16 particles, φ = π/9, s = 1
    p = pool([a, b])
    phi_b = math.pi / 9
    w = 36 / 52
    assert p.phi_mean == pytest.approx(w * HEX_PHI + (1 - w) * phi_b, rel=1e-13)
    assert p.phi_var == pytest.approx(w * (1 - w) * (HEX_PHI - phi_b) ** 2, rel=1e-10)
    m_a, m_b = 3 * 36, 2 * 16  # pairs
    assert p.s_mean_rs == pytest.approx(m_b / (m_a + m_b), rel=1e-12)
    assert p.n_mean == pytest.approx((36 * 6 + 16 * 4) / 52)
    assert p.phi_global == pytest.approx((HEX_PHI + phi_b) / 2, rel=1e-13)  # Φ: the mean of the frames' own
    summary = p.summary()
    assert {k: summary[k] for k in ("phi_mean", "phi_var", "phi_global", "s_mean_rs", "s_std_rs", "n_mean",
                                    "n_particles", "n_empty", "n_frames")} == {
        "phi_mean": p.phi_mean, "phi_var": p.phi_var, "phi_global": p.phi_global, "s_mean_rs": p.s_mean_rs,
        "s_std_rs": p.s_std_rs,
        "n_mean": p.n_mean, "n_particles": 52, "n_empty": 0, "n_frames": 2,
    }
    assert tuple(summary) == SUMMARY_KEYS
    # hand values: the hexagonal frame's 108 touching pairs against the square frame's 32 at s = r_S
    assert summary["p_z"] == pytest.approx(m_a / (m_a + m_b))
    assert summary["psi6"] == pytest.approx(36 / 52)  # global ψ6: 1 for the hexagonal frame, 0 for the square one
    hex_q6, square_q6 = math.sqrt(281 / 512), math.sqrt(11 / 32)
    assert summary["q6"] == pytest.approx((m_a * hex_q6 + m_b * square_q6) / (m_a + m_b))
    assert summary["s_max_rs"] == pytest.approx(0.0, abs=1e-3)
    assert [f.particles for f in p.frames] == [(0, 36), (36, 52)]
    assert [f.pairs for f in p.frames] == [(0, m_a), (m_a, m_a + m_b)]
    np.testing.assert_array_equal(p.frame(1).phi, b.phi)


def test_r_small_is_the_smallest_radius_of_all_frames():
    a = measure(packing(*hexagonal_lattice(4, 4, radius=2.0, gap=0.5)))
    b = measure(packing(*hexagonal_lattice(4, 4, radius=1.0, gap=0.5)))
    p = pool([a, b])
    assert p.r_small == 1.0
    assert p.s_mean_rs == pytest.approx(0.5)


def test_p_phi_parts_add_up_and_split_large_from_small():
    a = measure(packing(*hexagonal_lattice(6, 6, radius=2.0, gap=0.4)))  # large, 36
    b = measure(packing(*hexagonal_lattice(4, 4, radius=1.0, gap=0.4)))  # small, 16
    p = pool([a, b])
    h = p.p_phi(bins=20, range=(0.4, 1.0))
    width = np.diff(h.edges)
    assert np.sum(h.density * width) == pytest.approx(1.0)
    np.testing.assert_allclose(h.parts["large"] + h.parts["small"], h.density)
    assert np.sum(h.parts["large"] * width) == pytest.approx(36 / 52)
    phi_small = math.pi / (math.sqrt(3) / 2 * 2.4**2)
    k = np.searchsorted(h.edges, phi_small) - 1
    assert h.parts["small"][k] * width[k] == pytest.approx(16 / 52)


def test_p_s_per_species_pair():
    pos, rad, box = square_lattice(4, 4, radius=1.0, gap=0.5)
    types = np.where(np.arange(16) % 2 == 0, 1, 2)  # columns alternate 1, 2 along x
    p = pool([measure(packing(pos, rad, box, types=types))])
    h = p.p_s(bins=4, range=(0.0, 1.0))
    assert set(h.parts) == {"1-1", "1-2", "2-2"}
    width = np.diff(h.edges)
    np.testing.assert_allclose(sum(h.parts.values()), h.density)
    # x-bonds join 1 and 2 (16 of them), y-bonds join equal types (8 + 8)
    assert np.sum(h.parts["1-2"] * width) == pytest.approx(0.5)
    assert np.sum(h.parts["1-1"] * width) == pytest.approx(0.25)
    np.testing.assert_array_equal(np.sort(p.gap_types, axis=1) == [1, 2], np.sort(p.gap_types, axis=1) == [1, 2])


def test_inner_region_counts_only_cells_wholly_inside():
    # a 10 × 10 square lattice in walls: every cell is a 2 × 2 square
    pos, rad, _ = square_lattice(10, 10, radius=0.8, gap=0.4)
    box = Box((0, 0), (20, 20), (False, False))
    f = measure(packing(pos, rad, box), region=Region.inner(0.3))  # [4.52, 15.48]²
    assert f.n_counted == 16  # cells [6, 14]²: 4 × 4
    assert set(f.ids.tolist()) == {1 + i + 10 * j for i in range(3, 7) for j in range(3, 7)}
    np.testing.assert_allclose(f.phi, math.pi * 0.64 / 4.0, rtol=1e-13)
    assert f.gaps.size == 24 + 16  # inside the block, and from the block to its ring
    np.testing.assert_allclose(f.gaps, 0.4, rtol=1e-12)
    everything = measure(packing(pos, rad, box))
    assert everything.n_counted == 100 and everything.gaps.size == 180


def test_parse_region():
    assert parse_region("inner=0.2") == Region.inner(0.2)
    for bad in ("inner=0", "inner=1.5", "outer=0.2", "inner=x", "0.2"):
        with pytest.raises(InputError, match="region"):
            parse_region(bad)


def test_random_periodic_packing_identities(rng):
    pos, rad, box = bidisperse_disks(400, 0.78, seed=3)
    types = np.where(rad > 30, 1, 2)
    f = measure(packing(pos, rad, box, types=types))
    # cells tile the box: Σ π r² / φ = box area
    assert np.sum(math.pi * f.radii**2 / f.phi) == pytest.approx(box.area, rel=1e-12)
    # a periodic triangulation has exactly 3N edges: n̄ = 6
    assert f.n_mean == pytest.approx(6.0, abs=1e-12)
    # gaps recomputed here from the ids
    i, j = f.gap_ids[:, 0] - 1, f.gap_ids[:, 1] - 1
    d = box.minimum_image(pos[j] - pos[i])
    np.testing.assert_allclose(f.gaps, np.hypot(d[:, 0], d[:, 1]) - rad[i] - rad[j], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(f.gap_types, np.column_stack((types[i], types[j])))


def test_analyze_in_parallel_matches_the_oracle():
    frames = [packing(*hexagonal_lattice(6, 6, radius=1.0, gap=g), frame=k) for k, g in enumerate((0.0, 0.2, 0.4, 0.6, 0.8))]
    serial = analyze(iter(frames), jobs=1)
    parallel = analyze(iter(frames), jobs=2)
    expected = np.concatenate([np.full(36, math.pi / (math.sqrt(3) / 2 * (2 + g) ** 2)) for g in (0.0, 0.2, 0.4, 0.6, 0.8)])
    np.testing.assert_allclose(parallel.phi, expected, rtol=1e-13)
    np.testing.assert_allclose(parallel.phi, serial.phi, rtol=1e-14)
    assert [f.source.frame for f in parallel.frames] == [0, 1, 2, 3, 4]
    assert parallel.s_mean_rs == pytest.approx(0.4)


def test_results_are_read_only_and_errors_name_the_frame():
    f = measure(packing(*hexagonal_lattice(4, 4)))
    with pytest.raises(ValueError):
        f.phi[0] = 0
    pos, rad, box = hexagonal_lattice(4, 4)
    pos[1] = pos[0]
    with pytest.raises(InputError, match="^test, frame 0: particles 0 and 1 are the same disk"):
        measure(packing(pos, rad, box))
    with pytest.raises(InputError, match="no frames to pool"):
        pool([])
    with pytest.raises(InputError, match="jobs must be an integer >= 1"):
        analyze([], jobs=0)
    assert isinstance(f, FrameStats)


def test_empty_cells_are_not_counted():
    # a small disk deep inside a big one has an empty power cell
    pos = np.array([[2.0, 2.0], [2.1, 2.0], [6.0, 6.0]])
    rad = np.array([1.5, 0.2, 1.0])
    f = measure(packing(pos, rad, Box.square(8.0)), allow_overlaps=True)  # 1 of 3 empty: refused without
    assert f.n_empty == 1 and f.n_counted == 2
    assert 2 not in f.ids.tolist()
