"""Local statistics of packings: area fractions, gaps, neighbours, hexatic order; pooled over frames.

Per frame (:func:`measure` -> :class:`FrameStats`), from the Laguerre tessellation:

- φ_i = π r_i² / V_i, the local area fraction of each counted particle (V_i its cell area);
- the edge-to-edge gap s of every neighbour pair (minimum-image centre distance − r_i − r_j);
- n_i, the number of Laguerre neighbours, and ψ6_i = (1/n_i) Σ_j exp(6 i θ_ij), the hexatic
  order (the 2D analogue of the paper's Q6; θ_ij the angle of the bond i -> j).

Over frames (:func:`pool` / :func:`analyze` -> :class:`PooledStats`) the samples are pooled —
the paper's ensemble of configurations — and every statistic is taken over the pooled samples,
not as a mean of per-frame means. Variances are population variances (ddof = 0), as the paper's
σ² = ⟨(φ − φ̄)²⟩.

Plausibility: a packing whose global area fraction Φ = Σ π r² / box area exceeds 1, or with
more than 10 % of its cells empty, is refused by :func:`measure` unless ``allow_overlaps=True``:
such numbers come from radii typed as diameters or a wrong radius column far more often than
from a real packing. :func:`analyze` warns once (:class:`OverlapWarning`) if any φ_i > 1.

Which particles count: every particle whose cell is not empty (a disk hidden by overlapping
neighbours has no cell) and, with an analysis :class:`Region`, whose whole cell lies inside the
region (the paper keeps the inner 20% of its bounded packings). A neighbour pair counts when at
least one of its two particles counts; each pair is counted once.

Units: φ and ψ6 are dimensionless; gaps and radii are in the length unit of the input, and the
``*_rs`` statistics divide by r_S, the smallest radius of all particles of all frames pooled.
"""
from __future__ import annotations

import math
import os
import warnings
from collections import deque
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from functools import cached_property
from typing import Iterable, Iterator, Sequence

import numpy as np

from ._checks import choice, readonly
from .box import Box
from .contacts import area_fraction
from .errors import InputError
from .io import Packing, Provenance
from .tessellation import laguerre

__all__ = ["Region", "FrameStats", "FrameInfo", "PooledStats", "Histogram", "OverlapWarning", "measure", "pool",
           "analyze", "parse_region", "radius_distribution", "REGION_RULES", "Measured", "SUMMARY_KEYS", "MAX_EMPTY_FRACTION"]

#: The keys of :meth:`PooledStats.summary` (and of ``granopack analyze --json``), in table order.
SUMMARY_KEYS = ("phi_mean", "phi_var", "s_mean_rs", "s_std_rs", "n_mean", "n_particles", "n_empty", "n_frames")

#: A packing with more than this fraction of its cells empty is refused (unless ``allow_overlaps``).
MAX_EMPTY_FRACTION = 0.1


class OverlapWarning(UserWarning):
    """Some local area fractions φ_i exceed 1: disks overlap (told once per analysis, with the count)."""


@dataclass(frozen=True)
class Region:
    """An analysis region: which particles count, by one of the rules of :data:`REGION_RULES`.

    Use :meth:`inner` for a central part of each frame's box or :meth:`rectangle` for fixed
    bounds. Rule ``cells`` (the default) counts the particles whose whole Laguerre cell lies
    inside; rule ``centres`` those whose centre lies inside (the paper's "inner 20 %": about 40
    of its 186 disks).

    Attributes
    ----------
    inner_fraction : float or None
        Area fraction of the box kept: a rectangle centred in the box, of the box's aspect
        ratio, with sides ``sqrt(fraction)`` times the box's.
    lo, hi : (2,) tuple of float or None
        A fixed rectangle, in the length unit of the positions.
    rule : str
        A name in :data:`REGION_RULES`.
    """

    inner_fraction: float | None = None
    lo: tuple[float, float] | None = None
    hi: tuple[float, float] | None = None
    rule: str = "cells"

    @classmethod
    def inner(cls, fraction: float, rule: str = "cells") -> Region:
        """The central part of each frame's box holding `fraction` (0 < fraction <= 1) of its area."""
        if not (isinstance(fraction, (int, float)) and 0 < fraction <= 1):
            raise InputError(f"region inner fraction must be in (0, 1], got {fraction!r}")
        return cls(inner_fraction=float(fraction), rule=choice(rule, "region rule", REGION_RULES))

    @classmethod
    def rectangle(cls, lo, hi) -> Region:
        """A fixed rectangle ``[lo, hi]``, the same in every frame."""
        lo_, hi_ = Box(lo, hi).lo, Box(lo, hi).hi  # validated: finite, hi > lo
        return cls(lo=lo_, hi=hi_)

    def bounds(self, box: Box) -> tuple[np.ndarray, np.ndarray]:
        """(2,) lower and upper corners of the region for a frame in `box`."""
        if self.inner_fraction is not None:
            centre = 0.5 * (np.asarray(box.lo) + np.asarray(box.hi))
            half = 0.5 * box.lengths * math.sqrt(self.inner_fraction)
            return centre - half, centre + half
        return np.asarray(self.lo, float), np.asarray(self.hi, float)

    def __str__(self) -> str:
        if self.inner_fraction is not None:
            return f"{_REGION_WORDS[self.rule]}={self.inner_fraction:g}"
        return f"rectangle={self.lo},{self.hi}"


