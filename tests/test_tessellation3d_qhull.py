"""The 3D tessellation without the compiled extension: qhull's 4D lower hull and the NumPy twin of
`granopack._regular3.regular_cells_3` (granopack/_cells3d_numpy.py).

The oracles of the compiled backend (tests/test_tessellation3d*.py: FCC, HCP, BCC, rock salt,
simple cubic with walls, sheared lattices, volume sums, LAMMPS' voronoi/atom, cell bounds) are
collected here again and run on the fallback, the costly ones once and smaller: one
brute-force power sampling case (walls on one axis, two workers) and the workers' bitwise
independence on the small box and on 3000 spheres between walls (the fallback cuts by N alone,
not by the workers: the slab test below splits a box for real). The rest follows from the fallback giving CGAL's cells on random
overlapping spheres (periodic, walls, mixed, triclinic), checked below, and its triangulation is
checked where qhull is weakest (flat pieces of cospherical groups).
Without the compiled extension the original files run on the fallback in full (tests/test_install_fallback.py
does that in a fresh install): this module is then skipped.
"""
import warnings

import numpy as np
import pytest

import test_tessellation3d
import test_tessellation3d_bounds
import test_tessellation3d_triclinic
from granopack import Box, laguerre, tessellation3d
from granopack import _cells3d_numpy as numpy_cells
from granopack import _triangulation_qhull as qhull
from granopack.synthetic import jittered_spheres

pytestmark = pytest.mark.skipif(tessellation3d.BACKEND != "cgal", reason="compares the fallback with the compiled backend")

COMPILED = tessellation3d.regular_cells_3

# the compiled backend's oracles, collected in this module (and so run under `fallback` below),
# but not the kernels' contract test (it calls each kernel itself: its own module runs both) nor
# the large cases, which run once here in the tests after this loop
_ONCE = {"test_regular_cells_3_keeps_its_contract", "test_overlapping_spheres_against_brute_force_sampling",
         "test_random_spheres_in_a_sheared_box_against_brute_force", "test_results_are_bitwise_independent_of_workers"}
for _module in (test_tessellation3d, test_tessellation3d_bounds, test_tessellation3d_triclinic):
    globals().update({name: getattr(_module, name) for name in dir(_module) if name.startswith("test_")
                      and name not in _ONCE})


def test_overlapping_spheres_against_brute_force_sampling(rng):
    """One case of the brute-force oracle: walls and a periodic axis, two workers. Triclinic boxes
    on the fallback: the sheared lattices and the comparison with CGAL's cells below."""
    test_tessellation3d.test_overlapping_spheres_against_brute_force_sampling((True, False, True), 2, rng)


@pytest.fixture(autouse=True)
def fallback(monkeypatch):
    """This process's 3D tessellation on the fallback (its once-per-process notice silenced)."""
    monkeypatch.setattr(tessellation3d, "regular_cells_3", numpy_cells.regular_cells_3)
    monkeypatch.setattr(tessellation3d, "BACKEND", "qhull")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", qhull.BackendNotice)
        yield


def compiled(*args, **kwargs):
    """The same call on CGAL's kernel."""
    tessellation3d.regular_cells_3, tessellation3d.BACKEND = COMPILED, "cgal"
    try:
        return laguerre(*args, **kwargs)
    finally:
        tessellation3d.regular_cells_3, tessellation3d.BACKEND = numpy_cells.regular_cells_3, "qhull"


def test_the_fallback_is_in_use():
    assert tessellation3d.regular_cells_3 is numpy_cells.regular_cells_3
    assert COMPILED is not numpy_cells.regular_cells_3 and COMPILED.__module__ == "granopack._regular3"


def overlapping(rng, n, box):
    """Small spheres among heavily overlapping large ones (many empty cells)."""
    pos = box.from_fractional(rng.random((n, 3))) if box.triclinic else \
        np.asarray(box.lo) + box.lengths * (1e-3 + (1 - 2e-3) * rng.random((n, 3)))
    return pos, rng.choice([0.3, 1.2], n) * (0.8 + 0.4 * rng.random(n))


