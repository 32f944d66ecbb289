"""2D Laguerre (radical Voronoi, power) tessellation of disks.

The power distance of a point x to disk i is ``|x - p_i|² - r_i²``; cell i is the set of points
closer to disk i than to any other in that distance. Its dual is the regular (weighted
Delaunay) triangulation with weights ``r_i²``, computed exactly by CGAL (`granopack._regular`).

Periodic axes are handled with periodic images, bounded axes with mirror images (the mirror of
a disk across a wall makes the wall the bisector, so the walls clip the cells). A triclinic
(sheared) box, periodic on both axes, is tiled by its lattice: the images are ``p + i a + j b``
with its edge vectors a = (Lx, 0), b = (xy, Ly), taken over the axis-aligned bounding box of
the parallelogram plus the margin, so the strips and the margin check below work on that
rectangle exactly as for an orthogonal box. The image
margin is not guessed: after triangulating, every triangle around an original disk is checked
against the points that were left out (its power circle must not reach beyond the imaged
region), and the margin is doubled until the check passes. The result is therefore the exact
power diagram of the infinite periodic/mirrored system, up to float64 rounding of the vertex
coordinates.

Cell areas come from the edges alone, ``A_i = ½ Σ_j ℓ_ij h_ij`` with ``h_ij`` the signed
distance from centre i to the power line of i and j, which holds whether or not the centre
lies inside its own cell.

The box is cut into vertical strips of equal width (as many per worker thread, at most
:data:`STRIP_MAX` disks each on average, which bounds the memory), each triangulated with the points
within the margin around it. A strip runs in compiled code when the extension is built
(``granopack._regular.strip_cells``: triangulation, power centres, margin check, areas, cell
corners and neighbour pairs in one call without the GIL), else in NumPy on qhull's
triangulation (:func:`_strip_cells_numpy`, the same operations in the same order: the oracle of
the compiled strip in tests/test_tessellation_compiled.py, bitwise). Every number is computed
from the points in a canonical order (see :func:`_cells`), so the result is bitwise the same
whatever the number of workers or strips. The strips' pairs are merged
(``granopack._regular.sorted_pairs``) and an orthogonal box's gaps computed
(``granopack._regular.gaps``; :func:`_gaps` in NumPy, the path of a triclinic box) in as many
threads, each pair's numbers depending on the pair alone.
"""
from __future__ import annotations

import itertools
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ._checks import disks, readonly
from .box import Box
from .errors import InputError

if TYPE_CHECKING:
    from .tessellation3d import Tessellation3D

__all__ = ["BACKEND", "Tessellation", "laguerre"]

# The backend: CGAL's exact regular triangulation when the package was built with it, and with
# it the compiled strip (`_compiled.strip_cells`: triangulation, cells and pairs in one call);
# else the qhull fallback (granopack/_triangulation_qhull.py: same call, same result, ~3x slower)
# feeding the NumPy strip (`_strip_cells_numpy`), which is also the oracle of the compiled one.
try:
    from . import _regular as _compiled
    from ._regular import regular_triangulation
    BACKEND = "cgal"
except ImportError:
    _compiled = None
    from ._triangulation_qhull import regular_triangulation
    BACKEND = "qhull"

#: Default minimum edge length, relative to the mean particle spacing sqrt(box area / N), for
#: two cells to count as neighbours. Cocircular centres (a square lattice) give edges of
#: length ~1e-16 × the box size that are artefacts, not contacts between cells.
EDGE_TOL = 1e-9

#: Below this many disks one thread is faster than splitting the box.
PARALLEL_MIN = 100_000

#: At most this many disks per strip (triangulated at once): bounds the memory of a call at
#: about ``workers`` triangulations of this size (CGAL's ~250 bytes per point) plus the result.
STRIP_MAX = 150_000

#: The first image margin: this many mean spacings plus this many largest radii (the margin
#: self-check doubles it where it does not suffice). A face passes the check when its power
#: circle, grown by r_max, stays inside the imaged region: 4 spacings + 1 r_max was never redone
#: on packings or on a random gas of 10^4 to 10^6 disks (docs/performance.md); 2 r_max gave 14 %
#: more images (2 169 against 1 905 for the benchmark's 10^4 disks) for nothing.
MARGIN_SPACINGS, MARGIN_RADII = 4.0, 1.0

