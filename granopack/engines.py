"""Packing generation: validated parameters, engine inputs rendered from Jinja templates, and
granopack's own overlap check of what an engine wrote.

The protocol is Lubachevsky–Stillinger-style growth of 2D disks in a periodic square box:
disks are inserted at random positions at a small fraction of their final size, every radius
grows linearly in time in proportion to its final radius until the final radii are reached (the
box is sized so that the final radii give the target area fraction Φ exactly), then the packing
relaxes at constant radii until the largest overlap is below a tolerance. Friction μ acts at
contacts; a global viscous drag of rate η/τ takes the energy out.

Units: lengths are in the unit of the radii (default the paper's 43/29, any unit); time is in
units of ``τ = sqrt(m_S / k_n)``, with ``m_S`` the mass of a small disk and ``k_n`` the normal
contact stiffness of two small disks (both engines set ``m_S = k_n = 1``). The engine runs live
in :mod:`granopack.runners`; this module never starts a process.

Nothing the user types reaches a template as text: :class:`GrowthParameters` accepts numbers
only (a string, even a numeric one, is refused), checks every range, and the rendering context
is checked again to hold only numbers before any template sees it.
"""
from __future__ import annotations

import math
import numbers
import os
import shlex
from dataclasses import asdict, dataclass, fields
from importlib.resources import files
from pathlib import Path

import jinja2
import numpy as np
from jinja2.loaders import split_template_path

from .box import Box
from .errors import InputError
from .synthetic import PAPER_RADII, PAPER_WEIGHTS

__all__ = [
    "ENGINES",
    "GrowthParameters",
    "area_fraction",
    "input_name",
    "max_overlap",
    "overlaps",
    "render",
    "render_context",
    "template_environment",
    "template_name",
]

#: Engines that granopack can drive.
ENGINES = ("lammps", "yade")

_TEMPLATES = {"lammps": "lammps/in.ls.j2", "yade": "yade/script.py.j2"}
_INPUTS = {"lammps": "in.ls", "yade": "script.py"}

#: The smallest box edge allowed, in units of the largest radius: below it an engine's periodic
#: images (LAMMPS ghost atoms, YADE's periodic collider) interact with themselves.
MIN_BOX_RADII = 8.0

#: Neighbour skin of LAMMPS and Verlet distance of YADE's collider, in units of r_S.
SKIN_RS = 0.3

#: Seeds are offset per species (LAMMPS takes seeds 1 ... 900 000 000).
MAX_SEED = 899_999_000


def _check_engine(engine) -> str:
    if engine not in ENGINES:
        raise InputError(f"engine {engine!r} is not a valid option. Please choose one of {', '.join(ENGINES)}")
    return engine


def template_name(engine: str) -> str:
    """The template rendered for `engine` (a path inside the template folders)."""
    return _TEMPLATES[_check_engine(engine)]


def input_name(engine: str) -> str:
    """File name of the rendered input in a run folder (``in.ls`` or ``script.py``)."""
    return _INPUTS[_check_engine(engine)]


# --------------------------------------------------------------------------------------------
# Parameters


def _number(name: str, value, lo: float, hi: float, *, lo_open: bool = False, hi_open: bool = False) -> float:
    """A finite real in [lo, hi] (either end open on request); refuses strings and booleans outright."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise InputError(f"{name} must be a number, got {value!r} ({type(value).__name__})", key=name)
    x = float(value)
    if not math.isfinite(x):
        raise InputError(f"{name} must be finite, got {value!r}", key=name)
    if x < lo or x > hi or (lo_open and x == lo) or (hi_open and x == hi):
        raise InputError(
            f"{name} must be in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}, got {value!r}",
            key=name)
    return x


def _integer(name: str, value, lo: int, hi: int) -> int:
    """An int in [lo, hi]; refuses strings, booleans and floats."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise InputError(f"{name} must be an integer, got {value!r} ({type(value).__name__})", key=name)
    k = int(value)
    if not lo <= k <= hi:
        raise InputError(f"{name} must be in [{lo}, {hi}], got {value!r}", key=name)
    return k


