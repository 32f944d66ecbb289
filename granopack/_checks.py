"""Input checks, in one place: every value a user gives passes one of these before it is used.

Each check takes the value first and the name it is known by (``key``), returns the value
normalised (a float, an int, a tuple, a contiguous array), and raises :class:`InputError`
carrying that key (``exc.key``), so a caller that knows where the value came from (a TOML path,
a command-line flag) prefixes it with ``exc.at(where)`` instead of parsing the message.

One wording everywhere: ``<key> must be <expected>, got <value>``, and for a choice
``<key> <value> is not a valid option. Please choose one of a, b, c``.

Strings that spell numbers, booleans where numbers are expected, NaN and infinities are
refused outright: nothing free-form reaches an engine input, a batch script or a shell.
"""
from __future__ import annotations

import math
import numbers
import re
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np

from .errors import InputError

__all__ = ["Alphabet", "array", "boolean", "choice", "disks", "integer", "number", "number_tuple", "readonly", "string",
           "token"]


def _is_bool(value: Any) -> bool:
    return isinstance(value, (bool, np.bool_))


def boolean(value: Any, key: str) -> bool:
    """True or False (a TOML boolean; not 0, 1 or a word)."""
    if not _is_bool(value):
        raise InputError(f"{key} must be true or false, got {value!r} ({type(value).__name__})", key=key)
    return bool(value)


def number(value: Any, key: str, lo: float = -math.inf, hi: float = math.inf, *,
           lo_open: bool = False, hi_open: bool = False) -> float:
    """A finite real in [lo, hi] (either end open on request), as a float."""
    if _is_bool(value) or not isinstance(value, numbers.Real):
        raise InputError(f"{key} must be a number, got {value!r} ({type(value).__name__})", key=key)
    x = float(value)
    if not math.isfinite(x):
        raise InputError(f"{key} must be finite, got {value!r}", key=key)
    if x < lo or x > hi or (lo_open and x == lo) or (hi_open and x == hi):
        raise InputError(f"{key} must be {_interval(lo, hi, lo_open, hi_open)}, got {value!r}", key=key)
    return x


def _interval(lo: float, hi: float, lo_open: bool, hi_open: bool) -> str:
    if hi == math.inf:
        return f"{'>' if lo_open else '>='} {lo:g}"
    if lo == -math.inf:
        return f"{'<' if hi_open else '<='} {hi:g}"
    return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def integer(value: Any, key: str, lo: int | None = None, hi: int | None = None) -> int:
    """An integer in [lo, hi] (either bound optional), as an int; floats and booleans refused."""
    if _is_bool(value) or not isinstance(value, numbers.Integral):
        raise InputError(f"{key} must be an integer, got {value!r} ({type(value).__name__})", key=key)
    k = int(value)
    if (lo is not None and k < lo) or (hi is not None and k > hi):
        if hi is None:
            expected = f">= {lo}"
        elif lo is None:
            expected = f"<= {hi}"
        else:
            expected = f"in [{lo}, {hi}]"
        raise InputError(f"{key} must be {expected}, got {value!r}", key=key)
    return k


