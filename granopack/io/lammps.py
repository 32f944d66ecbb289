"""LAMMPS text dumps (``dump custom``, ``dump atom``) of disks or spheres, plain or compressed (gzip, bzip2, xz, zstd).

``ITEM: TIMESTEP`` ... ``ITEM: ATOMS id type x y z radius`` frames; columns in any order;
coordinates unscaled (``x y z``), scaled (``xs ys zs``), unwrapped (``xu yu zu``) or scaled
unwrapped (``xsu ysu zsu``); 2D or 3D by the rule of :func:`granopack.io.text.dimension` (or
``dim``); the boundary flags of ``ITEM: BOX BOUNDS`` (``pp``, ``ff``, ``fm``, ...) set
periodicity per axis; a triclinic box (``ITEM: BOX BOUNDS xy xz yz pp pp pp``, whose three
rows are LAMMPS' bounding box and the tilt factors) is read as the sheared :class:`~granopack.Box`
(``xlo = xlo_bound − min(0, xy, xz, xy + xz)``, ``xhi = xhi_bound − max(0, xy, xz, xy + xz)``,
``ylo = ylo_bound − min(0, yz)``, ``yhi = yhi_bound − max(0, yz)``; a 2D packing needs
xz = yz = 0), scaled coordinates through its matrix (x = xlo + xs Lx + ys xy + zs xz, ...); ``ITEM: UNITS`` (written by ``dump_modify units yes``) sets the length
unit.

The per-atom lines are parsed by a streaming NumPy parser at full float64 precision, or with
``backend="mdanalysis"`` by MDAnalysis' ``LAMMPSDUMP`` reader (through its
``additional_columns``, which keep float64). Both share the frame scanner, so box boundary
flags, changing atom counts (native backend only), truncated frames and messages behave the
same.
"""
from __future__ import annotations

import io
import math
import os
import re
import warnings
from dataclasses import dataclass, replace
from typing import Iterator, Mapping

import numpy as np

from .._checks import choice
from ..box import Box
from ..errors import InputError
from .arrays import box_at, check_layers, sliced_tilt
from .frames import Deferred, FrameSelection, selected
from .packing import Packing, Provenance
from .radii import check_radius_map, parse_radius_map, radii_from_map
from .registry import DIM, Format, Option
from .text import Lines, check_dim, clip, dimension, finite, ints, one_dimension, parse_int

try:  # the compiled one-pass parser and line scan of the atom lines (setup.py); NumPy without them
    from .._textscan import columns as _scan_columns
    from .._textscan import odd_lines as _compiled_odd_lines
except ImportError:  # pragma: no cover - installed without the extensions
    _scan_columns = _compiled_odd_lines = None

__all__ = ["TruncatedFrameWarning", "read_lammps_dump", "parse_radius_map", "first_timestep", "FORMAT"]

#: LAMMPS ``units`` style -> length unit.
LAMMPS_LENGTH_UNITS = {
    "lj": "sigma",
    "real": "angstrom",
    "metal": "angstrom",
    "si": "m",
    "cgs": "cm",
    "electron": "bohr",
    "micro": "um",
    "nano": "nm",
}

_COORDINATES = (("x", "y", "z"), ("xs", "ys", "zs"), ("xu", "yu", "zu"), ("xsu", "ysu", "zsu"))


#: The compressions MDAnalysis' dump reader opens itself (None: plain text).
_MDA_COMPRESSIONS = (None, "gzip", "bzip2")


class TruncatedFrameWarning(UserWarning):
    """The last frame of a file ends early and was skipped."""


@dataclass
class _Frame:
    """Header of one LAMMPS dump frame (positions of its lines in the file)."""

    index: int
    line: int  # line number of 'ITEM: TIMESTEP'
    offset: int  # byte offset of that line (in the decompressed stream)
    timestep: int | None = None
    n_atoms: int | None = None
    bounds: np.ndarray | None = None  # (3, 2) lo, hi (LAMMPS' xlo xhi ..., not a triclinic dump's bounding box)
    tilt: tuple[float, float, float] | None = None  # xy, xz, yz of a triclinic box
    flags: tuple[str, str, str] | None = None
    columns: list[str] | None = None
    units: str | None = None
    atoms_line: int | None = None  # line number of the first atom line
    blanks: np.ndarray | None = None  # (B,) positions among the atom lines where blank lines were skipped

    def line_of(self, k: int) -> int:
        """File line of the k-th atom line (0-based), blank lines skipped inside the block counted."""
        skipped = 0 if self.blanks is None else int(np.searchsorted(self.blanks, k, side="right"))
        return self.atoms_line + int(k) + skipped


class _Truncated(Exception):
    def __init__(self, frame: _Frame, reason: str) -> None:
        super().__init__(reason)
        self.frame = frame
        self.reason = reason


