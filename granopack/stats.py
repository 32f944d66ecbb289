"""Local statistics of packings in 2D or 3D: local fractions, gaps, neighbours, bond order; pooled over frames.

Per frame (:func:`measure` -> :class:`FrameStats`), from the Laguerre tessellation
(``tess.volumes``: cell areas in 2D, cell volumes in 3D; the dimension is the box's):

- φ_i = v(r_i) / V_i, the local area fraction π r_i² / V_i of a disk (2D) or the local volume
  fraction (4/3) π r_i³ / V_i of a sphere (3D), of each counted particle (V_i its cell);
- the edge-to-edge gap s of every neighbour pair (minimum-image centre distance − r_i − r_j;
  neighbours share a cell edge in 2D, a cell face in 3D);
- n_i, the number of Laguerre neighbours; in 2D ψ6_i = (1/n_i) Σ_j exp(6 i θ_ij), the hexatic
  order (θ_ij the angle of the bond i -> j), in 3D Steinhardt's local q6_i of the bonds of i.

Over frames (:func:`pool` / :func:`analyze` -> :class:`PooledStats`) the samples are pooled —
the paper's ensemble of configurations — and every statistic is taken over the pooled samples,
not as a mean of per-frame means. Variances are population variances (ddof = 0), as the paper's
σ² = ⟨(φ − φ̄)²⟩. Frames of one pool have one dimension.

Plausibility: a packing whose global fraction Φ = Σ v(r) / box volume exceeds 1, or with more
than 10 % of its cells empty, is refused by :func:`measure` unless ``allow_overlaps=True``:
such numbers come from radii typed as diameters or a wrong radius column far more often than
from a real packing. :func:`analyze` warns once (:class:`OverlapWarning`) if any φ_i > 1.

Which particles count: every particle whose cell is not empty (a particle hidden by overlapping
neighbours has no cell) and, with an analysis :class:`Region`, whose whole cell (rule ``cells``)
or whose centre (rule ``centres``) lies inside the region (the paper keeps the inner 20% of its
bounded packings; ``inner=0.2`` is the central 20 % of the box area in 2D, of its volume in 3D).
A neighbour pair counts when at least one of its two particles counts; each pair is counted once.

Units: φ, ψ6 and q6 are dimensionless; gaps and radii are in the length unit of the input, and
the ``*_rs`` statistics divide by r_S, the smallest radius of all particles of all frames pooled.

The paper's further measurements (Results, Model and Comparison sections), each a method of
both :class:`FrameStats` and :class:`PooledStats` and a key of :meth:`PooledStats.summary`:

- ``s_max_rs``: the peak of P(s / r_S) (:func:`gap_peak`: a Gaussian kernel density estimate of
  bandwidth ``peak_bandwidth_rs``, default 0.01 r_S, evaluated on a grid of a tenth of the
  bandwidth; the paper: 0.05 r_S); ``s_max_rs_by_pair`` the same for the large–large, large–small
  and small–small pairs (paper: LL ≈ 0.075 r_S, SS ≈ 0.026 r_S). Large means r > (r_min + r_max)/2
  of the counted particles, as P_L(φ).
- ``s_knee_rs``: the knee of P(s) (:func:`gap_knee`: the break point of a continuous two-line fit
  to ln P(s) above 0.2 r_S, where the flat part ends and the exponential tail begins; paper ≈ r_S).
- ``p_z``: the fraction of counted neighbour pairs with s < ``contact_threshold_rs`` × r_S
  (default :data:`CONTACT_THRESHOLD_RS` = 0.01; the paper bounds p_z ≤ 0.04 with its image
  resolution, about 0.028 r_S).
- ``theta_min_pi``, ``theta_max_pi``: the range of the granocentric angles of every measured
  neighbour j of every counted particle c, over π (:func:`granocentric_angles`). In 2D the
  angle Θ_j = 2 arcsin(r_j / (r_j + r_c + s_j)) (Eq. 1 of the paper, as
  :mod:`granopack.granocentric`; paper: 0.11 to 0.76), filling Θ_c = 2π; in 3D its counterpart,
  the solid angle Ω_j = 2π (1 − cos β_j), sin β_j = r_j / (r_j + r_c + s_j), of the cap the
  neighbour occupies, filling Θ_c = 4π (in sr, over π: from 0 to 2).
- ``psi6``: the global hexatic order |Σ_i ψ6_i| / K of each frame, pooled as the particle-weighted
  mean over frames (a frame's orientation is its own); ``psi6_local``: the mean of |ψ6_i|. 2D
  only: the hexatic order is the order of bonds in a plane; in 3D both are NaN (Q6 is its 3D
  counterpart).
- ``q6``: the bond-orientational order Q6 the paper cites (Torquato, Truskett & Debenedetti 2000;
  Steinhardt, Nelson & Ronchetti 1983), of the frame's neighbour bonds (:func:`q6_bonds`):
  Q6 = (4π/13 Σ_m |⟨Y_6m⟩|²)^½, the mean over the bonds. It is rotation invariant. In 2D the
  bonds lie in the plane (:func:`q6_planar`): 5/16 for an isotropic in-plane bond distribution,
  0.5863 for a square and 0.7408 for a triangular lattice; in 3D (bonds to the Laguerre
  neighbours, those sharing a face): 0.5745 FCC, 0.4848 HCP, 0.5106 BCC (its 14 neighbours),
  0.3536 simple cubic, about 0 for isotropic bonds. Pooled as the bond-weighted mean over frames.
  ``q6_local``: the mean over the counted particles of q6_i, the same order of each particle's
  own bonds (3D; NaN in 2D, where ``psi6_local`` is the local order).
- ``isotropy_p``: the p-value of a test that P(s) does not depend on the bond direction
  (:func:`isotropy_p`: a χ² test of homogeneity of P(s) across four sectors of the bond
  direction): in 2D sectors of its angle to the box's x axis, in 3D bands of equal solid angle
  of its inclination to the z axis (|cos| of the angle in quarters of [0, 1]).
- ``dim``: the dimension of the pooled frames, 2 or 3.
"""
from __future__ import annotations

import itertools
import math
import os
import warnings
from collections import deque
from contextlib import nullcontext
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Iterable, Iterator, Sequence

import numpy as np

from . import _checks
from ._checks import readonly
from ._process import release_signals, signals_held
from .box import Box, ball_volumes
from .errors import InputError
from .io import Packing, Provenance
from .io.frames import Deferred
from .io.text import one_dimension
from .tessellation import laguerre

__all__ = ["Region", "FrameStats", "FrameInfo", "PooledStats", "StreamedStats", "Histogram", "OverlapWarning", "measure", "pool",
           "analyze", "analyze_into", "parse_region", "radius_distribution", "REGION_RULES", "Measured", "SUMMARY_KEYS",
           "NOT_APPLICABLE", "FRACTION_NAME", "PARTICLE_NAME",
           "MAX_EMPTY_FRACTION", "PAIRS", "CONTACT_THRESHOLD_RS", "PEAK_BANDWIDTH_RS", "gap_density", "gap_peak",
           "gap_knee", "granocentric_angles", "q6_planar", "q6_bonds", "bond_sectors", "isotropy_p",
           "particle_volumes"]

#: The keys of :meth:`PooledStats.summary` (and of ``granopack analyze --json``), in table order.
SUMMARY_KEYS = ("phi_mean", "phi_var", "phi_global", "s_mean_rs", "s_std_rs", "s_max_rs", "s_max_rs_by_pair",
                "s_knee_rs", "p_z", "contact_threshold_rs", "theta_min_pi", "theta_max_pi", "psi6", "psi6_local", "q6",
                "q6_local", "isotropy_p", "n_mean", "n_particles", "n_empty", "n_frames", "dim")

#: The summary keys that do not apply in each dimension (always NaN there): the hexatic order
#: in 3D, the mean local q6_i in 2D (tables leave them out; ``--json`` and the HDF5 file keep them).
NOT_APPLICABLE = {2: ("q6_local",), 3: ("psi6", "psi6_local")}

#: What figures and reports call φ and the particles in each dimension.
FRACTION_NAME = {2: "local area fraction", 3: "local volume fraction"}
PARTICLE_NAME = {2: "disks", 3: "spheres"}

#: The species pairs of ``s_max_rs_by_pair``: large–large, large–small, small–small.
PAIRS = ("LL", "LS", "SS")

#: Default contact threshold of ``p_z``, in units of r_S: ten times the engines' default
#: relaxation tolerance (overlaps up to 1e-3 r_S remain at the end of a run), below the paper's
#: image resolution (1 pixel ≈ 0.028 r_S).
CONTACT_THRESHOLD_RS = 0.01

#: Default bandwidth of the kernel density estimate that locates the peak of P(s), in r_S.
PEAK_BANDWIDTH_RS = 0.01

#: The knee is searched above this gap (r_S), beyond the peak at s ≲ 0.1 r_S.
KNEE_FROM_RS = 0.2
#: Bin width of the histogram of ln P(s) the knee is fitted to (r_S): the knee's resolution.
KNEE_BIN_RS = 0.05
#: Angular sectors of the bond direction in the isotropy test, and the most gap bins per sector.
ISOTROPY_SECTORS = 4
ISOTROPY_BINS = 10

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
    of its 186 disks). Both work in 2D and 3D.

    Attributes
    ----------
    inner_fraction : float or None
        Fraction of the box's area (2D) or volume (3D) kept: a box centred in the frame's box,
        of its aspect ratios, with sides ``fraction ** (1 / d)`` times the box's.
    lo, hi : (d,) tuple of float or None
        A fixed rectangle (2D) or cuboid (3D), in the length unit of the positions.
    rule : str
        A name in :data:`REGION_RULES`.
    """

    inner_fraction: float | None = None
    lo: tuple[float, ...] | None = None
    hi: tuple[float, ...] | None = None
    rule: str = "cells"

    @classmethod
    def inner(cls, fraction: float, rule: str = "cells") -> Region:
        """The central part of each frame's box holding `fraction` (0 < fraction <= 1) of its area (2D) or volume (3D)."""
        if not (isinstance(fraction, (int, float)) and 0 < fraction <= 1):
            raise InputError(f"region inner fraction must be in (0, 1], got {fraction!r}")
        return cls(inner_fraction=float(fraction), rule=_checks.choice(rule, "region rule", REGION_RULES))

    @classmethod
    def rectangle(cls, lo, hi) -> Region:
        """A fixed rectangle (or, with three numbers each, cuboid) ``[lo, hi]``, the same in every frame."""
        lo_, hi_ = Box(lo, hi).lo, Box(lo, hi).hi  # validated: finite, hi > lo
        return cls(lo=lo_, hi=hi_)

    def bounds(self, box: Box) -> tuple[np.ndarray, np.ndarray]:
        """(d,) lower and upper corners of the region for a frame in `box` (d = ``box.dim``).

        In a triclinic box the region is the same axis-aligned rectangle (cuboid) in the
        positions' Cartesian coordinates, ``inner`` centred on the parallelepiped's centre; it
        must lie inside the parallelepiped (the positions are folded into it).
        """
        if self.inner_fraction is not None:
            centre = box.from_fractional(np.full((1, box.dim), 0.5))[0] if box.triclinic else \
                0.5 * (np.asarray(box.lo) + np.asarray(box.hi))
            half = 0.5 * box.lengths * self.inner_fraction ** (1.0 / box.dim)
            lo, hi = centre - half, centre + half
        elif len(self.lo) != box.dim:
            raise InputError(f"the region {self} has {len(self.lo)} coordinates per corner; the packing is "
                             f"{box.dim}D (expected {box.dim})", key="region")
        else:
            lo, hi = np.asarray(self.lo, float), np.asarray(self.hi, float)
        if box.triclinic:
            s = box.to_fractional(np.array(list(itertools.product(*zip(lo, hi)))))
            if np.any((s < 0.0) | (s > 1.0)):
                raise InputError(f"the region {self} ({lo.tolist()} to {hi.tolist()}) leaves the triclinic box "
                                 f"(tilt {', '.join(map(repr, box.tilt))}), whose particles are folded into the "
                                 "parallelepiped: those of the part outside would be missed; expected a smaller "
                                 "region", key="region")
        return lo, hi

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