def _numbers(name: str, value, lo: float, hi: float, max_len: int = 8) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise InputError(f"{name} must be a sequence of numbers, got {value!r}", key=name)
    if not 1 <= len(value) <= max_len:
        raise InputError(f"{name} must hold 1 to {max_len} numbers, got {len(value)}", key=name)
    return tuple(_number(f"{name}[{k}]", v, lo, hi, lo_open=True) for k, v in enumerate(value))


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
        For a value of the wrong type or out of range, naming the field and the range.
    """

    n: int
    phi: float
    mu: float = 0.5
    eta: float = 0.3
    seed: int = 0
    radii: tuple[float, ...] = PAPER_RADII
    weights: tuple[float, ...] = PAPER_WEIGHTS
    growth_steps: int = 20_000
    timestep: float = 0.1
    tolerance: float = 1e-3
    relax_steps: int = 100_000
    check_every: int = 100
    dump_every: int | None = None
    thermo_every: int = 1000
    initial_scale: float = 1e-3

    def __post_init__(self) -> None:
        checked = {
            "n": _integer("n", self.n, 2, 10**7),
            "phi": _number("phi", self.phi, 0.0, 0.9, lo_open=True, hi_open=True),
            "mu": _number("mu", self.mu, 0.0, 10.0),
            "eta": _number("eta", self.eta, 0.0, 10.0, lo_open=True),
            "seed": _integer("seed", self.seed, 0, MAX_SEED),
            "radii": _numbers("radii", self.radii, 0.0, 1e12),
            "weights": _numbers("weights", self.weights, 0.0, 1e12),
            "growth_steps": _integer("growth_steps", self.growth_steps, 1, 10**9),
            "timestep": _number("timestep", self.timestep, 0.0, 0.5, lo_open=True),
            "tolerance": _number("tolerance", self.tolerance, 0.0, 0.5, lo_open=True),
            "relax_steps": _integer("relax_steps", self.relax_steps, 1, 10**9),
            "check_every": _integer("check_every", self.check_every, 1, 10**6),
            "dump_every": None if self.dump_every is None else _integer("dump_every", self.dump_every, 1, 10**9),
            "thermo_every": _integer("thermo_every", self.thermo_every, 1, 10**9),
            "initial_scale": _number("initial_scale", self.initial_scale, 1e-6, 0.5),
        }
        if len(checked["weights"]) != len(checked["radii"]):
            raise InputError(
                f"weights must have one entry per radius: {len(checked['radii'])} radii, "
                f"{len(checked['weights'])} weights", key="weights")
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
                f"{MIN_BOX_RADII * self.r_large:.4g}; expected n >= about {need} at phi = {self.phi:g}", key="n")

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


# --------------------------------------------------------------------------------------------
# Rendering


class _ResourceLoader(jinja2.BaseLoader):
    """Templates shipped inside the package, read through importlib.resources.

    Works the same from a checkout (editable install) and from an installed wheel, zipped or
    not, because it never assumes the resources are plain files on disk.
    """

    def __init__(self, package: str = "granopack.templates") -> None:
        self.package = package

    def get_source(self, environment, template):  # noqa: D102 - jinja2 API
        node = files(self.package)
        for part in split_template_path(template):  # refuses '..'
            node = node.joinpath(part)
        if not node.is_file():
            raise jinja2.TemplateNotFound(template)
        return node.read_text(encoding="utf-8"), None, lambda: True

    def list_templates(self):  # noqa: D102 - jinja2 API
        out = []

        def walk(node, prefix):
            for child in node.iterdir():
                if child.is_dir():
                    walk(child, f"{prefix}{child.name}/")
                elif child.name.endswith(".j2"):
                    out.append(prefix + child.name)

        walk(files(self.package), "")
        return sorted(out)


def template_environment(template_dir=None) -> jinja2.Environment:
    """The Jinja environment that renders engine inputs.

    Parameters
    ----------
    template_dir : path-like, optional
        A folder of the user's own templates, searched first: a file ``lammps/in.ls.j2`` there
        replaces granopack's. The package's templates stay reachable under the prefix
        ``granopack/`` (``{% extends "granopack/lammps/in.ls.j2" %}`` and ``{{ super() }}``
        to change one block only).

    Returns
    -------
    jinja2.Environment
        With ``StrictUndefined`` (a misspelt variable is an error, not an empty string) and
        the filters ``num`` (a number, at full precision), ``pytuple`` (a Python tuple literal
        of numbers) and ``shquote`` (``shlex.quote``, for anything that reaches a shell).
    """
    package = _ResourceLoader()
    loaders: list[jinja2.BaseLoader] = []
    if template_dir is not None:
        folder = Path(os.fspath(template_dir))
        if not folder.is_dir():
            raise InputError(f"template folder {str(folder)!r} is not a directory")
        loaders.append(jinja2.FileSystemLoader(str(folder)))
    loaders += [package, jinja2.PrefixLoader({"granopack": package})]
    env = jinja2.Environment(
        loader=jinja2.ChoiceLoader(loaders),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,
    )
    env.filters["num"] = _num
    env.filters["pytuple"] = _pytuple
    env.filters["shquote"] = lambda value: shlex.quote(str(value))
    return env


def _num(value) -> str:
    """A number as text that LAMMPS and Python both read back exactly."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"the num filter takes a number, got {value!r}")
    if isinstance(value, numbers.Integral):
        return str(int(value))
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"the num filter takes a finite number, got {value!r}")
    return repr(x)