def parse_region(text: str) -> Region:
    """``'inner=0.2'`` -> ``Region.inner(0.2)`` (whole cells inside), ``'centres=0.2'`` ->
    ``Region.inner(0.2, rule="centres")`` (centres inside)."""
    kind, sep, value = text.partition("=")
    rules = {word: rule for rule, word in _REGION_WORDS.items()}
    if kind.strip() not in rules or not sep:
        raise InputError(f"region {text!r}; expected inner=FRACTION (whole cells inside) or centres=FRACTION "
                         "(centres inside), e.g. centres=0.2 (the paper's inner 20%)")
    try:
        fraction = float(value)
    except ValueError:
        raise InputError(f"region {text!r}; expected inner=FRACTION with a number in (0, 1]") from None
    if not (0 < fraction <= 1):
        raise InputError(f"region {text!r}: the fraction must be in (0, 1], got {fraction:g}")
    return Region.inner(fraction, rules[kind.strip()])


class _Moments:
    """φ̄, σ², s̄/r_S, std(s)/r_S, n̄ and ⟨|ψ6|⟩ of the samples ``phi``, ``gaps``,
    ``neighbours`` and ``psi6`` (NaN where there are none), gaps in units of ``r_small``."""

    @property
    def phi_mean(self) -> float:
        """φ̄, the mean local area fraction (NaN if no particle counts)."""
        return _mean(self.phi)

    @property
    def phi_var(self) -> float:
        """σ² = ⟨(φ − φ̄)²⟩, the population variance of φ (as the paper)."""
        return _var(self.phi)

    @property
    def s_mean_rs(self) -> float:
        """s̄ / r_S, the mean gap in units of the smallest radius."""
        return _mean(self.gaps) / self.r_small

    @property
    def s_std_rs(self) -> float:
        """std(s) / r_S (ddof = 0)."""
        return math.sqrt(_var(self.gaps)) / self.r_small

    @property
    def n_mean(self) -> float:
        """n̄, the mean neighbour count."""
        return _mean(self.neighbours)

    @property
    def psi6_local(self) -> float:
        """Mean of |ψ6_i| (1 on a triangular lattice)."""
        return _mean(np.abs(self.psi6))


@dataclass(frozen=True, eq=False)
class FrameStats(_Moments):
    """The local statistics of one frame (returned by :func:`measure`; arrays read-only).

    Attributes
    ----------
    phi : (K,) float64
        Local area fraction φ_i = π r_i² / V_i of each counted particle (dimensionless).
    ids, types : (K,) int64
        Their particle ids and species.
    radii : (K,) float64
        Their radii (length unit of the input).
    neighbours : (K,) int64
        Their number of Laguerre neighbours n_i.
    psi6 : (K,) complex128
        Their hexatic order ψ6_i (0 for a particle without neighbours).
    gaps : (M,) float64
        Edge-to-edge gap s of each counted neighbour pair (length unit; < 0 for overlaps).
    gap_ids, gap_types : (M, 2) int64
        Ids and species of the two particles of each pair (ids ascending within a row).
    n_atoms : int
        Particles in the frame (counted or not).
    n_empty : int
        Particles with an empty cell (hidden by overlapping neighbours), never counted.
    r_small : float
        Smallest radius in the frame (all particles).
    box : Box
    timestep : int or None
    source : Provenance
        The packing's provenance (``file``, ``frame``, ``length_unit``, ...).
    """

    phi: np.ndarray
    ids: np.ndarray
    types: np.ndarray
    radii: np.ndarray
    neighbours: np.ndarray
    psi6: np.ndarray
    gaps: np.ndarray
    gap_ids: np.ndarray
    gap_types: np.ndarray
    n_atoms: int
    n_empty: int
    r_small: float
    box: Box
    timestep: int | None = None
    source: Provenance = field(default_factory=Provenance)

    @property
    def n_counted(self) -> int:
        """Number of counted particles K."""
        return int(self.phi.size)

    @property
    def psi6_global(self) -> float:
        """|mean of ψ6_i|: long-range orientational order (about 1/sqrt(K) when disordered)."""
        return float(abs(self.psi6.mean())) if self.psi6.size else math.nan


