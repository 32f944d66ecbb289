"""The compiled strip of the 2D tessellation (`granopack._regular.strip_cells`, `sorted_pairs`)
against its NumPy path (`_strip_cells_numpy`, `_sorted_pairs`: the fallback of an install
without the extension) fed the same CGAL triangulation: bitwise the same numbers. And what that
canonical arithmetic buys: results bitwise independent of the number of workers, and
`cell_bounds` equal to the bounds of the cell polygons (stats' region rule's construction)."""
import numpy as np
import pytest

import granopack.tessellation as tessellation
from granopack import Box, laguerre
from granopack.synthetic import bidisperse_disks

pytestmark = pytest.mark.skipif(tessellation.BACKEND != "cgal", reason="needs the compiled extension")


def packing(n, phi, periodic, relax, tilt=None):
    """Bidisperse disks (inside the walls when an axis is bounded) in a box periodic per axis
    as given, triclinic with tilt xy when `tilt` is given."""
    pos, rad, box = bidisperse_disks(n, phi, seed=5, periodic=all(np.atleast_1d(periodic)), relax_iterations=relax)
    box = Box(box.lo, box.hi, periodic, tilt=None if tilt is None else (tilt,))
    return box.wrap(pos), rad, box


def strip_inputs(pos, rad, box, margin):
    """The arrays `laguerre` hands one strip holding every disk."""
    n = pos.shape[0]
    img_pos, img_src, img_mirrored = tessellation._images(pos, box, margin)
    xy = np.concatenate((pos, img_pos))
    src = np.concatenate((np.arange(n), img_src))
    mirrored = np.concatenate((np.zeros(n, bool), img_mirrored))
    low, high = tessellation._bounds(box)
    lo, hi = tuple(low - margin), tuple(high + margin)
    return xy, (rad * rad)[src], src, mirrored, np.arange(xy.shape[0]), n, lo, hi, float(rad.max())


@pytest.mark.parametrize("periodic, phi, relax, tilt", [
    (True, 0.74, 20, None), (False, 0.74, 20, None), ((True, False), 0.8, 0, None), (True, 0.85, 0, 3.0),
])
def test_compiled_strip_is_bitwise_the_numpy_strip(periodic, phi, relax, tilt):
    pos, rad, box = packing(2000, phi, periodic, relax, tilt)
    spacing = np.sqrt(box.area / len(rad))
    args = strip_inputs(pos, rad, box, 4 * spacing + 2 * rad.max())
    compiled = tessellation._compiled.strip_cells(*args, 1e-9 * spacing)
    numpy = tessellation._strip_cells_numpy(*args, 1e-9 * spacing)
    (areas, (i, j, length), centres, corners), (areas_, (i_, j_, length_), centres_, corners_) = compiled, numpy
    assert areas.tobytes() == areas_.tobytes()
    assert abs(areas.sum() / box.area - 1) < 1e-12
    np.testing.assert_array_equal(i, i_)
    np.testing.assert_array_equal(j, j_)
    assert length.tobytes() == length_.tobytes()
    assert centres.tobytes() == centres_.tobytes()
    by_cell = lambda c: c[np.lexsort((c[:, 0], c[:, 1]))]  # noqa: E731 (each cell's run may come in another order)
    np.testing.assert_array_equal(by_cell(corners), by_cell(corners_))
    if relax == 0:
        assert (areas == 0).any()  # empty cells: the case is the one it claims to be


def test_both_strips_refuse_a_margin_too_small():
    pos, rad, box = bidisperse_disks(500, 0.74, seed=1)
    args = strip_inputs(pos, rad, box, 0.0)  # no images: the hull's faces reach outside
    assert tessellation._compiled.strip_cells(*args, 0.0) is None
    assert tessellation._strip_cells_numpy(*args, 0.0) is None


