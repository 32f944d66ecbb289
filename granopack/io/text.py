"""The text-reading core every format shares: line streaming, number parsing, integer and dimension checks.

Files may be compressed with gzip, bzip2, xz or zstd, recognised by their first bytes (not by
their names) and decompressed as they are read; binary files, directories and unreadable files
are refused with one message naming the file. Numbers are parsed as float64; integers (ids,
types, frame labels) are then checked to be exact (below 2**53).
"""
from __future__ import annotations

import bz2
import gzip
import io
import lzma
import os
import re
import threading
import warnings
import zlib
from typing import Callable, Iterable, Iterator, Sequence

import numpy as np

try:  # the standard library's from Python 3.14; its backport before
    from compression.zstd import ZstdError, ZstdFile
except ImportError:
    from backports.zstd import ZstdError, ZstdFile

from ..box import Box
from ..errors import InputError
from .packing import MAX_EXACT, Packing, Provenance

#: What reading a damaged file can raise (a corrupt gzip stream raises zlib.error, bzip2 OSError,
#: xz LZMAError, zstd ZstdError; any cut stream EOFError).
READ_ERRORS = (OSError, EOFError, zlib.error, lzma.LZMAError, ZstdError)

#: The compressions read, by the first bytes of their stream: (name, magic pattern, opener).
#: bzip2's 'BZh' is followed by the block size digit and the magic of a block or of the end.
COMPRESSIONS = (
    ("gzip", re.compile(rb"\x1f\x8b"), lambda raw: gzip.GzipFile(fileobj=raw, mode="rb")),
    ("bzip2", re.compile(rb"BZh[1-9](1AY&SY|\x17rE8P\x90)"), lambda raw: bz2.BZ2File(raw, "rb")),
    ("xz", re.compile(rb"\xfd7zXZ\x00"), lambda raw: lzma.LZMAFile(raw, "rb")),
    ("zstd", re.compile(rb"\x28\xb5\x2f\xfd"), lambda raw: ZstdFile(raw, "rb")),
)

_EXPECTED = "expected a text file, plain or compressed with gzip, bzip2, xz or zstd"

#: Lines read at a time: a header claiming 10^11 atoms must not allocate 10^11 slots.
_LINES_AT_A_TIME = 1 << 16
#: Bytes of the first read of a block (then up to four times as many at a time, as the lines come).
_CHUNK_MAX = 1 << 24
#: The largest buffer kept for the next block: a frame of 10^6 atoms (52 MB as
#: `benchmarks/bench_reading.py` writes them) is read into the same memory frame after frame.
_KEEP_MAX = 1 << 27

#: The buffer `Lines.block` reads a plain file into, one per thread, kept between blocks and
#: files up to `_KEEP_MAX` bytes (fresh memory costs a page fault per 4 KiB).
_CHUNKS = threading.local()


def _chunk_buffer(size: int, old: bytearray | None = None, filled: int = 0) -> bytearray:
    """A buffer of at least `size` bytes: `old` (default: the thread's kept one) if large enough,
    else a new one holding the first `filled` bytes of `old` (kept for the thread if not too large)."""
    buffer = getattr(_CHUNKS, "buffer", None) if old is None else old
    if buffer is None or len(buffer) < size:
        new = bytearray(size)
        if filled:
            memoryview(new)[:filled] = memoryview(buffer)[:filled]
        buffer = new
        if size <= _KEEP_MAX:
            _CHUNKS.buffer = buffer
    return buffer