def _lammps_frames(lines: Lines, *, parse: bool, units: str | None = None, index: int = 0):
    """Yield ``(_Frame, atom_lines or None)`` for each frame; raise _Truncated at a short end.

    ``ITEM: UNITS`` is written in the first frame only: later frames inherit it (`units` is the
    value for a scan that starts past the first frame, `index` that frame's number).
    """
    pending = lines.readline()
    while True:
        while pending and not pending.strip():
            pending = lines.readline()
        if not pending:
            return
        frame = _Frame(index=index, line=lines.line, offset=lines.tell() - len(pending), units=units)
        src = lines.context = Provenance(file=lines.name, frame=index)
        item = pending
        while True:
            if not item:
                raise _Truncated(frame, "the file ends inside the frame header")
            text = item.strip().decode("ascii", "replace")
            if not text.startswith("ITEM:"):
                raise InputError(
                    f"{src.where(lines.line)}expected an 'ITEM: ...' header line, got {clip(text)!r}"
                )
            name = " ".join(text[5:].split())  # tabs and runs of spaces as one space
            if name.startswith("ATOMS"):
                frame.columns = name.split()[1:]
                frame.atoms_line = lines.line + 1
                break
            item_line = lines.line
            value = _next_filled(lines)
            if not value:
                raise _Truncated(frame, f"the file ends after '{text}'")
            _header_item(frame, name, value, lines, src, item_line)
            src = lines.context = replace(src, timestep=frame.timestep)
            item = _next_filled(lines)
        for what, got in (("ITEM: TIMESTEP", frame.timestep), ("ITEM: NUMBER OF ATOMS", frame.n_atoms),
                          ("ITEM: BOX BOUNDS", frame.bounds)):
            if got is None:
                raise InputError(f"{src.where(lines.line)}the frame has no '{what}' before 'ITEM: ATOMS'")
        if not frame.columns:
            raise InputError(f"{src.where(lines.line)}'ITEM: ATOMS' names no columns; expected e.g. 'ITEM: ATOMS id type x y z radius'")
        n = frame.n_atoms
        body, count, k = _atom_lines(lines, frame)
        if count < n:
            raise _Truncated(frame, f"the file ends after {count} of {n} atom lines")
        if k >= 0:  # an 'ITEM:' line among them (one inside an atom line is the parser's to refuse)
            raise InputError(
                f"{src.where(frame.line_of(k))}the frame has {k} atom lines but 'ITEM: NUMBER OF ATOMS' says {n}"
            )
        pending = lines.readline()
        if pending.strip() and not pending.startswith(b"ITEM:"):
            raise InputError(
                f"{src.where(lines.line)}the frame has more atom lines than 'ITEM: NUMBER OF ATOMS' = {n}"
            )
        units = frame.units
        yield frame, body if parse else None
        index += 1


def _next_filled(lines: Lines) -> bytes:
    """The next line that is not blank (b'' at the end of the file)."""
    text = lines.readline()
    while text and not text.strip():
        text = lines.readline()
    return text


#: Lines up to this long are looked at for being blank (the shortest atom line of a real dump
#: is longer; a longer line of spaces alone is refused as an atom line with no fields).
_SHORT = 16


def _atom_lines(lines: Lines, frame: _Frame) -> tuple[bytes | memoryview, int, int]:
    """The frame's `n_atoms` atom lines as one block, ends of line kept, how many it holds
    (fewer at the end of the file), and the first of them that is an 'ITEM:' line (-1: none);
    blank lines among them are skipped (and noted in ``frame.blanks`` for line numbers)."""
    n = frame.n_atoms
    block, count = lines.block(n)
    blank, item = _odd_lines(block, _SHORT)
    if blank < 0:  # the usual case: no line short enough to be blank is
        return block, count, item
    body = _split(block)
    kept, blanks = [], []
    while body:
        for b in body:
            if b.strip():
                kept.append(b)
            else:
                blanks.append(len(kept))
        body = lines.readlines(n - len(kept)) if len(kept) < n else []
    frame.blanks = np.array(blanks, dtype=np.int64)
    block = b"".join(kept)
    return block, len(kept), _odd_lines(block, 0)[1]


def _odd_lines(block: bytes | memoryview, short: int) -> tuple[int, int]:
    """The first line of `block` of at most `short` bytes (its end of line counted) that holds
    only whitespace, and the first whose first word starts with 'ITEM:' (-1 each: none)."""
    if _compiled_odd_lines is not None:
        return _compiled_odd_lines(block, short)
    block = bytes(block)
    starts = np.append(0, np.flatnonzero(np.frombuffer(block, np.uint8) == 10) + 1)
    if starts[-1] == len(block):
        starts = starts[:-1]
    lengths = np.diff(np.append(starts, len(block)))
    blank = next((int(k) for k in np.flatnonzero(lengths <= short)
                  if not block[starts[k]:starts[k] + lengths[k]].strip()), -1)
    item = -1
    if b"ITEM:" in block:  # a quick test first
        item = next((k for k, b in enumerate(_split(block)) if b.lstrip().startswith(b"ITEM:")), -1)
    return blank, item


