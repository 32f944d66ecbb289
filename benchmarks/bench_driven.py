"""Driven runs (the paper's air table, N = 186): LAMMPS time per simulated second and per
decorrelated frame, and granopack's own share of a run.

    .venv/bin/python benchmarks/bench_driven.py [--boundary cp cv] [--seconds 30] [--repeats 1]

One CP run (P̃ = 1) and one CV run (N = 196), μ = 0.5, seed 1, 1 rank, 1 thread, with the
protocol's default frame interval (the correlation time of φ_i, docs/driven.md) and
``--seconds`` of production after the default equilibration, in a temporary folder. Reported:
the engine process's wall and CPU time (children's user + system time, which a loaded machine
does not inflate) per simulated second (compression, equilibration and production) and per
frame, and the time granopack spends outside the engine (rendering, the run check of every
frame and walls.dat, the tessellation and measurement of the frames). Target: granopack's own
time ≤ 5 % of a run. Medians of the repeats.
"""
from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from granopack import driven, runners
from granopack.driven import DrivenParameters


def one_run(boundary: str, seconds: float) -> dict:
    base = DrivenParameters(boundary=boundary, n=186 if boundary == "cp" else 196)
    frames = max(1, round(seconds / base.frame_interval))
    params = DrivenParameters(boundary=boundary, n=base.n, mu=0.5, seed=1, frames=frames)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        cpu0 = os.times()
        result = runners.run("lammps", params, Path(tmp) / "run", timeout=24 * 3600)
        cpu1 = os.times()
        result.stats()
        total = time.perf_counter() - start
    t = driven.timeline(params)
    simulated = t.total * t.tick
    cpu = (cpu1.children_user - cpu0.children_user) + (cpu1.children_system - cpu0.children_system)
    return {"wall": result.wall_s, "cpu": cpu, "own": total - result.wall_s, "simulated": simulated,
            "frames": frames, "interval": params.frame_interval}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--boundary", nargs="+", default=["cp", "cv"], choices=["cp", "cv"])
    ap.add_argument("--seconds", type=float, default=30.0, help="seconds of production (default 30)")
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    print("| boundary | simulated s | engine wall s | engine CPU s | CPU s per simulated s "
          "| CPU s per frame | granopack s | granopack share |")
    print("|---|---|---|---|---|---|---|---|")
    for boundary in args.boundary:
        runs = [one_run(boundary, args.seconds) for _ in range(args.repeats)]
        med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        per_s = med["cpu"] / med["simulated"]
        print(f"| {boundary} | {med['simulated']:.1f} | {med['wall']:.1f} | {med['cpu']:.1f} | {per_s:.2f} "
              f"| {per_s * med['interval']:.1f} | {med['own']:.2f} | {100 * med['own'] / (med['wall'] + med['own']):.1f} % |",
              flush=True)


if __name__ == "__main__":
    main()