def test_results_are_bitwise_independent_of_workers(rng):
    """The small box whose cells share faces through several images, and overlapping spheres
    between walls (mirror images: near-degenerate input to qhull), where a cut by the workers
    changes bits (the fallback cuts by N alone; its slabs: test_the_fallback_splits_slabs_bit_for_bit)."""
    test_tessellation3d_bounds.test_results_are_bitwise_independent_of_workers("tiny", rng)
    box = Box((0, 0, 0), (12.0, 11.0, 10.0), (False, True, False))
    pos, rad = overlapping(rng, 3000, box)
    one = laguerre(pos, rad, box, workers=1)
    for workers in (2, 4):
        test_tessellation3d_bounds.same_bits(laguerre(pos, rad, box, workers=workers), one)


@pytest.mark.parametrize("periodic", [(True, True, True), (False, False, False), (True, False, True), "triclinic"])
def test_the_fallback_gives_cgals_cells_on_random_overlapping_spheres(periodic, rng):
    if periodic == "triclinic":
        box = Box((0, 0, 0), (12.0, 11.0, 10.0), True, tilt=(3.0, -4.0, 2.5))
    else:
        box = Box((0, 0, 0), (12.0, 11.0, 10.0), periodic)
    pos, rad = overlapping(rng, 3000, box)
    ref, got = compiled(pos, rad, box), laguerre(pos, rad, box)
    assert ref.empty.sum() > 100
    np.testing.assert_array_equal(got.empty, ref.empty)
    np.testing.assert_array_equal(got.pairs, ref.pairs)
    scale = box.volume / len(rad)
    np.testing.assert_allclose(got.volumes, ref.volumes, rtol=1e-10, atol=1e-10 * scale)
    np.testing.assert_allclose(got.face_areas, ref.face_areas, rtol=1e-10, atol=1e-10 * scale ** (2 / 3))
    np.testing.assert_allclose(got.gaps, ref.gaps, rtol=0, atol=0)
    for x, y in zip(got.cell_bounds(), ref.cell_bounds()):
        np.testing.assert_allclose(x, y, rtol=1e-10, atol=1e-10 * scale ** (1 / 3))
    assert abs(got.volumes.sum() / box.volume - 1) < 1e-12


def test_the_fallback_gives_cgals_cells_on_a_jittered_packing():
    pos, rad, box = jittered_spheres(12, seed=3)
    ref, got = compiled(pos, rad, box, workers=2), laguerre(pos, rad, box, workers=2)
    np.testing.assert_array_equal(got.pairs, ref.pairs)
    np.testing.assert_allclose(got.volumes, ref.volumes, rtol=1e-12)
    np.testing.assert_allclose(got.face_areas, ref.face_areas, rtol=1e-10, atol=1e-12)


def simple_cubic(m):
    g = np.stack(np.meshgrid(*[np.arange(m, dtype=float)] * 3, indexing="ij"), -1).reshape(-1, 3)
    return g, np.full(len(g), 0.09)


def test_cospherical_groups_give_flat_pieces_oriented_with_closed_rings():
    """A simple cubic lattice: qhull cones each cube (8 cospherical points) from a corner, which
    leaves flat pieces; all of them get their neighbours' orientation, and every ring of
    tetrahedra around an edge closes: following CGAL's next-around-edge from a tetrahedron and
    back (the reversed edge) returns to it."""
    xyz, w = simple_cubic(6)
    inner = np.all((xyz > 0) & (xyz < 5), axis=1)
    order = np.argsort(~inner, kind="stable")  # the inner points are the primaries
    xyz, w = xyz[order], w[order]
    tets, neighbours, facet, flat = qhull.regular_tetrahedra(xyz, w, int(inner.sum()))
    assert flat.any() and (~flat).any()
    d = xyz[tets[:, 1:]] - xyz[tets[:, :1]]
    det = np.einsum("ij,ij->i", d[:, 0], np.cross(d[:, 1], d[:, 2]))
    assert np.all(det[~flat] > 0)
    # every piece's centre is its cube's centre, a half-integer point, the same bits for the cube's pieces
    rank = np.empty(len(w), np.int64)
    rank[np.lexsort(xyz.T[::-1])] = np.arange(len(w))
    centres = numpy_cells._power_centres(xyz, w, tets, facet, rank)
    np.testing.assert_allclose(centres, np.floor(centres) + 0.5, rtol=0, atol=1e-14)
    assert len(np.unique(facet[flat])) < flat.sum() + (~flat).sum()
    for f in np.unique(facet[flat]):
        assert len(np.unique(centres[facet == f], axis=0)) == 1
    nxt = numpy_cells.NEXT_AROUND_EDGE
    for i in range(4):
        for j in range(4):
            if i == j:
                continue
            c = np.flatnonzero(neighbours[:, nxt[i, j]] >= 0)
            n = neighbours[c, nxt[i, j]]
            u, v = tets[c, i], tets[c, j]
            iu = np.argmax(tets[n] == u[:, None], axis=1)
            jv = np.argmax(tets[n] == v[:, None], axis=1)
            assert np.all(tets[n, iu] == u) and np.all(tets[n, jv] == v)  # the next one holds the edge
            back = neighbours[n, nxt[jv, iu]]
            np.testing.assert_array_equal(back, c)