def test_sorted_pairs_compiled_and_numpy_agree_with_repeats(rng):
    n = 50
    i = rng.integers(0, n - 1, 3000).astype(np.int32)
    j = (i + 1 + rng.integers(0, n - 1 - i)).astype(np.int32)  # i < j, many repeated pairs
    length = rng.random(3000)
    parts = [(i[:1000], j[:1000], length[:1000]), (i[1000:], j[1000:], length[1000:])]
    pairs, total = tessellation._compiled.sorted_pairs(parts, n)
    pairs_, total_ = tessellation._sorted_pairs(parts, n)
    np.testing.assert_array_equal(pairs, pairs_)
    assert pairs.dtype == np.int64 and total.tobytes() == total_.tobytes()
    assert len(pairs) < 3000 and np.all(np.diff(pairs[:, 0] * n + pairs[:, 1]) > 0)
    np.testing.assert_allclose(total.sum(), length.sum(), rtol=1e-12)


def test_a_tessellation_of_1e5_disks_is_bitwise_the_same_with_1_2_and_4_workers(monkeypatch):
    pos, rad, box = bidisperse_disks(100_000, 0.8, seed=3, relax_iterations=2)
    runs = [laguerre(pos, rad, box, workers=w) for w in (1, 2, 4)]
    monkeypatch.setattr(tessellation, "STRIP_MAX", 7_000)  # 15 strips on 2 threads
    runs.append(laguerre(pos, rad, box, workers=2))
    assert runs[0].empty.any()  # overlapping: hidden cells too
    for other in runs[1:]:
        for name in ("areas", "pairs", "edge_lengths", "gaps", "empty"):
            a, b = getattr(runs[0], name), getattr(other, name)
            assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), name


@pytest.mark.parametrize("periodic, tilt", [(True, None), (False, None), ((False, True), None), (True, -2.5)])
def test_cell_bounds_are_the_bounds_of_the_cell_polygons(periodic, tilt):
    pos, rad, box = packing(1500, 0.82, periodic, 0, tilt)
    t = laguerre(pos, rad, box, workers=2)
    low, high = t.cell_bounds()
    low_, high_ = _polygon_bounds(t)
    assert low.shape == high.shape == (len(rad), 2) and low.dtype == np.float64
    np.testing.assert_array_equal(low, low_)
    np.testing.assert_array_equal(high, high_)
    assert np.isnan(low[t.empty]).all() and not np.isnan(low[~t.empty]).any()
    assert np.all(high[~t.empty] > low[~t.empty]) and t.empty.any()


def _polygon_bounds(t):
    """(N, 2) lowest and highest corner of each cell polygon (NaN for empty cells), one by one."""
    low, high = np.full((t.n_cells, 2), np.nan), np.full((t.n_cells, 2), np.nan)
    for i, poly in enumerate(t.polygons()):
        if len(poly):
            low[i], high[i] = poly.min(axis=0), poly.max(axis=0)
    return low, high


@pytest.mark.parametrize("phi, relax", [(0.3, 0), (0.8, 20)])
def test_a_first_margin_too_small_is_grown_and_gives_bitwise_the_same_cells(monkeypatch, phi, relax):
    pos, rad, box = bidisperse_disks(20_000, phi, seed=4, relax_iterations=relax)
    monkeypatch.setattr(tessellation, "STRIP_MAX", 3_000)  # 8 strips on 2 threads
    default = laguerre(pos, rad, box, workers=2)
    strips = []  # per strip call: refused or not
    strip_cells = tessellation._strip_cells
    monkeypatch.setattr(tessellation, "MARGIN_SPACINGS", 0.25)
    monkeypatch.setattr(tessellation, "MARGIN_RADII", 0.0)
    monkeypatch.setattr(tessellation, "_strip_cells", lambda *args: _record(strips, strip_cells(*args)))
    grown = laguerre(pos, rad, box, workers=2)
    assert sum(strips) > 0 and len(strips) > 8  # some strips were refused and redone
    for name in ("areas", "pairs", "edge_lengths", "gaps", "empty"):
        a, b = getattr(default, name), getattr(grown, name)
        assert a.tobytes() == b.tobytes(), name
    assert abs(grown.areas.sum() / box.area - 1) < 1e-13


def _record(refused, cells):
    """`cells` of a strip, its refusal (None: the margin did not suffice) appended to `refused`."""
    refused.append(cells is None)
    return cells
