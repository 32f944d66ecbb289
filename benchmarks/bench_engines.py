"""Engine runs: wall time of LAMMPS and YADE at N = 10³ and 10⁴, and granopack's own share.

    .venv/bin/python benchmarks/bench_engines.py [--sizes 1000 10000] [--engines lammps yade] [--repeats 1]

For each engine and size, one Lubachevsky–Stillinger run (Φ = 0.742, μ = 0.5, seed 1, 1 rank,
1 thread) in a temporary folder: the engine process's wall time, and the time granopack spends
outside it (rendering the input, checking `final.dump` with its KD-tree, tessellating and
measuring the packing). Targets: granopack's own time ≤ 5 % of a run; LAMMPS N = 10⁴ ≤ 20 s.
Medians of the repeats.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from granopack import runners
from granopack.engines import GrowthParameters
from granopack.stats import measure, pool


def one_run(engine: str, n: int) -> tuple[float, float]:
    params = GrowthParameters(n=n, phi=0.742, mu=0.5, seed=1)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        result = runners.run(engine, params, Path(tmp) / "run", timeout=3600)
        pool([measure(result.packing())])
        total = time.perf_counter() - start
    return result.wall_s, total - result.wall_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10_000])
    ap.add_argument("--engines", nargs="+", default=["lammps", "yade"], choices=["lammps", "yade"])
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    print("| engine | N | engine wall s | granopack s | granopack share |")
    print("|---|---|---|---|---|")
    for engine in args.engines:
        for n in args.sizes:
            runs = [one_run(engine, n) for _ in range(args.repeats)]
            eng = statistics.median(r[0] for r in runs)
            own = statistics.median(r[1] for r in runs)
            print(f"| {engine} | {n} | {eng:.1f} | {own:.2f} | {100 * own / (eng + own):.1f} % |", flush=True)


if __name__ == "__main__":
    main()