class _Summary:
    """:meth:`summary`, of what a pooled analysis gives (:class:`PooledStats`, :class:`StreamedStats`)."""

    def summary(self, *, contact_threshold_rs: float = CONTACT_THRESHOLD_RS,
                peak_bandwidth_rs: float = PEAK_BANDWIDTH_RS) -> dict:
        """The ``granopack analyze`` summary: exactly the keys of :data:`SUMMARY_KEYS`.

        ``phi_mean`` φ̄, ``phi_var`` σ², ``phi_global`` Φ (Σ π r² / box area in 2D, Σ (4/3) π r³ /
        box volume in 3D, the mean over the frames), ``s_mean_rs`` s̄ / r_S, ``s_std_rs`` std(s) / r_S,
        the measurements of :meth:`measurements` (``s_max_rs``, ``s_max_rs_by_pair``, ``s_knee_rs``
        and ``contact_threshold_rs`` in r_S, ``p_z``, ``theta_min_pi`` and ``theta_max_pi`` in
        units of π, ``psi6``, ``psi6_local``, ``q6``, ``q6_local``, ``isotropy_p``), ``n_mean`` n̄,
        ``n_particles`` pooled φ samples, ``n_empty`` empty cells summed over the frames (never
        counted), ``n_frames`` frames, ``dim`` the dimension (2 or 3). NaN where there is nothing
        to average (and for the keys of the other dimension: ψ6 in 3D, q6_local in 2D).
        """
        values = {
            "phi_mean": self.phi_mean,
            "phi_var": self.phi_var,
            "phi_global": self.phi_global,
            "s_mean_rs": self.s_mean_rs,
            "s_std_rs": self.s_std_rs,
            **self.measurements(contact_threshold_rs=contact_threshold_rs, peak_bandwidth_rs=peak_bandwidth_rs),
            "n_mean": self.n_mean,
            "n_particles": self.n_particles,
            "n_empty": self.n_empty,
            "n_frames": self.n_frames,
            "dim": self.dim,
        }
        return {k: values[k] for k in SUMMARY_KEYS}

    def measurements(self, *, contact_threshold_rs: float = CONTACT_THRESHOLD_RS,
                     peak_bandwidth_rs: float = PEAK_BANDWIDTH_RS) -> dict:
        """Every summary key beyond the moments: s_max_rs, s_max_rs_by_pair, s_knee_rs, p_z,
        contact_threshold_rs, theta_min_pi, theta_max_pi, psi6, psi6_local, q6, q6_local, isotropy_p
        (psi6 and psi6_local NaN in 3D, q6_local NaN in 2D)."""
        theta_min, theta_max = self._theta_range()
        return {
            "s_max_rs": self.s_max_rs(peak_bandwidth_rs),
            "s_max_rs_by_pair": self.s_max_rs_by_pair(peak_bandwidth_rs),
            "s_knee_rs": self.s_knee_rs(),
            "p_z": self.p_z(contact_threshold_rs),
            "contact_threshold_rs": float(contact_threshold_rs),
            "theta_min_pi": theta_min,
            "theta_max_pi": theta_max,
            "psi6": self.psi6_global,
            "psi6_local": self.psi6_local,
            "q6": self.q6,
            "q6_local": self.q6_local,
            "isotropy_p": self.isotropy_p(),
        }


class _Moments(_Summary):
    """φ̄, σ², s̄/r_S, std(s)/r_S, n̄, ⟨|ψ6|⟩ and ⟨q6_i⟩ of the samples ``phi``, ``gaps``,
    ``neighbours``, ``psi6`` and ``q6_i`` (NaN where there are none), gaps in units of ``r_small``."""

    @property
    def phi_mean(self) -> float:
        """φ̄, the mean local area (2D) or volume (3D) fraction (NaN if no particle counts)."""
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
        """Mean of |ψ6_i| (1 on a triangular lattice; NaN in 3D)."""
        return _mean(np.abs(self.psi6)) if self.dim == 2 else math.nan

    @property
    def q6_local(self) -> float:
        """Mean of the particles' q6_i (3D; NaN in 2D)."""
        return _mean(self.q6_i) if self.dim == 3 else math.nan

    @property
    def cell_areas(self) -> np.ndarray:
        """(K,) the cell areas V_i of a 2D analysis (``cell_volumes``; a 3D one has volumes only)."""
        if self.dim != 2:
            raise InputError(f"cell_areas are the cells of a 2D analysis; this one is {self.dim}D: use cell_volumes")
        return self.cell_volumes

    # The paper's further measurements. Subclasses give `_frames_of()`: per frame, the slices of
    # its particle and pair samples and whether every particle with a cell counts (then both
    # ends of every pair do), and `_particle_ids`, `_particle_radii`.

    @property
    def psi6_global(self) -> float:
        """|Σ_i ψ6_i| / K per frame, pooled as the particle-weighted mean over frames
        (1 on a triangular lattice, 0 on a square one, about 1/sqrt(K) when disordered; NaN in 3D)."""
        if self.dim != 2:
            return math.nan
        total = sum(abs(self.psi6[p].sum()) for p, _, _ in self._frames_of())
        return float(total / self.psi6.size) if self.psi6.size else math.nan

    @property
    def q6(self) -> float:
        """Q6 of each frame's bonds (:func:`q6_bonds`), pooled as the bond-weighted mean over frames."""
        a = self.gap_angles
        if a.shape[0] == 0 or not np.isfinite(a).all():
            return math.nan
        starts = np.array([b.start or 0 for _, b, _ in self._frames_of()], np.int64)
        sizes = np.diff(np.append(starts, a.shape[0]))
        starts, sizes = starts[sizes > 0], sizes[sizes > 0]
        return float(np.sum(_q6_of_runs(a, starts, sizes) * sizes) / a.shape[0])

    def s_max_rs(self, bandwidth_rs: float = PEAK_BANDWIDTH_RS) -> float:
        """The peak of P(s / r_S) over every counted pair (:func:`gap_peak`)."""
        return gap_peak(self.gaps / self.r_small, bandwidth_rs)

    def pair_kinds(self) -> np.ndarray:
        """(M,) int64: 0 small–small, 1 large–small, 2 large–large, -1 unknown (a file written
        before pair radii were stored). Large: r > (r_min + r_max) / 2 of the counted particles."""
        r = self._particle_radii
        if r.size == 0 or not np.isfinite(self.gap_radii).all():
            return np.full(self.gaps.size, -1, np.int64)
        cut = 0.5 * (r.min() + r.max())
        if r.min() == r.max():  # one size: every particle small, as P_L / P_S
            cut = r.max()
        return (self.gap_radii > cut).sum(axis=1).astype(np.int64)

    def s_max_rs_by_pair(self, bandwidth_rs: float = PEAK_BANDWIDTH_RS) -> dict:
        """``{"LL": ..., "LS": ..., "SS": ...}``: the peak of P(s / r_S) of each species pair (NaN
        for a pair that does not occur)."""
        kinds = self.pair_kinds()
        s = self.gaps / self.r_small
        return {name: gap_peak(s[kinds == k], bandwidth_rs) for name, k in zip(PAIRS, (2, 1, 0))}

    def s_knee_rs(self) -> float:
        """The knee of P(s / r_S) (:func:`gap_knee`; NaN if P(s) shows none)."""
        return gap_knee(self.gaps / self.r_small)

    def p_z(self, threshold_rs: float = CONTACT_THRESHOLD_RS) -> float:
        """Fraction of the counted neighbour pairs in contact: s < `threshold_rs` × r_S."""
        _checks.number(threshold_rs, "contact threshold", 0.0, lo_open=True)
        return float(np.mean(self.gaps < threshold_rs * self.r_small)) if self.gaps.size else math.nan

    def thetas(self) -> np.ndarray:
        """Θ_j (rad; a solid angle Ω_j in sr in 3D) of every measured neighbour j of every counted
        particle (:func:`granocentric_angles`): a pair gives one angle per counted end."""
        parts = []
        for p, b, everyone in self._frames_of():
            ids = self.gap_ids[b]
            counted = np.ones(ids.shape, bool) if everyone else np.isin(ids, self._particle_ids[p])
            parts.append(granocentric_angles(self.gaps[b], self.gap_radii[b], counted, dim=self.dim))
        return np.concatenate(parts) if parts else np.empty(0)

    def isotropy_p(self, sectors: int = ISOTROPY_SECTORS) -> float:
        """p-value of the hypothesis that P(s) is the same in every sector of bond direction (:func:`isotropy_p`)."""
        return isotropy_p(self.gaps, self.gap_angles, sectors)

    def _theta_range(self) -> tuple[float, float]:
        """(min, max) of :meth:`thetas` over π (NaN without any)."""
        theta = self.thetas() / math.pi
        return (float(theta.min()), float(theta.max())) if theta.size else (math.nan, math.nan)