#: Gaps are computed this many pairs at a time ((M, 2) temporaries are large).
_GAP_CHUNK = 1 << 18


@dataclass(frozen=True, eq=False)
class Tessellation:
    """The Laguerre cells of N disks: read-only results of :func:`laguerre`.

    Attributes
    ----------
    areas : (N,) float64
        Cell areas, in length unit squared; 0 for empty cells. They sum to the box area.
    pairs : (M, 2) int64
        Every two cells sharing an edge longer than the edge tolerance, ``i < j``, sorted.
    edge_lengths : (M,) float64
        Length of the shared edge of each pair (summed if two cells share several edges
        through different periodic images, which happens only in very small boxes).
    gaps : (M,) float64
        Edge-to-edge distance of each pair: minimum-image centre distance − r_i − r_j
        (negative for overlapping disks).
    empty : (N,) bool
        Disks whose power cell is empty (hidden by overlapping larger neighbours).
    box : Box
        The box the cells tile.
    """

    areas: np.ndarray
    pairs: np.ndarray
    edge_lengths: np.ndarray
    gaps: np.ndarray
    empty: np.ndarray
    box: Box
    # per strip: (T, 2) power centres of its faces, (K, 2) its cells' corners as (row of those
    # centres, original index), grouped by original index (a cell's corners are one run)
    _strips: tuple[tuple[np.ndarray, np.ndarray], ...] = field(repr=False)

    @property
    def volumes(self) -> np.ndarray:
        """(N,) float64 the cell areas: a 2D cell's "volume" V_i in the paper's words, so code
        for both dimensions reads ``tess.volumes``."""
        return self.areas

    @property
    def dim(self) -> int:
        """Number of dimensions: 2."""
        return 2

    @property
    def n_cells(self) -> int:
        """Number of disks N."""
        return int(self.areas.shape[0])

    @property
    def neighbour_counts(self) -> np.ndarray:
        """(N,) int64 number of neighbours of each cell."""
        return np.bincount(self.pairs.ravel(), minlength=self.n_cells)

    def polygons(self) -> list[np.ndarray]:
        """The cell polygons, for plotting.

        Cells are unwrapped across the periodic box: each polygon is whole, around its disk's
        centre (folded into the box), so a cell of a disk near a periodic boundary extends past
        it (corners below ``box.lo`` or above ``box.hi``) instead of being cut in two; its area
        is the cell's area. To draw the box alone, clip the polygons to it or draw their
        periodic images shifted by ± the box lengths as well (folding single corners would tear
        a cell apart).

        Returns
        -------
        list of N arrays of shape (k_i, 2)
            Counter-clockwise vertices of each cell (length unit), unwrapped as above; empty
            cells give a (0, 2) array.
        """
        points = np.concatenate([centres[corners[:, 0]] for centres, corners in self._strips])
        owners = np.concatenate([corners[:, 1] for _, corners in self._strips])
        counts = np.bincount(owners, minlength=self.n_cells)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.column_stack(
                [np.bincount(owners, points[:, a], minlength=self.n_cells) / counts for a in range(2)]
            )
        rel = points - mean[owners]
        order = np.lexsort((np.arctan2(rel[:, 1], rel[:, 0]), owners))
        return np.split(points[order], np.cumsum(counts)[:-1])

    def cell_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The axis-aligned bounding box of each cell, unwrapped like :meth:`polygons`.

        Returns
        -------
        low, high : (N, 2) float64
            Lowest and highest corner coordinate of each cell per axis (length unit), the cell
            whole around its disk's centre folded into the box; NaN rows for empty cells.
        """
        low, high = np.full((self.n_cells, 2), np.nan), np.full((self.n_cells, 2), np.nan)
        for centres, corners in self._strips:
            if corners.shape[0] == 0:
                continue
            owners, points = corners[:, 1], centres[corners[:, 0]]
            starts = np.flatnonzero(np.concatenate(([True], owners[1:] != owners[:-1])))  # a cell's run
            low[owners[starts]] = np.minimum.reduceat(points, starts, axis=0)
            high[owners[starts]] = np.maximum.reduceat(points, starts, axis=0)
        return low, high


def laguerre(
    positions, radii, box: Box, *, edge_tol: float = EDGE_TOL, workers: int | None = None
) -> Tessellation | Tessellation3D:
    """The Laguerre (radical Voronoi) tessellation of disks in a box (of spheres in a 3D box).

    A 3D box is handed to :func:`granopack.tessellation3d.laguerre` (`edge_tol` then being its
    `face_tol`, the minimum face area relative to the squared mean spacing), which returns a
    :class:`~granopack.tessellation3d.Tessellation3D`; the rest of this docstring is the 2D case.

    Parameters
    ----------
    positions : (N, 2) array_like of float
        Disk centres. On periodic axes any value is wrapped into the box (into its
        parallelogram when triclinic); on bounded axes every centre must lie strictly inside
        ``(lo, hi)``.
    radii : (N,) array_like of float
        Disk radii, > 0, same length unit as the positions.
    box : Box
        Periodic or bounded on each axis, or triclinic (tilt xy, periodic on both axes).
    edge_tol : float, optional
        Minimum edge length for two cells to be neighbours, relative to the mean spacing
        ``sqrt(box.area / N)``.
    workers : int, optional
        Threads triangulating vertical strips of the box's bounding box (with the neighbouring
        disks around each; a multiple of `workers` strips of at most :data:`STRIP_MAX` disks
        on average); the pairs are merged and the gaps computed in as many threads.
        Default: 1 below 10^5 disks, else one per usable core, at most 8. The result does not
        depend on it, bitwise.

    Returns
    -------
    Tessellation

    Raises
    ------
    InputError
        (a ValueError) for wrong shapes, non-finite values, non-positive radii, centres on or
        outside a wall, or two disks with the same centre and radius.
    """
    if isinstance(box, Box) and box.dim == 3:
        from .tessellation3d import laguerre as laguerre_3d  # it builds on this module's images

        return laguerre_3d(positions, radii, box, face_tol=edge_tol, workers=workers)
    pos, rad = _validated(positions, radii, box)
    if not (isinstance(edge_tol, (int, float)) and math.isfinite(edge_tol) and edge_tol >= 0):
        raise InputError(f"edge_tol must be a finite number >= 0, got {edge_tol!r}")
    n = pos.shape[0]
    if workers is None:
        workers = 1 if n < PARALLEL_MIN else min(8, len(os.sched_getaffinity(0)))
    if not (isinstance(workers, int) and 1 <= workers <= 64):
        raise InputError(f"workers must be an integer in [1, 64], got {workers!r}")
    spacing = math.sqrt(box.area / n)
    min_length = edge_tol * spacing
    r_max = float(rad.max())
    margin = MARGIN_SPACINGS * spacing + MARGIN_RADII * r_max
    limit = 4.0 * float(box.lengths.max()) + 8.0 * r_max + 4.0 * spacing
    low, high = _bounds(box)
    n_strips = workers * math.ceil(n / (STRIP_MAX * workers))  # as many per thread, of equal size
    cuts = low[0] + (high[0] - low[0]) * np.arange(1, n_strips) / n_strips
    parts: list = [None] * n_strips
    while True:
        todo = [k for k, part in enumerate(parts) if part is None]  # a strip's exact cells stay
        img_pos, img_src, img_mirrored = _images(pos, box, margin)
        xy = np.concatenate((pos, img_pos))
        del img_pos
        src = np.concatenate((np.arange(n), img_src))
        mirrored = np.concatenate((np.zeros(n, bool), img_mirrored))
        del img_src, img_mirrored
        w = (rad * rad)[src]
        members = _StripMembers(xy[:, 0], n, cuts, margin)
        region = (low - margin, high + margin)
        jobs = [(xy, w, src, mirrored, members, k, region, margin, r_max, min_length) for k in todo]
        if workers == 1 or len(jobs) == 1:
            done = [_strip_cells(*job) for job in jobs]
        else:
            with ThreadPoolExecutor(min(workers, len(jobs))) as pool:
                done = list(pool.map(lambda job: _strip_cells(*job), jobs))
        for k, part in zip(todo, done):
            parts[k] = part
        del jobs, done, members
        if all(part is not None for part in parts):
            break
        if margin > limit:  # pragma: no cover - the margin always suffices well before this
            raise RuntimeError(f"Laguerre tessellation did not close with an image margin of {margin}")
        margin *= 2.0
    del xy, w, src, mirrored
    areas = np.zeros(n)
    empty = np.ones(n, bool)
    for primary, part_areas, _, _, corners in parts:
        areas[primary] = part_areas
        empty[corners[:, 1]] = False
    strips = tuple((readonly(centres), readonly(corners)) for *_, centres, corners in parts)
    pair_parts = [tuple(p[2]) for p in parts]
    del parts
    pairs, edge_lengths = _compiled.sorted_pairs(pair_parts, n, workers) if _compiled else _sorted_pairs(pair_parts, n)
    del pair_parts
    if _compiled and not box.triclinic:  # a triclinic box's nearest image: Box.minimum_image only
        periods = tuple(float(length) if periodic else 0.0 for length, periodic in zip(box.lengths, box.periodic))
        gaps = _compiled.gaps(pos, rad, pairs, periods, workers)
    else:
        gaps = _gaps(pos, rad, box, pairs[:, 0], pairs[:, 1])
    _refuse_twins(pos, rad, empty)
    return Tessellation(
        areas=readonly(areas),
        pairs=readonly(pairs),
        edge_lengths=readonly(edge_lengths),
        gaps=readonly(gaps),
        empty=readonly(empty),
        box=box,
        _strips=strips,
    )


def _validated(positions, radii, box: Box) -> tuple[np.ndarray, np.ndarray]:
    pos, rad = disks(positions, radii, box)
    pos = box.wrap(pos)
    return pos, rad


def _refuse_twins(pos: np.ndarray, rad: np.ndarray, empty: np.ndarray) -> None:
    """Raise if two disks (spheres) have the same centre and radius: their cells are undefined.

    Of two equal disks the triangulation keeps one vertex and hides the other, so only the empty
    cells need looking at: the disks sharing an x with one of them are compared whole.
    """
    if not empty.any():
        return
    candidates = np.flatnonzero(np.isin(pos[:, 0], pos[empty, 0]))
    key = np.column_stack((pos[candidates], rad[candidates]))
    order = np.lexsort(key.T[::-1])
    ranked = key[order]
    same = np.flatnonzero(np.all(ranked[1:] == ranked[:-1], axis=1))
    if same.size:
        i, j = sorted((int(candidates[order[same[0]]]), int(candidates[order[same[0] + 1]])))
        what = "disk" if pos.shape[1] == 2 else "sphere"
        raise InputError(
            f"particles {i} and {j} are the same {what} (centre {tuple(pos[i].tolist())}, radius {float(rad[i])!r}); "
            f"expected distinct {what}s",
            key="positions",
        )


def _axis_images(x: np.ndarray, lo: float, hi: float, periodic: bool, margin: float):
    """Per-axis image maps ``x -> sign * x + offset`` and which points land in the margin.

    Periodic axes translate by k·L; bounded axes use the reflection group of the two walls
    (x + 2kL and 2·lo − x + 2kL). Yields (sign, offset, mask), identity first.
    """
    length = hi - lo
    period = length if periodic else 2.0 * length
    k_max = int(math.ceil(margin / period)) + 1
    maps = [(1.0, k * period) for k in range(-k_max, k_max + 1)]
    if not periodic:
        maps += [(-1.0, 2.0 * lo + k * period) for k in range(-k_max, k_max + 1)]
    maps.sort(key=lambda m: (m != (1.0, 0.0)))
    for sign, offset in maps:
        y = sign * x + offset
        mask = (y >= lo - margin) & (y <= hi + margin)
        if mask.any():
            yield sign, offset, mask


def _bounds(box: Box) -> tuple[np.ndarray, np.ndarray]:
    """(d,) lowest and highest corner of the box's bounding box: the box itself when it is
    orthogonal, the axis-aligned box around the parallelogram (parallelepiped) when triclinic."""
    h = box.matrix
    off_diagonal = np.triu(h, 1)
    return (np.asarray(box.lo) + np.minimum(off_diagonal, 0.0).sum(axis=1),
            np.asarray(box.hi) + np.maximum(off_diagonal, 0.0).sum(axis=1))


def _lattice_images(pos: np.ndarray, box: Box, margin: float):
    """The periodic images ``p + H @ k`` (k integer, not 0) of a triclinic box's disks or spheres
    that lie within `margin` of its bounding box (:func:`_bounds`), as :func:`_images` returns.

    H is upper triangular, so the last component of k decides the last coordinate alone: k is
    chosen axis by axis from the last, each point's admissible range of k_a solved in closed
    form from its coordinate so far (no loop over candidate translations).
    """
    h = box.matrix
    low, high = _bounds(box)
    low, high = low - margin, high + margin
    idx = np.arange(pos.shape[0])
    at = pos.copy()  # coordinates of each candidate image, completed axis by axis
    moved = np.zeros(pos.shape[0], bool)
    for axis in reversed(range(box.dim)):
        length = h[axis, axis]
        first = np.ceil((low[axis] - at[:, axis]) / length).astype(np.int64)
        count = np.maximum(np.floor((high[axis] - at[:, axis]) / length).astype(np.int64) - first + 1, 0)
        rows = np.repeat(np.arange(idx.size), count)
        k = first[rows] + (np.arange(rows.size) - np.repeat(np.cumsum(count) - count, count))
        idx, moved = idx[rows], moved[rows] | (k != 0)
        at = at[rows] + k[:, None] * h[:, axis]
    return at[moved], idx[moved], np.zeros(int(moved.sum()), bool)


def _images(pos: np.ndarray, box: Box, margin: float):
    """Images of the disks or spheres within `margin` outside the box (outside its bounding box
    :func:`_bounds` when triclinic): positions (K, d), source index (K,), mirrored (K,)
    (reflected across a wall on some axis; never in a triclinic box, periodic on every axis)."""
    if box.triclinic:
        return _lattice_images(pos, box, margin)
    per_axis = [
        list(_axis_images(pos[:, a], box.lo[a], box.hi[a], box.periodic[a], margin)) for a in range(box.dim)
    ]
    chunks, sources, mirrored = [], [], []
    for maps in itertools.product(*per_axis):
        if all(sign == 1.0 and offset == 0.0 for sign, offset, _ in maps):
            continue  # the identity (first on every axis): the originals themselves
        idx = np.flatnonzero(np.logical_and.reduce([mask for *_, mask in maps]))
        if idx.size == 0:
            continue
        chunks.append(np.column_stack([sign * pos[idx, a] + offset for a, (sign, offset, _) in enumerate(maps)]))
        sources.append(idx)
        mirrored.append(np.full(idx.size, any(sign < 0 for sign, *_ in maps)))
    if not chunks:
        return np.empty((0, box.dim)), np.empty(0, np.int64), np.empty(0, bool)
    return np.concatenate(chunks), np.concatenate(sources), np.concatenate(mirrored)


class _StripMembers:
    """Which points each strip triangulates: the points (rows of x, the first n the originals)
    sorted once by the strip [cut_{k-1}, cut_k) their x lies in, so a strip's own disks and its
    neighbours within the margin are read from its own and the adjacent strips' runs only."""

    def __init__(self, x: np.ndarray, n: int, cuts: np.ndarray, margin: float) -> None:
        self.x, self.n, self.margin = x, n, margin
        self.edges = np.concatenate(([-np.inf], cuts, [np.inf]))
        strip = np.searchsorted(cuts, x, side="right").astype(np.int16 if cuts.size < 2**15 else np.int32)
        self.order = np.argsort(strip, kind="stable")  # by strip, rows ascending within (int16: a radix sort)
        self.starts = np.searchsorted(strip[self.order], np.arange(cuts.size + 2))

    def __call__(self, k: int) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
        """(primary, local, (x0, x1)): strip k's originals (ascending), the rows it triangulates
        (its originals first, then every other point with x in [x0 − margin, x1 + margin))."""
        x0, x1 = self.edges[k], self.edges[k + 1]
        own = self.order[self.starts[k] : self.starts[k + 1]]
        primary = own[own < self.n]
        first = int(np.searchsorted(self.edges, x0 - self.margin, side="right")) - 1
        last = int(np.searchsorted(self.edges, x1 + self.margin, side="left"))
        pieces = [primary]
        for j in range(max(first, 0), min(last, self.edges.size - 1)):
            rows = self.order[self.starts[j] : self.starts[j + 1]]
            if j == k:
                pieces.append(rows[rows >= self.n])
            else:
                x = self.x[rows]
                pieces.append(rows[(x >= x0 - self.margin) & (x < x1 + self.margin)])
        return primary, np.concatenate(pieces), (x0, x1)