def _mean(a) -> float:
    return float(np.mean(a)) if np.size(a) else math.nan


def _var(a) -> float:
    return float(np.var(a)) if np.size(a) else math.nan


def measure(packing: Packing, *, region: Region | None = None, allow_overlaps: bool = False) -> FrameStats:
    """Tessellate one packing and measure its local statistics.

    Parameters
    ----------
    packing : Packing
    region : Region, optional
        Count only particles whose whole cell lies inside; default: every particle with a
        non-empty cell.
    allow_overlaps : bool
        Measure a packing whose global area fraction exceeds 1 or with more than
        :data:`MAX_EMPTY_FRACTION` of its cells empty, instead of refusing it.

    Returns
    -------
    FrameStats

    Raises
    ------
    InputError
        If the packing cannot be tessellated (e.g. two identical disks), or is implausible
        (see `allow_overlaps`), naming its file and frame.
    """
    if not isinstance(packing, Packing):
        raise InputError(f"measure() takes a granopack.io.Packing, got {type(packing).__name__}")
    if region is not None and not isinstance(region, Region):
        raise InputError(f"region must be a granopack.stats.Region or None, got {region!r}")
    pos, rad, box = packing.positions, packing.radii, packing.box
    try:
        tess = laguerre(pos, rad, box)
    except InputError as exc:
        raise InputError(f"{packing.source.where()}{exc}", key=exc.key) from None
    n = packing.n_particles
    if not allow_overlaps:
        _refuse_implausible(packing, int(tess.empty.sum()))
    counted = ~tess.empty
    if region is not None:
        counted &= REGION_RULES[region.rule](tess, pos, region.bounds(box))
    pairs = tess.pairs
    nb = tess.neighbour_counts
    # hexatic order: exp(6iθ) is the same seen from either end of a bond (θ + π)
    d = box.minimum_image(pos[pairs[:, 1]] - pos[pairs[:, 0]])
    bond = np.exp(6j * np.arctan2(d[:, 1], d[:, 0]))
    ends = pairs.ravel()
    both = np.repeat(bond, 2)
    psi = np.bincount(ends, both.real, minlength=n) + 1j * np.bincount(ends, both.imag, minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        psi = np.where(nb > 0, psi / np.maximum(nb, 1), 0.0)
    keep = counted[pairs[:, 0]] | counted[pairs[:, 1]]
    kp = pairs[keep]
    idx = np.flatnonzero(counted)
    with np.errstate(divide="ignore"):
        phi = np.pi * rad[idx] ** 2 / tess.areas[idx]
    ids, types = packing.ids, packing.types
    return FrameStats(
        phi=readonly(phi),
        ids=readonly(ids[idx]),
        types=readonly(types[idx]),
        radii=readonly(rad[idx]),
        neighbours=readonly(nb[idx].astype(np.int64)),
        psi6=readonly(psi[idx].astype(np.complex128)),
        gaps=readonly(tess.gaps[keep]),
        gap_ids=readonly(np.sort(ids[kp], axis=1)),
        gap_types=readonly(_pair_types(ids, types, kp)),
        n_atoms=n,
        n_empty=int(tess.empty.sum()),
        r_small=float(rad.min()),
        box=box,
        timestep=packing.timestep,
        source=packing.source,
    )


def _refuse_implausible(packing: Packing, n_empty: int) -> None:
    """Refuse a global area fraction above 1 or too many empty cells: radii that cannot be these disks'."""
    phi = area_fraction(packing.radii, packing.box)
    if phi > 1.0:
        what = f"the global area fraction is {phi:.4g} > 1"
    elif n_empty > MAX_EMPTY_FRACTION * packing.n_particles:
        what = (f"{n_empty} of {packing.n_particles} cells are empty (more than {MAX_EMPTY_FRACTION:.0%}: "
                "disks hidden by overlapping neighbours)")
    else:
        return
    raise InputError(f"{packing.source.where()}{what}; radii typed as diameters, or the wrong radius column? "
                     "If the disks really overlap this much, give --allow-overlaps (allow_overlaps=True)",
                     key="allow_overlaps")


def radius_distribution(radii) -> tuple[np.ndarray, np.ndarray]:
    """The measured P(r): the distinct radii, largest first (as the paper's 43, 29), and how
    many samples have each.

    Parameters
    ----------
    radii : (K,) array_like of float
        One radius per counted particle (length unit), e.g. ``PooledStats.phi_radii``.

    Returns
    -------
    radii : (R,) float64
        Distinct radii, descending (length unit).
    counts : (R,) int64
        Number of samples of each.
    """
    values, counts = np.unique(np.asarray(radii, dtype=np.float64), return_counts=True)
    return values[::-1], counts[::-1]


@dataclass(frozen=True)
class Measured:
    """What the granocentric model takes from a measured packing: its gaps and its P(r).

    Attributes
    ----------
    gaps : (M,) float64
        Every counted edge-to-edge gap s (length unit).
    r_small : float
        r_S, the smallest radius (length unit).
    radii : (R,) float64
        Distinct radii of the counted particles, largest first (length unit).
    weights : (R,) int64
        How many counted particles have each radius.
    """

    gaps: np.ndarray
    r_small: float
    radii: np.ndarray
    weights: np.ndarray


def _pair_types(ids, types, kp) -> np.ndarray:
    """Types of each pair's particles, in the order of their ids (as gap_ids)."""
    a, b = kp[:, 0], kp[:, 1]
    swap = ids[a] > ids[b]
    first = np.where(swap, b, a)
    second = np.where(swap, a, b)
    return np.column_stack((types[first], types[second])).astype(np.int64)


def _centres_inside(tess, positions, bounds) -> np.ndarray:
    """(N,) whether each centre lies inside the rectangle."""
    lo, hi = bounds
    return np.all((positions >= lo) & (positions <= hi), axis=1)


def _inside(tess, positions, bounds) -> np.ndarray:
    """(N,) whether every corner of each cell lies inside the rectangle (empty cells: False)."""
    lo, hi = bounds
    polys = tess.polygons()
    counts = np.fromiter((len(p) for p in polys), np.int64, len(polys))
    out = np.zeros(len(polys), bool)
    if counts.sum() == 0:
        return out
    corners = np.concatenate([p for p in polys if len(p)])
    ok = np.all((corners >= lo) & (corners <= hi), axis=1)
    nonempty = counts > 0
    starts = np.cumsum(counts)[nonempty] - counts[nonempty]
    out[nonempty] = np.logical_and.reduceat(ok, starts)
    return out


#: The rules of a :class:`Region`: ``rule(tess, positions, (lo, hi)) -> (N,) bool``.
REGION_RULES = {"cells": _inside, "centres": _centres_inside}
#: How :func:`parse_region` and ``str(Region)`` spell each rule.
_REGION_WORDS = {"cells": "inner", "centres": "centres"}


@dataclass(frozen=True)
class FrameInfo:
    """What :class:`PooledStats` keeps of each frame: scalars and where its samples are.

    Attributes
    ----------
    source : Provenance
        The packing's provenance (``file``, ``frame``, ``length_unit``, ...).
    timestep : int or None
    box : Box
    n_atoms, n_empty : int
    r_small : float
        Smallest radius of the frame.
    particles, pairs : (int, int)
        ``[start, stop)`` of this frame's samples in the pooled particle and pair arrays.
    """

    source: Provenance
    timestep: int | None
    box: Box
    n_atoms: int
    n_empty: int
    r_small: float
    particles: tuple[int, int]
    pairs: tuple[int, int]


@dataclass(frozen=True)
class Run:
    """Consecutive frames of one source file within :class:`PooledStats` (see ``runs()``).

    Attributes
    ----------
    frames : tuple of int
        Indices into ``PooledStats.frames``.
    particles, pairs : (int, int)
        ``[start, stop)`` of the run's samples in the pooled particle and pair arrays.
    r_small : float
        Smallest radius of the run's frames (length unit).
    """

    frames: tuple[int, ...]
    particles: tuple[int, int]
    pairs: tuple[int, int]
    r_small: float


@dataclass(frozen=True)
class Histogram:
    """A probability density normalised by the total count, split into parts that add up.

    Attributes
    ----------
    edges : (B + 1,) float64
        Bin edges.
    density : (B,) float64
        ``counts / (total × width)``: integrates to 1 over the range (if no sample lies outside).
    parts : dict of str to (B,) float64
        The same normalisation for each part, so that ``sum(parts.values()) == density``.
    """

    edges: np.ndarray
    density: np.ndarray
    parts: dict

    @property
    def centres(self) -> np.ndarray:
        """(B,) bin centres."""
        return 0.5 * (self.edges[1:] + self.edges[:-1])


@dataclass(frozen=True, eq=False)
class PooledStats(_Moments):
    """Samples of many frames pooled into one ensemble (from :func:`pool` or :func:`analyze`).

    Attributes
    ----------
    phi : (K,) float64
        Every counted φ_i of every frame, frame after frame.
    phi_ids, phi_types : (K,) int64
        Particle id and species of each φ sample.
    phi_radii : (K,) float64
        Radius of each φ sample (length unit).
    neighbours : (K,) int64
        Neighbour count of each φ sample.
    psi6 : (K,) complex128
        Hexatic order of each φ sample.
    gaps : (M,) float64
        Every counted gap s of every frame (length unit).
    gap_ids, gap_types : (M, 2) int64
        Ids and species pair of each gap sample.
    frames : tuple of FrameInfo
        Per frame: provenance, box, counts and the slices of its samples.
    length_unit : str or None
        The length unit of gaps and radii (None if unknown or if frames disagree).
    """

    phi: np.ndarray
    phi_ids: np.ndarray
    phi_types: np.ndarray
    phi_radii: np.ndarray
    neighbours: np.ndarray
    psi6: np.ndarray
    gaps: np.ndarray
    gap_ids: np.ndarray
    gap_types: np.ndarray
    frames: tuple
    length_unit: str | None = None

    @property
    def n_frames(self) -> int:
        """Number of frames pooled."""
        return len(self.frames)

    def runs(self) -> list["Run"]:
        """The frames grouped into runs: consecutive frames of the same source file."""
        groups: list[list[int]] = []
        last = object()
        for k, f in enumerate(self.frames):
            if not groups or f.source.file != last:
                groups.append([])
            groups[-1].append(k)
            last = f.source.file
        return [Run(tuple(g), (self.frames[g[0]].particles[0], self.frames[g[-1]].particles[1]),
                    (self.frames[g[0]].pairs[0], self.frames[g[-1]].pairs[1]),
                    min(self.frames[k].r_small for k in g)) for g in groups]

    @property
    def n_particles(self) -> int:
        """Number of φ samples: counted particles summed over the frames."""
        return int(self.phi.size)

    @property
    def n_empty(self) -> int:
        """Empty cells (disks hidden by overlapping neighbours), summed over the frames."""
        return sum(f.n_empty for f in self.frames)

    @property
    def n_pairs(self) -> int:
        """Number of gap samples."""
        return int(self.gaps.size)

    @property
    def r_small(self) -> float:
        """r_S: the smallest radius of all particles of all frames (length unit)."""
        return min((f.r_small for f in self.frames), default=math.nan)

    @cached_property
    def large(self) -> np.ndarray:
        """(K,) bool: φ samples of large particles, r > (r_min + r_max) / 2 of the samples."""
        if self.phi_radii.size == 0:
            return np.zeros(0, bool)
        cut = 0.5 * (self.phi_radii.min() + self.phi_radii.max())
        return readonly(self.phi_radii > cut)

    def summary(self) -> dict:
        """The ``granopack analyze`` summary: exactly the keys of :data:`SUMMARY_KEYS`.

        ``phi_mean`` φ̄, ``phi_var`` σ², ``s_mean_rs`` s̄ / r_S, ``s_std_rs`` std(s) / r_S,
        ``n_mean`` n̄, ``n_particles`` pooled φ samples, ``n_empty`` empty cells summed over the
        frames (never counted), ``n_frames`` frames. NaN where there is nothing to average.
        """
        return {
            "phi_mean": self.phi_mean,
            "phi_var": self.phi_var,
            "s_mean_rs": self.s_mean_rs,
            "s_std_rs": self.s_std_rs,
            "n_mean": self.n_mean,
            "n_particles": self.n_particles,
            "n_empty": self.n_empty,
            "n_frames": self.n_frames,
        }

    def p_phi(self, bins: int | Sequence[float] = 50, range: tuple[float, float] | None = None) -> Histogram:
        """P(φ), normalised by the total count, with parts ``'large'`` and ``'small'``.

        Parameters
        ----------
        bins : int or sequence of float
            Number of bins or the bin edges (as numpy.histogram).
        range : (float, float), optional
            Range of the bins; default the range of the samples.

        Returns
        -------
        Histogram
            ``density`` is P(φ); ``parts['large']`` + ``parts['small']`` = P(φ) (P_L + P_S,
            the paper's Fig. 2a). With one particle size all samples are ``small``.
        """
        return _histogram(self.phi, bins, range, {"large": self.large, "small": ~self.large})

    def p_s(self, bins: int | Sequence[float] = 50, range: tuple[float, float] | None = None, *,
            scaled: bool = True) -> Histogram:
        """P(s) over the pooled neighbour pairs, with one part per species pair ``'1-2'``.

        Parameters
        ----------
        bins, range
            As :meth:`p_phi`, in units of r_S if `scaled` else in the length unit.
        scaled : bool
            Histogram s / r_S (default) or s.

        Returns
        -------
        Histogram
            Parts keyed ``'A-B'`` with species A <= B; they add up to the total.
        """
        s = self.gaps / self.r_small if scaled else self.gaps
        lo = np.minimum(self.gap_types[:, 0], self.gap_types[:, 1])
        hi = np.maximum(self.gap_types[:, 0], self.gap_types[:, 1])
        parts = {}
        for a, b in sorted(set(zip(lo.tolist(), hi.tolist()))):
            parts[f"{a}-{b}"] = (lo == a) & (hi == b)
        return _histogram(s, bins, range, parts)

    def frame(self, k: int) -> FrameStats:
        """The samples of the k-th pooled frame as a :class:`FrameStats`."""
        info = self.frames[k]
        a, b = info.particles
        c, d = info.pairs
        return FrameStats(
            phi=self.phi[a:b], ids=self.phi_ids[a:b], types=self.phi_types[a:b], radii=self.phi_radii[a:b],
            neighbours=self.neighbours[a:b], psi6=self.psi6[a:b], gaps=self.gaps[c:d],
            gap_ids=self.gap_ids[c:d], gap_types=self.gap_types[c:d], n_atoms=info.n_atoms,
            n_empty=info.n_empty, r_small=info.r_small, box=info.box, timestep=info.timestep,
            source=info.source,
        )


def _histogram(values, bins, range, masks) -> Histogram:
    if values.size == 0:
        raise InputError("no samples to histogram")
    if isinstance(bins, (int, np.integer)) and bins < 1:
        raise InputError(f"bins must be >= 1, got {bins}")
    if range is None:
        lo, hi = float(values.min()), float(values.max())
        if hi - lo <= 1e-9 * max(1.0, abs(lo), abs(hi)):  # all equal to rounding (a lattice):
            range = (lo - 0.5, hi + 0.5)  # numpy's own choice for equal values; it refuses near-equal ones
    counts, edges = np.histogram(values, bins=bins, range=range)
    width = np.diff(edges)
    norm = values.size * width
    parts = {name: readonly(np.histogram(values[m], bins=edges)[0] / norm) for name, m in masks.items()}
    return Histogram(edges=readonly(edges), density=readonly(counts / norm), parts=parts)


def pool(frames: Iterable[FrameStats]) -> PooledStats:
    """Pool the samples of several frames (in the order given).

    Parameters
    ----------
    frames : iterable of FrameStats

    Returns
    -------
    PooledStats

    Raises
    ------
    InputError
        If `frames` is empty.
    """
    names = ("phi", "ids", "types", "radii", "neighbours", "psi6", "gaps", "gap_ids", "gap_types")
    parts: dict[str, list] = {k: [] for k in names}
    infos, k0, p0 = [], 0, 0
    units = set()
    for f in frames:
        if not isinstance(f, FrameStats):
            raise InputError(f"pool() takes FrameStats, got {type(f).__name__}")
        for k in names:
            parts[k].append(getattr(f, k))
        k1, p1 = k0 + f.phi.size, p0 + f.gaps.size
        infos.append(FrameInfo(source=f.source, timestep=f.timestep, box=f.box, n_atoms=f.n_atoms,
                               n_empty=f.n_empty, r_small=f.r_small, particles=(k0, k1), pairs=(p0, p1)))
        units.add(f.source.length_unit)
        k0, p0 = k1, p1
    if not infos:
        raise InputError("no frames to pool; expected at least one")

    def cat(k, shape=(0,), dtype=np.float64):
        return readonly(np.concatenate(parts[k]) if parts[k] else np.empty(shape, dtype))

    return PooledStats(
        phi=cat("phi"), phi_ids=cat("ids"), phi_types=cat("types"), phi_radii=cat("radii"),
        neighbours=cat("neighbours"), psi6=cat("psi6"), gaps=cat("gaps"),
        gap_ids=readonly(np.concatenate(parts["gap_ids"]).reshape(-1, 2)),
        gap_types=readonly(np.concatenate(parts["gap_types"]).reshape(-1, 2)),
        frames=tuple(infos), length_unit=units.pop() if len(units) == 1 else None,
    )


def _measure_task(args):
    packing, region, allow_overlaps = args
    return measure(packing, region=region, allow_overlaps=allow_overlaps)


def measure_many(packings: Iterable[Packing], *, region: Region | None = None, jobs: int = 1,
                 progress: bool = False, total: int | None = None,
                 allow_overlaps: bool = False) -> Iterator[FrameStats]:
    """:func:`measure` each packing, in order, with `jobs` worker processes (`region` and
    `allow_overlaps` as :func:`measure` takes them).

    Packings are read lazily and at most ``2 × jobs`` frames are in flight, so memory stays
    bounded for any number of frames. With ``progress=True`` a tqdm bar goes to stderr.
    """
    if not (isinstance(jobs, (int, np.integer)) and jobs >= 1):
        raise InputError(f"jobs must be an integer >= 1, got {jobs!r}")
    bar = None
    if progress:
        from tqdm import tqdm

        tqdm.monitor_interval = 0  # no monitor thread: worker processes are forked
        bar = tqdm(total=total, unit="frame", desc="analyze", leave=False)
    try:
        if jobs == 1:
            for p in packings:
                yield measure(p, region=region, allow_overlaps=allow_overlaps)
                if bar is not None:
                    bar.update(1)
            return
        import multiprocessing

        ctx = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else None)
        with ProcessPoolExecutor(max_workers=int(jobs), mp_context=ctx) as executor:
            pending: deque = deque()
            try:
                for p in packings:
                    pending.append(executor.submit(_measure_task, (p, region, allow_overlaps)))
                    while len(pending) >= 2 * jobs:
                        yield pending.popleft().result()
                        if bar is not None:
                            bar.update(1)
                while pending:
                    yield pending.popleft().result()
                    if bar is not None:
                        bar.update(1)
            finally:
                for fut in pending:
                    fut.cancel()
    finally:
        if bar is not None:
            bar.close()


