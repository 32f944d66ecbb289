"""The parameters of a Lubachevsky–Stillinger packing run, declared once.

The protocol is Lubachevsky–Stillinger-style growth of 2D disks in a periodic square box:
disks are inserted at random positions at a small fraction of their final size, every radius
grows linearly in time in proportion to its final radius until the final radii are reached (the
box is sized so that the final radii give the target area fraction Φ exactly), then the packing
relaxes at constant radii until the largest overlap is below a tolerance. Friction μ acts at
contacts; a global viscous drag of rate η/τ takes the energy out.

Units: lengths are in the unit of the radii (default the paper's 43/29, any unit); time is in
units of ``τ = sqrt(m_S / k_n)``, with ``m_S`` the mass of a small disk and ``k_n`` the normal
contact stiffness of two small disks (every engine sets ``m_S = k_n = 1``).

Each field of :class:`GrowthParameters` carries its own declaration in its metadata: the check
that validates it (a :mod:`granopack._checks` function with its range) and a one-line ``help``
that ``granopack render`` and ``granopack run`` turn into their options, so a new parameter is
one field here and nothing else.
"""
from __future__ import annotations

import math
from dataclasses import MISSING, asdict, dataclass, field, fields
from functools import partial
from typing import Any, Callable

import numpy as np

from ._checks import integer, number, number_tuple
from ._constants import PAPER_RADII, PAPER_WEIGHTS
from .box import Box
from .errors import InputError

__all__ = ["MAX_SEED", "MIN_BOX_RADII", "GrowthParameters"]

#: The smallest box edge allowed, in units of the largest radius: below it an engine's periodic
#: images (LAMMPS ghost atoms, YADE's periodic collider) interact with themselves.
MIN_BOX_RADII = 8.0

#: Seeds are offset per species (LAMMPS takes seeds 1 ... 900 000 000).
MAX_SEED = 899_999_000


def _optional(check: Callable[[Any, str], Any]) -> Callable[[Any, str], Any]:
    """`check`, with None accepted as "not set" (``__wrapped__`` is `check`, for the schema)."""
    optional = lambda value, key: None if value is None else check(value, key)  # noqa: E731
    optional.__wrapped__ = check
    return optional