def _strip_cells(xy, w, src, mirrored, members, k, region, margin, r_max, min_length):
    """Cells of the originals whose x lies in strip k = [x0, x1) of `members`.

    The strip is triangulated with every other point (originals and images: rows of `xy`, `w`,
    their original `src` and whether `mirrored`) within `margin` of it. Returns None if the
    margin was too small, else (primary, areas, (i, j, length), centres, corners): `primary` the
    original indices, the neighbour pairs i < j of its edges (:func:`_strip_pairs`), `corners`
    (K, 2) = (row of `centres`, original index), grouped by original index.
    """
    primary, local, (x0, x1) = members(k)
    if primary.size == 0:  # more strips than disks
        no = np.empty(0, np.int32)
        return primary, np.empty(0), (no, no, np.empty(0)), np.empty((0, 2)), np.empty((0, 2), np.int32)
    lo, hi = region
    lo = (max(lo[0], x0 - margin), lo[1])
    hi = (min(hi[0], x1 + margin), hi[1])
    strip_cells = _compiled.strip_cells if _compiled else _strip_cells_numpy
    cells = strip_cells(xy, w, src, mirrored, local, primary.size, lo, hi, r_max, min_length)
    return None if cells is None else (primary, *cells)


def _strip_cells_numpy(xy, w, src, mirrored, local, n_primary, lo, hi, r_max, min_length):
    """The NumPy path of one strip: ``granopack._regular.strip_cells`` operation for operation,
    on the triangulation `regular_triangulation` gives (qhull's in an install without the
    compiled extension; CGAL's in tests/test_tessellation_compiled.py, where the two must agree
    bitwise). Returns (areas, (i, j, length), centres, corners) or None."""
    xy, w, src, mirrored = xy[local], w[local], src[local], mirrored[local]
    faces, edges = regular_triangulation(xy, w, n_primary)
    cells = _cells(xy, w, faces, edges, n_primary, np.asarray(lo), np.asarray(hi), r_max)
    if cells is None:
        return None
    areas, (u, v, length), centres, corners = cells
    corners[:, 1] = src[corners[:, 1]]
    return areas, _strip_pairs(src, mirrored, u, v, length, n_primary, min_length), centres, corners