class Lines:
    """Line reader over a text file (plain, or compressed: :data:`COMPRESSIONS`) that counts lines.

    Attributes
    ----------
    name : str
        The path as given.
    compression : str or None
        ``'gzip'``, ``'bzip2'``, ``'xz'``, ``'zstd'``, or None for plain text.
    context : Provenance or None
        Where the reader is (the frame), set by the reader so that a damaged stream is named
        with its frame as well as its line.
    line : int
        1-based number of the last line read (0 before the first).
    empty : bool
        The file has no bytes.
    """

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
        head = raw.read(16)
        raw.seek(0)
        self.compression, opener = next(((n, o) for n, magic, o in COMPRESSIONS if magic.match(head)), (None, None))
        self._fh = raw if opener is None else io.BufferedReader(opener(raw), 1 << 20)
        self._raw = raw
        self._line_bytes = 80.0  # bytes per line of the last block: the next block's first read
        self.line = 0
        self.context: Provenance | None = None
        try:
            start = self._fh.peek(8192)[:8192]
        except READ_ERRORS as exc:
            self.close()
            why = f"{exc}; {_EXPECTED}" if self.compression is None else self._damage(exc)
            raise InputError(f"cannot read {self.name}: {why}") from None
        if b"\x00" in start:
            self.close()
            decompressed = "" if self.compression is None else f" once its {self.compression} stream is decompressed"
            raise InputError(f"{self.name} is a binary file{decompressed}; {_EXPECTED}")
        self.empty = len(start) == 0

    def _damage(self, exc: Exception) -> str:
        """What a read error says of the compressed stream (a cut stream raises EOFError)."""
        what = "cut short" if isinstance(exc, EOFError) else "corrupt"
        return f"its {self.compression} stream is {what} ({exc or type(exc).__name__})"

    def _cannot_read_on(self, exc: Exception) -> InputError:
        why = exc if self.compression is None else self._damage(exc)
        where = (self.context or Provenance(file=self.name)).where(self.line + 1)
        return InputError(f"{where}cannot read on: {why}")

    def readline(self) -> bytes:
        """The next line with its end of line (b'' at the end of the file)."""
        try:
            text = self._fh.readline()
        except READ_ERRORS as exc:
            raise self._cannot_read_on(exc) from None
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
        except READ_ERRORS as exc:
            raise self._cannot_read_on(exc) from None
        self.line += len(out)
        return out

    def block(self, n: int) -> tuple[bytes | memoryview, int]:
        """The next `n` lines as one bytes-like object, ends of line kept, and how many lines it
        holds (fewer than `n` at the end of the file; a last line without an end of line counts).

        A plain file is read in large chunks (sized by the bytes per line of the previous block)
        with ``readinto`` into a buffer of the thread, kept from block to block and file to file
        (no fresh memory to fault in, no copy); the lines are found by their ends at C speed and
        the file position is set back to just after the n-th line. The block is then a
        memoryview of that buffer, valid until the thread's next `block`. A compressed stream,
        which cannot seek back cheaply, is read line by line (bytes).
        """
        if self.compression is not None:
            body = self.readlines(n)
            return b"".join(body), len(body)
        start = self.tell()
        limit = min(max(1 << 16, int(self._line_bytes * n * 1.02) + 4096), _CHUNK_MAX)  # a count of 10^11 reads 16 MiB
        buffer = _chunk_buffer(limit)
        filled = stop = got = 0
        try:
            while got < n:
                if filled == limit:  # more to read: the rest's estimate (by the lines so far), at most 64 MiB
                    per_line = stop / got if got else self._line_bytes
                    limit = filled + min(max(1 << 16, int(per_line * (n - got) * 1.02) + 4096), 4 * _CHUNK_MAX)
                    buffer = _chunk_buffer(limit, buffer, filled)
                read = self._fh.readinto(memoryview(buffer)[filled:limit])
                if not read:
                    break
                filled += read
                stop, found = _line_ends(memoryview(buffer)[:filled], stop, n - got)
                got += found
            if got < n and filled > stop:
                stop, got = filled, got + 1  # the last line of the file, without its end of line
            self._fh.seek(start + stop)
        except READ_ERRORS as exc:
            raise self._cannot_read_on(exc) from None
        if got:
            self._line_bytes = stop / got
        self.line += got
        return memoryview(buffer)[:stop], got

    def tell(self) -> int:
        """Byte offset in the (decompressed) stream."""
        return self._fh.tell()

    def seek(self, offset: int, line: int) -> None:
        """Go back (or on) to `offset`, where the last line read was number `line`."""
        self._fh.seek(offset)
        self.line = line

    def close(self) -> None:
        self._fh.close()
        self._raw.close()

    def __enter__(self) -> Lines:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _numpy_line_ends(data, start: int, n: int) -> tuple[int, int]:
    """Where the `n`-th line of `data` after offset `start` ends (the offset after its '\\n')
    and `n`; or the offset after the last '\\n' and how many lines there are when fewer
    (`line_ends` of granopack._textscan, in NumPy)."""
    ends = start + np.flatnonzero(np.frombuffer(data, np.uint8)[start:] == 10)
    found = min(n, int(ends.size))
    return (int(ends[found - 1]) + 1 if found else start), found


