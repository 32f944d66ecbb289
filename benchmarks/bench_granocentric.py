"""Speed of the granocentric Monte Carlo: samples per second, one core and two, vs a plain loop.

    .venv/bin/python benchmarks/bench_granocentric.py [--dim 2|3] [--samples 2000000] [--repeat 5]
                                                      [--memory 10000000 100000000] [--json]
                                                      [--against OTHER/.venv/bin/python [--rounds 3]]

For each gap law (paper's bidisperse P(r), s̄ = 8 mm ≈ 0.28 r_S, default options) it times
`granopack.granocentric.simulate` (``keep_samples=False``, as `granopack model`) with
``jobs=1`` and ``jobs=2`` (process pool, its start-up included), the sampler's plain NumPy path
(``granocentric.SAMPLER = "numpy"``, 1 job; the same samples as the compiled one) when the
compiled kernel is built, and, in the same run, the peer: a plain per-sample Python loop (one
neighbour at a time, `random` module). Each figure is the
median of `--repeat` runs, as samples per wall second and per CPU second (this process and its
workers, `resource.getrusage`), with the 1-minute load average; then the ratio to the loop. Last,
the peak resident memory of `granopack model --jobs 2` for each `--memory` sample count, in a
fresh process. With `--against`, before all that: this checkout against another one (its
interpreter, e.g. main's built at /work/base), fresh processes in turn (other, this, other, ...),
1 job, per CPU second of the call alone, `--rounds` times per law, and the ratios. Targets (issue 17): ≥ 10⁷ samples/s with 2 jobs for every law, memory
independent of the sample count (10⁹ in ≤ 500 MB); ``--dim 3``: ≥ 10⁶ cells/s per core
(issue 15). Not a test: the numbers go to docs/model.md and docs/performance.md.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import random
import resource
import statistics
import subprocess
import sys
import time

import numpy as np

from granopack import granocentric
from granopack.granocentric import ANGLE_TOL, Contact, Delta, Empirical, Exponential, simulate

TWO_PI = 2 * math.pi
FOUR_PI = 4 * math.pi
RADII, WEIGHTS = (43.0, 29.0), (1.0, 2.0)
EMP = np.random.default_rng(0).gamma(0.7, 8.0 / 0.7, 20_000)

LAWS = {
    "delta": (Delta(8.0), lambda rnd: 8.0),
    "exponential": (Exponential(8.0), lambda rnd: rnd.expovariate(1 / 8.0)),
    "empirical": (Empirical(EMP), lambda rnd: EMP[rnd.randrange(EMP.size)]),
    "contact": (Contact(0.4, 8.0), lambda rnd: 0.0 if rnd.random() < 0.4 else 8.0),
}


#: Per dimension: Θ_c, a neighbour's angle (r_j / d), its cell part (Θ, factor, a), the particle.
GEOMETRY = {
    2: (TWO_PI, lambda x: 2 * math.asin(x), lambda t, f, a: a * a * math.tan(f * t / 2),
        lambda r: math.pi * r * r),
    3: (FOUR_PI, lambda x: 2 * math.pi * (1 - math.cos(math.asin(x))),
        lambda t, f, a: math.pi / 3 * a ** 3 * math.tan(math.acos(1 - f * t / (2 * math.pi))) ** 2,
        lambda r: 4 / 3 * math.pi * r ** 3),
}


def plain_loop(samples: int, draw, seed: int = 0, dim: int = 2) -> np.ndarray:
    """The reference: one sample, one neighbour at a time (Eq. 1, 3 as printed, 4; in 3D their
    solid-angle and cone counterparts)."""
    theta_c, angle, part, particle = GEOMETRY[dim]
    rnd = random.Random(seed)
    out = np.empty(samples)
    for i in range(samples):
        rc = rnd.choices(RADII, WEIGHTS)[0]
        thetas, dists, total = [], [], 0.0
        while True:
            rj = rnd.choices(RADII, WEIGHTS)[0]
            s = draw(rnd)
            th = angle(rj / (rj + rc + s))
            if total + th > theta_c + ANGLE_TOL:
                break
            total += th
            thetas.append(th)
            dists.append(rc + s / 2)
        f = 1 + (theta_c - total) / theta_c
        out[i] = particle(rc) / sum(part(t, f, a) for t, a in zip(thetas, dists))
    return out


def timed(fn, samples: int, repeat: int) -> dict:
    """Median of `repeat` runs: samples per wall second, and per CPU second of this process and
    its (finished) children, so that a busy machine shows as wall < CPU rate."""
    walls, cpus = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), _cpu()
        fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(_cpu() - c0)
    return {"wall": samples / statistics.median(walls), "cpu": samples / statistics.median(cpus),
            "load": _load()}


def _cpu() -> float:
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _load() -> float:
    return float(open("/proc/loadavg").read().split()[0])


def peak_rss(samples: int, jobs: int, dim: int) -> dict:
    """Peak resident memory (MB, the largest process: parent or a worker) of `granopack model`
    with `samples` cells, in a fresh process, with its wall time."""
    code = (f"import resource, time; from granopack.cli import main; t = time.perf_counter(); "
            f"main(['model', '--gaps', 'exponential:0.28', '--samples', '{samples}', '--jobs', '{jobs}', "
            f"'--dim', '{dim}', '--json']); "
            f"print(time.perf_counter() - t, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "
            f"resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    wall, own, kids = done.stdout.split()[-3:]
    return {"samples": samples, "jobs": jobs, "wall_s": float(wall), "rss_mb": max(int(own), int(kids)) / 1024,
            "load": _load()}


#: One fresh process: `simulate` of a law of LAWS, 1 job, samples per CPU second of the call.
_ONE = ("import time; import numpy as np; "
        "from granopack.granocentric import simulate, Delta, Exponential, Empirical, Contact; "
        "EMP = np.random.default_rng(0).gamma(0.7, 8.0 / 0.7, 20_000); "
        "laws = dict(delta=Delta(8.0), exponential=Exponential(8.0), empirical=Empirical(EMP), contact=Contact(0.4, 8.0)); "
        "simulate(laws[{law!r}], samples=20_000, seed=0, dim={dim}); t = time.process_time(); "
        "simulate(laws[{law!r}], samples={samples}, seed=1, dim={dim}, keep_samples=False); "
        "print({samples} / (time.process_time() - t))")


def against(other: str, laws, samples: int, rounds: int, dim: int) -> list[dict]:
    """This checkout's `simulate` against `other`'s (a Python interpreter with granopack), fresh
    processes in turn, per CPU second: one row per law and round, with the load average."""
    rows = []
    for rnd in range(rounds):
        for law in laws:
            code = _ONE.format(law=law, samples=samples, dim=dim)
            rate = {}
            for who, python in (("other", other), ("this", sys.executable)):
                done = subprocess.run([python, "-c", code], capture_output=True, text=True, check=True, cwd="/")
                rate[who] = float(done.stdout.split()[-1])
            rows.append({"round": rnd, "law": law, **rate, "ratio": rate["this"] / rate["other"], "load": _load()})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=2_000_000)
    ap.add_argument("--loop-samples", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--laws", default=",".join(LAWS))
    ap.add_argument("--dim", type=int, choices=sorted(GEOMETRY), default=2)
    ap.add_argument("--memory", type=int, nargs="*", default=[10**7, 10**8], metavar="M",
                    help="sample counts whose peak RSS `granopack model --jobs 2` is measured (none: skip)")
    ap.add_argument("--against", metavar="PYTHON", help="another checkout's interpreter to compare with, 1 job")
    ap.add_argument("--rounds", type=int, default=3, help="rounds of --against")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    versus = against(args.against, args.laws.split(","), args.samples, args.rounds, args.dim) if args.against else []
    for v in versus if not args.json else ():
        print(f"against {args.against}: round {v['round']} {v['law']:12} other {v['other']:.3g} /CPU s, this "
              f"{v['this']:.3g} /CPU s, this/other {v['ratio']:.2f}, load {v['load']:.1f}")
    simulate(Delta(8.0), samples=20_000, seed=0, dim=args.dim)  # warm-up (imports, allocator)
    compiled = granocentric.SAMPLER == "compiled"
    rows = []
    for name in args.laws.split(","):
        gaps, draw = LAWS[name]
        row = {"law": name}
        run = lambda jobs: simulate(gaps, samples=args.samples, seed=1, jobs=jobs, dim=args.dim,  # noqa: E731
                                    keep_samples=False)
        for jobs in (1, 2):
            row[f"jobs{jobs}"] = timed(lambda: run(jobs), args.samples, args.repeat)
        if compiled:
            granocentric.SAMPLER = "numpy"
            row["numpy1"] = timed(lambda: run(1), args.samples, args.repeat)
            granocentric.SAMPLER = "compiled"
        row["loop"] = timed(lambda: plain_loop(args.loop_samples, draw, dim=args.dim), args.loop_samples,
                            max(1, args.repeat // 2))
        row["ratio_1job_loop"] = row["jobs1"]["wall"] / row["loop"]["wall"]
        row["ratio_1job_loop_cpu"] = row["jobs1"]["cpu"] / row["loop"]["cpu"]
        row["scaling_2jobs"] = row["jobs2"]["wall"] / row["jobs1"]["wall"]
        rows.append(row)
    memory = [peak_rss(m, 2, args.dim) for m in args.memory]
    meta = {"dim": args.dim, "samples": args.samples, "repeat": args.repeat, "cpu_count": os.cpu_count(),
            "sampler": granocentric.SAMPLER,
            "loadavg_1min_after": _load(), "python": platform.python_version(), "numpy": np.__version__,
            "machine": platform.machine()}
    if args.json:
        print(json.dumps({"meta": meta, "rows": rows, "memory": memory, "against": versus}))
        return
    print(f"median of {args.repeat} runs, {args.samples} samples each (keep_samples=False); {meta}")
    print(f"{'law':12} {'1 job /s':>9} {'/CPU s':>8} {'2 jobs /s':>10} {'/CPU s':>8} {'NumPy /s':>9} {'/CPU s':>8} "
          f"{'loop /s':>9} {'/CPU s':>8} {'1 job/loop':>11} {'2/1':>5} {'load':>5}")
    nan = {"wall": math.nan, "cpu": math.nan}
    for r in rows:
        plain = r.get("numpy1", nan)
        print(f"{r['law']:12} {r['jobs1']['wall']:9.3g} {r['jobs1']['cpu']:8.3g} {r['jobs2']['wall']:10.3g} "
              f"{r['jobs2']['cpu']:8.3g} {plain['wall']:9.3g} {plain['cpu']:8.3g} {r['loop']['wall']:9.3g} "
              f"{r['loop']['cpu']:8.3g} {r['ratio_1job_loop']:11.0f} {r['scaling_2jobs']:5.2f} {r['jobs2']['load']:5.1f}")
    for m in memory:
        print(f"granopack model --samples {m['samples']} --jobs {m['jobs']}: peak RSS {m['rss_mb']:.0f} MB, "
              f"{m['wall_s']:.1f} s wall, load {m['load']:.1f}")


if __name__ == "__main__":
    main()