def _pytuple(values) -> str:
    items = [_num(v) for v in values]
    return "(" + ", ".join(items) + ("," if len(items) == 1 else "") + ")"


def _check_leaves(value, where: str = "context") -> None:
    """Defence in depth: the rendering context holds numbers, booleans and None only."""
    if value is None or isinstance(value, (bool, numbers.Integral)):
        return
    if isinstance(value, numbers.Real):
        if not math.isfinite(float(value)):
            raise ValueError(f"{where} is not finite: {value!r}")
        return
    if isinstance(value, dict):
        for k, v in value.items():
            _check_leaves(v, f"{where}.{k}")
        return
    if isinstance(value, (tuple, list)):
        for k, v in enumerate(value):
            _check_leaves(v, f"{where}[{k}]")
        return
    raise TypeError(f"{where} must hold numbers only, got {type(value).__name__} {value!r}")


def render_context(params: GrowthParameters, engine: str) -> dict:
    """Everything a template sees: the parameters and the derived, engine-specific numbers.

    Parameters
    ----------
    params : GrowthParameters
    engine : {'lammps', 'yade'}

    Returns
    -------
    dict
        ``p`` (the parameters), ``counts``, ``box_length``, ``r_small``, ``r_large``,
        ``skin``, ``seeds`` (one per species), ``masses`` (in units of m_S), and per engine
        the model constants (LAMMPS: ``density``, ``kn``, ``drag``; YADE: ``young``,
        ``density``, ``poisson``, ``friction_angle``, ``cell_height``, ``drag_nu``).
        Numbers only.
    """
    _check_engine(engine)
    if not isinstance(params, GrowthParameters):
        raise InputError(f"params must be a GrowthParameters, got {type(params).__name__}")
    p = params
    rs = p.r_small
    ctx = {
        "p": p.to_dict(),
        "species": len(p.radii),
        "counts": p.counts,
        "box_length": p.box_length,
        "r_small": rs,
        "r_large": p.r_large,
        "skin": SKIN_RS * rs,
        "seeds": tuple(p.seed + 1 + k for k in range(len(p.radii))),
        "diameters": tuple(2.0 * r for r in p.radii),
    }
    if engine == "lammps":
        # 2D discs: mass π r² ρ with ρ making m_S = 1; Hooke stiffness k_n = 1, so τ = 1.
        masses = tuple((r / rs) ** 2 for r in p.radii)
        ctx |= {
            "masses": masses,
            "density": 1.0 / (math.pi * rs * rs),
            "kn": 1.0,
            "drag": tuple(p.eta * m for m in masses),  # fix viscous γ_k = η m_k / τ
        }
    else:
        # 3D spheres in the z = 0 plane: mass 4/3 π r³ ρ with m_S = 1; FrictPhys gives
        # k_n = 2 E r_i r_j / (r_i + r_j), = E r_S for two small spheres: E = 1 / r_S, τ = 1.
        masses = tuple((r / rs) ** 3 for r in p.radii)
        ctx |= {
            "masses": masses,
            "density": 3.0 / (4.0 * math.pi * rs**3),
            "young": 1.0 / rs,
            "poisson": 2.0 / 7.0,  # k_t / k_n, as LAMMPS's default for gran/hooke/history
            "friction_angle": math.atan(p.mu),
            "cell_height": MIN_BOX_RADII * p.r_large,
            # LinearDragEngine applies -6π ν r v with r the *current* radius; the script divides
            # by the current scale so that the drag stays -η m_k v / τ during growth.
            "drag_nu": tuple(p.eta * m / (6.0 * math.pi * r) for m, r in zip(masses, p.radii)),
        }
    _check_leaves(ctx)
    return ctx


