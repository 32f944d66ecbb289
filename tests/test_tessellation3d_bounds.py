"""`Tessellation3D.cell_bounds()` against an independent construction of the cell corners (every
triple of a cell's planes solved by Cramer's rule: stats.py's region rule before it used the
tessellation's bounds, copied here as the oracle) and exact lattices; and the results of the 3D
`laguerre` bit for bit the same whatever the number of slabs (`workers`), and the slabs cut
across the longest axis with as many spheres in each."""
import itertools

import numpy as np
import pytest

from granopack import Box, laguerre, tessellation3d
from granopack.synthetic import jittered_spheres
from granopack.tessellation3d import Tessellation3D
from test_tessellation3d import fcc, lattice


def corners_by_plane_triples(tess, positions, radii):
    """(N, 3) lowest and highest corner coordinates of each cell (NaN for empty cells), from the
    planes alone: the power planes of its face neighbours, n·(x − p_i) <= h_ij with
    h_ij = (d² + r_i² − r_j²) / (2d), and the walls of the bounded axes; a corner is a point where
    three planes meet and none is crossed. (stats._cell_extents' 3D branch as it was.)"""
    n, dim = positions.shape
    low, high = np.full((n, dim), np.nan), np.full((n, dim), np.nan)
    box = tess.box
    i, j = tess.pairs[:, 0], tess.pairs[:, 1]
    d = box.minimum_image(positions[j] - positions[i])
    dist = np.linalg.norm(d, axis=1)
    h = (dist * dist + radii[i] ** 2 - radii[j] ** 2) / (2.0 * dist)
    owner = np.concatenate((i, j))
    normal = np.concatenate((d, -d)) / np.concatenate((dist, dist))[:, None]
    offset = np.concatenate((h, dist - h))
    for axis in np.flatnonzero(~np.asarray(box.periodic)):
        e = np.zeros((n, 3))
        e[:, axis] = 1.0
        cells = np.arange(n)
        owner = np.concatenate((owner, cells, cells))
        normal = np.concatenate((normal, e, -e))
        offset = np.concatenate((offset, box.hi[axis] - positions[:, axis], positions[:, axis] - box.lo[axis]))
    order = np.argsort(owner, kind="stable")
    owner, normal, offset = owner[order], normal[order], offset[order]
    count = np.bincount(owner, minlength=n)
    start = np.cumsum(count) - count
    scale = float(np.max(box.lengths))
    for k in np.unique(count[(count >= 4) & ~tess.empty]):
        cells = np.flatnonzero((count == k) & ~tess.empty)
        triples = np.array(list(itertools.combinations(range(k), 3)), np.int64)
        batch = max(1, 1_000_000 // (len(triples) * k))
        for b0 in range(0, cells.size, batch):
            c = cells[b0:b0 + batch]
            rows = start[c][:, None] + np.arange(k)[None, :]
            nrm, off = normal[rows], offset[rows]
            n1, n2, n3 = (nrm[:, triples[:, m]] for m in range(3))
            b1, b2, b3 = (off[:, triples[:, m], None] for m in range(3))
            c23, c31, c12 = np.cross(n2, n3), np.cross(n3, n1), np.cross(n1, n2)
            det = np.einsum("gtd,gtd->gt", n1, c23)
            regular = np.abs(det) > 1e-10
            with np.errstate(invalid="ignore", divide="ignore"):
                x = (b1 * c23 + b2 * c31 + b3 * c12) / det[..., None]
            slack = np.einsum("gkd,gtd->gtk", nrm, x) - off[:, None, :]
            corner = regular & np.all(slack <= 1e-9 * scale, axis=2)
            lo_x = np.where(corner[..., None], x, np.inf).min(axis=1)
            hi_x = np.where(corner[..., None], x, -np.inf).max(axis=1)
            low[c], high[c] = positions[c] + lo_x, positions[c] + hi_x
    return low, high


@pytest.mark.parametrize("periodic", [(True, True, True), (False, False, False), (True, False, True),
                                      (False, True, False)])
def test_cell_bounds_match_the_corners_of_plane_triples(periodic, rng):
    n = 300
    box = Box((0.0, -1.0, 0.5), (4.0, 2.0, 3.5), periodic)
    pos = np.asarray(box.lo) + box.lengths * (0.01 + 0.98 * rng.random((n, 3)))
    rad = np.where(rng.random(n) < 0.5, 0.05 + 0.1 * rng.random(n), 0.3 + 0.2 * rng.random(n))
    t = laguerre(pos, rad, box)
    assert t.empty.any()
    low, high = t.cell_bounds()
    assert low.shape == high.shape == (n, 3) and low.dtype == np.float64
    ref_low, ref_high = corners_by_plane_triples(t, box.wrap(pos), rad)
    np.testing.assert_array_equal(np.isnan(low), np.isnan(ref_low))
    assert np.all(np.isnan(low[t.empty])) and np.all(np.isnan(high[t.empty]))
    assert not np.isnan(low[~t.empty]).any()
    spacing = (box.volume / n) ** (1 / 3)
    np.testing.assert_allclose(low, ref_low, rtol=0, atol=1e-9 * spacing)
    np.testing.assert_allclose(high, ref_high, rtol=0, atol=1e-9 * spacing)
    # on a bounded axis every cell lies within the walls; on a periodic one some cross the box
    for axis in range(3):
        if not periodic[axis]:
            assert np.nanmin(low[:, axis]) >= box.lo[axis] - 1e-12 and np.nanmax(high[:, axis]) <= box.hi[axis] + 1e-12
        else:
            assert np.nanmin(low[:, axis]) < box.lo[axis] and np.nanmax(high[:, axis]) > box.hi[axis]


def test_cell_bounds_in_a_triclinic_box_match_the_corners_of_plane_triples(rng):
    box = Box((0, 0, 0), (3.0, 2.5, 2.0), True, tilt=(1.2, -0.9, 1.1))
    n = 200
    pos = box.from_fractional(rng.random((n, 3)))
    rad = rng.choice([0.1, 0.3], n)
    t = laguerre(pos, rad, box)
    low, high = t.cell_bounds()
    ref_low, ref_high = corners_by_plane_triples(t, box.wrap(pos), rad)
    spacing = (box.volume / n) ** (1 / 3)
    np.testing.assert_allclose(low, ref_low, rtol=0, atol=1e-9 * spacing)
    np.testing.assert_allclose(high, ref_high, rtol=0, atol=1e-9 * spacing)


def test_cell_bounds_of_exact_lattices():
    # FCC of cube side a: rhombic dodecahedra, corners (±a/2, 0, 0) ... around each centre
    a = 1.1
    pos, rad, box = fcc(3, a)
    low, high = laguerre(pos, rad, box).cell_bounds()
    np.testing.assert_allclose(low, pos - a / 2, rtol=0, atol=1e-13)
    np.testing.assert_allclose(high, pos + a / 2, rtol=0, atol=1e-13)
    # simple cubic in a box with walls: unit cubes
    pos, _ = lattice([(0.5, 0.5, 0.5)], (4, 3, 2), (1.0, 1.0, 1.0))
    walls = Box((0, 0, 0), (4, 3, 2), (False, True, False))
    low, high = laguerre(pos, np.full(len(pos), 0.3), walls).cell_bounds()
    np.testing.assert_allclose(low, pos - 0.5, rtol=0, atol=1e-13)
    np.testing.assert_allclose(high, pos + 0.5, rtol=0, atol=1e-13)


def test_cell_bounds_are_read_only():
    pos, rad, box = fcc(2)
    low, high = laguerre(pos, rad, box).cell_bounds()
    for a in (low, high):
        with pytest.raises(ValueError, match="read-only"):
            a[0, 0] = 0.0


def same_bits(a, b):
    for name in ("volumes", "pairs", "face_areas", "gaps", "empty"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name, strict=True)
    for x, y in zip(a.cell_bounds(), b.cell_bounds()):
        np.testing.assert_array_equal(x, y, strict=True)


def clustered(rng, n=20_000):
    """Overlapping spheres crowded towards the floor of a box long in z, bounded in z only."""
    box = Box((0, 0, 0), (14.0, 12.0, 40.0), (True, True, False))
    pos = box.lengths * rng.random((n, 3))
    pos[:, 2] = 40.0 * (1e-4 + (1 - 2e-4) * rng.random(n) ** 3)
    return pos, rng.choice([0.3, 0.45], n), box


@pytest.mark.parametrize("case", ["periodic", "walls", "triclinic", "lattice", "tiny", "clustered"])
def test_results_are_bitwise_independent_of_workers(case, rng):
    if case == "periodic":  # a jittered lattice of bidisperse spheres, the benchmark's input
        pos, rad, box = jittered_spheres(28, seed=5)
    elif case == "walls":  # overlapping spheres, many empty cells
        n = 20_000
        box = Box((0, 0, 0), (30.0, 25.0, 27.0), (False, True, False))
        pos = np.asarray(box.lo) + box.lengths * (1e-3 + (1 - 2e-3) * rng.random((n, 3)))
        rad = rng.choice([0.4, 1.6], n)
    elif case == "triclinic":
        n = 20_000
        box = Box((0, 0, 0), (28.0, 27.0, 26.0), True, tilt=(9.0, -13.0, 6.5))
        pos = box.from_fractional(rng.random((n, 3)))
        rad = rng.choice([0.5, 0.75], n)
    elif case == "lattice":  # cospherical FCC: degenerate tetrahedra everywhere
        pos, rad, box = fcc(14)
    elif case == "clustered":  # slabs across z, of equal counts, not of equal widths
        pos, rad, box = clustered(rng)
    else:  # two cells of a box this small share faces through several periodic images
        pos, rad, box = fcc(2)
        pos = pos + 0.02 * rng.random(pos.shape)
    one = laguerre(pos, rad, box, workers=1)
    assert abs(one.volumes.sum() / box.volume - 1) < 1e-12
    for workers in (2, 4):
        same_bits(laguerre(pos, rad, box, workers=workers), one)


def test_slabs_cut_the_longest_axis_with_as_many_spheres_in_each(monkeypatch, rng):
    """Each slab's call of the kernel (the real one, counted on the way) holds a quarter of the
    spheres, and its region is cut in z, the longest axis, not in x or y."""
    pos, rad, box = clustered(rng)
    monkeypatch.setattr(tessellation3d, "SLAB_MAX", len(rad) // 4)  # four slabs, on either backend
    calls = []
    kernel = tessellation3d.regular_cells_3

    def counted(xyz, weights, n_primary, normals, lo, hi, *rest):
        calls.append((n_primary, lo.copy(), hi.copy()))
        return kernel(xyz, weights, n_primary, normals, lo, hi, *rest)

    monkeypatch.setattr(tessellation3d, "regular_cells_3", counted)
    t = laguerre(pos, rad, box, workers=4)
    first = calls[:4]  # the first round: every slab once (a slab whose margin was short comes again)
    assert sorted(n_primary for n_primary, _, _ in first) == [5000] * 4
    lows, highs = np.array([lo for _, lo, _ in first]), np.array([hi for _, _, hi in first])
    assert np.ptp(lows[:, :2], axis=0).max() == 0 and np.ptp(highs[:, :2], axis=0).max() == 0
    assert np.unique(lows[:, 2]).size == 4 and np.unique(highs[:, 2]).size == 4
    assert np.sort(highs[:, 2])[0] < 10.0  # equal counts: the crowded floor's slabs are thin
    assert abs(t.volumes.sum() / box.volume - 1) < 1e-12


def test_a_tessellation_built_by_hand_has_no_bounds():
    pos, rad, box = fcc(2)
    t = laguerre(pos, rad, box)
    bare = Tessellation3D(volumes=t.volumes, pairs=t.pairs, face_areas=t.face_areas, gaps=t.gaps, empty=t.empty,
                          box=box)
    with pytest.raises(ValueError, match=r"built without its cells' corners"):
        bare.cell_bounds()


def test_more_slabs_than_spheres_cut_each_sphere_into_one_slab(monkeypatch):
    """Eight workers, five spheres crowded to one side in x: every sphere is the primary of one
    kernel call (slab) only, and the result is that of one worker."""
    box = Box((0, 0, 0), (3.0, 3.0, 3.0), True)
    pos = np.array([[0.1, 0.5, 2.5], [0.2, 2.0, 1.0], [0.3, 1.2, 0.4], [0.4, 2.6, 2.2], [2.9, 1.5, 1.5]])
    rad = np.array([0.3, 0.2, 0.3, 0.2, 0.3])
    one = laguerre(pos, rad, box, workers=1)
    assert abs(one.volumes.sum() / box.volume - 1) < 1e-12
    primaries = []
    kernel = tessellation3d.regular_cells_3

    def counted(xyz, weights, n_primary, *rest):
        cells = kernel(xyz, weights, n_primary, *rest)
        primaries.append(n_primary if cells is not None else 0)  # a retried slab counts once
        return cells

    monkeypatch.setattr(tessellation3d, "regular_cells_3", counted)
    same_bits(laguerre(pos, rad, box, workers=8), one)
    assert sum(primaries) == len(pos)
