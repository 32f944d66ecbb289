"""Speed of the granocentric Monte Carlo: samples per second, one core and two, vs a plain loop.

    .venv/bin/python benchmarks/bench_granocentric.py [--samples 2000000] [--repeat 5] [--json]

For each gap law (paper's bidisperse P(r), s̄ = 8 mm ≈ 0.28 r_S, default options) it times
`granopack.granocentric.simulate` with ``jobs=1`` and ``jobs=2`` (process pool, its start-up
included) and a plain per-sample Python loop (one neighbour at a time, `random` module), and
prints the median of `--repeat` runs of each. Not a test: the numbers go to docs/model.md.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import random
import statistics
import time

import numpy as np

from granopack.granocentric import ANGLE_TOL, Contact, Delta, Empirical, Exponential, simulate

TWO_PI = 2 * math.pi
RADII, WEIGHTS = (43.0, 29.0), (1.0, 2.0)
EMP = np.random.default_rng(0).gamma(0.7, 8.0 / 0.7, 20_000)

LAWS = {
    "delta": (Delta(8.0), lambda rnd: 8.0),
    "exponential": (Exponential(8.0), lambda rnd: rnd.expovariate(1 / 8.0)),
    "empirical": (Empirical(EMP), lambda rnd: EMP[rnd.randrange(EMP.size)]),
    "contact": (Contact(0.4, 8.0), lambda rnd: 0.0 if rnd.random() < 0.4 else 8.0),
}


def plain_loop(samples: int, draw, seed: int = 0) -> np.ndarray:
    """The reference: one sample, one neighbour at a time (Eq. 1, 3 as printed, 4)."""
    rnd = random.Random(seed)
    out = np.empty(samples)
    for i in range(samples):
        rc = rnd.choices(RADII, WEIGHTS)[0]
        thetas, dists, total = [], [], 0.0
        while True:
            rj = rnd.choices(RADII, WEIGHTS)[0]
            s = draw(rnd)
            th = 2 * math.asin(rj / (rj + rc + s))
            if total + th > TWO_PI + ANGLE_TOL:
                break
            total += th
            thetas.append(th)
            dists.append(rc + s / 2)
        f = 1 + (TWO_PI - total) / TWO_PI
        out[i] = math.pi * rc * rc / sum(a * a * math.tan(f * t / 2) for t, a in zip(thetas, dists))
    return out


def rate(fn, samples: int, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return samples / statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=2_000_000)
    ap.add_argument("--loop-samples", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--laws", default=",".join(LAWS))
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    simulate(Delta(8.0), samples=20_000, seed=0)  # warm-up (imports, allocator)
    rows = []
    for name in args.laws.split(","):
        gaps, draw = LAWS[name]
        row = {"law": name}
        for jobs in (1, 2):
            row[f"jobs{jobs}"] = rate(lambda: simulate(gaps, samples=args.samples, seed=1, jobs=jobs),
                                      args.samples, args.repeat)
        row["loop"] = rate(lambda: plain_loop(args.loop_samples, draw), args.loop_samples, max(1, args.repeat // 2))
        row["speedup_1core"] = row["jobs1"] / row["loop"]
        row["scaling_2cores"] = row["jobs2"] / row["jobs1"]
        rows.append(row)
    meta = {"samples": args.samples, "repeat": args.repeat, "cpu_count": os.cpu_count(),
            "loadavg_1min_after": round(os.getloadavg()[0], 2),
            "python": platform.python_version(), "numpy": np.__version__, "machine": platform.machine()}
    if args.json:
        print(json.dumps({"meta": meta, "rows": rows}))
        return
    print(f"median of {args.repeat} runs, {args.samples} samples each; {meta}")
    print(f"{'law':12} {'1 core /s':>11} {'2 cores /s':>11} {'loop /s':>9} {'1 core/loop':>12} {'2/1':>5}")
    for r in rows:
        print(f"{r['law']:12} {r['jobs1']:11.3g} {r['jobs2']:11.3g} {r['loop']:9.3g} "
              f"{r['speedup_1core']:12.0f} {r['scaling_2cores']:5.2f}")


if __name__ == "__main__":
    main()
