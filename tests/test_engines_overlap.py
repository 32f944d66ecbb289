"""granopack's own overlap check (periodic KD-tree) against brute force over periodic images."""
import itertools

import numpy as np
import pytest

from granopack import Box
from granopack.contacts import area_fraction, max_overlap, overlaps
from granopack.errors import InputError


def brute_force(pos, rad, box):
    """Every pair, every periodic image (3 x 3): the largest overlap of each pair."""
    n = len(rad)
    out = {}
    shifts = [np.array([i, j]) * box.lengths for i, j in itertools.product(
        (-1, 0, 1) if box.periodic[0] else (0,), (-1, 0, 1) if box.periodic[1] else (0,))]
    for i in range(n):
        for j in range(i + 1, n):
            d = min(np.hypot(*(pos[j] + s - pos[i])) for s in shifts)
            if rad[i] + rad[j] - d > 0:
                out[(i, j)] = rad[i] + rad[j] - d
    return out


@pytest.mark.parametrize("periodic", [(True, True), (True, False), (False, False)])
def test_overlaps_match_brute_force(rng, periodic):
    box = Box((-3.0, 2.0), (17.0, 12.0), periodic)
    n = 150
    rad = rng.choice([0.43, 0.29], n)
    pos = np.column_stack([rng.uniform(-3 + 0.5, 17 - 0.5, n), rng.uniform(2 + 0.5, 12 - 0.5, n)])
    pairs, ov = overlaps(pos, rad, box)
    expected = brute_force(pos, rad, box)
    assert len(expected) > 10
    assert [tuple(p) for p in pairs] == sorted(expected)
    np.testing.assert_allclose(ov, [expected[k] for k in sorted(expected)], rtol=0, atol=1e-12)
    assert max_overlap(pos, rad, box) == pytest.approx(max(expected.values()), abs=1e-12)


def test_overlap_across_the_periodic_boundary_is_found_and_exact():
    box = Box.square(100.0)
    pos = np.array([[0.5, 50.0], [99.0, 50.0], [50.0, 50.0]])
    rad = np.array([1.0, 0.75, 1.0])
    # centre distance across the boundary 1.5, radii sum 1.75
    assert max_overlap(pos, rad, box) == pytest.approx(0.25, abs=1e-13)
    assert max_overlap(pos, rad, Box.square(100.0, periodic=False)) == 0.0


def test_touching_is_not_overlapping_and_positions_outside_the_box_are_folded():
    box = Box.square(10.0)
    pos = np.array([[1.0, 1.0], [3.0, 1.0], [21.0, -9.0 + 5.0]])
    rad = np.array([1.0, 1.0, 0.5])
    pairs, ov = overlaps(pos, rad, box)
    assert pairs.shape == (0, 2) and ov.shape == (0,)
    assert max_overlap(pos + 10.0, rad, box) == 0.0


def test_area_fraction():
    box = Box.square(10.0)
    assert area_fraction([1.0, 2.0], box) == pytest.approx(np.pi * 5.0 / 100.0, rel=1e-15)


def test_bad_arrays_are_refused():
    with pytest.raises(InputError, match=r"expected positions \(N, 2\) and radii \(N,\)"):
        overlaps(np.zeros((3, 3)), np.ones(3), Box.square(1.0))
    with pytest.raises(InputError, match="radii finite and > 0"):
        overlaps(np.zeros((2, 2)), np.array([1.0, 0.0]), Box.square(1.0))