try:  # the compiled line scan (setup.py); NumPy without it
    from .._textscan import line_ends as _compiled_line_ends
except ImportError:  # pragma: no cover - installed without the extensions
    _compiled_line_ends = None


def _line_ends(data, start: int, n: int) -> tuple[int, int]:
    """(offset after the `n`-th line of `data` after offset `start`, `n`), or (offset after its
    last whole line, lines found)."""
    if _compiled_line_ends is None:
        return _numpy_line_ends(data, start, n)
    return _compiled_line_ends(data, start, n)


def clip(text, n: int = 60) -> str:
    """`text` cut to `n` characters for a message."""
    text = str(text)
    return text if len(text) <= n else text[: n - 3] + "..."


def parse_int(text: str, here: str, what: str) -> int:
    """``int(text)``, also of an integral float as other writers print it (``11.000000``,
    ``1.1e1``; exact below 2**53), or an InputError ``'<here><what> is '...'; expected an integer'``."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{here}{what} is {clip(text)!r}; expected an integer") from None
    if not (np.isfinite(value) and value == round(value) and abs(value) < MAX_EXACT):
        raise InputError(f"{here}{what} is {clip(text)!r}; expected an integer (an integral float such as "
                         "'11.000000' is read as one)")
    return int(value)


def table(rows: Sequence[bytes], cols: Sequence[str], line_of: Callable[[int], int], src: Provenance) -> dict[str, np.ndarray]:
    """Rows of ``len(cols)`` numeric fields each -> one (len(rows),) float64 array per column.

    `line_of(k)` is the file line of row k, for messages.
    """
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
                raise InputError(f"{src.where(line_of(k))}row {clip(text)!r} has {len(words)} fields; "
                                 f"expected {len(cols)} ({' '.join(cols)})")
            for c, w in zip(cols, words):
                try:
                    float(w)
                except ValueError:
                    raise InputError(f"{src.where(line_of(k))}{c} is {clip(w.decode('ascii', 'replace'), 30)!r}; "
                                     "expected a number") from None
        raise InputError(f"{src.file}: cannot parse the rows as numbers")  # pragma: no cover
    finite(arr, cols, line_of, src)
    return {c: arr[:, k] for k, c in enumerate(cols)}


def finite(arr: np.ndarray, cols: Sequence[str], line_of: Callable[[int], int | None], src: Provenance) -> None:
    """Refuse a non-finite value in the (rows, len(cols)) array, naming its column and line."""
    bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
    if bad.size:
        k = int(bad[0])
        c = int(np.flatnonzero(~np.isfinite(arr[k]))[0])
        raise InputError(f"{src.where(line_of(k))}{cols[c]} is {float(arr[k, c])!r}; expected a finite number")


def _not_integers(values: np.ndarray) -> np.ndarray:
    """Indices of the values that are not exact integers (fractional, or not below 2**53)."""
    return np.flatnonzero((values != np.round(values)) | ~(np.abs(values) < MAX_EXACT))


def _integer_problem(what: str, value) -> str:
    """Why `value` (read as float64) is no usable integer."""
    value = float(value)
    if value == round(value):
        return f"{what} {value!r} is too large; expected an integer below 2**53 in magnitude"
    return f"{what} {value!r} is not an integer"


def ints(values: np.ndarray, what: str, src: Provenance, line_of: Callable[[int], int | None] = lambda k: None) -> np.ndarray:
    """Float64 `values` that must be exact integers -> int64 (the message names the first that is not)."""
    bad = _not_integers(values)
    if bad.size:
        raise InputError(f"{src.where(line_of(int(bad[0])))}{_integer_problem(what, values[bad[0]])}")
    return values.astype(np.int64)


#: What ``dim`` (``--dim``) may be: None (decide from the data), 2 or 3.
DIMS = (None, 2, 3)

#: z values spread by at most this fraction of the smallest radius count as one plane (a 2D packing).
PLANE_TOLERANCE = 1e-6


def check_dim(dim) -> int | None:
    """A reader's `dim` option: None (from the data), 2 or 3."""
    if dim is not None and (isinstance(dim, bool) or not isinstance(dim, (int, np.integer)) or dim not in (2, 3)):
        raise InputError(f"dim must be 2, 3 or None (from the data), got {dim!r}", key="dim")
    return None if dim is None else int(dim)


