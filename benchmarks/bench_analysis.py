"""Analysis throughput and memory: `granopack analyze` of LAMMPS dumps of tiled LS packings, 1 and 2 jobs.

    .venv/bin/python benchmarks/bench_analysis.py [--repeats 3]          # 10⁴ disks × 100 frames
    .venv/bin/python benchmarks/bench_analysis.py --memory [--frames 20] # 10⁶ disks × 20 frames
    .venv/bin/python benchmarks/bench_analysis.py --memory --frames 3 --scripts /work/main/.venv/bin/granopack .venv/bin/granopack

Throughput: prints, with the load average, each stage of one frame on its own (reading a frame
of the dump, the Laguerre tessellation, the statistics of `stats.measure` beyond the
tessellation: wall and CPU time, so that the parts add up) and the reading rate in atoms/s, then
particle-frames per second of `stats.analyze` with 1 and 2 worker processes run side by side
(median of the repeats; with 2 jobs the workers read their own frames: `deferred=True`), their
speed-up (the figure to read on an idle machine) and the CPU time of this process and its
workers, the same streamed to an HDF5 file as `granopack analyze -o` does (`analyze_into` into
`store.AnalysisWriter`; the parent's CPU per frame is what it takes from the workers' two
cores), and the time of the pooled summary. Targets: >= 1e6 particle-frames/s with 2 jobs,
speed-up >= 1.8, reading >= 5e6 atoms/s.

Memory (`--memory`): runs the console script `granopack analyze DUMP --jobs 2 -o OUT.h5` on a
10⁶-disk dump and samples the resident memory of the process and its workers every 20 ms:
prints the peak of their sum, the parent's and the largest worker's peak, the wall and CPU time
(`--scripts`: several installs one after the other on the same dump, e.g. main's against this
one's). Target <= 2 GB for 20 frames.

The packing: a periodic LS packing of 10⁴ disks (`synthetic.bidisperse_disks`, the paper's radii
43 and 29, relaxed) tiled k × k, the frames moved by small seeded displacements.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from granopack.box import Box
from granopack.io import from_arrays, read_lammps_dump, read_packings
from granopack.io.export import write_lammps_dump
from granopack.stats import analyze, analyze_into, measure
from granopack.store import stream_analysis
from granopack.synthetic import bidisperse_disks
from granopack.tessellation import laguerre

N, FRAMES = 10_000, 100


def tiled_packing(tiles: int, *, seed: int = 0):
    """A periodic LS packing of 10⁴ disks tiled `tiles` × `tiles`: (positions, radii, types, box)."""
    pos, rad, box = bidisperse_disks(N, 0.8, seed=seed, relax_iterations=50)
    length = float(box.lengths[0])
    shifts = np.stack(np.meshgrid(np.arange(tiles), np.arange(tiles), indexing="ij"), -1).reshape(-1, 1, 2) * length
    big = Box((0.0, 0.0), (tiles * length, tiles * length), (True, True))
    radii = np.tile(rad, tiles * tiles)
    return (pos[None] + shifts).reshape(-1, 2), radii, np.where(radii > 30, 1, 2), big


def write_dump(path: Path, tiles: int, frames: int, *, jitter: float = 0.5) -> None:
    """`frames` frames of the tiled packing, each moved by seeded displacements of `jitter` (length unit)."""
    pos, rad, types, box = tiled_packing(tiles)
    rng = np.random.default_rng(1)

    def packings():
        for k in range(frames):
            p = pos + rng.normal(scale=jitter, size=pos.shape)
            yield from_arrays(p, rad, box, types, timestep=1000 * k), {}

    write_lammps_dump(path, packings())


def _cpu() -> float:
    """CPU seconds of this process and its finished children."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def throughput(repeats: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.dump"
        write_dump(path, 1, FRAMES)
        load = open("/proc/loadavg").read().split()[0]
        t, c = time.perf_counter(), time.process_time()
        sample = list(read_lammps_dump(path, frames=slice(0, 10)))
        t_read, c_read = (time.perf_counter() - t) / 10, (time.process_time() - c) / 10
        t, c = time.perf_counter(), time.process_time()
        tessellations = [laguerre(p.positions, p.radii, p.box) for p in sample]
        t_tess, c_tess = (time.perf_counter() - t) / 10, (time.process_time() - c) / 10
        t, c = time.perf_counter(), time.process_time()
        for p, tess in zip(sample, tessellations):
            measure(p, tessellation=tess)
        t_stats, c_stats = (time.perf_counter() - t) / 10, (time.process_time() - c) / 10
        rates, cpus, parent = {1: [], 2: []}, {1: [], 2: []}, {1: [], 2: []}
        streamed = {1: [], 2: []}
        for _ in range(repeats):  # side by side: each repeat runs both ways with 1 and 2 jobs
            for jobs in (1, 2):
                t, c, own = time.perf_counter(), _cpu(), time.process_time()
                result = analyze(read_packings(path, deferred=jobs > 1), jobs=jobs)
                rates[jobs].append(FRAMES * N / (time.perf_counter() - t))
                cpus[jobs].append((_cpu() - c) / FRAMES)
                parent[jobs].append((time.process_time() - own) / FRAMES)
                assert result.n_frames == FRAMES
                # granopack analyze's way: samples to an HDF5 file frame by frame, through the spool folder
                t, c, own = time.perf_counter(), _cpu(), time.process_time()
                with stream_analysis(Path(tmp) / "out.h5") as writer:
                    analyze_into(writer.add, read_packings(path, deferred=jobs > 1), jobs=jobs, spool=writer.spool)
                    writer.finish({})
                streamed[jobs].append((FRAMES * N / (time.perf_counter() - t), (time.process_time() - own) / FRAMES,
                                       (_cpu() - c) / FRAMES))
        t = time.perf_counter()
        want = result.summary()
        t_summary = time.perf_counter() - t
        with stream_analysis() as writer:
            for k in range(result.n_frames):
                writer.add(result.frame(k))
            t = time.perf_counter()
            assert writer.stats().summary().keys() == want.keys()
            t_streamed = time.perf_counter() - t
            writer.finish(want)
    rate = {j: statistics.median(r) for j, r in rates.items()}
    srate = {j: statistics.median(r for r, *_ in v) for j, v in streamed.items()}
    print(f"load average {load} -> {open('/proc/loadavg').read().split()[0]} (2 cores)")
    print(f"one frame of 10^4 disks, wall (CPU) ms: read {t_read * 1e3:.2f} ({c_read * 1e3:.2f}), "
          f"tessellation {t_tess * 1e3:.1f} ({c_tess * 1e3:.1f}), statistics {t_stats * 1e3:.1f} ({c_stats * 1e3:.1f})")
    print(f"reading: {N / t_read:.3g} atoms/s wall, {N / c_read:.3g} atoms/s of CPU")
    print(f"particle-frames/s (median of {repeats}): 1 job {rate[1]:.3g}, 2 jobs {rate[2]:.3g}, "
          f"speed-up {rate[2] / rate[1]:.2f}; CPU per frame (all processes) 1 job "
          f"{statistics.median(cpus[1]) * 1e3:.1f} ms, 2 jobs {statistics.median(cpus[2]) * 1e3:.1f} ms")
    print(f"parent's own CPU per frame (median): 1 job {statistics.median(parent[1]) * 1e3:.1f} ms, 2 jobs "
          f"{statistics.median(parent[2]) * 1e3:.1f} ms")
    print(f"streamed to HDF5 (analyze -o's way), particle-frames/s: 1 job {srate[1]:.3g}, 2 jobs {srate[2]:.3g}, "
          f"speed-up {srate[2] / srate[1]:.2f}; parent's own CPU per frame 1 job "
          f"{statistics.median(c for _, c, _ in streamed[1]) * 1e3:.1f} ms, 2 jobs "
          f"{statistics.median(c for _, c, _ in streamed[2]) * 1e3:.1f} ms; CPU per frame (all processes) 1 job "
          f"{statistics.median(c for *_, c in streamed[1]) * 1e3:.1f} ms, 2 jobs "
          f"{statistics.median(c for *_, c in streamed[2]) * 1e3:.1f} ms")
    print(f"summary of the {FRAMES} pooled frames: {t_summary:.2f} s in memory, {t_streamed:.2f} s streamed from the file")


