"""The `Packing` every reader yields and every analysis takes, and its `Provenance`."""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from typing import Iterable, Iterator, Mapping

import numpy as np

from .._checks import array, disks, readonly
from ..box import Box
from ..errors import InputError
from .frames import Deferred

__all__ = ["Packing", "Provenance", "EXCLUDED", "check_types", "parse_types", "select_types", "select_frames"]

#: What happens to the particles a type selection leaves out: kept in the tessellation as
#: boundaries (not counted), or removed before it.
EXCLUDED = ("boundaries", "removed")

#: Ids, types and frame labels read as float64 are exact integers below 2**53 only (a larger
#: number in a file may already have been rounded to another integer).
MAX_EXACT = 2.0**53


@dataclass(frozen=True)
class Provenance:
    """Where a packing came from (what `granopack.store` writes beside its samples).

    Attributes
    ----------
    file : str or None
        The path as given to the reader.
    format : str or None
        The reader's format name (``'lammps'``, ``'yade'``, ``'plain'``, ...).
    frame : int or None
        0-based index of the frame in its file.
    timestep : int or None
        The engine's step number (or the frame label of a plain table).
    line : int or None
        1-based line where the frame starts.
    length_unit : str or None
        The length unit of positions and radii, None when unknown.
    boundary : str or None
        The boundary flags as the file gave them (``'pp ff pp'``), None when it has none.
    z_bounds : (2,) tuple of float or None
        The z bounds (lo, hi) of the file's box when it held a 2D packing in a 3D box (a LAMMPS
        ``dimension 2`` slab, ``-0.5 0.5``), length unit; what ``analyze --export`` writes back.
        None otherwise.
    tilted_header : bool
        The file wrote the frame's box as triclinic (LAMMPS' ``ITEM: BOX BOUNDS xy xz yz``), also
        where all three tilts are 0 (a sheared series passing zero); ``analyze --export`` keeps it.
    """

    file: str | None = None
    format: str | None = None
    frame: int | None = None
    timestep: int | None = None
    line: int | None = None
    length_unit: str | None = None
    boundary: str | None = None
    z_bounds: tuple[float, float] | None = None
    tilted_header: bool = False

    def where(self, line: int | None = None) -> str:
        """``'FILE, frame K (timestep T), line L: '`` from what is known (empty when nothing is)."""
        parts = []
        if self.file is not None:
            parts.append(str(self.file))
        if self.frame is not None:
            parts.append(f"frame {self.frame}" + (f" (timestep {self.timestep})" if self.timestep is not None else ""))
        if line is not None:
            parts.append(f"line {line}")
        return ", ".join(parts) + ": " if parts else ""