def _split(block: bytes | memoryview) -> list[bytes]:
    """The lines of a block, ends of line kept (split at '\\n' only, as the file was read)."""
    return io.BytesIO(block).readlines()


def _header_item(frame: _Frame, name: str, value: bytes, lines: Lines, src: Provenance, item_line: int) -> None:
    """Read one header item's value (`value`, then for the box its further rows) into `frame`;
    `item_line` is the line of ``ITEM: <name>``."""
    text = value.decode("ascii", "replace").strip()
    here = src.where(lines.line)
    if name == "TIMESTEP":
        frame.timestep = parse_int(text, here, "the timestep")
    elif name == "NUMBER OF ATOMS":
        frame.n_atoms = parse_int(text, here, "the number of atoms")
        if frame.n_atoms < 1:
            raise InputError(f"{here}the frame has {frame.n_atoms} atoms; expected at least one")
    elif name.startswith("BOX BOUNDS"):
        words = name.split()[2:]
        tilt = words[:3] == ["xy", "xz", "yz"]
        flags = words[3:] if tilt else words
        if flags and (len(flags) != 3 or not all(re.fullmatch(r"[pfsm]{2}", f) for f in flags)):
            raise InputError(f"{src.where(item_line)}box boundary flags {' '.join(flags)!r}; expected three of pp, ff, fs, fm, sm, ... e.g. 'pp pp pp'")
        rows = [(text, lines.line)]
        for _ in range(2):
            more = _next_filled(lines)
            if not more:
                raise _Truncated(frame, "the file ends inside 'ITEM: BOX BOUNDS'")
            rows.append((more.decode("ascii", "replace").strip(), lines.line))
        bounds = []
        for row, line in rows:
            here = src.where(line)
            vals = row.split()
            try:
                nums = [float(v) for v in vals]
            except ValueError:
                nums = None
            if nums is None or len(nums) != (3 if tilt else 2) or not all(math.isfinite(v) for v in nums):
                raise InputError(f"{here}box bounds {clip(row)!r}; expected {'lo hi tilt' if tilt else 'two numbers lo hi'}")
            if not nums[1] > nums[0]:
                raise InputError(f"{here}box bounds {clip(row)!r}; expected lo < hi")
            bounds.append(nums)
        frame.bounds = np.array([b[:2] for b in bounds], dtype=np.float64)
        if tilt:
            frame.tilt = tuple(b[2] for b in bounds)
            frame.bounds = _triclinic_bounds(frame.bounds, frame.tilt, src.where(rows[0][1]))
        frame.flags = tuple(flags) if flags else None
    elif name == "UNITS":
        frame.units = text
    elif name == "TIME":
        pass
    else:
        raise InputError(
            f"{src.where(item_line)}unknown header 'ITEM: {name}'; expected TIMESTEP, NUMBER OF ATOMS, BOX BOUNDS, UNITS, TIME or ATOMS"
        )




def bounding_offsets(tilt) -> np.ndarray:
    """(3, 2) what LAMMPS adds to xlo xhi, ylo yhi, zlo zhi of a triclinic box to write its
    bounding box in a dump header: ``min(0, xy, xz, xy + xz)``, ``max(...)`` on x,
    ``min(0, yz)``, ``max(0, yz)`` on y, 0 on z. `tilt` is (xy, xz, yz)."""
    xy, xz, yz = tilt
    return np.array([[min(0.0, xy, xz, xy + xz), max(0.0, xy, xz, xy + xz)], [min(0.0, yz), max(0.0, yz)], [0.0, 0.0]])


def _triclinic_bounds(bounding: np.ndarray, tilt: tuple[float, float, float], here: str) -> np.ndarray:
    """(3, 2) LAMMPS' xlo xhi, ylo yhi, zlo zhi of a triclinic box from a dump's bounding box
    (LAMMPS' ``xlo_bound = xlo + min(0, xy, xz, xy + xz)``, ... inverted)."""
    out = bounding - bounding_offsets(tilt)
    if not np.all(out[:, 1] > out[:, 0]):
        raise InputError(f"{here}the triclinic box's bounding box {bounding.tolist()} is narrower than its tilt "
                         f"xy xz yz = {' '.join(map(repr, tilt))}; expected a box as LAMMPS writes it")
    return out