def _tree_rss(pid: int) -> dict[int, int]:
    """Resident kB of `pid` and its descendants, now."""
    out, todo = {}, [pid]
    while todo:
        p = todo.pop()
        try:
            status = Path(f"/proc/{p}/status").read_text()
            kids = Path(f"/proc/{p}/task/{p}/children").read_text().split()
        except OSError:
            continue
        out[p] = next((int(ln.split()[1]) for ln in status.splitlines() if ln.startswith("VmRSS:")), 0)
        todo += map(int, kids)
    return out


def memory(frames: int, tiles: int, scripts: list[Path], dump: Path | None = None) -> None:
    """One `analyze --jobs 2 -o` of each console script in `scripts` on the same dump, in order
    (`dump`: that file, written first if it does not exist)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "big.dump" if dump is None else dump
        if not path.exists():
            write_dump(path, tiles, frames)
        for granopack in scripts:
            load = open("/proc/loadavg").read().split()[0]
            start, cpu = time.perf_counter(), _cpu()
            proc = subprocess.Popen([str(granopack), "analyze", str(path), "--jobs", "2", "-o",
                                     str(Path(tmp) / "out.h5"), "--json"],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            total, each = 0, {}
            while proc.poll() is None:
                rss = _tree_rss(proc.pid)
                total = max(total, sum(rss.values()))
                for p, kb in rss.items():
                    each[p] = max(each.get(p, 0), kb)
                time.sleep(0.02)
            out, err = proc.communicate()
            wall, cpu = time.perf_counter() - start, _cpu() - cpu
            if proc.returncode != 0:
                print(f"{granopack}: granopack analyze failed after {wall:.0f} s (peak of the sum "
                      f"{total / 1024:.0f} MB): {err.strip()[-300:]}")
                continue
            n = json.loads(out)["n_particles"]
            workers = sorted((kb for p, kb in each.items() if p != proc.pid), reverse=True)
            print(f"{granopack}: load average {load} -> {open('/proc/loadavg').read().split()[0]}; "
                  f"{tiles * tiles * N} disks x {frames} frames ({n} counted samples), --jobs 2: {wall:.1f} s wall, "
                  f"{cpu:.1f} s CPU; peak resident memory: parent + workers together {total / 1024:.0f} MB, parent "
                  f"{each.get(proc.pid, 0) / 1024:.0f} MB, largest worker {(workers or [0])[0] / 1024:.0f} MB "
                  f"(workers: {', '.join(f'{kb / 1024:.0f}' for kb in workers)} MB)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--memory", action="store_true", help="the memory run (10^6 disks) instead of the throughput")
    ap.add_argument("--frames", type=int, default=20, help="frames of the memory run (default 20)")
    ap.add_argument("--tiles", type=int, default=10, help="tiles per side of the memory run (default 10: 10^6 disks)")
    ap.add_argument("--scripts", nargs="+", type=Path, default=[Path(sys.executable).with_name("granopack")],
                    help="console scripts to run the memory run with, one after the other (default: this venv's)")
    ap.add_argument("--dump", type=Path, help="the memory run's dump: kept, and written only if it does not exist "
                    "(writing 10^6 disks x 20 frames takes minutes)")
    args = ap.parse_args()
    if args.memory:
        memory(args.frames, args.tiles, args.scripts, args.dump)
    else:
        throughput(args.repeats)


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    main()