@dataclass(frozen=True, eq=False)
class Packing:
    """One frame of disks (2D) or spheres (3D): what every reader yields and every analysis takes.

    Attributes
    ----------
    positions : (N, d) float64, d = ``box.dim`` (2 or 3)
        Particle centres, in the length unit of the source; folded into the box on periodic axes
        (into the parallelepiped of a triclinic box: fractional coordinates in [0, 1)).
    radii : (N,) float64
        Particle radii, > 0, same unit.
    types : (N,) int64
        Species (LAMMPS atom type, YADE material id, or 1 when the source has none).
    ids : (N,) int64
        Particle ids, unique (readers sort them ascending; LAMMPS atom ids, row numbers otherwise).
    box : Box
        The box; bounded axes must contain every centre strictly inside.
    timestep : int or None
        The engine's step number, if the source has one (also ``source.timestep``).
    source : Provenance
        Where the frame came from.
    extra : mapping of str to (N,) float64
        Other per-particle columns of the source, by name, in the same (id) order; empty unless
        the reader was asked to keep them (``keep_columns=True`` for LAMMPS dumps). May hold NaN.
    counted : (N,) bool, optional
        Which particles the statistics count (default: all); the others still shape the
        tessellation, as boundaries (walls, frozen particles: :func:`select_types`).

    All arrays are read-only.
    """

    positions: np.ndarray
    radii: np.ndarray
    types: np.ndarray
    ids: np.ndarray
    box: Box
    timestep: int | None = None
    source: Provenance = field(default_factory=Provenance)
    extra: Mapping[str, np.ndarray] = field(default_factory=dict)
    counted: np.ndarray | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.source, Provenance):
            raise InputError(f"source must be a granopack.io.Provenance, got {type(self.source).__name__}", key="source")
        if self.timestep is not None and (isinstance(self.timestep, bool) or not isinstance(self.timestep, (int, np.integer))):
            raise InputError(f"{self.source.where()}timestep must be an int or None, got {self.timestep!r}", key="timestep")
        timestep = None if self.timestep is None else int(self.timestep)
        source = replace(self.source, timestep=timestep)
        where = source.where()
        if not isinstance(self.box, Box):
            raise InputError(f"{where}box must be a granopack.Box, got {type(self.box).__name__}", key="box")
        try:
            n = array(self.positions, "positions", (None, self.box.dim), finite=False).shape[0]
            ids = _integers(self.ids, "ids", n)
            types = _integers(self.types, "types", n)
            pos, rad = disks(self.positions, self.radii, self.box, ids=ids)
        except (InputError, ValueError) as exc:
            raise InputError(f"{where}{exc}", key=getattr(exc, "key", None)) from None
        sorted_ids = ids if np.all(ids[1:] > ids[:-1]) else np.sort(ids)  # readers give them increasing
        dup = np.flatnonzero(sorted_ids[1:] == sorted_ids[:-1])
        if dup.size:
            raise InputError(f"{where}particle id {sorted_ids[dup[0]]} appears twice; expected unique ids", key="ids")
        _fold(pos, self.box)
        try:
            items = dict(self.extra).items()
        except (TypeError, ValueError):
            raise InputError(f"{where}extra must map column names to (N,) arrays, got {self.extra!r}",
                             key="extra") from None
        extra = {}
        for k, v in items:
            try:
                extra[str(k)] = readonly(array(v, f"extra column {k!r}", (n,), finite=False))
            except InputError as exc:
                raise InputError(f"{where}{exc}", key="extra") from None
        if self.counted is None:
            counted = np.ones(n, dtype=bool)
        else:
            raw = np.asarray(self.counted)
            if raw.dtype != np.bool_ or raw.shape != (n,):
                raise InputError(f"{where}counted must be ({n},) booleans, got {raw.dtype} of shape {raw.shape}",
                                 key="counted")
            counted = raw.copy()
        for name, value in (("positions", pos), ("radii", rad), ("types", types), ("ids", ids), ("counted", counted)):
            object.__setattr__(self, name, readonly(value))
        object.__setattr__(self, "extra", extra)
        object.__setattr__(self, "timestep", timestep)
        object.__setattr__(self, "source", source)

    @property
    def n_particles(self) -> int:
        """Number of particles N."""
        return int(self.radii.shape[0])

    @property
    def dim(self) -> int:
        """Number of dimensions d of the positions and the box (2 or 3)."""
        return self.box.dim

    def __repr__(self) -> str:
        return (
            f"Packing(n_particles={self.n_particles}, box={self.box!r}, timestep={self.timestep}, "
            f"file={self.source.file!r}, frame={self.source.frame})"
        )


def _fold(pos: np.ndarray, box: Box) -> None:
    """Fold (N, d) `pos` into `box` in place on its periodic axes (into the parallelepiped of a
    triclinic box); only what lies outside is folded, so in-box values stay bit-exact."""
    if box.triclinic:
        s = box.to_fractional(pos)
        out = np.any((s < 0.0) | (s >= 1.0), axis=1)
        if out.any():
            pos[out] = box.wrap(pos[out])
        return
    for axis in range(box.dim):
        if box.periodic[axis]:
            x = pos[:, axis]
            out = (x < box.lo[axis]) | (x >= box.hi[axis])
            if out.any():
                pos[out, axis] = box.wrap(pos[out])[:, axis]


def check_types(types, key: str) -> tuple[int, ...] | None:
    """A type selection: None, or a non-empty sequence of integer types, as a sorted tuple."""
    if types is None:
        return None
    if isinstance(types, (str, bytes)) or not hasattr(types, "__iter__"):
        raise InputError(f"{key} must be a list of integer types, got {types!r}", key=key)
    out = []
    for t in types:
        if isinstance(t, (bool, np.bool_)) or not isinstance(t, (int, np.integer)):
            raise InputError(f"{key} must be a list of integer types, got {t!r} in {types!r}", key=key)
        out.append(int(t))
    if not out:
        raise InputError(f"{key} must name at least one type", key=key)
    return tuple(sorted(set(out)))


