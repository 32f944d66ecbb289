"""The gap laws P(s) of the granocentric model, and the table of their families, declared once.

The laws (`Delta`, `Exponential`, `Contact`, `Empirical`) draw edge-to-edge gaps s >= 0 in the
length unit of the radii for :func:`granopack.granocentric.simulate`.

Every place that names a gap law reads this table: ``granopack model --gaps NAME:...``, the
campaign file's ``model.gaps``, the per-run predictions of ``compare`` and of a campaign
point, the report's legends, the HDF5 group names. A family's ``name`` is its one spelling
everywhere.

A family is built either from numbers (``make``: ``delta:S``, ``exponential:S``,
``contact:PZ:S``, lengths in the unit of the radii) or from a run's measured gaps
(``from_measured``: the paper's four P(s) of its Fig. 4 and 5, ``empirical``,
``empirical-cut``, ``exponential`` and ``delta``, the last two with the measured mean gap).
A family can have both.

To add one: declare a :class:`GapFamily` with :func:`register` at the bottom of this module
(``docs/architecture.md``).
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from . import _checks
from ._registry import Registry
from .errors import InputError

if TYPE_CHECKING:  # the model never reads files: `load` is handed in, this is its return type
    from .stats import Measured

__all__ = ["Contact", "Delta", "Empirical", "Exponential", "GAP_FAMILIES", "GapFamily", "GapSpec", "NEGATIVE_GAPS", "family", "from_spec",
           "measured_families", "predict_laws", "register", "sweep_families", "usage"]


#: What `Empirical` does with negative measured gaps (overlaps): refuse, clip to 0, drop them.
NEGATIVE_GAPS = ("error", "clip", "drop")


def _nonneg(name: str, value, *, allow_zero: bool = True) -> float:
    return _checks.number(value, name, 0.0, math.inf, lo_open=not allow_zero)


class _Gaps:
    """Base of the gap distributions: ``sample(rng, size)`` gives s >= 0 in the radii's unit."""

    __slots__ = ()
    #: Short name for tables and plot legends.
    label = "P(s)"

    def sample(self, rng: np.random.Generator, size) -> np.ndarray:  # pragma: no cover - abstract
        """Draw gaps.

        Parameters
        ----------
        rng : numpy.random.Generator
        size : int or tuple of int
            Output shape.

        Returns
        -------
        ndarray of float64, shape `size`
            Gaps s >= 0, in the length unit of the radii.
        """
        raise NotImplementedError

    @property
    def mean(self) -> float:  # pragma: no cover - abstract
        """Mean gap s̄ (length unit of the radii)."""
        raise NotImplementedError

    @property
    def upper(self) -> float:
        """Largest possible gap (``inf`` if unbounded)."""
        return math.inf

    def _pilot(self) -> np.ndarray:
        """A few thousand gaps from a private stream, to choose the block size (not the result)."""
        return self.sample(np.random.default_rng(0), 4096)


class Delta(_Gaps):
    """P^δ(s) = δ(s − value): every neighbour at the same gap.

    Parameters
    ----------
    value : float
        The gap, >= 0, in the length unit of the radii.
    """

    __slots__ = ("value",)
    label = "P^δ"

    def __init__(self, value: float):
        self.value = _nonneg("Delta gap value", value)

    def sample(self, rng, size):  # noqa: D102 - documented on the base
        return np.full(size, self.value)

    @property
    def mean(self) -> float:  # noqa: D102
        return self.value

    @property
    def upper(self) -> float:  # noqa: D102
        return self.value

    def _pilot(self):
        return np.array([self.value])

    def __repr__(self) -> str:
        return f"Delta({self.value!r})"


class Exponential(_Gaps):
    """P^λ(s) = exp(−s/λ) / λ with λ = s̄ (mean and standard deviation both λ).

    Parameters
    ----------
    mean : float
        λ >= 0 in the length unit of the radii (0 is the δ(s) limit).
    """

    __slots__ = ("_mean",)
    label = "P^λ"

    def __init__(self, mean: float):
        self._mean = _nonneg("Exponential mean", mean)

    def sample(self, rng, size):  # noqa: D102
        out = rng.standard_exponential(size)
        out *= self._mean
        return out

    @property
    def mean(self) -> float:  # noqa: D102
        return self._mean

    def __repr__(self) -> str:
        return f"Exponential({self._mean!r})"


