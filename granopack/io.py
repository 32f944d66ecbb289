"""Reading packings: LAMMPS dumps, YADE text exports and plain experimental tables.

Every reader yields :class:`Packing` objects, one per frame, in constant memory (one frame at a
time). Errors in the input raise :class:`~granopack.errors.InputError` with one message that
names the file, the frame and, where possible, the line.

LAMMPS text dumps (``dump custom``, ``dump atom``) are read by a streaming NumPy parser at full
float64 precision; ``backend="mdanalysis"`` parses the per-atom lines with MDAnalysis'
``LAMMPSDUMP`` reader instead (through its ``additional_columns``, which keep float64; its
``positions`` are float32). Both share the frame scanner, so box boundary flags, changing atom
counts (native backend only), truncated frames and messages behave the same.

Formats
-------
``lammps``
    ``ITEM: TIMESTEP`` ... ``ITEM: ATOMS id type x y z radius`` frames, optionally gzip
    compressed; columns in any order; coordinates unscaled (``x y``), scaled (``xs ys``),
    unwrapped (``xu yu``) or scaled unwrapped (``xsu ysu``); the boundary flags of ``ITEM: BOX
    BOUNDS`` (``pp``, ``ff``, ``fm``, ...) set periodicity per axis; ``ITEM: UNITS`` (written by
    ``dump_modify units yes``) sets the length unit.
``yade``
    A text export in the layout of ``yade.export.textExt``: a ``#format x_y_z_r`` line naming
    the columns (``id``, ``x``, ``y``, ``z``, ``r``, ``matId``; default ``id x y r``), optional
    ``# cell LX LY [LZ]`` comment giving the periodic cell ``[0, LX) × [0, LY)``, then one disk
    per line. Without a cell line the box is bounded: the bounding box of the disks.
``plain``
    Experimental data: whitespace- or comma-separated rows ``frame x y r`` (or with a header line
    naming the columns ``frame``, ``id``, ``type``, ``x``, ``y``, ``r``/``radius``/``diameter``),
    rows of one frame contiguous. The box is bounded: the bounding box of each frame's disks.
"""
from __future__ import annotations

import gzip
import io
import math
import os
import re
import warnings
import zlib
from dataclasses import dataclass, field
from typing import Iterator, Mapping

import numpy as np

from .box import Box
from .errors import InputError

__all__ = [
    "Packing",
    "TruncatedFrameWarning",
    "read_lammps_dump",
    "read_yade_text",
    "read_plain",
    "read_packings",
    "detect_format",
    "FORMATS",
]

#: Input formats understood by :func:`read_packings`.
FORMATS = ("auto", "lammps", "yade", "plain")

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

#: What reading a damaged file can raise (a corrupt gzip stream raises zlib.error).
_READ_ERRORS = (OSError, EOFError, zlib.error)

#: Atom lines read at a time: a header claiming 10^11 atoms must not allocate 10^11 slots.
_LINES_AT_A_TIME = 1 << 16

_COORDINATES = (("x", "y", "z"), ("xs", "ys", "zs"), ("xu", "yu", "zu"), ("xsu", "ysu", "zsu"))


class TruncatedFrameWarning(UserWarning):
    """The last frame of a file ends early and was skipped."""


