"""The P(s) families of the granocentric model, declared once.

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

from dataclasses import dataclass
from typing import Callable

from . import _checks
from .errors import InputError
from .granocentric import Contact, Delta, Empirical, Exponential, _Gaps

__all__ = ["GAP_FAMILIES", "GapFamily", "from_spec", "measured_families", "register", "sweep_families"]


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
GAP_FAMILIES: dict[str, GapFamily] = {}


def register(family: GapFamily) -> GapFamily:
    """Add `family` to :data:`GAP_FAMILIES` (a name may be declared once)."""
    if family.name in GAP_FAMILIES:
        raise ValueError(f"gap family {family.name!r} is declared twice")
    GAP_FAMILIES[family.name] = family
    return family


def measured_families() -> tuple[str, ...]:
    """Names of the families a measured run can be compared with (default of ``model.gaps``)."""
    return tuple(k for k, f in GAP_FAMILIES.items() if f.from_measured is not None)


def sweep_families() -> tuple[str, ...]:
    """Names of the families whose mean gap ``model --sweep`` can vary."""
    return tuple(k for k, f in GAP_FAMILIES.items() if f.sweepable)


def family(name: str, key: str = "gap family", among: tuple[str, ...] | None = None) -> GapFamily:
    """The family called `name` (one of `among`, default all), or an InputError naming `key`."""
    return GAP_FAMILIES[_checks.choice(name, key, among if among is not None else tuple(GAP_FAMILIES))]


def predict_laws(measured: Empirical, r_small: float, names=None) -> dict[str, _Gaps]:
    """The gap laws of `names` (default :func:`measured_families`) built from one run's gaps."""
    names = measured_families() if names is None else tuple(names)
    return {k: family(k, among=measured_families()).from_measured(measured, r_small) for k in names}


def from_spec(spec: str, *, load: Callable[[str], tuple], negative: str = "error", key: str = "--gaps") -> _Gaps:
    """A gap law from a spec ``NAME:P1[:P2...]`` (numbers) or ``NAME:FILE.h5`` (measured gaps).

    Parameters
    ----------
    spec : str
        E.g. ``"delta:3.5"``, ``"contact:0.1:2"``, ``"empirical-cut:run.h5"``. The older
        ``"empirical:FILE.h5:cut"`` still means ``"empirical-cut:FILE.h5"``.
    load : callable
        ``load(path) -> (gaps, r_small)``: reads measured gaps (the CLI passes
        :func:`granopack.store.read_gaps`; this module never reads files).
    negative : {"error", "clip", "drop"}
        What to do with negative measured gaps (see `Empirical`).
    key : str
        Where the spec came from, for messages.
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
                return fam.make(*numbers)
            except InputError as exc:
                raise exc.at(f"{key} {spec!r}") from None
        if numbers is not None or fam.from_measured is None:
            raise InputError(f"{key} {spec!r}: expected {_usage(fam)}", key=key)
    if not rest:
        raise InputError(f"{key} {spec!r}: expected {_usage(fam)}", key=key)
    gaps, r_small = load(rest)
    try:
        return fam.from_measured(Empirical(gaps, negative=negative), float(r_small))
    except InputError as exc:
        hint = " (see --negative-gaps)" if "negative" in str(exc) else ""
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
