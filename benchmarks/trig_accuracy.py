"""The error of the model's arcsine and tangent (`granopack._trig`, fdlibm's) in ulps, against
50-digit references (mpmath), and how often glibc's (Python's math module) differs from them.

    python benchmarks/trig_accuracy.py [--points 200000]      # needs mpmath (pip install mpmath)

Points: uniform on each domain (asin: [0, 1]; tan: [0, fl(π/2)]), denser near the ends and the
branch points of fdlibm (0.5, 0.975; 0.6744, π/4, π/2), and the doubles next to each of them.
An error is |f(x) − F(x)| / ulp(F(x)), F the exact value of the function at the double x.
Not a test: the figures go to docs/model.md (Speed).
"""
from __future__ import annotations

import argparse
import importlib.util
import math
from pathlib import Path

import mpmath
import numpy as np

mpmath.mp.dps = 50
_spec = importlib.util.spec_from_file_location("_trig", Path(__file__).resolve().parents[1] / "granopack" / "_trig.py")
trig = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(trig)


def points(rng, lo: float, hi: float, marks, n: int) -> np.ndarray:
    """n uniform points in [lo, hi], n/4 within 1e-6 relative of each mark, and each mark's
    neighbouring doubles (5 each side)."""
    parts = [rng.uniform(lo, hi, n)]
    for m in marks:
        parts.append(np.clip(m * (1 + rng.uniform(-1e-6, 1e-6, n // 4)), lo, hi))
        near = [m]
        for _ in range(5):
            near = [math.nextafter(near[0], -math.inf)] + near + [math.nextafter(near[-1], math.inf)]
        parts.append(np.clip(near, lo, hi))
    return np.concatenate(parts)


def ulp_errors(values: np.ndarray, x: np.ndarray, exact) -> np.ndarray:
    out = np.empty(x.size)
    for i, (v, xi) in enumerate(zip(values, x)):
        ref = exact(mpmath.mpf(float(xi)))
        out[i] = float(abs(mpmath.mpf(float(v)) - ref) / math.ulp(float(ref))) if ref != 0 else float(abs(v))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=200_000)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    half_pi = float(np.float64(math.pi / 2))
    cases = {
        "asin": (trig.asin, math.asin, mpmath.asin, points(rng, 0.0, 1.0, [0.5, trig.ASIN_NEAR, 1.0, 1e-9], args.points)),
        "tan": (trig.tan, math.tan, mpmath.tan,
                points(rng, 0.0, half_pi, [trig.TAN_BIG, trig.TAN_REDUCE, math.pi / 4, half_pi, 1e-9], args.points)),
    }
    for name, (ours, libm, exact, x) in cases.items():
        mine = ours(x)
        glibc = np.array([libm(float(v)) for v in x])
        err_mine, err_glibc = ulp_errors(mine, x, exact), ulp_errors(glibc, x, exact)
        print(f"{name}: {x.size} points; granopack._trig max {err_mine.max():.3f} ulp (mean {err_mine.mean():.3f}), "
              f"{np.mean(err_mine > 0.5):.2%} not correctly rounded; glibc max {err_glibc.max():.3f} ulp, "
              f"{np.mean(err_glibc > 0.5):.2%} not correctly rounded; the two differ at {np.mean(mine != glibc):.2%}")


if __name__ == "__main__":
    main()