@dataclass(frozen=True, eq=False)
class FrameStats(_Moments):
    """The local statistics of one frame (returned by :func:`measure`; arrays read-only).

    Attributes
    ----------
    phi : (K,) float64
        Local fraction φ_i = π r_i² / V_i (2D) or (4/3) π r_i³ / V_i (3D) of each counted
        particle (dimensionless).
    ids, types : (K,) int64
        Their particle ids and species.
    radii : (K,) float64
        Their radii (length unit of the input).
    positions : (K, d) float64
        Their centres, d = 2 or 3 (length unit; folded into the box on periodic axes).
    cell_volumes : (K,) float64
        Their Laguerre cells V_i: areas in 2D (length unit²), volumes in 3D (length unit³).
    neighbours : (K,) int64
        Their number of Laguerre neighbours n_i.
    psi6 : (K,) complex128
        Their hexatic order ψ6_i (0 for a particle without neighbours; NaN in 3D).
    q6_i : (K,) float64
        Their local Steinhardt order q6_i = (4π/13 Σ_m |(1/n_i) Σ_j Y_6m(bond ij)|²)^½ over their
        Laguerre neighbours (3D; NaN for a particle without neighbours, and in 2D).
    gaps : (M,) float64
        Edge-to-edge gap s of each counted neighbour pair (length unit; < 0 for overlaps).
    gap_ids, gap_types : (M, 2) int64
        Ids and species of the two particles of each pair (ids ascending within a row).
    gap_radii : (M, 2) float64
        Radii of the two particles of each pair, in the order of the ids (length unit).
    gap_angles : (M,) float64 in 2D, (M, 2) float64 in 3D
        Direction of each pair's bond (centre to centre, minimum image), rad; a bond has no
        sign. 2D: its angle to the box's x axis, in [0, π). 3D: (polar angle to the z axis in
        [0, π/2], azimuth from the x axis in [0, 2π)) of the direction with z >= 0.
    n_atoms : int
        Particles in the frame (counted or not).
    n_empty : int
        Particles with an empty cell (hidden by overlapping neighbours), never counted.
    r_small : float
        Smallest radius in the frame (all particles).
    phi_global : float
        Φ = Σ π r² / box area (2D) or Σ (4/3) π r³ / box volume (3D) over all N particles of the
        frame, counted or not (dimensionless).
    box : Box
    timestep : int or None
    source : Provenance
        The packing's provenance (``file``, ``frame``, ``length_unit``, ...).
    """

    phi: np.ndarray
    ids: np.ndarray
    types: np.ndarray
    radii: np.ndarray
    positions: np.ndarray
    cell_volumes: np.ndarray
    neighbours: np.ndarray
    psi6: np.ndarray
    q6_i: np.ndarray
    gaps: np.ndarray
    gap_ids: np.ndarray
    gap_types: np.ndarray
    gap_radii: np.ndarray
    gap_angles: np.ndarray
    n_atoms: int
    n_empty: int
    r_small: float
    phi_global: float
    box: Box
    timestep: int | None = None
    source: Provenance = field(default_factory=Provenance)

    @property
    def n_counted(self) -> int:
        """Number of counted particles K."""
        return int(self.phi.size)

    @property
    def dim(self) -> int:
        """The dimension of the frame, 2 or 3 (its box's)."""
        return self.box.dim

    def _frames_of(self) -> list[tuple[slice, slice, bool]]:
        return [(slice(None), slice(None), self.phi.size == self.n_atoms - self.n_empty)]

    @property
    def _particle_ids(self) -> np.ndarray:
        return self.ids

    @property
    def _particle_radii(self) -> np.ndarray:
        return self.radii


def _mean(a) -> float:
    return float(np.mean(a)) if np.size(a) else math.nan


def _var(a) -> float:
    return float(np.var(a)) if np.size(a) else math.nan


#: Most grid points of the peak's density estimate (a wider range coarsens the grid).
_PEAK_GRID_MAX = 1 << 20


def gap_density(s, bandwidth: float = PEAK_BANDWIDTH_RS) -> tuple[np.ndarray, np.ndarray]:
    """The Gaussian kernel density estimate of the gaps on a fine grid (the curve of :func:`gap_peak`).

    The samples are binned on a grid of step ``bandwidth / 10`` over their range ± 4 bandwidths
    (coarser only if that exceeds 2²⁰ steps) and the counts smoothed with a Gaussian of
    standard deviation `bandwidth` (a binned KDE).

    Parameters
    ----------
    s : (M,) array_like of float
        Gaps, in any unit; non-finite ones are left out.
    bandwidth : float
        Kernel standard deviation, > 0, in the unit of `s`.

    Returns
    -------
    grid : (G,) float64
        Grid cell centres (unit of `s`); empty without samples.
    density : (G,) float64
        The estimate, integrating to 1 over the grid (per unit of `s`).
    """
    _checks.number(bandwidth, "peak bandwidth", 0.0, lo_open=True)
    s = np.asarray(s, np.float64)
    s = s[np.isfinite(s)]
    if s.size == 0:
        return np.empty(0), np.empty(0)
    bins = _density_bins(s.min(), s.max(), bandwidth)
    return _smoothed(np.histogram(s, **bins)[0], s.size, bandwidth, **bins)


def _density_bins(lo, hi, bandwidth: float) -> dict:
    """The grid of :func:`gap_density` for samples in [lo, hi]: ``bins`` and ``range`` of np.histogram."""
    lo, hi = lo - 4 * bandwidth, hi + 4 * bandwidth
    return {"bins": int(min(math.ceil((hi - lo) / (0.1 * bandwidth)), _PEAK_GRID_MAX)), "range": (lo, hi)}


def _smoothed(counts: np.ndarray, size: int, bandwidth: float, *, bins: int, range) -> tuple[np.ndarray, np.ndarray]:
    """(grid, density) of :func:`gap_density` from the histogram `counts` of its `size` samples."""
    from scipy.ndimage import gaussian_filter1d

    edges = np.histogram_bin_edges(np.empty(0), bins=bins, range=range)
    step = edges[1] - edges[0]
    smooth = gaussian_filter1d(counts.astype(np.float64), bandwidth / step, mode="constant", truncate=4.0)
    return 0.5 * (edges[1:] + edges[:-1]), smooth / (size * step)


def gap_peak(s, bandwidth: float = PEAK_BANDWIDTH_RS) -> float:
    """The mode of the gap distribution: where its kernel density estimate (:func:`gap_density`) peaks.

    The peak is the centre of the highest grid cell. Resolution: the grid step, a tenth of the
    bandwidth (0.001 r_S by default); a peak at a hard edge (simulated contacts at s = 0 with
    nothing below) is pushed inside by about one bandwidth, and two peaks closer than about two
    bandwidths merge.

    Parameters
    ----------
    s : (M,) array_like of float
        Gaps, in any unit (``s / r_S`` for ``s_max_rs``); non-finite ones are left out.
    bandwidth : float
        Kernel standard deviation, > 0, in the unit of `s`.

    Returns
    -------
    float
        The peak location, in the unit of `s`; NaN without samples.
    """
    return _peak(*gap_density(s, bandwidth))


def _peak(grid: np.ndarray, density: np.ndarray) -> float:
    return float(grid[np.argmax(density)]) if grid.size else math.nan


def gap_knee(s, start: float = KNEE_FROM_RS, width: float = KNEE_BIN_RS) -> float:
    """The knee of P(s): the break point of a continuous two-line fit to ln P(s).

    The gaps at or above `start` and below their 99th percentile are binned (bin `width`);
    bins holding at least 5 gaps give ln(count), fitted with weights count (the inverse
    variance of a Poisson ln count) by ``a + b1 (s − k)`` for s < k and ``a + b2 (s − k)`` for
    s >= k, the break point k scanning every bin centre with at least two bins on each side.
    The knee is the k of least weighted squared residual, if the tail falls off faster than the
    part before it (b2 < b1) and the two lines explain ln P(s) better than one (F test,
    p < 0.001); otherwise there is no knee (NaN). Resolution: the bin `width`.

    Parameters
    ----------
    s : (M,) array_like of float
        Gaps in units of r_S (or any unit, with `start` and `width` in it).
    start, width : float
        Where the search starts (above the peak of P(s)) and the bin width.

    Returns
    -------
    float
        The knee in the unit of `s` (paper: ≈ 1 r_S), or NaN.
    """
    s = np.asarray(s, np.float64)
    s = s[np.isfinite(s) & (s >= start)]
    if s.size < 50:
        return math.nan
    edges = _knee_edges(float(np.quantile(s, KNEE_QUANTILE)), start, width)
    return math.nan if edges is None else _knee_of(np.histogram(s, bins=edges)[0], edges)


#: The gaps above this quantile are left out of the knee's fit.
KNEE_QUANTILE = 0.99


def _knee_edges(top: float, start: float, width: float) -> np.ndarray | None:
    """The bins of :func:`gap_knee` up to the gaps' quantile `top` (None: too short a range for a knee)."""
    return None if top <= start + 6 * width else np.arange(start, top + width, width)


def _knee_of(counts: np.ndarray, edges: np.ndarray) -> float:
    """The knee of :func:`gap_knee` from the histogram of its gaps (NaN if none)."""
    from scipy.stats import f as f_dist

    ok = counts >= 5
    x = 0.5 * (edges[1:] + edges[:-1])[ok]
    y = np.log(counts[ok].astype(np.float64))
    w = np.sqrt(counts[ok].astype(np.float64))
    if x.size < 6:
        return math.nan

    def fit(design):
        coef, *_ = np.linalg.lstsq(design * w[:, None], y * w, rcond=None)
        resid = (y - design @ coef) * w
        return coef, float(resid @ resid)

    _, line = fit(np.column_stack((np.ones_like(x), x)))
    best = (math.inf, math.nan, None)
    for k in x[2:-2]:
        coef, sse = fit(np.column_stack((np.ones_like(x), np.minimum(x - k, 0.0), np.maximum(x - k, 0.0))))
        if sse < best[0]:
            best = (sse, float(k), coef)
    sse, knee, coef = best
    if coef is None or not coef[2] < coef[1]:
        return math.nan
    dof = x.size - 4  # a, b1, b2 and the break point
    if dof < 1:
        return math.nan
    if sse > 0:
        p = f_dist.sf(((line - sse) / 2) / (sse / dof), 2, dof)
        if not p < 1e-3:
            return math.nan
    return knee


def granocentric_angles(gaps, radii, counted, *, dim: int = 2) -> np.ndarray:
    """Θ_j = 2 arcsin(r_j / (r_j + r_c + s_j)) (the paper's Eq. 1) seen from each counted end; in
    3D the solid angle Ω_j = 2π (1 − cos β_j), sin β_j = r_j / (r_j + r_c + s_j), of the cap of
    directions from c that meet neighbour j (Θ_c = 4π in 3D as 2π in 2D).

    Parameters
    ----------
    gaps : (M,) float64
        Gap s of each pair (length unit).
    radii : (M, 2) float64
        Radii of its two particles (length unit).
    counted : (M, 2) bool
        Which ends are counted particles: each gives the angle its neighbour occupies.
    dim : int
        2 (disks: plane angles) or 3 (spheres: solid angles).

    Returns
    -------
    (C,) float64
        One per counted end (``counted.sum()``), in pair order: Θ_j in radians, in [0, π], in 2D;
        Ω_j in steradians, in [0, 2π], in 3D. A centre inside its neighbour (r_c + s < 0, a deep
        overlap) gives π (2D) or 2π (3D): the neighbour fills a half-plane or half-space.
    """
    gaps = np.asarray(gaps, np.float64)
    radii = np.asarray(radii, np.float64).reshape(-1, 2)
    counted = np.asarray(counted, bool).reshape(-1, 2)
    distance = (radii[:, 0] + radii[:, 1] + gaps)[:, None]
    other = radii[:, ::-1]  # seen from end 0, the neighbour is end 1, and the other way round
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(distance > other, other / distance, 1.0)
    ratio = np.where(np.isfinite(radii).all(axis=1)[:, None], ratio, np.nan)[counted]
    if dim == 3:
        return 2.0 * np.pi * (1.0 - np.sqrt(1.0 - ratio * ratio))
    return 2.0 * np.arcsin(ratio)


