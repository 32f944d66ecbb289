"""The granocentric model in 2D and 3D: Monte Carlo with any discrete P(r) and any gap law P(s).

Puckett, Lechenault & Daniels, PRE 83, 041301 (2011), section "Model", after Clusel et al.
(2009) and Corwin et al. (2010). A central disk of radius r_c is drawn from P(r); neighbours
(r_j from P(r), edge-to-edge gap s_j from P(s)) are added one at a time, each occupying the angle

    Θ_j = 2 arcsin(r_j / (r_j + r_c + s_j))                                  (Eq. 1)

until the next one would make ΣΘ exceed Θ_c = 2π; that one is rejected and the n accepted ones
are kept. The leftover Θ_ex = 2π − Σ_1^n Θ_j is redistributed (``redistribute``):

- ``"paper"`` (default): Θ̃_j = Θ_j (1 + Θ_ex / Θ_c), Eq. 3 exactly as printed. Its angles sum
  to 2π − Θ_ex² / 2π, not to 2π (see ``docs/model.md``);
- ``"exact"``: Θ̃_j = Θ_j · 2π / ΣΘ, which does sum to 2π;
- ``"none"``: Θ̃_j = Θ_j.

Each neighbour contributes ``a_j² tan(Θ̃_j / 2)`` to the cell area (Eq. 4) with ``a_j`` the
distance from the centre to the cell boundary (``construction``): ``"half"`` (default) the
half-gap distance r_c + s_j/2, or ``"radical"`` the Voronoi-like distance
((r_c+r_j+s_j)² + r_c² − r_j²) / (2 (r_c+r_j+s_j)). Then φ = π r_c² / Σ_j a_j² tan(Θ̃_j/2).

Floating point: neighbours are accepted while ΣΘ ≤ Θ_c + `ANGLE_TOL`. Six touching equal disks
occupy exactly 2π in exact arithmetic, but 6 × fl(2 arcsin(1/2)) summed in float64 can exceed
fl(2π) by an ulp (~1e-15); the tolerance of 1e-9 rad is far above that round-off and far below
any angle that matters (a neighbour of radius r at gap s subtends ~2r/s rad, so 1e-9 rad is a
neighbour ~1e9 radii away).

The sampler is vectorised: every sample draws a block of B neighbours at once, the running sum
decides how many of them fit, and a sample that accepts its whole block is *extended* with a
further, shorter block of ⌈B/4⌉ (never redrawn: redrawing would bias P(n) against long rows),
until one is not accepted whole.
Neighbours drawn after the rejected one are discarded, which leaves the accepted sequence an
i.i.d. sequence stopped at the first overflow, exactly as in the one-at-a-time process.

In 3D (``dim=3``, :data:`GEOMETRIES`) a central sphere is surrounded the same way with solid
angles: a neighbour at gap s_j subtends the cone tangent to it, of half-angle
α_j = arcsin(r_j / (r_c + r_j + s_j)) and solid angle Ω_j = 2π (1 − cos α_j); neighbours are
accepted while ΣΩ ≤ Ω_c = 4π; Ω_ex is redistributed by the same three rules; and neighbour j
contributes the right circular cone of solid angle Ω̃_j closed by the plane at distance a_j,
(π/3) a_j³ tan² α̃_j with cos α̃_j = 1 − Ω̃_j / 2π (the 3D counterpart of the 2D triangle
a_j² tan(Θ̃_j/2)). Then φ = (4/3)π r_c³ / Σ_j (π/3) a_j³ tan² α̃_j. See ``docs/model.md`` for
which steps are choices and for the kissing number.

This module needs nothing but NumPy; the compiled `granopack._granocentric`, when built, does
the arithmetic per neighbour in one pass, bit for bit as the NumPy path (`SAMPLERS`).
"""
from __future__ import annotations

import itertools
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from . import _checks, _trig
from ._constants import PAPER_RADII, PAPER_WEIGHTS
from .errors import InputError
from .families import Contact, Delta, Empirical, EmpiricalBySpecies, Exponential, PairTable, _Gaps, family as _family, sweep_families

try:  # the sampler's arithmetic per neighbour in one pass; bit for bit the NumPy path's
    from . import _granocentric as _kernel
except ImportError:  # built without a compiler: the NumPy path
    _kernel = None

__all__ = [
    "ANGLE_TOL",
    "CONSTRUCTIONS",
    "DIMENSIONS",
    "GEOMETRIES",
    "Contact",
    "Delta",
    "Empirical",
    "EmpiricalBySpecies",
    "Exponential",
    "Geometry",
    "ModelResult",
    "OMEGA_C",
    "PAPER_RADII",
    "PAPER_WEIGHTS",
    "REDISTRIBUTIONS",
    "Sweep",
    "THETA_C",
    "dim_key",
    "moments",
    "simulate",
    "size_distribution",
    "sweep",
]

#: Angular space around a disk in 2D, radians.
THETA_C = 2.0 * math.pi
#: Angular space around a sphere in 3D, steradians.
OMEGA_C = 4.0 * math.pi
#: Absolute tolerance (radians, or steradians in 3D) on ΣΘ ≤ Θ_c: a neighbour is accepted while
#: the running sum is at most Θ_c + ANGLE_TOL. See the module docstring.
ANGLE_TOL = 1e-9

#: Most neighbours a cell may be expected to need (gaps ~300 times the radii): beyond, a cell
#: takes unbounded time and memory to fill its 2π (the model is meant for gaps ~ the radii).
MAX_EXPECTED_NEIGHBOURS = 1000

#: Most samples per independent random stream (fewer for cells with many neighbours,
#: `_chunk_rows`); the output for a seed does not depend on `jobs`.
_CHUNK = 4096


# --------------------------------------------------------------------------------------------
# the dimension: angular space, the angle of a neighbour, the cell part it contributes
# --------------------------------------------------------------------------------------------