def analyze(packings: Iterable[Packing], *, region: Region | None = None, jobs: int = 1,
            progress: bool = False, total: int | None = None, allow_overlaps: bool = False) -> PooledStats:
    """Measure every packing and pool the samples: the whole ensemble analysis in one call.

    Parameters
    ----------
    packings : iterable of Packing
        E.g. ``granopack.io.read_lammps_dump(path)``; consumed lazily.
    region : Region, optional
        Analysis region (see :func:`measure`).
    jobs : int
        Worker processes (1: in this process).
    progress : bool
        Show a tqdm progress bar on stderr.
    total : int, optional
        Number of frames, for the progress bar.
    allow_overlaps : bool
        Measure implausible packings instead of refusing them (see :func:`measure`).

    Returns
    -------
    PooledStats

    Warns
    -----
    OverlapWarning
        Once, with the count, if any counted φ_i exceeds 1.
    """
    pooled = pool(measure_many(packings, region=region, jobs=jobs, progress=progress, total=total,
                               allow_overlaps=allow_overlaps))
    above = int(np.count_nonzero(pooled.phi > 1.0))
    if above:
        warnings.warn(f"{above} of {pooled.n_particles} local area fractions phi_i exceed 1 (overlapping disks)",
                      OverlapWarning, stacklevel=2)
    return pooled


def default_jobs() -> int:
    """Cores available to this process."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1