def read_lammps_dump(
    path,
    *,
    radius_column: str | None = None,
    radius_map: Mapping[int, float] | None = None,
    radius_map_overrides: bool = False,
    frames: slice | int = slice(None),
    length_unit: str | None = None,
    truncated: str = "warn",
    backend: str = "native",
    keep_columns: bool = False,
    dim: int | None = None,
    deferred: bool = False,
) -> Iterator[Packing]:
    """Read a LAMMPS text dump frame by frame.

    Parameters
    ----------
    path : str or path-like
        A ``dump custom`` / ``dump atom`` text file, plain or compressed (gzip, bzip2, xz or zstd,
        recognised by content: ``dump custom/gz`` and ``custom/zstd`` output read as written).
    radius_column : str, optional
        The column holding radii (e.g. ``c_r`` or ``v_rad``); a column named ``diameter`` is
        halved. Default: ``radius`` if present, else ``diameter``.
    radius_map : mapping of int to float, optional
        Radius of each atom type, for dumps without a radius column. Exclusive with
        `radius_column`; a dump with a ``radius`` or ``diameter`` column is refused unless
        `radius_map_overrides`.
    radius_map_overrides : bool
        Let `radius_map` replace the dump's own ``radius``/``diameter`` column.
    frames : slice or int
        Which complete frames to read, 0-based, negative indices counted from the end (they
        need one extra pass over the file to count the frames).
    length_unit : str, optional
        The length unit of the dump (recorded in ``Packing.source``). Default: from ``ITEM:
        UNITS`` if the dump has it (``lj`` -> ``sigma``, ``real``/``metal`` -> ``angstrom``,
        ...), else None (unknown).
    truncated : {'warn', 'error'}
        A last frame cut short (a run still writing, a full disk) is skipped with a
        :class:`TruncatedFrameWarning`, or raises InputError.
    backend : {'native', 'mdanalysis'}
        Who parses the per-atom lines: granopack's NumPy parser, or MDAnalysis' LAMMPSDUMP
        reader (slower, it needs the same atom count in every frame, and it reads plain,
        gzip and bzip2 files only: xz and zstd are refused).
    keep_columns : bool
        Also keep the dump's other numeric columns (velocities, forces, computes) in
        ``Packing.extra``, as float64 in id order (native backend only; ids, types,
        coordinates, radius, diameter and image flags ``ix iy iz`` are not repeated there, nor
        columns that are not numbers, e.g. ``element``). These columns may hold NaN.
    dim : {None, 2, 3}
        None: from the data, frame by frame (no z column, or one z for every atom within 10^-6
        of the smallest radius: 2D; else 3D), and every frame of the file must come out the
        same. 2 refuses a z spread; 3 needs a z column and reads one plane as 3D too.
    deferred : bool
        Yield each selected frame as a :class:`granopack.io.frames.Deferred` whose ``load()``
        reads it, instead of the Packing: the reader then only scans the frame headers and
        atom counts (for worker processes that read their own frames: ``analyze --jobs``).
        Only an uncompressed file read by the native backend is deferred (anything else cannot
        seek to a frame cheaply, and is read here as usual); the dimension check across the
        frames of the file is then the caller's (:func:`granopack.io.text.one_dimension` of the
        results).

    Yields
    ------
    Packing
        Particles sorted by id; positions (N, 2) or (N, 3) in the dump's unit (scaled
        coordinates converted), folded into the box on periodic axes; ``box`` 2D or 3D,
        periodic on an axis whose boundary flag is ``pp``, bounded otherwise (on
        shrink-wrapped ``s``/``m`` axes the box is widened to contain every particle);
        triclinic with the dump's tilt factors (positions folded into the parallelepiped). ``source`` has ``file``, ``frame``, ``timestep``,
        ``length_unit``, ``format`` (``'lammps'``), ``line`` (where the frame starts) and
        ``boundary``.

    Raises
    ------
    InputError
        For an unreadable, binary or malformed file, a missing radius column and no map, an
        unknown column or atom type, non-numeric or non-finite fields, zero atoms, a z spread
        with ``dim=2``, frames of one file in different dimensions, ... naming the file, frame
        and line.
    """
    radius_map = _check_radius_options(radius_column, radius_map, radius_map_overrides)
    choice(truncated, "truncated", TRUNCATED.choices)
    choice(backend, "backend", BACKEND.choices)
    if not isinstance(keep_columns, bool):
        raise InputError(f"keep_columns must be True or False, got {keep_columns!r}", key="keep_columns")
    dim = check_dim(dim)
    if not isinstance(deferred, bool):
        raise InputError(f"deferred must be True or False, got {deferred!r}", key="deferred")
    wanted = FrameSelection(frames)
    # options are checked now; the file is opened on the first frame asked for
    return _read_lammps_dump(os.fspath(path), radius_column, radius_map, radius_map_overrides, wanted, length_unit,
                             truncated, backend, keep_columns and backend == "native", dim, deferred)


