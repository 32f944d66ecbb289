"""3D Laguerre (radical Voronoi, power) tessellation of spheres.

The power distance of a point x to sphere i is ``|x - p_i|² - r_i²``; cell i is the set of
points closer to sphere i than to any other in that distance. Its dual is the regular (weighted
Delaunay) triangulation with weights ``r_i²``, computed with exact predicates by CGAL's
``Regular_triangulation_3`` (`granopack._regular3`), which also builds the faces: the face of
cells i and j is the polygon of the power centres of the tetrahedra around the edge (i, j).

Periodic axes are handled with periodic images, bounded axes with mirror images (the mirror of
a sphere across a wall makes the wall the bisector plane, so the walls clip the cells), as in
2D (`granopack.tessellation`, whose images this module uses). A triclinic (sheared, periodic)
box is handled in the coordinates of its face normals (`_frame`), where it is an orthogonal
box: its images are the lattice translations H k that land within the margin of its faces, and
the margin, the slabs and the self-check below are measured from those faces.

The image margin is not guessed: every tetrahedron around an original sphere is checked against
the points that were left out (its orthogonal sphere must not reach beyond the imaged region,
and no original may lie on the hull of the imaged set), and the margin is grown by half until
the check passes, for the slabs (below) that failed it only. It starts at one mean spacing +
the largest radius, which passes at once for packings (jittered lattices, and spheres of
radius up to 0.6 spacing); an ideal gas of spheres, with its larger holes, needs about 3
spacings and three or four rounds. The result is therefore the exact power diagram of the
infinite periodic/mirrored system, up to float64 rounding of the power centres, and the same
bit for bit however the box is cut into slabs (`granopack._regular3` sums in fixed point).

Cell volumes come from the faces alone, ``V_i = ⅓ Σ_j A_ij h_ij`` with ``h_ij`` the signed
distance from centre i to the power plane of i and j, which holds whether or not the centre
lies inside its own cell. Hidden spheres (empty cells) are not vertices of the triangulation:
their volume is 0, and the volumes still sum to the box volume.

Above :data:`PARALLEL_MIN` spheres the box is cut into slabs across its longest axis (in the
coordinates of the face normals of a triclinic box, `_frame`; one per thread, and at most
:data:`SLAB_MAX` spheres each, which bounds the memory), as many spheres in each (the cuts are
quantiles of the centres), triangulated in threads (CGAL releases the GIL), each with the
points within the margin around it; the same check makes each slab's cells exact, so the
result does not depend on the cut.
"""
from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from ._checks import disks, readonly
# The compiled CGAL kernel (granopack/_regular3.cpp) if it was built (setup.py: CGAL headers found),
# else its NumPy twin on SciPy's qhull (granopack/_cells3d_numpy.py: same call, same result, slower).
try:
    from ._regular3 import regular_cells_3
    BACKEND = "cgal"
except ImportError:  # installed without CGAL
    from ._cells3d_numpy import regular_cells_3
    BACKEND = "qhull"
from .box import Box
from .errors import InputError
from .tessellation import _gaps, _images, _refuse_twins

__all__ = ["BACKEND", "FACE_TOL", "Tessellation3D", "laguerre"]

#: Default minimum face area, relative to the squared mean spacing (box volume / N)^(2/3), for
#: two cells to count as neighbours. Cospherical centres (FCC, BCC, simple cubic lattices) give
#: faces of area ~1e-16 × spacing² that are artefacts of splitting a degenerate polyhedron.
FACE_TOL = 1e-9

#: Below this many spheres one thread is faster than cutting the box into slabs.
PARALLEL_MIN = 20_000

#: At most this many spheres per slab: a slab's triangulation takes ~1 KB per sphere while it
#: is built, so at 10^6 spheres four slabs, two at a time, hold half the memory of two slabs.
SLAB_MAX = 250_000


