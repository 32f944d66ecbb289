"""Growth to the mean local fraction φ̄ against growth to the global Φ: wall and CPU time at N = 10⁴.

    .venv/bin/python benchmarks/bench_growth.py [--n 10000] [--engines lammps yade] [--repeats 3]
                                                [--plot docs/figures/growth_benchmark.png]

For each engine, `repeats` pairs of runs on the same seed (μ = 0.5, defaults otherwise, 1 rank /
1 thread): one stopped at Φ = 0.742 (`phi`), one stopped when the engine's φ̄ of the radical
tessellation reaches 0.742 (`phi_local`: measurements during the growth, the rescaling, the
relaxation and its φ̄ correction). It prints the engine process's wall time and its CPU time
(the children's user + system time: steadier than the wall time on a shared machine), the
medians and their ratio. Target: φ̄-monitored / Φ-stopped ≤ 1.3 at N = 10⁴. With `--plot`, a bar
chart of the medians (PNG, for docs/performance.md).
"""
from __future__ import annotations

import argparse
import resource
import statistics
import tempfile
from pathlib import Path

from granopack import runners
from granopack._figures import figure, save
from granopack.engines import GrowthParameters

TARGETS = {"phi": "Φ-stopped (phi = 0.742)", "phi_local": "φ̄-monitored (phi_local = 0.742)"}


def one_run(engine: str, n: int, target: str, seed: int) -> tuple[float, float, dict]:
    """(wall s, CPU s, the engine's report) of one run."""
    params = GrowthParameters(n=n, mu=0.5, seed=seed, **{target: 0.742})
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory() as tmp:
        result = runners.run(engine, params, Path(tmp) / "run", timeout=7200)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return result.wall_s, cpu, result.report


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--engines", nargs="+", default=["lammps", "yade"], choices=["lammps", "yade"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--plot", default=None, help="write the bar chart of the medians here (PNG)")
    args = ap.parse_args()
    print("| engine | target | run | wall s | CPU s | steps (growth + relaxation) |")
    print("|---|---|---|---|---|---|")
    medians: dict = {}
    for engine in args.engines:
        for target in TARGETS:
            runs = []
            for k in range(args.repeats):
                wall, cpu, report = one_run(engine, args.n, target, seed=1 + k)
                runs.append((wall, cpu))
                steps = f"{report['growth']['steps']} + {report['relax']['steps']}"
                print(f"| {engine} | {target} | {k + 1} | {wall:.1f} | {cpu:.1f} | {steps} |", flush=True)
            medians[engine, target] = tuple(statistics.median(r[i] for r in runs) for i in (0, 1))
    print("\n| engine | Φ-stopped wall / CPU s | φ̄-monitored wall / CPU s | ratio wall / CPU |")
    print("|---|---|---|---|")
    for engine in args.engines:
        (w0, c0), (w1, c1) = medians[engine, "phi"], medians[engine, "phi_local"]
        print(f"| {engine} | {w0:.1f} / {c0:.1f} | {w1:.1f} / {c1:.1f} | {w1 / w0:.2f} / {c1 / c0:.2f} |")
    if args.plot:
        fig, ax = figure(6.0, 3.8)
        width = 0.38
        for j, (target, label) in enumerate(TARGETS.items()):
            xs = [i + (j - 0.5) * width for i in range(len(args.engines))]
            heights = [medians[e, target][1] for e in args.engines]
            bars = ax.bar(xs, heights, width, label=label)
            ax.bar_label(bars, [f"{h:.1f} s" for h in heights])
        for i, e in enumerate(args.engines):
            ratio = medians[e, "phi_local"][1] / medians[e, "phi"][1]
            ax.annotate(f"× {ratio:.2f}", (i, 0.5 * medians[e, "phi"][1]), ha="center", color="white", weight="bold")
        ax.set_xticks(range(len(args.engines)), [f"{e} (N = {args.n})" for e in args.engines])
        ax.set_ylabel("engine CPU time / s (median)")
        ax.set_ylim(0, 1.45 * max(c for _, c in medians.values()))  # room for the legend above the bars
        ax.set_title(f"Growth to Φ or to φ̄ = 0.742, median of {args.repeats} seeds")
        ax.legend(loc="upper left")
        print(save(fig, args.plot))


if __name__ == "__main__":
    main()