class Contact(_Gaps):
    """The original model's two-valued law: s = 0 (contact) with probability p_z, else s.

    Parameters
    ----------
    p_z : float
        Fraction of neighbours in contact, in [0, 1].
    s : float
        Gap of the non-contact neighbours, >= 0, in the length unit of the radii.
    """

    __slots__ = ("p_z", "s")
    label = "contact"

    def __init__(self, p_z: float, s: float):
        p = _nonneg("Contact p_z", p_z)
        if p > 1:
            raise InputError(f"Contact p_z must be in [0, 1], got {p_z!r}")
        self.p_z = p
        self.s = _nonneg("Contact gap s", s)

    def sample(self, rng, size):  # noqa: D102
        return np.where(rng.random(size) < self.p_z, 0.0, self.s)

    @property
    def mean(self) -> float:  # noqa: D102
        return (1.0 - self.p_z) * self.s

    @property
    def upper(self) -> float:  # noqa: D102
        return self.s

    def __repr__(self) -> str:
        return f"Contact({self.p_z!r}, {self.s!r})"


class Empirical(_Gaps):
    """P^exp(s): resampling (with replacement) of measured gaps, e.g. pooled over frames.

    Parameters
    ----------
    samples : (K,) array_like of float
        Measured edge-to-edge gaps, >= 0, finite, in the length unit of the radii.
    cut : float, optional
        Keep only gaps ``s < cut`` (the paper's P^exp,cut with ``cut = r_S``).
    negative : {"error", "clip", "drop"}
        What to do with negative gaps (overlapping disks, measurement noise): refuse them
        (default), set them to 0 (contacts), or leave them out.

    Raises
    ------
    InputError
        Empty samples (before or after the cut), non-finite gaps, negative gaps with
        ``negative="error"``, a bad cut.
    """

    __slots__ = ("samples", "cut", "n_negative")

    def __init__(self, samples, cut: float | None = None, *, negative: str = "error"):
        try:
            s = np.asarray(samples, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"Empirical gaps must be an array of numbers, got {type(samples).__name__}") from None
        s = s.ravel()
        if s.size == 0:
            raise InputError("Empirical gaps: got an empty array, expected at least one gap")
        bad = ~np.isfinite(s)
        if bad.any():
            raise InputError(f"Empirical gaps must be finite: {int(bad.sum())} of {s.size} are NaN or infinite")
        negative = _checks.choice(negative, "negative", NEGATIVE_GAPS)
        neg = s < 0
        self.n_negative = int(neg.sum())
        if self.n_negative:
            if negative == "error":
                raise InputError(
                    f"Empirical gaps must be >= 0: {self.n_negative} of {s.size} are negative "
                    f"(min {s.min():.6g}; overlapping disks?); clip or drop them deliberately", key="negative")
            s = np.maximum(s, 0.0) if negative == "clip" else s[~neg]
            if s.size == 0:
                raise InputError(f"Empirical gaps: all {neg.size} gaps are negative, none left after dropping",
                                 key="negative")
        if cut is not None:
            cut = _nonneg("Empirical cut", cut, allow_zero=False)
            kept = s[s < cut]
            if kept.size == 0:
                raise InputError(f"Empirical gaps: none of the {s.size} gaps is below the cut {cut:.6g}")
            s = kept
        s = np.array(s)  # own copy
        s.setflags(write=False)
        self.samples = s
        self.cut = cut

    @classmethod
    def from_stats(cls, pooled, *, cut: bool = False, negative: str = "error") -> "Empirical":
        """P^exp (or P^exp,cut) of an analysed packing.

        Parameters
        ----------
        pooled : granopack.stats.PooledStats or FrameStats
            Anything with ``gaps`` ((M,) float, length unit) and ``r_small`` (r_S) attributes,
            e.g. ``granopack.stats.analyze(...)`` or ``read_analysis(path).pooled``.
        cut : bool
            Keep only s < r_S.
        negative : {"error", "clip", "drop"}
        """
        try:
            gaps, r_small = pooled.gaps, float(pooled.r_small)
        except AttributeError:
            raise InputError(f"Empirical.from_stats needs an object with gaps and r_small (PooledStats), "
                             f"got {type(pooled).__name__}") from None
        return cls(gaps, cut=r_small if cut else None, negative=negative)

    @property
    def label(self) -> str:  # noqa: D102
        return "P^exp" if self.cut is None else "P^exp,cut"

    def sample(self, rng, size):  # noqa: D102
        return self.samples[rng.integers(0, self.samples.size, size)]

    @property
    def mean(self) -> float:  # noqa: D102
        return float(self.samples.mean())

    @property
    def upper(self) -> float:  # noqa: D102
        return float(self.samples.max())

    def _pilot(self):
        return self.samples if self.samples.size <= 65536 else self.samples[:: self.samples.size // 65536]

    def __repr__(self) -> str:
        cut = "" if self.cut is None else f", cut={self.cut!r}"
        return f"Empirical(<{self.samples.size} gaps, mean {self.mean:.6g}>{cut})"



# --------------------------------------------------------------------------------------------
# the table

@dataclass(frozen=True)
class GapFamily:
    """One P(s) family.

    Attributes
    ----------
    name : str
        The one spelling: CLI, campaign file, JSON, HDF5 (letters, digits and ``-``).
    label : str
        The paper's symbol for legends and tables, e.g. ``"P^exp,cut(s)"``.
    description : str
        One line for ``--help``.
    parameters : tuple of str
        Names of the numbers of ``make``, in order, as ``--gaps NAME:P1:P2`` takes them
        (lengths in the unit of the radii); empty if the family needs measured gaps.
    make : callable, optional
        ``make(*numbers) -> gap law``.
    from_measured : callable, optional
        ``from_measured(measured, r_small) -> gap law``: `measured` is the run's gaps as an
        :class:`~granopack.granocentric.Empirical` (overlaps already handled), `r_small` its r_S.
    sweepable : bool
        ``make(s̄)`` is a one-parameter family of the mean gap (``model --sweep``).
    """

    name: str
    label: str
    description: str
    parameters: tuple[str, ...] = ()
    make: Callable[..., _Gaps] | None = None
    from_measured: Callable[[Empirical, float], _Gaps] | None = None
    sweepable: bool = False

    def __post_init__(self) -> None:
        if self.make is None and self.from_measured is None:
            raise ValueError(f"gap family {self.name!r} needs make or from_measured")
        if (self.make is None) != (not self.parameters):
            raise ValueError(f"gap family {self.name!r}: parameters go with make")
        if self.sweepable and len(self.parameters) != 1:
            raise ValueError(f"gap family {self.name!r}: a sweepable family takes one parameter, the mean gap")


#: Every family, by name, in declaration order.
GAP_FAMILIES: Registry[GapFamily] = Registry("gap family")


def register(family: GapFamily) -> GapFamily:
    """Add `family` to :data:`GAP_FAMILIES` (a name may be declared once)."""
    return GAP_FAMILIES.add(family.name, family)


def measured_families() -> tuple[str, ...]:
    """Names of the families a measured run can be compared with (default of ``model.gaps``)."""
    return tuple(k for k, f in GAP_FAMILIES.items() if f.from_measured is not None)


def sweep_families() -> tuple[str, ...]:
    """Names of the families whose mean gap ``model --sweep`` can vary."""
    return tuple(k for k, f in GAP_FAMILIES.items() if f.sweepable)


def family(name: str, key: str = "gap family", among: tuple[str, ...] | None = None) -> GapFamily:
    """The family called `name` (one of `among`, default all), or an InputError naming `key`."""
    return GAP_FAMILIES.lookup(name, key, among)


def predict_laws(measured: Empirical, r_small: float, names=None) -> dict[str, _Gaps]:
    """The gap laws of `names` (default :func:`measured_families`) built from one run's gaps."""
    names = measured_families() if names is None else tuple(names)
    return {k: family(k, among=measured_families()).from_measured(measured, r_small) for k in names}


@dataclass(frozen=True)
class GapSpec:
    """What a ``--gaps`` spec names: the gap law and, for ``NAME:FILE.h5``, the file's measurement.

    Attributes
    ----------
    law : gap law
        What :func:`granopack.granocentric.simulate` draws gaps from (length unit of the radii).
    measured : granopack.stats.Measured or None
        What `load` read (gaps, r_S and the measured P(r): ``radii``, ``weights``), so the model
        can use the file's own radii; None for a spec of numbers.
    """

    law: _Gaps
    measured: Measured | None = None


def from_spec(spec: str, *, load: Callable[[str], Measured], negative: str = "error", key: str = "--gaps") -> GapSpec:
    """A gap law from a spec ``NAME:P1[:P2...]`` (numbers) or ``NAME:FILE.h5`` (measured gaps).

    Parameters
    ----------
    spec : str
        E.g. ``"delta:3.5"``, ``"contact:0.1:2"``, ``"empirical-cut:run.h5"``. The older
        ``"empirical:FILE.h5:cut"`` still means ``"empirical-cut:FILE.h5"``.
    load : callable
        ``load(path) -> granopack.stats.Measured`` (anything with ``gaps`` and ``r_small``, in
        one length unit, and ``radii``, ``weights``): reads a measurement (the CLI passes
        :func:`granopack.store.read_gaps`; this module never reads files).
    negative : {"error", "clip", "drop"}
        What to do with negative measured gaps (see `Empirical`).
    key : str
        Where the spec came from, for messages.

    Returns
    -------
    GapSpec
        The law, and what `load` returned if the spec names a file.
    """
    name, _, rest = _checks.string(spec, key).partition(":")
    if name == "empirical" and rest.endswith(":cut"):
        name, rest = "empirical-cut", rest[: -len(":cut")]
    fam = family(name, f"{key} {spec!r}: gap family")
    if fam.make is not None:
        texts = rest.split(":") if rest else []
        try:
            numbers = [float(t) for t in texts]
        except ValueError:
            numbers = None
        if numbers is not None and len(numbers) == len(fam.parameters):
            try:
                return GapSpec(fam.make(*numbers))
            except InputError as exc:
                raise exc.at(f"{key} {spec!r}") from None
        if numbers is not None or fam.from_measured is None:
            raise InputError(f"{key} {spec!r}: expected {_usage(fam)}", key=key)
    if not rest:
        raise InputError(f"{key} {spec!r}: expected {_usage(fam)}", key=key)
    try:
        measured = load(rest)
    except InputError as exc:
        raise InputError(f"{key} {spec!r}: expected {_usage(fam)}; {exc}", key=key) from None
    try:
        return GapSpec(fam.from_measured(Empirical(measured.gaps, negative=negative), float(measured.r_small)),
                       measured)
    except InputError as exc:
        hint = " (see --negative-gaps)" if exc.key == "negative" else ""
        raise InputError(f"{key} {spec!r}: {exc}{hint}", key=key) from None


def _usage(fam: GapFamily) -> str:
    forms = []
    if fam.make is not None:
        forms.append(":".join((fam.name, *fam.parameters)))
    if fam.from_measured is not None:
        forms.append(f"{fam.name}:FILE.h5")
    return " or ".join(forms)


def usage() -> str:
    """Every spec form, for ``--help``."""
    return " | ".join(f"{_usage(f)} ({f.description})" for f in GAP_FAMILIES.values())


register(GapFamily(
    "empirical", "P^exp(s)", "the measured gaps of a `granopack analyze` file",
    from_measured=lambda measured, r_small: measured))
register(GapFamily(
    "empirical-cut", "P^exp,cut(s)", "the measured gaps below r_S",
    from_measured=lambda measured, r_small: Empirical(measured.samples, cut=r_small)))
register(GapFamily(
    "exponential", "P^λ(s)", "exponential of mean S (from a file: the measured mean)", ("S",),
    make=Exponential, from_measured=lambda measured, r_small: Exponential(measured.mean), sweepable=True))
register(GapFamily(
    "delta", "P^δ(s)", "every gap S (from a file: the measured mean)", ("S",),
    make=Delta, from_measured=lambda measured, r_small: Delta(measured.mean), sweepable=True))
register(GapFamily(
    "contact", "P^z(s)", "s = 0 with probability PZ, else S", ("PZ", "S"), make=Contact))