def _read_lammps_dump(name, radius_column, radius_map, overrides, wanted, length_unit, truncated, backend, keep, dim,
                      deferred=False):
    with Lines(name) as lines:
        if lines.empty:
            raise InputError(f"{name} is empty; expected a LAMMPS dump")
        if backend == "mdanalysis" and lines.compression not in _MDA_COMPRESSIONS:
            raise InputError(f"{name}: backend='mdanalysis' (--backend mdanalysis) cannot read a {lines.compression}-"
                             "compressed dump (MDAnalysis decompresses gzip and bzip2 only); use the native backend, "
                             "which reads it, or decompress the file first", key="backend")
        mda = _MDAReader(name) if backend == "mdanalysis" else None
        deferred = deferred and mda is None and lines.compression is None
        policy = [truncated]
        options = (radius_column, radius_map, overrides, length_unit, keep, dim)

        def scan(full: bool):
            lines.seek(0, 0)
            stream = _complete(_lammps_frames(lines, parse=full and mda is None and not deferred), policy[0], name)
            policy[0] = "quiet"  # a truncated last frame is told once
            for frame, body in stream:
                yield (frame.offset, frame.line, frame.units, frame.index), (frame, body)

        def at(mark):
            offset, line, units, index = mark
            lines.seek(offset, line - 1)
            return next(_lammps_frames(lines, parse=mda is None, units=units, index=index))

        if deferred:
            def marks(full: bool):
                return ((mark, mark) for mark, _ in scan(False))

            for _, mark in selected(wanted, marks, lambda mark: mark):
                yield Deferred(_frame_at, (name, mark, options))
            return
        try:
            yield from one_dimension(
                _lammps_packing(name, frame, body, radius_column, radius_map, overrides, length_unit, mda, keep, dim,
                                _PARSE_THREADS)
                for _, (frame, body) in selected(wanted, scan, at))
        finally:
            if mda is not None:
                mda.close()


def _frame_at(name: str, mark: tuple, options: tuple) -> Packing:
    """The Packing of the frame of dump `name` that starts at `mark` (byte offset, line,
    inherited units, index), read with the reader's `options` (a :class:`Deferred`'s load)."""
    offset, line, units, index = mark
    radius_column, radius_map, overrides, length_unit, keep, dim = options
    with Lines(name) as lines:
        lines.seek(offset, line - 1)
        try:
            frame, body = next(_lammps_frames(lines, parse=True, units=units, index=index))
        except (StopIteration, _Truncated):
            raise InputError(f"{Provenance(file=name, frame=index).where(line)}the frame is no longer there "
                             "(did the file change during the analysis?)") from None
        return _lammps_packing(name, frame, body, radius_column, radius_map, overrides, length_unit, None, keep, dim)


def first_timestep(path) -> int | None:
    """The timestep of a dump's first frame, from its first header lines (None if it has none
    there, or is no LAMMPS dump)."""
    with Lines(path) as lines:
        for _ in range(16):
            text = _next_filled(lines)
            if not text.strip().startswith(b"ITEM:"):
                return None
            if b"".join(text.split()[1:]) == b"TIMESTEP":
                value = _next_filled(lines).decode("ascii", "replace").strip()
                return parse_int(value, Provenance(file=lines.name, frame=0).where(lines.line), "the timestep")
            _next_filled(lines)  # the value of ITEM: UNITS or TIME, written before TIMESTEP
    return None


def _complete(stream, truncated: str, name: str):
    """The frames of `stream`, ending at a truncated last frame as `truncated` says."""
    try:
        yield from stream
    except _Truncated as cut:
        f = cut.frame
        where = Provenance(file=name, frame=f.index, timestep=f.timestep).where(f.line)
        msg = f"{where}the last frame is truncated ({cut.reason})"
        if truncated == "error":
            raise InputError(msg) from None
        if truncated == "warn":
            warnings.warn(msg + "; skipped it", TruncatedFrameWarning, stacklevel=3)


def _check_radius_options(radius_column, radius_map, overrides=False):
    if radius_column is not None and radius_map is not None:
        raise InputError("give either radius_column or radius_map, not both")
    if not isinstance(overrides, bool):
        raise InputError(f"radius_map_overrides must be True or False, got {overrides!r}", key="radius_map_overrides")
    if overrides and radius_map is None:
        raise InputError("radius_map_overrides (--radius-map-overrides) goes with a radius_map (--radius-map TYPE=R,...)",
                         key="radius_map_overrides")
    if radius_column is not None and not (isinstance(radius_column, str) and radius_column):
        raise InputError(f"radius_column must be a column name, got {radius_column!r}")
    return None if radius_map is None else check_radius_map(radius_map)


#: Columns never kept in ``Packing.extra``: what a Packing holds itself, and image flags (positions are folded).
_NOT_EXTRA = frozenset(("id", "type", "radius", "diameter", "ix", "iy", "iz", *(c for t in _COORDINATES for c in t)))


def _extra_columns(cols: list[str], needed: list[str], body: bytes | memoryview) -> list[str]:
    """The other numeric columns of the frame (numeric in its first atom line)."""
    first = io.BytesIO(body).readline().split()
    out = []
    for k, c in enumerate(cols):
        if c in _NOT_EXTRA or c in needed or k >= len(first):
            continue
        try:
            float(first[k])
        except ValueError:
            continue
        out.append(c)
    return out