def test_a_primary_on_the_hull_means_the_margin_was_too_small(rng):
    """Without images the spheres on the outside of the cloud have unbounded cells: None, as the
    compiled kernel answers (tessellation3d then grows the margin)."""
    xyz = rng.random((60, 3))
    w = np.full(60, 0.01)
    args = (np.eye(3), np.full(3, -1.0), np.full(3, 2.0), 0.1, 4.0)
    assert numpy_cells.regular_cells_3(xyz, w, 60, *args) is None
    assert COMPILED(xyz, w, 60, *args) is None
    flat = np.column_stack((rng.random((10, 2)), np.zeros(10)))  # a plane: no 3D triangulation
    assert numpy_cells.regular_cells_3(flat, np.zeros(10), 10, *args) is None


def test_the_fallback_splits_slabs_bit_for_bit(monkeypatch):
    """Above SLAB_MAX spheres the box is cut into slabs; every sum is in fixed point and every
    centre comes from its corners in lexicographic order, so on input in general position the
    fallback's cells do not depend on the cut (nor on the order of qhull's tetrahedra). The cut
    depends on N alone, not on the workers (near-degenerate input, such as mirror images at
    walls, may be triangulated differently in another slab by qhull)."""
    pos, rad, box = jittered_spheres(24, seed=8)
    one = laguerre(pos, rad, box, workers=1)
    monkeypatch.setattr(tessellation3d, "SLAB_MAX", len(rad) // 3)
    test_tessellation3d_bounds.same_bits(laguerre(pos, rad, box, workers=2), one)


def test_the_notice_is_said_once_per_process(monkeypatch):
    monkeypatch.setattr(qhull, "_noticed", False)
    pos, rad, box = test_tessellation3d.fcc(2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        laguerre(pos, rad, box)
        laguerre(pos, rad, box)
    notices = [w for w in caught if issubclass(w.category, qhull.BackendNotice)]
    assert len(notices) == 1 and "qhull" in str(notices[0].message)


def test_the_numpy_kernel_gives_cgal_cells(rng):
    """`_cells3d_numpy.regular_cells_3` on the contract test's input (random overlapping spheres
    with their periodic images): CGAL's volumes, areas and bounds to 1e-10, its empty cells."""
    xyz, w, n, args = test_tessellation3d.kernel_input(rng)
    volumes, edges, areas, present, bounds = numpy_cells.regular_cells_3(xyz, w, n, *args)
    ref = COMPILED(xyz, w, n, *args)
    np.testing.assert_allclose(volumes, ref[0], rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(present, ref[3])
    np.testing.assert_allclose(bounds, ref[4], rtol=1e-10, atol=1e-12)
    mine = dict(zip(map(tuple, edges.tolist()), areas))
    theirs = dict(zip(map(tuple, ref[1].tolist()), ref[2]))
    big = [k for k, a in theirs.items() if a > 1e-9]
    np.testing.assert_allclose([mine[k] for k in big], [theirs[k] for k in big], rtol=1e-10, atol=1e-14)