def _disk_angles(rj: np.ndarray, d: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """α_j = Θ_j / 2 = arcsin(r_j / d) (half of Eq. 1), rad; ``d = r_c + r_j + s_j``; the
    arcsine is fdlibm's (`granopack._trig`, the compiled kernel's twin).

    Written into `out` if given (`d` is left as it was). The sampler sums half-angles against
    π: halving is exact in floating point, so the running sums are exactly half of those of the
    Θ_j and accept the same neighbours.
    """
    alpha = np.divide(rj, d, out=out)
    return _trig.asin(alpha, out=alpha)


def _sphere_angles(rj: np.ndarray, d: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """u_j = Ω_j / 2π = 1 − cos α_j with sin α_j = r_j / d: the cone tangent to the neighbour.

    Computed as x² / (1 + √(1 − x²)), x = r_j / d, which has no cancellation for far
    neighbours (small x). Written into `out` if given; `d` is overwritten (the scratch).
    """
    x2 = np.divide(rj, d, out=out)
    x2 *= x2
    c = np.subtract(1.0, x2, out=d)
    np.sqrt(c, out=c)
    c += 1.0
    x2 /= c
    return x2


def _square(a: np.ndarray, out: np.ndarray) -> np.ndarray:
    """a², into `out`."""
    return np.multiply(a, a, out=out)


def _cube(a: np.ndarray, out: np.ndarray) -> np.ndarray:
    """a³ (a · a, then · a), into `out` (not `a`)."""
    np.multiply(a, a, out=out)
    out *= a
    return out


def _column_sums(a: np.ndarray) -> np.ndarray:
    """Σ_i a[i] of a (B, rows) array, row after row in order, whatever its shape (``sum(axis=0)``
    sums a single column pairwise): the order the compiled kernel sums in."""
    out = a[0].copy()
    for row in a[1:]:
        out += row
    return out


def _triangles(alpha: np.ndarray, factor: np.ndarray, a2: np.ndarray, widest: bool) -> tuple[np.ndarray, float]:
    """Σ_j a_j² tan(Θ̃_j / 2) per sample, Θ̃_j / 2 = factor α_j (Eqs. 3, 4), and, if `widest`,
    the widest Θ̃_j / 2 (else 0).

    `alpha`, `a2`: (B, rows), `alpha` overwritten; `factor`: (rows,). Rejected neighbours have
    α = 0.
    """
    alpha *= factor
    wide = float(alpha.max()) if widest else 0.0
    _trig.tan(alpha, out=alpha)  # fdlibm's, as the compiled kernel's
    alpha *= a2
    return _column_sums(alpha), wide


def _cones(u: np.ndarray, factor: np.ndarray, a3: np.ndarray, widest: bool) -> tuple[np.ndarray, float]:
    """Σ_j (π/3) a_j³ tan² α̃_j per sample, and, if `widest`, the widest 1 − cos α̃_j = Ω̃_j / 2π.

    The right circular cone of solid angle Ω̃_j = 2π factor u_j, apex at the centre, closed by
    the plane at distance a_j. With c = cos α̃ = 1 − factor u, tan² α̃ = 1/c² − 1, so the sum is
    Σ a³/c² − Σ a³ (no trigonometry; a rejected neighbour has c = 1 and adds nothing; the
    difference costs a few ulps of the cell volume). Shapes as :func:`_triangles`; widest >= 1
    (an unbounded cone) is the caller's to refuse.
    """
    u *= factor
    wide = float(u.max()) if widest else 0.0
    np.subtract(1.0, u, out=u)
    u *= u
    with np.errstate(divide="ignore", invalid="ignore"):
        np.divide(a3, u, out=u)
    out = _column_sums(u)
    out -= _column_sums(a3)
    out *= math.pi / 3.0
    return out, wide


def _disk_phi(rc: np.ndarray, area: np.ndarray) -> np.ndarray:
    """φ = π r_c² / V."""
    return math.pi * rc * rc / area


def _sphere_phi(rc: np.ndarray, volume: np.ndarray) -> np.ndarray:
    """φ = (4/3) π r_c³ / V."""
    return (4.0 * math.pi / 3.0) * rc * rc * rc / volume


@dataclass(frozen=True)
class Geometry:
    """What the model needs to know of the dimension (one declaration per dimension in
    :data:`GEOMETRIES`; the sampler never tests the dimension itself).

    Angles are summed in the geometry's own unit (2D: half-angles Θ/2 in rad; 3D: Ω / 2π), so
    that no pass over the neighbours is spent on a constant factor.

    Attributes
    ----------
    dim : int
    budget : float
        The angular space around the centre in the sampler's unit: π (= Θ_c / 2) in 2D, 2
        (= Ω_c / 2π) in 3D; ``budget * unit`` is Θ_c (`THETA_C`, `OMEGA_C`).
    unit : float
        Radians (2D) or steradians (3D) per sampler unit: 2 and 2π.
    angle : callable
        ``angle(r_j, d, out=None) -> u_j`` in that unit, ``d = r_c + r_j + s_j``, (B, rows)
        arrays (`d` may be overwritten).
    power : callable
        ``power(a, out) -> a**dim`` of the boundary distances, written into `out`.
    parts : callable
        ``parts(u, factor, a**dim, widest) -> (cell measure per sample, widest)``: Σ_j of each
        neighbour's part of the cell (area or volume) with the redistributed angles
        factor · u_j, and, if asked, the largest of them, which must stay below `bound`.
    phi : callable
        ``phi(r_c, V) -> φ``.
    bound : float
    unbounded : callable
        ``unbounded(widest) -> str``: what reached the bound, for the error message.
    safe_ratio : float
        Below about this radius ratio no cell reaches the bound (for the error message).
    """

    dim: int
    budget: float
    unit: float
    angle: Callable[[np.ndarray, np.ndarray], np.ndarray]
    power: Callable[[np.ndarray], np.ndarray]
    parts: Callable[[np.ndarray, np.ndarray, np.ndarray, bool], tuple[np.ndarray, float]]
    phi: Callable[[np.ndarray, np.ndarray], np.ndarray]
    bound: float
    unbounded: Callable[[float], str]
    safe_ratio: float


#: The model in each dimension: 2D disks (the paper's Eqs. 1–4) and 3D spheres (solid angles).
GEOMETRIES: dict[int, Geometry] = {
    2: Geometry(2, math.pi, 2.0, _disk_angles, _square, _triangles, _disk_phi, 0.5 * math.pi,
                lambda w: f"a redistributed neighbour angle reached {2 * w:.6g} rad >= π, where the "
                          f"half-plane cell is unbounded", 6.0),
    3: Geometry(3, 2.0, 2.0 * math.pi, _sphere_angles, _cube, _cones, _sphere_phi, 1.0,
                lambda w: f"a redistributed neighbour solid angle reached {2 * math.pi * w:.6g} sr >= 2π, where "
                          f"its cone is unbounded", 15.0),
}
#: The dimensions the model knows.
DIMENSIONS = tuple(GEOMETRIES)


# --------------------------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------------------------

def dim_key(dim: int) -> dict[str, int]:
    """``{"dim": dim}`` for a 3D result, nothing for a 2D one (2D outputs keep their keys)."""
    return {} if dim == 2 else {"dim": dim}


def _errors(m: int, var: float, m4: float, n_var: float) -> dict[str, float]:
    """The standard errors of independent samples (NaN for m < 2): σ/√m, √((m₄ − σ⁴)/m), std(n)/√m."""
    if m < 2:
        return {"phi_mean_se": math.nan, "phi_var_se": math.nan, "n_mean_se": math.nan}
    return {"phi_mean_se": math.sqrt(var / m), "phi_var_se": math.sqrt(max(m4 - var * var, 0.0) / m),
            "n_mean_se": math.sqrt(max(n_var, 0.0) / m)}


def moments(phi: np.ndarray, n: np.ndarray) -> dict[str, float]:
    """φ̄, σ² (population variance) and n̄ of samples `phi`, `n` ((M,) arrays), with the standard
    errors of independent samples: ``phi_mean_se`` = σ / √M, ``phi_var_se`` = √((m₄ − σ⁴) / M),
    ``n_mean_se`` (NaN for M < 2). For measured cells, which are correlated, a lower bound."""
    m = phi.size
    mean = float(phi.mean())
    dev = phi - mean
    dev *= dev
    var = float(dev.mean())
    dev *= dev
    return {"phi_mean": mean, "phi_var": var, "n_mean": float(n.mean()),
            **_errors(m, var, float(dev.mean()), float(n.var()))}


#: The fixed bins of P(φ), decided before any sample is drawn: PHI_BINS bins of width 2⁻¹² on
#: [0, PHI_TOP). Every φ the model can give lies there (``docs/model.md``: φ ≤ Θ_c / ΣΘ̃ < 2),
#: and a bin edge k · 2⁻¹² is exact in float64, so a sample's bin is ⌊φ · 2¹²⌋ exactly.
PHI_TOP = 2.0
PHI_BINS = 8192
_PHI_SCALE = PHI_BINS / PHI_TOP
#: P(φ) is kept by central radius for at most this many radii (the bins cost 64 kB per radius).
BY_RADIUS_MAX = 64


def _merge_moments(a: tuple, b: tuple) -> tuple:
    """(m, mean, M2, M3, M4) of two sets of samples from those of each (Pébay 2008; M_k: the sum
    of the k-th powers of the deviations from the mean)."""
    na, ma, m2a, m3a, m4a = a
    nb, mb, m2b, m3b, m4b = b
    if na == 0:
        return b
    n = na + nb
    delta = mb - ma
    dn = delta / n
    m4 = (m4a + m4b + delta * dn ** 3 * na * nb * (na * na - na * nb + nb * nb)
          + 6.0 * dn * dn * (na * na * m2b + nb * nb * m2a) + 4.0 * dn * (na * m3b - nb * m3a))
    m3 = m3a + m3b + delta * dn * dn * na * nb * (na - nb) + 3.0 * dn * (na * m2b - nb * m2a)
    return n, ma + dn * nb, m2a + m2b + delta * dn * na * nb, m3, m4


class _Tally:
    """What a run of consecutive parts (chunks, or batches of chunks) leaves behind, in memory
    independent of the number of samples.

    Integer parts (exact, so their sum does not depend on which process added which part):
    ``hist`` ((K, PHI_BINS) counts of φ by central radius, or (1, PHI_BINS) beyond
    `BY_RADIUS_MAX` radii) and ``n_counts`` (samples with n = 0, 1, 2, ...). Floating parts:
    ``state``, the (m, mean, M2, M3, M4) of φ of parts start, start+1, ..., merged strictly in
    that order (:func:`_merge_moments`; a part that arrives early waits in ``pending``), and the
    smallest and largest φ.
    """

    def __init__(self, k: int, start: int = 0):
        self.hist = np.zeros((k if k <= BY_RADIUS_MAX else 1, PHI_BINS), np.int64)
        self.n_counts = np.zeros(0, np.int64)
        self.next = start
        self.state = (0, 0.0, 0.0, 0.0, 0.0)
        self.pending: dict[int, tuple] = {}
        self.lo, self.hi = math.inf, -math.inf

    def _moments_in_order(self, index: int, state: tuple) -> None:
        self.pending[index] = state
        while self.next in self.pending:
            self.state = _merge_moments(self.state, self.pending.pop(self.next))
            self.next += 1

    def _counts(self, counts: np.ndarray) -> None:
        if counts.size > self.n_counts.size:
            self.n_counts = np.concatenate([self.n_counts, np.zeros(counts.size - self.n_counts.size, np.int64)])
        self.n_counts[:counts.size] += counts

    def add(self, index: int, phi: np.ndarray, n: np.ndarray, species: np.ndarray) -> None:
        """Count chunk `index`: φ (m,) in (0, PHI_TOP), n (m,) int, species (m,) radius indices."""
        mean = float(phi.mean())
        dev = phi - mean
        d2 = dev * dev
        m2, m3 = float(d2.sum()), float((d2 * dev).sum())
        d2 *= d2
        self._moments_in_order(index, (phi.size, mean, m2, m3, float(d2.sum())))
        self.lo, self.hi = min(self.lo, float(phi.min())), max(self.hi, float(phi.max()))
        bins = (phi * _PHI_SCALE).astype(np.intp)
        if self.hist.shape[0] > 1:
            bins += species.astype(np.intp) * PHI_BINS
        np.add.at(self.hist.reshape(-1), bins, 1)
        self._counts(np.bincount(n))

    def merge(self, index: int, other: "_Tally") -> None:
        """Add part `index`: the tally of a batch of chunks (complete: nothing pending)."""
        self.hist += other.hist
        self._counts(other.n_counts)
        self._moments_in_order(index, other.state)
        self.lo, self.hi = min(self.lo, other.lo), max(self.hi, other.hi)

    def moments(self) -> dict[str, float]:
        """φ̄, σ², n̄, their standard errors (as :func:`moments`), ``samples``, ``phi_min``, ``phi_max``."""
        m, mean, m2, _, m4 = self.state
        size = int(self.n_counts.sum())
        values = np.arange(self.n_counts.size, dtype=np.int64)
        s1, s2 = int(np.dot(values, self.n_counts)), int(np.dot(values * values, self.n_counts))
        var = m2 / m
        return {"phi_mean": mean, "phi_var": var, "n_mean": s1 / size,
                **_errors(size, var, m4 / m, (size * s2 - s1 * s1) / (size * size)),
                "samples": size, "phi_min": self.lo, "phi_max": self.hi}


def phi_edges(lo: float, hi: float, bins: int) -> np.ndarray:
    """`bins` equal bins on the model's fixed grid (multiples of 2⁻¹²) that cover [lo, hi].

    Parameters
    ----------
    lo, hi : float
        The range to cover, 0 <= lo <= hi < PHI_TOP (φ, 1).
    bins : int
        1 to PHI_BINS.

    Returns
    -------
    edges : (bins+1,) float64
        Each edge a multiple of 2⁻¹², so that :meth:`ModelResult.histogram` is exact on them.
    """
    bins = _checks.integer(bins, "bins", 1, PHI_BINS)
    if not (0.0 <= lo <= hi < PHI_TOP):
        raise InputError(f"range must be within [0, {PHI_TOP:g}) with low <= high, got ({lo!r}, {hi!r})")
    i0, i1 = int(lo * _PHI_SCALE), int(hi * _PHI_SCALE) + 1
    width = -(-(i1 - i0) // bins)
    i0 = max(0, min(i0, PHI_BINS - width * bins))
    return np.arange(i0, i0 + width * bins + 1, width) / _PHI_SCALE


@dataclass(frozen=True, eq=False)
class ModelResult:
    """Samples of the granocentric model: read-only results of :func:`simulate`.

    The moments, P(φ) and P(n) come from chunk-wise sums (:class:`_Tally`), so they are there
    whether or not the samples were kept (``simulate(..., keep_samples=False)``: memory
    independent of the number of samples).

    Attributes
    ----------
    phi : (M,) float64 or None
        Local area fraction π r_c² / V of each sample cell (in 3D the local volume fraction
        (4/3)π r_c³ / V); None unless the samples were kept (also for `n`, `r_c`, `theta_ex`).
    n : (M,) int64 or None
        Number of accepted neighbours of each sample.
    r_c : (M,) float64 or None
        Radius of each central disk or sphere (length unit of the radii).
    theta_ex : (M,) float64 or None
        Leftover angle Θ_ex = 2π − Σ_1^n Θ_j, radians (>= −ANGLE_TOL); in 3D the leftover
        solid angle Ω_ex = 4π − Σ_1^n Ω_j, steradians.
    gaps : gap distribution
        The P(s) used.
    radii, weights : (K,) float64
        The size distribution P(r) (weights normalised to sum to 1).
    redistribute, construction : str
    seed : int or None
    dim : int
        2 (disks) or 3 (spheres).
    """

    phi: np.ndarray | None
    n: np.ndarray | None
    r_c: np.ndarray | None
    theta_ex: np.ndarray | None
    gaps: _Gaps
    radii: np.ndarray
    weights: np.ndarray
    redistribute: str
    construction: str
    seed: int | None
    dim: int = 2
    tally: _Tally = field(default=None, repr=False)
    _stats: dict = field(default=None, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "_stats", self.tally.moments())

    @property
    def samples(self) -> int:
        """Number of samples M."""
        return self._stats["samples"]

    @property
    def phi_mean(self) -> float:
        """φ̄, the mean of the φ samples."""
        return self._stats["phi_mean"]

    @property
    def phi_var(self) -> float:
        """σ² = ⟨(φ − φ̄)²⟩, population variance as in the paper."""
        return self._stats["phi_var"]

    @property
    def n_mean(self) -> float:
        """n̄, the mean number of neighbours."""
        return self._stats["n_mean"]

    @property
    def phi_mean_se(self) -> float:
        """Standard error of φ̄: σ / √M (NaN for M < 2)."""
        return self._stats["phi_mean_se"]

    @property
    def phi_var_se(self) -> float:
        """Standard error of σ²: √((m₄ − σ⁴) / M), m₄ the fourth central moment."""
        return self._stats["phi_var_se"]

    @property
    def n_mean_se(self) -> float:
        """Standard error of n̄: std(n) / √M."""
        return self._stats["n_mean_se"]

    @property
    def phi_range(self) -> tuple[float, float]:
        """The smallest and the largest φ of the samples."""
        return self._stats["phi_min"], self._stats["phi_max"]

    @property
    def r_small(self) -> float:
        """r_S, the smallest of the radii of P(r) (length unit): the unit of ``s_mean_rs``."""
        return float(self.radii.min())

    def summary(self) -> dict[str, float]:
        """The moments and their standard errors as a dict (the CLI's ``--json`` keys).

        Also ``samples``, ``s_mean`` (the mean gap of the P(s), length unit of the radii),
        ``s_mean_rs`` (the same / r_S) and ``r_small`` (r_S); and ``dim`` in 3D only, so that a
        2D summary (and what is stored of it) stays what it was.
        """
        s_mean = float(self.gaps.mean)
        keys = ("phi_mean", "phi_var", "n_mean", "phi_mean_se", "phi_var_se", "n_mean_se")
        return {**{k: self._stats[k] for k in keys}, "samples": self.samples, "s_mean": s_mean,
                "s_mean_rs": s_mean / self.r_small, "r_small": self.r_small, **dim_key(self.dim)}

    def _counts(self, bins, range) -> tuple[np.ndarray, np.ndarray]:  # noqa: A002
        """(K', B) counts on the edges of `bins`/`range` (see :meth:`histogram`) and the edges."""
        if np.ndim(bins) == 0:
            edges = phi_edges(*(self.phi_range if range is None else range), bins)
        else:
            edges = np.asarray(bins, dtype=float)
        index = edges * _PHI_SCALE
        if (edges.ndim != 1 or edges.size < 2 or np.any(np.diff(edges) <= 0) or edges[0] < 0
                or edges[-1] > PHI_TOP or np.any(index != np.round(index))):
            raise InputError("histogram edges must increase on the model's grid of multiples of 2^-12 in "
                             f"[0, {PHI_TOP:g}] (granocentric.phi_edges makes them), got {edges!r}")
        cumulative = np.concatenate([np.zeros((self.tally.hist.shape[0], 1), np.int64),
                                     np.cumsum(self.tally.hist, axis=1)], axis=1)
        return np.diff(cumulative[:, index.astype(np.intp)], axis=1), edges

    def histogram(self, bins=50, range=None) -> tuple[np.ndarray, np.ndarray]:  # noqa: A002
        """P(φ) as a probability density, from the fixed bins counted while sampling.

        Parameters
        ----------
        bins : int or (B+1,) array_like
            A number of equal bins on the fixed grid (:func:`phi_edges`: they cover `range`, by
            default the samples' own range, and may reach a little beyond it), or edges that
            are multiples of 2⁻¹². Bins are half-open, [a, b).
        range : (float, float), optional

        Returns
        -------
        density : (B,) float64
            Integrates to 1 over the bins.
        edges : (B+1,) float64
        """
        counts, edges = self._counts(bins, range)
        return counts.sum(axis=0) / (self.samples * np.diff(edges)), edges

    def histogram_by_radius(self, bins=50, range=None) -> tuple[np.ndarray, np.ndarray]:  # noqa: A002
        """P_k(φ) for each central radius, normalised by the total count (Σ_k P_k = P).

        Returns
        -------
        density : (K, B) float64
            Row k is for ``radii[k]``; the rows sum to `histogram`'s density.
        edges : (B+1,) float64

        Raises
        ------
        InputError
            More than `BY_RADIUS_MAX` radii: P(φ) was not kept by radius.
        """
        if self.tally.hist.shape[0] != self.radii.size:
            raise InputError(f"P(φ) is kept by central radius for at most {BY_RADIUS_MAX} radii, this P(r) has "
                             f"{self.radii.size}")
        counts, edges = self._counts(bins, range)
        return counts / (self.samples * np.diff(edges)), edges

    def neighbour_distribution(self) -> tuple[np.ndarray, np.ndarray]:
        """P(n): the values of n that occur and their frequencies.

        Returns
        -------
        values : (L,) int64
        frequency : (L,) float64
            Sums to 1.
        """
        values = np.flatnonzero(self.tally.n_counts)
        return values, self.tally.n_counts[values] / self.samples


@dataclass(frozen=True, eq=False)
class Sweep:
    """σ²(φ̄) and n̄(φ̄) as the mean gap s̄ varies within one P(s) family (the paper's Fig. 5).

    Attributes
    ----------
    family : str
        Name of the family (e.g. ``"delta"``), or the label of the gaps it made.
    r_small : float
        r_S, the smallest radius of P(r) (length unit).
    s_mean : (K,) float64
        The mean gaps s̄ swept, in the length unit of the radii (``s_mean / r_small``: in r_S).
    phi_mean, phi_var, n_mean, phi_mean_se, phi_var_se, n_mean_se : (K,) float64
        The moments of each step and their standard errors.
    dim : int
        2 (disks) or 3 (spheres).
    """

    family: str
    r_small: float
    s_mean: np.ndarray
    phi_mean: np.ndarray
    phi_var: np.ndarray
    n_mean: np.ndarray
    phi_mean_se: np.ndarray
    phi_var_se: np.ndarray
    n_mean_se: np.ndarray
    dim: int = 2

    def to_dict(self) -> dict:
        """Lists for JSON: ``s_mean`` (length), ``s_mean_rs`` (/ r_S), the moments; ``r_small``;
        ``dim`` in 3D only (as :meth:`ModelResult.summary`)."""
        keys = ("s_mean", "phi_mean", "phi_var", "n_mean", "phi_mean_se", "phi_var_se", "n_mean_se")
        return {"family": self.family, "r_small": self.r_small, "s_mean_rs": (self.s_mean / self.r_small).tolist(),
                **{k: getattr(self, k).tolist() for k in keys}, **dim_key(self.dim)}


# --------------------------------------------------------------------------------------------
# input checks, in one place
# --------------------------------------------------------------------------------------------

def size_distribution(radii=None, weights=None) -> tuple[np.ndarray, np.ndarray]:
    """The checked P(r) of :func:`simulate`: radii (default the paper's) and weights summing to 1.

    Returns
    -------
    radii : (K,) float64
        Finite and > 0 (length unit of the caller); ``radii.min()`` is r_S.
    weights : (K,) float64
        Number fractions, > 0, summing to 1.

    Raises
    ------
    InputError
        Bad radii or weights, or one weight count for another radius count.
    """
    if radii is None:
        radii = PAPER_RADII
        if weights is None:
            weights = PAPER_WEIGHTS
    try:
        r = np.asarray(radii, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(f"radii must be numbers, got {radii!r}") from None
    if r.size == 0:
        raise InputError("radii: got an empty list, expected at least one radius")
    if not (np.all(np.isfinite(r)) and np.all(r > 0)):
        raise InputError(f"radii must be finite and > 0, got {r.tolist()}")
    if weights is None:
        w = np.ones_like(r)
    else:
        try:
            w = np.asarray(weights, dtype=float).ravel()
        except (TypeError, ValueError):
            raise InputError(f"weights must be numbers, got {weights!r}") from None
        if w.size != r.size:
            raise InputError(f"got {r.size} radii but {w.size} weights; expected one weight per radius")
        if not (np.all(np.isfinite(w)) and np.all(w > 0)):
            raise InputError(f"weights must be finite and > 0, got {w.tolist()}")
    return r, w / w.sum()


def _check_gaps(gaps) -> _Gaps:
    if not isinstance(gaps, _Gaps):
        if callable(getattr(gaps, "sample", None)) and hasattr(gaps, "mean"):
            return gaps  # duck-typed user distribution
        raise InputError(f"gaps must be a gap distribution (Delta, Exponential, Empirical, EmpiricalBySpecies, Contact), "
                         f"got {type(gaps).__name__}")
    return gaps


def _check_seed(seed):
    if seed is None or isinstance(seed, np.random.SeedSequence):
        return seed
    return _checks.integer(seed, "seed", 0)


# --------------------------------------------------------------------------------------------
# the sampler
# --------------------------------------------------------------------------------------------

def _species(rng: np.random.Generator, cdf: np.ndarray, size, u: np.ndarray | None = None) -> np.ndarray:
    """Indices into the radii with probabilities given by the cumulative `cdf` (K−1 cut points).

    `u`: a float64 buffer of shape `size` for the uniforms (the same draws as without it).
    """
    if cdf.size == 0:
        return np.zeros(size, np.intp)
    u = rng.random(size, out=u)
    if cdf.size == 1:
        return (u >= cdf[0]).view(np.int8)
    if cdf.size <= 8:
        idx = (u >= cdf[0]).view(np.int8).astype(np.intp)
        for c in cdf[1:]:
            idx += u >= c
        return idx
    return np.searchsorted(cdf, u, side="right")


def _radius_steps(radii: np.ndarray) -> np.ndarray | None:
    """The steps r_{k+1} − r_k for :func:`_neighbour_radii`, if 2 to 9 radii and each partial sum
    r_0 + (step_1 + ... + step_k), rounded as that function rounds it, is exactly r_k; else None."""
    if not 2 <= radii.size <= 9:
        return None
    steps = np.diff(radii)
    return steps if np.array_equal(np.cumsum(steps) + radii[0], radii[1:]) else None


def _neighbour_radii(rng: np.random.Generator, cdf: np.ndarray, radii: np.ndarray, steps, size,
                     out: np.ndarray | None = None, u: np.ndarray | None = None) -> np.ndarray:
    """Radii drawn with probabilities `cdf` (as :func:`_species`, the same uniforms, the same
    draws): r_0 + Σ_k [u >= cdf_k] step_k, three passes of float arithmetic per cut point instead
    of a gather; exact, as :func:`_radius_steps` checked. Written into `out` if given, the
    uniforms into `u` if given (float64 buffers of shape `size`)."""
    if cdf.size == 0:
        if out is None:
            return np.full(size, radii[0])
        out.fill(radii[0])
        return out
    if steps is None:
        return np.take(radii, _species(rng, cdf, size, u), out=out, mode="clip")
    u = rng.random(size, out=u)
    out = np.greater_equal(u, cdf[0], out=np.empty(size) if out is None else out)
    out *= steps[0]
    if cdf.size > 1:
        part = np.empty(size)
        for c, step in zip(cdf[1:], steps[1:]):
            np.greater_equal(u, c, out=part)
            part *= step
            out += part
    out += radii[0]
    return out


def _expected_neighbours(radii, weights, gaps, geometry: Geometry) -> float:
    """Θ_c / E[Θ], roughly the mean number of neighbours.

    Estimated from 8192 (r_c, r_j, s) triples of a private stream (seed 0), so it costs the
    same for any number of radii and never touches the caller's stream.
    """
    rng = np.random.default_rng(0)
    s = np.asarray(gaps._pilot() if hasattr(gaps, "_pilot") else gaps.sample(rng, 4096), float).ravel()
    k = 8192
    rc = rng.choice(radii, k, p=weights)
    rj = rng.choice(radii, k, p=weights)
    s = s[rng.integers(0, s.size, k)]
    mean_theta = float(np.mean(geometry.angle(rj, rc + rj + s)))
    return geometry.budget / max(mean_theta, 1e-12)


def _block_size(expected: float) -> int:
    """B = ⌈Θ_c / E[Θ]⌉, about n̄ + 1 (4 to 256): most samples finish in one block, and fewer
    neighbours are drawn in vain than with a wider block (measured: +2 was 10–14 % slower)."""
    return int(min(max(math.ceil(expected), 4), 256))


def _extension(block: int) -> int:
    """Neighbours drawn per round for a sample that accepted its whole first block: ⌈B / 4⌉. It
    has already drawn about its n̄, so a short block wastes fewer draws than a second B (B = 7:
    7.8 neighbours drawn per sample instead of 9.4)."""
    return -(-block // 4)


def _chunk_rows(block: int) -> int:
    """Samples per chunk: about 2¹⁵ / `block` (at most 4096, at least 64), so that the
    (block, rows) arrays of a chunk stay in a core's cache. It depends on the block only (not on
    `jobs`): a sweep with a fixed block has the same chunks, and the same draws, at every step."""
    return int(max(64, min(_CHUNK, (1 << 15) // block)))


class _Workspace:
    """The (block, rows) buffers of one batch's chunks, allocated once and reused chunk after
    chunk (arrays this large, allocated fresh, cost the kernel a page fault per 4 kB page).

    ``view(name, shape)`` is the named buffer as a C-contiguous array of `shape`: ``u`` (the
    uniforms), ``rj``, ``s``, ``d``, ``cum`` (scratch of one round), ``theta``, ``power`` (the
    first round's angles and a_j**dim, kept until the cell is summed), ``code`` (intp: table
    indices).
    """

    _FLOATS = ("u", "rj", "s", "d", "cum", "theta", "power")

    def __init__(self, size: int):
        self._bufs = {name: np.empty(size) for name in self._FLOATS}
        self._bufs["code"] = np.empty(size, np.intp)

    def view(self, name: str, shape: tuple[int, int]) -> np.ndarray:
        return self._bufs[name][:shape[0] * shape[1]].reshape(shape)


def _half(s, rc, rj, out, d, sq):
    """a_j = r_c + s_j / 2, into `out` (`d`, `sq`: unused scratch)."""
    np.multiply(s, 0.5, out=out)
    out += rc
    return out


def _radical(s, rc, rj, out, d, sq):
    """a_j = (d² + r_c² − r_j²) / 2d, d = r_c + r_j + s_j, into `out` (`d`, `sq`: scratch)."""
    np.add(rj, rc, out=d)
    d += s
    np.multiply(d, d, out=out)
    out += rc * rc
    out -= np.multiply(rj, rj, out=sq)
    d *= 2.0
    out /= d
    return out


#: The distance a_j of the cell boundary from the centre (module docstring), by name:
#: ``boundary(s, r_c, r_j, out, scratch, scratch) -> a`` on (B, rows) arrays, r_c (rows,).
_BOUNDARIES = {"half": _half, "radical": _radical}
CONSTRUCTIONS = tuple(_BOUNDARIES)

#: The factor of the redistributed angles, Θ̃_j = factor · Θ_j (module docstring), by name:
#: ``factor(Σ_j u_j, budget) -> (rows,)``, angles in the sampler's unit.
_FACTORS = {
    "paper": lambda total, budget: 1.0 + (budget - total) / budget,
    "exact": lambda total, budget: budget / total,
    "none": lambda total, budget: np.ones(total.size),
}
REDISTRIBUTIONS = tuple(_FACTORS)


def _angle_and_power(geometry: Geometry, boundary, rc, rj, s, theta, power, work: _Workspace, shape) -> None:
    """u_j and a_j**dim of neighbours of radii `rj` at gaps `s` around centres `rc`, into `theta`
    and `power` (the workspace's ``cum``, ``d``, ``u`` used as scratch)."""
    a = boundary(s, rc, rj, work.view("cum", shape), work.view("d", shape), work.view("u", shape))
    geometry.power(a, out=power)
    d = np.add(rj, rc, out=work.view("d", shape))
    d += s
    geometry.angle(rj, d, out=theta)


@dataclass(frozen=True)
class _Continuous:
    """Neighbours of any gap law: radius and gap drawn, angle and a_j**dim computed."""

    dim: int  # of GEOMETRIES (the Geometry itself holds lambdas, which do not pickle)
    radii: np.ndarray
    cdf: np.ndarray
    steps: np.ndarray | None  # _radius_steps(radii)
    gaps: object

    def draw(self, rng, ic, rc, theta, power, work) -> tuple[np.ndarray, np.ndarray] | None:
        """The neighbours of centres `ic`, `rc` ((rows,)) in a round of shape ``theta.shape``
        (B, rows): their radii and gaps ((B, rows) each), whose angles and a_j**dim are the
        sampler's to compute; or (a table's, :class:`_Table`) a (B, rows) intp array of
        indices into its ``theta`` and ``power``, which the sampler looks up."""
        shape = theta.shape
        rj = _neighbour_radii(rng, self.cdf, self.radii, self.steps, shape, work.view("rj", shape),
                              work.view("u", shape))
        if isinstance(self.gaps, _Gaps):
            s = self.gaps.sample(rng, shape, out=work.view("s", shape))
        else:
            s = np.asarray(self.gaps.sample(rng, shape), dtype=float)
            if not s.min() >= 0.0:  # a user's law: the bounds of the sampler need s >= 0
                raise InputError(f"gaps must be >= 0, the gap law {self.gaps!r} drew {float(s.min())!r}")
            s = np.ascontiguousarray(s)
        return rj, s


@dataclass(frozen=True)
class _ByPair(_Continuous):
    """Neighbours whose gap depends on the species pair (`families.PairTable`)."""

    def draw(self, rng, ic, rc, theta, power, work):  # noqa: D102
        shape = theta.shape
        jc = _species(rng, self.cdf, shape, work.view("u", shape))
        return np.take(self.radii, jc, out=work.view("rj", shape), mode="clip"), self.gaps.sample(rng, ic, jc)


#: Most (centre, neighbour, gap) combinations for which a law of finitely many gaps is tabled.
_TABLE_MAX = 1 << 14


@dataclass(frozen=True)
class _Table:
    """Neighbours of a law of finitely many gaps (`support`: δ, contact): the angle and a_j**dim of
    each (centre species, neighbour species, gap) computed once, by the very operations
    :class:`_Continuous` applies to each neighbour, and looked up; the same draws, bit for bit
    the same numbers, without a trigonometric function per neighbour."""

    gaps: object
    cdf: np.ndarray
    cuts: np.ndarray  # of the gap values
    k: int
    g: int
    theta: np.ndarray  # (K * K * G,): centre i, neighbour j, gap l at (i K + j) G + l
    power: np.ndarray

    @classmethod
    def build(cls, geometry: Geometry, boundary, radii, cdf, gaps) -> "_Table":
        values, cuts = gaps.support
        k, g = radii.size, values.size
        shape = (1, k * k * g)  # one "neighbour" per (centre, neighbour, gap), each its own row
        rc = np.repeat(radii, k * g)
        rj = np.tile(np.repeat(radii, g), k).reshape(shape)
        s = np.tile(values, k * k).reshape(shape)
        theta, power = np.empty(shape), np.empty(shape)
        scratch = _Workspace(k * k * g)
        _angle_and_power(geometry, boundary, rc, rj, s, theta, power, scratch, shape)
        return cls(gaps, cdf, np.asarray(cuts, float), k, g, theta.ravel(), power.ravel())

    def draw(self, rng, ic, rc, theta, power, work) -> np.ndarray:  # noqa: D102 - as _Continuous.draw
        shape = theta.shape
        jc = _species(rng, self.cdf, shape, work.view("u", shape))
        code = work.view("code", shape)
        base = ic * (self.k * self.g)
        if self.g == 1:
            np.add(jc, base, out=code)
        else:
            np.multiply(jc, self.g, out=code, dtype=np.intp)
            code += _species(rng, self.cuts, shape, work.view("u", shape))
            code += base
        return code


def _round_numpy(plan: "_Plan", theta, power, tot, limit, drawn, rc, work: _Workspace):
    """One round after the draws: the angles and a_j**dim of `drawn` ((r_j, s_j), or indices into
    the table ``plan.neighbours``, or None: given),
    the running sums from `tot`, the neighbours accepted while they stay <= `limit` (the angles of
    the rest set to 0). Returns k (rows,) int64, accepted per sample, and the sum at the last
    accepted one ((rows,), `tot` where none)."""
    shape = theta.shape
    if isinstance(drawn, np.ndarray):
        np.take(plan.neighbours.theta, drawn, out=theta, mode="clip")
        np.take(plan.neighbours.power, drawn, out=power, mode="clip")
    elif drawn is not None:
        _angle_and_power(GEOMETRIES[plan.dim], _BOUNDARIES[plan.construction], rc, *drawn, theta, power, work, shape)
    # running sum, neighbour after neighbour (same rounding as one-at-a-time; and ~10x faster
    # than np.cumsum along axis 0)
    cum = work.view("cum", shape)
    np.add(tot, theta[0], out=cum[0])
    for i in range(1, shape[0]):
        np.add(cum[i - 1], theta[i], out=cum[i])
    accepted = np.less_equal(cum, limit, out=work.view("d", shape))  # 1.0 or 0.0: a prefix of each column
    theta *= accepted
    k = accepted.sum(axis=0).astype(np.int64)
    # the sum at the last accepted neighbour: the very number the acceptance tested
    return k, np.where(k > 0, cum[np.maximum(k - 1, 0), np.arange(shape[1])], tot)


def _round_compiled(plan: "_Plan", theta, power, tot, limit, drawn, rc, work: _Workspace):
    """:func:`_round_numpy` in one pass (`granopack._granocentric.round_`), bit for bit."""
    k, new_tot = np.empty(tot.size, np.int64), np.empty(tot.size)
    if isinstance(drawn, np.ndarray):  # a table's indices, looked up in the kernel
        _kernel.round_(theta, power, tot, limit, k, new_tot, code=drawn, table_theta=plan.neighbours.theta,
                       table_power=plan.neighbours.power)
        return k, new_tot
    rj, s = drawn if drawn is not None else (None, None)
    _kernel.round_(theta, power, tot, limit, k, new_tot, rj, s, rc if drawn is not None else None,
                   half=plan.construction == "half", dim=plan.dim)
    return k, new_tot


def _parts_compiled(geometry: Geometry, theta, factor, power, widest):
    """``geometry.parts`` in one pass (`granopack._granocentric.parts`), bit for bit."""
    return _kernel.parts(theta, power, factor, geometry.dim, widest)


#: The sampler's arithmetic after the draws, by name: ``(round, parts)``, :func:`_round_numpy`
#: and ``Geometry.parts``, or their compiled twins (bit for bit the same numbers, a test checks);
#: :data:`SAMPLER` is used, "compiled" when `granopack._granocentric` was built.
SAMPLERS = {"numpy": (_round_numpy, lambda geometry, *args: geometry.parts(*args))}
if _kernel is not None:
    SAMPLERS["compiled"] = (_round_compiled, _parts_compiled)
SAMPLER = "compiled" if _kernel is not None else "numpy"


def _neighbours(geometry: Geometry, construction: str, radii: np.ndarray, cdf: np.ndarray, gaps):
    """How the neighbours of one call of :func:`simulate` are drawn: by species pair, from a table
    (a law of few gap values), or computed one by one."""
    if isinstance(gaps, PairTable):
        return _ByPair(geometry.dim, radii, cdf, None, gaps)
    support = gaps.support if isinstance(gaps, _Gaps) else None
    if support is not None and radii.size * radii.size * support[0].size <= _TABLE_MAX:
        return _Table.build(geometry, _BOUNDARIES[construction], radii, cdf, gaps)
    return _Continuous(geometry.dim, radii, cdf, _radius_steps(radii), gaps)


@dataclass(frozen=True)
class _Plan:
    """Everything a worker needs to simulate any chunk of one call of :func:`simulate`.

    Chunk i has its own stream: the i-th child of the seed (``SeedSequence(seed).spawn`` order)
    driving an SFC64 generator. Chunks hold `rows` samples (the last one fewer), a number that
    depends on the model's inputs, never on `jobs`; so do the batches of chunks whose moments
    are merged first, and in which order everything is merged.
    """

    entropy: object
    spawn_key: tuple
    pool_size: int
    samples: int
    rows: int
    radii: np.ndarray
    cdf: np.ndarray
    neighbours: object  # _Continuous, _ByPair or _Table (:func:`_neighbours`)
    block: int
    extend: int  # _extension(block)
    redistribute: str
    construction: str
    dim: int
    sampler: str  # of SAMPLERS

    @property
    def widest(self) -> float:
        """The widest angle of a neighbour (sampler's unit): no neighbour at a gap >= 0 is wider
        than the largest radius beside the smallest, so when even that one, redistributed, stays
        below the bound (with a margin for rounding), no pass looks for the widest."""
        radii = self.radii
        return float(GEOMETRIES[self.dim].angle(np.array([radii.max()]), np.array([radii.min() + radii.max()]))[0])

    @property
    def chunks(self) -> int:
        return -(-self.samples // self.rows)

    @property
    def batch_size(self) -> int:
        """Chunks per batch, the unit of work of a worker: 1 to 64, about 1/32 of the chunks
        (so that small runs still spread over the workers); it depends on the chunks only."""
        return max(1, min(64, self.chunks // 32))

    @property
    def batches(self) -> int:
        return -(-self.chunks // self.batch_size)

    def batch_chunks(self, batch: int) -> tuple[int, int]:
        """The chunk indices first, last (exclusive) of batch `batch`."""
        first = batch * self.batch_size
        return first, min(first + self.batch_size, self.chunks)

    def rng(self, index: int) -> np.random.Generator:
        seq = np.random.SeedSequence(self.entropy, spawn_key=self.spawn_key + (index,), pool_size=self.pool_size)
        return np.random.Generator(np.random.SFC64(seq))

    def size(self, index: int) -> int:
        return min(self.rows, self.samples - index * self.rows)


def _chunk(plan: _Plan, index: int, work: _Workspace, widest_bound: float):
    """Simulate chunk `index`: (φ, n, species of the centre, r_c, leftover angle), each (m,).

    Arrays are laid out (block, rows): the running sum and the reductions run over contiguous
    rows. The first round lives in `work`, the (smaller) rounds of extended rows in arrays of
    their own. `widest_bound`: ``plan.widest``, computed once per batch.
    """
    geometry = GEOMETRIES[plan.dim]
    rng = plan.rng(index)
    m = plan.size(index)
    radii, block = plan.radii, plan.block
    round_, parts = SAMPLERS[plan.sampler]
    ic = _species(rng, plan.cdf, m)
    rc = radii[ic]
    budget = geometry.budget
    limit = budget + ANGLE_TOL / geometry.unit
    rounds = []
    rows = None  # the first round: every sample
    rc_act, tot_act, ic_act = rc, np.zeros(m), ic
    while True:
        a_rows = rc_act.size
        shape = (block, a_rows)
        first = rows is None
        theta = work.view("theta", shape) if first else np.empty(shape)
        power = work.view("power", shape) if first else np.empty(shape)
        drawn = plan.neighbours.draw(rng, ic_act, rc_act, theta, power, work)
        k, new_tot = round_(plan, theta, power, tot_act, limit, drawn, rc_act, work)
        rounds.append((rows, theta, power))
        more = k == block  # accepted the whole block: extend this row with another block
        if first:
            total, count = new_tot, k
            rows = np.arange(m)
            block = plan.extend
        else:
            total[rows] = new_tot
            count[rows] += k
        more = np.flatnonzero(more)
        if more.size == 0:
            break
        rows, rc_act, tot_act, ic_act = rows[more], rc_act[more], new_tot[more], ic_act[more]
    factor = _FACTORS[plan.redistribute](total, budget)
    cell = np.zeros(m)
    widest = 0.0
    check = widest_bound * float(factor.max()) * (1.0 + 1e-12) >= geometry.bound
    for r, theta, power in rounds:
        part, wide = parts(geometry, theta, factor if r is None else factor[r], power, check)
        widest = max(widest, wide)
        if r is None:
            cell += part
        else:
            cell[r] += part
    if widest >= geometry.bound:
        raise InputError(
            f"{geometry.unbounded(widest)}; radii {radii.tolist()} are too disperse for this "
            f"construction (radius ratio below ~{geometry.safe_ratio:g} stays safe)")
    phi = geometry.phi(rc, cell)
    if not (phi.min() > 0.0 and phi.max() < PHI_TOP):  # also NaN
        bad = phi[~((phi > 0.0) & (phi < PHI_TOP))][0]
        raise InputError(f"the model gave a cell with φ = {bad!r}, which gaps >= 0 never give (φ < {PHI_TOP:g}): "
                         f"the gap law {plan.neighbours.gaps!r} drew a negative or non-finite gap")
    return phi, count, ic, rc, geometry.unit * (budget - total)


def _sample_views(buf, m: int):
    """phi, n, r_c, theta_ex laid out one after the other in a buffer of 32 m bytes."""
    return (np.ndarray(m, np.float64, buf, 0), np.ndarray(m, np.int64, buf, 8 * m),
            np.ndarray(m, np.float64, buf, 16 * m), np.ndarray(m, np.float64, buf, 24 * m))


def _run_batch(plan: _Plan, batch: int, out=None) -> _Tally:
    """Chunks of batch `batch` counted into a tally; their samples written into `out` (the four
    arrays of :func:`_sample_views`, or the name of a shared-memory block holding them) if given."""
    shm = None
    if isinstance(out, str):
        from multiprocessing import shared_memory

        shm = shared_memory.SharedMemory(name=out)
        out = _sample_views(shm.buf, plan.samples)
    try:
        first, last = plan.batch_chunks(batch)
        tally = _Tally(plan.radii.size, first)
        work = _Workspace(plan.block * plan.rows)
        widest_bound = plan.widest
        for index in range(first, last):
            phi, n, ic, rc, ex = _chunk(plan, index, work, widest_bound)
            tally.add(index, phi, n, ic)
            if out is not None:
                at = index * plan.rows
                for view, part in zip(out, (phi, n, rc, ex)):
                    view[at:at + part.size] = part
        return tally
    finally:
        if shm is not None:
            del out
            shm.close()


def _run(plan: _Plan, jobs: int, keep: bool):
    """Every batch, in this process (``jobs == 1``) or on `jobs` worker processes, merged in
    batch order: (tally, samples or None). A few batches per worker are in flight at a time, so
    memory does not grow with the number of batches; a busy core simply takes fewer. Kept
    samples go through shared memory (returning them through the pool's pipe costs as much as
    computing them)."""
    tally = _Tally(plan.radii.size)
    if jobs == 1 or plan.batches == 1:
        kept = tuple(np.empty(plan.samples, t) for t in (np.float64, np.int64, np.float64, np.float64)) if keep else None
        for batch in range(plan.batches):
            tally.merge(batch, _run_batch(plan, batch, kept))
        return tally, kept
    from concurrent.futures import FIRST_COMPLETED, wait
    from multiprocessing import shared_memory

    shm = shared_memory.SharedMemory(create=True, size=32 * plan.samples) if keep else None
    try:
        todo = iter(range(plan.batches))
        with ProcessPoolExecutor(max_workers=min(jobs, plan.batches)) as pool:
            running = {}
            while True:
                for batch in itertools.islice(todo, 4 * jobs - len(running)):
                    running[pool.submit(_run_batch, plan, batch, shm.name if keep else None)] = batch
                if not running:
                    break
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for f in done:
                    tally.merge(running.pop(f), f.result())
        samples = None
        if keep:
            views = _sample_views(shm.buf, plan.samples)
            samples = tuple(np.array(v) for v in views)  # copies: the shared block is freed below
            del views
    finally:
        if shm is not None:
            shm.close()
            shm.unlink()
    return tally, samples


def simulate(
    gaps,
    radii: Sequence[float] | None = None,
    weights: Sequence[float] | None = None,
    *,
    samples: int = 10_000,
    seed: int | None = None,
    redistribute: str = "paper",
    construction: str = "half",
    block: int | None = None,
    jobs: int = 1,
    dim: int = 2,
    keep_samples: bool = True,
) -> ModelResult:
    """Monte Carlo of the granocentric model: `samples` independent cells.

    Parameters
    ----------
    gaps : Delta, Exponential, Empirical, EmpiricalBySpecies or Contact
        P(s), in the length unit of the radii (any object with ``sample(rng, size)`` and
        ``mean`` works). `EmpiricalBySpecies` draws each gap from the measured gaps of the pair
        (species of the centre, species of the neighbour); each of `radii` must be one of its
        measured radii.
    radii : (K,) array_like of float, optional
        Discrete radii of P(r), > 0. Default: the paper's `PAPER_RADII` (43, 29) with
        `PAPER_WEIGHTS` (1 large : 2 small).
    weights : (K,) array_like of float, optional
        Relative number weights of the radii, > 0; equal weights if omitted with given radii.
    samples : int
        Number of cells M (the paper uses 10^4).
    seed : int or numpy.random.SeedSequence, optional
        The same seed, sizes and options give the same samples and the same numbers, whatever
        `jobs` is (chunk i is driven by the i-th child of the seed; a SeedSequence is used the
        same way, as a fixed seed, every time it is passed).
    redistribute : {"paper", "exact", "none"}
        How Θ_ex is shared among the neighbours (module docstring).
    construction : {"half", "radical"}
        Distance of the cell boundary from the centre (module docstring).
    block : int, optional
        Neighbours drawn per sample and round; by default ⌈Θ_c / E[Θ]⌉ ≈ n̄ + 1. Any value >= 1 gives
        the same distribution (only the speed and the random stream change).
    jobs : int
        Worker processes (1: in this process).
    dim : {2, 3}
        2: disks, angles around the centre (Θ_c = 2π); 3: spheres, solid angles (Ω_c = 4π),
        each neighbour's part of the cell a cone (module docstring). The gaps and radii are
        the same kind of input in both.
    keep_samples : bool
        Keep every sample's φ, n, r_c and leftover angle (32 bytes a sample). False: only the
        moments, P(φ) in fixed bins and P(n) are kept, in memory independent of `samples`
        (the result's per-sample attributes are then None).

    Returns
    -------
    ModelResult
    """
    gaps = _check_gaps(gaps)
    r, w = size_distribution(radii, weights)
    samples = _checks.integer(samples, "samples", 1)
    seed = _check_seed(seed)
    redistribute = _checks.choice(redistribute, "redistribute", REDISTRIBUTIONS)
    construction = _checks.choice(construction, "construction", CONSTRUCTIONS)
    jobs = _checks.integer(jobs, "jobs", 1)
    dim = _checks.integer(dim, "dim", min(DIMENSIONS), max(DIMENSIONS))
    keep_samples = _checks.boolean(keep_samples, "keep_samples")
    expected = _expected_neighbours(r, w, gaps, GEOMETRIES[dim])
    if not expected <= MAX_EXPECTED_NEIGHBOURS:
        mean = getattr(gaps, "mean", None)
        raise InputError(
            f"the gaps are too large for the radii: a cell would need about {expected:.3g} neighbours (at most "
            f"{MAX_EXPECTED_NEIGHBOURS}); mean gap {mean if mean is None else format(float(mean), 'g')}, radii "
            f"{', '.join(format(float(x), 'g') for x in r)}")
    block = _block_size(expected) if block is None else _checks.integer(block, "block", 1)
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    drawn = gaps.table(r) if isinstance(gaps, EmpiricalBySpecies) else gaps
    plan = _Plan(seq.entropy, tuple(seq.spawn_key), seq.pool_size, samples, _chunk_rows(block), r,
                 np.cumsum(w)[:-1], _neighbours(GEOMETRIES[dim], construction, r, np.cumsum(w)[:-1], drawn), block,
                 _extension(block), redistribute, construction, dim, SAMPLER)
    tally, kept = _run(plan, jobs, keep_samples)
    for a in kept or ():
        a.setflags(write=False)
    phi, n, rc, ex = kept or (None,) * 4
    return ModelResult(phi=phi, n=n, r_c=rc, theta_ex=ex, gaps=gaps, radii=r, weights=w,
                       redistribute=redistribute, construction=construction,
                       seed=seed if not isinstance(seed, np.random.SeedSequence) else None, dim=dim, tally=tally)


def sweep(
    family: str | Callable[[float], object],
    s_means,
    radii: Sequence[float] | None = None,
    weights: Sequence[float] | None = None,
    *,
    samples: int = 10_000,
    seed: int | None = 0,
    redistribute: str = "paper",
    construction: str = "half",
    block: int | None = None,
    jobs: int = 1,
    dim: int = 2,
) -> Sweep:
    """σ²(φ̄) and n̄(φ̄) along a family of gap laws as the mean gap s̄ varies.

    Every step uses the same `seed` (common random numbers), so the curves are smooth and the
    differences between steps are not sampling noise (with `Delta` gaps and a `block` large
    enough that no sample is extended, the radius draws are identical at every step).

    Parameters
    ----------
    family : str or callable
        A sweepable family of :data:`granopack.families.GAP_FAMILIES` (``"delta"``: Delta(s̄);
        ``"exponential"``: Exponential(s̄)), or a function s̄ -> gaps.
    s_means : (K,) array_like of float
        Mean gaps, >= 0, in the length unit of the radii.
    radii, weights, samples, seed, redistribute, construction, block, jobs, dim
        As for :func:`simulate`.

    Returns
    -------
    Sweep
    """
    if callable(family):
        make, name = family, getattr(family, "__name__", "custom")
    else:
        make, name = _family(family, "sweep family", among=sweep_families()).make, family
    try:
        s = np.asarray(s_means, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(f"s_means must be numbers, got {s_means!r}") from None
    if s.size == 0:
        raise InputError("s_means: got an empty list, expected at least one mean gap")
    seed = _check_seed(seed)
    rows = []
    for value in s:
        res = simulate(make(float(value)), radii, weights, samples=samples, seed=seed, redistribute=redistribute,
                       construction=construction, block=block, jobs=jobs, dim=dim, keep_samples=False)
        st = res.summary()
        rows.append([res.gaps.mean] + [st[k] for k in
                                       ("phi_mean", "phi_var", "n_mean", "phi_mean_se", "phi_var_se", "n_mean_se")])
    cols = np.array(rows, dtype=float).T
    for c in cols:
        c.setflags(write=False)
    return Sweep(name, res.r_small, *cols, dim=res.dim)