def _lammps_packing(name, frame: _Frame, body, radius_column, radius_map, overrides, length_unit, mda,
                    keep=False, dim=None, threads=1) -> Packing:
    cols = frame.columns
    src = Provenance(file=name, frame=frame.index, timestep=frame.timestep)
    here = src.where(frame.atoms_line - 1)
    col = {c: i for i, c in enumerate(cols)}
    if len(col) != len(cols):
        dup = next(c for c in cols if cols.count(c) > 1)
        raise InputError(f"{here}column {dup!r} appears twice in 'ITEM: ATOMS {' '.join(cols)}'")
    coords = next((c for c in _COORDINATES if c[0] in col and c[1] in col), None)
    if coords is None:
        raise InputError(
            f"{here}no coordinate columns in 'ITEM: ATOMS {' '.join(cols)}'; expected x y, xs ys, xu yu or xsu ysu"
        )
    if radius_map is not None:
        if "type" not in col:
            raise InputError(f"{here}radius_map needs a 'type' column; the columns are {' '.join(cols)}")
        own = next((c for c in ("radius", "diameter") if c in col), None)
        if own is not None and not overrides:
            raise InputError(
                f"{here}the dump has a {own!r} column, which the radius map would override; drop the map "
                "(--radius-map) to use the column, or give --radius-map-overrides to use the map", key="radius_map")
        rcol = None
    elif radius_column is not None:
        if radius_column not in col:
            raise InputError(
                f"{here}unknown radius column {radius_column!r}; the columns are {' '.join(cols)}"
            )
        rcol = radius_column
    elif "radius" in col:
        rcol = "radius"
    elif "diameter" in col:
        rcol = "diameter"
    else:
        raise InputError(
            f"{here}no 'radius' or 'diameter' column (columns: {' '.join(cols)}); "
            "give a radius column (--radius-column NAME) or a type->radius map (--radius-map TYPE=R,...)"
        )
    needed = [coords[0], coords[1]] + [c for c in ("id", "type", coords[2]) if c in col]
    if rcol is not None:
        needed.append(rcol)
    needed = list(dict.fromkeys(needed))
    integers = [c for c in ("id", "type") if c in col]
    n = frame.n_atoms
    extra = _extra_columns(cols, needed, body) if keep else []
    if mda is not None:
        data = mda.frame(frame, needed, here)
        data.update({c: ints(data[c], c, src) for c in integers})
    else:
        data = _parse_columns(body, needed + extra, integers, col, frame, src, checked=len(needed), threads=threads)
    ids = data["id"] if "id" in data else np.arange(1, n + 1, dtype=np.int64)
    if np.all(ids[1:] > ids[:-1]):  # already in id order (one rank, or dump_modify sort id): nothing to move
        order = np.arange(n)
    else:
        order = np.argsort(ids, kind="stable")
        data = {k: v[order] for k, v in data.items()}
        ids = ids[order]
    types = data["type"] if "type" in data else np.ones(n, dtype=np.int64)
    lo, hi = frame.bounds[:, 0], frame.bounds[:, 1]
    if rcol is None:
        radii = radii_from_map(types, radius_map, here)
    else:
        radii = data[rcol] / 2.0 if rcol == "diameter" else data[rcol]
        bad = np.flatnonzero(~(radii > 0))
        if bad.size:
            i = order[bad[0]]
            raise InputError(
                f"{src.where(_atom_line(frame, i, mda))}{rcol} {float(data[rcol][bad[0]])!r} of atom id {int(ids[bad[0]])}; expected > 0"
            )
    scaled = coords[0].startswith("xs")
    if scaled:
        pos = np.column_stack([data[c] for c in coords if c in data])
        k = pos.shape[1]
        h = box_at(here, tuple(lo), tuple(hi), True, frame.tilt).matrix[:k, :k]
        pos = lo[:k] + pos @ h.T  # x = lo + H s (triclinic: x = xlo + xs Lx + ys xy + zs xz, ...)
        z = pos[:, 2] if k == 3 else None
    else:
        z = data.get(coords[2])
    z_length = float(hi[2] - lo[2])
    d = dimension(z, radii, here, dim, z_length=z_length, what="dump", each="atom")
    flags = frame.flags or ("pp", "pp", "pp")
    if dim == 3:
        check_layers(z, radii, z_length if flags[2] == "pp" else None, here, f"{name}: ")
    pos = pos[:, :d] if scaled else np.column_stack([data[c] for c in coords[:d]])  # the columns a packing has
    periodic = tuple(flags[a] == "pp" for a in range(d))
    for a in range(d):
        if "p" in flags[a] and flags[a] != "pp":
            raise InputError(f"{here}boundary flags {flags[a]!r} on {'xyz'[a]}: periodic must be 'pp' on both sides")
    box_lo, box_hi = lo[:d].copy(), hi[:d].copy()
    for a in range(d):
        if periodic[a]:
            continue
        # shrink-wrapped faces follow the atoms: widen them to contain every particle
        if flags[a][0] in "sm":
            box_lo[a] = min(box_lo[a], float(np.min(pos[:, a] - radii)))
        if flags[a][1] in "sm":
            box_hi[a] = max(box_hi[a], float(np.max(pos[:, a] + radii)))
    unit = length_unit
    if unit is None and frame.units is not None:
        unit = LAMMPS_LENGTH_UNITS.get(frame.units.lower(), frame.units)
    source = Provenance(file=name, format="lammps", frame=frame.index, timestep=frame.timestep, line=frame.line,
                        length_unit=unit, boundary=" ".join(frame.flags) if frame.flags else None,
                        z_bounds=(float(lo[2]), float(hi[2])) if d == 2 else None,
                        tilted_header=frame.tilt is not None)
    tilt = None if frame.tilt is None else sliced_tilt(frame.tilt, d, here)
    return Packing(
        positions=pos,
        radii=radii,
        types=types,
        ids=ids,
        box=box_at(here, tuple(box_lo), tuple(box_hi), periodic, tilt),
        timestep=frame.timestep,
        source=source,
        extra={c: data[c] for c in extra},
    )