def number_tuple(value: Any, key: str, lo: float, hi: float, *, max_len: int = 8,
             lo_open: bool = True) -> tuple[float, ...]:
    """A sequence of 1 ... `max_len` numbers each in (lo, hi] (or [lo, hi]), as a tuple."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise InputError(f"{key} must be a sequence of numbers, got {value!r}", key=key)
    if not 1 <= len(value) <= max_len:
        raise InputError(f"{key} must hold 1 to {max_len} numbers, got {len(value)}", key=key)
    return tuple(number(v, f"{key}[{k}]", lo, hi, lo_open=lo_open) for k, v in enumerate(value))


def choice(value: Any, key: str, choices: Iterable[str]) -> str:
    """One of `choices` (compared exactly, case included)."""
    options = tuple(choices)
    if not isinstance(value, str) or value not in options:
        raise InputError(f"{key} {value!r} is not a valid option. Please choose one of {', '.join(options)}",
                         key=key)
    return value


def string(value: Any, key: str, *, allow_empty: bool = False) -> str:
    """A str (non-empty unless `allow_empty`)."""
    if not isinstance(value, str):
        raise InputError(f"{key} must be a string, got {value!r} ({type(value).__name__})", key=key)
    if not value and not allow_empty:
        raise InputError(f"{key} must be a non-empty string, got ''", key=key)
    return value


@dataclass(frozen=True)
class Alphabet:
    """A safe alphabet for names that reach a script or a shell.

    Attributes
    ----------
    description : str
        In words, for messages: ``"letters, digits and _ . -"``.
    chars : str
        A regex character-class body of the allowed characters (``r"A-Za-z0-9_.\\-"``).
    first : str
        The class body the first character must match (often narrower).
    max_len : int
        The longest accepted string.
    """

    description: str
    chars: str
    first: str
    max_len: int = 4096

    def __post_init__(self) -> None:
        object.__setattr__(self, "_whole", re.compile(f"[{self.first}][{self.chars}]{{0,{self.max_len - 1}}}"))
        object.__setattr__(self, "_one", re.compile(f"[{self.chars}]"))


def token(value: Any, key: str, alphabet: Alphabet) -> str:
    """A string made only of `alphabet`; the message names the first character not allowed."""
    text = string(value, key, allow_empty=True)
    if alphabet._whole.fullmatch(text):
        return text
    what = alphabet.description
    if not text:
        raise InputError(f"{key} must be {what}, got an empty string", key=key)
    bad = next((c for c in text if c in "\n\r\0"), None) or next(
        (c for c in text if not alphabet._one.fullmatch(c)), None)
    if bad is not None:
        raise InputError(f"{key}: {bad!r} is not allowed (expected {what}), got {text!r}", key=key)
    if len(text) > alphabet.max_len:
        raise InputError(f"{key}: too long (expected {what}, at most {alphabet.max_len}), got {text!r}", key=key)
    raise InputError(f"{key}: cannot start with {text[0]!r} (expected {what}), got {text!r}", key=key)


def array(value: Any, key: str, shape: Sequence[int | None], *, dtype=np.float64, finite: bool = True) -> np.ndarray:
    """A C-contiguous array of `dtype` whose shape matches `shape` (None: any length).

    Booleans, strings and objects are refused before conversion, so ``"1.5"`` never becomes a
    number. `finite` refuses NaN and infinities (for float arrays).
    """
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{key} must be an array of numbers, got {type(value).__name__} ({exc})", key=key) from None
    if raw.dtype.kind not in "iuf" or raw.dtype == np.bool_:
        raise InputError(f"{key} must be an array of numbers, got dtype {raw.dtype}", key=key)
    expected = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
    if raw.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, raw.shape)):
        raise InputError(f"{key} must have shape {expected}, got {raw.shape}", key=key)
    if np.dtype(dtype).kind in "iu" and raw.dtype.kind == "f":
        if not np.all(raw == np.round(raw)):
            raise InputError(f"{key} must hold integers, got non-integral values", key=key)
    out = np.ascontiguousarray(raw, dtype=dtype)
    if finite and out.dtype.kind == "f" and not np.all(np.isfinite(out)):
        bad = int(np.count_nonzero(~np.isfinite(out)))
        raise InputError(f"{key} must be finite: {bad} of {out.size} values are NaN or infinite", key=key)
    return out


def readonly(a: Any) -> np.ndarray:
    """`a` as a C-contiguous array that cannot be written (results are frozen)."""
    out = np.ascontiguousarray(a)
    out.flags.writeable = False
    return out


def disks(positions: Any, radii: Any, box: Any, *, ids: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Disks that can be tessellated in `box`: shapes, finite centres, radii > 0, walls.

    Parameters
    ----------
    positions : (N, d) array_like of float, d = ``box.dim`` (2 or 3)
        Centres; on a bounded axis of `box` each must lie strictly inside ``(lo, hi)``.
    radii : (N,) array_like of float
        Radii, finite and > 0, same length unit.
    box : granopack.Box
    ids : (N,) int64 array, optional
        Particle ids, named in messages (``particle id 7``) instead of row numbers
        (``particle 3``).

    Returns
    -------
    positions : (N, d) float64, a new array (not folded into the box)
    radii : (N,) float64, a new array
    """
    from .box import Box

    if not isinstance(box, Box):
        raise InputError(f"box must be a granopack.Box, got {type(box).__name__}", key="box")
    pos = np.array(array(positions, "positions", (None, box.dim), finite=False))
    rad = np.array(array(radii, "radii", (None,), finite=False))
    n = pos.shape[0]
    if rad.shape != (n,):
        raise InputError(f"radii must have shape (N,) = ({n},) to match positions, got {rad.shape}", key="radii")
    if n == 0:
        raise InputError("positions is empty; expected at least one disk", key="positions")

    def name(i: int) -> str:
        return f"particle {i}" if ids is None else f"particle id {ids[i]}"

    if not np.isfinite(pos).all():  # the row-wise test (slow: 0.2 ms per 10^4) only to name the first bad row
        bad = np.flatnonzero(~np.isfinite(pos).all(axis=1))
        raise InputError(f"{name(bad[0])} has a non-finite position {tuple(pos[bad[0]].tolist())}; "
                         "expected finite numbers", key="positions")
    bad = np.flatnonzero(~(np.isfinite(rad) & (rad > 0)))
    if bad.size:
        raise InputError(f"{name(bad[0])} has radius {float(rad[bad[0]])!r}; expected a finite radius > 0",
                         key="radii")
    for axis in range(box.dim):
        if box.periodic[axis]:
            continue
        x, lo, hi = pos[:, axis], box.lo[axis], box.hi[axis]
        bad = np.flatnonzero(~((x > lo) & (x < hi)))
        if bad.size:
            raise InputError(
                f"{name(bad[0])} at {'xyz'[axis]} = {float(x[bad[0]])!r} is on or outside the bounded box "
                f"({lo!r}, {hi!r}); expected every centre strictly inside the walls", key="positions")
    return pos, rad