@dataclass(frozen=True, eq=False)
class Tessellation3D:
    """The Laguerre cells of N spheres: read-only results of :func:`laguerre`.

    Attributes
    ----------
    volumes : (N,) float64
        Cell volumes, in length unit cubed; 0 for empty cells. They sum to the box volume.
    pairs : (M, 2) int64
        Every two cells sharing a face larger than the face tolerance, ``i < j``, sorted.
    face_areas : (M,) float64
        Area of the shared face of each pair, in length unit squared (summed if two cells share
        several faces through different periodic images, which happens only in very small boxes).
    gaps : (M,) float64
        Surface-to-surface distance of each pair: minimum-image centre distance − r_i − r_j
        (negative for overlapping spheres).
    empty : (N,) bool
        Spheres whose power cell is empty (hidden by overlapping larger neighbours).
    box : Box
        The 3D box the cells tile.
    """

    volumes: np.ndarray
    pairs: np.ndarray
    face_areas: np.ndarray
    gaps: np.ndarray
    empty: np.ndarray
    box: Box
    # (N, 6) lowest x y z, highest x y z of each cell; None in a Tessellation3D built by hand
    _bounds: np.ndarray | None = field(default=None, repr=False)

    def cell_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The lowest and highest corner coordinates of each cell, per axis.

        Cells are unwrapped around their sphere's centre (folded into the box), as in
        :meth:`granopack.tessellation.Tessellation.polygons`: a cell of a sphere near a periodic
        boundary extends past it (below ``box.lo`` or above ``box.hi``) instead of being cut
        in two. The corners are the power centres of the tetrahedra around the sphere, so
        every corner counts, also those of faces below the face tolerance.

        Returns
        -------
        low, high : (N, 3) float64
            Per cell and axis, the smallest and largest corner coordinate (length unit); NaN
            rows for empty cells. Read-only.

        Raises
        ------
        ValueError
            For a Tessellation3D built by hand (not by :func:`laguerre`): it has no corners.
        """
        if self._bounds is None:
            raise ValueError("this Tessellation3D was built without its cells' corners (by hand, not by laguerre); "
                             "cell_bounds() needs the result of granopack.laguerre")
        return self._bounds[:, :3], self._bounds[:, 3:]

    @property
    def n_cells(self) -> int:
        """Number of spheres N."""
        return int(self.volumes.shape[0])

    @property
    def neighbour_counts(self) -> np.ndarray:
        """(N,) int64 number of neighbours (cells sharing a face) of each cell."""
        return np.bincount(self.pairs.ravel(), minlength=self.n_cells)

    @property
    def dim(self) -> int:
        """Number of dimensions: 3."""
        return 3


def laguerre(
    positions, radii, box: Box, *, face_tol: float = FACE_TOL, workers: int | None = None
) -> Tessellation3D:
    """The Laguerre (radical Voronoi) tessellation of spheres in a 3D box.

    Parameters
    ----------
    positions : (N, 3) array_like of float
        Sphere centres. On periodic axes any value is wrapped into the box; on bounded axes
        every centre must lie strictly inside ``(lo, hi)``.
    radii : (N,) array_like of float
        Sphere radii, > 0, same length unit as the positions.
    box : Box
        A 3D box, periodic or bounded on each axis, or triclinic (periodic on every axis; the
        positions are wrapped into its parallelepiped).
    face_tol : float, optional
        Minimum face area for two cells to be neighbours, relative to the squared mean spacing
        ``(box.volume / N)^(2/3)``.
    workers : int, optional
        Threads, each triangulating one slab of the box at a time (with the spheres
        within the image margin around it; at least one slab per thread and at most
        :data:`SLAB_MAX` spheres per slab). Default: 1 below :data:`PARALLEL_MIN` spheres, else
        one per usable core, at most 8. The result does not depend on it, bit for bit.

    Returns
    -------
    Tessellation3D

    Raises
    ------
    InputError
        (a ValueError) for a box that is not 3D, wrong shapes, non-finite values, non-positive
        radii, centres on or outside a wall, or two spheres with the same centre and radius.
    """
    if isinstance(box, Box) and box.dim != 3:
        raise InputError(f"box must be a 3D box for spheres, got a {box.dim}D box", key="box")
    pos, rad = disks(positions, radii, box)
    pos = box.wrap(pos)
    if not (isinstance(face_tol, (int, float)) and math.isfinite(face_tol) and face_tol >= 0):
        raise InputError(f"face_tol must be a finite number >= 0, got {face_tol!r}", key="face_tol")
    n = pos.shape[0]
    if workers is None:
        workers = 1 if n < PARALLEL_MIN else min(8, len(os.sched_getaffinity(0)))
    if not (isinstance(workers, int) and 1 <= workers <= 64):
        raise InputError(f"workers must be an integer in [1, 64], got {workers!r}", key="workers")
    spacing = (box.volume / n) ** (1.0 / 3.0)
    r_max = float(rad.max())
    min_area = face_tol * spacing**2
    margin = spacing + r_max  # enough for packings (the check below proves it); a gas of spheres needs ~3 spacings
    normals, frame, t = _frame(box, pos)
    extent = float(np.linalg.norm(box.matrix, axis=0).sum())  # >= any sphere-to-own-corner distance
    limit = 4.0 * float(box.lengths.max() + np.abs(box.tilt).sum()) + 8.0 * r_max + 4.0 * spacing
    # qhull's floating-point triangulation of near-degenerate input (mirror images at walls) may
    # differ between slabs, CGAL's exact one never: the fallback cuts by N alone, not by workers
    n_slabs = min(max(workers if BACKEND == "cgal" else 1, math.ceil(n / SLAB_MAX)), n)  # no empty slab
    axis = int(np.argmax(frame.lengths))  # across the longest axis: the fewest spheres in the slab margins
    ranks = n * np.arange(1, n_slabs) // n_slabs  # as many spheres in each slab, cut halfway between two
    below, above = np.partition(t[:, axis], np.concatenate((ranks - 1, ranks)))[[ranks - 1, ranks]]
    cuts = 0.5 * (below + above)
    slabs = list(zip(np.concatenate(([-np.inf], cuts)), np.concatenate((cuts, [np.inf]))))
    parts: list = [None] * n_slabs
    while True:
        todo = [k for k, part in enumerate(parts) if part is None]  # a slab's exact cells stay
        img_t, img_src, mirrored = _images(t, frame, margin)
        t_all = np.concatenate((t, img_t))
        xyz = t_all if frame is box else np.concatenate((pos, _lattice_images(box, pos, t, img_t, img_src, frame)))
        src = np.concatenate((np.arange(n), img_src))
        w = (rad * rad)[src]
        region = (np.asarray(frame.lo) - margin, np.asarray(frame.hi) + margin)
        jobs = [(xyz, t_all[:, axis], axis, w, src, mirrored, n, slabs[k], normals, region, margin, r_max, extent,
                 min_area, (pos, rad, box)) for k in todo]
        if workers == 1 or len(jobs) == 1:
            done = [_slab_cells(*job) for job in jobs]
        else:
            with ThreadPoolExecutor(min(workers, len(jobs))) as pool:
                done = list(pool.map(lambda job: _slab_cells(*job), jobs))
        for k, part in zip(todo, done):
            parts[k] = part
        if all(part is not None for part in parts):
            break
        if margin > limit:  # pragma: no cover - the margin always suffices well before this
            raise RuntimeError(f"Laguerre tessellation did not close with an image margin of {margin}")
        margin *= 1.5
    del xyz, t_all, w
    volumes = np.zeros(n)
    present = np.zeros(n, bool)
    bounds = np.empty((n, 6))
    for primary, part_volumes, part_present, part_bounds, _ in parts:
        volumes[primary] = part_volumes
        present[primary] = part_present
        bounds[primary] = part_bounds
    pairs, face_areas, gaps = _merge_faces([(part[0], part[4]) for part in parts], n)
    del parts
    _refuse_twins(pos, rad, ~present)
    return Tessellation3D(
        volumes=readonly(volumes),
        pairs=readonly(pairs),
        face_areas=readonly(face_areas),
        gaps=readonly(gaps),
        empty=readonly(~present),
        box=box,
        _bounds=readonly(bounds),
    )


def _frame(box: Box, pos: np.ndarray) -> tuple[np.ndarray, Box, np.ndarray]:
    """The box in the coordinates of its face normals: (normals (3, 3), frame, t (N, 3)).

    The rows n_k of `normals` are the unit normals of the box's faces (the axes for an
    orthogonal box; for a triclinic one the rows of H⁻¹ normalised), and ``t = pos @ normals.T``
    (length unit) are the positions' distances along them. In these coordinates the
    parallelepiped is the orthogonal `frame` box ``t_lo <= t < t_lo + D``, D_k the distance
    between the two faces of normal n_k, and a lattice translation shifts each t_k by a multiple
    of D_k: the periodic images, the image margin (a distance from the faces), the slabs (cut
    along t_0) and the self-check (distances to the region's faces) are those of an orthogonal
    box. For an orthogonal box the frame is the box itself and t the positions.
    """
    if not box.triclinic:
        return np.eye(3), box, pos
    inverse = np.linalg.inv(box.matrix)
    norms = np.linalg.norm(inverse, axis=1)
    normals = inverse / norms[:, None]
    t_lo = normals @ np.asarray(box.lo)
    frame = Box(tuple(t_lo), tuple(t_lo + 1.0 / norms), True)
    return normals, frame, pos @ normals.T


def _lattice_images(box: Box, pos: np.ndarray, t: np.ndarray, img_t: np.ndarray, img_src: np.ndarray,
                    frame: Box) -> np.ndarray:
    """(K, 3) positions of the periodic images that `_images` built in the frame of a triclinic
    box (`_frame`): each source sphere translated by the lattice vector H k, with k the integer
    shift of its frame coordinates in units of the frame's lengths."""
    shifts = np.rint((img_t - t[img_src]) / frame.lengths)
    return pos[img_src] + shifts @ box.matrix.T


def _slab_cells(xyz, x, axis, w, src, mirrored, n, slab, normals, region, margin, r_max, extent, min_area, spheres):
    """Cells of the originals (index < n) whose frame coordinate `x` = t[:, axis] (`_frame`:
    the coordinate itself in an orthogonal box) lies in `slab` = [x0, x1).

    The slab is triangulated with every other point (originals and images) within `margin` of
    it; `region` (lo, hi) bounds the points in the frame coordinates, `extent` sets the
    fixed-point grid of the sums (the same for every slab: the results do not depend on the
    cut). Returns None if the margin was too small, else (primary, volumes, present, bounds,
    faces) with `primary` the original indices, `bounds` (P, 6) the cells' lowest and highest
    corners, and `faces` = (keys, areas, gaps, starts) sorted by key: the faces between two
    spheres ``i < j`` (key ``i·n + j``) larger than `min_area`, each once over all slabs, from
    the slab of its smaller sphere i (a face to another slab's sphere or to a periodic image is
    kept from its lower-indexed sphere; faces to mirror images are walls, not neighbours),
    where each primary's faces begin (`starts`, (P,)), and their gaps (`_gaps` of `spheres` = the
    wrapped positions, the radii and the box). Sorting and gaps are done here, in the slab's
    thread (NumPy's sort and arithmetic release the GIL), not after all slabs.
    """
    x0, x1 = slab
    primary = np.flatnonzero((x[:n] >= x0) & (x[:n] < x1))
    near = (x >= x0 - margin) & (x < x1 + margin)
    near[primary] = False
    local = np.concatenate((primary, np.flatnonzero(near)))
    lo, hi = (np.array(corner, dtype=np.float64) for corner in region)
    # across the slab axis the region reaches the nearest points left out (each at least the
    # margin away), so the self-check measures the depth to a point, not to the margin's face
    below, above = x[x < x0 - margin], x[x >= x1 + margin]
    lo[axis], hi[axis] = (below.max() if below.size else lo[axis]), (above.min() if above.size else hi[axis])
    if primary.size == 0:  # two cuts at one coordinate (many centres sharing it)
        no_faces = (np.empty(0, np.int64), np.empty(0), np.empty(0), np.empty(0, np.int64))
        return primary, np.empty(0), np.empty(0, bool), np.empty((0, 6)), no_faces
    cells = regular_cells_3(xyz[local], w[local], primary.size, normals, lo, hi, r_max, extent)
    if cells is None:
        return None
    volumes, edges, areas, present, bounds = cells
    i, v = primary[edges[:, 0]], local[edges[:, 1]]
    j, j_here = src[v], edges[:, 1] < primary.size  # j_here: j itself, in this slab (emitted once)
    to_mirror = v >= n
    to_mirror[to_mirror] = mirrored[v[to_mirror] - n]
    keep = (areas > min_area) & ~to_mirror & (i != j) & (j_here | (i < j))
    i, j = i[keep], j[keep]  # i < j: the kernel lists a pair of primaries smaller first, and primary ascends
    keys = i * n + j
    order = np.argsort(keys)
    i, j, keys = i[order], j[order], keys[order]
    starts = np.searchsorted(keys, primary * n)  # where each primary's block of faces begins
    return primary, volumes, present, bounds, (keys, areas[keep][order], _gaps(*spheres, i, j), starts)


def _merge_faces(parts: list, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The slabs' faces as sorted (M, 2) pairs, their face areas and gaps; the areas of a pair
    that shares several faces through different periodic images (only in boxes a few spacings
    wide) are summed.

    `parts` holds each slab's (primary, faces) with faces = (keys ``i·n + j``, areas, gaps,
    starts) sorted by key (`_slab_cells`). A face is emitted by the slab of its smaller sphere
    i, so each sphere's block of keys lies whole in one slab's run: the merged order puts the
    block of sphere i after the blocks of all spheres < i, a scatter of the runs, not a sort
    (the same order a stable sort of the concatenated runs gives)."""
    if len(parts) == 1:
        keys, areas, gaps, _ = parts[0][1]
    else:
        count = np.zeros(n, np.int64)
        for primary, (keys, _, _, starts) in parts:
            count[primary] = np.diff(starts, append=keys.size)
        offset = np.cumsum(count) - count  # where each sphere's block starts in the merged order
        total = int(offset[-1] + count[-1])
        keys, areas, gaps = np.empty(total, np.int64), np.empty(total), np.empty(total)
        for primary, (run_keys, run_areas, run_gaps, starts) in parts:
            at = np.repeat(offset[primary] - starts, count[primary]) + np.arange(run_keys.size)
            keys[at], areas[at], gaps[at] = run_keys, run_areas, run_gaps
        del count, offset, at
    repeated = keys[1:] == keys[:-1]
    if repeated.any():
        order = np.lexsort((areas, keys))  # each pair's faces summed in one order, whatever the slabs
        keys, areas, gaps = keys[order], areas[order], gaps[order]
        starts = np.flatnonzero(np.concatenate(([True], ~repeated)))
        keys, areas, gaps = keys[starts], np.add.reduceat(areas, starts), gaps[starts]
    pairs = np.empty((keys.size, 2), np.int64)
    np.divmod(keys, n, out=(pairs[:, 0], pairs[:, 1]))
    return pairs, areas, gaps