@dataclass(frozen=True, eq=False)
class Packing:
    """One frame of disks: what every reader yields and every analysis takes.

    Attributes
    ----------
    positions : (N, 2) float64
        Disk centres, in the length unit of the source; folded into the box on periodic axes.
    radii : (N,) float64
        Disk radii, > 0, same unit.
    types : (N,) int64
        Species (LAMMPS atom type, YADE material id, or 1 when the source has none).
    ids : (N,) int64
        Particle ids, unique, sorted ascending (LAMMPS atom ids; row numbers otherwise).
    box : Box
        The box; bounded axes must contain every centre strictly inside.
    timestep : int or None
        The engine's step number, if the source has one.
    source : dict
        Provenance, with at least ``file`` (str or None), ``frame`` (0-based index of the frame
        in its file, or None) and ``length_unit`` (str, or None when unknown).

    All arrays are read-only.
    """

    positions: np.ndarray
    radii: np.ndarray
    types: np.ndarray
    ids: np.ndarray
    box: Box
    timestep: int | None = None
    source: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = _where(self.source)
        try:
            pos = np.array(self.positions, dtype=np.float64)
            rad = np.array(self.radii, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{where}positions and radii must be numeric arrays: {exc}") from None
        if pos.ndim != 2 or pos.shape[1] != 2:
            raise InputError(f"{where}positions must have shape (N, 2), got {pos.shape}")
        n = pos.shape[0]
        if n == 0:
            raise InputError(f"{where}no particles; expected at least one")
        if rad.shape != (n,):
            raise InputError(f"{where}radii must have shape ({n},) to match positions, got {rad.shape}")
        types = _int_array(self.types, n, "types", where)
        ids = _int_array(self.ids, n, "ids", where)
        if not isinstance(self.box, Box):
            raise InputError(f"{where}box must be a granopack.Box, got {type(self.box).__name__}")
        bad = np.flatnonzero(~np.isfinite(pos).all(axis=1))
        if bad.size:
            raise InputError(f"{where}particle id {ids[bad[0]]} has a non-finite position {tuple(pos[bad[0]])}")
        bad = np.flatnonzero(~(np.isfinite(rad) & (rad > 0)))
        if bad.size:
            raise InputError(f"{where}particle id {ids[bad[0]]} has radius {rad[bad[0]]}; expected a finite radius > 0")
        sorted_ids = np.sort(ids)
        if n > 1 and not np.all(sorted_ids[1:] != sorted_ids[:-1]):
            dup = sorted_ids[np.flatnonzero(np.diff(sorted_ids) == 0)[0]]
            raise InputError(f"{where}particle id {dup} appears twice; expected unique ids")
        for axis in range(2):
            if self.box.periodic[axis]:
                lo, hi = self.box.lo[axis], self.box.hi[axis]
                x = pos[:, axis]
                out = (x < lo) | (x >= hi)
                if out.any():  # fold only what is outside, so in-box values stay bit-exact
                    pos[out, axis] = self.box.wrap(pos[out])[:, axis]
            else:
                x = pos[:, axis]
                lo, hi = self.box.lo[axis], self.box.hi[axis]
                bad = np.flatnonzero(~((x > lo) & (x < hi)))
                if bad.size:
                    i = bad[0]
                    raise InputError(
                        f"{where}particle id {ids[i]} at {'xy'[axis]} = {float(x[i])!r} is on or outside the bounded "
                        f"box ({lo!r}, {hi!r}); expected every centre strictly inside the walls"
                    )
        if self.timestep is not None and not isinstance(self.timestep, (int, np.integer)):
            raise InputError(f"{where}timestep must be an int or None, got {self.timestep!r}")
        source = {"file": None, "frame": None, "length_unit": None, **dict(self.source)}
        for name, value in (("positions", pos), ("radii", rad), ("types", types), ("ids", ids)):
            value.flags.writeable = False
            object.__setattr__(self, name, value)
        object.__setattr__(self, "timestep", None if self.timestep is None else int(self.timestep))
        object.__setattr__(self, "source", source)

    @property
    def n_particles(self) -> int:
        """Number of disks N."""
        return int(self.radii.shape[0])

    def __repr__(self) -> str:
        return (
            f"Packing(n_particles={self.n_particles}, box={self.box!r}, timestep={self.timestep}, "
            f"file={self.source.get('file')!r}, frame={self.source.get('frame')})"
        )


def _int_array(value, n: int, name: str, where: str) -> np.ndarray:
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        raise InputError(f"{where}{name} must be an integer array") from None
    if arr.shape != (n,):
        raise InputError(f"{where}{name} must have shape ({n},), got {arr.shape}")
    if arr.dtype.kind == "f":
        if not (np.all(np.isfinite(arr)) and np.all(arr == np.round(arr))):
            raise InputError(f"{where}{name} must be integers, got non-integral values")
        if not np.all(np.abs(arr) < _MAX_EXACT):
            raise InputError(f"{where}{name} must be integers below 2**53 in magnitude")
    elif arr.dtype.kind not in "iub":
        raise InputError(f"{where}{name} must be integers, got dtype {arr.dtype}")
    return np.array(arr, dtype=np.int64)


def _where(source: Mapping | None, line: int | None = None) -> str:
    """``'FILE, frame K, line L: '`` from what is known (empty when nothing is)."""
    if not source:
        return ""
    parts = []
    if source.get("file") is not None:
        parts.append(str(source["file"]))
    if source.get("frame") is not None:
        ts = source.get("timestep")
        parts.append(f"frame {source['frame']}" + (f" (timestep {ts})" if ts is not None else ""))
    if line is not None:
        parts.append(f"line {line}")
    return ", ".join(parts) + ": " if parts else ""


# --------------------------------------------------------------------------------------------
# Opening files


class _Lines:
    """Line reader over a (possibly gzip-compressed) binary file that counts lines."""

    def __init__(self, path) -> None:
        self.name = os.fspath(path)
        try:
            raw = open(path, "rb")
        except IsADirectoryError:
            raise InputError(f"{self.name} is a directory; expected a file") from None
        except FileNotFoundError:
            raise InputError(f"{self.name}: no such file") from None
        except OSError as exc:
            raise InputError(f"cannot read {self.name}: {exc.strerror or exc}") from None
        head = raw.read(2)
        raw.seek(0)
        self.compressed = head == b"\x1f\x8b"
        self._fh = io.BufferedReader(gzip.GzipFile(fileobj=raw, mode="rb"), 1 << 20) if self.compressed else raw
        self._raw = raw
        self.line = 0  # number of the last line read (1-based)
        try:
            start = self._fh.peek(8192)[:8192]
        except _READ_ERRORS as exc:
            self.close()
            raise InputError(f"cannot read {self.name}: {exc}; expected a text or gzip-compressed text file") from None
        if b"\x00" in start:
            self.close()
            raise InputError(f"{self.name} is a binary file; expected a text file")
        self.empty = len(start) == 0

    def readline(self) -> bytes:
        try:
            text = self._fh.readline()
        except _READ_ERRORS as exc:
            raise InputError(f"{self.name}, line {self.line + 1}: cannot read on: {exc}") from None
        if text:
            self.line += 1
        return text

    def readlines(self, n: int) -> list[bytes]:
        """The next `n` lines (fewer at the end of the file)."""
        readline = self._fh.readline
        out: list[bytes] = []
        try:
            while len(out) < n:  # in chunks, stopping at the end of the file
                chunk = [readline() for _ in range(min(n - len(out), _LINES_AT_A_TIME))]
                if not chunk[-1]:
                    out.extend(b for b in chunk if b)
                    break
                out.extend(chunk)
        except _READ_ERRORS as exc:
            raise InputError(f"{self.name}, line {self.line + 1}: cannot read on: {exc}") from None
        self.line += len(out)
        return out

    def tell(self) -> int:
        return self._fh.tell()

    def seek(self, offset: int, line: int) -> None:
        self._fh.seek(offset)
        self.line = line

    def close(self) -> None:
        self._fh.close()
        self._raw.close()

    def __enter__(self) -> _Lines:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def detect_format(path) -> str:
    """``'lammps'``, ``'yade'`` or ``'plain'``, from the first lines of the file.

    A ``#format`` or ``# cell`` comment makes a YADE export; otherwise the first line that is
    neither blank nor a comment decides: ``ITEM: ...`` is a LAMMPS dump, anything else a plain
    table.
    """
    with _Lines(path) as lines:
        while True:
            text = lines.readline()
            if not text:
                raise InputError(f"{lines.name} has no data; expected a LAMMPS dump, YADE export or plain table")
            text = text.strip()
            if not text:
                continue
            if text.startswith(b"#"):
                if text[:7].lower() == b"#format" or _CELL.match(text.decode("ascii", "replace")):
                    return "yade"
                continue
            return "lammps" if text.startswith(b"ITEM:") else "plain"


# --------------------------------------------------------------------------------------------
# LAMMPS dumps


@dataclass
class _Frame:
    """Header of one LAMMPS dump frame (positions of its lines in the file)."""

    index: int
    line: int  # line number of 'ITEM: TIMESTEP'
    offset: int  # byte offset of that line (in the decompressed stream)
    timestep: int | None = None
    n_atoms: int | None = None
    bounds: np.ndarray | None = None  # (3, 2) lo, hi
    flags: tuple[str, str, str] | None = None
    columns: list[str] | None = None
    units: str | None = None
    atoms_line: int | None = None  # line number of the first atom line


class _Truncated(Exception):
    def __init__(self, frame: _Frame, reason: str) -> None:
        super().__init__(reason)
        self.frame = frame
        self.reason = reason


def _lammps_frames(lines: _Lines, *, parse: bool, units: str | None = None):
    """Yield ``(_Frame, atom_lines or None)`` for each frame; raise _Truncated at a short end.

    ``ITEM: UNITS`` is written in the first frame only: later frames inherit it (`units` is the
    value for a scan that starts past the first frame).
    """
    index = 0
    pending = lines.readline()
    while True:
        while pending and not pending.strip():
            pending = lines.readline()
        if not pending:
            return
        frame = _Frame(index=index, line=lines.line, offset=lines.tell() - len(pending), units=units)
        src = {"file": lines.name, "frame": index}
        item = pending
        while True:
            if not item:
                raise _Truncated(frame, "the file ends inside the frame header")
            text = item.strip().decode("ascii", "replace")
            if not text.startswith("ITEM:"):
                raise InputError(
                    f"{_where(src, lines.line)}expected an 'ITEM: ...' header line, got {_clip(text)!r}"
                )
            name = text[5:].strip()
            if name.startswith("ATOMS"):
                frame.columns = name.split()[1:]
                frame.atoms_line = lines.line + 1
                break
            value = lines.readline()
            if not value:
                raise _Truncated(frame, f"the file ends after '{text}'")
            _header_item(frame, name, value, lines, src)
            src["timestep"] = frame.timestep
            item = lines.readline()
        src["timestep"] = frame.timestep
        for what, got in (("ITEM: TIMESTEP", frame.timestep), ("ITEM: NUMBER OF ATOMS", frame.n_atoms),
                          ("ITEM: BOX BOUNDS", frame.bounds)):
            if got is None:
                raise InputError(f"{_where(src, lines.line)}the frame has no '{what}' before 'ITEM: ATOMS'")
        if not frame.columns:
            raise InputError(f"{_where(src, lines.line)}'ITEM: ATOMS' names no columns; expected e.g. 'ITEM: ATOMS id type x y z radius'")
        n = frame.n_atoms
        body = lines.readlines(n)
        if len(body) < n:
            raise _Truncated(frame, f"the file ends after {len(body)} of {n} atom lines")
        if b"ITEM:" in b"".join(body):  # a quick test; an 'ITEM:' inside an atom line is the parser's to refuse
            k = next((k for k, b in enumerate(body) if b.lstrip().startswith(b"ITEM:")), None)
            if k is not None:
                raise InputError(
                    f"{_where(src, frame.atoms_line + k)}the frame has {k} atom lines but 'ITEM: NUMBER OF ATOMS' says {n}"
                )
        pending = lines.readline()
        if pending.strip() and not pending.startswith(b"ITEM:"):
            raise InputError(
                f"{_where(src, lines.line)}the frame has more atom lines than 'ITEM: NUMBER OF ATOMS' = {n}"
            )
        units = frame.units
        yield frame, body if parse else None
        index += 1


def _header_item(frame: _Frame, name: str, value: bytes, lines: _Lines, src: dict) -> None:
    text = value.decode("ascii", "replace").strip()
    here = _where(src, lines.line)
    if name == "TIMESTEP":
        frame.timestep = _parse_int(text, here, "the timestep")
    elif name == "NUMBER OF ATOMS":
        frame.n_atoms = _parse_int(text, here, "the number of atoms")
        if frame.n_atoms < 1:
            raise InputError(f"{here}the frame has {frame.n_atoms} atoms; expected at least one")
    elif name.startswith("BOX BOUNDS"):
        words = name.split()[2:]
        tilt = words[:3] == ["xy", "xz", "yz"]
        flags = words[3:] if tilt else words
        if flags and (len(flags) != 3 or not all(re.fullmatch(r"[pfsm]{2}", f) for f in flags)):
            raise InputError(f"{_where(src, lines.line - 1)}box boundary flags {' '.join(flags)!r}; expected three of pp, ff, fs, fm, sm, ... e.g. 'pp pp pp'")
        rows = [text]
        for _ in range(2):
            more = lines.readline()
            if not more:
                raise _Truncated(frame, "the file ends inside 'ITEM: BOX BOUNDS'")
            rows.append(more.decode("ascii", "replace").strip())
        bounds = []
        for k, row in enumerate(rows):
            here = _where(src, lines.line - 2 + k)
            vals = row.split()
            try:
                nums = [float(v) for v in vals]
            except ValueError:
                nums = None
            if nums is None or len(nums) != (3 if tilt else 2) or not all(math.isfinite(v) for v in nums):
                raise InputError(f"{here}box bounds {_clip(row)!r}; expected {'lo hi tilt' if tilt else 'two numbers lo hi'}")
            if tilt and nums[2] != 0.0:
                raise InputError(f"{here}the box is triclinic (tilt {float(nums[2])!r}); granopack reads orthogonal boxes only")
            if not nums[1] > nums[0]:
                raise InputError(f"{here}box bounds {_clip(row)!r}; expected lo < hi")
            bounds.append(nums[:2])
        frame.bounds = np.array(bounds, dtype=np.float64)
        frame.flags = tuple(flags) if flags else None
    elif name == "UNITS":
        frame.units = text
    elif name == "TIME":
        pass
    else:
        raise InputError(
            f"{_where(src, lines.line - 1)}unknown header 'ITEM: {name}'; expected TIMESTEP, NUMBER OF ATOMS, BOX BOUNDS, UNITS, TIME or ATOMS"
        )


def _parse_int(text: str, here: str, what: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise InputError(f"{here}{what} is {_clip(text)!r}; expected an integer") from None


def _clip(text, n: int = 60) -> str:
    text = str(text)
    return text if len(text) <= n else text[: n - 3] + "..."


def read_lammps_dump(
    path,
    *,
    radius_column: str | None = None,
    radius_map: Mapping[int, float] | None = None,
    frames=slice(None),
    length_unit: str | None = None,
    truncated: str = "warn",
    backend: str = "native",
) -> Iterator[Packing]:
    """Read a LAMMPS text dump frame by frame.

    Parameters
    ----------
    path : str or path-like
        A ``dump custom`` / ``dump atom`` text file, optionally gzip-compressed.
    radius_column : str, optional
        The column holding radii (e.g. ``c_r`` or ``v_rad``); a column named ``diameter`` is
        halved. Default: ``radius`` if present, else ``diameter``.
    radius_map : mapping of int to float, optional
        Radius of each atom type, for dumps without a radius column. Exclusive with
        `radius_column`.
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
        reader (slower, and it needs the same atom count in every frame).

    Yields
    ------
    Packing
        Particles sorted by id; positions in the dump's unit (scaled coordinates converted),
        folded into the box on periodic axes; ``box`` periodic on an axis whose boundary flag
        is ``pp``, bounded otherwise (on shrink-wrapped ``s``/``m`` axes the box is widened to
        contain every disk). ``source`` has ``file``, ``frame``, ``length_unit``, ``format``
        (``'lammps'``), ``line`` (where the frame starts) and ``boundary``.

    Raises
    ------
    InputError
        For an unreadable, binary or malformed file, a missing radius column and no map, an
        unknown column or atom type, non-numeric or non-finite fields, zero atoms, a 3D dump
        (z not constant), ... naming the file, frame and line.
    """
    radius_map = _check_radius_options(radius_column, radius_map)
    if truncated not in ("warn", "error"):
        raise InputError(f"truncated={truncated!r} is not a valid option. Please choose one of 'warn', 'error'")
    if backend not in ("native", "mdanalysis"):
        raise InputError(f"backend={backend!r} is not a valid option. Please choose one of 'native', 'mdanalysis'")
    wanted = _frame_selector(frames)
    # options are checked now; the file is opened on the first frame asked for
    return _read_lammps_dump(os.fspath(path), radius_column, radius_map, wanted, length_unit, truncated, backend)


def _read_lammps_dump(name, radius_column, radius_map, wanted, length_unit, truncated, backend):
    path = name
    with _Lines(path) as lines:
        if lines.empty:
            raise InputError(f"{name} is empty; expected a LAMMPS dump")
        indices = None
        if wanted.needs_count:
            n_frames = sum(1 for _ in _complete(_lammps_frames(lines, parse=False), truncated, name))
            indices = wanted.indices(n_frames)
            lines.seek(0, 0)
            truncated = "quiet"  # already said
        mda = _MDAReader(name) if backend == "mdanalysis" else None
        try:
            if indices is not None and (len(indices) == 0 or np.any(np.diff(indices) <= 0)):
                yield from _lammps_random_access(lines, indices, radius_column, radius_map, length_unit, mda)
                return
            stream = _complete(_lammps_frames(lines, parse=mda is None), truncated, name)
            for frame, body in stream:
                if not wanted.keep(frame.index, indices):
                    if wanted.past(frame.index, indices):
                        return
                    continue
                yield _lammps_packing(lines.name, frame, body, radius_column, radius_map, length_unit, mda)
        finally:
            if mda is not None:
                mda.close()


def _lammps_random_access(lines, indices, radius_column, radius_map, length_unit, mda):
    """Frames in any order (a negative step): index the file once, then seek to each frame."""
    index = [(f.offset, f.line, f.units) for f, _ in _complete(_lammps_frames(lines, parse=False), "quiet", lines.name)]
    for k in indices:
        offset, line, units = index[k]
        lines.seek(offset, line - 1)
        frame, body = next(_lammps_frames(lines, parse=mda is None, units=units))
        frame.index = int(k)
        yield _lammps_packing(lines.name, frame, body, radius_column, radius_map, length_unit, mda)


def _complete(stream, truncated: str, name: str):
    """The frames of `stream`, ending at a truncated last frame as `truncated` says."""
    try:
        yield from stream
    except _Truncated as cut:
        f = cut.frame
        where = _where({"file": name, "frame": f.index, "timestep": f.timestep}, f.line)
        msg = f"{where}the last frame is truncated ({cut.reason})"
        if truncated == "error":
            raise InputError(msg) from None
        if truncated == "warn":
            warnings.warn(msg + "; skipped it", TruncatedFrameWarning, stacklevel=3)


class _FrameSelector:
    def __init__(self, sl: slice) -> None:
        self.slice = sl
        start, stop, step = sl.start, sl.stop, sl.step
        self.needs_count = (step is not None and step < 0) or any(v is not None and v < 0 for v in (start, stop))
        self.start = start or 0
        self.stop = stop
        self.step = step or 1

    def indices(self, n: int) -> np.ndarray:
        return np.arange(n)[self.slice]

    def keep(self, k: int, indices) -> bool:
        if indices is not None:
            pos = np.searchsorted(indices, k)
            return pos < len(indices) and indices[pos] == k
        if k < self.start or (self.stop is not None and k >= self.stop):
            return False
        return (k - self.start) % self.step == 0

    def past(self, k: int, indices) -> bool:
        if indices is not None:
            return k >= indices[-1]
        return self.stop is not None and k >= self.stop - 1


def _frame_selector(frames) -> _FrameSelector:
    if isinstance(frames, (int, np.integer)) and not isinstance(frames, bool):
        k = int(frames)
        return _FrameSelector(slice(k, k + 1) if k != -1 else slice(-1, None))
    if isinstance(frames, slice):
        for part in ("start", "stop", "step"):
            v = getattr(frames, part)
            if v is not None and not (isinstance(v, (int, np.integer)) and not isinstance(v, bool)):
                raise InputError(f"frames {part} must be an integer or None, got {v!r}")
        if frames.step == 0:
            raise InputError("frames step must not be 0")
        return _FrameSelector(frames)
    raise InputError(f"frames must be a slice or an int, got {frames!r}")


def parse_frames(text: str) -> slice:
    """``'START:STOP:STEP'`` (each part optional, negative allowed) or ``'K'`` -> slice."""
    parts = text.split(":")
    if len(parts) > 3 or not text.strip():
        raise InputError(f"frames {text!r}; expected START:STOP:STEP, e.g. '10:', '::2', '-5:' or '7'")
    try:
        vals = [int(p) if p.strip() else None for p in parts]
    except ValueError:
        raise InputError(f"frames {text!r}; expected integers in START:STOP:STEP, e.g. '10:', '::2', '-5:'") from None
    if len(vals) == 1:
        k = vals[0]
        return slice(k, k + 1) if k != -1 else slice(-1, None)
    if len(vals) == 3 and vals[2] == 0:
        raise InputError(f"frames {text!r}: STEP must not be 0")
    return slice(*vals)


def _check_radius_options(radius_column, radius_map):
    if radius_column is not None and radius_map is not None:
        raise InputError("give either radius_column or radius_map, not both")
    if radius_column is not None and not (isinstance(radius_column, str) and radius_column):
        raise InputError(f"radius_column must be a column name, got {radius_column!r}")
    if radius_map is None:
        return None
    try:
        items = dict(radius_map).items()
    except (TypeError, ValueError):
        raise InputError(f"radius_map must map atom types to radii, got {radius_map!r}") from None
    out = {}
    for t, r in items:
        if not (isinstance(t, (int, np.integer)) and not isinstance(t, bool)):
            raise InputError(f"radius_map type {t!r} is not an integer atom type")
        if not (isinstance(r, (int, float, np.floating, np.integer)) and math.isfinite(r) and r > 0):
            raise InputError(f"radius_map radius {r!r} for type {t} must be a finite number > 0")
        out[int(t)] = float(r)
    if not out:
        raise InputError("radius_map is empty; expected at least one TYPE=RADIUS")
    return out


def parse_radius_map(text: str) -> dict[int, float]:
    """``'1=43,2=29'`` -> ``{1: 43.0, 2: 29.0}``."""
    out = {}
    for item in text.split(","):
        t, sep, r = item.partition("=")
        try:
            if not sep:
                raise ValueError
            out[int(t)] = float(r)
        except ValueError:
            raise InputError(f"radius map {text!r}; expected TYPE=RADIUS,... e.g. '1=43,2=29'") from None
    return _check_radius_options(None, out)


def _lammps_packing(name, frame: _Frame, body, radius_column, radius_map, length_unit, mda) -> Packing:
    cols = frame.columns
    src = {"file": name, "frame": frame.index, "timestep": frame.timestep}
    here = _where(src, frame.atoms_line - 1)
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
    n = frame.n_atoms
    if mda is not None:
        data = mda.frame(frame, needed, here)
    else:
        data = _parse_columns(body, [col[c] for c in needed], needed, len(cols), frame, src)
    ids = data["id"] if "id" in data else np.arange(1, n + 1, dtype=np.float64)
    for what in ("id", "type"):
        if what in data:
            v = data[what]
            bad = _not_integers(v)
            if bad.size:
                raise InputError(f"{_where(src, _atom_line(frame, bad[0], ids, mda))}{_integer_problem(what, v[bad[0]])}")
    order = np.argsort(ids, kind="stable")
    data = {k: v[order] for k, v in data.items()}
    ids = ids[order]
    types = data["type"] if "type" in data else np.ones(n)
    lo, hi = frame.bounds[:, 0], frame.bounds[:, 1]
    xy = np.column_stack((data[coords[0]], data[coords[1]]))
    if coords[0].startswith("xs"):
        xy = lo[:2] + xy * (hi[:2] - lo[:2])
    if rcol is None:
        known = np.array(sorted(radius_map))
        tint = types.astype(np.int64)
        missing = np.setdiff1d(np.unique(tint), known)
        if missing.size:
            raise InputError(
                f"{here}atom type {missing[0]} is not in the radius map (types {', '.join(map(str, known))})"
            )
        radii = np.array([radius_map[t] for t in known])[np.searchsorted(known, tint)]
    else:
        radii = data[rcol] / 2.0 if rcol == "diameter" else data[rcol]
        bad = np.flatnonzero(~(radii > 0))
        if bad.size:
            i = order[bad[0]]
            raise InputError(
                f"{_where(src, _atom_line(frame, i, None, mda))}{rcol} {float(data[rcol][bad[0]])!r} of atom id {int(ids[bad[0]])}; expected > 0"
            )
    if coords[2] in data:
        z = data[coords[2]]
        if coords[2].startswith("zs"):
            z = lo[2] + z * (hi[2] - lo[2])
        spread = float(np.ptp(z))
        if spread > 1e-6 * float(radii.min()):
            raise InputError(
                f"{here}z ranges from {float(z.min())!r} to {float(z.max())!r}: a 3D dump? granopack reads 2D packings (one z for every atom)"
            )
    flags = frame.flags or ("pp", "pp", "pp")
    periodic = tuple(flags[a] == "pp" for a in range(2))
    for a in range(2):
        if "p" in flags[a] and flags[a] != "pp":
            raise InputError(f"{here}boundary flags {flags[a]!r} on {'xy'[a]}: periodic must be 'pp' on both sides")
    box_lo, box_hi = lo[:2].copy(), hi[:2].copy()
    for a in range(2):
        if periodic[a]:
            continue
        # shrink-wrapped faces follow the atoms: widen them to contain every disk
        if flags[a][0] in "sm":
            box_lo[a] = min(box_lo[a], float(np.min(xy[:, a] - radii)))
        if flags[a][1] in "sm":
            box_hi[a] = max(box_hi[a], float(np.max(xy[:, a] + radii)))
    unit = length_unit
    if unit is None and frame.units is not None:
        unit = LAMMPS_LENGTH_UNITS.get(frame.units.lower(), frame.units)
    source = {
        "file": name,
        "frame": frame.index,
        "length_unit": unit,
        "format": "lammps",
        "line": frame.line,
        "boundary": " ".join(frame.flags) if frame.flags else None,
        "timestep": frame.timestep,
    }
    return Packing(
        positions=xy,
        radii=radii,
        types=types.astype(np.int64),
        ids=ids.astype(np.int64),
        box=Box(tuple(box_lo), tuple(box_hi), periodic),
        timestep=frame.timestep,
        source=source,
    )


def _atom_line(frame: _Frame, i, ids, mda) -> int | None:
    """File line of the i-th atom line of the frame (None for the MDAnalysis backend: sorted)."""
    return None if mda is not None else frame.atoms_line + int(i)


_ROW = re.compile(r"row (\d+)")


def _parse_columns(body, usecols, names, n_cols, frame: _Frame, src) -> dict[str, np.ndarray]:
    """Parse the needed columns of the atom lines as float64 (line-exact messages).

    Every atom line must have as many fields as 'ITEM: ATOMS' names columns: when every column
    is needed, loadtxt checks it itself (and is faster without `usecols`); otherwise the fields
    are counted.
    """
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
                f"{_where(src, frame.atoms_line + item)}the frame has {item} atom lines but "
                f"'ITEM: NUMBER OF ATOMS' says {len(body)}"
            ) from None
        row = _first_bad_row(body, usecols, n_cols)  # exact; loadtxt's row may be a later one
        if row is None:
            m = _ROW.search(str(exc))
            row = int(m.group(1)) if m and 0 <= int(m.group(1)) < len(body) else None
        text = body[row].decode("ascii", "replace").strip() if row is not None else ""
        line = frame.atoms_line + row if row is not None else None
        raise InputError(
            f"{_where(src, line)}atom line {_clip(text)!r}: {_field_problem(text, usecols, names, n_cols)}"
        ) from None
    bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
    if bad.size:
        row = int(bad[0])
        c = int(np.flatnonzero(~np.isfinite(arr[row]))[0])
        raise InputError(
            f"{_where(src, frame.atoms_line + row)}{names[c]} is {float(arr[row, c])!r}; expected a finite number"
        )
    return {name: arr[:, k] for k, name in enumerate(names)}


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
            return f"{name} is {_clip(words[c], 30)!r}; expected a number"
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


# --------------------------------------------------------------------------------------------
# YADE text exports and plain tables

_YADE_NAMES = {"id": "id", "x": "x", "y": "y", "z": "z", "r": "r", "radius": "r", "matid": "type", "type": "type"}
_CELL = re.compile(r"^#\s*(?:periodic\s+)?cell\s*[:=]?\s*(.*)$", re.IGNORECASE)


def read_yade_text(path, *, length_unit: str | None = None) -> Iterator[Packing]:
    """Read a YADE text export (one frame).

    Parameters
    ----------
    path : str or path-like
        Text (optionally gzip-compressed) in the layout of ``yade.export.textExt``: a first
        line ``#format id_x_y_z_r_matId`` naming the columns (``id``, ``x``, ``y``, ``z``,
        ``r``, ``matId``; without it the columns are ``id x y r``), comment lines starting with
        ``#``, among them optionally ``# cell LX LY [LZ]``: the periodic cell
        ``[0, LX) × [0, LY)``; then one sphere per line, all at one z.
    length_unit : str, optional
        Recorded in ``source`` (YADE works in SI: ``'m'`` is the usual answer).

    Yields
    ------
    Packing
        One, periodic if the file has a cell line, else bounded by the bounding box of the
        disks. Types are the ``matId`` column, or 1.
    """
    name = os.fspath(path)
    header_cols, cell, rows, first_line = None, None, [], None
    with _Lines(path) as lines:
        while True:
            text = lines.readline()
            if not text:
                break
            stripped = text.strip()
            if not stripped:
                continue
            if stripped.startswith(b"#"):
                t = stripped.decode("ascii", "replace")
                if t.lower().startswith("#format"):
                    words = t[7:].strip().split("_") if t[7:].strip() else []
                    cols = [_YADE_NAMES.get(w.lower()) for w in words]
                    if not words or None in cols:
                        raise InputError(
                            f"{name}, line {lines.line}: format {t[7:].strip()!r}; expected column names from "
                            "id, x, y, z, r, matId joined by '_', e.g. '#format id_x_y_z_r_matId'"
                        )
                    header_cols = cols
                    continue
                m = _CELL.match(t)
                if m:
                    try:
                        vals = [float(v) for v in m.group(1).split()]
                    except ValueError:
                        vals = []
                    if len(vals) not in (2, 3) or not all(math.isfinite(v) and v > 0 for v in vals):
                        raise InputError(
                            f"{name}, line {lines.line}: cell {m.group(1).strip()!r}; expected two or three positive lengths 'LX LY [LZ]'"
                        )
                    cell = vals[:2]
                continue
            if first_line is None:
                first_line = lines.line
            rows.append(text)
    if not rows:
        raise InputError(f"{name}: no particles; expected one line per sphere after the '#' header lines")
    cols = header_cols or ["id", "x", "y", "r"]
    src = {"file": name, "frame": 0}
    data = _table(rows, cols, first_line, src, name)
    for need in ("x", "y", "r"):
        if need not in data:
            raise InputError(f"{name}: the columns {'_'.join(cols)} have no {need!r}; expected x, y and r")
    n = len(rows)
    ids = data.get("id", np.arange(n, dtype=np.float64))
    types = data.get("type", np.ones(n))
    xy = np.column_stack((data["x"], data["y"]))
    rad = data["r"]
    _check_2d(data.get("z"), rad, src)
    order = np.argsort(ids, kind="stable")
    if cell is not None:
        box = Box((0.0, 0.0), tuple(cell), (True, True))
    else:
        box = _extent_box(xy, rad)
    source = {"file": name, "frame": 0, "length_unit": length_unit, "format": "yade", "line": first_line,
              "boundary": "pp pp" if cell is not None else None, "timestep": None}
    yield Packing(xy[order], rad[order], _ints(types[order], "type", src), _ints(ids[order], "id", src), box,
                  None, source)


def read_plain(path, *, frames=slice(None), length_unit: str | None = None) -> Iterator[Packing]:
    """Read a plain table of experimental frames: ``frame x y r`` rows.

    Parameters
    ----------
    path : str or path-like
        Whitespace- or comma-separated text (optionally gzip-compressed). Either every row is
        ``frame x y r``, or a first line names the columns among ``frame``, ``id``, ``type``,
        ``x``, ``y``, ``r``/``radius``/``diameter`` (any order). Lines starting with ``#`` are
        comments. The rows of one frame are contiguous; frames keep their file order.
    frames : slice or int
        Which frames to read (0-based positions in the file, negative from the end).
    length_unit : str, optional
        Recorded in ``source`` (e.g. ``'mm'`` or ``'px'``).

    Yields
    ------
    Packing
        One per frame, bounded: the box is the bounding box of that frame's disks;
        ``timestep`` is the frame label. Without a ``type`` column, disks of the same radius
        share a type numbered from 1 by increasing radius when there are at most 8 distinct
        radii, else all are type 1.
    """
    name = os.fspath(path)
    wanted = _frame_selector(frames)
    indices = None
    if wanted.needs_count:
        indices = wanted.indices(sum(1 for _ in _plain_blocks(name)))
        if len(indices) and np.any(np.diff(indices) <= 0):
            # any order: read the blocks wanted into memory, then hand them out in that order
            blocks = {k: blk for k, blk in enumerate(_plain_blocks(name)) if k in set(indices.tolist())}
            for k in indices:
                yield _plain_packing(name, k, *blocks[k], length_unit)
            return
    for k, block in enumerate(_plain_blocks(name)):
        if wanted.keep(k, indices):
            yield _plain_packing(name, k, *block, length_unit)
        elif wanted.past(k, indices):
            return


def _plain_blocks(name: str):
    """Yield ``(label, cols, rows, line numbers)`` per frame of a plain table."""
    cols, fcol, rows, lines_no, label = None, None, [], [], None
    seen = set()
    with _Lines(name) as lines:
        while True:
            text = lines.readline()
            if not text:
                break
            stripped = text.strip()
            if not stripped or stripped.startswith(b"#"):
                continue
            words = stripped.replace(b",", b" ").split()
            if fcol is None:
                try:
                    [float(w) for w in words]
                    cols = ["frame", "x", "y", "r"]
                except ValueError:
                    cols = _plain_header(words, name, lines.line)
                    fcol = cols.index("frame")
                    continue
                fcol = 0
            if len(words) <= fcol:
                raise InputError(f"{name}, line {lines.line}: row {_clip(stripped.decode('ascii', 'replace'))!r} "
                                 f"has {len(words)} fields; expected {len(cols)} ({' '.join(cols)})")
            this = words[fcol]
            if this != label:
                if rows:
                    yield label, cols, rows, lines_no
                    rows, lines_no = [], []
                if this in seen:
                    raise InputError(
                        f"{name}, line {lines.line}: frame {this.decode('ascii', 'replace')} again; "
                        "expected the rows of each frame together"
                    )
                seen.add(this)
                label = this
            rows.append(text.replace(b",", b" "))
            lines_no.append(lines.line)
    if rows:
        yield label, cols, rows, lines_no
    elif not seen:
        raise InputError(f"{name}: no particles; expected rows 'frame x y r'")


def _plain_header(words, name: str, line: int) -> list[str]:
    cols = [w.decode("ascii", "replace").lower() for w in words]
    cols = ["r" if c == "radius" else c for c in cols]
    unknown = [c for c in cols if c not in ("frame", "id", "type", "x", "y", "r", "diameter")]
    if unknown:
        raise InputError(
            f"{name}, line {line}: unknown column {unknown[0]!r}; expected frame, id, type, x, y, r (or radius, diameter)"
        )
    if len(set(cols)) != len(cols):
        raise InputError(f"{name}, line {line}: a column name appears twice in {' '.join(cols)!r}")
    if "r" not in cols and "diameter" not in cols:
        raise InputError(f"{name}, line {line}: the columns {' '.join(cols)} have no r, radius or diameter")
    for need in ("frame", "x", "y"):
        if need not in cols:
            raise InputError(f"{name}, line {line}: the columns {' '.join(cols)} have no {need!r}")
    return cols


def _plain_packing(name, k, label, cols, rows, lines_no, length_unit) -> Packing:
    src = {"file": name, "frame": int(k)}
    data = _table(rows, cols, lines_no, src, name)
    if "diameter" in data:
        data["r"] = data.pop("diameter") / 2.0
    stamp = _ints(data["frame"][:1], "frame", src, lines_no)[0]
    src["timestep"] = int(stamp)
    xy = np.column_stack((data["x"], data["y"]))
    rad = data["r"]
    bad = np.flatnonzero(~(rad > 0))
    if bad.size:
        raise InputError(f"{_where(src, lines_no[bad[0]])}radius {float(rad[bad[0]])!r}; expected > 0")
    n = rad.size
    ids = data["id"] if "id" in data else np.arange(n, dtype=np.float64)
    types = data["type"] if "type" in data else _types_from_radii(rad)
    order = np.argsort(ids, kind="stable")
    source = {"file": name, "frame": int(k), "length_unit": length_unit, "format": "plain",
              "line": int(lines_no[0]), "boundary": None, "timestep": int(stamp)}
    return Packing(xy[order], rad[order], _ints(types[order], "type", src), _ints(ids[order], "id", src),
                   _extent_box(xy, rad), int(stamp), source)


def _table(rows, cols, lines_no, src, name) -> dict[str, np.ndarray]:
    """Parse rows with len(cols) numeric fields each into float64 columns."""
    line_of = (lambda k: lines_no + k) if isinstance(lines_no, int) else (lambda k: lines_no[k])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            arr = np.loadtxt(rows, dtype=np.float64, comments=None, ndmin=2)
    except ValueError:
        arr = None
    if arr is None or arr.shape[1] != len(cols):
        for k, row in enumerate(rows):
            words = row.split()
            text = row.decode("ascii", "replace").strip()
            if len(words) != len(cols):
                raise InputError(f"{_where(src, line_of(k))}row {_clip(text)!r} has {len(words)} fields; expected {len(cols)} ({' '.join(cols)})")
            for c, w in zip(cols, words):
                try:
                    float(w)
                except ValueError:
                    raise InputError(f"{_where(src, line_of(k))}{c} is {_clip(w.decode('ascii', 'replace'), 30)!r}; expected a number") from None
        raise InputError(f"{name}: cannot parse the rows as numbers")  # pragma: no cover
    bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
    if bad.size:
        k = int(bad[0])
        c = int(np.flatnonzero(~np.isfinite(arr[k]))[0])
        raise InputError(f"{_where(src, line_of(k))}{cols[c]} is {float(arr[k, c])!r}; expected a finite number")
    return {c: arr[:, k] for k, c in enumerate(cols)}


#: Ids, types and frame labels are parsed as float64, exact for integers below 2**53 only (a
#: larger number in the file may already have been rounded to another integer).
_MAX_EXACT = 2.0**53


def _not_integers(values: np.ndarray) -> np.ndarray:
    """Indices of the values that are not exact integers (fractional, or not below 2**53)."""
    return np.flatnonzero((values != np.round(values)) | ~(np.abs(values) < _MAX_EXACT))


def _integer_problem(what: str, value) -> str:
    value = float(value)
    if value == round(value):
        return f"{what} {value!r} is too large; expected an integer below 2**53 in magnitude"
    return f"{what} {value!r} is not an integer"


def _ints(values: np.ndarray, what: str, src, lines_no=None) -> np.ndarray:
    bad = _not_integers(values)
    if bad.size:
        line = lines_no[bad[0]] if lines_no is not None else None
        raise InputError(f"{_where(src, line)}{_integer_problem(what, values[bad[0]])}")
    return values.astype(np.int64)


def _check_2d(z, rad, src) -> None:
    if z is not None and float(np.ptp(z)) > 1e-6 * float(rad.min()):
        raise InputError(
            f"{_where(src)}z ranges from {float(z.min())!r} to {float(z.max())!r}: a 3D packing? granopack reads 2D packings (one z for every particle)"
        )


def _extent_box(xy: np.ndarray, rad: np.ndarray) -> Box:
    """The bounded box just containing every disk (centres then lie strictly inside)."""
    lo = (xy - rad[:, None]).min(axis=0)
    hi = (xy + rad[:, None]).max(axis=0)
    return Box(tuple(lo), tuple(hi), (False, False))


def _types_from_radii(rad: np.ndarray) -> np.ndarray:
    scale = float(rad.max())
    key = np.round(rad / scale, 9)
    uniq, inverse = np.unique(key, return_inverse=True)
    if uniq.size > 8:
        return np.ones(rad.size)
    return inverse.astype(np.float64) + 1.0


def read_packings(path, *, format: str = "auto", radius_column: str | None = None,
                  radius_map: Mapping[int, float] | None = None, frames=slice(None),
                  length_unit: str | None = None, truncated: str = "warn",
                  backend: str = "native") -> Iterator[Packing]:
    """Read any supported file frame by frame (the format guessed from its first line).

    Parameters
    ----------
    path : str or path-like
    format : {'auto', 'lammps', 'yade', 'plain'}
        ``auto``: a first line ``ITEM: ...`` is a LAMMPS dump, ``#...`` a YADE export, anything
        else a plain table.
    radius_column, radius_map, truncated, backend
        LAMMPS dumps only; see :func:`read_lammps_dump`.
    frames : slice or int
        LAMMPS dumps and plain tables (a YADE export is one frame).
    length_unit : str, optional
        The length unit, if the file does not say.

    Yields
    ------
    Packing
    """
    if format not in FORMATS:
        raise InputError(f"format={format!r} is not a valid option. Please choose one of {', '.join(map(repr, FORMATS))}")
    kind = detect_format(path) if format == "auto" else format
    if kind == "lammps":
        return read_lammps_dump(path, radius_column=radius_column, radius_map=radius_map, frames=frames,
                                length_unit=length_unit, truncated=truncated, backend=backend)
    if radius_column is not None or radius_map is not None:
        raise InputError(f"{os.fspath(path)} is a {kind} file: radius_column/radius_map apply to LAMMPS dumps only")
    if backend != "native":
        raise InputError(f"{os.fspath(path)} is a {kind} file: backend={backend!r} applies to LAMMPS dumps only")
    if kind == "yade":
        sel = _frame_selector(frames)
        return (p for k, p in enumerate(read_yade_text(path, length_unit=length_unit)) if k in range(1)[sel.slice])
    return read_plain(path, frames=frames, length_unit=length_unit)