def _lower(xy, a, b):
    """Whether point a comes before point b in lexicographic (x, y) order (elementwise)."""
    return (xy[a, 0] < xy[b, 0]) | ((xy[a, 0] == xy[b, 0]) & (xy[a, 1] < xy[b, 1]))


def _cells(xy, w, faces, edges, n, lo, hi, r_max):
    """Areas, edges and cell corners of the first n points, or None if a face may be wrong.

    `faces` (F, 3) are the faces with a corner among the first n points, `edges` (E, 4) the
    edges with such an endpoint as (u, v, face, face), from `regular_triangulation`. Every
    point left out of `xy` lies outside the rectangle [lo, hi]. Every number is computed from
    the points in a canonical order (each face from its lexicographically lowest corner, each
    edge from its lower end, each area summed over the cell's neighbours in lexicographic
    order), so that it does not depend on the strip or the image margin that produced it.
    Returns (areas (n,), (u, v, length) (E,) with u the lower end, centres (F, 2), corners
    (K, 2) = (face, corner < n) grouped by corner in face order).
    """
    if faces.shape[0] == 0 or (edges[:, 2:] < 0).any():
        return None  # no triangulation, or a point lies on the hull of the set
    first = np.where(_lower(xy, faces[:, 1], faces[:, 0]) & ~_lower(xy, faces[:, 2], faces[:, 1]), 1,
                     np.where(_lower(xy, faces[:, 2], faces[:, 0]) & _lower(xy, faces[:, 2], faces[:, 1]), 2, 0))
    turned = np.take_along_axis(faces, (first[:, None] + np.arange(3)) % 3, axis=1)
    a = xy[turned[:, 0]]
    b = xy[turned[:, 1]] - a
    c = xy[turned[:, 2]] - a
    wa = w[turned[:, 0]]
    rb = 0.5 * ((b * b).sum(1) - w[turned[:, 1]] + wa)
    rc = 0.5 * ((c * c).sum(1) - w[turned[:, 2]] + wa)
    det = b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0]
    local = np.column_stack((rb * c[:, 1] - rc * b[:, 1], b[:, 0] * rc - c[:, 0] * rb)) / det[:, None]
    centres = a + local
    rho2 = (local * local).sum(1) - wa  # squared radius of the orthogonal (power) circle
    depth = np.minimum(centres - lo, hi - centres).min(axis=1)
    # A left-out point lies outside [lo, hi]: its power distance from the centre is at least
    # depth² − r_max², which must not undercut rho² (else that face may be wrong).
    scale = float(np.max(hi - lo)) ** 2
    safe = (depth > 0) & (depth * depth - r_max * r_max >= np.maximum(rho2, 0.0) * (1 + 1e-9) + 1e-14 * scale)
    if not safe.all():
        return None
    swap = _lower(xy, edges[:, 1], edges[:, 0])
    u, v = np.where(swap, edges[:, 1], edges[:, 0]), np.where(swap, edges[:, 0], edges[:, 1])
    seg = centres[edges[:, 2]] - centres[edges[:, 3]]
    length = np.sqrt(seg[:, 0] * seg[:, 0] + seg[:, 1] * seg[:, 1])
    d = xy[v] - xy[u]
    d2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
    dist = np.sqrt(d2)
    h_u = (d2 + w[u] - w[v]) / (2.0 * dist)  # signed distance u -> power line
    owner, other = np.concatenate((u, v)), np.concatenate((v, u))
    part = np.concatenate((0.5 * length * h_u, 0.5 * length * (dist - h_u)))
    mine = owner < n
    owner, other, part = owner[mine], other[mine], part[mine]
    order = np.lexsort((xy[other, 1], xy[other, 0], owner))
    areas = np.bincount(owner[order], part[order], minlength=n)
    corner_face, corner_k = np.nonzero(faces < n)
    corners = np.column_stack((corner_face, faces[corner_face, corner_k]))
    corners = corners[np.argsort(corners[:, 1], kind="stable")]
    return areas, (u, v, length), centres, corners