def _atom_line(frame: _Frame, i, mda) -> int | None:
    """File line of the i-th atom line of the frame (None for the MDAnalysis backend: sorted)."""
    return None if mda is not None else frame.line_of(i)


_ROW = re.compile(r"row (\d+)")

#: Threads the compiled parser may use for a large frame (>= 65 536 atoms) read by
#: `read_lammps_dump` itself: two where two cores are ours. A `Deferred` frame (``analyze
#: --jobs``: one worker process per core) is parsed in one.
_PARSE_THREADS = min(2, len(os.sched_getaffinity(0)))


def _parse_columns(block: bytes | memoryview, names: list[str], integers: list[str], col: Mapping[str, int],
                   frame: _Frame, src: Provenance, checked: int, threads: int = 1) -> dict[str, np.ndarray]:
    """The columns `names` of the atom lines (`block`, ``frame.n_atoms`` lines), by name: (N,)
    float64, and int64 for those in `integers` (exact integers below 2**53: ids, types); the
    first `checked` of `names` (all of `integers` among them) must be finite. `col` maps a
    column name to its index in 'ITEM: ATOMS'. Line-exact messages.

    Every atom line must have as many fields as 'ITEM: ATOMS' names columns. The compiled
    one-pass parser (``granopack._textscan``) reads the usual block and checks it; a block it
    does not take (a field that is no plain number, a row of the wrong length, a non-finite
    value, an id that is no integer), or every block when it was not built, goes through
    ``numpy.loadtxt``, which gives the same float64 values and, on bad input, the messages:
    when every column is needed, loadtxt checks the field counts itself (and is faster without
    `usecols`); otherwise the fields are counted. `threads`: how many threads the compiled parser
    may use for a large block (the same values whatever the number).
    """
    if _scan_columns is not None:
        reals = [c for c in names if c not in integers]
        parsed, whole, bad = _scan_columns(block, frame.n_atoms, len(col), [col[c] for c in reals],
                                           [col[c] for c in integers], checked - len(integers), threads)
        if bad < 0:
            return {**dict(zip(reals, parsed)), **dict(zip(integers, whole))}
    arr = _loadtxt_columns(_split(block), [col[c] for c in names], names, len(col), frame, src)
    finite(arr[:, :checked], names[:checked], frame.line_of, src)
    data = {name: arr[:, k] for k, name in enumerate(names)}
    data.update({c: ints(data[c], c, src, frame.line_of) for c in integers})
    return data


def _loadtxt_columns(body: list[bytes], usecols, names, n_cols, frame: _Frame, src) -> np.ndarray:
    """(len(body), len(usecols)) float64 of the atom lines `body` through numpy.loadtxt, or the
    InputError naming the first bad line."""
    every = sorted(usecols) == list(range(n_cols))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if every:
                arr = np.loadtxt(body, dtype=np.float64, comments=None, ndmin=2)[:, usecols]
            else:
                arr = np.loadtxt(body, usecols=usecols, dtype=np.float64, comments=None, ndmin=2)
                if sum(map(len, map(bytes.split, body))) != len(body) * n_cols:
                    raise ValueError("a row has the wrong number of fields")
    except ValueError as exc:
        item = next((k for k, b in enumerate(body) if b.startswith(b"ITEM:")), None)
        if item is not None:
            raise InputError(
                f"{src.where(frame.line_of(item))}the frame has {item} atom lines but "
                f"'ITEM: NUMBER OF ATOMS' says {len(body)}"
            ) from None
        row = _first_bad_row(body, usecols, n_cols)  # exact; loadtxt's row may be a later one
        if row is None:
            m = _ROW.search(str(exc))
            row = int(m.group(1)) if m and 0 <= int(m.group(1)) < len(body) else None
        text = body[row].decode("ascii", "replace").strip() if row is not None else ""
        line = frame.line_of(row) if row is not None else None
        raise InputError(
            f"{src.where(line)}atom line {clip(text)!r}: {_field_problem(text, usecols, names, n_cols)}"
        ) from None
    return arr