#: Q6² = Σ_m _Q6_WEIGHTS[m] |⟨P_6^m(cos θ) exp(i m φ)⟩|² over m = 0..6: (4π/13)|Y_6m|² =
#: (6−m)!/(6+m)! P_6^m², doubled for m > 0 (the terms ±m are equal in modulus).
_Q6_WEIGHTS = np.array([(1 if m == 0 else 2) * math.factorial(6 - m) / math.factorial(6 + m) for m in range(7)])


def _bond_harmonics(angles) -> np.ndarray:
    """(B, 7) complex128: sqrt(w_m) P_6^m(cos θ) exp(i m φ), m = 0..6, of each bond, so that
    Q6² of a set of bonds is Σ_m |mean of column m|² (w_m = :data:`_Q6_WEIGHTS`).

    `angles` as ``gap_angles``: (B,) in-plane angles α (2D: θ = π/2, φ = α) or (B, 2) (polar θ,
    azimuth φ) in 3D.
    """
    from scipy.special import lpmv

    a = np.asarray(angles, np.float64)
    m = np.arange(7)
    if a.ndim == 1:  # in the plane: cos θ = 0 exactly (np.cos(π/2) is 6e-17), the same P_6^m(0) for every bond
        azimuth, legendre = a, lpmv(m[None, :], 6, 0.0)
    else:
        azimuth, legendre = a[:, 1], lpmv(m[None, :], 6, np.cos(a[:, 0])[:, None])
    return np.sqrt(_Q6_WEIGHTS) * legendre * np.exp(1j * m[None, :] * azimuth[:, None])


def q6_bonds(angles) -> float:
    """Steinhardt's Q6 of a set of bonds, at the directions `angles` (rad).

    Q6 = (4π/13 Σ_{m=-6..6} |⟨Y_6m(θ, φ)⟩|²)^½ with the mean over the bonds (Steinhardt, Nelson &
    Ronchetti 1983; Torquato, Truskett & Debenedetti 2000, as the paper cites it). A bond and its
    reverse give the same Y_6m (l even). Bonds to the Laguerre neighbours (those sharing a
    face) of a lattice: 0.5745 FCC, 0.4848 HCP, 0.5106 BCC, 0.3536 simple cubic.

    Parameters
    ----------
    angles : (B,) or (B, 2) array_like of float
        In-plane bond angles from the x axis (2D, :func:`q6_planar`), or (polar angle from the
        z axis, azimuth from the x axis) of each bond (3D), as ``FrameStats.gap_angles``.

    Returns
    -------
    float
        Q6 in [0, 1]; NaN without bonds or with a non-finite angle.
    """
    a = np.asarray(angles, np.float64)
    if a.ndim not in (1, 2) or (a.ndim == 2 and a.shape[1] != 2):
        raise InputError(f"bond angles must be (B,) or (B, 2), got shape {a.shape}")
    if a.shape[0] == 0 or not np.isfinite(a).all():
        return math.nan
    return float(_q6_of_runs(a, np.zeros(1, np.int64), np.array([a.shape[0]]))[0])


def q6_planar(angles) -> float:
    """Steinhardt's Q6 of bonds lying in the plane, at angles `angles` (rad) from the x axis.

    :func:`q6_bonds` with θ = π/2: in-plane bonds reduce it to
    Q6² = Σ_m c_m |⟨exp(i m α)⟩|², c_m = (4π/13)|Y_6m(π/2, 0)|²: 25/256 (m = 0), 105/1024 (±2),
    63/512 (±4), 231/1024 (±6), 0 for odd m. So Q6 = 5/16 for isotropic bonds (the m = 0 term
    remains), sqrt(11/32) ≈ 0.5863 for a square lattice and sqrt(281/512) ≈ 0.7408 for a
    triangular one.

    Parameters
    ----------
    angles : (B,) array_like of float
        Bond directions, rad.

    Returns
    -------
    float
        Q6 in [0, 1]; NaN without bonds or with a non-finite angle.
    """
    return q6_bonds(np.asarray(angles, np.float64).ravel())


#: Bonds whose harmonics are held at a time by :func:`_q6_of_runs` (7 complex numbers each: 7 MB).
_BOND_CHUNK = 1 << 16


