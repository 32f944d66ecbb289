"""Analysis throughput: 10⁴ disks × 100 frames of a LAMMPS dump, end to end, 1 and 2 jobs.

    .venv/bin/python benchmarks/bench_analysis.py [--repeats 3]

Prints the time per frame of reading and of tessellating + measuring, and particle-frames per
second of `stats.analyze` with 1 and 2 worker processes (median of the repeats), and the
speed-up, and the time of the pooled summary (`PooledStats.summary()`: the paper's
measurements over the 3 × 10⁶ pooled pairs). Target: >= 3e5 particle-frames/s with 2 jobs.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from granopack.io import read_lammps_dump
from granopack.stats import analyze, measure
from granopack.synthetic import bidisperse_disks

N, FRAMES = 10_000, 100


def write_dump(path: Path) -> None:
    pos, rad, box = bidisperse_disks(N, 0.8, seed=0)
    rng = np.random.default_rng(1)
    lx, ly = map(float, box.lengths)
    types = np.where(rad > 30, 1, 2)
    with open(path, "w") as fh:
        for k in range(FRAMES):
            p = box.wrap(pos + rng.normal(scale=0.5, size=pos.shape))
            fh.write(f"ITEM: TIMESTEP\n{k * 1000}\nITEM: NUMBER OF ATOMS\n{N}\nITEM: BOX BOUNDS pp pp pp\n"
                     f"0 {lx!r}\n0 {ly!r}\n-0.5 0.5\nITEM: ATOMS id type x y z radius\n")
            fh.write("".join(f"{i + 1} {types[i]} {p[i, 0]:.17g} {p[i, 1]:.17g} 0 {rad[i]:.17g}\n" for i in range(N)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.dump"
        write_dump(path)
        t = time.perf_counter()
        sample = list(read_lammps_dump(path, frames=slice(0, 10)))
        t_read = (time.perf_counter() - t) / 10
        t = time.perf_counter()
        for p in sample:
            measure(p)
        t_measure = (time.perf_counter() - t) / 10
        rates = {}
        for jobs in (1, 2):
            runs = []
            for _ in range(args.repeats):
                t = time.perf_counter()
                result = analyze(read_lammps_dump(path), jobs=jobs)
                runs.append(FRAMES * N / (time.perf_counter() - t))
                assert result.n_frames == FRAMES
            rates[jobs] = statistics.median(runs)
        t = time.perf_counter()
        result.summary()
        t_summary = time.perf_counter() - t
    print(f"read {t_read * 1e3:.1f} ms/frame; tessellate + measure {t_measure * 1e3:.1f} ms/frame")
    print(f"particle-frames/s (median of {args.repeats}): 1 job {rates[1]:.3g}, 2 jobs {rates[2]:.3g}, "
          f"speed-up {rates[2] / rates[1]:.2f}")
    print(f"summary of the {FRAMES} pooled frames: {t_summary:.2f} s")


if __name__ == "__main__":
    main()
