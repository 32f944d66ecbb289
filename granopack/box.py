"""The simulation or imaging box: axis-aligned, each axis periodic or bounded by walls."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError


@dataclass(frozen=True)
class Box:
    """An axis-aligned 2D box.

    Parameters
    ----------
    lo, hi : (2,) sequence of float
        Lower and upper corners, in the length unit of the positions; ``hi > lo`` per axis.
    periodic : (2,) sequence of bool
        Per axis: periodic (positions wrap) or bounded (walls clip the cells).
    """

    lo: tuple[float, float]
    hi: tuple[float, float]
    periodic: tuple[bool, bool] = (True, True)

    def __post_init__(self) -> None:
        lo = _pair(self.lo, "lo")
        hi = _pair(self.hi, "hi")
        per = tuple(self.periodic) if not isinstance(self.periodic, bool) else (self.periodic,) * 2
        if len(per) != 2 or not all(isinstance(p, (bool, np.bool_)) for p in per):
            raise InputError(f"Box periodic must be two booleans, got {self.periodic!r}")
        for axis in range(2):
            if not hi[axis] > lo[axis]:
                raise InputError(
                    f"Box hi must exceed lo on every axis; got lo={lo}, hi={hi} (axis {'xy'[axis]})"
                )
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "periodic", (bool(per[0]), bool(per[1])))

    @classmethod
    def square(cls, length: float, periodic: bool = True) -> Box:
        """A square box ``[0, length)²``, periodic or bounded on both axes."""
        return cls((0.0, 0.0), (length, length), (periodic, periodic))

    @property
    def lengths(self) -> np.ndarray:
        """(2,) box edge lengths."""
        return np.subtract(self.hi, self.lo)

    @property
    def area(self) -> float:
        """Box area, in length unit squared."""
        lx, ly = self.lengths
        return float(lx * ly)

    def wrap(self, positions: np.ndarray) -> np.ndarray:
        """Positions (N, 2) folded into ``[lo, hi)`` on the periodic axes (a new array)."""
        out = np.array(positions, dtype=np.float64, copy=True)
        for axis in range(2):
            if self.periodic[axis]:
                lo, length = self.lo[axis], self.lengths[axis]
                x = lo + np.mod(out[:, axis] - lo, length)
                x[x >= self.hi[axis]] = lo  # mod can round up to exactly `length`
                out[:, axis] = x
        return out

    def minimum_image(self, delta: np.ndarray) -> np.ndarray:
        """Separation vectors (M, 2) reduced to the nearest periodic image (a new array)."""
        out = np.array(delta, dtype=np.float64, copy=True)
        for axis in range(2):
            if self.periodic[axis]:
                length = self.lengths[axis]
                out[:, axis] -= length * np.round(out[:, axis] / length)
        return out


def _pair(value, name: str) -> tuple[float, float]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"Box {name} must be two numbers, got {value!r}") from None
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise InputError(f"Box {name} must be two finite numbers, got {value!r}")
    return (float(arr[0]), float(arr[1]))