def _q6_of_runs(angles, starts: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Q6 of each run ``[start, start + size)`` of the bonds at `angles` (as ``gap_angles``, or
    ``read(a, b)`` giving its rows a to b; runs consecutive, non-empty, from the first bond),
    their :func:`_bond_harmonics` summed chunk by chunk, so that memory stays
    :data:`_BOND_CHUNK` bonds whatever their number."""
    read = angles if callable(angles) else lambda a, b: angles[a:b]
    ends = np.cumsum(sizes)
    sums = np.zeros((starts.size, 7), np.complex128)
    for a in range(0, int(ends[-1]) if ends.size else 0, _BOND_CHUNK):
        harmonics = _bond_harmonics(read(a, a + _BOND_CHUNK))
        of = np.searchsorted(ends, np.arange(a, a + harmonics.shape[0]), side="right")  # the run of each bond
        for m in range(7):
            sums[:, m] += np.bincount(of, harmonics[:, m].real, starts.size)
            sums[:, m] += 1j * np.bincount(of, harmonics[:, m].imag, starts.size)
    return np.sqrt(np.sum(np.abs(sums / sizes[:, None]) ** 2, axis=1))


def bond_sectors(angles, sectors: int = ISOTROPY_SECTORS) -> np.ndarray:
    """(M,) int64 sector of each bond direction (`angles` as ``gap_angles``, rad).

    2D, (M,) angles: `sectors` sectors of [0, π) of width π / sectors, sector k centred on
    k π / sectors from the x axis (angles taken modulo π). 3D, (M, 2) (polar, azimuth): bands of
    |cos| of the angle to the z axis, band k holding |cos θ| in [k, k + 1) / sectors (equal solid
    angles: isotropic bonds fill them equally; band 0 holds the bonds nearest the x–y plane).
    """
    a = np.asarray(angles, np.float64)
    if a.ndim == 2:
        return np.minimum(np.floor(np.abs(np.cos(a[:, 0])) * sectors), sectors - 1).astype(np.int64)
    width = math.pi / sectors
    return np.floor(np.mod(np.asarray(angles, np.float64) + 0.5 * width, math.pi) / width).astype(np.int64) % sectors


def isotropy_p(gaps, angles, sectors: int = ISOTROPY_SECTORS, bins: int = ISOTROPY_BINS) -> float:
    """p-value of the hypothesis that P(s) does not depend on the bond direction.

    Each bond falls into one of `sectors` sectors of its direction (:func:`bond_sectors`): in 2D
    of its angle α ∈ [0, π) to the x axis, of width π / sectors, the first centred on the axis
    (four sectors: around 0°, 45°, 90°, 135°); in 3D of its inclination to the z axis, in bands
    of equal solid angle. The gaps are cut into `bins` bins of equal pooled count (fewer, down to 2, if
    a cell would expect fewer than 5 gaps; gaps equal to 1e-9 of the largest |s| are ties and
    share a bin) and the sector × bin table of counts is tested for homogeneity with
    Pearson's χ² (no continuity correction,
    (sectors − 1)(bins − 1) degrees of freedom): a small p means P(s) differs between
    directions. Empty sectors (a lattice's missing directions) are left out. The χ² test takes
    the bonds as independent; neighbouring bonds are not quite, so the rate of p < α on
    isotropic packings is measured in ``tests/test_stats_measurements.py`` rather than assumed.

    Parameters
    ----------
    gaps : (M,) float64
        Gaps (any unit).
    angles : (M,) or (M, 2) float64
        Bond directions, rad (2D: any range, taken modulo π; 3D: (polar, azimuth)).
    sectors, bins : int
        Number of angular sectors (>= 2) and of gap bins.

    Returns
    -------
    float
        The p-value; 1 when every gap is the same, NaN with fewer than two occupied sectors or
        non-finite input.
    """
    sectors = _checks.integer(sectors, "isotropy sectors", 2, 360)
    bins = _checks.integer(bins, "isotropy bins", 2, 1000)
    s = np.asarray(gaps, np.float64)
    a = np.asarray(angles, np.float64)
    if s.size == 0 or a.shape[0] != s.size or not (np.isfinite(s).all() and np.isfinite(a).all()):
        return math.nan
    s = _tied(s, float(np.abs(s).max()))
    sector = bond_sectors(a, sectors)
    occupied = np.unique(sector)
    if occupied.size < 2:
        return math.nan
    cuts = np.unique(np.quantile(s, _isotropy_quantiles(bins, s.size, occupied.size)))
    return _homogeneity_p(_sector_table(s, sector, cuts, sectors))


def _tied(s: np.ndarray, scale: float) -> np.ndarray:
    """The gaps of :func:`isotropy_p` in units of 1e-9 of the largest |s| (`scale`), rounded:
    gaps equal but for rounding (a lattice's) are ties, not different values."""
    return np.round(s / (1e-9 * scale)) if scale > 0 else s


def _isotropy_quantiles(bins: int, size: int, occupied: int) -> np.ndarray:
    """The quantiles cutting the `size` gaps of :func:`isotropy_p` into bins, for `occupied` sectors."""
    bins = max(2, min(bins, size // (5 * occupied)))
    return np.linspace(0, 1, bins + 1)[1:-1]


def _sector_table(s: np.ndarray, sector: np.ndarray, cuts: np.ndarray, sectors: int) -> np.ndarray:
    """(sectors, cuts.size + 1) int64 counts of the gaps `s` by sector and gap bin (cut at `cuts`)."""
    column = np.searchsorted(cuts, s, side="right")
    table = np.bincount(sector * (cuts.size + 1) + column, minlength=sectors * (cuts.size + 1))
    return table.reshape(sectors, cuts.size + 1)


def _homogeneity_p(table: np.ndarray) -> float:
    """Pearson's χ² p-value of the sector × bin `table` (empty rows and columns left out; 1 with one bin)."""
    from scipy.stats import chi2_contingency

    table = table[table.sum(axis=1) > 0][:, table.sum(axis=0) > 0]
    if table.shape[1] < 2:
        return 1.0
    return float(chi2_contingency(table, correction=False).pvalue)


def measure(packing: Packing, *, region: Region | None = None, allow_overlaps: bool = False,
            tessellation=None) -> FrameStats:
    """Tessellate one packing (2D or 3D: its box's dimension) and measure its local statistics.

    Parameters
    ----------
    packing : Packing
    region : Region, optional
        Count only particles whose whole cell (or centre) lies inside; default: every particle
        with a non-empty cell.
    allow_overlaps : bool
        Measure a packing whose global fraction exceeds 1 or with more than
        :data:`MAX_EMPTY_FRACTION` of its cells empty, instead of refusing it.
    tessellation : Tessellation or Tessellation3D, optional
        The packing's Laguerre tessellation, if already built (of these particles in this
        box); default: :func:`granopack.tessellation.laguerre` of the packing.

    Returns
    -------
    FrameStats

    Raises
    ------
    InputError
        If the packing cannot be tessellated (e.g. two identical particles), or is implausible
        (see `allow_overlaps`), naming its file and frame.
    """
    if not isinstance(packing, Packing):
        raise InputError(f"measure() takes a granopack.io.Packing, got {type(packing).__name__}")
    if region is not None and not isinstance(region, Region):
        raise InputError(f"region must be a granopack.stats.Region or None, got {region!r}")
    pos, rad, box = packing.positions, packing.radii, packing.box
    n, dim = packing.n_particles, box.dim
    if tessellation is None:
        try:
            tessellation = laguerre(pos, rad, box)
        except InputError as exc:
            raise InputError(f"{packing.source.where()}{exc}", key=exc.key) from None
    elif getattr(tessellation, "box", None) != box or getattr(tessellation, "n_cells", None) != n:
        raise InputError(f"{packing.source.where()}the tessellation given is not of this packing's {n} particles "
                         f"in its box {box}", key="tessellation")
    tess = tessellation
    phi_global = float(particle_volumes(rad, dim).sum() / box.volume)
    if not allow_overlaps:
        _refuse_implausible(packing, phi_global, int(tess.empty.sum()))
    counted = ~tess.empty & packing.counted  # walls left out by io.select_types still bound the cells
    if region is not None:
        try:
            bounds = region.bounds(box)
        except InputError as err:  # a region too large for this frame's sheared box: say which frame
            raise InputError(f"{packing.source.where()}{err}", key=err.key) from None
        counted &= REGION_RULES[region.rule](tess, pos, rad, bounds)
    pairs = tess.pairs
    nb = tess.neighbour_counts
    d = box.minimum_image(np.take(pos, pairs[:, 1], axis=0) - np.take(pos, pairs[:, 0], axis=0))
    ends = pairs.ravel()
    if dim == 2:
        theta = np.arctan2(d[:, 1], d[:, 0])
        angles = _mod_pi(theta)  # as _bond_angles
        # hexatic order: exp(6iθ) = cos 6θ + i sin 6θ (bit for bit), the same seen from either end of a bond (θ + π)
        psi = (np.bincount(ends, np.repeat(np.cos(6.0 * theta), 2), minlength=n)
               + 1j * np.bincount(ends, np.repeat(np.sin(6.0 * theta), 2), minlength=n))
        with np.errstate(invalid="ignore", divide="ignore"):
            psi = np.where(nb > 0, psi / np.maximum(nb, 1), 0.0)
        q6_i = np.full(n, np.nan)
    else:
        angles = _bond_angles(d)
        psi = np.full(n, np.nan + 0j)
        q6_i = _local_q6(_bond_harmonics(angles), ends, nb)
    keep = counted[pairs[:, 0]] | counted[pairs[:, 1]]
    everyone = bool(keep.all())
    kp = pairs if everyone else pairs[keep]
    ids, types = packing.ids, packing.types
    swap = ids[kp[:, 0]] > ids[kp[:, 1]]
    if swap.any():  # each pair in the order of its ids (already so for ids ascending, as readers give them)
        kp = np.where(swap[:, None], kp[:, ::-1], kp)
    idx = np.flatnonzero(counted)
    volumes = tess.volumes
    with np.errstate(divide="ignore"):
        phi = particle_volumes(rad[idx], dim) / volumes[idx]
    return FrameStats(
        phi=readonly(phi),
        ids=readonly(ids[idx]),
        types=readonly(types[idx]),
        radii=readonly(rad[idx]),
        positions=readonly(pos[idx]),
        cell_volumes=readonly(volumes[idx]),
        neighbours=readonly(nb[idx].astype(np.int64)),
        psi6=readonly(psi[idx].astype(np.complex128)),
        q6_i=readonly(q6_i[idx]),
        gaps=readonly(tess.gaps if everyone else tess.gaps[keep]),
        gap_ids=readonly(ids[kp]),
        gap_types=readonly(types[kp].astype(np.int64, copy=False)),
        gap_radii=readonly(rad[kp].astype(np.float64, copy=False)),
        gap_angles=readonly(angles if everyone else angles[keep]),
        n_atoms=n,
        n_empty=int(tess.empty.sum()),
        r_small=float(rad.min()),
        phi_global=phi_global,
        box=box,
        timestep=packing.timestep,
        source=packing.source,
    )


def particle_volumes(radii, dim: int) -> np.ndarray:
    """(N,) float64: π r² of disks (`dim` 2) or (4/3) π r³ of spheres (`dim` 3), the numerator of φ_i
    (length unit² or length unit³)."""
    return ball_volumes(radii, dim)


def _mod_pi(theta: np.ndarray) -> np.ndarray:
    """``np.mod(theta, π)`` bit for bit, for angles in [−π, π] (arctan2's), three times as fast."""
    return np.where(theta < 0, theta + np.pi, np.where(theta == np.pi, 0.0, theta)) + 0.0  # + 0.0: no −0


def _bond_angles(d: np.ndarray) -> np.ndarray:
    """The directions of bond vectors `d` (M, d) as ``gap_angles``: (M,) angle to the x axis in
    [0, π) in 2D; (M, 2) (polar angle to z in [0, π/2], azimuth in [0, 2π)) of ±d with z >= 0 in 3D."""
    if d.shape[1] == 2:
        return _mod_pi(np.arctan2(d[:, 1], d[:, 0]))
    up = np.where((d[:, 2] < 0)[:, None], -d, d)
    polar = np.arctan2(np.hypot(up[:, 0], up[:, 1]), up[:, 2])
    return np.column_stack((polar, np.mod(np.arctan2(up[:, 1], up[:, 0]), 2.0 * np.pi)))


def _local_q6(harmonics: np.ndarray, ends: np.ndarray, neighbours: np.ndarray) -> np.ndarray:
    """(N,) q6_i of every particle from the :func:`_bond_harmonics` of its bonds (`ends`: the
    pairs raveled, each bond seen from both ends: Y_6m is even); NaN without neighbours."""
    n = neighbours.size
    both = np.repeat(harmonics, 2, axis=0)
    total = np.zeros(n)
    with np.errstate(invalid="ignore", divide="ignore"):
        for column in both.T:
            mean = (np.bincount(ends, column.real, minlength=n) + 1j * np.bincount(ends, column.imag, minlength=n))
            total += np.abs(mean / neighbours) ** 2
    return np.where(neighbours > 0, np.sqrt(total), np.nan)


def _refuse_implausible(packing: Packing, phi: float, n_empty: int) -> None:
    """Refuse a global fraction `phi` above 1 or too many empty cells: radii that cannot be these particles'."""
    kind, things = ("area", "disks") if packing.box.dim == 2 else ("volume", "spheres")
    if phi > 1.0:
        what = f"the global {kind} fraction is {phi:.4g} > 1"
    elif n_empty > MAX_EMPTY_FRACTION * packing.n_particles:
        what = (f"{n_empty} of {packing.n_particles} cells are empty (more than {MAX_EMPTY_FRACTION:.0%}: "
                f"{things} hidden by overlapping neighbours)")
    else:
        return
    raise InputError(f"{packing.source.where()}{what}; radii typed as diameters, or the wrong radius column? "
                     f"If the {things} really overlap this much, give --allow-overlaps (allow_overlaps=True)",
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
    gap_types : (M, 2) int64 or None
        Species (particle types) of each gap's two disks, as ``PooledStats.gap_types``.
    phi_types, phi_radii : (K,) int64, (K,) float64, or None
        Type and radius of each counted particle (``empirical-by-species`` maps types to radii).
    length_unit : str or None
        The length unit of gaps and radii (None if unknown).
    dim : int
        2 (disks) or 3 (spheres): the model must be of the same dimension.
    """

    gaps: np.ndarray
    r_small: float
    radii: np.ndarray
    weights: np.ndarray
    gap_types: np.ndarray | None = None
    phi_types: np.ndarray | None = None
    phi_radii: np.ndarray | None = None
    length_unit: str | None = None
    dim: int = 2


def _centres_inside(tess, positions, radii, bounds) -> np.ndarray:
    """(N,) whether each centre lies inside the region's box."""
    lo, hi = bounds
    return np.all((positions >= lo) & (positions <= hi), axis=1)


def _inside(tess, positions, radii, bounds) -> np.ndarray:
    """(N,) whether every corner of each cell lies inside the region's box (empty cells: False)."""
    lo, hi = bounds
    low, high = tess.cell_bounds()  # unwrapped around each centre; NaN rows for empty cells
    with np.errstate(invalid="ignore"):  # NaN extents of empty cells compare False
        return np.all(low >= lo, axis=1) & np.all(high <= hi, axis=1)


#: The rules of a :class:`Region`: ``rule(tess, positions, radii, (lo, hi)) -> (N,) bool``.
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
    phi_global : float
        Φ = Σ π r² / box area of the frame's disks (NaN when read from a file written before
        granopack recorded it).
    particles, pairs : (int, int)
        ``[start, stop)`` of this frame's samples in the pooled particle and pair arrays.
    """

    source: Provenance
    timestep: int | None
    box: Box
    n_atoms: int
    n_empty: int
    r_small: float
    phi_global: float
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


class _OfFrames:
    """What a pooled analysis knows from its ``frames`` (:class:`FrameInfo`) alone."""

    @property
    def n_frames(self) -> int:
        """Number of frames pooled."""
        return len(self.frames)

    @property
    def dim(self) -> int:
        """The dimension of the pooled frames, 2 or 3 (frames of one dimension are pooled)."""
        return self.frames[0].box.dim

    @property
    def n_empty(self) -> int:
        """Empty cells (disks hidden by overlapping neighbours), summed over the frames."""
        return sum(f.n_empty for f in self.frames)

    @property
    def phi_global(self) -> float:
        """Mean over the frames of each frame's global fraction Φ = Σ π r² / box area (2D), Σ (4/3) π r³ / box volume (3D)."""
        return _mean([f.phi_global for f in self.frames])

    @property
    def r_small(self) -> float:
        """r_S: the smallest radius of all particles of all frames (length unit)."""
        return min((f.r_small for f in self.frames), default=math.nan)

    def frame_phi(self, k: int) -> tuple[np.ndarray, float, float]:
        """The k-th frame's φ_i alone ((K_k,) float64, its counted particles) with their mean and
        population variance: ``frame(k).phi``, ``.phi_mean``, ``.phi_var`` bit for bit, without
        reading the frame's other samples (the per-frame series, the pooling warnings)."""
        phi = self._rows("phi", *self.frames[k].particles)
        return phi, _mean(phi), _var(phi)


@dataclass(frozen=True, eq=False)
class PooledStats(_OfFrames, _Moments):
    """Samples of many frames pooled into one ensemble (from :func:`pool` or :func:`analyze`).

    Attributes
    ----------
    phi : (K,) float64
        Every counted φ_i of every frame, frame after frame.
    phi_ids, phi_types : (K,) int64
        Particle id and species of each φ sample.
    phi_radii : (K,) float64
        Radius of each φ sample (length unit).
    positions : (K, d) float64
        Centre of each φ sample, d = 2 or 3 (length unit; NaN when read from a file written
        before granopack stored positions).
    cell_volumes : (K,) float64
        Laguerre cell V_i of each φ sample: its area in 2D (length unit²), volume in 3D (length unit³).
    neighbours : (K,) int64
        Neighbour count of each φ sample.
    psi6 : (K,) complex128
        Hexatic order of each φ sample (NaN in 3D).
    q6_i : (K,) float64
        Local Steinhardt order q6_i of each φ sample (3D; NaN in 2D).
    gaps : (M,) float64
        Every counted gap s of every frame (length unit).
    gap_ids, gap_types : (M, 2) int64
        Ids and species pair of each gap sample.
    gap_radii : (M, 2) float64
        Radii of the pair's particles, in the order of the ids (length unit; NaN when read
        from a file written before they were stored).
    gap_angles : (M,) or (M, 2) float64
        Bond direction of each pair, as ``FrameStats.gap_angles`` (NaN likewise).
    frames : tuple of FrameInfo
        Per frame: provenance, box, counts and the slices of its samples.
    length_unit : str or None
        The length unit of gaps and radii (None if unknown or if frames disagree).
    """

    phi: np.ndarray
    phi_ids: np.ndarray
    phi_types: np.ndarray
    phi_radii: np.ndarray
    positions: np.ndarray
    cell_volumes: np.ndarray
    neighbours: np.ndarray
    psi6: np.ndarray
    q6_i: np.ndarray
    gaps: np.ndarray
    gap_ids: np.ndarray
    gap_types: np.ndarray
    gap_radii: np.ndarray
    gap_angles: np.ndarray
    frames: tuple
    length_unit: str | None = None

    def _frames_of(self) -> list[tuple[slice, slice, bool]]:
        return [(slice(*f.particles), slice(*f.pairs), f.particles[1] - f.particles[0] == f.n_atoms - f.n_empty)
                for f in self.frames]

    @property
    def _particle_ids(self) -> np.ndarray:
        return self.phi_ids

    @property
    def _particle_radii(self) -> np.ndarray:
        return self.phi_radii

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
    def n_pairs(self) -> int:
        """Number of gap samples."""
        return int(self.gaps.size)

    @cached_property
    def large(self) -> np.ndarray:
        """(K,) bool: φ samples of large particles, r > (r_min + r_max) / 2 of the samples."""
        if self.phi_radii.size == 0:
            return np.zeros(0, bool)
        cut = 0.5 * (self.phi_radii.min() + self.phi_radii.max())
        return readonly(self.phi_radii > cut)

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

    def _rows(self, name: str, start: int, stop: int) -> np.ndarray:
        return getattr(self, name)[start:stop]

    def frame(self, k: int) -> FrameStats:
        """The samples of the k-th pooled frame as a :class:`FrameStats`."""
        info = self.frames[k]
        a, b = info.particles
        c, d = info.pairs
        return FrameStats(
            phi=self.phi[a:b], ids=self.phi_ids[a:b], types=self.phi_types[a:b], radii=self.phi_radii[a:b],
            positions=self.positions[a:b], cell_volumes=self.cell_volumes[a:b],
            neighbours=self.neighbours[a:b], psi6=self.psi6[a:b], q6_i=self.q6_i[a:b], gaps=self.gaps[c:d],
            gap_ids=self.gap_ids[c:d], gap_types=self.gap_types[c:d], gap_radii=self.gap_radii[c:d],
            gap_angles=self.gap_angles[c:d], n_atoms=info.n_atoms,
            n_empty=info.n_empty, r_small=info.r_small, phi_global=info.phi_global, box=info.box,
            timestep=info.timestep,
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
    names = ("phi", "ids", "types", "radii", "positions", "cell_volumes", "neighbours", "psi6", "q6_i", "gaps",
             "gap_ids", "gap_types", "gap_radii", "gap_angles")
    parts: dict[str, list] = {k: [] for k in names}
    infos, k0, p0 = [], 0, 0
    units = set()
    for f in frames:
        if not isinstance(f, FrameStats):
            raise InputError(f"pool() takes FrameStats, got {type(f).__name__}")
        if infos and f.dim != infos[0].box.dim:
            raise InputError(f"{f.source.where()}a {f.dim}D frame pooled with {infos[0].box.dim}D ones; "
                             "expected frames of one dimension")
        for k in names:
            parts[k].append(getattr(f, k))
        k1, p1 = k0 + f.phi.size, p0 + f.gaps.size
        infos.append(FrameInfo(source=f.source, timestep=f.timestep, box=f.box, n_atoms=f.n_atoms,
                               n_empty=f.n_empty, r_small=f.r_small, phi_global=f.phi_global, particles=(k0, k1),
                               pairs=(p0, p1)))
        units.add(f.source.length_unit)
        k0, p0 = k1, p1
    if not infos:
        raise InputError("no frames to pool; expected at least one")
    dim = infos[0].box.dim

    def cat(k, shape=(0,), dtype=np.float64):
        return readonly(np.concatenate(parts[k]) if parts[k] else np.empty(shape, dtype))

    return PooledStats(
        phi=cat("phi"), phi_ids=cat("ids"), phi_types=cat("types"), phi_radii=cat("radii"),
        positions=readonly(np.concatenate(parts["positions"]).reshape(-1, dim)), cell_volumes=cat("cell_volumes"),
        neighbours=cat("neighbours"), psi6=cat("psi6"), q6_i=cat("q6_i"), gaps=cat("gaps"),
        gap_ids=readonly(np.concatenate(parts["gap_ids"]).reshape(-1, 2)),
        gap_types=readonly(np.concatenate(parts["gap_types"]).reshape(-1, 2)),
        gap_radii=readonly(np.concatenate(parts["gap_radii"]).reshape(-1, 2)),
        gap_angles=readonly(np.concatenate(parts["gap_angles"]).reshape((-1,) if dim == 2 else (-1, 2))),
        frames=tuple(infos), length_unit=units.pop() if len(units) == 1 else None,
    )


#: Rows of each sample array that :class:`StreamedStats` reads at a time (≥ 8).
STREAM_CHUNK = 1 << 20


class StreamedStats(_OfFrames, _Summary):
    """Pooled statistics whose samples stay where they were written (an HDF5 file), read back in
    chunks: the same numbers as :class:`PooledStats` of the same frames, bit for bit, in memory
    bounded by `chunk` rows of a few arrays and one frame's ψ6, whatever the number of frames.

    Means and variances are NumPy's pairwise sums of the pooled arrays, taken over the same parts
    (:func:`_pairwise_sum`); the peaks' and the knee's histograms are sums of the chunks' counts;
    the quantiles of the knee and of the isotropy test are exact order statistics found in a few
    passes (:func:`_quantiles`); Q6 sums the same chunks of bonds as :class:`PooledStats`.

    Parameters
    ----------
    frames : sequence of FrameInfo
        Per frame, in analysis order; their ``particles`` and ``pairs`` ranges follow each other from 0.
    read : callable
        ``read(name, start, stop)``: rows ``[start, stop)`` (clipped to the rows there are) of the
        pooled array of :class:`PooledStats` attribute `name` (``phi``, ``phi_ids``, ..., ``gap_angles``),
        of its dtype and row shape.
    length_unit : str or None
        The length unit of gaps and radii.
    chunk : int
        Rows read at a time.

    Raises
    ------
    InputError
        Without frames.
    """

    def __init__(self, frames, read, *, length_unit: str | None = None, chunk: int = STREAM_CHUNK):
        if not frames:
            raise InputError("no frames to pool; expected at least one")
        self.frames = tuple(frames)
        self.length_unit = length_unit
        self._read = read
        self._chunk = _checks.integer(chunk, "chunk", 8)
        self._peak_cache: dict = {}  # bandwidth -> the peaks of _peaks (s_max_rs and s_max_rs_by_pair share the passes)

    @property
    def n_particles(self) -> int:
        """Number of φ samples."""
        return self.frames[-1].particles[1]

    @property
    def n_pairs(self) -> int:
        """Number of gap samples."""
        return self.frames[-1].pairs[1]

    def _rows(self, name: str, start: int, stop: int) -> np.ndarray:
        return self._read(name, start, stop)

    def frame(self, k: int) -> FrameStats:
        """The samples of the k-th frame as a :class:`FrameStats` (read now)."""
        info = self.frames[k]
        part, pair = (lambda name: self._read(name, *info.particles)), (lambda name: self._read(name, *info.pairs))
        return FrameStats(
            phi=part("phi"), ids=part("phi_ids"), types=part("phi_types"), radii=part("phi_radii"),
            positions=part("positions"), cell_volumes=part("cell_volumes"), neighbours=part("neighbours"),
            psi6=part("psi6"), q6_i=part("q6_i"), gaps=pair("gaps"), gap_ids=pair("gap_ids"),
            gap_types=pair("gap_types"), gap_radii=pair("gap_radii"), gap_angles=pair("gap_angles"),
            n_atoms=info.n_atoms, n_empty=info.n_empty, r_small=info.r_small, phi_global=info.phi_global,
            box=info.box, timestep=info.timestep, source=info.source)

    def pooled(self) -> PooledStats:
        """Every sample in memory, as :class:`PooledStats` (for figures, which draw every sample)."""
        return pool(self.frame(k) for k in range(self.n_frames))

    # chunked passes

    def _chunks(self, names: tuple, start: int = 0, stop: int | None = None) -> Iterator[tuple]:
        """The rows ``[start, stop)`` (default: all) of the arrays `names`, `chunk` rows at a time."""
        stop = (self.n_pairs if names[0].startswith("gap") else self.n_particles) if stop is None else stop
        for a in range(start, stop, self._chunk):
            yield tuple(self._read(name, a, min(a + self._chunk, stop)) for name in names)

    def _mean(self, name: str, size: int, transform=None) -> float:
        """``_mean(transform(array))`` of the pooled array `name` of `size` rows, bit for bit."""
        if not size:
            return math.nan
        f = (lambda x: x) if transform is None else transform
        return float(_pairwise_sum(lambda a, b: f(self._read(name, a, b)), 0, size, self._chunk) / size)

    def _var(self, name: str, size: int) -> float:
        """``_var(array)`` (``np.var``: the mean, then the mean of the squared deviations), bit for bit."""
        if not size:
            return math.nan
        mean = _pairwise_sum(lambda a, b: self._read(name, a, b), 0, size, self._chunk) / size

        def squares(a, b):
            d = self._read(name, a, b) - mean
            return d * d

        return float(_pairwise_sum(squares, 0, size, self._chunk) / size)

    def _finite(self, name: str) -> bool:
        return all(bool(np.isfinite(x).all()) for x, in self._chunks((name,)))

    @property
    def phi_mean(self) -> float:
        """φ̄ (as :attr:`PooledStats.phi_mean`)."""
        return self._mean("phi", self.n_particles)

    @property
    def phi_var(self) -> float:
        """σ² (as :attr:`PooledStats.phi_var`)."""
        return self._var("phi", self.n_particles)

    @property
    def s_mean_rs(self) -> float:
        """s̄ / r_S."""
        return self._mean("gaps", self.n_pairs) / self.r_small

    @property
    def s_std_rs(self) -> float:
        """std(s) / r_S (ddof = 0)."""
        return math.sqrt(self._var("gaps", self.n_pairs)) / self.r_small

    @property
    def n_mean(self) -> float:
        """n̄."""
        return self._mean("neighbours", self.n_particles, lambda x: x.astype(np.float64))

    @property
    def psi6_local(self) -> float:
        """Mean of |ψ6_i| (NaN in 3D)."""
        return self._mean("psi6", self.n_particles, np.abs) if self.dim == 2 else math.nan

    @property
    def q6_local(self) -> float:
        """Mean of q6_i (NaN in 2D)."""
        return self._mean("q6_i", self.n_particles) if self.dim == 3 else math.nan

    @property
    def psi6_global(self) -> float:
        """|Σ_i ψ6_i| / K per frame, pooled as the particle-weighted mean (one frame's ψ6 read at a time)."""
        if self.dim != 2:
            return math.nan
        total = sum(abs(self._read("psi6", *f.particles).sum()) for f in self.frames)
        return float(total / self.n_particles) if self.n_particles else math.nan

    @property
    def q6(self) -> float:
        """Q6 of each frame's bonds, pooled as the bond-weighted mean over frames."""
        m = self.n_pairs
        if m == 0 or not self._finite("gap_angles"):
            return math.nan
        starts = np.array([f.pairs[0] for f in self.frames], np.int64)
        sizes = np.diff(np.append(starts, m))
        starts, sizes = starts[sizes > 0], sizes[sizes > 0]
        runs = _q6_of_runs(lambda a, b: self._read("gap_angles", a, min(b, m)), starts, sizes)
        return float(np.sum(runs * sizes) / m)

    def p_z(self, threshold_rs: float = CONTACT_THRESHOLD_RS) -> float:
        """Fraction of the counted neighbour pairs with s < `threshold_rs` × r_S."""
        _checks.number(threshold_rs, "contact threshold", 0.0, lo_open=True)
        if not self.n_pairs:
            return math.nan
        below = sum(int(np.count_nonzero(s < threshold_rs * self.r_small)) for s, in self._chunks(("gaps",)))
        return float(np.float64(below) / self.n_pairs)

    def _theta_range(self) -> tuple[float, float]:
        lows, highs = [], []
        for f in self.frames:
            everyone = f.particles[1] - f.particles[0] == f.n_atoms - f.n_empty
            ids = None if everyone else self._read("phi_ids", *f.particles)
            for s, gid, radii in self._chunks(("gaps", "gap_ids", "gap_radii"), *f.pairs):
                counted = np.ones(gid.shape, bool) if everyone else np.isin(gid, ids)
                theta = granocentric_angles(s, radii, counted, dim=self.dim)
                if theta.size:
                    lows.append(theta.min())
                    highs.append(theta.max())
        if not lows:
            return math.nan, math.nan
        return float(np.min(lows) / math.pi), float(np.max(highs) / math.pi)

    def _kind_cut(self) -> float | None:
        """The radius above which a particle is large (as :meth:`PooledStats.pair_kinds`); None: kinds unknown."""
        if not self.n_particles or not self._finite("gap_radii"):
            return None
        lo = min(r.min() for r, in self._chunks(("phi_radii",)))
        hi = max(r.max() for r, in self._chunks(("phi_radii",)))
        return hi if lo == hi else 0.5 * (lo + hi)

    def _peaks(self, bandwidth_rs: float) -> dict:
        """:func:`gap_peak` of s / r_S over every pair (key ``None``) and per species pair (:data:`PAIRS`):
        the range in one pass, the histograms in a second."""
        _checks.number(bandwidth_rs, "peak bandwidth", 0.0, lo_open=True)
        if bandwidth_rs not in self._peak_cache:
            self._peak_cache[bandwidth_rs] = self._peaks_now(bandwidth_rs)
        return self._peak_cache[bandwidth_rs]

    def _peaks_now(self, bandwidth_rs: float) -> dict:
        cut = self._kind_cut()

        def parts():
            for s, radii in self._chunks(("gaps", "gap_radii")):
                s = s / self.r_small
                kinds = np.full(s.size, -1) if cut is None else (radii > cut).sum(axis=1)
                out = {None: s, **{name: s[kinds == k] for name, k in zip(PAIRS, (2, 1, 0))}}
                yield {key: v[np.isfinite(v)] for key, v in out.items()}

        ranges: dict = {}
        for chunk in parts():
            for key, v in chunk.items():
                if v.size:
                    ranges.setdefault(key, []).append((v.min(), v.max(), v.size))
        bins = {key: _density_bins(min(r[0] for r in rs), max(r[1] for r in rs), bandwidth_rs)
                for key, rs in ranges.items()}
        counts = {key: 0 for key in bins}
        for chunk in parts():
            for key in bins:
                counts[key] = counts[key] + np.histogram(chunk[key], **bins[key])[0]
        peaks = {key: _peak(*_smoothed(counts[key], sum(r[2] for r in ranges[key]), bandwidth_rs, **bins[key]))
                 for key in bins}
        return {key: peaks.get(key, math.nan) for key in (None, *PAIRS)}

    def s_max_rs(self, bandwidth_rs: float = PEAK_BANDWIDTH_RS) -> float:
        """The peak of P(s / r_S) over every counted pair."""
        return self._peaks(bandwidth_rs)[None]

    def s_max_rs_by_pair(self, bandwidth_rs: float = PEAK_BANDWIDTH_RS) -> dict:
        """The peak of P(s / r_S) of each species pair (NaN for a pair that does not occur)."""
        peaks = self._peaks(bandwidth_rs)
        return {name: peaks[name] for name in PAIRS}

    def s_knee_rs(self) -> float:
        """The knee of P(s / r_S) (:func:`gap_knee`)."""
        def selected():
            for s, in self._chunks(("gaps",)):
                s = s / self.r_small
                yield s[np.isfinite(s) & (s >= KNEE_FROM_RS)]

        n = sum(s.size for s in selected())
        if n < 50:
            return math.nan
        edges = _knee_edges(float(_quantiles(selected, n, KNEE_QUANTILE, self._chunk)), KNEE_FROM_RS, KNEE_BIN_RS)
        if edges is None:
            return math.nan
        return _knee_of(sum(np.histogram(s, bins=edges)[0] for s in selected()), edges)

    def isotropy_p(self, sectors: int = ISOTROPY_SECTORS) -> float:
        """p-value of the isotropy test of P(s) (:func:`isotropy_p`)."""
        sectors = _checks.integer(sectors, "isotropy sectors", 2, 360)
        if not self.n_pairs or not (self._finite("gaps") and self._finite("gap_angles")):
            return math.nan
        scale = float(max(np.abs(s).max() for s, in self._chunks(("gaps",))))
        occupied = np.unique(np.concatenate([np.unique(bond_sectors(a, sectors))
                                             for a, in self._chunks(("gap_angles",))]))
        if occupied.size < 2:
            return math.nan

        def tied():
            for s, in self._chunks(("gaps",)):
                yield _tied(s, scale)

        qs = _isotropy_quantiles(ISOTROPY_BINS, self.n_pairs, occupied.size)
        cuts = np.unique(_quantiles(tied, self.n_pairs, qs, self._chunk))
        table = sum(_sector_table(_tied(s, scale), bond_sectors(a, sectors), cuts, sectors)
                    for s, a in self._chunks(("gaps", "gap_angles")))
        return _homogeneity_p(table)


def _pairwise_sum(read, start: int, n: int, chunk: int):
    """``np.add.reduce`` of the `n` float64 values ``read(start, start + n)``, bit for bit, reading
    at most `chunk` of them at a time: NumPy sums a contiguous array pairwise, halving it (at
    multiples of 8) down to blocks of at most 128 values, so every part of that halving is summed
    by NumPy alone exactly as within the whole (``tests/test_stats_streamed.py`` checks it); a
    block of at most 128 values is read whole, whatever `chunk`."""
    if n <= max(chunk, 128):
        return np.add.reduce(read(start, start + n))
    half = n // 2
    half -= half % 8
    return _pairwise_sum(read, start, half, chunk) + _pairwise_sum(read, start + half, n - half, chunk)


#: Bits of a value's sort key that one pass of :func:`_order_statistics` fixes.
_DIGIT = 16
_MAGNITUDE = np.int64(0x7FFFFFFFFFFFFFFF)
_SIGN = np.uint64(1 << 63)


def _sort_keys(x: np.ndarray) -> np.ndarray:
    """uint64 keys in the order of the float64 values `x` (no NaN; −0.0 as 0.0)."""
    k = (np.asarray(x, np.float64) + 0.0).view(np.int64)
    return np.where(k < 0, k ^ _MAGNITUDE, k).view(np.uint64) ^ _SIGN


def _from_keys(u: np.ndarray) -> np.ndarray:
    """The float64 values of the keys `u` (:func:`_sort_keys`)."""
    k = (np.asarray(u, np.uint64) ^ _SIGN).view(np.int64)
    return np.where(k < 0, k ^ _MAGNITUDE, k).view(np.float64)


def _order_statistics(chunks, n: int, ranks, limit: int = STREAM_CHUNK) -> dict:
    """``{rank: the value of that 0-based rank in the sorted values}`` of the `n` finite float64
    values that ``chunks()`` yields (an iterator of arrays, made anew for each pass).

    A radix selection on the values' sort keys: each pass over the values fixes 16 more bits
    of every wanted key (by a histogram of the candidates' next 16 bits); once at most `limit`
    candidates remain they are kept and sorted. At most 5 passes; memory: 2¹⁶ counts per
    wanted rank and `limit` values.
    """
    todo = {int(r): (0, 64, 0, n) for r in ranks}  # rank: key prefix, bits below it, values below it, candidates
    found = {}
    while todo:
        groups: dict = {}
        for r, state in todo.items():
            groups.setdefault(state, []).append(r)
        kept = {g: [] for g in groups if g[3] <= limit}
        hist = {g: np.zeros(1 << _DIGIT, np.int64) for g in groups if g not in kept}
        for x in chunks():
            u = _sort_keys(x)
            for g in groups:
                prefix, free = g[0], g[1]
                sel = u if free == 64 else u[(u >> np.uint64(free)) == np.uint64(prefix)]
                if g in kept:
                    kept[g].append(sel)
                else:
                    digits = (sel >> np.uint64(free - _DIGIT)) & np.uint64((1 << _DIGIT) - 1)
                    hist[g] += np.bincount(digits.astype(np.intp), minlength=1 << _DIGIT)
        todo = {}
        for g, rs in groups.items():
            prefix, free, below, _ = g
            if g in kept:
                keys = np.sort(np.concatenate(kept[g]))
                found.update({r: keys[r - below] for r in rs})
                continue
            cum = np.cumsum(hist[g])
            for r in rs:
                digit = int(np.searchsorted(cum, r - below, side="right"))
                state = ((prefix << _DIGIT) | digit, free - _DIGIT, below + (int(cum[digit - 1]) if digit else 0),
                         int(hist[g][digit]))
                if state[1] == 0:
                    found[r] = np.uint64(state[0])
                else:
                    todo[r] = state
    return {r: float(_from_keys(np.array([u], np.uint64))[0]) for r, u in found.items()}


def _quantiles(chunks, n: int, q, limit: int = STREAM_CHUNK):
    """``np.quantile(values, q)`` (its default linear interpolation) of the `n` finite values
    that ``chunks()`` yields, without holding them: the order statistics on either side of each
    quantile (:func:`_order_statistics`), interpolated as NumPy does. A float for a float `q`."""
    qs = np.asarray(q, np.float64)
    virtual = (n - 1) * qs.ravel()
    previous = np.floor(virtual)
    above = virtual >= n - 1
    lower = np.where(above, n - 1, previous).astype(np.intp)
    upper = np.where(above, n - 1, previous + 1).astype(np.intp)
    gamma = virtual - np.where(above, -1.0, previous)  # NumPy's: the index below, -1 past the last value
    values = _order_statistics(chunks, n, np.union1d(lower, upper), limit)
    a = np.array([values[i] for i in lower])
    b = np.array([values[i] for i in upper])
    diff = b - a
    out = a + diff * gamma
    high = gamma >= 0.5
    out[high] = (b - diff * (1 - gamma))[high]
    return float(out[0]) if qs.ndim == 0 else out.reshape(qs.shape)


#: The integer samples a worker sends in the narrowest integer type that holds them (int64 again on arrival).
_NARROWED = ("ids", "types", "neighbours", "gap_ids", "gap_types")
#: The samples that do not apply in a dimension (all NaN there), left out of what a worker sends.
_UNUSED = {2: "q6_i", 3: "psi6"}


#: Bytes of samples above which a worker given a spool folder saves a frame's samples there
#: rather than sending them through the pool's pipe: a large frame (10⁶ disks: 270 MB) then has
#: no pickled copy on either side; a small one (10⁴ disks: 2.7 MB) costs the parent less through
#: the pipe than fourteen files mapped, read and unmapped.
SPOOL_BYTES = 1 << 23


def _measure_task(args):
    """A worker's frame: read it (a Deferred) if the parent did not, measure it, and send the
    result compactly (:func:`_packed`), or with a `spool` folder and more than
    :data:`SPOOL_BYTES` of samples, saved there (:func:`_spooled`)."""
    item, region, allow_overlaps, spool = args
    packing = item.load() if isinstance(item, Deferred) else item
    stats = measure(packing, region=region, allow_overlaps=allow_overlaps)
    if spool is not None and sum(getattr(stats, name).nbytes for name in _SAMPLES) > SPOOL_BYTES:
        return _spooled(stats, spool)
    return _packed(stats)


#: The sample arrays of a FrameStats (what :func:`_spooled` saves).
_SAMPLES = ("phi", "ids", "types", "radii", "positions", "cell_volumes", "neighbours", "psi6", "q6_i", "gaps",
            "gap_ids", "gap_types", "gap_radii", "gap_angles")


def _spooled(stats: FrameStats, folder: str) -> FrameStats:
    """`stats` with each sample array saved to a ``.npy`` file in `folder` and replaced by its
    path: what goes back to the parent is a few hundred bytes, not the samples pickled (no
    pickled copy in the worker or the parent); :func:`_unspooled` maps them back."""
    import tempfile

    fd, base = tempfile.mkstemp(dir=folder, prefix="frame-")
    os.close(fd)
    paths = {}
    for name in _SAMPLES:
        paths[name] = f"{base}.{name}.npy"
        np.save(paths[name], getattr(stats, name))
    os.unlink(base)
    return replace(stats, **paths)


def _received(stats: FrameStats) -> FrameStats:
    """The FrameStats a worker sent (:func:`_measure_task`), as :func:`measure` returned it:
    :func:`_unspooled` if it came as files, else :func:`_unpacked`."""
    return _unspooled(stats) if isinstance(stats.phi, str) else _unpacked(stats)


def _unspooled(stats: FrameStats) -> FrameStats:
    """The FrameStats a worker spooled (:func:`_spooled`), its arrays memory-mapped read-only
    from the files, which are removed at once (the mappings keep them until they are dropped)."""
    arrays = {}
    for name in _SAMPLES:
        path = getattr(stats, name)
        arrays[name] = np.load(path, mmap_mode="r")
        os.unlink(path)
    return replace(stats, **arrays)


def _packed(stats: FrameStats) -> FrameStats:
    """`stats` with its integer samples narrowed and the inapplicable ones (NaN) left out: a
    third less to pickle between processes; :func:`_unpacked` restores it exactly."""
    narrow = {}
    for name in _NARROWED:
        a = getattr(stats, name)
        if a.size:
            narrow[name] = a.astype(np.promote_types(np.min_scalar_type(a.min()), np.min_scalar_type(a.max())))
    return replace(stats, **narrow, **{_UNUSED[stats.dim]: None})


def _unpacked(stats: FrameStats) -> FrameStats:
    """The FrameStats a worker packed (:func:`_packed`), as :func:`measure` returned it."""
    unused = _UNUSED[stats.dim]
    nan = np.full(stats.phi.size, np.nan, np.complex128 if unused == "psi6" else np.float64)
    return replace(stats, **{name: readonly(getattr(stats, name).astype(np.int64)) for name in _NARROWED},
                   **{unused: readonly(nan)})


def measure_many(packings: Iterable[Packing], *, region: Region | None = None, jobs: int = 1,
                 progress: bool = False, total: int | None = None,
                 allow_overlaps: bool = False, spool: str | None = None) -> Iterator[FrameStats]:
    """:func:`measure` each packing, in order, with `jobs` worker processes (`region` and
    `allow_overlaps` as :func:`measure` takes them).

    With a `spool` folder, the workers save the samples of each frame larger than
    :data:`SPOOL_BYTES` there (``.npy`` files, removed as soon as this process has mapped them)
    instead of pickling them back: the FrameStats of such a frame then holds read-only memory
    maps, and neither side holds a pickled copy of it.

    Packings are read lazily and at most ``jobs + 1`` frames are in flight (each worker busy, one
    frame queued; a result waiting for an earlier frame is held by this process), so memory stays
    bounded for any number of frames. An item may also be a :class:`granopack.io.frames.Deferred`
    (``read_packings(..., deferred=True)``): the worker reads that frame itself, so that the
    parent only scans where frames start; the frames of one file must then come out in one
    dimension (:func:`granopack.io.text.one_dimension`, checked here). With ``progress=True`` a
    tqdm bar goes to stderr.
    """
    if not (isinstance(jobs, (int, np.integer)) and jobs >= 1):
        raise InputError(f"jobs must be an integer >= 1, got {jobs!r}")
    bar = None
    if progress:
        from tqdm import tqdm

        tqdm.monitor_interval = 0  # no monitor thread: worker processes are forked
        bar = tqdm(total=total, unit="frame", desc="analyze", leave=False)
    try:
        for stats in one_dimension(_measured(packings, region, jobs, allow_overlaps, spool)):
            yield stats
            del stats  # not held while the next frame comes
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()


def _measured(packings, region, jobs: int, allow_overlaps: bool, spool: str | None) -> Iterator[FrameStats]:
    """The FrameStats of `packings` (Packings or Deferreds), in order, measured here (`jobs` 1)
    or by `jobs` worker processes, at most ``jobs + 1`` frames in flight, the large ones sent
    back through files in `spool` if given (their arrays then memory-mapped)."""
    if jobs == 1:
        for p in packings:
            packing = p.load() if isinstance(p, Deferred) else p
            yield measure(packing, region=region, allow_overlaps=allow_overlaps)
        return
    import multiprocessing

    ctx = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else None)
    with ProcessPoolExecutor(max_workers=int(jobs), mp_context=ctx, initializer=release_signals) as executor:
        pending: deque = deque()
        try:
            for k, p in enumerate(packings):
                with signals_held() if k == 0 else nullcontext():  # the first submit forks the workers
                    pending.append(executor.submit(_measure_task, (p, region, allow_overlaps, spool)))
                while len(pending) > jobs:
                    yield _received(pending.popleft().result())
            while pending:
                yield _received(pending.popleft().result())
        finally:
            for fut in pending:
                fut.cancel()


def analyze(packings: Iterable[Packing], *, region: Region | None = None, jobs: int = 1,
            progress: bool = False, total: int | None = None, allow_overlaps: bool = False) -> PooledStats:
    """Measure every packing and pool the samples: the whole ensemble analysis in one call.

    Parameters
    ----------
    packings : iterable of Packing or Deferred
        E.g. ``granopack.io.read_lammps_dump(path)``; consumed lazily. With ``jobs > 1``,
        ``read_lammps_dump(path, deferred=True)`` lets the workers read the frames themselves.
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
    frames: list[FrameStats] = []
    analyze_into(frames.append, packings, region=region, jobs=jobs, progress=progress, total=total,
                 allow_overlaps=allow_overlaps)
    return pool(frames)


def analyze_into(add, packings: Iterable[Packing], *, region: Region | None = None, jobs: int = 1,
                 progress: bool = False, total: int | None = None, allow_overlaps: bool = False,
                 spool: str | None = None) -> None:
    """:func:`analyze` without pooling in memory: each frame's :class:`FrameStats` is handed to
    ``add(stats)`` as it comes, in order (``granopack analyze``: ``store.AnalysisWriter.add``,
    which appends it to the HDF5 file; then ``writer.stats()`` is the pooled analysis).

    Parameters as :func:`analyze`, and `spool` as :func:`measure_many` (``add`` must keep the
    arrays of the FrameStats it is given, memory maps of a large frame, no longer than a bounded
    number of bytes: ``AnalysisWriter`` gathers at most 16 MiB); warns as :func:`analyze` does
    (:class:`OverlapWarning`, once).
    """
    above = counted = 0
    for stats in measure_many(packings, region=region, jobs=jobs, progress=progress, total=total,
                              allow_overlaps=allow_overlaps, spool=spool):
        add(stats)
        above += int(np.count_nonzero(stats.phi > 1.0))
        counted += stats.phi.size
        del stats  # not held while the next frame comes
    if above:
        warnings.warn(f"{above} of {counted} local area fractions phi_i exceed 1 (overlapping disks)",
                      OverlapWarning, stacklevel=2)


def default_jobs() -> int:
    """Cores available to this process."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1