def render(params: GrowthParameters, engine: str, *, template_dir=None) -> str:
    """The engine input for `params`: a LAMMPS input script or a YADE Python script.

    Parameters
    ----------
    params : GrowthParameters
    engine : {'lammps', 'yade'}
    template_dir : path-like, optional
        A folder of templates searched before granopack's (see :func:`template_environment`).

    Returns
    -------
    str
        The input, as the runner writes it into the run folder (``in.ls`` / ``script.py``).
        Its files are all relative to the run folder: ``final.dump``, ``traj.dump``,
        ``log.lammps``.

    Raises
    ------
    InputError
        For an unknown engine, a bad parameter object or a template folder that is not one;
        a template error (a misspelt variable under ``StrictUndefined``, a syntax error) says
        which template and line.
    """
    ctx = render_context(params, engine)
    env = template_environment(template_dir)
    name = template_name(engine)
    try:
        return env.get_template(name).render(ctx)
    except jinja2.TemplateSyntaxError as exc:
        raise InputError(f"template {exc.filename or exc.name}, line {exc.lineno}: {exc.message}") from None
    except jinja2.UndefinedError as exc:
        raise InputError(f"template {name}: {exc.message}") from None


# --------------------------------------------------------------------------------------------
# granopack's own checks of an engine's output


def _tree(positions: np.ndarray, radii: np.ndarray, box: Box):
    pos = np.asarray(positions, dtype=np.float64) - np.asarray(box.lo)
    sizes = np.empty(2)
    for axis in range(2):
        if box.periodic[axis]:
            pos[:, axis] = np.mod(pos[:, axis], box.lengths[axis])
            pos[pos[:, axis] >= box.lengths[axis], axis] = 0.0
            sizes[axis] = box.lengths[axis]
        else:  # a torus too large to wrap: no pair is found across it
            shift = pos[:, axis].min()
            pos[:, axis] -= shift
            sizes[axis] = 2.0 * (pos[:, axis].max() + 4.0 * float(radii.max())) + 1.0
    from scipy.spatial import cKDTree  # here, not at import: every CLI start would pay for it

    return cKDTree(pos, boxsize=sizes), pos


def overlaps(positions, radii, box: Box) -> tuple[np.ndarray, np.ndarray]:
    """Every overlapping pair of disks, found with a periodic KD-tree.

    Parameters
    ----------
    positions : (N, 2) array_like of float
        Disk centres, length unit of the radii.
    radii : (N,) array_like of float
        Disk radii, > 0.
    box : Box
        Periodic axes use the minimum image.

    Returns
    -------
    pairs : (M, 2) int64
        Indices i < j of the disks that overlap (r_i + r_j > d_ij), sorted.
    overlap : (M,) float64
        Their overlaps r_i + r_j − d_ij > 0, in length units.
    """
    pos = np.asarray(positions, dtype=np.float64)
    rad = np.asarray(radii, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 2 or rad.shape != (pos.shape[0],):
        raise InputError(f"expected positions (N, 2) and radii (N,), got {pos.shape} and {rad.shape}")
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(rad)) and np.all(rad > 0)):
        raise InputError("positions must be finite and radii finite and > 0")
    tree, _ = _tree(pos, rad, box)
    pairs = tree.query_pairs(2.0 * float(rad.max()), output_type="ndarray").astype(np.int64)
    if pairs.size == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    d = box.minimum_image(pos[pairs[:, 1]] - pos[pairs[:, 0]])
    ov = rad[pairs[:, 0]] + rad[pairs[:, 1]] - np.hypot(d[:, 0], d[:, 1])
    keep = ov > 0
    pairs, ov = np.sort(pairs[keep], axis=1), ov[keep]
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return pairs[order], ov[order]


def max_overlap(positions, radii, box: Box) -> float:
    """The largest overlap r_i + r_j − d_ij of any two disks (length units; 0 if none).

    Independent of any engine: a periodic KD-tree over the centres, exact minimum-image
    distances. Divide by r_S for the tolerance of :class:`GrowthParameters`.
    """
    _, ov = overlaps(positions, radii, box)
    return float(ov.max()) if ov.size else 0.0


def area_fraction(radii, box: Box) -> float:
    """The global area fraction Σ π r² / box area of disks in `box`."""
    rad = np.asarray(radii, dtype=np.float64)
    return float(np.pi * np.sum(rad * rad) / box.area)