def _first_bad_row(body, usecols, n_cols):
    for k, b in enumerate(body):
        words = b.split()
        if len(words) != n_cols:
            return k
        for c in usecols:
            try:
                float(words[c])
            except ValueError:
                return k
    return None


def _field_problem(text: str, usecols, names, n_cols: int) -> str:
    words = text.split()
    if len(words) != n_cols:
        return f"has {len(words)} fields; 'ITEM: ATOMS' names {n_cols}"
    for c, name in zip(usecols, names):
        try:
            float(words[c])
        except ValueError:
            return f"{name} is {clip(words[c], 30)!r}; expected a number"
    return "cannot be parsed as numbers"


class _MDAReader:
    """The per-atom columns of a frame through MDAnalysis' LAMMPSDUMP reader."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.reader = None
        self.columns = None

    def frame(self, frame: _Frame, needed: list[str], here: str) -> dict[str, np.ndarray]:
        from MDAnalysis.coordinates.LAMMPS import DumpReader

        if "id" not in needed:
            raise InputError(f"{here}backend='mdanalysis' needs an 'id' column (it sorts atoms by id); use backend='native'")
        if self.reader is None or self.columns != needed:
            self.close()
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    self.reader = DumpReader(self.name, additional_columns=list(needed))
            except (ValueError, IndexError) as exc:
                raise InputError(f"{here}MDAnalysis cannot read this dump: {exc}") from None
            self.columns = needed
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                ts = self.reader[frame.index]
        except ValueError as exc:
            if "convention" in str(exc):
                raise InputError(
                    f"{here}the coordinate columns differ from the first frame's, which MDAnalysis' reader refuses; use backend='native'"
                ) from None
            if "changed" in str(exc):
                raise InputError(
                    f"{here}the atom count changes between frames, which MDAnalysis' reader refuses; use backend='native'"
                ) from None
            raise InputError(f"{here}MDAnalysis cannot read this frame: {exc}") from None
        except IndexError as exc:
            raise InputError(
                f"{here}MDAnalysis cannot read this frame ({exc}): its reader assumes the same atom count in "
                "every frame; use backend='native'"
            ) from None
        if ts.data["step"] != frame.timestep or ts.n_atoms != frame.n_atoms:
            raise InputError(
                f"{here}MDAnalysis' frame {frame.index} is timestep {ts.data['step']} with {ts.n_atoms} atoms; "
                "the frames are not aligned (a changing atom count?); use backend='native'"
            )
        data = {c: np.array(ts.data[c], dtype=np.float64) for c in needed}
        bad = [c for c in needed if not np.all(np.isfinite(data[c]))]
        if bad:
            raise InputError(f"{here}column {bad[0]} has a non-finite value; expected finite numbers")
        return data

    def close(self) -> None:
        if self.reader is not None:
            self.reader.close()
            self.reader = None




RADIUS_COLUMN = Option("radius_column", None, "dump column holding radii (default: radius, else diameter halved)",
                       metavar="NAME", group="radius")
RADIUS_MAP = Option("radius_map", None, "radius of each particle type, by number or name, for files without radii, "
                    "e.g. 1=0.43,2=0.29 or A=0.43,B=0.29", metavar="TYPE=R,...", parse=parse_radius_map, group="radius",
                    to_json=lambda m: {str(k): v for k, v in (m or {}).items()} or None)
RADIUS_MAP_OVERRIDES = Option("radius_map_overrides", False, "let --radius-map replace the dump's own radius or "
                              "diameter column (without it such a dump is refused)")
TRUNCATED = Option("truncated", "warn", "a truncated last frame: skip it with a warning, or refuse the file",
                   choices=("warn", "error"), flag=False, ignored_elsewhere=True)
BACKEND = Option("backend", "native", "LAMMPS dump parser: granopack's NumPy reader (default) or MDAnalysis' "
                 "LAMMPSDUMP reader (slower; needs the same atom count and coordinate columns in every frame)",
                 choices=("native", "mdanalysis"))

KEEP_COLUMNS = Option("keep_columns", False, "keep the dump's other numeric columns in Packing.extra (what "
                      "analyze --export copies)", flag=False, ignored_elsewhere=True)
DEFERRED = Option("deferred", False, "yield each frame as a Deferred that reads it on load() (worker processes "
                  "read their own frames: analyze --jobs)", flag=False, ignored_elsewhere=True)

FORMAT = Format(name="lammps", description="LAMMPS dumps", read=read_lammps_dump,
                sniff=lambda line: line.startswith(b"ITEM:"),
                options=(RADIUS_COLUMN, RADIUS_MAP, RADIUS_MAP_OVERRIDES, TRUNCATED, BACKEND, KEEP_COLUMNS, DEFERRED, DIM))