def _strip_pairs(src, mirrored, u, v, length, n_primary, min_length):
    """Neighbour pairs of a strip's edges, as (i, j, length) with i < j original indices (int32).

    `u`, `v` are the edges' ends (rows of the strip's points, of original `src`, `mirrored`
    across a wall or not), an end below `n_primary` being a disk of the strip itself (else an
    image or a disk of another strip). Edges no longer than `min_length` are not contacts; edges
    to mirror images are walls, not neighbours; an edge seen from both of its disks' strips
    (across a periodic boundary or a strip cut) is kept once, from the disk with the smaller
    index.
    """
    keep = (length > min_length) & ~(mirrored[u] | mirrored[v])
    u, v, length = u[keep], v[keep], length[keep]
    i, j = src[u], src[v]
    i_primary, j_primary = u < n_primary, v < n_primary
    own_end = np.where(i_primary, i, j)
    far_end = np.where(i_primary, j, i)
    keep = (i != j) & ((i_primary & j_primary) | (own_end < far_end))
    i, j = i[keep], j[keep]
    return np.minimum(i, j).astype(np.int32), np.maximum(i, j).astype(np.int32), length[keep]


def _gaps(pos: np.ndarray, rad: np.ndarray, box: Box, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(M,) edge-to-edge (3D: surface-to-surface) distance of the particles i and j (M,): the
    minimum-image centre distance minus both radii (length unit), in chunks of :data:`_GAP_CHUNK`
    pairs. The distance is √(Σ Δ²), summed axis by axis: in 2D bit for bit
    ``granopack._regular.gaps`` of an orthogonal box (this is its NumPy twin, and the path of a
    triclinic box)."""
    gaps = np.empty(i.size)
    for start in range(0, i.size, _GAP_CHUNK):
        a, b = i[start : start + _GAP_CHUNK], j[start : start + _GAP_CHUNK]
        delta = box.minimum_image(pos[b] - pos[a])
        gaps[start : start + a.size] = np.sqrt((delta * delta).sum(axis=1)) - rad[a] - rad[b]
    return gaps


def _sorted_pairs(parts, n):
    """(M, 2) int64 unique pairs (i < j), sorted, and (M,) their lengths, from a list of the
    strips' (i, j, length) (a repeated pair, two cells sharing several edges through different
    periodic images, summed in the order they come): ``granopack._regular.sorted_pairs`` in NumPy."""
    i, j, length = (np.concatenate([p[k] for p in parts]) for k in range(3))
    key = i.astype(np.int64) * n + j
    uniq, inverse = np.unique(key, return_inverse=True)
    total = np.bincount(inverse, length, minlength=uniq.size)
    return np.column_stack((uniq // n, uniq % n)), total