def _param(help: str, check: Callable[[Any, str], Any], default: Any = MISSING, *, example: Any = None,
           metavar: str | None = None, default_text: str | None = None, required_by_run: bool = False) -> Any:
    """A field of :class:`GrowthParameters` with its declaration in the metadata.

    Parameters
    ----------
    help : str
        One line for ``--help``, with the range.
    check : callable
        ``check(value, key) -> value``, a :mod:`granopack._checks` function with its bounds.
    default
        The default of the field (none for a field every run must give).
    example
        What ``granopack render`` uses for a field without a default (the acceptance run).
    metavar, default_text : str, optional
        The option's placeholder and, when the default needs words, how ``--help`` says it.
    required_by_run : bool
        ``granopack run`` requires the option (the parameters that name a run folder).
    """
    meta = dict(help=help, check=check, example=example, metavar=metavar, default_text=default_text,
                required_by_run=required_by_run)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class GrowthParameters:
    """Validated parameters of one Lubachevsky–Stillinger packing run.

    Every field is a number (or a tuple of numbers); a string is refused even when it spells
    a number, so nothing free-form can reach an engine input.

    Parameters
    ----------
    n : int
        Number of disks, 2 ... 10⁷ (and enough for a box edge of at least 8 r_L).
    phi : float
        Target global area fraction Σ π r² / box area, in (0, 0.9).
    mu : float
        Coulomb friction coefficient at contacts, in [0, 10].
    eta : float
        Global viscous damping rate in units of 1/τ, in (0, 10]: every disk feels the drag
        force ``-η (m_i/τ) v_i``. Default 0.3.
    seed : int
        Seed of the random insertion, 0 ... 899 999 000. Same seed, same packing (1 MPI rank,
        1 thread).
    radii : tuple of float
        The discrete size distribution's radii, distinct, > 0, in the length unit of the run
        (default the paper's (43, 29)). Species k is atom type k + 1.
    weights : tuple of float
        Relative number weights of the radii, > 0 (default (1, 2): one large for two small).
        The counts are ``n × weight`` rounded by largest remainder, so they are exact and
        reproducible, not drawn.
    growth_steps : int
        Duration of the growth in time steps, 1 ... 10⁹ (default 20 000).
    timestep : float
        Time step in units of τ, in (0, 0.5] (default 0.1).
    tolerance : float
        Relaxation ends when the largest overlap r_i + r_j − d_ij is below ``tolerance × r_S``
        (r_S the smallest radius of the disks); in (0, 0.5], default 1e-3.
    relax_steps : int
        Most relaxation steps before the run is declared failed, 1 ... 10⁹ (default 100 000).
    check_every : int
        Steps between two overlap checks during relaxation, 1 ... 10⁶ (default 100).
    dump_every : int or None
        Interval of the growth trajectory ``traj.dump``, in steps; None (default) for none.
    thermo_every : int
        Interval of the engine's progress lines in the log, in steps (default 1000).
    initial_scale : float
        Radii at insertion, as a fraction of the final radii, in [1e-6, 0.5] (default 1e-3;
        exactly 0 gives NaN coordinates in LAMMPS).

    Raises
    ------
    InputError
        For a value of the wrong type or out of range, naming the field and the range
        (``exc.key`` is the field).
    """

    n: int = _param("number of disks", partial(integer, lo=2, hi=10**7), example=10_000, required_by_run=True)
    phi: float = _param("target global area fraction, in (0, 0.9)",
                        partial(number, lo=0.0, hi=0.9, lo_open=True, hi_open=True), example=0.742,
                        required_by_run=True)
    mu: float = _param("friction coefficient, in [0, 10]", partial(number, lo=0.0, hi=10.0), 0.5,
                       required_by_run=True)
    eta: float = _param("global viscous damping rate in 1/tau, in (0, 10]",
                        partial(number, lo=0.0, hi=10.0, lo_open=True), 0.3)
    seed: int = _param("seed of the random insertion, >= 0", partial(integer, lo=0, hi=MAX_SEED), 0,
                       required_by_run=True)
    radii: tuple[float, ...] = _param("radii of the discrete size distribution",
                                      partial(number_tuple, lo=0.0, hi=1e12), PAPER_RADII,
                                      metavar="R1,R2,...")
    weights: tuple[float, ...] = _param("relative number weights of the radii",
                                        partial(number_tuple, lo=0.0, hi=1e12), PAPER_WEIGHTS,
                                        metavar="W1,W2,...",
                                        default_text="1,2 with the default radii, equal weights with --radii")
    growth_steps: int = _param("duration of the growth, in time steps", partial(integer, lo=1, hi=10**9),
                               20_000, metavar="S")
    timestep: float = _param("time step in units of tau = sqrt(m_S/k_n), in (0, 0.5]",
                             partial(number, lo=0.0, hi=0.5, lo_open=True), 0.1, metavar="DT")
    tolerance: float = _param("largest overlap allowed at the end, in units of r_S, in (0, 0.5]",
                              partial(number, lo=0.0, hi=0.5, lo_open=True), 1e-3, metavar="TOL")
    relax_steps: int = _param("most relaxation steps before the run fails", partial(integer, lo=1, hi=10**9),
                              100_000, metavar="S")
    check_every: int = _param("steps between overlap checks during relaxation",
                              partial(integer, lo=1, hi=10**6), 100, metavar="S")
    dump_every: int | None = _param("write the growth trajectory traj.dump every S steps",
                                    _optional(partial(integer, lo=1, hi=10**9)), None, metavar="S")
    thermo_every: int = _param("steps between progress lines in the engine log",
                               partial(integer, lo=1, hi=10**9), 1000, metavar="S")
    initial_scale: float = _param("radii at insertion, as a fraction of the final radii, in [1e-6, 0.5]",
                                  partial(number, lo=1e-6, hi=0.5), 1e-3, metavar="F")

    def __post_init__(self) -> None:
        checked = {f.name: f.metadata["check"](getattr(self, f.name), f.name) for f in fields(self)}
        if len(checked["weights"]) != len(checked["radii"]):
            raise InputError(
                f"weights must have one entry per radius: {len(checked['radii'])} radii, "
                f"{len(checked['weights'])} weights", key="weights",
            )
        if len(set(checked["radii"])) != len(checked["radii"]):
            raise InputError(f"radii must be distinct, got {self.radii!r}", key="radii")
        for name, value in checked.items():
            object.__setattr__(self, name, value)
        if self.box_length < MIN_BOX_RADII * self.r_large:
            w = np.asarray(self.weights) / np.sum(self.weights)
            mean_r2 = float(np.sum(w * np.square(self.radii)))
            need = math.ceil(self.phi * (MIN_BOX_RADII * self.r_large) ** 2 / (math.pi * mean_r2))
            raise InputError(
                f"n = {self.n} disks give a box edge of {self.box_length:.4g}, below {MIN_BOX_RADII:g} r_L = "
                f"{MIN_BOX_RADII * self.r_large:.4g}; expected n >= about {need} at phi = {self.phi:g}", key="n",
            )

    @classmethod
    def from_options(cls, **options: Any) -> "GrowthParameters":
        """The parameters from command-line style options: None means "the default", and radii
        given without weights are equally likely (the paper's 1 : 2 goes with its radii only)."""
        given = {k: v for k, v in options.items() if v is not None}
        if "radii" in given and "weights" not in given:
            given["weights"] = (1.0,) * len(given["radii"])
        return cls(**given)

    # derived quantities -----------------------------------------------------------------

    @property
    def counts(self) -> tuple[int, ...]:
        """Number of disks of each species (largest-remainder rounding of n × weights)."""
        return _counts(self.n, self.weights)

    @property
    def r_small(self) -> float:
        """r_S, the smallest radius of the disks (species with a count of 0 aside): the unit of
        overlaps and gaps, as in :mod:`granopack.stats`."""
        return min(r for r, k in zip(self.radii, self.counts) if k > 0)

    @property
    def r_large(self) -> float:
        """The largest radius of the disks (species with a count of 0 aside)."""
        return max(r for r, k in zip(self.radii, self.counts) if k > 0)

    @property
    def disk_area(self) -> float:
        """Σ π r² of the final disks, in length unit squared."""
        return math.pi * sum(k * r * r for k, r in zip(self.counts, self.radii))

    @property
    def box_length(self) -> float:
        """Edge of the periodic square box ``[0, L)²`` that makes the final Φ exact."""
        return math.sqrt(self.disk_area / self.phi)

    @property
    def box(self) -> Box:
        """The periodic box of the run."""
        return Box.square(self.box_length, periodic=True)

    def to_dict(self) -> dict:
        """The fields as a plain dict (tuples as lists), for JSON and HDF5 attributes."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of the parameters, in declaration order."""
        return tuple(f.name for f in fields(cls))


def _counts(n: int, weights: tuple[float, ...]) -> tuple[int, ...]:
    w = np.asarray(weights, dtype=np.float64)
    exact = n * w / w.sum()
    base = np.floor(exact).astype(np.int64)
    rest = n - int(base.sum())
    order = np.argsort(-(exact - base), kind="stable")  # ties: the first species first
    base[order[:rest]] += 1
    return tuple(int(k) for k in base)