def parse_dim(text: str) -> int:
    """``'2'`` or ``'3'`` -> int (command-line text of `dim`)."""
    if text.strip() not in ("2", "3"):
        raise InputError(f"--dim {text!r} is not a valid option. Please choose one of 2, 3", key="dim")
    return int(text)


def dimension(z: np.ndarray | None, radii: np.ndarray, here: str, dim: int | None = None, *,
              z_length: float | None = None, what: str = "packing", each: str = "particle") -> int:
    """The dimension (2 or 3) of particles whose third coordinate is `z` ((N,) or None).

    The rule: no z column is 2D; z values all within ``PLANE_TOLERANCE`` × the smallest radius
    of each other are one plane, read as 2D (a 3D tessellation of one plane of spheres gives
    prisms whose volume is the disk's cell area times the box height: nothing to measure); so
    is a box whose z length `z_length` is at most the largest diameter, whatever the z values:
    it holds one layer at most (a LAMMPS ``dimension 2`` box, ``-0.5 0.5``, where ``fix
    deposit`` gives the disks it pours random z); any other spread is 3D. `dim` forces the answer:
    2 refuses a z spread in a box that is not thin, 3 needs a z column and reads one plane as
    3D too.
    """
    if z is None:
        if dim == 3:
            raise InputError(f"{here}dim 3 (--dim 3) needs a z coordinate; the {what} has none")
        return 2
    thin = z_length is not None and z_length <= 2.0 * float(radii.max())
    spread = not thin and float(np.ptp(z)) > PLANE_TOLERANCE * float(radii.min())
    if dim == 2 and spread:
        raise InputError(
            f"{here}z ranges from {float(z.min())!r} to {float(z.max())!r}: a 3D {what} read as 2D (--dim 2 wants one "
            f"z for every {each}); drop --dim 2 to read it in 3D"
        )
    if dim is not None:
        return dim
    return 3 if spread else 2


def one_dimension(items: Iterable) -> Iterator:
    """The packings as they come, refusing a frame of another dimension than the first frame of
    its file (also for their measurements: anything with ``dim`` and ``source``)."""
    first: dict = {}  # file -> (dim, frame) of its first frame (not the frame itself: its samples would stay)
    for item in items:
        dim, frame = first.setdefault(item.source.file, (item.dim, item.source.frame))
        if item.dim != dim:
            raise InputError(f"{item.source.where(item.source.line)}this frame is {item.dim}D but frame "
                             f"{frame} was read as {dim}D; give --dim 3 (dim=3) to read every "
                             "frame in 3D")
        yield item
        del item  # not held while the next one is made


def extent_box(positions: np.ndarray, rad: np.ndarray) -> Box:
    """The bounded box (2D or 3D, from the (N, d) `positions`) just containing every particle."""
    lo = (positions - rad[:, None]).min(axis=0)
    hi = (positions + rad[:, None]).max(axis=0)
    return Box(tuple(lo), tuple(hi), False)
