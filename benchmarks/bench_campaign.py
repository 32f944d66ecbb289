"""Campaign throughput: `granopack campaign --jobs 2` against `--jobs 1`, and where the time goes.

    .venv/bin/python benchmarks/bench_campaign.py [--points 8] [--n 2000] [--repeats 1]

Runs the same small LAMMPS campaign (fresh output folder each time) with 1 and 2 local workers
and prints the wall time of each (median of the repeats), the speed-up (target >= 1.8 on 2
cores), and the share of the work spent outside the engines: per point, its wall time minus the
engine's (render, analysis, model, HDF5), and for the whole campaign, worker-seconds not spent
in a point (start-up, merging campaign.h5).
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from granopack.store import read_campaign

CAMPAIGN = """
[campaign]
name = "bench"
seed = 1
replicas = {replicas}
output = "out"

[engine]
name = "lammps"
n = {n}
growth_steps = 20000

[sweep]
phi = [0.70, 0.74]
mu = [0.5]

[executor]
kind = "local"
"""


def run(folder: Path, jobs: int, n: int, points: int) -> dict:
    path = folder / "bench.toml"
    path.write_text(CAMPAIGN.format(n=n, replicas=max(1, points // 2)))
    exe = Path(sys.executable).with_name("granopack")
    start = time.perf_counter()
    out = subprocess.run([str(exe), "campaign", str(path), "--jobs", str(jobs), "--json"],
                         capture_output=True, text=True, check=True)
    wall = time.perf_counter() - start
    summary = json.loads(out.stdout)
    _, stored, _ = read_campaign(folder / "out" / "campaign.h5")
    point_s = sum(p.meta["wall_s"] for p in stored)
    engine_s = sum(p.meta["engine_wall_s"] for p in stored)
    return {"wall": wall, "points": summary["done"], "point_s": point_s, "engine_s": engine_s,
            "outside_point": (point_s - engine_s) / point_s, "outside_all": 1 - engine_s / (wall * jobs)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=8, help="points (even; default 8)")
    ap.add_argument("--n", type=int, default=2000, help="disks per packing (default 2000)")
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    results = {}
    for jobs in (1, 2):
        runs = []
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory() as tmp:
                runs.append(run(Path(tmp), jobs, args.n, args.points))
        results[jobs] = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    for jobs, r in results.items():
        print(f"--jobs {jobs}: {r['wall']:.1f} s for {r['points']:.0f} points; outside the engine: "
              f"{100 * r['outside_point']:.1f} % of point time, {100 * r['outside_all']:.1f} % of all worker time")
    print(f"speed-up --jobs 2 / --jobs 1: {results[1]['wall'] / results[2]['wall']:.2f}")


if __name__ == "__main__":
    main()