def parse_types(text: str) -> tuple[int, ...]:
    """``'3'`` or ``'3,4'`` -> ``(3, 4)`` (command-line text of a type selection)."""
    try:
        return check_types([int(t) for t in text.split(",")], "types")
    except ValueError:
        raise InputError(f"types {text!r}; expected TYPE[,TYPE...] e.g. '3' or '3,4'", key="types") from None


def select_types(packing: Packing, *, types=None, exclude_types=None, excluded: str = "boundaries") -> Packing:
    """The packing with only the particles of `types` (or all but `exclude_types`) counted.

    Parameters
    ----------
    packing : Packing
    types, exclude_types : sequence of int, optional
        The types counted, or the types not counted (one of the two).
    excluded : {'boundaries', 'removed'}
        The particles left out stay in the tessellation as boundaries, not counted (the
        default: walls and frozen particles bound their neighbours' cells as they bound the
        particles in the run), or are removed before it (their space goes to the neighbours'
        cells, as if they were not there).

    Returns
    -------
    Packing
        ``counted`` narrowed to the selection (boundaries), or only the selected particles.

    Raises
    ------
    InputError
        If the selection leaves no particle counted in this frame.
    """
    chosen = np.isin(packing.types, types) if types is not None else ~np.isin(packing.types, exclude_types)
    if not chosen.any():
        said = f"types {_listed(types)} select" if types is not None else f"exclude_types {_listed(exclude_types)} leave"
        raise InputError(f"{packing.source.where()}{said} none of its {packing.n_particles} particles "
                         f"(types {_listed(np.unique(packing.types))})", key="types")
    if excluded == "boundaries":
        return replace(packing, counted=packing.counted & chosen)
    return replace(packing, positions=packing.positions[chosen], radii=packing.radii[chosen],
                   types=packing.types[chosen], ids=packing.ids[chosen], counted=packing.counted[chosen],
                   extra={k: v[chosen] for k, v in packing.extra.items()})


def select_frames(packings: Iterable[Packing], *, types=None, exclude_types=None,
                  excluded: str = "boundaries") -> Iterator[Packing]:
    """:func:`select_types` on each packing of one file, then a warning if a type named never
    occurs in any of its frames (a misspelt selection, or walls this file does not have).

    A warning, not a refusal: the same selection is given to every file of a series or a
    campaign, and a type may appear only in some (walls inserted later, frames without them).
    Frames deferred to the workers of ``analyze --jobs N`` (:class:`~granopack.io.frames.Deferred`)
    get the selection applied where they are read, and the parent, which never sees their
    types, does not warn.
    """
    seen: set[int] = set()
    name = None
    for packing in packings:
        if isinstance(packing, Deferred):
            yield packing.map(select_types, types=types, exclude_types=exclude_types, excluded=excluded)
            continue
        seen.update(np.unique(packing.types).tolist())
        name = packing.source.file
        yield select_types(packing, types=types, exclude_types=exclude_types, excluded=excluded)
    named, key = (types, "types") if types is not None else (exclude_types, "exclude_types")
    missing = [t for t in named if t not in seen]
    if missing and seen:
        where = f"{name}: " if name is not None else ""
        effect = "nothing was left out" if key == "exclude_types" and len(missing) == len(named) else \
            "the other types named were applied"
        warnings.warn(f"{where}{key} {_listed(named)} (--{key.replace('_', '-')}): no particle of type "
                      f"{_listed(missing)} in any frame (its types: {_listed(sorted(seen))}); {effect}",
                      stacklevel=2)


def _listed(values) -> str:
    return ", ".join(str(int(v)) for v in values)


def _integers(value, key: str, n: int) -> np.ndarray:
    """(n,) int64 from integers, or from floats that are exact integers below 2**53."""
    raw = np.asarray(value)
    if raw.dtype.kind == "f" and not np.all(np.abs(raw) < MAX_EXACT):
        raise InputError(f"{key} must be integers below 2**53 in magnitude", key=key)
    return np.array(array(raw, key, (n,), dtype=np.int64))
